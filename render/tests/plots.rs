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
    let layout = plot::HeatmapLayout::new(side);
    let heat = plot::isf_heatmap(&data, &out.model, side).expect("heat map");
    assert_eq!(heat.dimensions(), (layout.width, layout.height));
    // Compare the two panels cell by cell where the measurement has data; a wrong model
    // (pseudo-random coefficients) is the control.
    let agreement = |img: &image::RgbaImage| {
        let [(mx, my), (fx, fy)] = layout.panel_px;
        let (mut compared, mut close) = (0u32, 0u32);
        for j in 0..side {
            // Row j from the top is s = 1 − (j + ½)/side: r runs up to 1 − s.
            for i in 0..j {
                let m = img.get_pixel(mx + i, my + j).0;
                let f = img.get_pixel(fx + i, fy + j).0;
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
    let bad = agreement(&plot::isf_heatmap(&data, &wrong, side).expect("heat map"));
    assert!(
        good > 0.7 && bad < 0.3,
        "agreement {good} (fit) vs {bad} (wrong model)"
    );

    // The curves and the convergence plot: their size, ink in the channels' colours
    // (the fitted lines) and dark text (the axes' labels).
    let curves = plot::boundary_curves(&data, &out.model, 200).expect("curves");
    let conv = plot::convergence(&out.report, 400, 240).expect("convergence");
    assert_eq!(conv.dimensions(), (510, 350));
    for img in [&curves, &conv] {
        let count = |p: &dyn Fn([u8; 4]) -> bool| img.pixels().filter(|px| p(px.0)).count();
        let red = count(&|[r, g, b, _]| r > 180 && g < 90 && b < 90);
        let ink = count(&|[r, g, b, _]| r < 90 && g < 90 && b < 90);
        assert!(red > 100 && ink > 300, "red {red}, ink {ink}");
    }
}

/// Series in a scatter chart are told apart by colour, in a legend whose text is drawn:
/// two series give two colours of markers, and the chart is the size asked for plus its
/// frame.
#[test]
fn a_scatter_chart_draws_each_series_in_its_colour_with_a_legend() {
    let series = [
        plot::Series {
            name: "isf curves".into(),
            points: vec![(4.0, 0.1), (8.0, 0.01), (16.0, 0.001)],
            joined: true,
        },
        plot::Series {
            name: "ggx".into(),
            points: vec![(5.0, 0.05)],
            joined: false,
        },
    ];
    let axes = plot::Axes {
        title: "a chart".into(),
        x_name: "coefficients".into(),
        y_name: "error".into(),
        log_x: false,
        y_reference: Some((0.002, "floor".into())),
    };
    let img = plot::scatter(&series, &axes, 400, 300).expect("chart");
    assert!(img.width() > 400 && img.height() > 300);
    let near = |c: [u8; 3]| {
        img.pixels()
            .filter(|p| (0..3).all(|k| (p.0[k] as i32 - c[k] as i32).abs() < 12))
            .count()
    };
    // Tableau blue, then Tableau red: the first two series.
    assert!(near([31, 119, 180]) > 50, "the first series");
    assert!(near([214, 39, 40]) > 20, "the second series");
    let log_x = plot::scatter(
        &series,
        &plot::Axes {
            log_x: true,
            ..axes
        },
        400,
        300,
    );
    assert_eq!(log_x.expect("log x").dimensions(), img.dimensions());
}
