//! The OpenPBR approximation of a material, fitted by Elog (SPEC §10): the parameters
//! of [`super::eval`] that minimise the RMS of ln(1 + ρ̂ cos θ_i) − ln(1 + ρ cos θ_i)
//! over direction pairs below 80°, where ρ is what Specula renders (the material's
//! own BRDF) or, for a measurement alone, the measured values.
//!
//! The problem (residuals over a deterministic subsample) is apart from the solver
//! (Levenberg–Marquardt, central differences: `crate::least_squares`), as in
//! [`crate::analytic_fit`];
//! parameters are mapped from unbounded variables onto their ranges by logistic maps,
//! so every iterate is a valid surface. Four starts (dielectric and metal, rough and
//! smooth) are tried, then a coat is added to the best and kept only where it lowers
//! the error. Where the models agree the parameters are mapped, not fitted: a Lambert
//! material is an OpenPBR base of no specular weight, and a GGX lobe's α is
//! roughness², so its roughness is held at √α while the rest is fitted.

use std::time::Instant;

use levenberg_marquardt::LevenbergMarquardt;
use nalgebra::DVector;
use proto::{Interchange, InterchangeMapping, OpenPbrSurface};
use rayon::prelude::*;

use super::{MIN_ROUGHNESS, eval};
use crate::analytic::{AnalyticModel, Rgb};
use crate::fidelity::{ElogSamples, MAX_THETA_DEG};
use crate::geometry::{HalfDiff, Vec3};
use crate::isf::Stark;
use crate::least_squares::{Numeric, Residuals};
use crate::measurement::Measurement;
use crate::rng::SplitMix64;

/// Direction pairs the solver fits on.
const FIT_SAMPLES: usize = 2000;
/// Direction pairs the error against the material is measured on (other pairs).
const CHECK_SAMPLES: usize = 20_000;
/// The coat is kept only where it lowers the fit's error by this fraction.
const COAT_GAIN: f64 = 0.02;
/// The index of refraction of glTF's clearcoat (KHR_materials_clearcoat fixes it).
const COAT_IOR: f64 = 1.5;

/// What is approximated.
pub enum Source<'a> {
    /// A material: ρ(l, v) as Specula renders it, its measurement where it has one
    /// (whose directions are fitted on, and the error against which is reported) and
    /// its own Elog against that measurement.
    Material {
        brdf: &'a (dyn Fn(Vec3, Vec3) -> Rgb + Sync),
        measurement: Option<&'a Measurement>,
        own_elog: Option<f64>,
        hint: Hint,
    },
    /// A measurement alone: its data are the target.
    Measurement(&'a Measurement),
}

impl std::fmt::Debug for Source<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Material {
                measurement,
                own_elog,
                hint,
                ..
            } => f
                .debug_struct("Material")
                .field("measured", &measurement.is_some())
                .field("own_elog", own_elog)
                .field("hint", hint)
                .finish_non_exhaustive(),
            Source::Measurement(_) => f.write_str("Measurement"),
        }
    }
}

/// What the material's own model says about the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hint {
    /// Nothing: fit every parameter.
    None,
    /// A Lambert material ρ = kd/π: OpenPBR's base with no specular, exactly.
    Lambert(Rgb),
    /// One GGX lobe of this α: roughness √α, exactly.
    GgxAlpha(f64),
}

impl Hint {
    /// The hint of an analytic document's terms (a document of one term only).
    pub fn of_terms(terms: &[AnalyticModel]) -> Hint {
        match terms {
            [AnalyticModel::Lambert { kd }] if kd.iter().all(|&k| (0.0..=1.0).contains(&k)) => {
                Hint::Lambert(*kd)
            }
            [AnalyticModel::Ggx { alpha, .. }]
                if (MIN_ROUGHNESS * MIN_ROUGHNESS..=1.0).contains(alpha) =>
            {
                Hint::GgxAlpha(*alpha)
            }
            _ => Hint::None,
        }
    }

    /// The hint of a library document.
    pub fn of_document(doc: &proto::MaterialDocument) -> Hint {
        match doc {
            proto::MaterialDocument::Analytic(a) => crate::analytic_fit::models_of(a)
                .map(|t| Hint::of_terms(&t))
                .unwrap_or(Hint::None),
            proto::MaterialDocument::Isf(_) => Hint::None,
        }
    }
}

