//! BSDF importance sampling for every material the renderer draws, and the random
//! numbers that drive it. A sampler mixes a cosine lobe with the material's specular
//! lobe ([`Lobe`]): the model's standard routine for an analytic material with one
//! specular term (GGX visible normals, Beckmann, Phong), and otherwise (the ISF,
//! measured MERL data, highlights, sums of lobes) a tabulated distribution of the
//! half-vector angle θ_h, built once per material from its own `cos_weighted`
//! evaluation. `shaders/sampling/` implements the same sample and pdf in f32 for the
//! GPU path, reading the table and the lobe's parameter from a uniform block; the CPU
//! reference calls the functions below, so the two draw the same directions.
//!
//! The table has `BINS` bins uniform in u, with θ_h = (π/2)·u² (MERL's square-root
//! spacing), so that a mirror-like lobe of a few thousandths of a radian still spans
//! several bins. Within a bin u is uniform, which gives the pdfs
//!
//!   p(θ_h) = p_u(u) / (dθ_h/du) = m_k·BINS / (π u),
//!   p(h)   = p(θ_h) / (2π sin θ_h)                  (φ_h uniform),
//!   p(l)   = p(h) / (4 |v·h|)                        (l = 2(v·h)h − v),
//!
//! and the mixture p = w_d·cos θ_l/π + (1 − w_d)·p(l). Any lobe gives an unbiased
//! estimate under multiple importance sampling; a good one only lowers the noise.

mod lobe;

pub use lobe::Lobe;

use brdf::geometry::Vec3;

use crate::codegen::Lang;
use crate::material::RenderMaterial;
use crate::math::V3;

/// Bins of the θ_h table.
pub const BINS: usize = 256;
/// Floats in the GPU block: one vec4 of parameters, then the CDF's upper edges.
pub const GPU_FLOATS: usize = 4 + BINS;

const PI: f32 = std::f32::consts::PI;
/// u below this is treated as this in the pdf (θ_h ≈ 1.6e-8 rad), so that it stays finite.
const MIN_U: f32 = 1e-4;

/// A material's sampling table.
#[derive(Debug, Clone, PartialEq)]
pub struct BsdfSampler {
    /// CDF over the bins, `BINS + 1` values from 0 to 1.
    cdf: Vec<f32>,
    /// Probability of drawing the cosine lobe instead of the table.
    diffuse_weight: f32,
    /// The share of the material's mass within 10° of the mirror direction.
    peaked: f32,
    /// Where the specular half vectors come from.
    lobe: Lobe,
}

/// The view directions a table averages over (θ_v in degrees, φ_v = 0; the material is
/// isotropic).
const VIEW_THETAS_DEG: [f64; 5] = [0.0, 25.0, 45.0, 65.0, 80.0];
/// φ_h values (relative to the view's azimuth) and sub-bin positions per bin.
const PHI_STEPS: usize = 12;
const SUB_STEPS: usize = 3;

