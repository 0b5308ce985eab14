//! The specular lobe a [`super::BsdfSampler`] draws half vectors from. An analytic
//! material with one specular term gets its model's standard routine: GGX visible
//! normals (Heitz 2018, by Dupuy & Benyoub's spherical caps, 2023), Beckmann normals for
//! Cook–Torrance and Ward (Walter 2005), a Phong lobe for Blinn–Phong and
//! Ashikhmin–Shirley. Everything else (the ISF, measured data, highlights, Lafortune,
//! sums of lobes) uses the material's own θ_h table. Each routine exists three times, in
//! the same f32 arithmetic: here for the CPU reference, in `shaders/sampling/*.wgsl` for
//! the GPU path and WGSL exports, and in `shaders/sampling/*.glsl` for GLSL and HLSL
//! exports.

use brdf::analytic::AnalyticModel;

use crate::material::RenderMaterial;
use crate::math::{V3, normalize};

const PI: f32 = std::f32::consts::PI;

/// How a material's specular half vectors are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lobe {
    /// The material's tabulated θ_h distribution, φ_h uniform.
    Table,
    /// GGX visible normals for the roughness α: p(l) = G₁(v)·D(h)/(4 n·v).
    GgxVisible { alpha: f32 },
    /// Beckmann normals, p(h) = D(h)·cos θ_h, for the roughness m.
    Beckmann { m: f32 },
    /// A Phong lobe about the normal, p(h) = (e + 1)/(2π)·cos^e θ_h.
    Phong { exponent: f32 },
}

impl Lobe {
    /// The routine for `material`: its model's own when it has exactly one specular
    /// term, the table otherwise.
    pub fn of(material: &RenderMaterial) -> Lobe {
        let RenderMaterial::Analytic(terms) = material else {
            return Lobe::Table;
        };
        let specular: Vec<&AnalyticModel> = terms.iter().filter(|t| has_lobe(t)).collect();
        let [term] = specular.as_slice() else {
            return Lobe::Table;
        };
        let lobe = match term {
            AnalyticModel::Ggx { alpha, .. } => Lobe::GgxVisible {
                alpha: *alpha as f32,
            },
            AnalyticModel::CookTorrance { roughness, .. } => Lobe::Beckmann {
                m: *roughness as f32,
            },
            AnalyticModel::Ward { alpha, .. } => Lobe::Beckmann { m: *alpha as f32 },
            AnalyticModel::BlinnPhong { exponent, .. }
            | AnalyticModel::AshikhminShirley { exponent, .. } => Lobe::Phong {
                exponent: *exponent as f32,
            },
            AnalyticModel::Lambert { .. } | AnalyticModel::Lafortune { .. } => Lobe::Table,
        };
        // A degenerate parameter (zero roughness, an infinite exponent) would give
        // infinite densities: the table copes with any shape.
        if lobe.shape().is_finite() && lobe.shape() > 0.0 {
            lobe
        } else {
            Lobe::Table
        }
    }

    /// The lobe's one parameter (α, m or e; 0 for the table), as the GPU block and the
    /// exports carry it.
    pub fn shape(&self) -> f32 {
        match *self {
            Lobe::Table => 0.0,
            Lobe::GgxVisible { alpha } => alpha,
            Lobe::Beckmann { m } => m,
            Lobe::Phong { exponent } => exponent,
        }
    }

