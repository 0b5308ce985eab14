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
        fit.stopped_because.is_converged(),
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

#[test]
fn the_analytic_document_round_trips_and_evaluates_like_the_fit() {
    let truth = AnalyticModel::Ward {
        kd: [0.2, 0.3, 0.4],
        ks: [0.1, 0.1, 0.1],
        alpha: 0.25,
    };
    let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval(l, v)));
    for (lobes, shared_lobe) in [(1, true), (2, true), (1, false)] {
        let options = AnalyticFitOptions {
            model: ModelKind::Ward,
            lobes,
            shared_lobe,
            max_samples: 2000,
            ..Default::default()
        };
        let fit = fit_analytic(&m, &options).expect("fit");
        let source = brdf::fit::Source {
            sha256: "ab".repeat(32),
            format: "merl_binary".into(),
            name: Some("ward.binary".into()),
            conversion: None,
        };
        let doc = fit
            .material(Some("ward".into()), &source, &options)
            .expect("document");
        let text = serde_json::to_string(&proto::MaterialDocument::from(doc.clone())).unwrap();
        let back: proto::MaterialDocument = serde_json::from_str(&text).unwrap();
        assert_eq!(back.form(), proto::Form::Analytic);
        let proto::MaterialDocument::Analytic(back) = back else {
            panic!("read back as ISF: {text}")
        };
        assert_eq!(*back, doc);
        let terms = brdf::analytic_fit::models_of(&back).expect("valid document");
        assert_eq!(terms.len(), fit.lobes.len());
        let (l, v) = (
            brdf::geometry::Vec3::new(0.3, 0.1, 0.95).normalized(),
            brdf::geometry::Vec3::new(-0.2, 0.0, 0.98).normalized(),
        );
        let mut sum = [0.0; 3];
        for t in &terms {
            let r = t.eval(l, v);
            (0..3).for_each(|c| sum[c] += r[c]);
        }
        let want = fit.eval(l, v);
        for c in 0..3 {
            assert!((sum[c] - want[c]).abs() <= 1e-12 * want[c].abs().max(1.0));
        }
        assert_eq!(back.provenance.parameters as usize, fit.parameter_count);
        assert_eq!(back.provenance.errors.len(), 3);
    }
}

#[test]
fn an_analytic_document_with_a_missing_or_foreign_parameter_is_refused_by_name() {
    let mut params = std::collections::BTreeMap::new();
    params.insert("kd".to_string(), proto::ParamValue::Rgb([0.1; 3]));
    params.insert("ks".to_string(), proto::ParamValue::Rgb([0.5; 3]));
    params.insert("f0".to_string(), proto::ParamValue::Scalar(0.04));
    let err = AnalyticModel::from_doc_params("ggx", &params).unwrap_err();
    assert!(err.to_string().contains("alpha"), "{err}");
    params.insert("alpha".to_string(), proto::ParamValue::Scalar(0.2));
    assert!(AnalyticModel::from_doc_params("ggx", &params).is_ok());
    params.insert("roughness".to_string(), proto::ParamValue::Scalar(0.2));
    let err = AnalyticModel::from_doc_params("ggx", &params).unwrap_err();
    assert!(err.to_string().contains("roughness"), "{err}");
    params.remove("roughness");
    params.insert("alpha".to_string(), proto::ParamValue::Scalar(-1.0));
    assert!(AnalyticModel::from_doc_params("ggx", &params).is_err());
}

#[test]
fn lafortune_fits_recover_forward_and_retro_reflective_lobes() {
    use brdf::analytic::LafortuneLobe;
    // The fit's (c_xy, c_z) has max(|c_xy|, c_z) = 1 (its scale is the weight's), so
    // the test checks the exponent, the lobe axis c_z/|c_xy| and the error.
    for (c_xy, lobes) in [(-0.7, 1), (0.6, 1)] {
        let truth = AnalyticModel::Lafortune {
            kd: [0.1, 0.15, 0.2],
            lobes: vec![LafortuneLobe {
                c_xy,
                c_z: 0.65,
                exponent: 30.0,
                weight: [0.6, 0.5, 0.4],
            }],
        };
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval(l, v)));
        let options = AnalyticFitOptions {
            model: ModelKind::Lafortune,
            lobes,
            max_samples: 4000,
            ..Default::default()
        };
        let fit = fit_analytic(&m, &options).expect("fit");
        let (fx, fz, n) = (
            param(&fit, "c_xy")[0],
            param(&fit, "c_z")[0],
            param(&fit, "exponent")[0],
        );
        assert!((n - 30.0).abs() < 1.5, "exponent {n} ({c_xy})");
        assert!(fx.signum() == c_xy.signum(), "lobe direction {fx} ({c_xy})");
        let axis = fz / fx.abs();
        assert!(
            (axis - 0.65 / c_xy.abs()).abs() < 0.02,
            "axis {axis} ({c_xy})"
        );
        assert!(fit.errors.iter().all(|e| e.e2 < 1e-4), "{:?}", fit.errors);
        assert_eq!(fit.parameter_count, 3 + 3 + 2);
        // Its document round-trips term for term.
        let source = brdf::fit::Source {
            sha256: "cd".repeat(32),
            format: "merl_binary".into(),
            name: None,
            conversion: None,
        };
        let doc = fit.material(None, &source, &options).expect("document");
        assert_eq!(
            doc.lobes[0].keys().collect::<Vec<_>>(),
            ["c_xy", "c_z", "exponent", "kd", "weight"]
        );
        let terms = brdf::analytic_fit::models_of(&doc).expect("valid");
        assert_eq!(terms, fit.lobes);
    }
}

#[test]
fn ggx_recovers_alpha_from_mirror_like_to_rough() {
    // The baseline must not fail on its own family: α within 10 % from 0.005 to 1.
    for alpha in [0.005, 0.02, 0.1, 0.4, 1.0] {
        let truth = AnalyticModel::Ggx {
            kd: [0.05, 0.1, 0.2],
            ks: [1.0; 3],
            alpha,
            f0: 0.5,
        };
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval(l, v)));
        let options = AnalyticFitOptions {
            max_samples: 4000,
            ..Default::default()
        };
        let fit = fit_analytic(&m, &options).expect("fit");
        let got = param(&fit, "alpha")[0];
        assert!(
            (got - alpha).abs() <= 0.1 * alpha,
            "alpha {alpha}: fitted {got} ({:?})",
            fit.params
        );
    }
}
