//! The readers of real measured data (`brdf::measured`): the two real files in
//! `../shared/data/` checked against an independent numpy evaluation
//! (`tests/reference_eval.py`), ASTM and UTIA fixtures generated from analytic models,
//! sniffing, corrupted inputs, and fits of every format through the one fitting path.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use brdf::analytic::{AnalyticModel, Brdf as _};
use brdf::geometry::Vec3;
use brdf::measured::{self, Format, ReadOptions};
use brdf::text::{Sample, SampleSet};
use brdf::{BrdfError, Measurement};

fn shared(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn shared_path(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name)
        .display()
        .to_string()
}

/// Runs the numpy reference; CI installs numpy (scripts/test.sh).
fn python(args: &[&str], stdin: &str) -> String {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference_eval.py");
    let mut child = Command::new("python3")
        .arg(script)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 (the test command installs it with numpy)");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("write");
    let out = child.wait_with_output().expect("python");
    assert!(
        out.status.success(),
        "reference_eval.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

fn ggx() -> AnalyticModel {
    AnalyticModel::Ggx {
        kd: [0.1, 0.2, 0.3],
        ks: [0.8; 3],
        alpha: 0.25,
        f0: 0.04,
    }
}

#[test]
fn rgl_paper_white_matches_an_independent_evaluation() {
    let bytes = shared("paper_white_rgb.bsdf");
    let tensor = measured::rgl::TensorFile::parse(&bytes).expect("tensor file");
    let names: Vec<&str> = tensor.fields.iter().map(|f| f.name.as_str()).collect();
    for want in [
        "theta_i",
        "phi_i",
        "ndf",
        "sigma",
        "vndf",
        "luminance",
        "rgb",
        "jacobian",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }
    let brdf = measured::rgl::RglBrdf::parse(&bytes).expect("rgl");
    let mut dirs = Vec::new();
    let mut rng = brdf::rng::SplitMix64::new(17);
    for k in 0..40 {
        let ti = if k == 0 { 0.0 } else { rng.uniform() * 1.45 };
        let to = rng.uniform() * 1.45;
        dirs.push((
            ti,
            (rng.uniform() - 0.5) * std::f64::consts::TAU,
            to,
            (rng.uniform() - 0.5) * std::f64::consts::TAU,
        ));
    }
    let input: String = dirs
        .iter()
        .map(|d| format!("{} {} {} {}\n", d.0, d.1, d.2, d.3))
        .collect();
    let reference = python(&["rgl", &shared_path("paper_white_rgb.bsdf")], &input);
    for (line, (ti, pi, to, po)) in reference.lines().zip(&dirs) {
        let want: Vec<f64> = line
            .split_whitespace()
            .map(|v| v.parse().expect("number"))
            .collect();
        // numpy evaluates the reference value S = fr·cos θ_o, as powitacq does.
        let got = brdf.eval_cosine(
            Vec3::from_spherical(*ti, *pi),
            Vec3::from_spherical(*to, *po),
        );
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 2e-3 * want[c].abs().max(0.05),
                "({ti}, {pi}, {to}, {po}) channel {c}: {} vs numpy {}",
                got[c],
                want[c]
            );
        }
    }
    // White paper: nearly neutral, roughly Lambertian albedo ~0.8 at normal incidence.
    let n = brdf.eval(
        Vec3::from_spherical(0.0, 0.0),
        Vec3::from_spherical(0.3, 1.0),
    );
    assert!(n.iter().all(|v| (0.15..0.4).contains(v)), "{n:?}");
    assert!(tensor.description().is_some_and(|d| !d.is_empty()));
    // fr is S over cos θ_o.
    for (ti, pi, to, po) in &dirs {
        let (wi, wo) = (
            Vec3::from_spherical(*ti, *pi),
            Vec3::from_spherical(*to, *po),
        );
        let (fr, s) = (brdf.eval(wi, wo), brdf.eval_cosine(wi, wo));
        for c in 0..3 {
            assert!((fr[c] * wo.z - s[c]).abs() <= 1e-9 * s[c].abs().max(1e-9));
        }
    }
}