    /// `specula_lobe_sample_h` and `specula_lobe_pdf` in WGSL.
    pub fn wgsl(&self) -> &'static str {
        use crate::shaders;
        match self {
            Lobe::Table => shaders::LOBE_TABLE,
            Lobe::GgxVisible { .. } => shaders::LOBE_GGX,
            Lobe::Beckmann { .. } => shaders::LOBE_BECKMANN,
            Lobe::Phong { .. } => shaders::LOBE_PHONG,
        }
    }

    /// The same two functions for GLSL and HLSL (`VEC2`/`VEC3` for the vector types).
    pub fn c_source(&self) -> &'static str {
        use crate::shaders;
        match self {
            Lobe::Table => shaders::LOBE_TABLE_C,
            Lobe::GgxVisible { .. } => shaders::LOBE_GGX_C,
            Lobe::Beckmann { .. } => shaders::LOBE_BECKMANN_C,
            Lobe::Phong { .. } => shaders::LOBE_PHONG_C,
        }
    }

    /// A half vector (h_z ≥ 0) for the view `v` from `u` ∈ [0, 1)², for the analytic
    /// lobes (the table's own is [`super::BsdfSampler`]'s).
    pub(super) fn sample_h(&self, v: V3, u: [f32; 2]) -> V3 {
        match *self {
            Lobe::Table => [0.0, 0.0, 1.0],
            Lobe::GgxVisible { alpha } => {
                // The stretched view, where the microsurface is a unit sphere; a direction
                // on the cap visible from it (z uniform in [−vs_z, 1]); unstretched.
                let vs = normalize([alpha * v[0], alpha * v[1], v[2]]);
                let phi = 2.0 * PI * u[0];
                let z = (1.0 - u[1]) * (1.0 + vs[2]) - vs[2];
                let st = (1.0 - z * z).clamp(0.0, 1.0).sqrt();
                let hs = [st * phi.cos() + vs[0], st * phi.sin() + vs[1], z + vs[2]];
                normalize([alpha * hs[0], alpha * hs[1], hs[2].max(0.0)])
            }
            Lobe::Beckmann { m } => {
                // tan²θ_h = −m² ln(1 − u).
                let tan2 = -m * m * (1.0 - u[0]).max(1e-30).ln();
                let ct = 1.0 / (1.0 + tan2).sqrt();
                around_normal(ct, u[1])
            }
            Lobe::Phong { exponent } => {
                // cos θ_h = u^(1/(e + 1)).
                let ct = u[0].max(1e-30).powf(1.0 / (exponent + 1.0));
                around_normal(ct, u[1])
            }
        }
    }

    /// The solid-angle density of l = 2(v·h)h − v under [`Lobe::sample_h`], for
    /// h_z > 0 and v·h > 0.
    pub(super) fn pdf(&self, v: V3, h: V3, vh: f32) -> f32 {
        match *self {
            Lobe::Table => 0.0,
            Lobe::GgxVisible { alpha } => {
                // D(h) = α²/(π(α² h_z² + h_x² + h_y²)²);
                // p = G₁(v)·D/(4 v_z) = D/(2(v_z + sqrt(α²(v_x² + v_y²) + v_z²))).
                let a2 = alpha * alpha;
                let q = a2 * h[2] * h[2] + h[0] * h[0] + h[1] * h[1];
                let d = a2 / (PI * q * q);
                let lambda_root = (a2 * (v[0] * v[0] + v[1] * v[1]) + v[2] * v[2]).sqrt();
                d / (2.0 * (v[2] + lambda_root))
            }
            Lobe::Beckmann { m } => {
                // p(h) = exp(−tan²θ_h/m²)/(π m² cos³θ_h).
                let m2 = m * m;
                let tan2 = (h[0] * h[0] + h[1] * h[1]) / (h[2] * h[2]);
                let p_h = (-tan2 / m2).exp() / (PI * m2 * h[2] * h[2] * h[2]);
                p_h / (4.0 * vh)
            }
            Lobe::Phong { exponent } => {
                let p_h = (exponent + 1.0) / (2.0 * PI) * h[2].powf(exponent);
                p_h / (4.0 * vh)
            }
        }
    }
}

/// Whether an analytic term has a specular lobe (a nonzero specular albedo).
fn has_lobe(term: &AnalyticModel) -> bool {
    let nonzero = |rgb: &[f64; 3]| rgb.iter().any(|c| *c != 0.0);
    match term {
        AnalyticModel::Lambert { .. } => false,
        AnalyticModel::BlinnPhong { ks, .. }
        | AnalyticModel::CookTorrance { ks, .. }
        | AnalyticModel::Ggx { ks, .. }
        | AnalyticModel::Ward { ks, .. } => nonzero(ks),
        AnalyticModel::AshikhminShirley { rs, .. } => nonzero(rs),
        AnalyticModel::Lafortune { lobes, .. } => !lobes.is_empty(),
    }
}

/// The direction at cos θ = `ct` about n, at φ = 2π·`u_phi`.
fn around_normal(ct: f32, u_phi: f32) -> V3 {
    let st = (1.0 - ct * ct).max(0.0).sqrt();
    let phi = 2.0 * PI * u_phi;
    [st * phi.cos(), st * phi.sin(), ct]
}
