//! glTF 2.0 binary files (`.glb`) of an approximation: a unit sphere carrying the
//! metallic-roughness material, with KHR_materials_specular, KHR_materials_ior and
//! KHR_materials_clearcoat where the approximation uses them (each extension only
//! then, so a viewer without them still shows the base). The approximation's errors
//! are in the material's and the asset's `extras`.
//!
//! Layout (glTF 2.0 §4.4): a 12-byte header, a JSON chunk padded with spaces and a BIN
//! chunk padded with zeros to 4 bytes; positions, normals (unit, f32) and u16 indices
//! in three buffer views.

use proto::Interchange;
use serde_json::{Map, Value, json};

use super::summary;

/// Rings from pole to pole and segments around the sphere.
const STACKS: usize = 48;
const SLICES: usize = 96;

/// A unit UV sphere, y up: (positions, normals, indices), counter-clockwise outside.
fn sphere() -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u16>) {
    let mut positions = Vec::new();
    for i in 0..=STACKS {
        let theta = std::f64::consts::PI * i as f64 / STACKS as f64;
        for j in 0..=SLICES {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / SLICES as f64;
            // p = (sin θ sin φ, cos θ, sin θ cos φ): φ = 0 faces +z.
            let p = [
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            ];
            positions.push(p);
        }
    }
    let at = |i: usize, j: usize| (i * (SLICES + 1) + j) as u16;
    let mut indices = Vec::new();
    for i in 0..STACKS {
        for j in 0..SLICES {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            // One triangle at each pole (the other would be degenerate).
            if i != 0 {
                indices.extend([a, c, d]);
            }
            if i != STACKS - 1 {
                indices.extend([a, b, c]);
            }
        }
    }
    // Triangle (a, c, d) above is (a, b, c)'s partner in the quad: both wind the same way.
    let normals = positions
        .iter()
        .map(|p| {
            let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            p.map(|x| (x / len) as f32)
        })
        .collect();
    let positions = positions.iter().map(|p| p.map(|x| x as f32)).collect();
    (positions, normals, indices)
}

fn round(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The glTF material object of `approx` and the extensions it uses.
pub fn material(name: &str, approx: &Interchange) -> (Value, Vec<&'static str>) {
    let p = &approx.surface;
    let c = |c: [f64; 3]| c.map(round);
    let mut extensions = Map::new();
    let mut used = Vec::new();
    if p.specular_weight != 1.0 || p.specular_color != [1.0; 3] {
        extensions.insert(
            "KHR_materials_specular".into(),
            json!({"specularFactor": round(p.specular_weight),
                   "specularColorFactor": c(p.specular_color)}),
        );
        used.push("KHR_materials_specular");
    }
    if p.specular_ior != 1.5 {
        extensions.insert(
            "KHR_materials_ior".into(),
            json!({"ior": round(p.specular_ior)}),
        );
        used.push("KHR_materials_ior");
    }
    if p.coat_weight > 0.0 {
        extensions.insert(
            "KHR_materials_clearcoat".into(),
            json!({"clearcoatFactor": round(p.coat_weight),
                   "clearcoatRoughnessFactor": round(p.coat_roughness)}),
        );
        used.push("KHR_materials_clearcoat");
    }
    let b = c(p.base_color.map(|x| x * p.base_weight));
    let mut m = json!({
        "name": name,
        "pbrMetallicRoughness": {
            "baseColorFactor": [b[0], b[1], b[2], 1.0],
            "metallicFactor": round(p.base_metalness),
            "roughnessFactor": round(p.specular_roughness),
        },
        "extras": {"specula": approx},
    });
    if !extensions.is_empty() {
        m["extensions"] = Value::Object(extensions);
    }
    (m, used)
}

/// The `.glb` bytes: a sphere named `name` carrying the approximation.
pub fn write(name: &str, title: &str, approx: &Interchange) -> Vec<u8> {
    let (positions, normals, indices) = sphere();
    let mut bin = Vec::new();
    for p in &positions {
        p.iter().for_each(|x| bin.extend(x.to_le_bytes()));
    }
    let normals_at = bin.len();
    for n in &normals {
        n.iter().for_each(|x| bin.extend(x.to_le_bytes()));
    }
    let indices_at = bin.len();
    indices.iter().for_each(|i| bin.extend(i.to_le_bytes()));
    let indices_len = bin.len() - indices_at;
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let (material, used) = material(name, approx);
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": format!("Specula {}", env!("CARGO_PKG_VERSION")),
                  "extras": {"title": title, "summary": summary(approx)}},
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
        "meshes": [{"name": name, "primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1},
            "indices": 2,
            "material": 0,
            "mode": 4
        }]}],
        "materials": [material],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": positions.len(), "type": "VEC3",
             "min": [-1.0, -1.0, -1.0], "max": [1.0, 1.0, 1.0]},
            {"bufferView": 1, "componentType": 5126, "count": normals.len(), "type": "VEC3"},
            {"bufferView": 2, "componentType": 5123, "count": indices.len(), "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": normals_at, "target": 34962},
            {"buffer": 0, "byteOffset": normals_at, "byteLength": indices_at - normals_at, "target": 34962},
            {"buffer": 0, "byteOffset": indices_at, "byteLength": indices_len, "target": 34963}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    // The accessor bounds are the f32 positions' own (the validator checks them exactly).
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in &positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    doc["accessors"][0]["min"] = json!(lo);
    doc["accessors"][0]["max"] = json!(hi);
    if !used.is_empty() {
        doc["extensionsUsed"] = json!(used);
    }
    let mut text = serde_json::to_vec(&doc).unwrap_or_default();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((text.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(text);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sphere winds counter-clockwise seen from outside and has no degenerate
    /// triangle; the file's chunks are where the header says.
    #[test]
    fn the_sphere_faces_out_and_the_file_is_well_formed() {
        let (p, _, idx) = sphere();
        for t in idx.chunks(3) {
            let [a, b, c] = [p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]];
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let centre = [
                (a[0] + b[0] + c[0]) / 3.0,
                (a[1] + b[1] + c[1]) / 3.0,
                (a[2] + b[2] + c[2]) / 3.0,
            ];
            let out = n[0] * centre[0] + n[1] * centre[1] + n[2] * centre[2];
            assert!(out > 0.0, "triangle {t:?} faces in or is degenerate");
        }
        let approx = Interchange {
            model: "open_pbr_surface".into(),
            surface: proto::OpenPbrSurface {
                coat_weight: 0.3,
                ..Default::default()
            },
            mapping: proto::InterchangeMapping::Fitted,
            elog: None,
            material_elog: None,
            elog_to_material: 0.01,
            samples: 1,
            fit_ms: 0.0,
        };
        let glb = write("ball", "a ball", &approx);
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
            glb.len()
        );
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        let doc: Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        assert_eq!(doc["extensionsUsed"], json!(["KHR_materials_clearcoat"]));
        assert_eq!(&glb[20 + json_len + 4..20 + json_len + 8], b"BIN\0");
    }
}