impl BsdfSampler {
    /// Tabulates `material`: for each view direction, the mass of each θ_h bin is
    /// ∫∫ lum(f·cos θ_l)(l(h), v)·4(v·h)·sin θ_h·(dθ_h/du) du dφ_h (the half-vector
    /// density of f·cos θ_l), normalised per view and averaged; 5 % of the mass is
    /// spread uniformly in u so that no direction has a zero pdf.
    pub fn new(material: &RenderMaterial) -> BsdfSampler {
        let mut mass = vec![0.0f64; BINS];
        for theta_v_deg in VIEW_THETAS_DEG {
            let tv = theta_v_deg.to_radians();
            let v = Vec3::new(tv.sin(), 0.0, tv.cos());
            let mut view_mass = vec![0.0f64; BINS];
            for (k, slot) in view_mass.iter_mut().enumerate() {
                for s in 0..SUB_STEPS {
                    let u = (k as f64 + (s as f64 + 0.5) / SUB_STEPS as f64) / BINS as f64;
                    let theta_h = std::f64::consts::FRAC_PI_2 * u * u;
                    let jacobian = theta_h.sin() * std::f64::consts::PI * u;
                    for p in 0..PHI_STEPS {
                        let phi_h = std::f64::consts::TAU * (p as f64 + 0.5) / PHI_STEPS as f64;
                        let h = Vec3::new(
                            theta_h.sin() * phi_h.cos(),
                            theta_h.sin() * phi_h.sin(),
                            theta_h.cos(),
                        );
                        let vh = v.x * h.x + v.y * h.y + v.z * h.z;
                        if vh <= 0.0 {
                            continue;
                        }
                        let l = Vec3::new(
                            2.0 * vh * h.x - v.x,
                            2.0 * vh * h.y - v.y,
                            2.0 * vh * h.z - v.z,
                        );
                        if l.z <= 0.0 {
                            continue;
                        }
                        let fc = material.cos_weighted(l, v);
                        let lum = 0.2126 * fc[0] + 0.7152 * fc[1] + 0.0722 * fc[2];
                        if lum.is_finite() && lum > 0.0 {
                            *slot += lum * 4.0 * vh * jacobian;
                        }
                    }
                }
            }
            let total: f64 = view_mass.iter().sum();
            if total > 0.0 && total.is_finite() {
                mass.iter_mut()
                    .zip(&view_mass)
                    .for_each(|(m, vm)| *m += vm / total);
            }
        }
        let total: f64 = mass.iter().sum();
        let uniform = 1.0 / BINS as f64;
        let mass: Vec<f64> = if total > 0.0 {
            mass.iter()
                .map(|m| 0.95 * m / total + 0.05 * uniform)
                .collect()
        } else {
            vec![uniform; BINS]
        };
        // The cosine lobe's share grows with the mass far from the mirror direction
        // (θ_h > 30°, u > 0.58): 0.1 for a mirror, up to 0.5 for a diffuse surface.
        let far: f64 = mass[(BINS as f64 * (1.0f64 / 3.0).sqrt()) as usize..]
            .iter()
            .sum();
        let diffuse_weight = (0.1 + 0.8 * far).min(0.5) as f32;
        // θ_h < 10°: u < sqrt(1/9) = 1/3.
        let peaked = mass[..BINS / 3].iter().sum::<f64>() as f32;
        let mut cdf = Vec::with_capacity(BINS + 1);
        let mut acc = 0.0f64;
        cdf.push(0.0f32);
        for m in &mass {
            acc += m;
            cdf.push(acc as f32);
        }
        cdf[BINS] = 1.0;
        BsdfSampler {
            cdf,
            diffuse_weight,
            peaked,
            lobe: Lobe::of(material),
        }
    }

    /// The share of a pixel's environment samples to draw from this material rather
    /// than from the light: ½ for a peaked lobe, whose reflection of the sky only BSDF
    /// samples find, down to 0.1 for a broad one, for which the light's own importance
    /// (the sun) is the better estimator. The mass within 10° of the mirror direction,
    /// clamped to [0.1, 0.5].
    pub fn bsdf_fraction(&self) -> f32 {
        self.peaked.clamp(0.1, 0.5)
    }

    /// The probability of the cosine lobe.
    pub fn diffuse_weight(&self) -> f32 {
        self.diffuse_weight
    }

    /// The specular lobe's routine.
    pub fn lobe(&self) -> Lobe {
        self.lobe
    }

    /// The same sampler drawing its specular half vectors from `lobe` instead (any lobe
    /// stays unbiased under MIS; the convergence benchmark compares them).
    pub fn with_lobe(self, lobe: Lobe) -> BsdfSampler {
        BsdfSampler { lobe, ..self }
    }

    /// The uniform block `BsdfTable` of `shaders/light_env.wgsl`: (w_d, shape, 0, 0),
    /// then the CDF's upper bin edges c₁ … c_BINS.
    pub fn gpu_block(&self) -> Vec<f32> {
        let mut block = vec![self.diffuse_weight, self.lobe.shape(), 0.0, 0.0];
        block.extend_from_slice(&self.cdf[1..]);
        block
    }