#[test]
fn cornell_spectra_become_the_same_rgb_as_an_independent_conversion() {
    let bytes = shared("acryl_blue.brdf");
    let m = measured::read(&bytes, ReadOptions::default()).expect("read");
    assert_eq!(m.format, Format::PbrtIrregularIsotropic);
    assert!(
        m.conversion
            .as_deref()
            .is_some_and(|c| c.contains("CIE 1931"))
    );
    let Measurement::Samples(set) = &m.data else {
        panic!("scattered samples")
    };
    assert_eq!(set.samples.len(), 1439);
    let reference = python(&["cornell", &shared_path("acryl_blue.brdf"), "60"], "");
    for (line, s) in reference.lines().zip(&set.samples) {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().expect("number"))
            .collect();
        assert!((v[0] - s.theta_in_rad).abs() < 1e-12 && (v[3] - s.phi_out_rad).abs() < 1e-12);
        for c in 0..3 {
            assert!(
                (v[4 + c] - s.rgb[c]).abs() <= 1e-9 * v[4 + c].abs().max(1e-3),
                "{line} vs {:?}",
                s.rgb
            );
        }
    }
    // Blue acrylic is blue away from its (white) highlight.
    let off_peak = set.samples.iter().find(|s| {
        (s.theta_in_rad - 0.174533).abs() < 1e-5
            && s.phi_out_rad.abs() < 1e-5
            && s.theta_out_rad > 0.5
    });
    if let Some(s) = off_peak {
        assert!(s.rgb[2] > s.rgb[0], "{:?}", s.rgb);
    }
}

/// Scattered GGX samples with both boundary axes covered.
fn scattered(model: &AnalyticModel, n: usize) -> SampleSet {
    let mut rng = brdf::rng::SplitMix64::new(5);
    let samples = (0..n)
        .map(|k| {
            let ti = rng.uniform() * 1.4;
            let (to, po) = match k % 8 {
                0 => (ti, std::f64::consts::PI),
                1 => (ti, 0.0),
                _ => (rng.uniform() * 1.4, rng.uniform() * std::f64::consts::TAU),
            };
            let s = Sample {
                theta_in_rad: ti,
                phi_in_rad: 0.0,
                theta_out_rad: to,
                phi_out_rad: po,
                rgb: [0.0; 3],
            };
            Sample {
                rgb: model.eval(s.dir_in(), s.dir_out()),
                ..s
            }
        })
        .collect();
    SampleSet { samples }
}

fn fit_ok(m: &Measurement, form: proto::Form, coefficients: u32) -> brdf::fit::FitOutput {
    let options = brdf::fit::FitOptions {
        form,
        coefficients,
        ..Default::default()
    };
    let (_, out) = brdf::fit::fit_measurement(m, &options, &brdf::fit::no_observer).expect("fit");
    for c in &out.report.channels {
        assert!(c.e2.is_finite() && c.einf.is_finite(), "{c:?}");
    }
    // Pole-free and finite on a fine grid of the triangle.
    for i in 0..=50 {
        for j in 0..=50 - i {
            let v = out.model.sigma(i as f64 / 50.0, j as f64 / 50.0);
            assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
        }
    }
    out
}

#[test]
fn astm_fixtures_round_trip_and_fit() {
    let set = scattered(&ggx(), 6000);
    let mut bytes = Vec::new();
    measured::astm::write(&mut bytes, &set).expect("write");
    let m = measured::read(&bytes, ReadOptions::default()).expect("read");
    assert_eq!(m.format, Format::AstmE1392);
    let Measurement::Samples(back) = &m.data else {
        panic!("samples")
    };
    assert_eq!(back.samples.len(), set.samples.len());
    for (a, b) in back.samples.iter().zip(&set.samples) {
        assert_eq!(a, b, "Rust's shortest round-trip float formatting is exact");
    }
    // Scattered data reach the curves form through the quantized axis bands, which blur
    // the specular ridge: E₂ ≈ 0.15–0.25 here, against 1e-3 on the MERL grid.
    let out = fit_ok(&m.data, proto::Form::Curves, 6);
    assert!(
        out.report.channels.iter().all(|c| c.e2 < 0.4),
        "{:?}",
        out.report.channels
    );
}

