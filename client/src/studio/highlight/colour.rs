//! The highlight editor's colour zone: the key's two-stop colour gradient (polar or
//! linear) with its swatch and presets, the brush's colour and layer, the intensity
//! layer's filters, and an image imported as the colour layer.

use std::path::PathBuf;

use eframe::egui;
use proto::{GradientKind, GradientStop, HighlightEdit};

use super::super::{Msg, Studio};

impl Studio {
    /// The colour zone: a vector gradient (inner → outer stop, polar or linear), the
    /// brush, filters of the intensity layer, and image import.
    pub(in crate::studio) fn gradient_zone(&mut self, ui: &mut egui::Ui) {
        ui.heading("Colour gradient");
        self.gradient_swatch(ui);
        self.gradient_controls(ui);
        ui.separator();
        self.brush_settings(ui);
        ui.separator();
        self.layer_filters_ui(ui);
        ui.separator();
        self.import_ui(ui);
    }

    /// The gradient as it will be painted, inner stop at the left.
    fn gradient_swatch(&self, ui: &mut egui::Ui) {
        let (rect, _) = ui.allocate_exact_size(egui::vec2(220.0, 18.0), egui::Sense::hover());
        let painter = ui.painter_at(rect);
        let steps = 32;
        for k in 0..steps {
            let t = k as f32 / (steps - 1) as f32;
            let c: [f32; 3] = std::array::from_fn(|i| {
                self.gradient_inner[i] + t * (self.gradient_outer[i] - self.gradient_inner[i])
            });
            let x0 = rect.min.x + rect.width() * k as f32 / steps as f32;
            let x1 = rect.min.x + rect.width() * (k + 1) as f32 / steps as f32;
            painter.rect_filled(
                egui::Rect::from_min_max(egui::pos2(x0, rect.min.y), egui::pos2(x1, rect.max.y)),
                0.0,
                egui::Rgba::from_rgb(c[0], c[1], c[2]),
            );
        }
    }

    /// Inner and outer colours, polar or linear, Apply, and the one-colour presets.
    fn gradient_controls(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("Inner colour");
            ui.color_edit_button_rgb(&mut self.gradient_inner)
                .labelled_by(l.id);
            let l = ui.label("Outer colour");
            ui.color_edit_button_rgb(&mut self.gradient_outer)
                .labelled_by(l.id);
        });
        ui.horizontal_wrapped(|ui| {
            ui.selectable_value(&mut self.gradient_linear, false, "Polar");
            ui.selectable_value(&mut self.gradient_linear, true, "Linear");
            if self.gradient_linear {
                ui.add(
                    egui::Slider::new(&mut self.gradient_angle_deg, -180.0..=180.0).text("angle°"),
                );
            }
        });
        ui.horizontal_wrapped(|ui| {
            if ui.button("Apply gradient").clicked() {
                let (inner, outer) = (self.gradient_inner, self.gradient_outer);
                let kind = if self.gradient_linear {
                    GradientKind::Linear
                } else {
                    GradientKind::Polar
                };
                // The slider's angle is on the upright picture (0° right, 90° up); the
                // plane's 0° (+x) is up there.
                let angle_deg = (self.gradient_angle_deg - 90.0 + 180.0).rem_euclid(360.0) - 180.0;
                self.edit(two_stop_gradient(
                    kind,
                    inner,
                    outer,
                    angle_deg,
                    proto::LayerName::Colour,
                    self.key_name(),
                ));
            }
            for (label, rgb) in [
                ("Gold", [1.0, 0.7, 0.1]),
                ("Blue", [0.1, 0.3, 1.0]),
                ("White", [1.0, 1.0, 1.0]),
            ] {
                if ui.small_button(label).clicked() {
                    // The swatches show what was applied.
                    self.gradient_inner = rgb;
                    self.gradient_outer = rgb;
                    self.edit(two_stop_gradient(
                        GradientKind::Polar,
                        rgb,
                        rgb,
                        0.0,
                        proto::LayerName::Colour,
                        self.key_name(),
                    ));
                }
            }
        });
    }

    fn brush_settings(&mut self, ui: &mut egui::Ui) {
        ui.heading("Brush settings");
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("Brush colour");
            ui.color_edit_button_rgb(&mut self.brush_rgb)
                .labelled_by(l.id);
            ui.add(egui::Slider::new(&mut self.brush_radius, 0.02..=0.6).text("radius"));
        });
        ui.horizontal_wrapped(|ui| {
            // The result is colour × brightness: over a black area only brightness shows.
            ui.label("The brush paints");
            ui.selectable_value(&mut self.brush_layer, proto::LayerName::Colour, "Colour");
            ui.selectable_value(
                &mut self.brush_layer,
                proto::LayerName::Intensity,
                "Brightness",
            )
            .on_hover_text("Paints the intensity layer with the brush colour's luminance: lights up black areas");
        });
    }

    /// Blur or box-filter the intensity layer.
    fn layer_filters_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Filters");
        ui.horizontal_wrapped(|ui| {
            ui.add(egui::Slider::new(&mut self.filter_size, 0.5..=8.0).text("texels"));
            for (label, filter) in [
                ("Blur", proto::FilterKind::Gaussian),
                ("Box filter", proto::FilterKind::Box),
            ] {
                if ui.button(label).clicked() {
                    self.edit(HighlightEdit::Filter {
                        filter,
                        size: self.filter_size,
                        key: self.key_name(),
                    });
                }
            }
        });
    }

    /// An image file as the colour layer, read and re-encoded on a worker.
    fn import_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Import an image");
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("Image file");
            ui.add(
                egui::TextEdit::singleline(&mut self.import_path)
                    .hint_text("path to a PNG, JPEG, …")
                    .desired_width(180.0),
            )
            .labelled_by(l.id);
            if ui.button("Import as colour layer").clicked() {
                // Read and re-encode on a worker; the edit is applied when it is back.
                let (path, key) = (PathBuf::from(self.import_path.trim()), self.key_name());
                self.worker().spawn_local(move || {
                    Msg::Imported(
                        crate::png_base64_of_image(&path)
                            .map_err(|e| e.to_string())
                            .map(|png| HighlightEdit::ImportLayer {
                                png,
                                layer: proto::LayerName::Colour,
                                key,
                            }),
                    )
                });
            }
        });
    }
}

/// A gradient edit from `inner` (at the centre, or the start of a linear gradient) to
/// `outer`.
pub(super) fn two_stop_gradient(
    kind: GradientKind,
    inner: [f32; 3],
    outer: [f32; 3],
    angle_deg: f64,
    layer: proto::LayerName,
    key: Option<String>,
) -> HighlightEdit {
    HighlightEdit::Gradient {
        kind,
        stops: vec![
            GradientStop {
                at: 0.0,
                rgb: inner,
            },
            GradientStop {
                at: 1.0,
                rgb: outer,
            },
        ],
        angle_deg,
        layer,
        key,
    }
}
