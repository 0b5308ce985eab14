//! The Studio's ISF curve editor (SPEC §8): a curves material's two boundary curves
//! σ_r(r) = σ(r, 0) and σ_s(s) = σ(0, s), per channel, as rational quadratic Béziers
//! through P₀ = (0, σ(0, 0)), P₁ (the control point, with its weight w) and P₂ = (1, 0).
//! Drag P₁ anywhere above the axis, drag P₀ up or down (it is shared by both curves, so
//! **continuity at (0, 0) holds by construction**), or type the numbers; the weight
//! slider pulls the curve towards P₁. Every change is an undoable step, and the preview
//! (fitted | edited) re-renders on a worker thread. Save stores the edit as a new
//! version of the material (the service checks it and measures its errors against the
//! material's measurement); Refit turns the edit back into rational curves by the DCA,
//! on a worker thread, and saves that.

use std::sync::Arc;
use std::time::{Duration, Instant};

use brdf::model::{ChannelSigma, IsfModel, QuadBezier};
use eframe::egui;

use super::axes::Mapping;

mod canvas;
use super::{Msg, Worker, describe, error_label, note_field, note_or, renderer};

/// Which boundary curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curve {
    /// σ_r(r) = σ(r, 0).
    R,
    /// σ_s(s) = σ(0, s).
    S,
}

/// Which point of a curve is dragged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Handle {
    Start,
    Control,
}

/// The weight sliders' range: below 0.05 a conic is all but a straight line, above 20
/// all but its control polygon.
const WEIGHT_RANGE: (f64, f64) = (0.05, 20.0);

/// Pixels per decade of weight on the sliders: 26 px change a weight by less than 2×.
const WEIGHT_PX_PER_DECADE: f32 = 100.0;

/// Side of the preview panels, pixels.
const PREVIEW_PX: u32 = 160;

/// The curve editor's state.
pub struct CurveEditor {
    pub material_id: String,
    /// The version whose curves were opened.
    pub opened_version: u32,
    /// The latest version when the editor opened or last saved: the save is a
    /// compare-and-set on it, so an edit never silently overwrites someone else's.
    pub base_version: u32,
    /// The note the next save stores in its version.
    pub note: String,
    pub name: String,
    /// The document it came from (its provenance goes with the edit).
    pub source: proto::IsfMaterial,
    /// The model as fitted, for reference.
    pub fitted: IsfModel,
    /// The Bézier model being edited.
    pub model: IsfModel,
    history: Vec<IsfModel>,
    future: Vec<IsfModel>,
    /// The channel edited (0 r, 1 g, 2 b).
    pub channel: usize,
    /// Apply each change to all three channels, scaled by each channel's σ(0, 0).
    pub all_channels: bool,
    pub log_scale: bool,
    drag: Option<(Curve, Handle, IsfModel)>,
    /// The vertical scale while a drag runs (so the canvas does not rescale under it).
    frozen_y_max: Option<f64>,
    pub preview: Option<egui::TextureHandle>,
    pub render_ms: Option<f64>,
    busy: bool,
    dirty: bool,
    pub busy_refit: bool,
    pub status: Option<String>,
    pub error: Option<String>,
}

impl CurveEditor {
    /// Opens a library material's curves: a curves material is approximated by Béziers
    /// (`IsfModel::to_bezier`), a Bézier material is edited as it is.
    pub fn open(m: &proto::Material) -> Result<CurveEditor, String> {
        let proto::MaterialDocument::Isf(doc) = &m.document else {
            return Err(format!(
                "{} is an analytic material: only ISF curves have boundary curves to edit",
                m.name
            ));
        };
        let fitted = IsfModel::from_material(doc).map_err(|e| e.to_string())?;
        let model = match doc.form {
            proto::Form::Bezier => fitted.clone(),
            proto::Form::Curves => fitted.to_bezier().ok_or("no boundary curves")?,
            proto::Form::Surface | proto::Form::Analytic => {
                return Err(format!(
                    "{} is a surface fit: only the curves form has boundary curves to edit (refit it with the curves form)",
                    m.name
                ));
            }
        };
        Ok(CurveEditor {
            material_id: m.id.clone().into(),
            opened_version: m.version,
            base_version: m.latest_version,
            note: String::new(),
            name: m.name.clone(),
            source: (**doc).clone(),
            fitted,
            model,
            history: Vec::new(),
            future: Vec::new(),
            channel: 0,
            all_channels: true,
            log_scale: false,
            drag: None,
            frozen_y_max: None,
            preview: None,
            render_ms: None,
            busy: false,
            dirty: true,
            busy_refit: false,
            status: None,
            error: None,
        })
    }