#[test]
fn utia_fixtures_round_trip_and_fit() {
    let model = ggx();
    let mut bytes = Vec::new();
    measured::utia::write(&mut bytes, |ti, pi, to, po| {
        model.eval(Vec3::from_spherical(ti, pi), Vec3::from_spherical(to, po))
    })
    .expect("write");
    assert_eq!(bytes.len(), measured::utia::FILE_BYTES);
    let m = measured::read(&bytes, ReadOptions::default()).expect("read");
    assert_eq!(m.format, Format::Utia);
    let Measurement::Samples(set) = &m.data else {
        panic!("samples")
    };
    assert_eq!(set.samples.len(), 288 * 288);
    let s = &set.samples[288 * 100 + 7];
    let want = model.eval(s.dir_in(), s.dir_out());
    assert_eq!(s.rgb, want);
    fit_ok(&m.data, proto::Form::Surface, 10);
}

#[test]
fn the_real_files_fit_pole_free_with_errors_reported() {
    let paper =
        measured::read(&shared("paper_white_rgb.bsdf"), ReadOptions::default()).expect("rgl");
    assert_eq!(paper.format, Format::RglBsdf);
    // θ beyond the 85° cut-off is unmeasured; everything else is measured.
    let Measurement::Merl(merl) = &paper.data else {
        panic!("a MERL grid")
    };
    let cut = (0..brdf::merl::SAMPLES)
        .filter(|&i| merl.value(0, i).is_none())
        .count();
    assert!(cut > 0 && cut < brdf::merl::SAMPLES / 2, "{cut}");
    let out = fit_ok(&paper.data, proto::Form::Curves, 6);
    assert!(
        out.report.channels.iter().all(|c| c.e2 < 0.02),
        "{:?}",
        out.report.channels
    );
    let acryl =
        measured::read(&shared("acryl_blue.brdf"), ReadOptions::default()).expect("cornell");
    let out = fit_ok(&acryl.data, proto::Form::Surface, 16);
    // The default objective is the rendering error (SPEC §10): judged by Elog over the raw
    // samples (one-lobe GGX reaches 0.027 on this file), with E₂ over the raw samples
    // still bounded.
    assert!(
        out.report.elog.is_some_and(|e| e < 0.027)
            && out.report.channels.iter().all(|c| c.e2_raw < 0.5),
        "{:?} {:?}",
        out.report.elog,
        out.report.channels
    );
}

#[test]
fn formats_are_recognised_from_content_and_unknown_ones_are_listed() {
    assert_eq!(
        measured::sniff(&shared("paper_white_rgb.bsdf")),
        Some(Format::RglBsdf)
    );
    assert_eq!(
        measured::sniff(&shared("acryl_blue.brdf")),
        Some(Format::PbrtIrregularIsotropic)
    );
    assert_eq!(
        measured::sniff(b"NUM_POINTS 1\nVARS theta_i,phi_i,theta_s,phi_s,R,G,B\n0,0,0,0,1,1,1\n"),
        Some(Format::AstmE1392)
    );
    assert_eq!(
        measured::sniff(b"0.1 0 0.2 3.1 0.5 0.5 0.5\n"),
        Some(Format::TextSamples)
    );
    for junk in [
        &b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR"[..],
        &[0xffu8; 64][..],
        b"hello world",
    ] {
        let e = measured::read(junk, ReadOptions::default()).expect_err("junk");
        let msg = e.to_string();
        assert!(
            msg.contains("RGL")
                && msg.contains("ASTM")
                && msg.contains("UTIA")
                && msg.contains("MERL"),
            "{msg}"
        );
    }
}

