//! Unit tests of `model`: the format document's worked example, Bézier curves, the
//! diffuse base and round trips of every form.
use super::*;

/// The worked example of `docs/isf-format.md`, evaluated by the documented rules.
#[test]
fn worked_example_of_the_format_doc() {
    let r_curve = Rational1 {
        basis: Basis::Chebyshev,
        numerator: vec![
            0.28177225632868613,
            -0.10184486725351369,
            -0.17992738907514377,
        ],
        denominator: vec![0.9805254051738234, -0.8477893763662016],
        kappa: 28.72577454916829,
    };
    let s_curve = Rational1 {
        basis: Basis::Chebyshev,
        numerator: vec![0.0698296507773695, -0.06982965077736397],
        denominator: vec![
            0.9939055218442184,
            -0.48783857250182594,
            -0.22816513500366525,
        ],
        kappa: 0.033920599768772236,
    };
    let sigma = ChannelSigma::Curves {
        sigma00: 0.1114084601643266,
        r_curve,
        s_curve,
        diffuse_per_sr: 0.0,
    };
    let model = IsfModel::new(
        Form::Curves,
        Basis::Chebyshev,
        0.01,
        [sigma.clone(), sigma.clone(), sigma],
    );
    let l = Vec3::from_spherical(0.5, 0.0);
    let v = Vec3::from_spherical(0.4, 2.0);
    let rho = model.eval_brdf(l, v)[0];
    assert!((rho - 0.058695026238134496).abs() < 1e-15, "{rho}");
    let st = Stark::from_directions(l, v);
    assert!((model.sigma(st.r, st.s)[0] - 0.04744360449278972).abs() < 1e-15);
}

#[test]
fn bezier_curves_hit_their_ends_and_invert_their_abscissa() {
    for &(x1, y1, w) in &[
        (0.3, 0.8, 1.0),
        (0.05, 0.9, 6.0),
        (0.9, 0.1, 0.3),
        (0.0, 0.5, 2.0),
        (1.0, 0.2, 1.0),
    ] {
        let b = QuadBezier {
            y0: 0.7,
            control: [x1, y1],
            weight: w,
        };
        assert!(
            (b.eval(0.0) - 0.7).abs() < 1e-12 && b.eval(1.0).abs() < 1e-9,
            "{b:?}"
        );
        for k in 0..=50 {
            let u = k as f64 / 50.0;
            let [x, y] = b.point(u);
            let u2 = b.parameter_at(x);
            assert!((b.point(u2)[0] - x).abs() < 1e-9, "{b:?} u={u}");
            assert!(
                (b.eval(x) - y).abs() < 1e-7,
                "{b:?} u={u}: {} vs {y}",
                b.eval(x)
            );
        }
    }
}