    /// The edited channel's curves: (σ(0, 0), σ_r, σ_s).
    pub fn curves(&self, channel: usize) -> (f64, QuadBezier, QuadBezier) {
        match &self.model.channels[channel] {
            ChannelSigma::Bezier {
                sigma00,
                r_curve,
                s_curve,
                ..
            } => (*sigma00, *r_curve, *s_curve),
            // `open` only builds Bézier models.
            _ => {
                let flat = QuadBezier {
                    y0: 0.0,
                    control: [0.5, 0.0],
                    weight: 1.0,
                };
                (0.0, flat, flat)
            }
        }
    }

    /// ρ_d of a channel's Lambertian base, in sr⁻¹ (0 for a lobe alone).
    pub fn diffuse_per_sr(&self, channel: usize) -> f64 {
        self.model.channels[channel].diffuse_per_sr()
    }

    /// Sets the edited channel's ρ_d (≥ 0), or every channel's in the same ratio to
    /// their σ(0, 0) as `change` keeps heights.
    fn set_diffuse(&mut self, diffuse_per_sr: f64) {
        let kd = diffuse_per_sr.max(0.0);
        let (y00, ..) = self.curves(self.channel);
        for ch in 0..3 {
            if ch != self.channel && !self.all_channels {
                continue;
            }
            let k = if ch == self.channel || y00 <= 0.0 {
                1.0
            } else {
                self.curves(ch).0 / y00
            };
            if let ChannelSigma::Bezier { diffuse_per_sr, .. } = &mut self.model.channels[ch] {
                *diffuse_per_sr = kd * k;
            }
        }
        self.dirty = true;
    }

    /// Applies `change` to the edited channel's (σ(0, 0), σ_r, σ_s), or to every
    /// channel: the others get the same abscissa and weight, and heights scaled by
    /// their own σ(0, 0) over the edited one's, so their colour ratio is kept.
    fn change(&mut self, change: impl Fn(&mut f64, &mut QuadBezier, &mut QuadBezier)) {
        let (y00, r0, s0) = self.curves(self.channel);
        let (mut y, mut r, mut s) = (y00, r0, s0);
        change(&mut y, &mut r, &mut s);
        // σ ≥ 0: heights stay above the axis; weights stay positive.
        y = y.max(0.0);
        for c in [&mut r, &mut s] {
            c.control = [c.control[0].clamp(0.0, 1.0), c.control[1].max(0.0)];
            c.weight = c.weight.clamp(1e-3, 1e3);
            c.y0 = y;
        }
        for ch in 0..3 {
            if ch == self.channel {
                self.model.channels[ch] = ChannelSigma::Bezier {
                    sigma00: y,
                    r_curve: r,
                    s_curve: s,
                    diffuse_per_sr: self.diffuse_per_sr(ch),
                };
                continue;
            }
            if !self.all_channels {
                continue;
            }
            let (cy, cr, cs) = self.curves(ch);
            let k = if y00 > 0.0 { cy / y00 } else { 1.0 };
            self.model.channels[ch] = ChannelSigma::Bezier {
                sigma00: y * k,
                r_curve: scaled_curve(r, r0, cr, k, y * k),
                s_curve: scaled_curve(s, s0, cs, k, y * k),
                diffuse_per_sr: self.diffuse_per_sr(ch),
            };
        }
        self.dirty = true;
    }

    fn checkpoint(&mut self) {
        self.history.push(self.model.clone());
        self.future.clear();
        self.status = None;
    }

    /// Moves a curve's control point P₁ (one undoable step).
    pub fn set_control(&mut self, curve: Curve, control: [f64; 2]) {
        self.checkpoint();
        self.change(|_, r, s| pick(curve, r, s).control = control);
    }

    /// Sets a curve's weight w (one undoable step).
    pub fn set_weight(&mut self, curve: Curve, weight: f64) {
        self.checkpoint();
        self.change(|_, r, s| pick(curve, r, s).weight = weight);
    }