/// Flips, truncations and hand-made faults of every format: an error that names the
/// format and the place, never a panic.
#[test]
fn corrupted_files_are_refused_with_clear_errors() {
    let rgl = shared("paper_white_rgb.bsdf");
    for cut in [13usize, 20, 100, 500, rgl.len() / 2, rgl.len() - 1] {
        let e = measured::read(&rgl[..cut], ReadOptions::default()).expect_err("truncated rgl");
        assert!(e.to_string().contains("RGL"), "{cut}: {e}");
    }
    let mut bad_version = rgl.clone();
    bad_version[12] = 2;
    assert!(
        measured::read(&bad_version, ReadOptions::default())
            .expect_err("version")
            .to_string()
            .contains("version 2.0")
    );
    // A spectral file (its `rgb` field renamed `spectra`) is named as such.
    let mut spectral = rgl.clone();
    let at = spectral
        .windows(3)
        .position(|w| w == b"rgb")
        .expect("rgb field");
    spectral[at..at + 3].copy_from_slice(b"xyz");
    let e = measured::read(&spectral, ReadOptions::default()).expect_err("no rgb");
    assert!(matches!(e, BrdfError::Malformed { .. }), "{e}");
    let mut rng = brdf::rng::SplitMix64::new(9);
    // Each flip that still parses tabulates the whole MERL grid; a few suffice here (the
    // fuzz targets do the rest).
    for _ in 0..12 {
        let mut flipped = rgl.clone();
        let k = (rng.uniform() * 700.0) as usize;
        flipped[k] ^= 1 << ((rng.uniform() * 8.0) as u32);
        let _ = measured::read(&flipped, ReadOptions::default());
    }

    let cornell = String::from_utf8(shared("acryl_blue.brdf")).expect("utf-8");
    let truncated = &cornell[..cornell.len() - 40];
    let e = measured::read(truncated.as_bytes(), ReadOptions::default()).expect_err("cut row");
    assert!(
        e.to_string().contains("spectral values") || e.to_string().contains("row ends"),
        "{e}"
    );
    let e = measured::read(
        cornell.replacen("0.872665", "0.8x2665", 1).as_bytes(),
        ReadOptions::default(),
    )
    .expect_err("bad number");
    assert!(
        e.to_string().contains("line") && e.to_string().contains("0.8x2665"),
        "{e}"
    );

    let mut astm = Vec::new();
    measured::astm::write(&mut astm, &scattered(&ggx(), 10)).expect("write");
    let astm = String::from_utf8(astm).expect("utf-8");
    let e = measured::read(
        astm.replace("NUM_POINTS 10", "NUM_POINTS 11").as_bytes(),
        ReadOptions::default(),
    )
    .expect_err("count");
    assert!(e.to_string().contains("NUM_POINTS says 11"), "{e}");
    let e = measured::read(
        astm.replace(",R,G,B", ",R,G").as_bytes(),
        ReadOptions::default(),
    )
    .expect_err("vars");
    assert!(e.to_string().contains("VARS lacks b"), "{e}");

    let mut utia = Vec::new();
    measured::utia::write(&mut utia, |_, _, _, _| [0.1, 0.2, 0.3]).expect("write");
    utia[8 * 12345..8 * 12346].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = measured::read(&utia, ReadOptions::default()).expect_err("nan");
    assert!(
        e.to_string().contains("UTIA") && e.to_string().contains("value 12345"),
        "{e}"
    );
    let e = measured::read(&utia[..utia.len() - 8], ReadOptions::default()).expect_err("short");
    assert!(
        e.to_string().contains("unrecognised") || e.to_string().contains("MERL"),
        "{e}"
    );
}