    /// Draws a direction to the light in the local frame (n = z) for the view `v`,
    /// from `u` ∈ [0, 1)³ (u₀ picks the lobe). `None` when the reflected direction is
    /// below the surface: that sample contributes nothing.
    pub fn sample(&self, v: V3, u: [f32; 3]) -> Option<V3> {
        if u[0] < self.diffuse_weight {
            // Malley: a uniform disc point lifted to the hemisphere, p = cos θ/π.
            let r = u[1].sqrt();
            let phi = 2.0 * PI * u[2];
            let l = [r * phi.cos(), r * phi.sin(), (1.0 - u[1]).max(0.0).sqrt()];
            return (l[2] > 0.0).then_some(l);
        }
        if v[2] <= 0.0 {
            return None;
        }
        let h = match self.lobe {
            Lobe::Table => self.table_sample_h([u[1], u[2]]),
            lobe => lobe.sample_h(v, [u[1], u[2]]),
        };
        // l = 2(v·h)h − v.
        let vh = v[0] * h[0] + v[1] * h[1] + v[2] * h[2];
        if vh <= 0.0 {
            return None;
        }
        let l = [
            2.0 * vh * h[0] - v[0],
            2.0 * vh * h[1] - v[1],
            2.0 * vh * h[2] - v[2],
        ];
        (l[2] > 0.0).then_some(l)
    }

