//! End-to-end fits of synthetic MERL materials whose answers are known, plus the stiff
//! and extreme cases: none may panic, produce NaN or return a model with a pole.

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf};
use brdf::cluster::IsfData;
use brdf::fit::{self, FitOptions};
use brdf::merl::{self, MerlBrdf};
use brdf::model::{ChannelSigma, IsfModel};
use brdf::rng::SplitMix64;
use proto::{Form, StopReason};

fn tabulate(model: &AnalyticModel) -> MerlBrdf {
    MerlBrdf::tabulate(|l, v| model.eval(l, v))
}

fn ggx(alpha: f64) -> AnalyticModel {
    AnalyticModel::Ggx {
        kd: [0.05, 0.1, 0.2],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    }
}

/// The thesis's fit (absolute L∞, the form as asked): these tests check its
/// properties; `tests/fidelity.rs` checks the render objective that is the default.
fn opts(form: Form, coefficients: u32) -> FitOptions {
    FitOptions {
        form,
        coefficients,
        objective: fit::Objective::Absolute,
        auto_form: false,
        ..FitOptions::default()
    }
}

/// No pole, no NaN, σ ≥ 0 on a dense grid of the triangle, and every denominator
/// positive on a dense grid of its own domain.
fn assert_pole_free(model: &IsfModel) {
    let scale: Vec<f64> = (0..3).map(|c| channel_max(model, c)).collect();
    let steps = 300;
    for i in 0..=steps {
        for j in 0..=steps - i {
            let (r, s) = (i as f64 / steps as f64, j as f64 / steps as f64);
            for (c, v) in model.sigma(r, s).iter().enumerate() {
                assert!(
                    v.is_finite() && *v >= -1e-6 * scale[c],
                    "channel {c}: sigma({r}, {s}) = {v}"
                );
            }
        }
    }
    for ch in &model.channels {
        match ch {
            ChannelSigma::Curves {
                r_curve, s_curve, ..
            } => {
                for curve in [r_curve, s_curve] {
                    for k in 0..=20000 {
                        let (_, q) = curve.parts(k as f64 / 20000.0);
                        assert!(q > 0.0, "curve denominator {q} at {k}");
                    }
                }
            }
            ChannelSigma::Bezier { .. } => panic!("fits never produce edited Bézier curves"),
            ChannelSigma::Surface(rat) => {
                for i in 0..=steps {
                    for j in 0..=steps - i {
                        let (_, q) = rat.parts(i as f64 / steps as f64, j as f64 / steps as f64);
                        assert!(q > 0.0, "surface denominator {q}");
                    }
                }
            }
        }
    }
}

/// max σ of a channel over a grid of the triangle (the scale of "σ ≥ 0 up to tolerance").
fn channel_max(model: &IsfModel, c: usize) -> f64 {
    let steps = 100;
    let mut max = 0.0f64;
    for i in 0..=steps {
        for j in 0..=steps - i {
            max = max.max(model.sigma(i as f64 / steps as f64, j as f64 / steps as f64)[c]);
        }
    }
    max.max(1e-300)
}

#[test]
fn lambert_is_fitted_exactly_by_both_forms() {
    // σ = (kd/π)(1 − r − s): a plane, and a product of the two linear curves.
    let data = IsfData::from_merl(&tabulate(&AnalyticModel::Lambert {
        kd: [0.8, 0.5, 0.2],
    }));
    for form in [Form::Curves, Form::Surface] {
        let out = fit::fit(&data, &opts(form, 6), &fit::no_observer).expect("fit");
        for c in &out.report.channels {
            assert!(c.einf < 1e-12 && c.einf_raw < 1e-12, "{form:?}: {c:?}");
        }
        assert_pole_free(&out.model);
    }
}

