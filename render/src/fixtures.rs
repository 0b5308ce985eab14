//! Materials generated for tests and benchmarks (never committed as files): ISF models of
//! every form and basis with reproducible pseudo-random coefficients and pole-free
//! denominators, a fitted ISF model of a GGX measurement, and the analytic references.

use brdf::analytic::{AnalyticModel, Brdf as _, LafortuneLobe};
use brdf::basis::{self, Basis};
use brdf::merl::MerlBrdf;
use brdf::model::{ChannelSigma, IsfModel, LogCorrection, QuadBezier, Rational1, Rational2};
use brdf::rng::SplitMix64;
use proto::Form;

fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

/// A denominator that stays ≥ 1 on [0, 1] (or the triangle) in every basis: a constant 2
/// (Bernstein: all coefficients in [1.5, 2], a convex combination) plus small terms.
fn denominator(rng: &mut SplitMix64, basis: Basis, count: usize) -> Vec<f64> {
    (0..count)
        .map(|k| match basis {
            Basis::Bernstein => uniform(rng, 1.5, 2.0),
            _ if k == 0 => 2.0,
            _ => uniform(rng, -0.8, 0.8) / count as f64,
        })
        .collect()
}

fn numerator(rng: &mut SplitMix64, count: usize) -> Vec<f64> {
    (0..count).map(|_| uniform(rng, -1.0, 1.0)).collect()
}

/// An ISF model whose numbers mean nothing physically but exercise every code path.
pub fn random_isf(form: Form, basis: Basis, seed: u64) -> IsfModel {
    let mut rng = SplitMix64::new(seed);
    let channels: [ChannelSigma; 3] = std::array::from_fn(|c| match form {
        Form::Curves => {
            let mut curve = |m: usize, n: usize, kappa: f64| Rational1 {
                basis,
                numerator: numerator(&mut rng, m + 1),
                denominator: denominator(&mut rng, basis, n + 1),
                kappa,
            };
            ChannelSigma::Curves {
                sigma00: 0.5 + 0.1 * c as f64,
                r_curve: curve(3 + c, 1 + c % 2, 1.0),
                s_curve: curve(4, 2, 0.05 + 0.1 * c as f64),
                // A Lambertian base on one channel: both code paths (with and without).
                diffuse_per_sr: if c == 1 { 0.07 } else { 0.0 },
            }
        }
        Form::Bezier => {
            let sigma00 = 0.5 + 0.1 * c as f64;
            let mut curve = || QuadBezier {
                y0: sigma00,
                control: [uniform(&mut rng, 0.0, 1.0), uniform(&mut rng, 0.0, 1.0)],
                weight: uniform(&mut rng, 0.2, 5.0),
            };
            ChannelSigma::Bezier {
                sigma00,
                r_curve: curve(),
                s_curve: curve(),
                diffuse_per_sr: if c == 2 { 0.05 } else { 0.0 },
            }
        }
        // Analytic is not an ISF form: a surface stands in.
        Form::Surface | Form::Analytic => {
            let (m, n) = (3 + c as u32 % 2, 2);
            ChannelSigma::Surface(Rational2 {
                basis,
                num_degree: m,
                den_degree: n,
                numerator: numerator(&mut rng, basis::count_2d(m)),
                denominator: denominator(&mut rng, basis, basis::count_2d(n)),
            })
        }
    });
    // A correction on the red channel only: both code paths (with and without).
    let degree = 3;
    let coefficients = (0..basis::count_2d(degree))
        .map(|_| uniform(&mut rng, -0.15, 0.15))
        .collect();
    IsfModel {
        corrections: [Some(LogCorrection::new(degree, coefficients)), None, None],
        form,
        basis,
        epsilon: 0.02,
        channels,
    }
}