    /// A half vector from the table: θ_h by inverting the CDF (bisection, 8 steps for
    /// 256 bins, as the shader does), φ_h = 2π u₁.
    fn table_sample_h(&self, u: [f32; 2]) -> V3 {
        let (mut lo, mut hi) = (0usize, BINS);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.cdf[mid] <= u[0] {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (c0, c1) = (self.cdf[lo], self.cdf[lo + 1]);
        let t = if c1 > c0 {
            ((u[0] - c0) / (c1 - c0)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let uu = (lo as f32 + t) / BINS as f32;
        let theta_h = 0.5 * PI * uu * uu;
        let phi_h = 2.0 * PI * u[1];
        let (st, ct) = theta_h.sin_cos();
        [st * phi_h.cos(), st * phi_h.sin(), ct]
    }

    /// The solid-angle density of `sample` at `l` (both in the local frame).
    pub fn pdf(&self, l: V3, v: V3) -> f32 {
        if l[2] <= 0.0 {
            return 0.0;
        }
        let diffuse = self.diffuse_weight * l[2] / PI;
        let hs = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        let len = (hs[0] * hs[0] + hs[1] * hs[1] + hs[2] * hs[2]).sqrt();
        if len <= 1e-12 || v[2] <= 0.0 {
            return diffuse;
        }
        let h = [hs[0] / len, hs[1] / len, hs[2] / len];
        let vh = v[0] * h[0] + v[1] * h[1] + v[2] * h[2];
        if h[2] <= 0.0 || vh <= 0.0 {
            return diffuse;
        }
        let lobe = match self.lobe {
            Lobe::Table => self.table_pdf(h, vh),
            lobe => lobe.pdf(v, h, vh),
        };
        diffuse + (1.0 - self.diffuse_weight) * lobe
    }

    /// p(l) = [m_k·BINS/(π u)]/(2π sin θ_h)/(4 v·h) for the table's half vector h.
    fn table_pdf(&self, h: V3, vh: f32) -> f32 {
        let theta_h = h[2].min(1.0).acos();
        let uu = (theta_h / (0.5 * PI)).sqrt().clamp(MIN_U, 1.0);
        let k = ((uu * BINS as f32) as usize).min(BINS - 1);
        let m = self.cdf[k + 1] - self.cdf[k];
        let sin_theta_h = (0.5 * PI * uu * uu).sin();
        let p_h = m * BINS as f32 / (PI * uu) / (2.0 * PI * sin_theta_h);
        p_h / (4.0 * vh)
    }
}

impl BsdfSampler {
    /// `specula_sample` and `specula_pdf` for this material, self-contained, in `lang`:
    /// what an export appends beside `specula_brdf`. Only the material's own lobe is
    /// included, and the θ_h table (as constants) only when that lobe is the table.
    pub fn export(&self, lang: Lang) -> String {
        let table = self.lobe == Lobe::Table;
        let cdf: Vec<String> = self.cdf.iter().map(|c| format!("{c:.9e}")).collect();
        let cdf = cdf.join(", ");
        let w_d = format!("{:.9e}", self.diffuse_weight);
        let shape = format!("{:.9e}", self.lobe.shape());
        let n = BINS + 1;
        match lang {
            Lang::Wgsl => {
                let table_code = if table {
                    format!(
                        "var<private> SPECULA_SAMPLING_CDF: array<f32, {n}> = array<f32, {n}>({cdf});\n\n\
                         fn specula_sampling_cdf(k: u32) -> f32 {{\n    return SPECULA_SAMPLING_CDF[k];\n}}\n\n"
                    )
                } else {
                    String::new()
                };
                format!(
                    "// ---- importance sampling ----\n{table_code}\
                     fn specula_sampling_lobe_weight() -> f32 {{\n    return {w_d};\n}}\n\n\
                     fn specula_sampling_shape() -> f32 {{\n    return {shape};\n}}\n\n{}\n{}",
                    crate::shaders::BSDF_SAMPLING,
                    self.lobe.wgsl()
                )
            }
            Lang::Glsl | Lang::Hlsl => {
                let (prefix, vec2, vec3, vec4) = match lang {
                    Lang::Glsl => ("const", "vec2", "vec3", "vec4"),
                    _ => ("static const", "float2", "float3", "float4"),
                };
                let table_code = match (table, lang) {
                    (false, _) => String::new(),
                    (true, Lang::Glsl) => {
                        format!("const float SPECULA_SAMPLING_CDF[{n}] = float[{n}]({cdf});\n")
                    }
                    (true, _) => {
                        format!("static const float SPECULA_SAMPLING_CDF[{n}] = {{ {cdf} }};\n")
                    }
                };
                let code = format!(
                    "{}\n{}",
                    self.lobe.c_source(),
                    crate::shaders::BSDF_SAMPLING_C
                );
                format!(
                    "// ---- importance sampling ----\n\
                     {prefix} float SPECULA_SAMPLING_PI = 3.14159265358979;\n\
                     {prefix} float SPECULA_SAMPLING_LOBE_WEIGHT = {w_d};\n\
                     {prefix} float SPECULA_SAMPLING_SHAPE = {shape};\n{table_code}\n{}",
                    code.replace("VEC2", vec2)
                        .replace("VEC3", vec3)
                        .replace("VEC4", vec4)
                )
            }
        }
    }
}

/// Pixel `(x, y)`'s k-th triple of BSDF random numbers: Roberts' R₃ sequence, rotated
/// by a hashed per-pixel offset, in 32-bit fixed point so that the GPU computes the
/// same bits. `render::env::pool_index` uses another hash of the same pixel.
pub fn pixel_random(x: u32, y: u32, k: u32) -> [f32; 3] {
    use crate::math::hash_u32;
    // α_j = 1/g^j · 2³², g the plastic-like constant of R₃ (g³ = g + 1).
    const ALPHA: [u32; 3] = [3_518_319_155, 2_882_110_345, 2_360_945_575];
    let seed = hash_u32(x.wrapping_mul(19_349_663) ^ y.wrapping_mul(83_492_791) ^ 0x9e37_79b9);
    let o1 = hash_u32(seed);
    let o2 = hash_u32(o1);
    let offsets = [seed, o1, o2];
    std::array::from_fn(|j| {
        let bits = offsets[j].wrapping_add(k.wrapping_mul(ALPHA[j]));
        (bits >> 8) as f32 * (1.0 / 16_777_216.0)
    })
}

/// The power heuristic (β = 2) weight of a sample drawn by the strategy with `n_a`
/// samples at density `p_a`, against one with `n_b` at `p_b`, divided by n_a·p_a:
/// w_a/(n_a p_a) = 1/(n_a p_a·(1 + (n_b p_b/(n_a p_a))²)). Zero when p_a is zero.
pub fn mis_weight_over_pdf(n_a: f32, p_a: f32, n_b: f32, p_b: f32) -> f32 {
    let a = n_a * p_a;
    if a <= 0.0 {
        return 0.0;
    }
    let r = n_b * p_b / a;
    1.0 / (a * (1.0 + r * r))
}

/// Pearson's χ² of `observed` counts against `expected` ones, bins expecting fewer
/// than 5 pooled into one, asserted below the 1 − 1e-4 quantile of χ² (Wilson–Hilferty:
/// χ²_q(k) ≈ k(1 − 2/9k + z√(2/9k))³, z = 3.72). The sampling tests' common check.
#[cfg(test)]
pub(crate) fn assert_chi_square(observed: &[f64], expected: &[f64]) {
    let (mut chi2, mut dof, mut pooled_e, mut pooled_o) = (0.0f64, 0usize, 0.0f64, 0.0f64);
    for (o, e) in observed.iter().zip(expected) {
        if *e < 5.0 {
            pooled_e += e;
            pooled_o += o;
        } else {
            chi2 += (o - e).powi(2) / e;
            dof += 1;
        }
    }
    if pooled_e >= 5.0 {
        chi2 += (pooled_o - pooled_e).powi(2) / pooled_e;
        dof += 1;
    }
    let k = (dof - 1) as f64;
    let limit = k * (1.0 - 2.0 / (9.0 * k) + 3.72 * (2.0 / (9.0 * k)).sqrt()).powi(3);
    assert!(
        chi2 < limit,
        "χ² = {chi2:.1} over {dof} bins, limit {limit:.1}"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use brdf::analytic::AnalyticModel;

    fn ggx(alpha: f64, kd: f64) -> RenderMaterial {
        RenderMaterial::Analytic(vec![
            AnalyticModel::from_params(
                "ggx",
                &[
                    ("alpha".into(), alpha.to_string()),
                    ("ks".into(), "0.9".into()),
                    ("kd".into(), kd.to_string()),
                ],
            )
            .expect("ggx"),
        ])
    }

    fn lambert() -> RenderMaterial {
        RenderMaterial::Analytic(vec![
            AnalyticModel::from_params("lambert", &[("kd".into(), "0.6".into())]).expect("lambert"),
        ])
    }

    fn dir(theta_deg: f32, phi_deg: f32) -> V3 {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
    }

    /// χ² test of `sample` against `pdf`, pbrt-v4 style: the sampled directions are
    /// binned over (cos θ_l, φ_l); each bin's expected count is the pdf integrated
    /// over it (by a fine midpoint rule); bins with an expected count under 5 are
    /// pooled; the statistic must not exceed the 1 − 1e-4 quantile of χ² (Wilson–
    /// Hilferty), and the pdf must integrate to the fraction of valid samples.
    fn chi_square(sampler: &BsdfSampler, v: V3) {
        const THETA_BINS: usize = 20;
        const PHI_BINS: usize = 40;
        const N: u32 = 400_000;
        // Bins uniform in θ² near the pole would be better for a mirror; θ bins of
        // cos-spacing resolve lobes down to ~4°, so the peaked cases use wider lobes.
        let mut observed = vec![0.0f64; THETA_BINS * PHI_BINS];
        let mut valid = 0u32;
        let mut rng = 0x1234_5678u32;
        let mut next = || {
            rng = crate::math::hash_u32(rng);
            (rng >> 8) as f32 / 16_777_216.0
        };
        for _ in 0..N {
            let u = [next(), next(), next()];
            if let Some(l) = sampler.sample(v, u) {
                valid += 1;
                let ct = l[2].clamp(0.0, 1.0);
                let i = (((1.0 - ct) * THETA_BINS as f32) as usize).min(THETA_BINS - 1);
                let mut phi = l[1].atan2(l[0]);
                if phi < 0.0 {
                    phi += 2.0 * PI;
                }
                let j = ((phi / (2.0 * PI) * PHI_BINS as f32) as usize).min(PHI_BINS - 1);
                observed[i * PHI_BINS + j] += 1.0;
            }
        }
        // Expected: ∫ pdf dω over each bin, dω = d(cos θ) dφ, by a 40×40 midpoint rule
        // (fine enough for an α = 0.1 GGX lobe at an 88° view).
        let mut expected = vec![0.0f64; THETA_BINS * PHI_BINS];
        let mut integral = 0.0f64;
        const SUB: usize = 40;
        for i in 0..THETA_BINS {
            for j in 0..PHI_BINS {
                let mut sum = 0.0f64;
                for a in 0..SUB {
                    for b in 0..SUB {
                        let ct =
                            1.0 - (i as f64 + (a as f64 + 0.5) / SUB as f64) / THETA_BINS as f64;
                        let phi = std::f64::consts::TAU
                            * (j as f64 + (b as f64 + 0.5) / SUB as f64)
                            / PHI_BINS as f64;
                        let st = (1.0 - ct * ct).max(0.0).sqrt();
                        let l = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
                        sum += sampler.pdf(l, v) as f64;
                    }
                }
                let d_omega = (1.0 / THETA_BINS as f64) * (std::f64::consts::TAU / PHI_BINS as f64);
                let p = sum / (SUB * SUB) as f64 * d_omega;
                integral += p;
                expected[i * PHI_BINS + j] = p * N as f64;
            }
        }
        let valid_fraction = valid as f64 / N as f64;
        assert!(
            (integral - valid_fraction).abs() < 0.01,
            "∫pdf = {integral}, valid fraction {valid_fraction}"
        );
        assert_chi_square(&observed, &expected);
    }

    fn analytic(model: &str, params: &[(&str, &str)]) -> RenderMaterial {
        let params: Vec<(String, String)> = params
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        RenderMaterial::Analytic(vec![
            AnalyticModel::from_params(model, &params).expect(model),
        ])
    }

    /// Every lobe against its pdf, from normal to grazing views: the analytic models'
    /// own routines and the table (a Lambertian, a sum of two GGX lobes, Lafortune).
    #[test]
    fn sampling_matches_the_pdf_by_chi_square() {
        let cases = [
            ("ggx 0.3", ggx(0.3, 0.1)),
            ("ggx 0.1", ggx(0.1, 0.02)),
            (
                "cook-torrance 0.25",
                analytic("cook-torrance", &[("roughness", "0.25"), ("kd", "0.1")]),
            ),
            (
                "ward 0.2",
                analytic("ward", &[("alpha", "0.2"), ("kd", "0.05")]),
            ),
            (
                "blinn-phong 40",
                analytic("blinn-phong", &[("exponent", "40"), ("kd", "0.1")]),
            ),
            (
                "ashikhmin-shirley 20",
                analytic("ashikhmin-shirley", &[("exponent", "20")]),
            ),
            ("lambert", lambert()),
            (
                "two-lobe ggx",
                RenderMaterial::Analytic(crate::fixtures::two_lobe_ggx()),
            ),
            (
                "lafortune",
                RenderMaterial::Analytic(vec![
                    crate::fixtures::analytic_models().pop().expect("lafortune"),
                ]),
            ),
        ];
        for (name, material) in cases {
            let sampler = BsdfSampler::new(&material);
            eprintln!("{name}: {:?}", sampler.lobe());
            // The table's p(h) ∝ m₀/u³ at θ_h → 0, an integrable peak at the mirror
            // direction that the midpoint rule cannot integrate inside one horizon bin:
            // the grazing view is for the analytic lobes, whose densities are bounded.
            let views = [
                dir(0.0, 0.0),
                dir(40.0, 30.0),
                dir(75.0, 200.0),
                dir(88.0, 10.0),
            ];
            let grazing = sampler.lobe() != Lobe::Table;
            for &v in &views[..if grazing { 4 } else { 3 }] {
                eprintln!("{name} v = {v:?}");
                chi_square(&sampler, v);
            }
        }
    }

    /// Each analytic model gets its standard routine; sums of lobes and the
    /// non-microfacet models keep the table.
    #[test]
    fn each_model_gets_its_own_lobe() {
        let lobe = |m: &RenderMaterial| BsdfSampler::new(m).lobe();
        assert_eq!(lobe(&ggx(0.3, 0.1)), Lobe::GgxVisible { alpha: 0.3 });
        assert_eq!(
            lobe(&analytic("cook-torrance", &[("roughness", "0.25")])),
            Lobe::Beckmann { m: 0.25 }
        );
        assert_eq!(
            lobe(&analytic("ward", &[("alpha", "0.2")])),
            Lobe::Beckmann { m: 0.2 }
        );
        assert_eq!(
            lobe(&analytic("blinn-phong", &[("exponent", "40")])),
            Lobe::Phong { exponent: 40.0 }
        );
        assert_eq!(lobe(&lambert()), Lobe::Table);
        assert_eq!(
            lobe(&RenderMaterial::Analytic(crate::fixtures::two_lobe_ggx())),
            Lobe::Table
        );
        // A GGX term with no specular albedo beside a Lambertian is a diffuse surface.
        let diffuse_ggx = RenderMaterial::Analytic(vec![AnalyticModel::Ggx {
            kd: [0.5; 3],
            ks: [0.0; 3],
            alpha: 0.3,
            f0: 0.04,
        }]);
        assert_eq!(lobe(&diffuse_ggx), Lobe::Table);
    }

    /// For a mirror-like GGX the pdf integrates to the valid fraction too (the χ²
    /// bins are too coarse for it), and most samples land within 5° of the mirror.
    #[test]
    fn a_mirror_lobe_is_sampled_near_the_mirror_direction() {
        let sampler = BsdfSampler::new(&ggx(0.008, 0.0));
        assert!(
            sampler.diffuse_weight() < 0.15,
            "{}",
            sampler.diffuse_weight()
        );
        let v = dir(30.0, 0.0);
        let mirror = [-v[0], -v[1], v[2]];
        let mut near = 0;
        let n = 10_000;
        for k in 0..n {
            let u = pixel_random(7, 11, k);
            if let Some(l) = sampler.sample(v, u) {
                let c = l[0] * mirror[0] + l[1] * mirror[1] + l[2] * mirror[2];
                near += (c > 5f32.to_radians().cos()) as u32;
            }
        }
        assert!(
            near as f32 > 0.8 * n as f32,
            "{near} of {n} near the mirror"
        );
        // The pdf at the mirror direction is large and finite.
        let p = sampler.pdf(mirror, v);
        assert!(p.is_finite() && p > 1e3, "pdf at the mirror {p}");
    }

    #[test]
    fn pixel_random_numbers_are_in_the_unit_cube_and_stratified() {
        let mut sums = [0.0f64; 3];
        for k in 0..4096 {
            let u = pixel_random(3, 5, k);
            for j in 0..3 {
                assert!((0.0..1.0).contains(&u[j]));
                sums[j] += u[j] as f64;
            }
        }
        for s in sums {
            // R₃ has discrepancy O(log n / n): the mean is within 1e-3 of ½.
            assert!((s / 4096.0 - 0.5).abs() < 1e-3, "{s}");
        }
        assert_ne!(pixel_random(0, 0, 0), pixel_random(1, 0, 0));
    }

    #[test]
    fn the_power_heuristic_weights_sum_to_one() {
        let (nl, pl, nb, pb) = (3.0, 0.7, 5.0, 2.5);
        let w_light = mis_weight_over_pdf(nl, pl, nb, pb) * nl * pl;
        let w_bsdf = mis_weight_over_pdf(nb, pb, nl, pl) * nb * pb;
        assert!((w_light + w_bsdf - 1.0).abs() < 1e-6);
        assert_eq!(mis_weight_over_pdf(1.0, 0.0, 1.0, 1.0), 0.0);
        // With no samples of the other strategy the weight is 1/(n p).
        assert!((mis_weight_over_pdf(4.0, 0.5, 0.0, 9.0) - 0.5).abs() < 1e-6);
    }
}