/// The OpenPBR approximation of `source`, with its errors.
pub fn approximate(source: &Source) -> Interchange {
    let started = Instant::now();
    let (fit_on, check_on, against, own_elog, hint) = match source {
        Source::Material {
            brdf,
            measurement,
            own_elog,
            hint,
        } => {
            let (fit_dirs, check_dirs, against) = match measurement {
                Some(m) => {
                    let all = ElogSamples::from_measurement(m);
                    (
                        all.subsample_of(FIT_SAMPLES, 1),
                        all.subsample_of(CHECK_SAMPLES, 2),
                        Some(all),
                    )
                }
                None => (generated(FIT_SAMPLES, 1), generated(CHECK_SAMPLES, 2), None),
            };
            (
                with_rho(fit_dirs, brdf),
                with_rho(check_dirs, brdf),
                against,
                *own_elog,
                *hint,
            )
        }
        Source::Measurement(m) => {
            let all = ElogSamples::from_measurement(m);
            (
                all.subsample_of(FIT_SAMPLES, 1),
                all.subsample_of(CHECK_SAMPLES, 2),
                Some(all),
                None,
                Hint::None,
            )
        }
    };
    let (surface, mapping) = match hint {
        Hint::Lambert(kd) => (
            OpenPbrSurface {
                base_color: kd,
                specular_weight: 0.0,
                ..Default::default()
            },
            InterchangeMapping::Exact,
        ),
        Hint::GgxAlpha(alpha) => (
            solve(&fit_on, Some(alpha.sqrt())),
            InterchangeMapping::ShapeExact,
        ),
        Hint::None => (solve(&fit_on, None), InterchangeMapping::Fitted),
    };
    let elog_of = |samples: &ElogSamples| {
        samples
            .elog_of_brdf(&|l, v| eval(&surface, l, v))
            .map(|e| e.overall)
    };
    let elog_to_material = elog_of(&check_on).unwrap_or(f64::NAN);
    let elog = against.as_ref().and_then(elog_of);
    Interchange {
        model: "open_pbr_surface".into(),
        surface,
        mapping,
        elog,
        material_elog: own_elog.or(match source {
            // A measurement is its own material: its Elog against itself is 0.
            Source::Measurement(_) => Some(0.0),
            Source::Material { .. } => None,
        }),
        elog_to_material,
        samples: fit_on.len(),
        fit_ms: started.elapsed().as_secs_f64() * 1e3,
    }
}

/// `dirs` with ρ replaced by `brdf`'s values there.
fn with_rho(mut dirs: ElogSamples, brdf: &(dyn Fn(Vec3, Vec3) -> Rgb + Sync)) -> ElogSamples {
    dirs.rho = dirs
        .dir_in
        .par_iter()
        .zip(&dirs.dir_out)
        .map(|(&l, &v)| brdf(l, v).map(|x| if x.is_finite() { x.max(0.0) } else { 0.0 }))
        .collect();
    dirs
}

/// `n` direction pairs below 80° for a material without a measurement, drawn in
/// Rusinkiewicz's angles with θ_h = (π/2)u² (dense near the mirror direction, where
/// MERL's own grid is dense) and θ_d, φ_d uniform; ρ is left for [`with_rho`].
fn generated(n: usize, seed: u64) -> ElogSamples {
    let cos_max = MAX_THETA_DEG.to_radians().cos();
    let mut rng = SplitMix64::new(seed ^ 0x1A7E_C4A9);
    let mut out = ElogSamples::default();
    while out.len() < n {
        let u = rng.uniform();
        let hd = HalfDiff {
            theta_h_rad: u * u * std::f64::consts::FRAC_PI_2,
            theta_d_rad: rng.uniform() * std::f64::consts::FRAC_PI_2,
            phi_d_rad: rng.uniform() * std::f64::consts::PI,
        };
        let (l, v) = hd.to_directions();
        if l.z <= cos_max || v.z <= cos_max {
            continue;
        }
        let st = Stark::from_directions(l, v);
        out.r.push(st.r.max(0.0));
        out.s.push(st.s.clamp(0.0, 1.0));
        out.cos_in.push(l.z);
        out.cos_out.push(v.z);
        out.dir_in.push(l);
        out.dir_out.push(v);
        out.rho.push([0.0; 3]);
    }
    out
}

/// Which parameters the solver moves.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// A roughness the material's model fixes (not a variable then).
    held_roughness: Option<f64>,
    coat: bool,
}

fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn logit(p: f64) -> f64 {
    let p = p.clamp(1e-4, 1.0 - 1e-4);
    (p / (1.0 - p)).ln()
}

