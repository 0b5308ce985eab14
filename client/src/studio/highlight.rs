//! The highlight editor (thesis Fig. 2.2): the edited model with its undo and redo
//! history, the sketching plane (strokes fitted to the key's curve, the brush), the colour
//! gradients, filters and image import, and the 3-D result re-rendered after each edit.

use std::sync::Arc;
use std::time::Instant;

use eframe::egui;

use brdf::highlight::{Highlight, Key, image_to_plane, plane_to_image};
use proto::{GradientKind, HighlightEdit};

use super::{Msg, Studio, describe, error_label, note_field, note_or, renderer};

mod colour;

use colour::two_stop_gradient;

/// Side of the 3-D result, pixels: it follows its panel, in steps (a render per step, not
/// per pixel of a resize), between these bounds.
const RESULT_MIN_PX: u32 = 200;
const RESULT_MAX_PX: u32 = 360;
const RESULT_STEP_PX: u32 = 40;
/// Side of the sketching plane, points.
const PLANE_PX: f32 = 320.0;
/// The width the colour zone needs beside the plane; a narrower editor puts it below.
const GRADIENT_ZONE_PX: f32 = 380.0;
/// Vertical field of view of the 3-D result zoomed to the highlight, degrees (the
/// preset sphere's camera has 34°).
const ZOOM_FOV_DEG: f32 = 11.0;

/// The highlight editor's tools on the sketching plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    /// A stroke that replaces the whole curve.
    Sketch,
    /// A stroke that replaces the arc it spans.
    ReplaceArc,
    /// Paint the colour layer.
    Brush,
}

/// The highlight being edited: its starting model, the edits applied to it (undo pops
/// them, redo pushes them back) and the model they give.
pub struct Editor {
    pub base: Highlight,
    pub edits: Vec<HighlightEdit>,
    pub undone: Vec<HighlightEdit>,
    /// How many edits each user action applied, oldest first (undo takes back one
    /// action: a new outline that resets the painting is four edits).
    applied_groups: Vec<usize>,
    /// The same for the undone actions, most recently undone last.
    undone_groups: Vec<usize>,
    pub model: Highlight,
    pub key: Key,
    /// The stroke being sketched, in plane coordinates.
    pub stroke: Vec<[f64; 2]>,
    pub preview: Option<egui::TextureHandle>,
    pub render_ms: Option<f64>,
    pub edit_ms: Option<f64>,
    pub(super) generation: u64,
    pub error: Option<String>,
    /// The library highlight it came from, if any.
    pub library_id: Option<String>,
    /// The name a new highlight is saved under.
    pub name: String,
    /// Opened from an older version: the first save starts from it (a revert with
    /// the edits on top) instead of from the latest.
    pub revert_to: Option<u32>,
    /// The note the next save stores in its version.
    pub note: String,
    /// The 3-D result framed on the highlight rather than on the whole sphere.
    pub zoom: bool,
    /// Side of the 3-D result, pixels.
    pub result_px: u32,
}

impl Editor {
    pub(super) fn new(base: Highlight, library_id: Option<String>) -> Editor {
        Editor {
            model: base.clone(),
            base,
            edits: Vec::new(),
            undone: Vec::new(),
            applied_groups: Vec::new(),
            undone_groups: Vec::new(),
            key: Key::N,
            stroke: Vec::new(),
            preview: None,
            render_ms: None,
            edit_ms: None,
            generation: 0,
            error: None,
            library_id,
            name: "studio highlight".into(),
            note: String::new(),
            revert_to: None,
            zoom: false,
            result_px: 240,
        }
    }

    /// Applies one edit (kept for undo), or reports why it cannot be.
    pub fn apply(&mut self, edit: HighlightEdit) -> bool {
        self.apply_all(vec![edit])
    }

    /// Applies `edits` as one action, all or none: one undo takes them all back.
    pub fn apply_all(&mut self, edits: Vec<HighlightEdit>) -> bool {
        let start = Instant::now();
        let mut model = self.model.clone();
        for edit in &edits {
            if let Err(e) = brdf::highlight_asset::apply(&mut model, edit) {
                self.error = Some(e.to_string());
                return false;
            }
        }
        self.model = model;
        self.applied_groups.push(edits.len());
        self.edits.extend(edits);
        self.undone.clear();
        self.undone_groups.clear();
        self.error = None;
        self.edit_ms = Some(start.elapsed().as_secs_f64() * 1e3);
        true
    }

