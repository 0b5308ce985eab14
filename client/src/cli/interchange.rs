//! `specula get X --format mtlx|mtlx-standard|gltf|usd|openpbr`: a material for the
//! tools studios render with. A library material is exported by the server (its
//! approximation is made once per version there); a file here, a material file or a
//! measurement of any format Specula reads, is approximated on this machine. The
//! approximation's Elog is said beside the material's own on stderr, and `openpbr`
//! prints the approximation itself as JSON.

use crate::*;

/// The formats `get` writes through the OpenPBR approximation.
pub(crate) const INTERCHANGE_FORMATS: [&str; 5] =
    ["mtlx", "mtlx-standard", "gltf", "usd", "openpbr"];

/// `specula get ID_OR_FILE --format F [-o OUT]` for one of [`INTERCHANGE_FORMATS`].
pub(crate) fn get_interchange(
    remote: &Remote,
    id: &str,
    version: Option<u32>,
    format: &str,
    output: Option<&Path>,
) -> Result<()> {
    let (name, shader) = match format {
        "mtlx-standard" => ("mtlx", Some("standard_surface")),
        other => (other, None),
    };
    let file_format = match name {
        "openpbr" => None,
        _ => Some(brdf::interchange::Format::parse(name, shader).map_err(anyhow::Error::msg)?),
    };
    if file_format == Some(brdf::interchange::Format::Gltf) && output.is_none() {
        bail!("--format gltf writes a binary .glb file: give -o FILE.glb");
    }
    let path = Path::new(id);
    let (approx, bytes) = if path.is_file() {
        if version.is_some() {
            bail!("--version applies to library materials, not to a file");
        }
        let (approx, material_name) = match read_material_file(path) {
            Ok(doc) => {
                let approx = render::RenderMaterial::interchange_of_document(&doc, None)?;
                (approx, doc.name().unwrap_or(id).to_string())
            }
            Err(not_a_material) => {
                let m = Measurement::open(path).map_err(|e| {
                    anyhow::anyhow!(
                        "{} is neither a material file ({not_a_material:#}) nor a measurement ({e})",
                        path.display()
                    )
                })?;
                let approx =
                    brdf::interchange::approximate(&brdf::interchange::Source::Measurement(&m));
                let stem = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("measurement");
                (approx, stem.to_string())
            }
        };
        let title = format!("Specula export of {}", path.display());
        let bytes = file_format.map(|f| f.write(&material_name, &title, &approx));
        (approx, bytes)
    } else {
        let client = remote.client();
        let approx = client.interchange(id, version)?;
        let bytes = match file_format {
            Some(_) => Some(client.export_file(id, version, name, shader)?),
            None => None,
        };
        (approx, bytes)
    };
    eprintln!("{}", brdf::interchange::summary(&approx));
    let bytes = match bytes {
        Some(b) => b,
        None => (serde_json::to_string_pretty(&approx)? + "\n").into_bytes(),
    };
    match output {
        Some(out) => {
            std::fs::write(out, &bytes).with_context(|| format!("writing {}", out.display()))?;
            eprintln!("{}: {} bytes ({format})", out.display(), bytes.len());
        }
        None => std::io::stdout().write_all(&bytes)?,
    }
    Ok(())
}
