//! The render objective end to end (SPEC §10): `Elog` of a known material by hand, the
//! default fit against the thesis's absolute L∞, the fallback for a channel the curves
//! form cannot represent, and ρ̂ ≥ 0 and finite on a dense grid of the hemisphere.

use brdf::Measurement;
use brdf::analytic::{AnalyticModel, Brdf};
use brdf::fidelity::ElogSamples;
use brdf::fit::{self, FitOptions, Objective};
use brdf::geometry::Vec3;
use brdf::merl::{self, MerlBrdf};
use brdf::model::IsfModel;
use proto::Form;

fn tabulate(model: &AnalyticModel) -> Measurement {
    Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval(l, v)))
}

fn options(coefficients: u32) -> FitOptions {
    FitOptions {
        coefficients,
        ..FitOptions::default()
    }
}

/// ρ̂ on a dense grid of the whole hemisphere (θ_i, θ_o up to 89.9°, every φ_o).
fn assert_nonnegative_on_hemisphere(model: &IsfModel, what: &str) {
    let n = 48;
    for a in 0..n {
        let theta_in = (a as f64 + 0.5) / n as f64 * 89.9f64.to_radians();
        let l = Vec3::from_spherical(theta_in, 0.0);
        for b in 0..n {
            let theta_out = (b as f64 + 0.5) / n as f64 * 89.9f64.to_radians();
            for c in 0..2 * n {
                let phi = c as f64 / (2 * n) as f64 * std::f64::consts::TAU;
                let v = Vec3::from_spherical(theta_out, phi);
                for rho in [model.eval_brdf(l, v), model.eval_cosine_weighted(l, v)] {
                    assert!(
                        rho.iter().all(|x| x.is_finite() && *x >= 0.0),
                        "{what}: rho({theta_in}, {theta_out}, {phi}) = {rho:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn elog_of_a_known_material_by_hand() {
    // A Lambertian of albedo kd against the model ρ̂ = 2kd/π: Elog is the RMS of
    // ln(1 + 2kd cosθ_i/π) − ln(1 + kd cosθ_i/π) over the bins below 80°.
    let kd = [0.6, 0.3, 0.1];
    let m = tabulate(&AnalyticModel::Lambert { kd });
    let samples = ElogSamples::from_measurement(&m);
    let got = samples.elog(&|_| kd.map(|k| 2.0 * k / std::f64::consts::PI));
    let cos_max = 80f64.to_radians().cos();
    let mut sum = [0.0f64; 3];
    let mut count = 0usize;
    for idx in 0..merl::SAMPLES {
        let (i, j, k) = merl::unindex(idx);
        let (l, v) = merl::bin_angles(i, j, k).to_directions();
        if l.z <= cos_max || v.z <= cos_max {
            continue;
        }
        count += 1;
        for c in 0..3 {
            let rho = kd[c] / std::f64::consts::PI;
            let d = (2.0 * rho * l.z).ln_1p() - (rho * l.z).ln_1p();
            sum[c] += d * d;
        }
    }
    assert_eq!(samples.len(), count);
    for c in 0..3 {
        let want = (sum[c] / count as f64).sqrt();
        assert!(
            (got.channels[c] - want).abs() < 1e-12,
            "{c}: {got:?} vs {want}"
        );
    }
    // The exact model scores 0, and the floor of a function of (r, s) is near 0.
    assert!(samples.elog(&|k| samples.rho[k]).overall == 0.0);
    assert!(samples.floor().overall < 1e-3, "{:?}", samples.floor());
}

#[test]
fn the_default_renders_better_than_the_thesis_fit() {
    let m = tabulate(&AnalyticModel::CookTorrance {
        kd: [0.4, 0.05, 0.05],
        ks: [0.5; 3],
        roughness: 0.1,
        f0: 0.04,
    });
    let (_, render) = fit::fit_measurement(&m, &options(6), &fit::no_observer).expect("fit");
    let absolute = FitOptions {
        objective: Objective::Absolute,
        auto_form: false,
        ..options(6)
    };
    let (_, thesis) = fit::fit_measurement(&m, &absolute, &fit::no_observer).expect("fit");
    let (er, et) = (
        render.report.elog.expect("elog"),
        thesis.report.elog.expect("elog"),
    );
    assert!(er < et, "render objective Elog {er} against absolute {et}");
    assert_eq!(render.report.objective.as_deref(), Some("render"));
    assert_eq!(thesis.report.objective.as_deref(), Some("absolute"));
    // The report carries the floor, per channel and overall, and it is below the fit.
    let floor = render.report.elog_floor.expect("floor");
    assert!(floor > 0.0 && floor <= er * 1.5, "floor {floor}, fit {er}");
    for c in &render.report.channels {
        assert!(c.elog.is_some() && c.elog_floor.is_some(), "{c:?}");
    }
    assert_nonnegative_on_hemisphere(&render.model, "plastic");
}

/// A material whose answer is known: a separable lobe (a sharp peak along s = 0) over a
/// Lambertian base, each channel its own ρ_d. A lobe alone is rank one in (u, s) and
/// cannot hold both; the default puts its curves over a base, finds each ρ_d, and ends
/// near the (r, s) floor.
#[test]
fn a_lobe_over_a_diffuse_base_is_found_with_its_base() {
    use brdf::basis::Basis;
    use brdf::model::{ChannelSigma, Rational1};
    let kd = [0.12, 0.05, 0.02];
    let channel = |c: usize| ChannelSigma::Curves {
        sigma00: 0.5,
        // σ_r(u) = 0.5(1 − u)/(1 + 4u), σ_s(s) = 0.5(1 − s)/(1 + 40s): neither is the
        // base's own factor (1 − u) or (1 − s) (t = (1 − u)(1 − s)), so the sum is not
        // separable.
        r_curve: Rational1 {
            basis: Basis::Monomial,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0, 4.0],
            kappa: 1.0,
        },
        s_curve: Rational1 {
            basis: Basis::Monomial,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0, 40.0],
            kappa: 1.0,
        },
        diffuse_per_sr: kd[c],
    };
    let truth = IsfModel::new(
        Form::Curves,
        Basis::Monomial,
        0.01,
        [channel(0), channel(1), channel(2)],
    );
    let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| truth.eval_brdf(l, v)));
    let (_, out) = fit::fit_measurement(&m, &options(6), &fit::no_observer).expect("fit");
    assert_eq!(out.report.form, Form::Curves, "{:?}", out.report.form_note);
    let note = out.report.form_note.clone().unwrap_or_default();
    assert!(note.contains("diffuse base in red, green, blue"), "{note}");
    for c in 0..3 {
        let ChannelSigma::Curves { diffuse_per_sr, .. } = &out.model.channels[c] else {
            panic!("channel {c}: {:?}", out.model.channels[c]);
        };
        // The fainter the base against the lobe, the more of it the lobe's shape can
        // trade for: 15 % plus 0.005 sr⁻¹ (Elog, below, is the strict measure).
        assert!(
            (diffuse_per_sr - kd[c]).abs() <= 0.15 * kd[c] + 0.005,
            "channel {c}: rho_d {diffuse_per_sr} against {}",
            kd[c]
        );
    }
    let (elog, floor) = (
        out.report.elog.expect("elog"),
        out.report.elog_floor.expect("floor"),
    );
    assert!(
        elog <= 2.0 * floor.max(1e-3),
        "Elog {elog}, floor {floor}: {note}"
    );
    assert_nonnegative_on_hemisphere(&out.model, "lobe over a base");
}

#[test]
fn a_channel_black_at_normal_incidence_falls_back_to_the_surface() {
    // Blue is 0 at l = v = n (σ(0, 0) = 0) but not elsewhere: the curves form divides by
    // σ(0, 0), so the default fits the surface form and says why.
    let m = Measurement::Merl(MerlBrdf::tabulate(|l: Vec3, v: Vec3| {
        let k = 0.3 * (1.0 - l.z * v.z);
        [0.2, 0.1, k]
    }));
    let (_, out) = fit::fit_measurement(&m, &options(6), &fit::no_observer)
        .expect("the default never fails on such data");
    assert_eq!(out.report.form, Form::Surface);
    let note = out.report.form_note.clone().expect("a note");
    assert!(note.contains("sigma(0, 0) is 0"), "{note}");
    assert!(
        out.report.elog.is_some_and(|e| e < 0.05),
        "{:?}",
        out.report.elog
    );
    // Asked for the curves form explicitly, the same data is refused with the reason.
    let fixed = FitOptions {
        form: Form::Curves,
        auto_form: false,
        ..options(6)
    };
    let err = fit::fit_measurement(&m, &fixed, &fit::no_observer)
        .expect_err("curves cannot represent it")
        .to_string();
    assert!(err.contains("channel blue"), "{err}");
}

#[test]
fn default_fits_of_stiff_materials_are_nonnegative_everywhere() {
    let suite = [
        (
            "blinn n 5000",
            AnalyticModel::BlinnPhong {
                kd: [0.05; 3],
                ks: [0.9; 3],
                exponent: 5000.0,
                f0: 0.05,
            },
        ),
        (
            "chrome",
            AnalyticModel::Ggx {
                kd: [0.0; 3],
                ks: [1.0; 3],
                alpha: 0.008,
                f0: 0.9,
            },
        ),
    ];
    for (name, model) in suite {
        let (_, out) =
            fit::fit_measurement(&tabulate(&model), &options(6), &fit::no_observer).expect(name);
        assert!(out.report.elog.is_some_and(f64::is_finite), "{name}");
        assert_nonnegative_on_hemisphere(&out.model, name);
    }
}