    /// After a save: the saved model is the new base, so the next save sends only
    /// the edits made after this one.
    pub fn rebase(&mut self, library_id: String) {
        self.base = self.model.clone();
        self.edits.clear();
        self.undone.clear();
        self.applied_groups.clear();
        self.undone_groups.clear();
        self.note.clear();
        self.revert_to = None;
        self.library_id = Some(library_id);
    }

    /// Replays every edit but the last action's from the base.
    pub fn undo(&mut self) -> bool {
        let Some(n) = self.applied_groups.pop() else {
            return false;
        };
        let taken = self.edits.split_off(self.edits.len().saturating_sub(n));
        // Kept most recent last, in reverse, so that redo pops them in order.
        self.undone.extend(taken.into_iter().rev());
        self.undone_groups.push(n);
        self.replay();
        true
    }

    pub fn redo(&mut self) -> bool {
        let Some(n) = self.undone_groups.pop() else {
            return false;
        };
        for _ in 0..n {
            if let Some(next) = self.undone.pop() {
                self.edits.push(next);
            }
        }
        self.applied_groups.push(n);
        self.replay();
        true
    }

    fn replay(&mut self) {
        let mut model = self.base.clone();
        for e in &self.edits {
            // Every edit applied once already; a replay cannot fail.
            let _ = brdf::highlight_asset::apply(&mut model, e);
        }
        self.model = model;
    }
}

/// The 3-D result's scene: the preset sphere under the sun, or (`zoom`) the same camera
/// aimed at the highlight's centre, the point of the unit sphere whose normal is the
/// half vector h = normalize(l + v) of the light l and the view v, with a narrow field.
fn result_scene(zoom: bool, side_px: u32) -> render::Result<proto::Scene> {
    let mut scene = render::scene::preset(
        proto::ScenePreset::Sphere,
        proto::LightPreset::Sun,
        side_px,
        proto::MaterialRef::Library {
            id: "edited".into(),
            version: None,
        },
    )?;
    let light = scene.lights.iter().find_map(|l| match l {
        proto::Light::Directional {
            dir_to_light_world, ..
        } => Some(*dir_to_light_world),
        _ => None,
    });
    if let (true, Some(l)) = (zoom, light) {
        let unit = |v: [f32; 3]| {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-6);
            v.map(|c| c / n)
        };
        let (l, v) = (unit(l), unit(scene.camera.position));
        scene.camera.target = unit([l[0] + v[0], l[1] + v[1], l[2] + v[2]]);
        scene.camera.fov_y_deg = ZOOM_FOV_DEG;
    }
    Ok(scene)
}