/// The analytic models with typical parameters, one of each kind.
/// A two-lobe GGX, as a two-lobe analytic fit gives it: a broad lobe carrying the
/// diffuse term and a sharp one.
pub fn two_lobe_ggx() -> Vec<AnalyticModel> {
    vec![
        AnalyticModel::Ggx {
            kd: [0.2, 0.1, 0.05],
            ks: [0.3; 3],
            alpha: 0.3,
            f0: 0.04,
        },
        AnalyticModel::Ggx {
            kd: [0.0; 3],
            ks: [0.8; 3],
            alpha: 0.05,
            f0: 0.5,
        },
    ]
}

pub fn analytic_models() -> Vec<AnalyticModel> {
    vec![
        AnalyticModel::Lambert {
            kd: [0.8, 0.5, 0.3],
        },
        AnalyticModel::BlinnPhong {
            kd: [0.2, 0.1, 0.1],
            ks: [0.5; 3],
            exponent: 80.0,
            f0: 0.04,
        },
        AnalyticModel::CookTorrance {
            kd: [0.5, 0.05, 0.05],
            ks: [0.4; 3],
            roughness: 0.15,
            f0: 0.04,
        },
        AnalyticModel::Ggx {
            kd: [0.02; 3],
            ks: [1.0, 0.78, 0.34],
            alpha: 0.2,
            f0: 0.9,
        },
        AnalyticModel::AshikhminShirley {
            rd: [0.3, 0.4, 0.5],
            rs: [0.1, 0.2, 0.3],
            exponent: 60.0,
        },
        AnalyticModel::Ward {
            kd: [0.1; 3],
            ks: [0.3; 3],
            alpha: 0.15,
        },
        AnalyticModel::Lafortune {
            kd: [0.2; 3],
            lobes: vec![
                LafortuneLobe {
                    c_xy: -1.0,
                    c_z: 1.0,
                    exponent: 20.0,
                    weight: [0.8, 0.8, 0.8],
                },
                LafortuneLobe {
                    c_xy: 0.6,
                    c_z: 0.6,
                    exponent: 5.0,
                    weight: [0.3, 0.1, 0.1],
                },
            ],
        },
    ]
}

/// The GGX reference the fitted fixture comes from.
pub fn ggx_reference() -> AnalyticModel {
    AnalyticModel::Ggx {
        kd: [0.05, 0.05, 0.08],
        ks: [1.0, 0.78, 0.34],
        alpha: 0.2,
        f0: 0.9,
    }
}

/// A MERL table of [`ggx_reference`].
pub fn ggx_measurement() -> MerlBrdf {
    let model = ggx_reference();
    MerlBrdf::tabulate(|l, v| model.eval(l, v))
}

/// An ISF curves fit of [`ggx_measurement`] at 5 coefficients per curve.
pub fn fitted_ggx(merl: &MerlBrdf) -> IsfModel {
    let options = brdf::fit::FitOptions {
        coefficients: 5,
        ..Default::default()
    };
    let no_progress = |_: &brdf::fit::FitEvent| std::ops::ControlFlow::Continue(());
    let measurement = brdf::Measurement::Merl(merl.clone());
    match brdf::fit::fit_measurement(&measurement, &options, &no_progress) {
        Ok((_, out)) => out.model,
        Err(e) => panic!("the GGX fixture must fit: {e}"),
    }
}

/// The preset sphere under the procedural sky, `size_px` square, in the GGX reference
/// material, prepared for either renderer.
pub fn sphere_under_the_sky(size_px: u32) -> crate::PreparedScene {
    let material = std::sync::Arc::new(crate::RenderMaterial::Analytic(vec![ggx_reference()]));
    let scene = crate::scene::preset(
        proto::ScenePreset::Sphere,
        proto::LightPreset::Env,
        size_px,
        proto::MaterialRef::Library {
            id: "m".into(),
            version: None,
        },
    )
    .expect("the sphere preset exists");
    crate::prepare(
        &scene,
        &crate::SingleMaterial(material),
        crate::FileAccess::Denied,
    )
    .expect("the sphere preset prepares")
}
