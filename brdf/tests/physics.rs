//! The analytic reference BRDFs tested as pbrt tests its BxDFs: reciprocity, energy
//! conservation by quadrature, and the MERL round trip returning the model.

use brdf::analytic::{AnalyticModel, Brdf, LafortuneLobe};
use brdf::geometry::Vec3;
use brdf::merl::{self, MerlBrdf};
use brdf::rng::SplitMix64;

fn models() -> Vec<AnalyticModel> {
    vec![
        AnalyticModel::Lambert {
            kd: [0.9, 0.5, 0.1],
        },
        AnalyticModel::BlinnPhong {
            kd: [0.3; 3],
            ks: [0.7; 3],
            exponent: 50.0,
            f0: 0.04,
        },
        AnalyticModel::CookTorrance {
            kd: [0.3; 3],
            ks: [0.7; 3],
            roughness: 0.3,
            f0: 0.04,
        },
        AnalyticModel::Ggx {
            kd: [0.2; 3],
            ks: [0.8; 3],
            alpha: 0.3,
            f0: 1.0,
        },
        AnalyticModel::AshikhminShirley {
            rd: [0.5; 3],
            rs: [0.5; 3],
            exponent: 50.0,
        },
        AnalyticModel::Ward {
            kd: [0.3; 3],
            ks: [0.7; 3],
            alpha: 0.3,
        },
        AnalyticModel::Lafortune {
            kd: [0.2; 3],
            lobes: vec![
                // Weights (n + 2)/(2π)·k keep each lobe's albedo below k.
                LafortuneLobe {
                    c_xy: -1.0,
                    c_z: 1.0,
                    exponent: 20.0,
                    weight: [22.0 / std::f64::consts::TAU * 0.4; 3],
                },
                LafortuneLobe {
                    c_xy: 1.0,
                    c_z: 1.0,
                    exponent: 10.0,
                    weight: [12.0 / std::f64::consts::TAU * 0.3; 3],
                },
            ],
        },
    ]
}

fn random_dir(rng: &mut SplitMix64) -> Vec3 {
    Vec3::from_spherical(rng.uniform() * 1.55, rng.uniform() * std::f64::consts::TAU)
}

#[test]
fn every_model_is_reciprocal_and_nonnegative() {
    let mut rng = SplitMix64::new(7);
    for model in models() {
        for _ in 0..2000 {
            let (l, v) = (random_dir(&mut rng), random_dir(&mut rng));
            let a = model.eval(l, v);
            let b = model.eval(v, l);
            for c in 0..3 {
                assert!(a[c] >= 0.0 && a[c].is_finite(), "{model:?}: {a:?}");
                assert!(
                    (a[c] - b[c]).abs() <= 1e-9 * a[c].abs().max(1.0),
                    "{}: {a:?} vs {b:?}",
                    model.name()
                );
            }
        }
    }
}

/// ∫ ρ(l, v) cos θ_v dω_v by midpoint quadrature in (θ_v, φ_v).
fn albedo(model: &AnalyticModel, l: Vec3) -> [f64; 3] {
    let (nt, np) = (300, 600);
    let (dt, dp) = (
        std::f64::consts::FRAC_PI_2 / nt as f64,
        std::f64::consts::TAU / np as f64,
    );
    let mut sum = [0.0; 3];
    for i in 0..nt {
        let theta = (i as f64 + 0.5) * dt;
        for j in 0..np {
            let v = Vec3::from_spherical(theta, (j as f64 + 0.5) * dp);
            let rho = model.eval(l, v);
            let w = theta.cos() * theta.sin() * dt * dp;
            for c in 0..3 {
                sum[c] += rho[c] * w;
            }
        }
    }
    sum
}

#[test]
fn every_model_conserves_energy() {
    for model in models() {
        for theta_deg in [0.0f64, 30.0, 60.0, 80.0] {
            let l = Vec3::from_spherical(theta_deg.to_radians(), 0.3);
            let a = albedo(&model, l);
            for value in a {
                assert!(
                    value <= 1.01,
                    "{} at theta_l = {theta_deg}: albedo {a:?}",
                    model.name()
                );
            }
        }
    }
    // Lambert's albedo is exactly kd.
    let a = albedo(
        &AnalyticModel::Lambert { kd: [0.5; 3] },
        Vec3::new(0.0, 0.0, 1.0),
    );
    assert!((a[0] - 0.5).abs() < 1e-3, "{a:?}");
}

#[test]
fn merl_round_trip_returns_the_model() {
    let mut rng = SplitMix64::new(11);
    for model in models() {
        let table = MerlBrdf::tabulate(|l, v| model.eval(l, v));
        let mut bytes = Vec::new();
        table.write(&mut bytes).expect("write");
        let back = MerlBrdf::read(bytes.as_slice()).expect("read");
        for _ in 0..500 {
            let idx = (rng.next_u64() % merl::SAMPLES as u64) as usize;
            let (i, j, k) = merl::unindex(idx);
            let (l, v) = merl::bin_angles(i, j, k).to_directions();
            if l.z <= 0.0 || v.z <= 0.0 {
                assert_eq!(back.value(0, idx), None);
                continue;
            }
            let want = model.eval(l, v);
            let got = back.eval(l, v);
            for c in 0..3 {
                assert!(
                    (want[c] - got[c]).abs() <= 1e-12 * want[c].abs().max(1e-300),
                    "{}: {want:?} {got:?}",
                    model.name()
                );
            }
        }
    }
}

#[test]
fn params_are_validated_by_name() {
    let p = |k: &str, v: &str| vec![(k.to_string(), v.to_string())];
    assert!(AnalyticModel::from_params("ggx", &p("alpha", "0.01")).is_ok());
    let err = AnalyticModel::from_params("ggx", &p("alpha", "-1"))
        .expect_err("must be rejected")
        .to_string();
    assert!(err.contains("alpha"), "{err}");
    let err = AnalyticModel::from_params("ggx", &p("exponent", "3"))
        .expect_err("must be rejected")
        .to_string();
    assert!(
        err.contains("exponent") && err.contains("not a parameter"),
        "{err}"
    );
    let err = AnalyticModel::from_params("glass", &[])
        .expect_err("must be rejected")
        .to_string();
    assert!(err.contains("unknown model"), "{err}");
    let err = AnalyticModel::from_params("lambert", &p("kd", "0.1,0.2"))
        .expect_err("must be rejected")
        .to_string();
    assert!(err.contains("three"), "{err}");
}
