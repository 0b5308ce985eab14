//! Materials that leave Specula: the OpenPBR Surface approximation of any material
//! (`fit`) and the files studio tools load it from, MaterialX (`mtlx`), glTF 2.0
//! (`gltf`) and USD (`usd`).
//!
//! The approximation is judged by what its consumers render, so [`eval`] is the one
//! BRDF every target shares: glTF 2.0's metallic-roughness model (its Appendix B) with
//! KHR_materials_specular, KHR_materials_ior and KHR_materials_clearcoat, which is
//! OpenPBR Surface's base, specular and coat lobes restricted to an opaque, untextured
//! surface (the parameter names are OpenPBR's; docs/exports.md gives every mapping):
//!
//! ```text
//! α = roughness²,  D = α²/(π((n·h)²(α² − 1) + 1)²),  G₂ = 1/(1 + Λ(l) + Λ(v))
//! spec(α)   = D·G₂/(4 (n·l)(n·v))
//! F_d       = f0 + (f90 − f0)(1 − v·h)⁵,  f0 = min(((η − 1)/(η + 1))² c_s, 1) w_s,  f90 = w_s
//! dielectric = (1 − F_d)·w_b c_b/π + F_d·spec(α)          (per channel)
//! metal      = (c_b + (1 − c_b)(1 − v·h)⁵)·spec(α)
//! base       = (1 − m)·dielectric + m·metal
//! ρ          = (1 − w_c F_c)·base + w_c F_c·spec(α_c),   F_c Schlick of η_c
//! ```
//!
//! Every term is symmetric in l and v (v·h = l·h), so ρ is reciprocal.

pub mod fit;
pub mod gltf;
pub mod mtlx;
pub mod usd;

use std::f64::consts::PI;

use proto::OpenPbrSurface;

use crate::analytic::Rgb;
use crate::geometry::Vec3;

pub use fit::{Hint, Source, approximate};

/// The smallest roughness an approximation uses: below it the GGX peak is narrower
/// than any measurement resolves, and the f32 shaders of the consumers lose it.
pub const MIN_ROUGHNESS: f64 = 0.02;

/// GGX D·G₂/(4 (n·l)(n·v)) with α = roughness², height-correlated Smith masking.
fn ggx_spec(roughness: f64, cos_l: f64, cos_v: f64, cos_h: f64) -> f64 {
    let alpha = roughness * roughness;
    let a2 = alpha * alpha;
    let denom = cos_h * cos_h * (a2 - 1.0) + 1.0;
    let d = a2 / (PI * denom * denom);
    // Λ(w) = (−1 + sqrt(1 + α² tan²θ_w))/2
    let lambda = |c: f64| {
        let tan2 = (1.0 - c * c).max(0.0) / (c * c);
        (-1.0 + (1.0 + a2 * tan2).sqrt()) / 2.0
    };
    let g2 = 1.0 / (1.0 + lambda(cos_l) + lambda(cos_v));
    d * g2 / (4.0 * cos_l * cos_v)
}

/// Normal-incidence reflectance of a dielectric of relative index η: ((η − 1)/(η + 1))².
pub fn f0_of_ior(ior: f64) -> f64 {
    let r = (ior - 1.0) / (ior + 1.0);
    r * r
}