/// Roughness ∈ [MIN_ROUGHNESS, 1], IOR ∈ [1, 3].
fn roughness_of(x: f64) -> f64 {
    MIN_ROUGHNESS + (1.0 - MIN_ROUGHNESS) * logistic(x)
}
fn roughness_var(r: f64) -> f64 {
    logit((r - MIN_ROUGHNESS) / (1.0 - MIN_ROUGHNESS))
}

impl Layout {
    fn surface(&self, x: &[f64]) -> OpenPbrSurface {
        let mut k = 0;
        let mut next = || {
            k += 1;
            x[k - 1]
        };
        let base_color = [logistic(next()), logistic(next()), logistic(next())];
        let base_metalness = logistic(next());
        let specular_roughness = match self.held_roughness {
            Some(r) => r,
            None => roughness_of(next()),
        };
        let specular_weight = logistic(next());
        let specular_color = [logistic(next()), logistic(next()), logistic(next())];
        let specular_ior = 1.0 + 2.0 * logistic(next());
        let (coat_weight, coat_roughness) = if self.coat {
            (logistic(next()), roughness_of(next()))
        } else {
            (0.0, 0.0)
        };
        OpenPbrSurface {
            base_weight: 1.0,
            base_color,
            base_metalness,
            specular_weight,
            specular_color,
            specular_roughness,
            specular_ior,
            coat_weight,
            coat_roughness,
            coat_ior: COAT_IOR,
        }
    }

    fn variables(&self, p: &OpenPbrSurface) -> Vec<f64> {
        let mut x: Vec<f64> = p.base_color.iter().map(|&c| logit(c)).collect();
        x.push(logit(p.base_metalness));
        if self.held_roughness.is_none() {
            x.push(roughness_var(p.specular_roughness));
        }
        x.push(logit(p.specular_weight));
        x.extend(p.specular_color.iter().map(|&c| logit(c)));
        x.push(logit((p.specular_ior - 1.0) / 2.0));
        if self.coat {
            x.push(logit(p.coat_weight));
            x.push(roughness_var(p.coat_roughness));
        }
        x
    }
}

struct Problem<'a> {
    samples: &'a ElogSamples,
    layout: Layout,
}

impl Residuals for Problem<'_> {
    /// ln(1 + ρ̂ cos θ_i) − ln(1 + ρ cos θ_i) per sample and channel (0 where unmeasured).
    fn residuals_at(&self, x: &[f64]) -> Vec<f64> {
        let p = self.layout.surface(x);
        let s = self.samples;
        let mut out = Vec::with_capacity(s.len() * 3);
        for k in 0..s.len() {
            let rho_hat = eval(&p, s.dir_in[k], s.dir_out[k]);
            for (c, &predicted) in rho_hat.iter().enumerate() {
                out.push(s.log_error(k, c, predicted).unwrap_or(0.0));
            }
        }
        out
    }
}

/// Sum of squared residuals of `p` on `samples` (the solver's cost, up to ½).
fn cost(samples: &ElogSamples, p: &OpenPbrSurface) -> f64 {
    samples
        .elog_of_brdf(&|l, v| eval(p, l, v))
        .map_or(f64::INFINITY, |e| e.overall)
}

/// LM from `start` under `layout`: the surface it ends on.
fn descend(samples: &ElogSamples, layout: Layout, start: &OpenPbrSurface) -> OpenPbrSurface {
    let problem = Numeric {
        problem: Problem { samples, layout },
        x: DVector::from_vec(layout.variables(start)),
    };
    // Elog is read to 3 or 4 digits: relative tolerances of 1e-7 are plenty.
    let (solved, _report) = LevenbergMarquardt::new()
        .with_ftol(1e-7)
        .with_xtol(1e-7)
        .with_patience(20)
        .minimize(problem);
    layout.surface(solved.x.as_slice())
}

/// Past this much wall time, no further start is tried (the best so far stands).
const TIME_BUDGET: std::time::Duration = std::time::Duration::from_secs(4);

