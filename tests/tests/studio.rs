//! Specula Studio driven through its accessibility tree by `egui_kittest`, against a
//! real server on a loopback port: open the library, search, select; view a material in
//! 3-D (orbit, light gizmo, measured | fit | difference, plots, picking); drag a curve's
//! control point, undo and redo, save the curves and refit them; start a fit and see its
//! live progress; sketch a stroke on the sketching plane, paint, filter, replace an arc,
//! import an image, undo and redo, and save the highlight to the library.

use std::time::{Duration, Instant};

use client::studio::curves::Curve;
use client::studio::{Detail, FitPhase, ItemRef, OpenAs, Studio, Tab};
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

/// Clicks the widget labelled `label`, then steps until `done` holds.
fn click_then(
    harness: &mut Harness<'_, Studio>,
    label: &str,
    what: &str,
    done: impl Fn(&Studio) -> bool,
) {
    harness.get_by_label(label).click();
    wait(harness, what, done);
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
    click_then(
        &mut harness,
        "demo-gold-ggx",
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
    // Drawn here, from the viewer's camera and light (the material's measurement was
    // fetched from the server), not from the server's preset camera.
    let note = harness.state().viewer.compare.as_ref().map(|c| c.1.clone());
    assert_eq!(
        note.as_deref(),
        Some("from this view and light, rendered here")
    );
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
    wait(&mut harness, "the fit", |s| s.fit.phase.ended());
    assert_eq!(
        harness.state().fit.phase,
        FitPhase::Job(proto::JobState::Succeeded),
        "{:?}",
        harness.state()
    );
    assert!(!harness.state().fit.deltas.is_empty(), "δ was plotted live");
    // The result opens in the viewer.
    let made = harness
        .state()
        .fit
        .material
        .clone()
        .expect("the new material");
    wait(&mut harness, "the fitted material in the viewer", |s| {
        s.tab == Tab::Viewer && s.viewer.subject.as_ref().is_some_and(|v| v.id == made)
    });

    // The highlight editor: sketch, fit the stroke, undo, redo, save.
    harness.get_by_label("Highlight editor").click();
    wait(&mut harness, "the 3-D result", |s| {
        s.editor.preview.is_some()
    });
    assert_eq!(harness.state().tab, Tab::Highlight);
    let plane = harness.get_by_label("Sketching plane").rect();
    let before = harness.state().editor.model.clone();
    // A plane point (x, y) on the canvas, which shows the plane upright as the object
    // does: (right, up) = (−y, x); the canvas spans ±0.5.
    let on_canvas = |[x, y]: [f64; 2]| {
        let [right, up] = brdf::highlight::plane_to_image([x, y]);
        egui::pos2(
            plane.center().x + (right * plane.width() as f64) as f32,
            plane.center().y - (up * plane.height() as f64) as f32,
        )
    };
    // An ellipse of semi-axes 0.3 and 0.15 (plane units).
    let at = |t: f64| on_canvas([0.3 * t.cos(), 0.15 * t.sin()]);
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
        Some(proto::HighlightEdit::Brush {
            layer: proto::LayerName::Colour,
            ..
        })
    ));
    // Over black only brightness shows: the brush can paint it.
    harness.get_by_label("Brightness").click();
    harness.run_ok();
    drag(
        &mut harness,
        plane.center() + egui::vec2(-30.0, 0.0),
        plane.center() + egui::vec2(-30.0, 30.0),
    );
    assert!(matches!(
        harness.state().editor.edits.last(),
        Some(proto::HighlightEdit::Brush {
            layer: proto::LayerName::Intensity,
            ..
        })
    ));
    harness.get_by_label("Colour").click();
    harness.run_ok();
    harness.get_by_label("Replace arc").click();
    harness.run_ok();
    let left = r(&harness.state().editor.model, std::f64::consts::PI);
    let arc = |t: f64| {
        // The arc around the plane's +x at radius 0.4, from −50° to 50°.
        let t = (-50.0 + 100.0 * t).to_radians();
        on_canvas([0.4 * t.cos(), 0.4 * t.sin()])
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
        s.editor.edits.len() == 8 || s.editor.error.is_some()
    });
    assert_eq!(
        harness.state().editor.edits.len(),
        8,
        "{:?}",
        harness.state().editor
    );
    assert!(harness.state().editor.edit_ms.is_some_and(|ms| ms < 100.0));
    // A new outline re-maps the painting by default; chosen, it starts white instead,
    // as one undoable action.
    let painted = harness.state().editor.model.clone();
    harness.get_by_label("starts white").click();
    harness.run_ok();
    harness.get_by_label("Star").click();
    harness.run_ok();
    let fresh = brdf::highlight_asset::preset("circle", 40).expect("preset");
    let layers = |h: &brdf::highlight::Highlight| h.key(brdf::highlight::Key::N).layers.clone();
    let reset = layers(&harness.state().editor.model);
    assert_eq!(harness.state().editor.edits.len(), 12);
    assert!(
        reset
            .colour
            .iter()
            .flatten()
            .all(|c| (c - 1.0).abs() < 1e-6),
        "the colour is white again"
    );
    assert_eq!(
        reset.parametrization,
        brdf::highlight::Parametrization::Polar
    );
    assert_eq!(reset.size, layers(&fresh).size);
    let max_diff = reset
        .intensity
        .iter()
        .zip(&layers(&fresh).intensity)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        max_diff < 1e-6,
        "the brightness is a new asset's fade: {max_diff}"
    );
    assert_ne!(layers(&painted), reset);
    harness.get_by_label("Undo").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.model, painted);
    assert_eq!(harness.state().editor.edits.len(), 8);
    harness.get_by_label("Redo").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.edits.len(), 12);
    harness.get_by_label("keeps the painting").click();
    harness.run_ok();
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save", |s| s.saved.is_some());
    wait(&mut harness, "the reloaded library", |s| {
        s.highlights.len() >= 4
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Studio opens on a server that is not there yet, says so, keeps retrying, and
/// loads the library once the server is up.
#[test]
fn an_unreachable_server_is_said_plainly_and_retried() {
    // A free port, closed again: nothing listens there yet.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port();
    let url = format!("http://127.0.0.1:{port}");
    let studio = Studio::new(client::Client::new(&url, None));
    let mut harness = Harness::builder()
        .with_size(egui::vec2(900.0, 600.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
    wait(&mut harness, "the error", |s| s.error.is_some());
    harness.get_by_label_contains("is unreachable");
    harness.get_by_label_contains("specula serve");
    harness.get_by_label_contains("retrying every");
    let dir = std::env::temp_dir().join(format!("specula-studio-late-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, _) = common::start_server_at(&dir, true, &format!("127.0.0.1:{port}"));
    wait(&mut harness, "the library once the server is up", |s| {
        s.error.is_none() && !s.materials.is_empty()
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// The viewer, checked to have drawn its last frame on the window's device, unfailed.
fn drawn_on_device<'h>(harness: &'h Harness<'_, Studio>) -> &'h client::studio::viewer::Viewer {
    let viewer = &harness.state().viewer;
    assert_eq!(viewer.error, None);
    assert!(
        viewer.renderer.starts_with("egui_wgpu on"),
        "{}",
        viewer.renderer
    );
    viewer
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
    let viewer = drawn_on_device(&harness);
    let subject = viewer.subject.clone().expect("a subject");
    let side = viewer.view_px;
    let scene = viewer.settings.scene(side, viewer.spp_shown);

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
    assert!((rect.width() * ppp - side as f32).abs() < 1.0, "{rect:?}");
    assert!(
        side > client::studio::viewer::VIEW_PX,
        "the view fills the window: {side} px"
    );
    let shown = image::imageops::crop_imm(&window, x0, y0, side, side).to_image();

    let prepared = render::prepare(
        &scene,
        &render::SingleMaterial(std::sync::Arc::clone(&subject.material)),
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

    // Under the sky the view refines in passes, and on the device they add up there:
    // the converged frame is the sample-weighted mean of every pass (each continuing
    // the sample sequences), as the host adds them up, and not the last pass alone.
    harness.set_size(egui::vec2(640.0, 560.0));
    harness.state_mut().viewer.settings.lighting = client::studio::viewer::Lighting::Sky;
    harness.state_mut().viewer.invalidate();
    harness.step();
    wait(&mut harness, "the sky view to converge", |s| {
        s.viewer.converged() || s.viewer.error.is_some()
    });
    let viewer = drawn_on_device(&harness);
    let (side, passes) = (viewer.view_px, viewer.settings.passes_spp().to_vec());
    let total = *passes.last().expect("passes");
    assert_eq!(viewer.spp_shown, total);
    let prepared = render::prepare(
        &viewer.settings.scene(side, total),
        &render::SingleMaterial(std::sync::Arc::clone(&subject.material)),
        render::FileAccess::Denied,
    )
    .expect("scene");
    let host_gpu = render::gpu::GpuRenderer::new().expect("a headless device");
    let (mut sum, mut last_pass, mut done) =
        (vec![[0.0f32; 4]; (side * side) as usize], Vec::new(), 0);
    for &upto in &passes {
        let mut pass = prepared.clone();
        render::progressive::continue_sequences(&mut pass, done, upto - done);
        let (pixels, _) = host_gpu.render(&pass).expect("pass");
        for (s, p) in sum.iter_mut().zip(&pixels) {
            for c in 0..4 {
                s[c] += (upto - done) as f32 * p[c];
            }
        }
        (last_pass, done) = (pixels, upto);
    }
    let encode = |pixels: Vec<[f32; 4]>| {
        render::LinearImage {
            width: side,
            height: side,
            pixels,
        }
        .to_srgb8(prepared.exposure_ev)
    };
    let host_mean = encode(sum.iter().map(|s| s.map(|v| v / total as f32)).collect());
    let last_pass = encode(last_pass);
    let window = harness.render().expect("the window renders on wgpu");
    let rect = harness.get_by_label("3-D view").rect();
    // On the narrow window the side panel gives way: it does not cover the view.
    let side_panel = harness.get_by_label("Compare with measurement").rect();
    assert!(
        side_panel.min.x >= rect.max.x && side_panel.max.x <= 640.0,
        "the side panel {side_panel:?} beside the view {rect:?}"
    );
    let (x0, y0) = (
        (rect.min.x * ppp).round() as u32,
        (rect.min.y * ppp).round() as u32,
    );
    let shown = image::imageops::crop_imm(&window, x0, y0, side, side).to_image();
    let mean_abs = |other: &image::RgbaImage| {
        let sum: u64 = shown
            .pixels()
            .zip(other.pixels())
            .flat_map(|(a, b)| (0..3).map(move |c| u64::from(a[c].abs_diff(b[c]))))
            .sum();
        sum as f64 / (3 * side * side) as f64 / 255.0
    };
    let _ = window.save(snapshots.join("viewer-narrow-sky.png"));
    let (to_mean, to_last) = (mean_abs(&host_mean), mean_abs(&last_pass));
    eprintln!(
        "converged sky frame, {side} px: mean |d| {to_mean:.5} to the passes' mean, \
         {to_last:.5} to the last pass alone"
    );
    assert!(
        to_mean < 0.002 && to_mean < 0.5 * to_last,
        "the converged frame is the passes' mean: mean |d| {to_mean:.5} to it, \
         {to_last:.5} to the last pass alone"
    );
    harness.set_size(egui::vec2(1100.0, 720.0));
    harness.state_mut().viewer.settings.lighting = client::studio::viewer::Lighting::Sun;

    // The editors, rendered the same way and written beside it for inspection.
    harness.state_mut().tab = Tab::Highlight;
    wait(&mut harness, "the highlight result", |s| {
        s.editor.preview.is_some()
    });
    // The result takes the room the plane and the colour zone leave: larger than the
    // 240 px it had, with the colour zone still beside the plane.
    let (plane, import) = (
        harness.get_by_label("Sketching plane").rect(),
        harness.get_by_label("Import as colour layer").rect(),
    );
    assert!(
        harness.state().editor.result_px >= 280,
        "{}",
        harness.state().editor.result_px
    );
    assert!(import.min.x > plane.max.x, "{import:?} beside {plane:?}");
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
    harness
        .state_mut()
        .open(ItemRef::material(&id, None), OpenAs::CurveEditor);
    wait(&mut harness, "the curve editor", |s| {
        s.curves.as_ref().is_some_and(|c| c.preview.is_some())
    });
    let _ = harness
        .render()
        .expect("render")
        .save(snapshots.join("curve-editor.png"));
    // The library, once its thumbnails are in.
    harness.state_mut().tab = Tab::Library;
    harness.state_mut().select(ItemRef::material(&id, None));
    wait(&mut harness, "the thumbnails and the detail", |s| {
        s.detail.is_some() && s.thumbnails_loaded() >= s.visible_items().len()
    });
    let _ = harness
        .render()
        .expect("render")
        .save(snapshots.join("library.png"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The library answers clicks and every view says which version it shows: a thumbnail
/// click selects (and frames) its item, the grid wraps so that every item shows, the
/// count has its plural, a version picked in the list is the one the viewer opens,
/// revert, rename and retag each make one new version with a note, the curve editor and
/// the highlight editor save with the note typed, and a highlight edited from an older
/// version saves on top of that version.
#[test]
fn versions_are_true_and_the_library_answers_clicks() {
    let dir = std::env::temp_dir().join(format!("specula-studio-v-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let api = client::Client::new(&url, None);
    // Enough items for two rows of the grid.
    for k in 0..4 {
        api.create_highlight(&proto::NewHighlight {
            name: Some(format!("extra-{k}")),
            tags: Some(vec!["extra".into(), "shiny".into()]),
            preset: Some("petals".into()),
            ..Default::default()
        })
        .expect("highlight");
    }
    let studio = Studio::new(client::Client::new(&url, None));
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1100.0, 720.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
    wait(&mut harness, "the demo library", |s| {
        s.materials.len() >= 4 && s.highlights.len() >= 7
    });
    let total = harness.state().visible_items().len();
    assert!(total >= 11, "{total} items");
    harness.get_by_label(&format!("{total} items"));
    // Every item shows, left of the detail panel.
    let panel_left = harness.get_by_label("Details").rect().min.x;
    for g in harness.state().visible_items() {
        let cell = harness
            .get_by_label(&format!("Thumbnail of {}", g.name))
            .rect();
        assert!(
            cell.max.x <= panel_left && cell.max.y <= 720.0,
            "{} is cut off at {cell:?} (the panel starts at x = {panel_left})",
            g.name
        );
    }
    type_into(&mut harness, "Search", "clover");
    harness.get_by_label("1 item");
    harness.state_mut().search.clear();
    harness.run_ok();

    // A thumbnail click selects its item.
    click_then(
        &mut harness,
        "Thumbnail of demo-clover",
        "the clover's details",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.name == "demo-clover"),
    );
    assert!(harness.state().selected.is_some());

    // An analytic material has no curves to edit: the button is disabled.
    harness
        .get_by_label("Thumbnail of demo-red-plastic-ggx")
        .click();
    wait(
        &mut harness,
        "the analytic material's details",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.name == "demo-red-plastic-ggx"),
    );
    harness.get_by_label("Edit curves").click();
    harness.run_ok();
    assert_eq!(harness.state().tab, Tab::Library);

    // A second version made elsewhere; the Studio shows v2, then v1 when picked.
    let gold = harness
        .state()
        .materials
        .iter()
        .find(|m| m.name == "demo-gold-ggx")
        .expect("gold")
        .id
        .clone();
    let v1 = api.material(&gold, None).expect("v1");
    api.patch_material(
        &gold,
        &proto::MaterialPatch {
            description: Some("edited elsewhere".into()),
            note: Some("a description".into()),
            ..Default::default()
        },
    )
    .expect("v2");
    harness.get_by_label("Reload").click();
    wait(&mut harness, "the reload", |s| {
        s.materials
            .iter()
            .any(|m| m.id == gold && m.latest_version == 2)
    });
    click_then(
        &mut harness,
        "Thumbnail of demo-gold-ggx",
        "gold v2",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.id == gold && m.version == 2),
    );
    harness.get_by_label("version 2 of 2");
    harness.get_by_label("note: a description");
    click_then(
        &mut harness,
        "v1",
        "gold v1",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 1),
    );
    harness.get_by_label("View in 3-D").click();
    wait(&mut harness, "v1 in the viewer", |s| {
        s.tab == Tab::Viewer
            && s.viewer
                .subject
                .as_ref()
                .is_some_and(|v| v.id == gold && v.version == 1)
    });
    harness.get_by_label_contains("version 1 of 2");

    // Revert to v1: version 3 is v1's document, with a note.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Revert to v1",
        "the revert",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 3),
    );
    let v3 = api.material(&gold, None).expect("v3");
    assert_eq!(v3.note, "revert to v1");
    assert_eq!(v3.document, v1.document);
    assert_eq!(
        v3.report, v1.report,
        "the fit report comes back with the fit"
    );

    // Rename and retag, the tag completed from the library's tags.
    harness.state_mut().detail_fields.name = "gold, renamed".into();
    harness.run_ok();
    click_then(
        &mut harness,
        "Rename",
        "the rename",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 4),
    );
    assert_eq!(api.material(&gold, None).expect("v4").name, "gold, renamed");
    harness.state_mut().detail_fields.tags = "demo, metal, shi".into();
    harness.run_ok();
    harness.get_by_label("shiny").click();
    harness.run_ok();
    assert_eq!(harness.state().detail_fields.tags, "demo, metal, shiny, ");
    click_then(
        &mut harness,
        "Set tags",
        "the retag",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 5),
    );
    assert_eq!(
        api.material(&gold, None).expect("v5").tags,
        ["demo", "metal", "shiny"]
    );

    // The curve editor opens the version shown and saves with the note typed.
    click_then(
        &mut harness,
        "v1",
        "gold v1 again",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 1),
    );
    harness.get_by_label("Edit curves").click();
    wait(&mut harness, "the curve editor on v1", |s| {
        s.curves
            .as_ref()
            .is_some_and(|c| c.opened_version == 1 && c.base_version == 5 && c.preview.is_some())
    });
    type_into(&mut harness, "Version note", "warmer rim");
    assert_eq!(
        harness.state().curves.as_ref().map(|c| c.note.as_str()),
        Some("warmer rim")
    );
    harness.get_by_label("Save curves").click();
    wait(&mut harness, "the saved curves", |s| {
        s.curves
            .as_ref()
            .and_then(|c| c.status.as_deref())
            .is_some_and(|t| t.starts_with("Saved as version 6"))
    });
    assert_eq!(api.material(&gold, None).expect("v6").note, "warmer rim");
    // The weight slider has a sane speed: 26 px change a weight by less than 2×.
    let slider = harness.get_by_label("r weight").rect();
    let at = slider.left_center() + egui::vec2(60.0, 0.0);
    drag(&mut harness, at, at);
    let w_at = harness
        .state()
        .curves
        .as_ref()
        .expect("editor")
        .curves(0)
        .1
        .weight;
    drag(&mut harness, at, at + egui::vec2(26.0, 0.0));
    let w_moved = harness
        .state()
        .curves
        .as_ref()
        .expect("editor")
        .curves(0)
        .1
        .weight;
    let ratio = w_moved / w_at;
    assert!(
        (1.2..2.0).contains(&ratio),
        "26 px moved the weight from {w_at} to {w_moved}"
    );

    // A highlight: edit and save with a note, then edit v1 and save on top of it.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-smiley",
        "the smiley",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.name == "demo-smiley"),
    );
    let smiley = harness
        .state()
        .detail
        .as_ref()
        .map(|d| d.item().id)
        .expect("id");
    harness.get_by_label("Edit this highlight").click();
    harness.run_ok();
    harness.get_by_label("Sharper").click();
    harness.run_ok();
    type_into(&mut harness, "Version note", "sharper");
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save", |s| s.saved.is_some());
    let h2 = api.highlight(&smiley, None).expect("h2");
    assert_eq!((h2.version, h2.note.as_str()), (2, "sharper"));
    assert!(
        harness.state().editor.edits.is_empty(),
        "a second save sends only new edits"
    );
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-smiley",
        "smiley v2",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.version == 2),
    );
    click_then(
        &mut harness,
        "v1",
        "smiley v1",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.version == 1),
    );
    harness.get_by_label("Edit this highlight").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.revert_to, Some(1));
    harness.get_by_label("Glossier").click();
    harness.run_ok();
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save on v1", |s| {
        s.editor.revert_to.is_none() && s.editor.edits.is_empty()
    });
    let h3 = api.highlight(&smiley, None).expect("h3");
    assert_eq!((h3.version, h3.base_version), (3, 1));

    // An analytic material's parameters move live and save as a new version.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-red-plastic-ggx",
        "the analytic material",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.name == "demo-red-plastic-ggx"),
    );
    let ggx = harness
        .state()
        .detail
        .as_ref()
        .map(|d| d.item().id)
        .expect("id");
    let alpha_of = |m: &proto::Material| match &m.document {
        proto::MaterialDocument::Analytic(a) => match a.lobes[0].get("alpha") {
            Some(proto::ParamValue::Scalar(v)) => *v,
            other => panic!("alpha is {other:?}"),
        },
        proto::MaterialDocument::Isf(_) => panic!("not analytic"),
    };
    let alpha_before = alpha_of(&api.material(&ggx, None).expect("ggx"));
    click_then(&mut harness, "View in 3-D", "the sliders", |s| {
        s.tab == Tab::Viewer && s.viewer.analytic.is_some() && s.viewer.spp_shown > 0
    });
    let renders = harness.state().viewer.renders;
    let slider = harness.get_by_label("alpha").rect();
    drag(
        &mut harness,
        slider.left_center() + egui::vec2(10.0, 0.0),
        slider.left_center() + egui::vec2(80.0, 0.0),
    );
    wait(&mut harness, "a render of the edit", |s| {
        s.viewer.renders > renders
    });
    type_into(&mut harness, "Version note", "rougher");
    click_then(
        &mut harness,
        "Save parameters",
        "the saved parameters",
        |s| {
            s.viewer
                .analytic
                .as_ref()
                .and_then(|a| a.status.as_deref())
                .is_some_and(|t| t.starts_with("Saved as version 2"))
        },
    );
    let saved = api.material(&ggx, None).expect("ggx v2");
    assert_eq!(saved.note, "rougher");
    assert!(
        (alpha_of(&saved) - alpha_before).abs() > 1e-4,
        "alpha moved from {alpha_before} to {}",
        alpha_of(&saved)
    );

    // Archive: out of the grid, still shown by id; restore brings it back.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-red-plastic-ggx",
        "the analytic material again",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.id == ggx && m.version == 2),
    );
    click_then(&mut harness, "Archive", "the archive", |s| {
        matches!(&s.detail, Some(Detail::Material(m)) if m.version == 3 && m.archived)
            && !s.materials.iter().any(|m| m.id == ggx)
    });
    harness.get_by_label("archived: not in the library list");
    let archived = api.material(&ggx, None).expect("still read by id");
    assert!(archived.archived);
    assert_eq!(archived.note, "archived");
    assert!(
        api.materials(None, None)
            .expect("list")
            .iter()
            .all(|m| m.id != ggx)
    );
    click_then(&mut harness, "Restore to the library", "the restore", |s| {
        matches!(&s.detail, Some(Detail::Material(m)) if m.version == 4 && !m.archived)
            && s.materials.iter().any(|m| m.id == ggx)
    });
    assert_eq!(api.material(&ggx, None).expect("v4").note, "restored");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The sketching plane shows what the object shows: a white image with a red mark in
