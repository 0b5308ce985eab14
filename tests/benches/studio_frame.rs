//! The Studio frame benchmark: the 3-D viewport at the default window size (1100 × 720),
//! a demo material under the sky, driven by `egui_kittest` against a real server on a
//! loopback port, as `tests/tests/studio.rs` drives it. It prints when each refinement
//! pass reached the screen (the first, fast frame and the converged one included) and
//! what one UI frame costs while the viewport refines and once it is idle.
//!
//! `cargo bench -p specula-e2e --bench studio_frame`

use std::time::{Duration, Instant};

use client::studio::viewer::Lighting;
use client::studio::{ItemRef, OpenAs, Studio};
use eframe::egui;
use egui_kittest::Harness;

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let dir = std::env::temp_dir().join(format!("specula-studio-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let mut studio = Studio::new(client::Client::new(&url, None));
    studio.viewer.settings.lighting = Lighting::Sky;
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1100.0, 720.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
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
    let passes = harness.state().viewer.settings.passes_spp().to_vec();
    let mut reached: Vec<(u32, f64)> = Vec::new();
    let mut frame_ms = Vec::new();
    while reached.last().map(|r| r.0) != passes.last().copied() {
        let t = Instant::now();
        step(&mut harness);
        frame_ms.push(t.elapsed().as_secs_f64() * 1e3 - 2.0);
        let spp = harness.state().viewer.spp_shown;
        if spp > 0 && reached.last().map(|r| r.0) != Some(spp) {
            reached.push((spp, start.elapsed().as_secs_f64() * 1e3));
        }
    }
    let mut idle_ms = Vec::new();
    for _ in 0..100 {
        let t = Instant::now();
        harness.step();
        idle_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let viewer = &harness.state().viewer;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "Studio viewport, 1100 × 720 window, {0} × {0} px view, sky, {1}",
        viewer.view_px, viewer.renderer
    );
    println!("| pass | samples per pixel | on screen after (ms) |");
    println!("|---|---|---|");
    for (k, (spp, ms)) in reached.iter().enumerate() {
        let what = match k {
            0 => "first frame",
            _ if k + 1 == reached.len() => "converged",
            _ => "refinement",
        };
        println!("| {what} | {spp} | {ms:.0} |");
    }
    println!(
        "UI frame (median): {:.2} ms while refining ({} frames), {:.2} ms idle",
        median(&mut frame_ms),
        frame_ms.len(),
        median(&mut idle_ms)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