impl Studio {
    /// Re-renders the edited highlight on a worker thread.
    pub fn render_editor(&mut self) {
        self.revision += 1;
        self.editor.generation += 1;
        let generation = self.editor.generation;
        let model = Arc::new(self.editor.model.clone());
        let (zoom, side_px) = (self.editor.zoom, self.editor.result_px);
        let (tx, ctx) = (self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let start = Instant::now();
            // Hue kept: a gold or green highlight brighter than white shows its colour,
            // not a white disk with a coloured fringe.
            let result = result_scene(zoom, side_px)
                .and_then(|scene| {
                    let material = render::RenderMaterial::Highlight(model);
                    let resolver = render::SingleMaterial(Arc::new(material));
                    render::prepare(&scene, &resolver, render::FileAccess::Denied)
                })
                .and_then(|prepared| renderer().render(&prepared))
                .map(|frame| {
                    frame
                        .image
                        .to_srgb8_toned(frame.exposure_ev, render::ToneMap::KeepHue)
                })
                .map(|img| {
                    let size = [img.width() as usize, img.height() as usize];
                    (
                        egui::ColorImage::from_rgba_unmultiplied(size, img.as_raw()),
                        start.elapsed().as_secs_f64() * 1e3,
                    )
                })
                .map_err(|e| e.to_string());
            let _ = tx.send(Msg::Rendered(generation, result));
            if let Some(c) = ctx {
                c.request_repaint();
            }
        });
    }

    pub(super) fn edit(&mut self, edit: HighlightEdit) {
        if self.editor.apply(edit) {
            self.render_editor();
        }
    }

    /// A new outline for the selected key: the painting re-mapped inside it (the
    /// layers are in curve-relative coordinates), or, when the user chose to start
    /// over, the key's layers reset to the white highlight of a new asset (polar, white,
    /// brightness fading to the outline). One undo.
    fn outline_edit(&mut self, edit: HighlightEdit) {
        let mut edits = vec![edit];
        if self.outline_resets_painting {
            let key = self.key_name();
            let gradient = |layer, inner, outer| {
                two_stop_gradient(GradientKind::Polar, inner, outer, 0.0, layer, key.clone())
            };
            edits.push(HighlightEdit::SetParametrization {
                parametrization: proto::LayerParametrization::Polar,
                key: key.clone(),
            });
            edits.push(gradient(proto::LayerName::Colour, [1.0; 3], [1.0; 3]));
            edits.push(gradient(proto::LayerName::Intensity, [1.0; 3], [0.0; 3]));
        }
        if self.editor.apply_all(edits) {
            self.render_editor();
        }
    }

    /// Fits the sketched stroke to the selected key's curve.
    /// With the Replace arc tool, only the arc between the stroke's ends (taken
    /// counter-clockwise from the end it turns away from) is replaced.
    pub fn fit_stroke(&mut self) {
        let points = std::mem::take(&mut self.editor.stroke);
        let arc_rad = match (self.tool, points.first(), points.last()) {
            (Tool::ReplaceArc, Some(a), Some(b)) if points.len() > 1 => {
                let (ta, tb) = (a[1].atan2(a[0]), b[1].atan2(b[0]));
                // The stroke's winding: the sum of its signed angle steps.
                let turn: f64 = points
                    .windows(2)
                    .map(|w| {
                        let d = w[1][1].atan2(w[1][0]) - w[0][1].atan2(w[0][0]);
                        (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                            - std::f64::consts::PI
                    })
                    .sum();
                Some(if turn >= 0.0 { [ta, tb] } else { [tb, ta] })
            }
            _ => None,
        };
        self.outline_edit(HighlightEdit::FitStroke {
            key: self.editor.key.name().into(),
            points,
            arc_rad,
        });
    }

    pub fn undo(&mut self) {
        if self.editor.undo() {
            self.render_editor();
        }
    }

    pub fn redo(&mut self) {
        if self.editor.redo() {
            self.render_editor();
        }
    }

    /// Saves the edited highlight: edits on a library highlight become one new version,
    /// a new highlight is created.
    pub fn save(&mut self) {
        let edits = self.editor.edits.clone();
        let asset = brdf::highlight_asset::to_asset(&self.editor.model, Some("studio".into()));
        let (library, revert_to) = (self.editor.library_id.clone(), self.editor.revert_to);
        let note = note_or(&self.editor.note, || {
            format!(
                "{} in the Studio",
                super::library::plural(edits.len(), "edit", "edits")
            )
        });
        let name = match self.editor.name.trim() {
            "" => "studio highlight".to_string(),
            name => name.to_string(),
        };
        self.spawn(move |c| {
            let result = match (library, asset) {
                (Some(id), _) => c
                    .patch_highlight(
                        &id,
                        &proto::HighlightPatch {
                            edits,
                            revert_to,
                            note: Some(note),
                            ..Default::default()
                        },
                    )
                    .map(|r| r.id.into_string())
                    .map_err(|e| describe(&e)),
                (None, Ok(asset)) => c
                    .create_highlight(&proto::NewHighlight {
                        name: Some(name),
                        tags: Some(vec!["studio".into()]),
                        preset: None,
                        points: None,
                        asset: Some(asset),
                    })
                    .map(|r| r.id.into_string())
                    .map_err(|e| describe(&e)),
                (None, Err(e)) => Err(e.to_string()),
            };
            Msg::Saved(result)
        });
    }

    pub(super) fn editor_ui(&mut self, ui: &mut egui::Ui) {
        // The result takes the room the plane and the colour zone leave, within bounds.
        let result_max = (ui.available_width() - PLANE_PX - GRADIENT_ZONE_PX - 48.0)
            .clamp(RESULT_MIN_PX as f32 + 24.0, RESULT_MAX_PX as f32 + 24.0);
        egui::Panel::right("result")
            .default_size(result_max)
            .max_size(result_max)
            .show(ui, |ui| {
                ui.heading("Result");
                let fit = (ui.available_width().max(0.0) as u32 / RESULT_STEP_PX) * RESULT_STEP_PX;
                let side_px = fit.clamp(RESULT_MIN_PX, RESULT_MAX_PX);
                if side_px != self.editor.result_px {
                    self.editor.result_px = side_px;
                    self.render_editor();
                }
                let side = side_px as f32;
                // The result's room is held while the first render runs, and every line
                // below is shown from the start: nothing moves when a render lands (a
                // button that moved under a click would miss it).
                match &self.editor.preview {
                    Some(t) => {
                        ui.add(egui::Image::new(t).fit_to_exact_size(egui::vec2(side, side)));
                    }
                    None => {
                        ui.add_sized([side, side], egui::Spinner::new());
                    }
                }
                let zoom = ui
                    .checkbox(&mut self.editor.zoom, "Zoom to the highlight")
                    .on_hover_text("Frame the result on the highlight's centre, where the sun's mirror direction meets the sphere");
                if zoom.changed() {
                    self.render_editor();
                }
                ui.label(match self.editor.render_ms {
                    Some(ms) => format!("rendered in {ms:.0} ms"),
                    None => "rendering…".into(),
                });
                ui.label(match self.editor.edit_ms {
                    Some(ms) => format!("last edit {ms:.1} ms"),
                    None => "no edit yet".into(),
                });
                ui.label(super::library::plural(
                    self.editor.edits.len(),
                    "edit since the last save",
                    "edits since the last save",
                ));
                if self.editor.library_id.is_none() {
                    let l = ui.label("Highlight name");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.editor.name)
                            .desired_width(side),
                    )
                    .labelled_by(l.id);
                } else {
                    note_field(ui, &mut self.editor.note, side);
                }
                let save = ui.add_enabled(
                    self.editor.library_id.is_none()
                        || self.editor.revert_to.is_some()
                        || !self.editor.edits.is_empty(),
                    egui::Button::new("Save to library"),
                );
                if save
                    .on_disabled_hover_text("No edits since the last save")
                    .clicked()
                {
                    self.save();
                }
                if let Some(id) = &self.saved {
                    ui.label(format!("Saved as {id}"));
                }
                ui.separator();
                ui.label("Pick on the object: open the highlight in the 3-D viewer and click the sphere.");
            });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                self.editor_toolbar(ui);
                if let Some(e) = &self.editor.error {
                    error_label(ui, e.clone());
                }
                let plane = |studio: &mut Studio, ui: &mut egui::Ui| {
                    ui.label(match studio.tool {
                        Tool::Sketch => "Shape: sketch the outline (drag), then Fit stroke",
                        Tool::ReplaceArc => {
                            "Shape: sketch over part of the outline, then Fit stroke (replaces that arc)"
                        }
                        Tool::Brush => "Paint: drag to paint the colour layer",
                    });
                    studio.sketch_plane(ui);
                };
                // The colour zone beside the plane where there is room, else below it.
                if ui.available_width() >= PLANE_PX + GRADIENT_ZONE_PX {
                    ui.horizontal_top(|ui| {
                        ui.vertical(|ui| plane(self, ui));
                        ui.vertical(|ui| self.gradient_zone(ui));
                    });
                } else {
                    plane(self, ui);
                    ui.separator();
                    self.gradient_zone(ui);
                }
            });
        });
    }

    pub(super) fn key_name(&self) -> Option<String> {
        Some(self.editor.key.name().to_string())
    }

    pub(super) fn editor_toolbar(&mut self, ui: &mut egui::Ui) {
        // Wrapped: beside the 3-D result the row may not fit the window's width, and a
        // clipped Undo or Redo would not answer.
        // Undo and Redo lead the row, so that they stay together when it wraps.
        ui.horizontal_wrapped(|ui| {
            if ui.button("Undo").clicked() {
                self.undo();
            }
            if ui.button("Redo").clicked() {
                self.redo();
            }
            ui.separator();
            ui.label("Key");
            for k in Key::ALL {
                ui.selectable_value(&mut self.editor.key, k, k.name());
            }
            ui.separator();
            ui.label("Tool");
            ui.selectable_value(&mut self.tool, Tool::Sketch, "Sketch shape");
            ui.selectable_value(&mut self.tool, Tool::ReplaceArc, "Replace arc");
            ui.selectable_value(&mut self.tool, Tool::Brush, "Brush");
        });
        ui.horizontal_wrapped(|ui| {
            ui.label("A new outline");
            ui.selectable_value(&mut self.outline_resets_painting, false, "keeps the painting")
                .on_hover_text("The colour and brightness painted inside the old outline are stretched to the new one");
            ui.selectable_value(&mut self.outline_resets_painting, true, "starts white")
                .on_hover_text("The key's colour and brightness go back to a new highlight's white gradient");
        });
        ui.horizontal_wrapped(|ui| {
            let key = self.key_name();
            if ui.button("Fit stroke").clicked() {
                self.fit_stroke();
            }
            if ui.button("Sharper").clicked() {
                self.edit(HighlightEdit::Scale {
                    factor: 0.8,
                    key: key.clone(),
                });
            }
            if ui.button("Glossier").clicked() {
                self.edit(HighlightEdit::Scale {
                    factor: 1.25,
                    key: key.clone(),
                });
            }
            ui.label("Shape");
            let presets = [
                ("Circle", proto::ShapePreset::Circle { radius: 0.25 }),
                ("Ellipse", proto::ShapePreset::Ellipse { a: 0.3, b: 0.15 }),
                (
                    "Petals",
                    proto::ShapePreset::Petals {
                        petals: 4,
                        r_min: 0.12,
                        r_max: 0.3,
                    },
                ),
                (
                    "Star",
                    proto::ShapePreset::Star {
                        spikes: 5,
                        inner: 0.12,
                        outer: 0.3,
                    },
                ),
                (
                    "Rectangle",
                    proto::ShapePreset::Rectangle {
                        width: 0.5,
                        height: 0.3,
                    },
                ),
            ];
            for (label, shape) in presets {
                if ui.small_button(label).clicked() {
                    self.outline_edit(HighlightEdit::SetShape {
                        shape,
                        points: 40,
                        key: key.clone(),
                    });
                }
            }
        });
    }

    /// The key's colour × intensity over the plane (inside the curve), redrawn when the
    /// model or the key changes: texel p has θ = atan2(p), d = |p|/R(θ).
    pub(super) fn plane_texture(&mut self, ctx: &egui::Context) -> egui::TextureHandle {
        let stamp = (self.revision, self.editor.key);
        if let Some((n, k, t)) = &self.plane_texture
            && (*n, *k) == stamp
        {
            return t.clone();
        }
        const N: usize = 128;
        let rgba = plane_picture(&self.editor.model, self.editor.key, N);
        let t = ctx.load_texture(
            "sketch-plane",
            egui::ColorImage::from_rgba_unmultiplied([N, N], &rgba),
            egui::TextureOptions::LINEAR,
        );
        self.plane_texture = Some((stamp.0, stamp.1, t.clone()));
        t
    }

    /// The sketching plane: the key's colour inside its curve, the curve, and the stroke
    /// being drawn. Plane coordinates span [−0.5, 0.5] over the canvas.
    pub(super) fn sketch_plane(&mut self, ui: &mut egui::Ui) {
        let side = PLANE_PX;
        let (response, painter) = ui.allocate_painter(egui::vec2(side, side), egui::Sense::drag());
        response.widget_info(|| {
            egui::WidgetInfo::labeled(egui::WidgetType::Other, true, "Sketching plane")
        });
        let rect = response.rect;
        let scale = side as f64;
        // Plane points are drawn upright, as the 3-D result shows them.
        let to_screen = |p: [f64; 2]| {
            let [right, up] = plane_to_image(p);
            egui::pos2(
                rect.center().x + (right * scale) as f32,
                rect.center().y - (up * scale) as f32,
            )
        };
        let texture = self.plane_texture(ui.ctx());
        painter.image(
            texture.id(),
            rect,
            egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
            egui::Color32::WHITE,
        );
        let curve = &self.editor.model.key(self.editor.key).curve;
        let outline: Vec<egui::Pos2> = (0..=180)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 180.0;
                let r = curve.radius(t);
                to_screen([r * t.cos(), r * t.sin()])
            })
            .collect();
        painter.add(egui::Shape::line(
            outline,
            egui::Stroke::new(2.0, egui::Color32::from_rgb(240, 200, 80)),
        ));
        if let Some(pos) = response.interact_pointer_pos()
            && response.dragged()
        {
            let p = image_to_plane([
                f64::from(pos.x - rect.center().x) / scale,
                f64::from(rect.center().y - pos.y) / scale,
            ]);
            if self.editor.stroke.last() != Some(&p) {
                self.editor.stroke.push(p);
            }
        }
        if response.drag_stopped() && self.tool == Tool::Brush {
            self.paint_stroke();
        }
        // The brush's footprint under the pointer: its radius is in curve units, so it
        // is R(θ) times larger on the plane where the curve is wider.
        if self.tool == Tool::Brush
            && let Some(pos) = response.hover_pos()
        {
            let [x, y] = image_to_plane([
                f64::from(pos.x - rect.center().x) / scale,
                f64::from(rect.center().y - pos.y) / scale,
            ]);
            let curve = &self.editor.model.key(self.editor.key).curve;
            let r = curve.radius(y.atan2(x)) * self.brush_radius * scale;
            painter.circle_stroke(
                pos,
                r as f32,
                egui::Stroke::new(1.5, egui::Color32::from_rgb(90, 180, 255)),
            );
        }
        let stroke: Vec<egui::Pos2> = self.editor.stroke.iter().map(|p| to_screen(*p)).collect();
        if stroke.len() > 1 {
            painter.add(egui::Shape::line(
                stroke,
                egui::Stroke::new(2.0, egui::Color32::from_rgb(90, 180, 255)),
            ));
        }
    }

    /// Paints the drawn stroke into the colour layer: plane points become curve units
    /// (the curve at distance 1), p ↦ p/R(θ).
    pub fn paint_stroke(&mut self) {
        let stroke = std::mem::take(&mut self.editor.stroke);
        if stroke.is_empty() {
            return;
        }
        let curve = &self.editor.model.key(self.editor.key).curve;
        let points = stroke
            .iter()
            .map(|p| {
                let theta = p[1].atan2(p[0]);
                let r = curve.radius(theta).max(1e-9);
                [p[0] / r, p[1] / r]
            })
            .collect();
        self.edit(HighlightEdit::Brush {
            points,
            radius: self.brush_radius,
            rgb: self.brush_rgb,
            hardness: 0.5,
            layer: self.brush_layer,
            key: self.key_name(),
        });
    }
}