#[test]
fn ggx_001_curves_converge_deterministically_and_agree_with_evaluation() {
    let merl = tabulate(&ggx(0.01));
    let data = IsfData::from_merl(&merl);
    let options = opts(Form::Curves, 10);
    let a = fit::fit(&data, &options, &fit::no_observer).expect("fit");
    let b = fit::fit(&data, &options, &fit::no_observer).expect("fit");
    assert_eq!(a.model, b.model, "the fitter must be deterministic");
    assert_pole_free(&a.model);
    for c in &a.report.channels {
        assert!(c.stopped_because.is_converged(), "{c:?}");
        assert!(
            c.einf.is_finite() && c.e2 < 0.01,
            "{:?}: E2 {} Einf {}",
            c.channel,
            c.e2,
            c.einf
        );
        assert!(c.coefficients <= 20);
    }
    // The report's raw-sample E∞ is what evaluating the material at the measured
    // directions gives: σ̂ = ρ̂·(n·l)(n·v) wherever (n·l)(n·v) ≥ ε.
    let mut max_sq = [0.0f64; 3];
    let mut sum_ref = [0.0f64; 3];
    let mut count = [0usize; 3];
    let mut excluded = 0;
    for idx in 0..merl::SAMPLES {
        let (i, j, k) = merl::unindex(idx);
        let (l, v) = merl::bin_angles(i, j, k).to_directions();
        if l.z <= 0.0 || v.z <= 0.0 {
            continue;
        }
        let t = l.z * v.z;
        let rho_hat = a.model.eval_brdf(l, v);
        for c in 0..3 {
            let Some(rho) = merl.value(c, idx) else {
                continue;
            };
            sum_ref[c] += (rho * t) * (rho * t);
            count[c] += 1;
            if t >= a.model.epsilon {
                max_sq[c] = max_sq[c].max((rho * t - rho_hat[c] * t).powi(2));
            } else {
                excluded += 1;
            }
        }
    }
    assert!(excluded > 0);
    for c in 0..3 {
        let einf_eval = max_sq[c] / (sum_ref[c] / count[c] as f64);
        let reported = a.report.channels[c].einf_raw;
        assert!(
            einf_eval <= reported * (1.0 + 1e-9),
            "channel {c}: eval {einf_eval} > reported {reported}"
        );
    }
}

#[test]
fn a_larger_budget_is_never_worse() {
    let data = IsfData::from_merl(&tabulate(&AnalyticModel::CookTorrance {
        kd: [0.1; 3],
        ks: [0.5; 3],
        roughness: 0.15,
        f0: 0.1,
    }));
    let small = fit::fit(&data, &opts(Form::Curves, 5), &fit::no_observer).expect("fit");
    let large = fit::fit(&data, &opts(Form::Curves, 8), &fit::no_observer).expect("fit");
    for (s, l) in small.report.channels.iter().zip(&large.report.channels) {
        assert!(
            l.relative_linf <= s.relative_linf * (1.0 + 1e-6),
            "{} > {}",
            l.relative_linf,
            s.relative_linf
        );
    }
}

#[test]
fn material_documents_round_trip_and_evaluate_the_same() {
    let data = IsfData::from_merl(&tabulate(&ggx(0.2)));
    for form in [Form::Curves, Form::Surface] {
        let options = opts(form, 6);
        let out = fit::fit(&data, &options, &fit::no_observer).expect("fit");
        let source = fit::Source::of_bytes(b"x", "merl_binary", Some("m.binary".into()));
        let material = out.material(Some("m".into()), source, &options);
        let json = serde_json::to_string(&material).expect("serialize");
        let back: proto::IsfMaterial = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, material);
        let model = IsfModel::from_material(&back).expect("valid");
        assert_eq!(model, out.model);
        let mut broken = back.clone();
        broken.channels[1].curves = None;
        broken.channels[1].surface = None;
        let err = IsfModel::from_material(&broken)
            .expect_err("must be rejected")
            .to_string();
        assert!(err.contains("channel G"), "{err}");
    }
}

fn perturb(merl: &mut MerlBrdf, seed: u64, missing: f64, noise: f64, outliers: f64) {
    merl.perturb(merl::Perturbation {
        missing,
        noise,
        outliers,
        seed,
    });
}

