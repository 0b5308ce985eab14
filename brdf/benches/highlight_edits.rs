//! What each highlight edit costs: every operation the CLI, the service and (later) the
//! editor apply, on a 3-key, 40-point asset with 128² layers, median of repeated runs,
//! plus reading and writing the asset file and evaluating the model. Prints a table.
//! `cargo bench -p specula-brdf --bench highlight_edits`.

use std::time::Instant;

use brdf::analytic::Brdf as _;
use brdf::geometry::Vec3;
use brdf::highlight_asset::{apply, from_asset, preset, to_asset};
use proto::{FilterKind, GradientKind, GradientStop, HighlightEdit, LayerName, ShapePreset};

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// The edits the bench times, by what the table calls them.
fn edits() -> Vec<(&'static str, HighlightEdit)> {
    let stroke: Vec<[f64; 2]> = (0..200)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 200.0;
            [0.3 * t.cos(), 0.15 * t.sin()]
        })
        .collect();
    let png = to_asset(&preset("smiley", 40).expect("smiley"), None)
        .expect("asset")
        .keys[0]
        .layers
        .intensity_png
        .clone();
    vec![
        (
            "scale (all keys)",
            HighlightEdit::Scale {
                factor: 0.8,
                key: None,
            },
        ),
        (
            "set_shape star (one key)",
            HighlightEdit::SetShape {
                shape: ShapePreset::Star {
                    spikes: 5,
                    inner: 0.1,
                    outer: 0.3,
                },
                points: 40,
                key: Some("t".into()),
            },
        ),
        (
            "fit_stroke, whole curve, 200 points",
            HighlightEdit::FitStroke {
                key: "n".into(),
                points: stroke.clone(),
                arc_rad: None,
            },
        ),
        (
            "fit_stroke, 90° arc",
            HighlightEdit::FitStroke {
                key: "n".into(),
                points: stroke.clone(),
                arc_rad: Some([0.0, std::f64::consts::FRAC_PI_2]),
            },
        ),
        (
            "gradient polar (one key)",
            HighlightEdit::Gradient {
                kind: GradientKind::Polar,
                stops: vec![
                    GradientStop {
                        at: 0.0,
                        rgb: [1.0, 0.8, 0.0],
                    },
                    GradientStop {
                        at: 1.0,
                        rgb: [0.0; 3],
                    },
                ],
                angle_deg: 0.0,
                layer: LayerName::Colour,
                key: Some("b".into()),
            },
        ),
        (
            "brush, 20 dabs (one key)",
            HighlightEdit::Brush {
                points: stroke.iter().step_by(10).copied().collect(),
                radius: 0.1,
                rgb: [1.0; 3],
                hardness: 0.5,
                layer: LayerName::Intensity,
                key: Some("n".into()),
            },
        ),
        (
            "gaussian σ = 2 px (one key)",
            HighlightEdit::Filter {
                filter: FilterKind::Gaussian,
                size: 2.0,
                key: Some("n".into()),
            },
        ),
        (
            "box r = 1 px (one key)",
            HighlightEdit::Filter {
                filter: FilterKind::Box,
                size: 1.0,
                key: Some("n".into()),
            },
        ),
        (
            "import a 128² PNG layer (one key)",
            HighlightEdit::ImportLayer {
                png,
                layer: LayerName::Intensity,
                key: Some("n".into()),
            },
        ),
    ]
}

fn main() {
    let base = preset("clover", 40).expect("clover");
    let edits = edits();
    println!("| operation | median ms |");
    println!("|---|---|");
    for (name, edit) in &edits {
        let ms = median_ms(15, || {
            let mut h = base.clone();
            apply(&mut h, edit).expect("edit");
        });
        println!("| {name} | {ms:.2} |");
    }
    let asset = to_asset(&base, None).expect("asset");
    let bytes = serde_json::to_vec_pretty(&asset).expect("json").len();
    println!(
        "| write the asset (3 × 2 PNG layers, {bytes} bytes) | {:.2} |",
        median_ms(15, || {
            to_asset(&base, None).expect("asset");
        })
    );
    println!(
        "| read and validate the asset | {:.2} |",
        median_ms(15, || {
            from_asset(&asset).expect("model");
        })
    );
    let (l, v) = (
        Vec3::new(0.2, 0.3, 0.93).normalized(),
        Vec3::new(-0.25, -0.3, 0.92).normalized(),
    );
    let n = 100_000;
    let ms = median_ms(5, || {
        let mut acc = 0.0;
        for k in 0..n {
            let t = k as f64 * 1e-6;
            acc += base.eval(l, Vec3::new(v.x + t, v.y, v.z).normalized())[0];
        }
        std::hint::black_box(acc);
    });
    println!(
        "| evaluate ρ(l, v), per million (CPU, f64) | {:.1} |",
        ms * 1e6 / n as f64
    );
}