/// ρ(l, v) of the OpenPBR/glTF surface in sr⁻¹ per channel, local frame (n = z); 0
/// below the horizon.
pub fn eval(p: &OpenPbrSurface, dir_in: Vec3, dir_out: Vec3) -> Rgb {
    let (cos_l, cos_v) = (dir_in.z, dir_out.z);
    if cos_l <= 0.0 || cos_v <= 0.0 {
        return [0.0; 3];
    }
    let h = (dir_in + dir_out).normalized();
    let cos_h = h.z.clamp(0.0, 1.0);
    let v_dot_h = dir_out.dot(h).clamp(0.0, 1.0);
    let schlick = (1.0 - v_dot_h).powi(5);
    let spec = ggx_spec(p.specular_roughness.max(MIN_ROUGHNESS), cos_l, cos_v, cos_h);
    let f0_ior = f0_of_ior(p.specular_ior);
    let mut base = [0.0; 3];
    for c in 0..3 {
        let f0 = (f0_ior * p.specular_color[c]).min(1.0) * p.specular_weight;
        let f90 = p.specular_weight;
        let fd = f0 + (f90 - f0) * schlick;
        let dielectric = (1.0 - fd) * p.base_weight * p.base_color[c] / PI + fd * spec;
        let metal = (p.base_color[c] + (1.0 - p.base_color[c]) * schlick) * spec;
        base[c] = (1.0 - p.base_metalness) * dielectric + p.base_metalness * metal;
    }
    if p.coat_weight <= 0.0 {
        return base;
    }
    let fc0 = f0_of_ior(p.coat_ior);
    let fc = p.coat_weight * (fc0 + (1.0 - fc0) * schlick);
    let coat = ggx_spec(p.coat_roughness.max(MIN_ROUGHNESS), cos_l, cos_v, cos_h);
    base.map(|b| (1.0 - fc) * b + fc * coat)
}

/// A file format an approximation is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// MaterialX 1.39 with this shading node.
    Mtlx(mtlx::Shader),
    /// glTF 2.0 binary.
    Gltf,
    /// USD text.
    Usd,
}

impl Format {
    /// The formats' names, as the CLI and the API take them.
    pub const NAMES: [&'static str; 3] = ["mtlx", "gltf", "usd"];

    /// `mtlx`, `gltf` or `usd`; `shader` picks MaterialX's node (`open_pbr_surface`,
    /// the default, or `standard_surface`) and is refused for the others.
    pub fn parse(name: &str, shader: Option<&str>) -> Result<Format, String> {
        let format = match name {
            "mtlx" | "materialx" => Format::Mtlx(match shader {
                None => mtlx::Shader::OpenPbr,
                Some(s) => mtlx::Shader::parse(s).ok_or_else(|| {
                    format!("shader {s:?}: expected open_pbr_surface or standard_surface")
                })?,
            }),
            "gltf" | "glb" => Format::Gltf,
            "usd" | "usda" => Format::Usd,
            _ => {
                return Err(format!(
                    "format {name:?}: expected one of {:?}",
                    Format::NAMES
                ));
            }
        };
        if shader.is_some() && !matches!(format, Format::Mtlx(_)) {
            return Err(format!("shader applies to the mtlx format, not to {name}"));
        }
        Ok(format)
    }

    /// The file name extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Mtlx(_) => "mtlx",
            Format::Gltf => "glb",
            Format::Usd => "usda",
        }
    }

    /// The media type.
    pub fn content_type(self) -> &'static str {
        match self {
            Format::Mtlx(_) => "application/xml",
            Format::Gltf => "model/gltf-binary",
            Format::Usd => "text/plain; charset=utf-8",
        }
    }

    /// A short stable name for caches: `mtlx-open_pbr_surface`, `gltf`, `usd`.
    pub fn key(self) -> &'static str {
        match self {
            Format::Mtlx(mtlx::Shader::OpenPbr) => "mtlx-open_pbr_surface",
            Format::Mtlx(mtlx::Shader::StandardSurface) => "mtlx-standard_surface",
            Format::Gltf => "gltf",
            Format::Usd => "usd",
        }
    }

    /// The file of `approx` for the material called `name`; `title` says where it came from.
    pub fn write(self, name: &str, title: &str, approx: &proto::Interchange) -> Vec<u8> {
        match self {
            Format::Mtlx(shader) => mtlx::write(name, title, approx, shader).into_bytes(),
            Format::Gltf => gltf::write(name, title, approx),
            Format::Usd => usd::write(name, title, approx).into_bytes(),
        }
    }
}

/// A name every target accepts as an identifier (MaterialX and USD: letters, digits
/// and `_`, not starting with a digit).
pub fn identifier(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert_str(0, "M_");
    }
    out
}

/// A number as the text formats write it: up to 6 decimals, no trailing zeros.
pub(crate) fn number(x: f64) -> String {
    let s = format!("{:.6}", if x.is_finite() { x } else { 0.0 });
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() {
        "0".into()
    } else {
        s.into()
    }
}

