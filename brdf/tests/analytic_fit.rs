//! Analytic fits of known materials: a GGX measurement is fitted by GGX and recovers its
//! generating parameters; every objective and the per-channel and two-lobe variants run
//! and report their ISF-space errors.

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf as _};
use brdf::analytic_fit::{AnalyticFitOptions, ModelKind, Objective, fit_analytic};
use brdf::merl::MerlBrdf;

fn param(fit: &brdf::analytic_fit::AnalyticFit, name: &str) -> Vec<f64> {
    fit.params
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no parameter {name}: {:?}", fit.params))
        .value
        .clone()
}

#[test]
fn a_ggx_measurement_gives_back_its_parameters() {
    let truth = AnalyticModel::Ggx {
        kd: [0.3, 0.2, 0.1],
        ks: [0.6, 0.6, 0.6],
        alpha: 0.2,
        f0: 0.8,
    };
    let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval(l, v)));
    let options = AnalyticFitOptions {
        max_samples: 6000,
        ..Default::default()
    };
    let fit = fit_analytic(&m, &options).expect("fit");
    let alpha = param(&fit, "alpha")[0];
    let kd = param(&fit, "kd");
    let ks = param(&fit, "ks");
    let f0 = param(&fit, "f0")[0];
    // Stated tolerance: α within 2 %, kd within 0.01, ks·f0 (the normal-incidence lobe
    // height) within 2 %.
    assert!((alpha - 0.2).abs() < 0.004, "alpha {alpha}");
    for c in 0..3 {
        assert!((kd[c] - [0.3, 0.2, 0.1][c]).abs() < 0.01, "kd {kd:?}");
        assert!((ks[c] * f0 - 0.48).abs() < 0.0096, "ks {ks:?} f0 {f0}");
    }
    assert!(fit.errors.iter().all(|e| e.e2 < 1e-4), "{:?}", fit.errors);
    assert!(fit.starts >= 2 && fit.wall_ms > 0.0 && fit.parameter_count == 8);
    assert!(
        fit.stopped_because.contains("converged") || fit.stopped_because == "exact",
        "{}",
        fit.stopped_because
    );
}

#[test]
fn every_variant_runs_and_reports_isf_errors() {
    let truth = AnalyticModel::CookTorrance {
        kd: [0.4, 0.1, 0.1],
        ks: [0.5; 3],
        roughness: 0.15,
        f0: 0.05,
    };
    let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval(l, v)));
    for (model, lobes, shared, objective) in [
        (ModelKind::Ggx, 2, true, Objective::Isf),
        (ModelKind::BlinnPhong, 1, false, Objective::NganCosine),
        (ModelKind::Ward, 1, true, Objective::Isf),
        (ModelKind::Lambert, 1, true, Objective::NganCosine),
        (ModelKind::CookTorrance, 1, true, Objective::NganCosine),
        (ModelKind::AshikhminShirley, 1, true, Objective::NganCosine),
    ] {
        let options = AnalyticFitOptions {
            model,
            lobes,
            shared_lobe: shared,
            objective,
            max_samples: 3000,
            ..Default::default()
        };
        let fit = fit_analytic(&m, &options).expect("fit");
        assert!(
            fit.errors
                .iter()
                .all(|e| e.e2.is_finite() && e.einf.is_finite()),
            "{model:?}"
        );
        if model == ModelKind::CookTorrance {
            // The generating model fits itself.
            assert!(fit.errors.iter().all(|e| e.e2 < 1e-3), "{:?}", fit.errors);
        }
        if model == ModelKind::Lambert {
            assert!(
                fit.errors.iter().all(|e| e.e2 > 1e-3),
                "a Lambertian cannot fit a highlight"
            );
        }
    }
    let bad = AnalyticFitOptions {
        lobes: 3,
        ..Default::default()
    };
    assert!(
        fit_analytic(&m, &bad)
            .expect_err("3 lobes")
            .to_string()
            .contains("lobes")
    );
}