#[test]
fn stiff_and_extreme_materials_fit_without_poles_or_nan() {
    let mut cases: Vec<(&str, MerlBrdf)> = vec![
        ("ggx 0.005", tabulate(&ggx(0.005))),
        (
            "blinn 5000",
            tabulate(&AnalyticModel::BlinnPhong {
                kd: [0.05; 3],
                ks: [0.9; 3],
                exponent: 5000.0,
                f0: 0.05,
            }),
        ),
        (
            "near-black",
            tabulate(&AnalyticModel::Ggx {
                kd: [1e-7; 3],
                ks: [1e-6; 3],
                alpha: 0.3,
                f0: 0.04,
            }),
        ),
        (
            "one channel black",
            tabulate(&AnalyticModel::Lambert {
                kd: [0.5, 0.0, 0.0],
            }),
        ),
        (
            "retro-reflective",
            tabulate(&AnalyticModel::Lafortune {
                kd: [0.1; 3],
                lobes: vec![brdf::analytic::LafortuneLobe {
                    c_xy: 1.0,
                    c_z: 1.0,
                    exponent: 30.0,
                    weight: [2.0; 3],
                }],
            }),
        ),
    ];
    let mut missing = tabulate(&ggx(0.05));
    perturb(&mut missing, 3, 0.3, 0.0, 0.0);
    cases.push(("30% missing", missing));
    let mut noisy = tabulate(&ggx(0.1));
    perturb(&mut noisy, 4, 0.0, 0.05, 0.001);
    cases.push(("noisy with outliers", noisy));
    for (name, merl) in &cases {
        let data = IsfData::from_merl(merl);
        for (form, budget) in [(Form::Curves, 6), (Form::Surface, 4)] {
            let out = fit::fit(&data, &opts(form, budget), &fit::no_observer)
                .unwrap_or_else(|e| panic!("{name} {form:?}: {e}"));
            for c in &out.report.channels {
                assert!(
                    c.e2.is_finite() && c.einf.is_finite(),
                    "{name} {form:?}: {c:?}"
                );
                assert_ne!(c.stopped_because, StopReason::Cancelled);
            }
            assert_pole_free(&out.model);
        }
    }
}

#[test]
fn scattered_text_samples_fit_through_the_same_path() {
    // A sparse random sampling of a GGX material, written and read as text.
    let model = ggx(0.15);
    let mut rng = SplitMix64::new(5);
    let mut samples = Vec::new();
    for k in 0..60000 {
        let (ti, to) = (rng.uniform() * 1.5, rng.uniform() * 1.5);
        let (pi, po) = (0.0, rng.uniform() * std::f64::consts::TAU);
        // Every 10th sample sits on an axis: mirror (s = 0) or retro (r = 0).
        let (to, po) = match k % 10 {
            0 => (ti, std::f64::consts::PI),
            1 => (ti, 0.0),
            _ => (to, po),
        };
        let s = brdf::text::Sample {
            theta_in_rad: ti,
            phi_in_rad: pi,
            theta_out_rad: to,
            phi_out_rad: po,
            rgb: [0.0; 3],
        };
        let rgb = model.eval(s.dir_in(), s.dir_out());
        samples.push(brdf::text::Sample { rgb, ..s });
    }
    let mut text = Vec::new();
    brdf::text::SampleSet { samples }
        .write(&mut text)
        .expect("write");
    let m = Measurement::read(text.as_slice()).expect("read");
    assert_eq!(m.format_name(), "text_samples");
    for form in [Form::Curves, Form::Surface] {
        let (data, out) = fit::fit_measurement(&m, &opts(form, 6), &fit::no_observer).expect("fit");
        assert!(!data.exact_grid);
        assert!(
            out.report
                .channels
                .iter()
                .all(|c| c.e2 < 0.5 && c.einf.is_finite()),
            "{:?}",
            out.report.channels
        );
        assert_pole_free(&out.model);
    }
}