    /// Moves the shared start point P₀ = (0, σ(0, 0)) of both curves (one step).
    pub fn set_sigma00(&mut self, sigma00: f64) {
        self.checkpoint();
        self.change(|y, _, _| *y = sigma00);
    }

    pub fn can_undo(&self) -> bool {
        !self.history.is_empty()
    }

    pub fn undo(&mut self) -> bool {
        let Some(previous) = self.history.pop() else {
            return false;
        };
        self.future
            .push(std::mem::replace(&mut self.model, previous));
        self.dirty = true;
        true
    }

    pub fn redo(&mut self) -> bool {
        let Some(next) = self.future.pop() else {
            return false;
        };
        self.history.push(std::mem::replace(&mut self.model, next));
        self.dirty = true;
        true
    }

    /// The edited material as a `specula-isf` document of form `bezier`.
    pub fn document(&self) -> proto::IsfMaterial {
        let mut provenance = self.source.provenance.clone();
        provenance.settings.form = proto::Form::Bezier;
        self.model
            .to_material(self.source.name.clone(), provenance, [[0.0; 2]; 3])
    }

    /// Re-renders fitted | edited when something changed and no render runs.
    pub fn pump(&mut self, worker: &Worker) {
        if !self.dirty || self.busy {
            return;
        }
        self.dirty = false;
        self.busy = true;
        let panels = [
            Arc::new(render::RenderMaterial::Isf(Box::new(self.fitted.clone()))),
            Arc::new(render::RenderMaterial::Isf(Box::new(self.model.clone()))),
        ];
        worker.spawn_local(move || {
            let start = Instant::now();
            let result = renderer()
                .strip(
                    &panels,
                    proto::ScenePreset::Sphere,
                    proto::LightPreset::Sun,
                    PREVIEW_PX,
                )
                .map(|(img, _)| {
                    let size = [img.width() as usize, img.height() as usize];
                    (
                        egui::ColorImage::from_rgba_unmultiplied(size, img.as_raw()),
                        start.elapsed().as_secs_f64() * 1e3,
                    )
                })
                .map_err(|e| e.to_string());
            Msg::CurvesRendered(result)
        });
    }

