//! MaterialX 1.39 documents of an approximation: an `open_pbr_surface` shader node and
//! the `surfacematerial` that uses it, or Autodesk Standard Surface's
//! `standard_surface` for tools on an older MaterialX (same lobes; docs/exports.md
//! gives the mapping). Colours are linear Rec.709 (`lin_rec709`).

use proto::{Interchange, OpenPbrSurface};

use super::{identifier, number, summary};

/// The shading node a document uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shader {
    OpenPbr,
    StandardSurface,
}

impl Shader {
    /// `open_pbr_surface` or `standard_surface`, as the CLI and the API name them.
    pub fn parse(name: &str) -> Option<Shader> {
        match name {
            "open_pbr_surface" | "openpbr" => Some(Shader::OpenPbr),
            "standard_surface" => Some(Shader::StandardSurface),
            _ => None,
        }
    }
}

/// Escapes text for an XML attribute.
pub(crate) fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

fn color(c: [f64; 3]) -> String {
    format!("{}, {}, {}", number(c[0]), number(c[1]), number(c[2]))
}

/// The (input, type, value) triples of `p` for `shader`.
pub(crate) fn inputs(
    p: &OpenPbrSurface,
    shader: Shader,
) -> Vec<(&'static str, &'static str, String)> {
    let f = |x: f64| ("float", number(x));
    let c = |x: [f64; 3]| ("color3", color(x));
    // (OpenPBR's name, Standard Surface's name, type and value): the mapping of
    // docs/exports.md, one row an input; the coat's rows only where there is a coat.
    let mut rows = vec![
        ("base_weight", "base", f(p.base_weight)),
        ("base_color", "base_color", c(p.base_color)),
        ("base_metalness", "metalness", f(p.base_metalness)),
        ("specular_weight", "specular", f(p.specular_weight)),
        ("specular_color", "specular_color", c(p.specular_color)),
        (
            "specular_roughness",
            "specular_roughness",
            f(p.specular_roughness),
        ),
        ("specular_ior", "specular_IOR", f(p.specular_ior)),
    ];
    if p.coat_weight > 0.0 {
        rows.extend([
            ("coat_weight", "coat", f(p.coat_weight)),
            ("coat_roughness", "coat_roughness", f(p.coat_roughness)),
            ("coat_ior", "coat_IOR", f(p.coat_ior)),
        ]);
    }
    rows.into_iter()
        .map(|(open_pbr, standard, (ty, value))| {
            let name = match shader {
                Shader::OpenPbr => open_pbr,
                Shader::StandardSurface => standard,
            };
            (name, ty, value)
        })
        .collect()
}

/// The document for the material called `name`; `title` says where it came from
/// (written with the approximation's errors in the material's `doc`).
pub fn write(name: &str, title: &str, approx: &Interchange, shader: Shader) -> String {
    let id = identifier(name);
    let (node, shader_name) = match shader {
        Shader::OpenPbr => ("open_pbr_surface", format!("SR_{id}")),
        Shader::StandardSurface => ("standard_surface", format!("SR_{id}")),
    };
    let doc = xml_escape(&format!("{title}. {}", summary(approx)));
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<materialx version=\"1.39\" colorspace=\"lin_rec709\">\n");
    out.push_str(&format!(
        "  <{node} name=\"{shader_name}\" type=\"surfaceshader\">\n"
    ));
    for (input, ty, value) in inputs(&approx.surface, shader) {
        out.push_str(&format!(
            "    <input name=\"{input}\" type=\"{ty}\" value=\"{value}\" />\n"
        ));
    }
    out.push_str(&format!("  </{node}>\n"));
    out.push_str(&format!(
        "  <surfacematerial name=\"{id}\" type=\"material\" doc=\"{doc}\">\n"
    ));
    out.push_str(&format!(
        "    <input name=\"surfaceshader\" type=\"surfaceshader\" nodename=\"{shader_name}\" />\n"
    ));
    out.push_str("  </surfacematerial>\n");
    out.push_str("</materialx>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_identifiers_and_text_is_escaped() {
        let approx = Interchange {
            model: "open_pbr_surface".into(),
            surface: OpenPbrSurface {
                coat_weight: 0.5,
                ..Default::default()
            },
            mapping: proto::InterchangeMapping::Fitted,
            elog: Some(0.01),
            material_elog: Some(0.008),
            elog_to_material: 0.004,
            samples: 10,
            fit_ms: 1.0,
        };
        let text = write("3 red \"plastic\"", "a <b> & c", &approx, Shader::OpenPbr);
        assert!(
            text.contains("<surfacematerial name=\"M_3_red__plastic_\""),
            "{text}"
        );
        assert!(text.contains("a &lt;b&gt; &amp; c"), "{text}");
        assert!(
            text.contains("name=\"coat_ior\" type=\"float\" value=\"1.6\""),
            "{text}"
        );
        let standard = write("x", "t", &approx, Shader::StandardSurface);
        assert!(
            standard.contains("<standard_surface name=\"SR_x\""),
            "{standard}"
        );
        assert!(standard.contains("name=\"specular_IOR\""), "{standard}");
    }
}