/// What an export says of its approximation, in words: its Elog beside the material's.
pub fn summary(i: &proto::Interchange) -> String {
    let mapping = match i.mapping {
        proto::InterchangeMapping::Exact => "mapped exactly",
        proto::InterchangeMapping::ShapeExact => "lobe shape mapped exactly, the rest fitted",
        proto::InterchangeMapping::Fitted => "fitted by Elog",
    };
    let measured = match (i.elog, i.material_elog) {
        (Some(e), Some(own)) => format!(
            "Elog {} against the measurement (the material's own {}); ",
            number_sig(e),
            number_sig(own)
        ),
        (Some(e), None) => format!("Elog {} against the measurement; ", number_sig(e)),
        _ => String::new(),
    };
    format!(
        "OpenPBR Surface approximation ({mapping}): {measured}Elog {} against the Specula material",
        number_sig(i.elog_to_material)
    )
}

/// Four significant digits, for errors that span decades.
pub(crate) fn number_sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return number(x);
    }
    if x.abs() >= 1e-3 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dirs() -> Vec<(Vec3, Vec3)> {
        let mut out = Vec::new();
        for &(ti, pi) in &[(0.1, 0.0), (0.7, 1.0), (1.2, -2.0), (1.45, 3.0)] {
            for &(to, po) in &[(0.2, 2.0), (0.9, -1.0), (1.3, 0.5)] {
                out.push((Vec3::from_spherical(ti, pi), Vec3::from_spherical(to, po)));
            }
        }
        out
    }

    fn surfaces() -> Vec<OpenPbrSurface> {
        vec![
            OpenPbrSurface::default(),
            OpenPbrSurface {
                base_metalness: 1.0,
                base_color: [1.0, 0.78, 0.34],
                specular_roughness: 0.4,
                ..Default::default()
            },
            OpenPbrSurface {
                coat_weight: 1.0,
                coat_roughness: 0.1,
                specular_color: [0.5, 0.9, 1.0],
                specular_weight: 0.6,
                specular_ior: 2.2,
                ..Default::default()
            },
        ]
    }

    #[test]
    fn reciprocal_and_non_negative() {
        for p in surfaces() {
            for (l, v) in dirs() {
                let a = eval(&p, l, v);
                let b = eval(&p, v, l);
                for c in 0..3 {
                    assert!(a[c] >= 0.0, "{p:?}");
                    assert!((a[c] - b[c]).abs() <= 1e-12 * a[c].max(1.0), "{a:?} {b:?}");
                }
            }
        }
    }

    /// Directional albedo ∫ρ cos θ_l dω ≤ 1, by a midpoint rule fine enough for α ≥ 0.1.
    #[test]
    fn conserves_energy() {
        for p in surfaces() {
            for theta_v in [0.0f64, 0.6, 1.2] {
                let v = Vec3::from_spherical(theta_v, 0.0);
                let (nt, np) = (400, 400);
                let mut albedo = [0.0; 3];
                for i in 0..nt {
                    let t = (i as f64 + 0.5) / nt as f64 * PI / 2.0;
                    for j in 0..np {
                        let ph = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                        let l = Vec3::from_spherical(t, ph);
                        let rho = eval(&p, l, v);
                        let dw = t.sin() * (PI / 2.0 / nt as f64) * (2.0 * PI / np as f64);
                        (0..3).for_each(|c| albedo[c] += rho[c] * l.z * dw);
                    }
                }
                assert!(
                    albedo.iter().all(|&a| a <= 1.0 + 1e-3),
                    "{p:?} θv {theta_v}: {albedo:?}"
                );
            }
        }
    }

    /// A surface of no specular weight is Lambert: ρ = w_b c_b/π exactly.
    #[test]
    fn no_specular_is_lambert() {
        let p = OpenPbrSurface {
            specular_weight: 0.0,
            base_color: [0.8, 0.5, 0.2],
            ..Default::default()
        };
        for (l, v) in dirs() {
            let rho = eval(&p, l, v);
            for c in 0..3 {
                assert!((rho[c] - p.base_color[c] / PI).abs() < 1e-15);
            }
        }
    }
}
