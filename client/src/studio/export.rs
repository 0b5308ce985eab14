//! The detail panel's *Export…* menu: the material shown, at the version shown, in a
//! format the service offers (MaterialX with OpenPBR or Standard Surface, glTF, USD,
//! an RGL `.bsdf`), saved to a file the artist names. The server makes the file; the
//! panel says where it went and, for the formats that go through the OpenPBR
//! approximation, what the interchange costs (its Elog beside the material's own).

use std::path::PathBuf;

use eframe::egui;

use super::{Msg, Worker};

/// What the menu offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    Mtlx,
    MtlxStandard,
    Gltf,
    Usd,
    Rgl,
}

impl ExportFormat {
    pub const ALL: [ExportFormat; 5] = [
        ExportFormat::Mtlx,
        ExportFormat::MtlxStandard,
        ExportFormat::Gltf,
        ExportFormat::Usd,
        ExportFormat::Rgl,
    ];

    /// The menu's words.
    pub fn label(self) -> &'static str {
        match self {
            ExportFormat::Mtlx => "MaterialX, OpenPBR (.mtlx)",
            ExportFormat::MtlxStandard => "MaterialX, Standard Surface (.mtlx)",
            ExportFormat::Gltf => "glTF 2.0 (.glb)",
            ExportFormat::Usd => "USD (.usda)",
            ExportFormat::Rgl => "RGL tensor for Mitsuba 3 (.bsdf)",
        }
    }

    fn extension(self) -> &'static str {
        match self {
            ExportFormat::Mtlx | ExportFormat::MtlxStandard => "mtlx",
            ExportFormat::Gltf => "glb",
            ExportFormat::Usd => "usda",
            ExportFormat::Rgl => "bsdf",
        }
    }
}

/// The export being set up: its format, where it goes, and how the last one went.
#[derive(Debug, Default)]
pub struct ExportPanel {
    pub format: Option<ExportFormat>,
    pub path: String,
    /// The last export's outcome, in words.
    pub status: Option<Result<String, String>>,
    pub busy: bool,
    /// The material (id, version) the panel was set up for.
    for_material: Option<(String, u32)>,
}

/// A file name of `name` safe on every system.
pub(super) fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "material".into() } else { s }
}

impl ExportPanel {
    /// The menu button and, once a format is picked, the path field and *Save export*.
    pub fn ui(&mut self, ui: &mut egui::Ui, worker: &Worker, m: &proto::Material) {
        let here = (m.id.to_string(), m.version);
        if self.for_material.as_ref() != Some(&here) {
            *self = ExportPanel {
                for_material: Some(here),
                ..Default::default()
            };
        }
        ui.menu_button("Export…", |ui| {
            for f in ExportFormat::ALL {
                if ui.button(f.label()).clicked() {
                    let dir = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
                    let file = format!("{}-v{}.{}", file_stem(&m.name), m.version, f.extension());
                    self.format = Some(f);
                    self.path = dir.join(file).display().to_string();
                    self.status = None;
                    ui.close();
                }
            }
        })
        .response
        .on_hover_text("Save this version for Blender, Houdini, Maya, Unity, three.js or Mitsuba");
        let Some(format) = self.format else { return };
        // Wrapped: on a narrow panel the button goes below the path, never off it.
        ui.horizontal_wrapped(|ui| {
            let l = ui.label(format.label());
            let width = (ui.available_width() - 100.0).clamp(120.0, 260.0);
            ui.add(egui::TextEdit::singleline(&mut self.path).desired_width(width))
                .labelled_by(l.id);
            let go = ui.add_enabled(
                !self.busy && !self.path.trim().is_empty(),
                egui::Button::new("Save export"),
            );
            if go.clicked() {
                self.busy = true;
                self.status = None;
                let (id, version, path) =
                    (m.id.to_string(), m.version, PathBuf::from(self.path.trim()));
                worker.spawn(move |c| Msg::Exported(export(c, &id, version, format, &path)));
            }
        });
        if self.busy {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("exporting…");
            });
        }
        match &self.status {
            Some(Ok(said)) => {
                ui.label(said.as_str());
            }
            Some(Err(e)) => super::error_label(ui, e.as_str()),
            None => {}
        }
    }

    pub fn done(&mut self, result: Result<String, String>) {
        self.busy = false;
        self.status = Some(result);
    }
}

/// Fetches the file from the server and writes it; the sentence the panel shows.
fn export(
    c: &crate::Client,
    id: &str,
    version: u32,
    format: ExportFormat,
    path: &std::path::Path,
) -> Result<String, String> {
    let describe = |e: crate::ClientError| super::describe(&e);
    let (bytes, cost) = match format {
        ExportFormat::Rgl => (
            c.export_rgl(id, Some(version), false).map_err(describe)?,
            None,
        ),
        other => {
            let (name, shader) = match other {
                ExportFormat::Mtlx => ("mtlx", None),
                ExportFormat::MtlxStandard => ("mtlx", Some("standard_surface")),
                ExportFormat::Gltf => ("gltf", None),
                _ => ("usd", None),
            };
            let bytes = c
                .export_file(id, Some(version), name, shader)
                .map_err(describe)?;
            let approx = c.interchange(id, Some(version)).map_err(describe)?;
            (bytes, Some(brdf::interchange::summary(&approx)))
        }
    };
    std::fs::write(path, &bytes).map_err(|e| format!("writing {}: {e}", path.display()))?;
    let mut said = format!("Exported {} bytes to {}", bytes.len(), path.display());
    if let Some(cost) = cost {
        said.push_str(&format!(". {cost}"));
    }
    Ok(said)
}
