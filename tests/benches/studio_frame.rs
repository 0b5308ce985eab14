//! The Studio frame benchmark: the 3-D viewport at the default window size (1100 × 720),
//! a demo material under the sky, driven by `egui_kittest` against a real server on a
//! loopback port, as `tests/tests/studio/` drives it. It prints when each refinement
//! pass reached the screen (the first, fast frame and the converged one included) and
//! what one UI frame costs while the viewport refines and once it is idle, on the two
//! paths side by side in one run: the host path (passes read back and added up on the
//! host) and the egui_wgpu path (the window's device renders, and adds the passes up
//! there). Then it moves the exposure of the converged view and times the new frame
//! (the same samples encoded again).
//!
//! `cargo bench -p specula-e2e --bench studio_frame`

use std::time::{Duration, Instant};

use client::studio::viewer::Lighting;
use client::studio::{ItemRef, OpenAs, Studio};
use eframe::egui;
use egui_kittest::Harness;

#[path = "../tests/common/mod.rs"]
mod common;

/// What one path's run reached.
struct Run {
    path: &'static str,
    view_px: u32,
    renderer: String,
    /// Samples per pixel on screen, and when they got there (ms from the open).
    reached: Vec<(u32, f64)>,
    refining_frame_ms: Vec<f64>,
    idle_frame_ms: Vec<f64>,
    /// From a change of exposure on the converged view to its frame on screen, ms.
    reexposed_ms: f64,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Opens the demo material in the viewer under the sky and steps the UI until the view
/// has converged; `on_device` attaches the window's wgpu device to the Studio.
fn run(url: &str, on_device: bool) -> Run {
    let mut studio = Studio::new(client::Client::new(url, None));
    studio.viewer.settings.lighting = Lighting::Sky;
    let builder = Harness::builder().with_size(egui::vec2(1100.0, 720.0));
    let mut harness = if on_device {
        let state = egui_kittest::wgpu::create_render_state(
            egui_kittest::wgpu::default_wgpu_setup(),
            eframe::egui_wgpu::RendererOptions::PREDICTABLE,
        );
        studio.attach_gpu(&state);
        assert!(
            studio.viewer.gpu.is_some(),
            "{:?}",
            studio.viewer.gpu_fallback
        );
        builder
            .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
                state,
            ))
            .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio)
    } else {
        builder.build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio)
    };
    let deadline = Instant::now() + Duration::from_secs(300);
    let step = |harness: &mut Harness<'_, Studio>| {
        assert!(
            Instant::now() < deadline,
            "timed out: {:?}",
            harness.state()
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(2));
    };
    while !harness
        .state()
        .materials
        .iter()
        .any(|m| m.name == "demo-red-plastic")
    {
        step(&mut harness);
    }
    let id = harness
        .state()
        .materials
        .iter()
        .find(|m| m.name == "demo-red-plastic")
        .map(|m| m.id.clone())
        .expect("demo-red-plastic");

    let start = Instant::now();
    harness
        .state_mut()
        .open(ItemRef::material(&id, None), OpenAs::Viewer);
    let mut reached: Vec<(u32, f64)> = Vec::new();
    let mut refining_frame_ms = Vec::new();
    while !harness.state().viewer.converged() || reached.is_empty() {
        let t = Instant::now();
        step(&mut harness);
        refining_frame_ms.push(t.elapsed().as_secs_f64() * 1e3 - 2.0);
        let viewer = &harness.state().viewer;
        assert_eq!(viewer.error, None);
        let spp = viewer.spp_shown;
        if spp > 0 && reached.last().map(|r| r.0) != Some(spp) {
            reached.push((spp, start.elapsed().as_secs_f64() * 1e3));
        }
    }
    let mut idle_frame_ms = Vec::new();
    for _ in 0..100 {
        let t = Instant::now();
        harness.step();
        idle_frame_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    // A new exposure on the converged view: the same samples, encoded again.
    let (renders, t) = (harness.state().viewer.renders, Instant::now());
    harness.state_mut().viewer.settings.exposure_ev = 1.0;
    while harness.state().viewer.renders == renders || !harness.state().viewer.converged() {
        step(&mut harness);
    }
    let reexposed_ms = t.elapsed().as_secs_f64() * 1e3;
    let viewer = &harness.state().viewer;
    assert_eq!(viewer.error, None);
    assert_eq!(viewer.spp_shown, reached.last().map_or(0, |r| r.0));
    Run {
        path: if on_device {
            "egui_wgpu (device)"
        } else {
            "host"
        },
        view_px: viewer.view_px,
        renderer: viewer.renderer.clone(),
        reached,
        refining_frame_ms,
        idle_frame_ms,
        reexposed_ms,
    }
}

fn main() {
    let dir = std::env::temp_dir().join(format!("specula-studio-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let mut runs = [run(&url, false), run(&url, true)];
    for r in &runs {
        println!(
            "{}: {1} × {1} px view, sky, {2}",
            r.path, r.view_px, r.renderer
        );
    }
    println!(
        "Studio viewport, 1100 × 720 window: when each pass reached the screen (ms from the open)"
    );
    println!("| pass | samples per pixel | host path | egui_wgpu path | egui_wgpu / host |");
    println!("|---|---|---|---|---|");
    let passes = runs[0].reached.len().max(runs[1].reached.len());
    for k in 0..passes {
        let what = match k {
            0 => "first frame",
            _ if k + 1 == passes => "converged",
            _ => "refinement",
        };
        let (host, device) = (runs[0].reached.get(k), runs[1].reached.get(k));
        let ms = |r: Option<&(u32, f64)>| r.map_or("–".to_string(), |r| format!("{:.0}", r.1));
        let ratio = match (host, device) {
            (Some(h), Some(d)) => format!("{:.2}", d.1 / h.1),
            _ => "–".to_string(),
        };
        let spp = host.or(device).map_or(0, |r| r.0);
        println!(
            "| {what} | {spp} | {} | {} | {ratio} |",
            ms(host),
            ms(device)
        );
    }
    println!(
        "| a new exposure on the converged view (ms from the change) | {} | {:.0} | {:.0} | {:.2} |",
        runs[0].reached.last().map_or(0, |r| r.0),
        runs[0].reexposed_ms,
        runs[1].reexposed_ms,
        runs[1].reexposed_ms / runs[0].reexposed_ms
    );
    for r in &mut runs {
        println!(
            "{}: UI frame (median) {:.2} ms while refining ({} frames), {:.2} ms idle",
            r.path,
            median(&mut r.refining_frame_ms),
            r.refining_frame_ms.len(),
            median(&mut r.idle_frame_ms)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