/// White paper is close to Lambertian: seen from normal incidence, its BRDF is nearly
/// flat in θ_o, while the reference value S = fr·cos θ_o falls with the cosine. The
/// import must return the flat one (imports before v2 returned S, and every sphere
/// rendered from them darkened towards its rim: 23–35 % against Mitsuba 3).
#[test]
fn rgl_import_returns_the_brdf_not_the_foreshortened_value() {
    let paper = measured::rgl::RglBrdf::parse(&shared("paper_white_rgb.bsdf")).expect("rgl");
    let wi = Vec3::from_spherical(0.0, 0.0);
    let at = |theta_o_deg: f64| {
        let wo = Vec3::from_spherical(theta_o_deg.to_radians(), 0.7);
        (paper.eval(wi, wo)[1], paper.eval_cosine(wi, wo)[1])
    };
    let (fr_10, s_10) = at(10.0);
    let (fr_70, s_70) = at(70.0);
    let fr_ratio = fr_70 / fr_10;
    let s_ratio = s_70 / s_10;
    assert!(
        (0.75..1.25).contains(&fr_ratio),
        "fr(70°)/fr(10°) = {fr_ratio}: paper's BRDF should be nearly flat"
    );
    assert!(
        (s_ratio - fr_ratio * 70f64.to_radians().cos() / 10f64.to_radians().cos()).abs() < 1e-6,
        "S carries cos θ_o: {s_ratio} vs {fr_ratio}"
    );
    // The import's provenance says which import it was; the old note is stale.
    let read =
        measured::read(&shared("paper_white_rgb.bsdf"), ReadOptions::default()).expect("rgl");
    let note = read.conversion.expect("a conversion note");
    assert!(note.starts_with("rgl import v2:"), "{note}");
    assert_eq!(measured::stale_import("rgl_bsdf", Some(&note)), None);
    let old =
        "RGL tensor evaluated as EPFL's powitacq_rgb at every MERL bin; θ beyond 85° unmeasured";
    assert!(measured::stale_import("rgl_bsdf", Some(old)).is_some_and(|why| why.contains("refit")));
    assert!(measured::stale_import("rgl_bsdf", None).is_some());
    assert_eq!(measured::stale_import("merl_binary", None), None);
}

#[test]
fn conversions_to_merl_layout_keep_the_data() {
    // RGL → MERL: the grid holds the reference evaluation, averaged over bins k and
    // 180 − k (the configuration and its mirrored reciprocal), which the MERL lookup's
    // φ_d fold treats as one.
    let paper = measured::rgl::RglBrdf::parse(&shared("paper_white_rgb.bsdf")).expect("rgl");
    let merl = measured::rgl_to_merl(&paper, 85.0).expect("tabulate");
    let idx = brdf::merl::index(20, 30, 40);
    let eval_bin = |k: usize| {
        let (l, v) = brdf::merl::bin_angles(20, 30, k).to_directions();
        paper.eval(l, v)[1]
    };
    let (direct, mirrored) = (eval_bin(40), eval_bin(140));
    assert!(
        (direct - mirrored).abs() > 1e-3 * direct,
        "the RGL model is not symmetric here: {direct} vs {mirrored}"
    );
    let want = 0.5 * (direct + mirrored);
    assert!((merl.value(1, idx).expect("measured") - want).abs() < 1e-6 * want.max(1.0));
    // Bin k = 0 is the mean of the pair and its reciprocal (l and v swapped), and not
    // a ridge above its neighbours, which the raw model was (17 % on average).
    let (l0, v0) = brdf::merl::bin_angles(20, 30, 0).to_directions();
    let want0 = 0.5 * (paper.eval(l0, v0)[1] + paper.eval(v0, l0)[1]);
    let got0 = merl
        .value(1, brdf::merl::index(20, 30, 0))
        .expect("measured");
    assert!(
        (got0 - want0).abs() < 1e-6 * want0.max(1.0),
        "{got0} vs {want0}"
    );
    let mut ratios = Vec::new();
    for i in 0..brdf::merl::THETA_H_RES {
        for j in 0..brdf::merl::THETA_D_RES {
            let at = |k| merl.value(1, brdf::merl::index(i, j, k));
            if let (Some(a), Some(b)) = (at(0), at(1))
                && b > 1e-6
            {
                ratios.push(a / b);
            }
        }
    }
    let mean_ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!(
        (mean_ratio - 1.0).abs() < 0.03,
        "bin 0 / bin 1 = {mean_ratio} on average"
    );
    // No seam: every row is symmetric about φ_d = π/2, so φ_d → 0⁺ and φ_d → π⁻ (the
    // fold of φ_d → 0⁻) read the same.
    for i in (0..brdf::merl::THETA_H_RES).step_by(7) {
        for j in (0..brdf::merl::THETA_D_RES).step_by(5) {
            for k in 1..brdf::merl::PHI_D_RES {
                let a = merl.value(1, brdf::merl::index(i, j, k));
                let b = merl.value(1, brdf::merl::index(i, j, brdf::merl::PHI_D_RES - k));
                assert_eq!(a, b, "bins ({i}, {j}, {k}) and its mirror");
            }
        }
    }
    let mut bytes = Vec::new();
    merl.write(&mut bytes).expect("write");
    assert_eq!(
        measured::read(&bytes, ReadOptions::default())
            .expect("read")
            .format,
        Format::MerlBinary
    );
    // Scattered → MERL by resampling: close to the model where samples are dense.
    let model = AnalyticModel::Lambert {
        kd: [0.5, 0.4, 0.3],
    };
    let resampled = measured::resample_to_merl(&scattered(&model, 20000), 0.1);
    let measured_bins = (0..brdf::merl::SAMPLES)
        .filter(|&i| resampled.value(0, i).is_some())
        .count();
    assert!(measured_bins > brdf::merl::SAMPLES / 4, "{measured_bins}");
    let v = resampled.value(0, idx).expect("a measured bin");
    assert!((v - 0.5 / std::f64::consts::PI).abs() < 1e-9, "{v}");
}

