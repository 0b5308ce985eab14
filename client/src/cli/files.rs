//! Reading and writing the files the commands take: material documents (ISF or
//! analytic), render materials, and output to a file or stdout.

use crate::*;

/// Reads a material file: an ISF or analytic document, or a library record holding
/// one. The document's `format` field says which, so errors name the right schema.
pub(crate) fn read_material_file(path: &Path) -> Result<proto::MaterialDocument> {
    material_document(path, read_json(path)?)
}

/// A file's JSON.
pub(crate) fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

/// The material document in the JSON read from `path` (for the messages).
pub(crate) fn material_document(
    path: &Path,
    value: serde_json::Value,
) -> Result<proto::MaterialDocument> {
    let (doc, what) = match value.get("document") {
        Some(doc) => (doc.clone(), "the library record's document"),
        None => (value, "the document"),
    };
    match doc.get("format").and_then(|f| f.as_str()) {
        Some(proto::ISF_FORMAT) => Ok(proto::MaterialDocument::Isf(Box::new(
            serde_json::from_value(doc).with_context(|| {
                format!("{}: {what} is not a valid ISF material", path.display())
            })?,
        ))),
        Some(proto::ANALYTIC_FORMAT) => Ok(proto::MaterialDocument::Analytic(Box::new(
            serde_json::from_value(doc).with_context(|| {
                format!(
                    "{}: {what} is not a valid analytic material",
                    path.display()
                )
            })?,
        ))),
        Some(other) => bail!(
            "{}: {what} has format {other:?}; expected {:?} or {:?}",
            path.display(),
            proto::ISF_FORMAT,
            proto::ANALYTIC_FORMAT
        ),
        None => bail!(
            "{}: {what} has no \"format\" field: not a Specula material document or library record",
            path.display()
        ),
    }
}

/// A file to render: a material document or record, or a highlight asset.
pub(crate) fn read_render_material(path: &Path) -> Result<render::RenderMaterial> {
    // The file is read and parsed once; its `format` says which kind it is.
    let value = read_json(path)?;
    if value.get("format").and_then(|f| f.as_str()) == Some(proto::HIGHLIGHT_FORMAT) {
        let asset: proto::HighlightAsset = serde_json::from_value(value)
            .with_context(|| format!("{} is not a highlight asset", path.display()))?;
        return render::RenderMaterial::from_highlight(&asset)
            .with_context(|| format!("{} is not a valid highlight asset", path.display()));
    }
    Ok(render::RenderMaterial::from_document(&material_document(
        path, value,
    )?)?)
}

/// Reads an ISF material file; an analytic one is refused by name.
pub(crate) fn read_isf_file(path: &Path) -> Result<proto::IsfMaterial> {
    match read_material_file(path)? {
        proto::MaterialDocument::Isf(m) => Ok(*m),
        proto::MaterialDocument::Analytic(m) => bail!(
            "{} is an analytic {} material; this command needs an ISF material (curves, surface or bezier)",
            path.display(),
            m.model
        ),
    }
}

/// ρ(l, v), as a document of either kind evaluates it.
type BrdfFn = Box<dyn Fn(Vec3, Vec3) -> [f64; 3] + Send + Sync>;

/// ρ(l, v) of a material document of either kind.
pub(crate) fn brdf_of(doc: &proto::MaterialDocument) -> Result<BrdfFn> {
    Ok(match doc {
        proto::MaterialDocument::Isf(m) => {
            let model = IsfModel::from_material(m)?;
            Box::new(move |l, v| model.eval_brdf(l, v))
        }
        proto::MaterialDocument::Analytic(m) => {
            let terms = brdf::analytic_fit::models_of(m)?;
            Box::new(move |l, v| {
                terms.iter().fold([0.0; 3], |acc, t| {
                    let rho = t.eval(l, v);
                    [acc[0] + rho[0], acc[1] + rho[1], acc[2] + rho[2]]
                })
            })
        }
    })
}

pub(crate) fn write_output(output: Option<&Path>, text: String) -> Result<()> {
    match output {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
        }
        None => {
            print!("{text}");
            Ok(())
        }
    }
}