#[test]
fn cancelling_stops_the_fit_and_says_so() {
    let data = IsfData::from_merl(&tabulate(&ggx(0.1)));
    let observer = |_: &fit::FitEvent| std::ops::ControlFlow::Break(());
    let out = fit::fit(&data, &opts(Form::Curves, 5), &observer)
        .expect("a cancelled fit still returns its best model");
    assert_eq!(out.report.stopped_because, StopReason::Cancelled);
}

#[test]
fn a_degenerate_exact_fit_respects_the_time_budget() {
    // Exactly representable data started from Q = 1: every data row ends up nearly
    // active, the hardest case for the active set and for a simplex (cycling). The
    // fit must stop by its budget with its best model, never hang or fail.
    let data = IsfData::from_merl(&tabulate(&AnalyticModel::Lambert {
        kd: [0.6, 0.4, 0.2],
    }));
    let options = FitOptions {
        form: Form::Surface,
        coefficients: 6,
        papamarkos: false,
        time_budget: std::time::Duration::from_secs(3),
        ..FitOptions::default()
    };
    let started = std::time::Instant::now();
    let out = fit::fit(&data, &options, &fit::no_observer)
        .expect("a budgeted fit returns its best model");
    // The budget is checked before every LP; the validation and the report come on top.
    // A generous bound (a loaded CI machine) that still catches a fit that ignores it.
    let elapsed = started.elapsed();
    assert!(
        elapsed < options.time_budget * 4 + std::time::Duration::from_secs(5),
        "{elapsed:?} for a budget of {:?}",
        options.time_budget
    );
    for c in &out.report.channels {
        assert!(c.einf.is_finite(), "{c:?}");
        assert!(
            matches!(
                c.stopped_because,
                StopReason::Exact
                    | StopReason::Converged
                    | StopReason::TimeBudget
                    | StopReason::NoImprovement
            ),
            "{c:?}"
        );
    }
    assert_pole_free(&out.model);
}

#[test]
fn warm_started_splits_reach_the_same_optimum() {
    let data = IsfData::from_merl(&tabulate(&AnalyticModel::CookTorrance {
        kd: [0.1; 3],
        ks: [0.5; 3],
        roughness: 0.2,
        f0: 0.1,
    }));
    for form in [Form::Curves, Form::Surface] {
        let budget = if form == Form::Curves { 7 } else { 6 };
        let warm = fit::fit(
            &data,
            &FitOptions {
                warm_start: true,
                ..opts(form, budget)
            },
            &fit::no_observer,
        )
        .expect("fit");
        let cold = fit::fit(
            &data,
            &FitOptions {
                warm_start: false,
                ..opts(form, budget)
            },
            &fit::no_observer,
        )
        .expect("fit");
        for (w, c) in warm.report.channels.iter().zip(&cold.report.channels) {
            assert!(
                (w.relative_linf - c.relative_linf).abs() <= 1e-4 * c.relative_linf,
                "{form:?}: warm {} vs cold {}",
                w.relative_linf,
                c.relative_linf
            );
        }
        assert!(
            warm.report.lp_solves < cold.report.lp_solves,
            "{form:?}: {} vs {}",
            warm.report.lp_solves,
            cold.report.lp_solves
        );
    }
}

#[test]
fn check_sigma_accepts_a_fitted_model_and_names_what_is_out_of_range() {
    let data = IsfData::from_merl(&tabulate(&AnalyticModel::CookTorrance {
        kd: [0.1, 0.2, 0.3],
        ks: [0.5; 3],
        roughness: 0.3,
        f0: 0.1,
    }));
    let options = FitOptions {
        coefficients: 4,
        ..FitOptions::default()
    };
    let out = fit::fit(&data, &options, &fit::no_observer).expect("fit");
    // A fitted model passes the same check an edited one must pass.
    fit::check_sigma(&out.model, 1e30).expect("a fitted model is valid");
    // Its σ is well above 1e-6 somewhere: with that bound the check names the channel
    // and the place.
    let e = fit::check_sigma(&out.model, 1e-6).expect_err("σ beyond the bound");
    let text = e.to_string();
    assert!(
        text.contains("channel red") && text.contains("r = ") && text.contains("s = "),
        "{text}"
    );
}
