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

#[path = "../common/mod.rs"]
mod common;

mod browse_and_edit;
mod on_device;
mod orientation;
mod versions;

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