/// An RGL export read back by Specula's own reader stays within Elog 1e-3 of the
/// material (over the material's own MERL samples below 80°) for a GGX of α 0.25 and
/// the measured paper (its MERL-grid import). Sharp lobes lose more between the
/// tabulated incident angles towards grazing: a GGX of α 0.1 is held to 3e-3 and the
/// glossy cc_ibiza_sunset (its MERL grid, whose own (r, s) floor is 3.7e-2) to 5e-3
/// (docs/validation.md gives the figures).
#[test]
fn rgl_exports_read_back_within_elog_1e_3() {
    use brdf::fidelity::ElogSamples;
    use brdf::measured::rgl_write::{ExportOptions, export};
    let grid_of = |name: &str| match measured::read(&shared(name), ReadOptions::default())
        .expect("rgl")
        .data
    {
        Measurement::Merl(grid) => grid,
        Measurement::Samples(_) => unreachable!("RGL reads as a MERL grid"),
    };
    let (paper, ibiza) = (
        grid_of("paper_white_rgb.bsdf"),
        grid_of("cc_ibiza_sunset_rgb.bsdf"),
    );
    let sharp = AnalyticModel::Ggx {
        kd: [0.05, 0.1, 0.2],
        ks: [1.0; 3],
        alpha: 0.1,
        f0: 0.04,
    };
    let ggx = ggx();
    type Fr<'a> = &'a (dyn Fn(Vec3, Vec3) -> [f64; 3] + Sync);
    let cases: [(&str, Fr, f64); 4] = [
        ("ggx alpha 0.25", &|l, v| ggx.eval(l, v), 1e-3),
        (
            "paper_white_rgb",
            &|l, v| paper.eval_trilinear(l, v).map(|x| x.max(0.0)),
            1e-3,
        ),
        ("ggx alpha 0.1", &|l, v| sharp.eval(l, v), 3e-3),
        (
            "cc_ibiza_sunset_rgb",
            &|l, v| ibiza.eval_trilinear(l, v).map(|x| x.max(0.0)),
            5e-3,
        ),
    ];
    for (name, fr, bound) in cases {
        let bytes = export(fr, &ExportOptions::default()).expect("export");
        let back = measured::rgl::RglBrdf::parse(&bytes).expect("read back");
        let samples = ElogSamples::subsample(
            &Measurement::Merl(brdf::merl::MerlBrdf::tabulate(fr)),
            200_000,
            7,
        );
        let elog = samples
            .elog_of_brdf(&|l, v| back.eval(l, v))
            .expect("directions");
        eprintln!(
            "{name}: round-trip Elog {:.2e} (bound {bound:.0e}, {} bytes)",
            elog.overall,
            bytes.len()
        );
        assert!(elog.overall <= bound, "{name}: Elog {:.3e}", elog.overall);
    }
}