impl std::fmt::Debug for Editor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Editor")
            .field("key", &self.key)
            .field("edits", &self.edits.len())
            .field("undone", &self.undone.len())
            .field("stroke", &self.stroke.len())
            .field("library_id", &self.library_id)
            .finish_non_exhaustive()
    }
}

/// The sketching plane as the canvas shows it, `n`² sRGB8 RGBA texels: the key's colour ×
/// intensity inside its curve, dark grey outside. Texel (i, j) is the upright picture's
/// point (right, up) in [−0.5, 0.5]² (rows from the top), turned onto the plane by
/// [`image_to_plane`], so the canvas agrees with the object.
pub fn plane_picture(model: &Highlight, key: Key, n: usize) -> Vec<u8> {
    let config = model.key(key);
    let mut rgba = vec![0u8; n * n * 4];
    for j in 0..n {
        for i in 0..n {
            let right = (i as f64 + 0.5) / n as f64 - 0.5;
            let up = 0.5 - (j as f64 + 0.5) / n as f64;
            let [x, y] = image_to_plane([right, up]);
            // Texel p has θ = atan2(p), d = |p|/R(θ).
            let theta = y.atan2(x);
            let d = (x * x + y * y).sqrt() / config.curve.radius(theta).max(1e-9);
            let px = &mut rgba[(j * n + i) * 4..(j * n + i) * 4 + 4];
            if d <= 1.0 {
                let c = config.layers.sample(d, theta);
                for k in 0..3 {
                    px[k] = (c[k].clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0) as u8;
                }
                px[3] = 255;
            } else {
                px.copy_from_slice(&[24, 24, 24, 255]);
            }
        }
    }
    rgba
}

