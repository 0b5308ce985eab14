//! Specula Studio driven through its accessibility tree by `egui_kittest`, against a
//! real server on a loopback port: open the library, search, select; view a material in
//! 3-D (orbit, light gizmo, measured | fit | difference, plots, picking); drag a curve's
//! control point, undo and redo, save the curves and refit them; start a fit and see its
//! live progress; sketch a stroke on the sketching plane, paint, filter, replace an arc,
//! import an image, undo and redo, and save the highlight to the library.

use std::time::{Duration, Instant};

use client::studio::curves::Curve;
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

/// Presses at `from`, moves to `to` in steps, releases: a mouse drag.
fn drag(harness: &mut Harness<'_, Studio>, from: egui::Pos2, to: egui::Pos2) {
    harness.hover_at(from);
    harness.step();
    harness.drag_at(from);
    harness.step();
    for k in 1..=12 {
        harness.hover_at(from + (to - from) * (k as f32 / 12.0));
        harness.step();
    }
    harness.drop_at(to);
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

    // The 3-D viewer: orbit, move the light, compare with the measurement, plot, pick.
    harness.get_by_label("View in 3-D").click();
    wait(&mut harness, "the 3-D view", |s| {
        s.tab == Tab::Viewer && s.viewer.image.is_some()
    });
    let view = harness.get_by_label("3-D view").rect();
    let (yaw, renders) = (
        harness.state().viewer.settings.yaw_deg,
        harness.state().viewer.renders,
    );
    drag(
        &mut harness,
        view.center(),
        view.center() + egui::vec2(60.0, 0.0),
    );
    let turned = harness.state().viewer.settings.yaw_deg;
    assert!((yaw - turned - 30.0).abs() < 6.0, "{yaw} -> {turned}");
    wait(&mut harness, "a render of the new view", |s| {
        s.viewer.renders > renders
    });
    let gizmo = harness.get_by_label("Light direction").rect();
    let light = harness.state().viewer.settings.dir_to_light_world;
    drag(
        &mut harness,
        gizmo.center(),
        gizmo.center() + egui::vec2(-30.0, -20.0),
    );
    let moved = harness.state().viewer.settings.dir_to_light_world;
    assert_ne!(light, moved);
    assert!((moved.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-4);
    harness.get_by_label("Compare with measurement").click();
    wait(&mut harness, "measured | fit | difference", |s| {
        s.viewer.compare.is_some()
    });
    harness.get_by_label("measured | fit | difference");
    harness.get_by_label("Boundary curves").click();
    wait(&mut harness, "the curves plot", |s| {
        s.viewer.plot.as_ref().is_some_and(|p| p.0 == "curves")
    });
    let view = harness.get_by_label("3-D view").rect();
    harness.hover_at(view.center());
    harness.step();
    harness.drag_at(view.center());
    harness.step();
    harness.drop_at(view.center());
    harness.run_ok();
    assert!(harness.state().viewer.pick.is_some(), "a click picks");
    harness.get_by_label_contains("dominates here");

    // The curve editor: drag the r curve's control point, undo and redo by keyboard,
    // save as a new version, refit to rational form.
    harness.get_by_label("Library").click();
    harness.run_ok();
    harness.get_by_label("Edit curves").click();
    wait(&mut harness, "the curve editor", |s| {
        s.tab == Tab::Curves && s.curves.as_ref().is_some_and(|c| c.preview.is_some())
    });
    let canvas = harness.get_by_label("r curve sigma(r, 0)").rect();
    let editor = harness.state().curves.as_ref().expect("editor");
    let p1 = editor.control_on_screen(Curve::R, canvas);
    let control = editor.curves(0).1.control;
    drag(&mut harness, p1, p1 + egui::vec2(-20.0, -40.0));
    let editor = harness.state().curves.as_ref().expect("editor");
    let dragged = editor.curves(0).1.control;
    assert!(
        dragged[1] > control[1] && dragged[0] < control[0],
        "{control:?} -> {dragged:?}"
    );
    assert!(editor.can_undo());
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_ok();
    let curves = harness.state().curves.as_ref().expect("editor");
    assert_eq!(curves.curves(0).1.control, control, "Ctrl+Z undid the drag");
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    harness.run_ok();
    let curves = harness.state().curves.as_ref().expect("editor");
    assert_eq!(curves.curves(0).1.control, dragged, "Ctrl+Y redid it");
    let id = curves.material_id.clone();
    harness.get_by_label("Save curves").click();
    wait(&mut harness, "the saved curves", |s| {
        s.curves
            .as_ref()
            .and_then(|c| c.status.as_deref())
            .is_some_and(|t| t.starts_with("Saved as version 2"))
    });
    let api = client::Client::new(&url, None);
    let v2 = api.material(&id, None).expect("v2");
    assert_eq!((v2.version, v2.form), (2, proto::Form::Bezier));
    let errors = &v2.document.isf().expect("isf").provenance.errors;
    assert!(errors.iter().all(|e| e.einf.is_finite()), "{errors:?}");
    harness.get_by_label("Refit to rational").click();
    wait(&mut harness, "the refit", |s| {
        s.curves.as_ref().is_some_and(|c| {
            c.error.is_some()
                || c.status
                    .as_deref()
                    .is_some_and(|t| t.starts_with("Saved as version 3"))
        })
    });
    assert_eq!(
        harness
            .state()
            .curves
            .as_ref()
            .and_then(|c| c.error.clone()),
        None
    );
    assert_eq!(
        api.material(&id, None).expect("v3").form,
        proto::Form::Curves
    );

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
    // The colour zone, a filter, the brush, replace arc and image import: each one
    // undoable edit, each well under 100 ms.
    harness.get_by_label("Apply gradient").click();
    harness.run_ok();
    harness.get_by_label("Blur").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.edits.len(), 4);
    harness.get_by_label("Brush").click();
    harness.run_ok();
    drag(
        &mut harness,
        plane.center(),
        plane.center() + egui::vec2(40.0, 10.0),
    );
    assert_eq!(
        harness.state().editor.edits.len(),
        5,
        "{:?}",
        harness.state().editor
    );
    assert!(matches!(
        harness.state().editor.edits.last(),
        Some(proto::HighlightEdit::Brush { .. })
    ));
    harness.get_by_label("Replace arc").click();
    harness.run_ok();
    let left = r(&harness.state().editor.model, std::f64::consts::PI);
    let arc = |t: f64| {
        // The right-hand arc at radius 0.4, from −50° to 50°.
        let t = (-50.0 + 100.0 * t).to_radians();
        egui::pos2(
            plane.center().x + (0.4 * t.cos() * plane.width() as f64) as f32,
            plane.center().y - (0.4 * t.sin() * plane.height() as f64) as f32,
        )
    };
    harness.hover_at(arc(0.0));
    harness.step();
    harness.drag_at(arc(0.0));
    harness.step();
    for k in 1..=20 {
        harness.hover_at(arc(k as f64 / 20.0));
        harness.step();
    }
    harness.drop_at(arc(1.0));
    harness.step();
    harness.get_by_label("Fit stroke").click();
    harness.run_ok();
    let model = harness.state().editor.model.clone();
    assert!(
        (r(&model, 0.0) - 0.4).abs() < 0.04,
        "the arc moved: {}",
        r(&model, 0.0)
    );
    assert!(
        (r(&model, std::f64::consts::PI) - left).abs() < 1e-6,
        "the opposite side is kept"
    );
    let png = dir.join("layer.png");
    image::RgbImage::from_fn(16, 16, |x, _| image::Rgb([(x * 16) as u8, 80, 200]))
        .save(&png)
        .expect("png");
    type_into(&mut harness, "Image file", &png.display().to_string());
    harness.get_by_label("Import as colour layer").click();
    wait(&mut harness, "the imported layer", |s| {
        s.editor.edits.len() == 7 || s.editor.error.is_some()
    });
    assert_eq!(
        harness.state().editor.edits.len(),
        7,
        "{:?}",
        harness.state().editor
    );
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
    harness.get_by_label_contains("is unreachable");
    harness.get_by_label_contains("specula serve");
}

