//! The library, the 3-D viewer, the curve editor, a fit and the highlight editor,
//! driven as a user would through one session.

use super::*;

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
    // The grid orders by Elog as the library's sort=error does, and shows it.
    harness.get_by_label("Order").click();
    harness.run_ok();
    harness.get_by_label("error (Elog)").click();
    harness.run_ok();
    assert_eq!(harness.state().sort, client::studio::GridSort::Error);
    let by_error: Vec<String> = client::Client::new(&url, None)
        .query_materials(&client::MaterialFilter {
            sort: Some("error"),
            ..Default::default()
        })
        .expect("the library by error")
        .into_iter()
        .map(|m| m.name)
        .collect();
    let grid: Vec<String> = harness
        .state()
        .visible_items()
        .into_iter()
        .filter(|g| g.elog.is_some())
        .map(|g| g.name)
        .collect();
    assert_eq!(
        grid, by_error,
        "every demo material has an Elog, in the API's order"
    );
    assert!(
        harness.query_all_by_label_contains("Elog ").count() >= by_error.len(),
        "each material's Elog is shown under its thumbnail"
    );
    harness.state_mut().sort = client::studio::GridSort::Newest;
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

    // Export…: the material as glTF, where the artist says, with what it costs.
    harness.get_by_label("Export…").click();
    harness.run_ok();
    harness.get_by_label("glTF 2.0 (.glb)").click();
    harness.run_ok();
    assert!(
        harness
            .state()
            .export
            .path
            .ends_with("demo-gold-ggx-v1.glb")
    );
    let glb = dir.join("gold.glb");
    harness.state_mut().export.path = glb.display().to_string();
    click_then(&mut harness, "Save export", "the export", |s| {
        !s.export.busy && s.export.status.is_some()
    });
    let said = harness.state().export.status.clone().expect("status");
    let said = said.expect("exported");
    assert!(
        said.contains("Elog") && said.contains("the material's own"),
        "{said}"
    );
    harness.get_by_label_contains("Exported ");
    let bytes = std::fs::read(&glb).expect("the .glb");
    assert_eq!(&bytes[..4], b"glTF");

    // The 3-D viewer: orbit, move the light, compare with the measurement, plot, pick.
    harness.get_by_label("View in 3-D").click();
    wait(&mut harness, "the 3-D view", |s| {
        s.tab == Tab::Viewer && s.viewer.image.is_some()
    });
    // Save view: the view as shown, as a PNG of the view's size.
    wait(&mut harness, "the view between passes", |s| {
        s.viewer.save_ready()
    });
    let png = dir.join("view.png");
    harness.state_mut().viewer.save_path = png.display().to_string();
    click_then(&mut harness, "Save view", "the saved view", |s| {
        s.viewer.save_status.is_some()
    });
    let said = harness.state().viewer.save_status.clone().expect("status");
    assert!(
        said.as_ref().is_ok_and(|s| s.contains("Saved the view")),
        "{said:?}"
    );
    let saved = image::open(&png).expect("a PNG");
    assert!(
        saved.width() >= 64 && saved.width() == saved.height(),
        "{}x{}",
        saved.width(),
        saved.height()
    );
    // The sphere is there: the gold lit by the sun, not an empty background.
    let bright = saved.to_rgb8().pixels().filter(|p| p.0[0] > 100).count();
    assert!(bright > 50, "{bright} bright pixels");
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
    // A change of exposure alone shows the view's samples again, brighter: no new pass.
    wait(&mut harness, "the view to settle", |s| s.viewer.converged());
    let (renders, render_ms) = (
        harness.state().viewer.renders,
        harness.state().viewer.render_ms,
    );
    harness.state_mut().viewer.settings.exposure_ev = 1.0;
    wait(&mut harness, "the view at +1 EV", |s| {
        s.viewer.renders > renders
    });
    let viewer = &harness.state().viewer;
    assert_eq!(viewer.error, None);
    assert_eq!(
        viewer.render_ms, render_ms,
        "no pass drawn for an exposure change"
    );
    assert!(viewer.converged(), "the view is still whole");
    harness.state_mut().viewer.settings.exposure_ev = 0.0;
    wait(&mut harness, "the view at 0 EV", |s| {
        s.viewer.renders > renders + 1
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
    // The save is said by the material's name, not its id.
    let said = harness
        .state()
        .curves
        .as_ref()
        .and_then(|c| c.status.clone());
    assert_eq!(said, Some(format!("Saved as version 2 of {}", v2.name)));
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