/// its upper-left quadrant, imported into a circle highlight, lands up and left on the
/// canvas, and up and left of the highlight's centre on the rendered sphere.
#[test]
fn the_sketching_plane_is_oriented_like_the_object() {
    use brdf::highlight::Key;
    let side = 32usize;
    let mut img = image::RgbImage::from_pixel(side as u32, side as u32, image::Rgb([255; 3]));
    for y in 4..12 {
        for x in 4..12 {
            img.put_pixel(x, y, image::Rgb([255, 0, 0]));
        }
    }
    let path = std::env::temp_dir().join(format!("specula-mark-{}.png", std::process::id()));
    img.save(&path).expect("png");
    let png = client::png_base64_of_image(&path).expect("base64");
    let _ = std::fs::remove_file(&path);
    let mut model = brdf::highlight_asset::preset("circle", 40).expect("circle");
    brdf::highlight_asset::apply(
        &mut model,
        &proto::HighlightEdit::ImportLayer {
            png,
            layer: proto::LayerName::Colour,
            key: None,
        },
    )
    .expect("import");

    // Where red sits against the centre of what is lit, in (right, up) pixels.
    let red_offset = |w: usize, h: usize, lit_above: f64, px: &dyn Fn(usize, usize) -> [u8; 3]| {
        let (mut lit, mut red) = (([0.0f64; 2], 0.0f64), ([0.0f64; 2], 0.0f64));
        for y in 0..h {
            for x in 0..w {
                let [r, g, b] = px(x, y);
                let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
                if r + g + b > lit_above {
                    lit.0[0] += x as f64;
                    lit.0[1] += y as f64;
                    lit.1 += 1.0;
                }
                if r > 40.0 && r > g + 60.0 && r > b + 60.0 {
                    red.0[0] += x as f64;
                    red.0[1] += y as f64;
                    red.1 += 1.0;
                }
            }
        }
        assert!(red.1 > 3.0 && lit.1 > 10.0, "red {red:?}, lit {lit:?}");
        [
            red.0[0] / red.1 - lit.0[0] / lit.1,
            -(red.0[1] / red.1 - lit.0[1] / lit.1),
        ]
    };
    let n = 128;
    let canvas = client::studio::plane_picture(&model, Key::N, n);
    // Outside the curve the canvas is grey 24 (a sum of 72).
    let on_canvas = red_offset(n, n, 150.0, &|x, y| {
        let k = (y * n + x) * 4;
        [canvas[k], canvas[k + 1], canvas[k + 2]]
    });
    assert!(
        on_canvas[0] < -2.0 && on_canvas[1] > 2.0,
        "the mark is up and left on the canvas: {on_canvas:?}"
    );
    let renderer = render::Renderer::new();
    let sphere = |m: brdf::highlight::Highlight| {
        renderer
            .strip(
                &[std::sync::Arc::new(render::RenderMaterial::Highlight(
                    std::sync::Arc::new(m),
                ))],
                proto::ScenePreset::Sphere,
                proto::LightPreset::Sun,
                192,
            )
            .expect("render")
            .0
    };
    let shot = sphere(model);
    // The diffuse sphere is below a sum of ~400; the highlight above.
    let on_sphere = red_offset(192, 192, 600.0, &|x, y| {
        let p = shot.get_pixel(x as u32, y as u32);
        [p[0], p[1], p[2]]
    });
    assert!(
        on_sphere[0] < -1.0 && on_sphere[1] > 1.0,
        "the mark is up and left on the sphere: {on_sphere:?}"
    );
    eprintln!("red mark offset: canvas {on_canvas:?} px, sphere {on_sphere:?} px");
}