    pub fn rendered(
        &mut self,
        ctx: &egui::Context,
        result: Result<(egui::ColorImage, f64), String>,
    ) {
        self.busy = false;
        match result {
            Ok((img, ms)) => {
                self.preview = Some(ctx.load_texture("curves", img, egui::TextureOptions::LINEAR));
                self.render_ms = Some(ms);
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Saves the edit as a new version.
    pub fn save(&mut self, worker: &Worker) {
        let (id, base, doc) = (self.material_id.clone(), self.base_version, self.document());
        let note = note_or(&self.note, || "curves edited".into());
        self.status = Some("saving…".into());
        worker.spawn(move |c| Msg::CurvesSaved(store_version(c, &id, base, doc, note)));
    }

    /// Refits the edited curves to rational curves (the DCA on the edit tabulated on the
    /// MERL grid, with the source's coefficient budget) and saves that as a new version.
    pub fn refit(&mut self, worker: &Worker) {
        let (id, base, model, source) = (
            self.material_id.clone(),
            self.base_version,
            self.model.clone(),
            self.source.clone(),
        );
        let note = note_or(&self.note, || {
            "curves edited, refitted to rational form".into()
        });
        self.busy_refit = true;
        self.status = Some("refitting the edit to rational curves…".into());
        worker.spawn(move |c| {
            Msg::CurvesSaved(
                refit_blocking(&model, &source)
                    .and_then(|doc| store_version(c, &id, base, doc, note)),
            )
        });
    }

    /// A save came back: the editor now edits the new version.
    pub fn saved(&mut self, result: Result<Box<proto::Material>, String>) -> Option<String> {
        self.busy_refit = false;
        match result {
            Ok(m) => {
                self.base_version = m.version;
                self.opened_version = m.version;
                self.note.clear();
                self.status = Some(format!("Saved as version {} of {}", m.version, m.name));
                if let proto::MaterialDocument::Isf(doc) = &m.document
                    && doc.form == proto::Form::Curves
                    && let Ok(fitted) = IsfModel::from_material(doc)
                {
                    // A refit: keep editing its Bézier approximation.
                    if let Some(bz) = fitted.to_bezier() {
                        self.model = bz;
                        self.dirty = true;
                    }
                    self.source = (**doc).clone();
                }
                self.error = None;
                Some(m.id.clone().into())
            }
            Err(e) => {
                self.status = None;
                self.error = Some(e);
                None
            }
        }
    }

    /// The editor tab.
    pub fn ui(&mut self, ui: &mut egui::Ui, worker: &Worker) {
        egui::Panel::right("curves-side")
            .default_size(2.0 * PREVIEW_PX as f32 + 30.0)
            .show(ui, |ui| {
                ui.heading("Fitted | edited");
                // Room held for the first render, so the buttons below never move
                // when it lands.
                let w = 2.0 * PREVIEW_PX as f32;
                match &self.preview {
                    Some(t) => {
                        ui.add(egui::Image::new(t).fit_to_exact_size(egui::vec2(w, w / 2.0)));
                    }
                    None => {
                        ui.add_sized([w, w / 2.0], egui::Spinner::new());
                    }
                }
                ui.label(match self.render_ms {
                    Some(ms) => format!("rendered in {ms:.0} ms"),
                    None => "rendering…".into(),
                });
                ui.label(format!("{} steps", self.history.len()));
                note_field(ui, &mut self.note, 2.0 * PREVIEW_PX as f32);
                ui.horizontal(|ui| {
                    if ui.button("Save curves").clicked() {
                        self.save(worker);
                    }
                    if ui
                        .add_enabled(!self.busy_refit, egui::Button::new("Refit to rational"))
                        .clicked()
                    {
                        self.refit(worker);
                    }
                });
                if let Some(s) = &self.status {
                    ui.label(s.clone());
                }
                if let Some(e) = &self.error {
                    error_label(ui, e.clone());
                }
            });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.heading(format!(
                "Curves of {}, version {} (saves as version {})",
                self.name,
                self.opened_version,
                self.base_version + 1
            ));
            ui.horizontal(|ui| {
                ui.label("Channel");
                for (c, name) in ["Red", "Green", "Blue"].into_iter().enumerate() {
                    ui.selectable_value(&mut self.channel, c, name);
                }
                ui.checkbox(&mut self.all_channels, "Edit all channels together");
                ui.checkbox(&mut self.log_scale, "Log scale");
                if ui
                    .add_enabled(self.can_undo(), egui::Button::new("Undo step"))
                    .clicked()
                {
                    self.undo();
                }
                if ui
                    .add_enabled(!self.future.is_empty(), egui::Button::new("Redo step"))
                    .clicked()
                {
                    self.redo();
                }
            });
            ui.label("Drag P₁ (the square) to reshape a curve, P₀ (the circle) to move σ(0, 0).");
            ui.horizontal(|ui| {
                self.canvas(ui, Curve::R);
                self.canvas(ui, Curve::S);
            });
            self.numbers_ui(ui);
        });
        self.pump(worker);
    }

    /// Exact values, typed.
    fn numbers_ui(&mut self, ui: &mut egui::Ui) {
        let (y, r, s) = self.curves(self.channel);
        let mut values = [
            y,
            r.control[0],
            r.control[1],
            r.weight,
            s.control[0],
            s.control[1],
            s.weight,
            self.diffuse_per_sr(self.channel),
        ];
        let labels = [
            "sigma(0,0)",
            "r control x",
            "r control y",
            "r weight",
            "s control x",
            "s control y",
            "s weight",
            "diffuse base (1/sr)",
        ];
        let (mut changed, mut started) = (None, false);
        egui::Grid::new("curve-numbers")
            .num_columns(2)
            .show(ui, |ui| {
                for (k, label) in labels.iter().enumerate() {
                    let l = ui.label(*label);
                    let speed = if k == 0 || k == 2 || k == 5 || k == 7 {
                        (y.abs() * 0.005).max(1e-4)
                    } else {
                        0.005
                    };
                    // Weights: a logarithmic slider over the useful range, wide enough
                    // that a pixel is a small step (WEIGHT_PX_PER_DECADE); values
                    // outside it (typed, or fitted) are kept, not clamped.
                    let widget: egui::Response = if k == 3 || k == 6 {
                        ui.spacing_mut().slider_width =
                            WEIGHT_PX_PER_DECADE * (WEIGHT_RANGE.1 / WEIGHT_RANGE.0).log10() as f32;
                        ui.add(
                            egui::Slider::new(&mut values[k], WEIGHT_RANGE.0..=WEIGHT_RANGE.1)
                                .logarithmic(true)
                                .clamping(egui::SliderClamping::Never),
                        )
                    } else {
                        ui.add(
                            egui::DragValue::new(&mut values[k])
                                .speed(speed)
                                .max_decimals(5),
                        )
                    };
                    let resp = widget.labelled_by(l.id);
                    if resp.drag_started() {
                        started = true;
                    }
                    // Only the user's own changes count (a widget may normalise a
                    // value it shows).
                    let touched = resp.dragged()
                        || resp.drag_stopped()
                        || resp.has_focus()
                        || resp.lost_focus()
                        || resp.is_pointer_button_down_on();
                    if resp.changed() && touched {
                        // A typed value is one step; a drag is one step from its start.
                        changed = Some((k, !resp.dragged()));
                    }
                    ui.end_row();
                }
            });
        if started {
            self.checkpoint();
        }
        let Some((k, step)) = changed else { return };
        if step {
            self.checkpoint();
        }
        match k {
            0 => self.change(|y, _, _| *y = values[0]),
            1 | 2 => self.change(|_, r, _| r.control = [values[1], values[2]]),
            3 => self.change(|_, r, _| r.weight = values[3]),
            4 | 5 => self.change(|_, _, s| s.control = [values[4], values[5]]),
            6 => self.change(|_, _, s| s.weight = values[6]),
            _ => self.set_diffuse(values[7]),
        }
    }
}

impl std::fmt::Debug for CurveEditor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CurveEditor")
            .field("material_id", &self.material_id)
            .field("base_version", &self.base_version)
            .field("channel", &self.channel)
            .field("steps", &self.history.len())
            .field("status", &self.status)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

/// Stores `doc` as the next version of material `id`, if `base` is still its latest.
fn store_version(
    c: &crate::Client,
    id: &str,
    base: u32,
    doc: proto::IsfMaterial,
    note: String,
) -> Result<Box<proto::Material>, String> {
    c.patch_material(
        id,
        &proto::MaterialPatch {
            document: Some(proto::MaterialDocument::Isf(Box::new(doc))),
            base_version: Some(base),
            note: Some(note),
            ..Default::default()
        },
    )
    .map(Box::new)
    .map_err(|e| describe(&e))
}

fn pick<'a>(curve: Curve, r: &'a mut QuadBezier, s: &'a mut QuadBezier) -> &'a mut QuadBezier {
    match curve {
        Curve::R => r,
        Curve::S => s,
    }
}

fn pick_copy(curve: Curve, r: QuadBezier, s: QuadBezier) -> QuadBezier {
    match curve {
        Curve::R => r,
        Curve::S => s,
    }
}

/// Another channel's curve after the edited channel's curve went from `before` to
/// `after`: the same abscissa and weight, its own height moved by the change × k.
fn scaled_curve(
    after: QuadBezier,
    before: QuadBezier,
    own: QuadBezier,
    k: f64,
    y0: f64,
) -> QuadBezier {
    QuadBezier {
        y0,
        control: [
            after.control[0],
            (own.control[1] + (after.control[1] - before.control[1]) * k).max(0.0),
        ],
        weight: after.weight,
    }
}

/// How long a refit may run: it is interactive, and the DCA's best model so far is kept
/// when the budget ends.
pub const REFIT_BUDGET: Duration = Duration::from_secs(20);

/// The DCA refit of an edited model: tabulated on the MERL grid, fitted in the curves
/// form with the source's coefficient budget, with the source's provenance.
pub fn refit_blocking(
    model: &IsfModel,
    source: &proto::IsfMaterial,
) -> Result<proto::IsfMaterial, String> {
    let merl = brdf::merl::MerlBrdf::tabulate(|l, v| model.eval_brdf(l, v));
    let defaults = brdf::fit::FitOptions::default();
    let opts = brdf::fit::FitOptions {
        form: proto::Form::Curves,
        // The curve editor refits to curves: no fallback to another form.
        auto_form: false,
        coefficients: source.provenance.settings.coefficients.max(3),
        time_budget: REFIT_BUDGET,
        ..defaults
    };
    let (_, out) = brdf::fit::fit_measurement(
        &brdf::Measurement::Merl(merl),
        &opts,
        &brdf::fit::no_observer,
    )
    .map_err(|e| e.to_string())?;
    let provenance = &source.provenance;
    Ok(out.material(
        source.name.clone(),
        brdf::fit::Source {
            sha256: provenance.source_sha256.clone(),
            format: "edited".into(),
            name: provenance.source_name.clone(),
            conversion: provenance.conversion.clone(),
        },
        &opts,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn editor() -> CurveEditor {
        let fitted = render::fixtures::fitted_ggx(&render::fixtures::ggx_measurement());
        let provenance = proto::Provenance {
            source_sha256: "0".repeat(64),
            source_format: "merl_binary".into(),
            source_name: None,
            conversion: None,
            settings: brdf::fit::FitOptions {
                coefficients: 5,
                ..Default::default()
            }
            .settings(),
            errors: Vec::new(),
            generator: "test".into(),
        };
        let doc = fitted.to_material(Some("t".into()), provenance, [[0.0; 2]; 3]);
        let m = proto::Material {
            id: "m".into(),
            version: 1,
            latest_version: 1,
            name: "t".into(),
            description: String::new(),
            tags: Vec::new(),
            form: proto::Form::Curves,
            measurement: None,
            team: None,
            shared: false,
            archived: false,
            created_ms: 0,
            note: String::new(),
            stale_import: None,
            document: proto::MaterialDocument::Isf(Box::new(doc)),
            report: None,
        };
        CurveEditor::open(&m).expect("curves open")
    }

    #[test]
    fn edits_keep_continuity_positivity_and_undo() {
        let mut e = editor();
        let start = e.model.clone();
        e.channel = 1;
        e.set_sigma00(0.9);
        for c in 0..3 {
            let (y, r, s) = e.curves(c);
            assert_eq!((r.y0, s.y0), (y, y), "P0 is shared by both curves");
            assert!((r.eval(0.0) - y).abs() < 1e-12 && (s.eval(0.0) - y).abs() < 1e-12);
            assert!(r.eval(1.0).abs() < 1e-9, "P2 = (1, 0)");
        }
        assert!((e.curves(1).0 - 0.9).abs() < 1e-12);
        e.set_control(Curve::S, [0.3, -5.0]);
        assert_eq!(e.curves(1).2.control, [0.3, 0.0], "heights stay >= 0");
        e.set_weight(Curve::R, 4.0);
        assert!(
            (0..3).all(|c| e.curves(c).1.weight == 4.0),
            "all channels move together"
        );
        e.all_channels = false;
        e.set_weight(Curve::R, 2.0);
        assert_eq!(e.curves(0).1.weight, 4.0);
        assert_eq!(e.curves(1).1.weight, 2.0);
        let doc = e.document();
        assert_eq!(doc.form, proto::Form::Bezier);
        let back = IsfModel::from_material(&doc).expect("a valid document");
        assert_eq!(back.channels, e.model.channels, "the document round-trips");
        for _ in 0..4 {
            assert!(e.undo());
        }
        assert!(!e.undo());
        assert_eq!(e.model, start);
        assert!(e.redo());
        assert!((e.curves(1).0 - 0.9).abs() < 1e-12);
    }

    #[test]
    fn a_refit_of_an_unedited_curve_reproduces_it() {
        let e = editor();
        let doc = refit_blocking(&e.model, &e.source).expect("refit");
        assert_eq!(doc.form, proto::Form::Curves);
        let refit = IsfModel::from_material(&doc).expect("valid");
        for c in 0..3 {
            for k in 0..=10 {
                let x = k as f64 / 10.0;
                let (want, got) = (
                    e.model.channels[c].sigma(x, 0.0),
                    refit.channels[c].sigma(x, 0.0),
                );
                assert!(
                    (want - got).abs() <= 0.05 * e.curves(c).0.max(1e-9) + 1e-6,
                    "channel {c} r = {x}: {want} vs {got}"
                );
            }
        }
    }
}