#[test]
fn a_known_bezier_is_recovered_by_approximation() {
    let truth = QuadBezier {
        y0: 1.0,
        control: [0.2, 0.1],
        weight: 3.0,
    };
    let got = QuadBezier::approximate(|x| truth.eval(x));
    let worst = (0..=100)
        .map(|k| (got.eval(k as f64 / 100.0) - truth.eval(k as f64 / 100.0)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "{got:?}: {worst}");
}

#[test]
fn a_mirror_peak_becomes_a_peaked_bezier_on_or_above_the_axis() {
    // A narrow peak over a small tail, as a glossy material's r curve.
    let f = |x: f64| (1.0 / (1.0 + (x / 0.03).powi(2)) + 0.01) * (1.0 - x);
    let got = QuadBezier::approximate(f);
    assert!(got.control[1] >= 0.0, "{got:?}");
    assert!(
        got.control[0] < 0.5,
        "the control point follows the peak: {got:?}"
    );
    for x in [0.02, 0.05, 0.2, 0.6] {
        let ratio = got.eval(x) / f(x);
        assert!(
            (0.33..3.0).contains(&ratio),
            "at x = {x}: {} vs {} ({got:?})",
            got.eval(x),
            f(x)
        );
    }
    // A curve that dips below the axis is approximated on or above it.
    let dip =
        QuadBezier::approximate(|x| 0.2 * (1.0 - x) - 0.05 * (std::f64::consts::PI * x).sin());
    assert!(dip.control[1] >= 0.0, "{dip:?}");
    assert!((0..=100).all(|k| dip.eval(k as f64 / 100.0) >= 0.0));
}

#[test]
fn bezier_materials_round_trip_and_stay_continuous() {
    let curve = |x, y, w| QuadBezier {
        y0: 0.4,
        control: [x, y],
        weight: w,
    };
    let ch = ChannelSigma::Bezier {
        sigma00: 0.4,
        r_curve: curve(0.4, 0.3, 1.0),
        s_curve: curve(0.02, 0.35, 8.0),
        diffuse_per_sr: 0.03,
    };
    let model = IsfModel::new(
        Form::Bezier,
        Basis::Chebyshev,
        0.01,
        [ch.clone(), ch.clone(), ch],
    );
    // σ(0, 0) is shared: both curves start there, whichever axis one approaches on;
    // the base adds ρ_d·t, t = 1 there.
    assert!((model.sigma(0.0, 0.0)[0] - 0.43).abs() < 1e-12);
    assert!((model.sigma(1e-7, 0.0)[0] - model.sigma(0.0, 1e-7)[0]).abs() < 1e-5);
    let provenance = proto::Provenance {
        source_sha256: String::new(),
        source_format: "edited".into(),
        source_name: None,
        conversion: None,
        settings: proto::FitSettings {
            form: Form::Bezier,
            basis: Basis::Chebyshev,
            coefficients: 7,
            reparametrization: "off".into(),
            papamarkos_start: false,
            warm_start: false,
            max_iterations: 0,
            time_budget_s: 0.0,
            tolerance: 0.0,
            quantization: 0.0,
            lp_backend: String::new(),
            objective: None,
        },
        errors: Vec::new(),
        generator: "test".into(),
    };
    let doc = model.to_material(Some("edited".into()), provenance, [[0.0; 2]; 3]);
    let json = serde_json::to_string(&doc).expect("json");
    let back: IsfMaterial = serde_json::from_str(&json).expect("parse");
    assert_eq!(IsfModel::from_material(&back).expect("valid"), model);
    let mut bad = back.clone();
    bad.channels[1]
        .bezier
        .as_mut()
        .expect("bezier")
        .r_curve
        .weight = -1.0;
    let e = IsfModel::from_material(&bad).expect_err("negative weight");
    assert!(e.to_string().contains("weight"), "{e}");
    let mut bad = back.clone();
    bad.channels[2]
        .bezier
        .as_mut()
        .expect("bezier")
        .diffuse_per_sr = -0.1;
    let e = IsfModel::from_material(&bad).expect_err("negative base");
    assert!(e.to_string().contains("diffuse_per_sr"), "{e}");
}

/// A curves channel over a Lambertian base is the lobe plus ρ_d·(1 − r − s), in
/// every corner of the triangle; the base survives the stored document and the
/// Bézier conversion, and a channel without one stores no field for it (so the
/// documents of older materials keep their bytes).
#[test]
fn diffuse_base_adds_a_plane_and_round_trips() {
    let lobe = |x: f64, kappa: f64| Rational1 {
        basis: Basis::Chebyshev,
        numerator: vec![0.3 * (1.0 - x), -0.3 * (1.0 - x)],
        denominator: vec![1.0],
        kappa,
    };
    let channel = |diffuse_per_sr: f64| ChannelSigma::Curves {
        sigma00: 0.6,
        r_curve: lobe(0.0, 1.0),
        s_curve: lobe(0.0, 0.2),
        diffuse_per_sr,
    };
    let (alone, based) = (channel(0.0), channel(0.25));
    for (r, s) in [(0.0, 0.0), (0.3, 0.2), (0.0, 0.9), (0.7, 0.0), (0.5, 0.5)] {
        let t = 1.0 - r - s;
        let want = alone.sigma(r, s) + 0.25 * t;
        assert!((based.sigma(r, s) - want).abs() < 1e-14, "({r}, {s})");
    }
    let model = IsfModel::new(
        Form::Curves,
        Basis::Chebyshev,
        0.01,
        [alone.clone(), based.clone(), alone],
    );
    let provenance: proto::Provenance = serde_json::from_value(serde_json::json!({
        "source_sha256": "", "source_format": "test",
        "settings": {"form": "curves", "basis": "chebyshev", "coefficients": 4,
            "reparametrization": "off", "papamarkos_start": false, "warm_start": false,
            "max_iterations": 0, "time_budget_s": 0.0, "tolerance": 0.0,
            "quantization": 0.0, "lp_backend": ""},
        "errors": [], "generator": "test"
    }))
    .expect("provenance");
    let doc = model.to_material(None, provenance, [[0.0; 2]; 3]);
    let json = serde_json::to_value(&doc).expect("json");
    assert!(
        json["channels"][0]["curves"]
            .get("diffuse_per_sr")
            .is_none()
    );
    assert_eq!(json["channels"][1]["curves"]["diffuse_per_sr"], 0.25);
    let back: IsfMaterial = serde_json::from_value(json).expect("parse");
    assert_eq!(IsfModel::from_material(&back).expect("valid"), model);
    let edited = model.to_bezier().expect("curves convert");
    match &edited.channels[1] {
        ChannelSigma::Bezier { diffuse_per_sr, .. } => assert_eq!(*diffuse_per_sr, 0.25),
        other => panic!("expected a Bézier channel, got {other:?}"),
    }
}

#[test]
fn homography_fixes_the_ends() {
    for kappa in [1e-4, 0.5, 1.0, 30.0] {
        assert_eq!(homography(0.0, kappa), 0.0);
        assert!((homography(1.0, kappa) - 1.0).abs() < 1e-15);
    }
    // κ = x_half/(1 − x_half) puts x_half at 1/2.
    let x_half = 0.01;
    assert!((homography(x_half, x_half / (1.0 - x_half)) - 0.5).abs() < 1e-12);
}