#[cfg(test)]
mod zoom_tests {
    use super::*;

    /// Zoomed, the 3-D result looks at the highlight's centre with a narrow field, so
    /// the highlight covers more of the picture than on the whole sphere.
    #[test]
    fn zooming_frames_the_highlight_larger() {
        let h = brdf::highlight_asset::preset("circle", 40).expect("circle");
        let material = Arc::new(render::RenderMaterial::Highlight(Arc::new(h)));
        let lit_share = |zoom: bool| {
            let scene = result_scene(zoom, 240).expect("scene");
            let resolver = render::SingleMaterial(Arc::clone(&material));
            let prepared =
                render::prepare(&scene, &resolver, render::FileAccess::Denied).expect("prepare");
            let pixels = render::cpu::render(&prepared);
            let lit = pixels.iter().filter(|p| p[0] + p[1] + p[2] > 0.3).count();
            lit as f64 / pixels.len() as f64
        };
        let (whole, zoomed) = (lit_share(false), lit_share(true));
        assert!(whole > 0.0, "the highlight shows on the sphere");
        assert!(zoomed > 4.0 * whole, "zoomed {zoomed} vs whole {whole}");
        let scene = result_scene(true, 240).expect("scene");
        assert_eq!(scene.camera.fov_y_deg, ZOOM_FOV_DEG);
        let t = scene.camera.target;
        let r = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        assert!((r - 1.0).abs() < 1e-5, "the target lies on the unit sphere");
    }
}
