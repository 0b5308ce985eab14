//! The plots of a fit of a known material: sizes, and the measured and fitted panels of
//! the heat map agreeing where the fit is good.

use brdf::cluster::IsfData;
use render::{fixtures, plot};

#[test]
fn plots_of_a_good_fit_show_the_fit_matching_the_measurement() {
    let merl = fixtures::ggx_measurement();
    let data = IsfData::from_merl(&merl);
    let options = brdf::fit::FitOptions {
        coefficients: 6,
        ..Default::default()
    };
    let out = brdf::fit::fit(&data, &options, &brdf::fit::no_observer).expect("fit");

    let side = 160;
    let heat = plot::isf_heatmap(&data, &out.model, side);
    assert_eq!(heat.dimensions(), (2 * side + 180, side + 120));
    // Compare the two panels cell by cell where the measurement has data; a wrong model
    // (pseudo-random coefficients) is the control.
    let agreement = |img: &image::RgbaImage| {
        let (margin, mut compared, mut close) = (60u32, 0u32, 0u32);
        for j in 0..side {
            for i in 0..side - j {
                let m = img.get_pixel(margin + i, margin + j).0;
                let f = img.get_pixel(2 * margin + side + i, margin + j).0;
                if m == [200, 200, 200, 255] || m == [250, 250, 248, 255] {
                    continue;
                }
                compared += 1;
                let d: i32 = (0..3).map(|c| (m[c] as i32 - f[c] as i32).abs()).sum();
                close += (d < 60) as u32;
            }
        }
        assert!(compared > 2000, "{compared}");
        close as f64 / compared as f64
    };
    let wrong = fixtures::random_isf(proto::Form::Curves, brdf::basis::Basis::Chebyshev, 5);
    let good = agreement(&heat);
    let bad = agreement(&plot::isf_heatmap(&data, &wrong, side));
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("render-tests");
    let _ = std::fs::create_dir_all(&dir);
    let _ = heat.save(dir.join("isf-heatmap.png"));
    assert!(
        good > 0.7 && bad < 0.3,
        "agreement {good} (fit) vs {bad} (wrong model)"
    );

    let curves = plot::boundary_curves(&data, &out.model, 200);
    assert_eq!(curves.dimensions(), (2 * 200 + 210, 200 + 140));
    let conv = plot::convergence(&out.report, 400, 240);
    assert_eq!(conv.dimensions(), (540, 380));
    for (name, img) in [("curves", &curves), ("convergence", &conv)] {
        let _ = img.save(dir.join(format!("{name}.png")));
    }
}
