//! Specula Studio driven through its accessibility tree by `egui_kittest`, against a
//! real server on a loopback port: open the library, search, select, start a fit and see
//! its live progress, sketch a stroke on the sketching plane, undo and redo, and save
//! the highlight to the library.

use std::time::{Duration, Instant};

use client::studio::{Detail, Studio, Tab};
use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

mod common;

/// Steps the UI until `done` holds (the workers answer on their own threads).
fn wait(harness: &mut Harness<'_, Studio>, what: &str, done: impl Fn(&Studio) -> bool) {
    let start = Instant::now();
    while !done(harness.state()) {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}: {:?}",
            harness.state()
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    harness.step();
    harness.step();
}

/// Focuses the text field labelled `label` and types into it, as a user does.
fn type_into(harness: &mut Harness<'_, Studio>, label: &str, text: &str) {
    harness.get_by_label(label).focus();
    harness.run_ok();
    harness.get_by_label(label).type_text(text);
    harness.run_ok();
}

#[test]
fn the_studio_browses_fits_and_edits_against_a_real_server() {
    let dir = std::env::temp_dir().join(format!("specula-studio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let studio = Studio::new(client::Client::new(&url, None));
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1100.0, 720.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);

    // The library: the demo materials and highlights.
    wait(&mut harness, "the demo library", |s| {
        s.materials.len() >= 4 && s.highlights.len() >= 3
    });
    harness.get_by_label("demo-clover");
    // Search narrows the grid.
    type_into(&mut harness, "Search", "gold");
    assert_eq!(harness.state().visible_items().len(), 1);
    assert!(harness.query_by_label("demo-clover").is_none());
    harness.get_by_label("demo-gold-ggx").click();
    wait(
        &mut harness,
        "the detail panel",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.name == "demo-gold-ggx"),
    );
    harness.get_by_label_contains("Material demo-gold-ggx");

    // A fit with live progress.
    let measurement = dir.join("m.txt");
    let model = brdf::analytic::AnalyticModel::Ggx {
        kd: [0.1; 3],
        ks: [1.0; 3],
        alpha: 0.2,
        f0: 0.04,
    };
    let merl = brdf::merl::MerlBrdf::tabulate(|l, v| brdf::analytic::Brdf::eval(&model, l, v));
    merl.write(std::io::BufWriter::new(
        std::fs::File::create(dir.join("m.binary")).expect("file"),
    ))
    .expect("write");
    let _ = measurement;
    harness.get_by_label("Fit").click();
    harness.run_ok();
    type_into(
        &mut harness,
        "Measurement file (drop one on the window, or give its path)",
        &dir.join("m.binary").display().to_string(),
    );
    harness.get_by_label("Start fit").click();
    wait(&mut harness, "the fit", |s| {
        matches!(s.fit.state.as_str(), "succeeded" | "failed" | "cancelled")
    });
    assert_eq!(
        harness.state().fit.state,
        "succeeded",
        "{:?}",
        harness.state()
    );
    assert!(!harness.state().fit.deltas.is_empty(), "δ was plotted live");
    harness.get_by_label_contains("New material");

    // The highlight editor: sketch, fit the stroke, undo, redo, save.
    harness.get_by_label("Highlight editor").click();
    wait(&mut harness, "the 3-D result", |s| {
        s.editor.preview.is_some()
    });
    assert_eq!(harness.state().tab, Tab::Highlight);
    let plane = harness.get_by_label("Sketching plane").rect();
    let before = harness.state().editor.model.clone();
    let at = |t: f64| {
        // An ellipse of semi-axes 0.3 and 0.15 (plane units; the canvas spans ±0.5).
        let (x, y) = (0.3 * t.cos(), 0.15 * t.sin());
        egui::pos2(
            plane.center().x + (x * plane.width() as f64) as f32,
            plane.center().y - (y * plane.height() as f64) as f32,
        )
    };
    harness.hover_at(at(0.0));
    harness.step();
    harness.drag_at(at(0.0));
    harness.step();
    for k in 1..=60 {
        harness.hover_at(at(std::f64::consts::TAU * k as f64 / 60.0));
        harness.step();
    }
    harness.drop_at(at(std::f64::consts::TAU));
    harness.step();
    assert!(
        harness.state().editor.stroke.len() > 40,
        "{:?}",
        harness.state().editor
    );
    harness.get_by_label("Fit stroke").click();
    harness.run_ok();
    let edited = harness.state().editor.model.clone();
    assert_eq!(harness.state().editor.edits.len(), 1);
    let r = |h: &brdf::highlight::Highlight, t: f64| h.key(brdf::highlight::Key::N).curve.radius(t);
    assert!((r(&edited, 0.0) - 0.3).abs() < 0.03, "{}", r(&edited, 0.0));
    assert!((r(&edited, std::f64::consts::FRAC_PI_2) - 0.15).abs() < 0.03);
    harness.get_by_label("Undo").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.model, before);
    harness.get_by_label("Redo").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.model, edited);
    harness.get_by_label("Sharper").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.edits.len(), 2);
    assert!(harness.state().editor.edit_ms.is_some_and(|ms| ms < 100.0));
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save", |s| s.saved.is_some());
    wait(&mut harness, "the reloaded library", |s| {
        s.highlights.len() >= 4
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unreachable_server_is_said_plainly() {
    let studio = Studio::new(client::Client::new("http://127.0.0.1:9", None));
    let mut harness = Harness::builder()
        .with_size(egui::vec2(900.0, 600.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
    wait(&mut harness, "the error", |s| s.error.is_some());
    harness.get_by_label_contains("cannot reach the server");
}
