//! The viewer drawing on the window's own wgpu device (egui_wgpu): its frame against
//! the CPU reference, its passes adding up there, a new exposure without new samples,
//! and the snapshots of every tab.

use super::*;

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
    let mean_abs = |shown: &image::RgbaImage, other: &image::RgbaImage| {
        let sum: u64 = shown
            .pixels()
            .zip(other.pixels())
            .flat_map(|(a, b)| (0..3).map(move |c| u64::from(a[c].abs_diff(b[c]))))
            .sum();
        sum as f64 / (3 * side * side) as f64 / 255.0
    };
    let _ = window.save(snapshots.join("viewer-narrow-sky.png"));
    let (to_mean, to_last) = (mean_abs(&shown, &host_mean), mean_abs(&shown, &last_pass));
    eprintln!(
        "converged sky frame, {side} px: mean |d| {to_mean:.5} to the passes' mean, \
         {to_last:.5} to the last pass alone"
    );
    assert!(
        to_mean < 0.002 && to_mean < 0.5 * to_last,
        "the converged frame is the passes' mean: mean |d| {to_mean:.5} to it, \
         {to_last:.5} to the last pass alone"
    );

    // Save view reads the device's mean back: the PNG is the passes' mean too.
    let png = snapshots.join("saved-view.png");
    harness.state_mut().viewer.save_path = png.display().to_string();
    harness.get_by_label("Save view").click();
    wait(&mut harness, "the saved view", |s| {
        s.viewer.save_status.is_some()
    });
    let said = harness.state().viewer.save_status.clone().expect("status");
    assert!(said.is_ok(), "{said:?}");
    let saved = image::open(&png).expect("a PNG").to_rgba8();
    let to_saved = mean_abs(&saved, &host_mean);
    assert!(
        to_saved < 0.002,
        "the saved view: mean |d| {to_saved:.5} to the passes' mean"
    );

    // A change of exposure alone shows the same samples again, encoded at the new
    // exposure on the device: no new pass, still converged at every sample.
    let (renders, refine_ms) = (
        harness.state().viewer.renders,
        harness.state().viewer.refine_ms,
    );
    harness.state_mut().viewer.settings.exposure_ev = 1.0;
    harness.step();
    wait(&mut harness, "the view at +1 EV", |s| {
        (s.viewer.renders > renders && s.viewer.converged()) || s.viewer.error.is_some()
    });
    let viewer = drawn_on_device(&harness);
    assert_eq!(viewer.spp_shown, total, "no samples lost");
    assert_eq!(viewer.refine_ms, refine_ms, "no pass drawn");
    assert_eq!(viewer.renders, renders + 1, "one re-encoding");
    let brighter = render::LinearImage {
        width: side,
        height: side,
        pixels: sum.iter().map(|s| s.map(|v| v / total as f32)).collect(),
    }
    .to_srgb8(prepared.exposure_ev + 1.0);
    let window = harness.render().expect("the window renders on wgpu");
    let shown = image::imageops::crop_imm(&window, x0, y0, side, side).to_image();
    let (to_brighter, to_before) = (mean_abs(&shown, &brighter), mean_abs(&shown, &host_mean));
    eprintln!(
        "re-exposed sky frame: mean |d| {to_brighter:.5} to the mean at +1 EV, \
         {to_before:.5} to it at 0 EV"
    );
    assert!(
        to_brighter < 0.002 && to_brighter < 0.2 * to_before,
        "the re-exposed frame is the same mean at +1 EV: mean |d| {to_brighter:.5}, \
         {to_before:.5} to it at 0 EV"
    );
    harness.set_size(egui::vec2(1100.0, 720.0));
    harness.state_mut().viewer.settings.exposure_ev = 0.0;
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