/// The best surface for `samples` from four starts, then with a coat where it helps.
fn solve(samples: &ElogSamples, held_roughness: Option<f64>) -> OpenPbrSurface {
    let started = Instant::now();
    let layout = Layout {
        held_roughness,
        coat: false,
    };
    // The diffuse level a start begins from: the median ρ·π seen, per channel.
    let mut level = [0.5; 3];
    for (c, l) in level.iter_mut().enumerate() {
        let mut v: Vec<f64> = samples
            .rho
            .iter()
            .map(|r| r[c])
            .filter(|x| *x >= 0.0)
            .collect();
        if !v.is_empty() {
            let mid = v.len() / 2;
            v.select_nth_unstable_by(mid, f64::total_cmp);
            *l = (v[mid] * std::f64::consts::PI).clamp(0.01, 0.99);
        }
    }
    let mut starts = Vec::new();
    for metal in [false, true] {
        for rough in [0.15, 0.45] {
            starts.push(OpenPbrSurface {
                base_color: if metal { [0.8; 3] } else { level },
                base_metalness: if metal { 0.95 } else { 0.02 },
                specular_roughness: held_roughness.unwrap_or(rough),
                specular_weight: 0.9,
                specular_color: [0.9; 3],
                specular_ior: 1.5,
                ..Default::default()
            });
        }
    }
    let (mut best, mut best_cost) = (starts[0], f64::INFINITY);
    for (k, start) in starts.iter().enumerate() {
        if k > 0 && started.elapsed() > TIME_BUDGET {
            break;
        }
        let p = descend(samples, layout, start);
        let c = cost(samples, &p);
        if c < best_cost {
            (best, best_cost) = (p, c);
        }
    }
    let coated = Layout {
        coat: true,
        ..layout
    };
    for coat_roughness in [0.05, 0.2] {
        if started.elapsed() > TIME_BUDGET {
            break;
        }
        let start = OpenPbrSurface {
            coat_weight: 0.5,
            coat_roughness,
            coat_ior: COAT_IOR,
            ..best
        };
        let p = descend(samples, coated, &start);
        let c = cost(samples, &p);
        if c < best_cost * (1.0 - COAT_GAIN) {
            (best, best_cost) = (p, c);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A surface of the model itself is found again: Elog against it near 0.
    #[test]
    fn recovers_a_surface_of_its_own_model() {
        let truth = OpenPbrSurface {
            base_color: [0.6, 0.2, 0.1],
            specular_roughness: 0.3,
            specular_weight: 0.8,
            specular_color: [1.0; 3],
            specular_ior: 1.6,
            ..Default::default()
        };
        let brdf = move |l, v| eval(&truth, l, v);
        let got = approximate(&Source::Material {
            brdf: &brdf,
            measurement: None,
            own_elog: None,
            hint: Hint::None,
        });
        assert_eq!(got.mapping, InterchangeMapping::Fitted);
        assert!(got.elog_to_material < 2e-3, "{got:?}");
        assert!(
            (got.surface.specular_roughness - 0.3).abs() < 0.03,
            "{got:?}"
        );
        assert!(got.elog.is_none() && got.material_elog.is_none());
    }

    /// Lambert maps exactly; GGX holds its roughness at √α.
    #[test]
    fn analytic_models_map_where_they_agree() {
        let lambert = AnalyticModel::Lambert { kd: [0.8; 3] };
        let brdf = |l, v| crate::analytic::Brdf::eval(&lambert, l, v);
        let got = approximate(&Source::Material {
            brdf: &brdf,
            measurement: None,
            own_elog: None,
            hint: Hint::of_terms(std::slice::from_ref(&lambert)),
        });
        assert_eq!(got.mapping, InterchangeMapping::Exact);
        assert!(got.elog_to_material < 1e-12, "{got:?}");
        let ggx = AnalyticModel::Ggx {
            kd: [0.0; 3],
            ks: [1.0, 0.78, 0.34],
            alpha: 0.15,
            f0: 0.9,
        };
        let brdf = |l, v| crate::analytic::Brdf::eval(&ggx, l, v);
        let got = approximate(&Source::Material {
            brdf: &brdf,
            measurement: None,
            own_elog: None,
            hint: Hint::of_terms(std::slice::from_ref(&ggx)),
        });
        assert_eq!(got.mapping, InterchangeMapping::ShapeExact);
        assert!((got.surface.specular_roughness - 0.15f64.sqrt()).abs() < 1e-12);
        // A gold-coloured metal. What differs is Fresnel at grazing angles: glTF's metal
        // goes to white there, Specula's ks·Schlick(0.9) keeps the gold tint.
        assert!(got.surface.base_metalness > 0.8, "{got:?}");
        let [r, g, b] = got.surface.base_color;
        assert!(r > g && g > b, "{got:?}");
        assert!(got.elog_to_material < 0.05, "{got:?}");
    }
}