/// The viewer on the window's own wgpu device (the egui_wgpu path): the frame drawn in
/// the UI, read back from egui's rendering of the whole window, matches the CPU
/// reference render of the same scene within a tolerance. The window's snapshot is
/// written to `target/studio-snapshots/viewer.png` for inspection.
#[test]
fn the_viewer_draws_through_egui_wgpu_like_the_cpu_reference() {
    // As the render crate's GPU tests: lavapipe is installed by scripts/test.sh, and a
    // machine with no Vulkan or GL driver at all opts out explicitly.
    if std::env::var("SPECULA_SKIP_GPU_TESTS").is_ok_and(|v| v == "1") {
        eprintln!("skipping: SPECULA_SKIP_GPU_TESTS=1");
        return;
    }
    let dir = std::env::temp_dir().join(format!("specula-studio-wgpu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let state = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let mut studio = Studio::new(client::Client::new(&url, None));
    studio.attach_gpu(&state);
    assert!(
        studio.viewer.gpu.is_some(),
        "the renderer runs on the window's device: {:?}",
        studio.viewer.gpu_fallback
    );
    studio.pending_open = Some("demo-red-plastic".into());
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1100.0, 720.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            state,
        ))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
    wait(&mut harness, "the frame on the device", |s| {
        s.viewer.gpu.as_ref().is_some_and(|g| g.texture.is_some()) || s.viewer.error.is_some()
    });
    let viewer = &harness.state().viewer;
    assert_eq!(viewer.error, None);
    assert!(
        viewer.renderer.starts_with("egui_wgpu on"),
        "{}",
        viewer.renderer
    );
    let subject = viewer.subject.clone().expect("a subject");
    let scene = viewer.settings.scene(client::studio::viewer::VIEW_PX);

    let window = harness.render().expect("the window renders on wgpu");
    let snapshots =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/studio-snapshots");
    let _ = std::fs::create_dir_all(&snapshots);
    let _ = window.save(snapshots.join("viewer.png"));
    let ppp = harness.ctx.pixels_per_point();
    let rect = harness.get_by_label("3-D view").rect();
    let (x0, y0) = (
        (rect.min.x * ppp).round() as u32,
        (rect.min.y * ppp).round() as u32,
    );
    let side = client::studio::viewer::VIEW_PX;
    assert!((rect.width() * ppp - side as f32).abs() < 1.0, "{rect:?}");
    let shown = image::imageops::crop_imm(&window, x0, y0, side, side).to_image();

    let prepared = render::prepare(
        &scene,
        &render::SingleMaterial(subject.material),
        render::FileAccess::Denied,
    )
    .expect("scene");
    let reference = render::LinearImage {
        width: side,
        height: side,
        pixels: render::cpu::render(&prepared),
    }
    .to_srgb8(prepared.exposure_ev);
    let _ = reference.save(snapshots.join("viewer-cpu-reference.png"));
    let diffs: Vec<f64> = shown
        .pixels()
        .zip(reference.pixels())
        .flat_map(|(a, b)| (0..3).map(move |c| f64::from(a[c].abs_diff(b[c]))))
        .collect();
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64 / 255.0;
    let mut sorted = diffs.clone();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted[sorted.len() * 99 / 100] / 255.0;
    let lit = reference.pixels().filter(|p| p[0] > 40).count();
    assert!(
        lit > 2000,
        "the reference shows the sphere ({lit} lit pixels)"
    );
    assert!(
        mean < 0.01 && p99 < 0.08,
        "the drawn frame differs from the CPU reference: mean {mean:.4}, p99 {p99:.4}"
    );
    eprintln!("egui_wgpu frame vs CPU reference: mean |d| {mean:.4}, p99 {p99:.4}");

    // The editors, rendered the same way and written beside it for inspection.
    harness.state_mut().tab = Tab::Highlight;
    wait(&mut harness, "the highlight result", |s| {
        s.editor.preview.is_some()
    });
    let _ = harness
        .render()
        .expect("render")
        .save(snapshots.join("highlight-editor.png"));
    let id = harness
        .state()
        .viewer
        .subject
        .as_ref()
        .map(|s| s.id.clone())
        .expect("subject");
    harness.state_mut().open(id, false, true);
    wait(&mut harness, "the curve editor", |s| {
        s.curves.as_ref().is_some_and(|c| c.preview.is_some())
    });
    let _ = harness
        .render()
        .expect("render")
        .save(snapshots.join("curve-editor.png"));
    let _ = std::fs::remove_dir_all(&dir);
}
