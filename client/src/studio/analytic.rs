//! Live editing of an analytic material in the viewer: a slider per model parameter
//! (roughness, exponent, Fresnel f0, …; a colour for each albedo), the view re-rendered
//! as it moves, and the edit saved as a new version with a note, as curve edits are.

use std::sync::Arc;

use eframe::egui;
use proto::ParamValue;

use super::{Msg, Worker, describe, error_label, note_field, note_or};

/// A scalar parameter's slider: its range and whether it moves logarithmically.
fn scalar_range(name: &str) -> (f64, f64, bool) {
    match name {
        // GGX and Ward α, Beckmann m.
        "alpha" | "roughness" => (1e-3, 1.0, true),
        "exponent" => (1.0, 1e4, true),
        "f0" => (0.0, 1.0, false),
        // Lafortune's lobe axes.
        "c_xy" | "c_z" => (-2.0, 2.0, false),
        _ => (0.0, 10.0, false),
    }
}

/// The analytic material being edited, and what saving needs.
#[derive(Debug, Clone)]
pub struct AnalyticEditor {
    pub material_id: String,
    /// The latest version when opened or last saved: the save's compare-and-set.
    pub base_version: u32,
    pub document: proto::AnalyticMaterial,
    /// Changed since the last save.
    pub dirty: bool,
    pub note: String,
    pub status: Option<String>,
    pub error: Option<String>,
}

impl AnalyticEditor {
    pub fn new(material_id: String, base_version: u32, document: proto::AnalyticMaterial) -> Self {
        AnalyticEditor {
            material_id,
            base_version,
            document,
            dirty: false,
            note: String::new(),
            status: None,
            error: None,
        }
    }

    /// The parameters as sliders; returns the material to render when one moved.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        worker: &Worker,
    ) -> Option<Arc<render::RenderMaterial>> {
        ui.heading(format!("{} parameters", self.document.model));
        let mut changed = false;
        let terms = self.document.lobes.len();
        for (k, lobe) in self.document.lobes.iter_mut().enumerate() {
            if terms > 1 {
                ui.label(format!("term {}", k + 1));
            }
            egui::Grid::new(("analytic-params", k))
                .num_columns(2)
                .show(ui, |ui| {
                    for (name, value) in lobe.iter_mut() {
                        let l = ui.label(name.as_str());
                        let response = match value {
                            ParamValue::Scalar(v) => {
                                let (lo, hi, log) = scalar_range(name);
                                ui.add(
                                    egui::Slider::new(v, lo..=hi)
                                        .logarithmic(log)
                                        .clamping(egui::SliderClamping::Never),
                                )
                            }
                            ParamValue::Rgb(rgb) if rgb.iter().all(|c| (0.0..=1.0).contains(c)) => {
                                let mut c = rgb.map(|v| v as f32);
                                let r = ui.color_edit_button_rgb(&mut c);
                                if r.changed() {
                                    *rgb = c.map(f64::from);
                                }
                                r
                            }
                            ParamValue::Rgb(rgb) => {
                                // Beyond [0, 1] (a Lafortune weight): the numbers.
                                let mut r = ui.add(egui::DragValue::new(&mut rgb[0]).speed(0.01));
                                r |= ui.add(egui::DragValue::new(&mut rgb[1]).speed(0.01));
                                r |= ui.add(egui::DragValue::new(&mut rgb[2]).speed(0.01));
                                r
                            }
                        };
                        changed |= response.labelled_by(l.id).changed();
                        ui.end_row();
                    }
                });
        }
        note_field(ui, &mut self.note, 240.0);
        let save = ui.add_enabled(self.dirty, egui::Button::new("Save parameters"));
        if save
            .on_disabled_hover_text("Nothing changed since the last save")
            .clicked()
        {
            self.save(worker);
        }
        if let Some(s) = &self.status {
            ui.label(s.clone());
        }
        if let Some(e) = &self.error {
            error_label(ui, e.clone());
        }
        if !changed {
            return None;
        }
        self.dirty = true;
        self.status = None;
        let doc = proto::MaterialDocument::Analytic(Box::new(self.document.clone()));
        match render::RenderMaterial::from_document(&doc) {
            Ok(m) => {
                self.error = None;
                Some(Arc::new(m))
            }
            Err(e) => {
                self.error = Some(e.to_string());
                None
            }
        }
    }

    /// Stores the edited parameters as a new version (the service validates them and
    /// re-measures the errors against the measurement).
    pub fn save(&mut self, worker: &Worker) {
        let (id, base, doc) = (
            self.material_id.clone(),
            self.base_version,
            self.document.clone(),
        );
        let note = note_or(&self.note, || format!("{} parameters edited", doc.model));
        self.status = Some("saving…".into());
        worker.spawn(move |c| {
            Msg::AnalyticSaved(
                c.patch_material(
                    &id,
                    &proto::MaterialPatch {
                        document: Some(proto::MaterialDocument::Analytic(Box::new(doc))),
                        base_version: Some(base),
                        note: Some(note),
                        ..Default::default()
                    },
                )
                .map(Box::new)
                .map_err(|e| describe(&e)),
            )
        });
    }

    /// A save came back; on success the editor continues from the new version.
    pub fn saved(&mut self, result: Result<Box<proto::Material>, String>) -> Option<u32> {
        match result {
            Ok(m) => {
                self.base_version = m.version;
                self.dirty = false;
                self.note.clear();
                self.error = None;
                self.status = Some(format!("Saved as version {}", m.version));
                Some(m.version)
            }
            Err(e) => {
                self.status = None;
                self.error = Some(e);
                None
            }
        }
    }
}
