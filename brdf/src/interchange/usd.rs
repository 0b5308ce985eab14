//! USD stages (`.usda`) of an approximation: a sphere bound to a material whose
//! universal surface is a UsdPreviewSurface, with the MaterialX `open_pbr_surface`
//! network as the `mtlx` render context (what usdMtlx makes of a `.mtlx` file). A
//! renderer that knows MaterialX (Karma, Arnold, Storm with MaterialX) takes the
//! OpenPBR surface; any other takes the preview surface, which has no specular weight
//! or colour (docs/exports.md gives its mapping).

use proto::Interchange;

use super::mtlx::{Shader, inputs};
use super::{identifier, number, summary};

/// Escapes text for a USD string literal.
fn usd_string(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn color(c: [f64; 3]) -> String {
    format!("({}, {}, {})", number(c[0]), number(c[1]), number(c[2]))
}

/// The stage for the material called `name`; `title` says where it came from.
pub fn write(name: &str, title: &str, approx: &Interchange) -> String {
    let id = identifier(name);
    let p = &approx.surface;
    let material = format!("/Root/Materials/{id}");
    let doc = usd_string(&format!("{title}. {}", summary(approx)));
    let mut s = String::new();
    s.push_str("#usda 1.0\n(\n");
    s.push_str(&format!("    defaultPrim = \"Root\"\n    doc = {doc}\n"));
    s.push_str("    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n\n");
    s.push_str("def Xform \"Root\" (\n    kind = \"component\"\n)\n{\n");
    s.push_str("    def Sphere \"Ball\" (\n        prepend apiSchemas = [\"MaterialBindingAPI\"]\n    )\n    {\n");
    s.push_str("        double radius = 1\n");
    s.push_str("        float3[] extent = [(-1, -1, -1), (1, 1, 1)]\n");
    s.push_str(&format!(
        "        rel material:binding = <{material}>\n    }}\n\n"
    ));
    s.push_str("    def Scope \"Materials\"\n    {\n");
    s.push_str(&format!(
        "        def Material \"{id}\" (\n            doc = {doc}\n        )\n        {{\n"
    ));
    s.push_str(&format!(
        "            token outputs:surface.connect = <{material}/PreviewSurface.outputs:surface>\n"
    ));
    s.push_str(&format!(
        "            token outputs:mtlx:surface.connect = <{material}/OpenPbr.outputs:out>\n\n"
    ));
    // UsdPreviewSurface, metallic workflow: F0 from the IOR for the dielectric,
    // diffuseColor for the metal; clearcoat of IOR 1.5.
    s.push_str("            def Shader \"PreviewSurface\"\n            {\n");
    s.push_str("                uniform token info:id = \"UsdPreviewSurface\"\n");
    s.push_str(&format!(
        "                color3f inputs:diffuseColor = {}\n",
        color(p.base_color.map(|c| c * p.base_weight))
    ));
    s.push_str(&format!(
        "                float inputs:metallic = {}\n",
        number(p.base_metalness)
    ));
    s.push_str(&format!(
        "                float inputs:roughness = {}\n",
        number(p.specular_roughness)
    ));
    s.push_str(&format!(
        "                float inputs:ior = {}\n",
        number(p.specular_ior)
    ));
    if p.coat_weight > 0.0 {
        s.push_str(&format!(
            "                float inputs:clearcoat = {}\n",
            number(p.coat_weight)
        ));
        s.push_str(&format!(
            "                float inputs:clearcoatRoughness = {}\n",
            number(p.coat_roughness)
        ));
    }
    s.push_str("                int inputs:useSpecularWorkflow = 0\n");
    s.push_str("                token outputs:surface\n            }\n\n");
    s.push_str("            def Shader \"OpenPbr\"\n            {\n");
    s.push_str("                uniform token info:id = \"ND_open_pbr_surface_surfaceshader\"\n");
    for (input, ty, value) in inputs(p, Shader::OpenPbr) {
        let (ty, value) = match ty {
            "color3" => ("color3f", format!("({value})")),
            _ => ("float", value),
        };
        s.push_str(&format!("                {ty} inputs:{input} = {value}\n"));
    }
    s.push_str("                token outputs:out\n            }\n");
    s.push_str("        }\n    }\n}\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_are_escaped_and_the_binding_names_the_material() {
        let approx = Interchange {
            model: "open_pbr_surface".into(),
            surface: proto::OpenPbrSurface::default(),
            mapping: proto::InterchangeMapping::Fitted,
            elog: None,
            material_elog: None,
            elog_to_material: 0.01,
            samples: 1,
            fit_ms: 0.0,
        };
        let text = write("red-plastic", "say \"hi\"\n", &approx);
        assert!(
            text.contains("rel material:binding = </Root/Materials/red_plastic>"),
            "{text}"
        );
        assert!(text.contains("say \\\"hi\\\" ."), "{text}");
        assert!(
            text.contains("color3f inputs:base_color = (0.8, 0.8, 0.8)"),
            "{text}"
        );
    }
}
