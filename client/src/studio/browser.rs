//! The built-in file browser, for the fit tab's measurement and the viewer's environment
//! map: a folder listed on a worker thread (folders first), entered by a click, and a
//! file picked by a click.

use std::path::{Path, PathBuf};

use eframe::egui;

use super::{Msg, Worker};

/// What a browser picks a file for: where its listing goes when it comes back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Browse {
    /// A measurement to fit.
    Measurement,
    /// An environment map for the viewer.
    Environment,
}

/// A listed folder.
#[derive(Debug, Clone, PartialEq)]
pub struct FileBrowser {
    pub dir: PathBuf,
    /// (name, is a folder), folders first, then by name; hidden entries left out.
    pub entries: Vec<(String, bool)>,
}

/// What the user did in the browser this frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Browsed {
    Nothing,
    Enter(PathBuf),
    Pick(PathBuf),
    Close,
}

/// The folder to start in for `path`: itself if a folder, else its parent, else `.`.
pub fn start_dir(path: &str) -> PathBuf {
    let start = PathBuf::from(path.trim());
    if start.is_dir() {
        return start;
    }
    start
        .parent()
        .filter(|p| p.is_dir())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Lists `dir` on a worker thread; the answer comes back as [`Msg::Listed`].
pub fn list(worker: &Worker, purpose: Browse, dir: PathBuf) {
    worker.spawn_local(move || {
        let listed = std::fs::read_dir(&dir)
            .map_err(|e| format!("listing {}: {e}", dir.display()))
            .map(|entries| {
                let mut out: Vec<(String, bool)> = entries
                    .filter_map(|e| e.ok())
                    .filter_map(|e| {
                        let name = e.file_name().into_string().ok()?;
                        (!name.starts_with('.'))
                            .then(|| (name, e.file_type().is_ok_and(|t| t.is_dir())))
                    })
                    .collect();
                // Folders first, then by name.
                out.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
                out
            });
        Msg::Listed(purpose, dir, listed)
    });
}

impl FileBrowser {
    /// The browser: click a folder to enter it, a file to pick it.
    pub fn ui(&self, ui: &mut egui::Ui) -> Browsed {
        let mut out = Browsed::Nothing;
        egui::Frame::group(ui.style()).show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("Folder {}", self.dir.display()));
                if ui.small_button("Up").clicked() {
                    out = Browsed::Enter(self.dir.join(".."));
                }
                if ui.small_button("Close").clicked() {
                    out = Browsed::Close;
                }
            });
            egui::ScrollArea::vertical()
                .max_height(160.0)
                .show(ui, |ui| {
                    for (name, is_dir) in &self.entries {
                        let label = if *is_dir {
                            format!("{name}/")
                        } else {
                            name.clone()
                        };
                        if ui.selectable_label(false, label).clicked() {
                            out = if *is_dir {
                                Browsed::Enter(self.dir.join(name))
                            } else {
                                Browsed::Pick(self.dir.join(name))
                            };
                        }
                    }
                });
        });
        out
    }
}
