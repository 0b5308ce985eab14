//! The Studio's 3-D viewer: the selected material or highlight on a sphere, shader ball
//! or plane, with an orbit camera (drag the image, scroll to zoom), a light-direction
//! gizmo (drag the sun on the disk that faces the camera), and a choice of lighting (a
//! directional sun, the procedural sky with its sun at the gizmo's direction, or an
//! `.hdr`/`.exr` environment file). It renders with `render::Renderer` (the same WGSL as
//! the service's previews, on the GPU or lavapipe, else the CPU reference) **on a worker
//! thread**: one render in flight, and a change made while it runs is rendered as soon as
//! it ends, so dragging never queues stale frames. Beside it: the service's
//! measured | fit | difference comparison, the ISF plots, and picking on the sphere, which
//! reports the highlight's key weights (l_z², l_x², l_y²) at the picked point.

use std::sync::Arc;

use eframe::egui;
use render::math::{dot, normalize};

use super::browser::{self, Browse, Browsed, FileBrowser};
use super::{AnalyticEditor, Msg, Worker, error_label, load_png};

mod compare;
mod passes;
mod view;

use compare::{COMPARE_PX, COMPARE_SPP, MeasuredCache, compare_here, measured_material};
pub use passes::{Refining, ViewPass};
pub use view::{Lighting, Pick, Shape, ViewSettings};

/// Side of the viewer's render, pixels.
pub const VIEW_PX: u32 = 256;

/// The 3-D view's side follows the window in steps of this many pixels (a render per
/// step, not per pixel of a resize), between [`VIEW_PX`] and [`MAX_VIEW_PX`].
const VIEW_STEP_PX: u32 = 32;
pub const MAX_VIEW_PX: u32 = 1024;

/// The width the three orbit sliders need side by side, points.
const ORBIT_ROW_PX: f32 = 600.0;

/// How the viewer's settings differ from those its view was drawn with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Change {
    None,
    Exposure,
    View,
}

/// What the viewer shows.
#[derive(Debug, Clone)]
pub struct Subject {
    pub name: String,
    /// Library id (a material's or a highlight's).
    pub id: String,
    /// The version shown, and the latest when it was opened.
    pub version: u32,
    pub latest_version: u32,
    pub highlight: bool,
    pub material: Arc<render::RenderMaterial>,
}

/// The viewer drawing through `egui_wgpu`: a renderer on the window's own device, whose
/// frames stay on the device as textures registered with egui's renderer (no read-back,
/// no upload). Without it (no wgpu window, as in most tests) frames come back through
/// `render::Renderer` as images.
pub struct GpuView {
    renderer: Arc<render::gpu::GpuRenderer>,
    egui: Arc<egui::mutex::RwLock<eframe::egui_wgpu::Renderer>>,
    device: eframe::egui_wgpu::wgpu::Device,
    pub texture: Option<egui::TextureId>,
}

impl std::fmt::Debug for GpuView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuView")
            .field("renderer", &self.renderer.description())
            .field("texture", &self.texture)
            .finish_non_exhaustive()
    }
}

impl GpuView {
    /// The renderer on `state`'s device, checked by its self-test.
    pub fn new(state: &eframe::egui_wgpu::RenderState) -> Result<GpuView, String> {
        let renderer = render::gpu::GpuRenderer::with_device(
            &state.adapter,
            state.device.clone(),
            state.queue.clone(),
        )
        .and_then(|g| g.self_test().map(|()| g))
        .map_err(|e| e.to_string())?;
        Ok(GpuView {
            renderer: Arc::new(renderer),
            egui: Arc::clone(&state.renderer),
            device: state.device.clone(),
            texture: None,
        })
    }

    pub fn description(&self) -> String {
        format!("egui_wgpu on {}", self.renderer.description())
    }
}

/// The viewer's state.
#[derive(Default)]
pub struct Viewer {
    /// Set when the window's wgpu device runs the renderer.
    pub gpu: Option<GpuView>,
    /// Why it does not, when it was tried.
    pub gpu_fallback: Option<String>,
    pub subject: Option<Subject>,
    pub settings: ViewSettings,
    pub image: Option<egui::TextureHandle>,
    pub render_ms: Option<f64>,
    pub renderer: String,
    busy: bool,
    dirty: bool,
    /// The settings the view shown (or in flight) was drawn with.
    drawn_settings: Option<ViewSettings>,
    /// Measured | fit | difference, and where it was seen from.
    pub compare: Option<(egui::TextureHandle, String)>,
    /// The last measurement fetched for a compare: its id and its render material.
    measured: MeasuredCache,
    pub plot: Option<(String, egui::TextureHandle)>,
    pub pick: Option<Pick>,
    pub error: Option<String>,
    pub env_path_draft: String,
    /// Renders finished so far.
    pub renders: u64,
    /// The side of the view and of its renders, pixels: it follows the window.
    pub view_px: u32,
    /// The next pass of the current view (an index into `passes_spp`).
    pass: usize,
    /// Samples per pixel of the render in flight, and of the one shown.
    rendering_spp: u32,
    pub spp_shown: u32,
    /// The environment-map browser, when open.
    pub env_browser: Option<FileBrowser>,
    /// The parameter sliders of an analytic subject.
    pub analytic: Option<AnalyticEditor>,
    /// The view being refined, between its passes.
    refining: Option<Refining>,
    /// Milliseconds of every pass of the view shown so far: the time to reach
    /// `spp_shown` from the view's first pass.
    pub refine_ms: f64,
    /// Where *Save view* writes the PNG, and how the last save went.
    pub save_path: String,
    pub save_status: Option<Result<String, String>>,
}

impl std::fmt::Debug for Viewer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Viewer")
            .field("subject", &self.subject.as_ref().map(|s| &s.name))
            .field("settings", &self.settings)
            .field("rendered", &self.texture_id().is_some())
            .field("on_device", &self.gpu.is_some())
            .field("render_ms", &self.render_ms)
            .field("compare", &self.compare.is_some())
            .field("plot", &self.plot.as_ref().map(|p| &p.0))
            .field("pick", &self.pick)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

impl Viewer {
    /// Shows `subject` from now on.
    pub fn show_subject(&mut self, subject: Subject) {
        self.subject = Some(subject);
        self.compare = None;
        self.plot = None;
        self.pick = None;
        self.error = None;
        self.dirty = true;
    }

    /// Asks for a render with the current settings.
    pub fn invalidate(&mut self) {
        self.dirty = true;
    }

    /// Starts the next pass, if any and none is running: a change of view starts again
    /// from the first, fast pass.
    pub fn pump(&mut self, worker: &Worker) {
        if self.busy {
            return;
        }
        let Some(subject) = &self.subject else {
            return;
        };
        let change = self.change();
        if self.dirty || change != Change::None {
            self.drawn_settings = Some(self.settings.clone());
        }
        if self.dirty || change == Change::View {
            self.dirty = false;
            self.pass = 0;
        } else if change == Change::Exposure {
            // A change of exposure alone shows the samples so far again, encoded at
            // the new exposure; the passes to come are drawn at it too.
            match self.refining.take() {
                Some(mut refining) if refining.samples > 0 => {
                    refining.set_exposure(self.settings.exposure_ev);
                    self.busy = true;
                    passes::spawn(
                        worker,
                        self.gpu.as_ref(),
                        Ok(refining),
                        passes::Job::Reexpose,
                    );
                    return;
                }
                // Nothing drawn to show again: start the view from its first pass.
                _ => self.pass = 0,
            }
        }
        let Some(&spp) = self.settings.passes_spp().get(self.pass) else {
            return;
        };
        self.pass += 1;
        self.busy = true;
        self.rendering_spp = spp;
        // The first pass prepares the view; later ones continue it. It is prepared for
        // the last pass's count, so that the environment's light-sample pool is the one
        // a one-pass render to that count draws (every pass sets its own counts).
        let refining = match self.refining.take() {
            Some(r) if self.pass > 1 => Ok(r),
            _ => {
                let last_spp = self.settings.passes_spp().last().copied().unwrap_or(spp);
                Err((
                    self.settings.scene(self.view_px.max(VIEW_PX), last_spp),
                    Arc::clone(&subject.material),
                ))
            }
        };
        passes::spawn(
            worker,
            self.gpu.as_ref(),
            refining,
            passes::Job::Pass { total_spp: spp },
        );
    }

    /// Whether the view shown has every pass of its lighting (none is running or due).
    pub fn converged(&self) -> bool {
        let last = self.settings.passes_spp().last().copied().unwrap_or(1);
        self.spp_shown >= last && !self.busy && !self.dirty && self.change() == Change::None
    }

    /// How the settings differ from those the view was drawn with: the exposure alone
    /// re-encodes the samples so far; anything else is a new view.
    fn change(&self) -> Change {
        match &self.drawn_settings {
            Some(drawn) if *drawn != self.settings => {
                let exposure_only = ViewSettings {
                    exposure_ev: drawn.exposure_ev,
                    ..self.settings.clone()
                } == *drawn;
                if exposure_only {
                    Change::Exposure
                } else {
                    Change::View
                }
            }
            _ => Change::None,
        }
    }

    /// A render came back.
    pub fn rendered(
        &mut self,
        ctx: &egui::Context,
        result: Result<ViewPass<egui::ColorImage>, String>,
    ) {
        self.busy = false;
        self.renders += 1;
        match result {
            Ok(pass) => {
                self.image =
                    Some(ctx.load_texture("viewer", pass.shown, egui::TextureOptions::LINEAR));
                self.passed(pass.ms, pass.renderer, pass.refining, pass.reexposed);
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// What every pass that came back updates; the view's state is kept for the next
    /// pass unless the view changed meanwhile. A re-exposed mean adds no samples and
    /// no pass time.
    fn passed(&mut self, ms: f64, renderer: String, refining: Refining, reexposed: bool) {
        if !reexposed {
            self.render_ms = Some(ms);
            self.refine_ms = if self.pass <= 1 {
                ms
            } else {
                self.refine_ms + ms
            };
            self.spp_shown = self.rendering_spp;
            self.renderer = renderer;
        }
        self.error = None;
        self.refining = (!self.dirty).then_some(refining);
    }

    /// A render on the window's device came back as a registered texture.
    pub fn rendered_on_device(&mut self, result: Result<ViewPass<egui::TextureId>, String>) {
        self.busy = false;
        self.renders += 1;
        match (result, &mut self.gpu) {
            (Ok(pass), Some(gpu)) => {
                gpu.texture = Some(pass.shown);
                self.passed(pass.ms, pass.renderer, pass.refining, pass.reexposed);
            }
            (Ok(_), None) => {}
            (Err(e), _) => {
                // The device path failed: say so and fall back to host renders.
                self.gpu_fallback = Some(e.clone());
                self.gpu = None;
                self.error = Some(e);
                self.dirty = true;
            }
        }
    }

    /// The texture to draw: the device's, else the last host render's.
    fn texture_id(&self) -> Option<egui::TextureId> {
        match &self.gpu {
            Some(g) => g.texture,
            None => self.image.as_ref().map(|t| t.id()),
        }
    }

    /// Measured | fit | difference from the viewer's own camera and light, rendered
    /// here from the material's stored measurement (fetched once, then kept); from the
    /// server's preset camera when the measurement cannot be had here.
    pub fn request_compare(&mut self, worker: &Worker) {
        let Some(s) = &self.subject else { return };
        let (id, version, fit) = (s.id.clone(), s.version, Arc::clone(&s.material));
        let scene = self.settings.scene(COMPARE_PX, COMPARE_SPP);
        let measured = Arc::clone(&self.measured);
        let light = match self.settings.lighting {
            Lighting::Sun => proto::LightPreset::Sun,
            Lighting::Sky | Lighting::File => proto::LightPreset::Env,
        };
        let preset = match self.settings.shape {
            Shape::Sphere => proto::ScenePreset::Sphere,
            Shape::ShaderBall => proto::ScenePreset::ShaderBall,
            Shape::Plane => proto::ScenePreset::Plane,
        };
        worker.spawn(move |c| {
            let here = measured_material(c, &id, version, &measured)
                .and_then(|m| compare_here(&scene, fit, m));
            Msg::Compared(match here {
                Ok(png) => Ok((png, "from this view and light, rendered here".into())),
                Err(why) => c
                    .preview_png(&id, preset, light, COMPARE_PX, None, true)
                    .map(|f| (f.bytes, format!("from the server's preset camera: {why}")))
                    .map_err(|e| super::describe(&e)),
            })
        });
    }

    /// Fetches an ISF plot (`isf`: the (r, s) heat map, `curves`: the boundary curves).
    pub fn request_plot(&mut self, worker: &Worker, kind: &'static str) {
        let Some(s) = &self.subject else { return };
        let id = s.id.clone();
        worker.spawn(move |c| {
            Msg::Plotted(
                kind,
                c.plot_png(&id, kind)
                    .map(|f| f.bytes)
                    .map_err(|e| super::describe(&e)),
            )
        });
    }

    pub fn compared(&mut self, ctx: &egui::Context, result: Result<(Vec<u8>, String), String>) {
        match result.and_then(|(png, note)| Ok((load_png(ctx, "compare", &png)?, note))) {
            Ok((t, note)) => {
                self.compare = Some((t, note));
                self.error = None;
            }
            Err(e) => self.error = Some(e),
        }
    }

    pub fn plotted(&mut self, ctx: &egui::Context, kind: &str, result: Result<Vec<u8>, String>) {
        match result.and_then(|png| load_png(ctx, "plot", &png)) {
            Ok(t) => {
                self.plot = Some((kind.to_string(), t));
                self.error = None;
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// The viewer tab.
    pub fn ui(&mut self, ui: &mut egui::Ui, worker: &Worker) {
        // The side panel gives way on a narrow window, so that it never covers the view.
        let side_max = (ui.available_width() * 0.45).max(180.0);
        egui::Panel::right("viewer-side")
            .default_size(420.0f32.min(side_max))
            .max_size(side_max)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .auto_shrink([false, true])
                    .show(ui, |ui| self.side_ui(ui, worker));
            });
        egui::CentralPanel::default().show(ui, |ui| {
            match &self.subject {
                None => {
                    ui.label("Select a material or a highlight in the library, then View in 3-D.");
                }
                Some(s) => {
                    ui.heading(format!(
                        "Viewing {}, version {} of {}",
                        s.name, s.version, s.latest_version
                    ));
                }
            }
            self.controls_ui(ui, worker);
            self.image_ui(ui);
            if let Some(ms) = self.render_ms {
                let passes = self.settings.passes_spp();
                let last = passes.last().copied().unwrap_or(1);
                let progress = if self.settings.lighting == Lighting::Sun {
                    String::new()
                } else if self.converged() {
                    format!(
                        ", converged at {} samples per pixel in {:.0} ms",
                        self.spp_shown, self.refine_ms
                    )
                } else {
                    format!(", {} of {last} samples per pixel, refining", self.spp_shown)
                };
                ui.label(format!(
                    "{0}×{0} px, last pass {ms:.0} ms ({1}){progress}",
                    self.view_px, self.renderer
                ));
            }
            if let Some(p) = &self.pick {
                ui.label(p.describe());
            }
            if let Some(e) = &self.error {
                error_label(ui, e.clone());
            }
        });
        self.pump(worker);
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui, worker: &Worker) {
        let s = &mut self.settings;
        ui.horizontal_wrapped(|ui| {
            ui.label("Object");
            ui.selectable_value(&mut s.shape, Shape::Sphere, "Sphere");
            ui.selectable_value(&mut s.shape, Shape::ShaderBall, "Shader ball");
            ui.selectable_value(&mut s.shape, Shape::Plane, "Plane");
        });
        ui.horizontal_wrapped(|ui| {
            ui.label("Lighting");
            ui.selectable_value(&mut s.lighting, Lighting::Sun, "Sun");
            ui.selectable_value(&mut s.lighting, Lighting::Sky, "Sky");
            ui.selectable_value(&mut s.lighting, Lighting::File, "Environment file");
        });
        if s.lighting == Lighting::File {
            // The path is used once loaded, not at every keystroke.
            ui.horizontal_wrapped(|ui| {
                let label = ui.label("Environment map (.hdr or .exr path)");
                ui.add(egui::TextEdit::singleline(&mut self.env_path_draft).hint_text("path"))
                    .labelled_by(label.id);
                if ui.button("Load map").clicked() {
                    s.env_path = self.env_path_draft.trim().to_string();
                }
                if ui.button("Browse maps…").clicked() {
                    browser::list(
                        worker,
                        Browse::Environment,
                        browser::start_dir(&self.env_path_draft),
                    );
                }
            });
            if let Some(b) = &self.env_browser {
                match b.ui(ui) {
                    Browsed::Nothing => {}
                    Browsed::Enter(dir) => browser::list(worker, Browse::Environment, dir),
                    Browsed::Pick(path) => {
                        self.env_path_draft = path.display().to_string();
                        s.env_path = self.env_path_draft.clone();
                        self.env_browser = None;
                    }
                    Browsed::Close => self.env_browser = None,
                }
            }
        }
        // A slider with its value and text is a row of its own, which a wrapping row
        // cannot break: on a narrow panel the three go one under another.
        let orbit = |ui: &mut egui::Ui| {
            ui.add(egui::Slider::new(&mut s.yaw_deg, -180.0..=180.0).text("yaw°"));
            ui.add(egui::Slider::new(&mut s.pitch_deg, -85.0..=85.0).text("pitch°"));
            ui.add(egui::Slider::new(&mut s.distance, 2.0..=12.0).text("distance"));
        };
        if ui.available_width() >= ORBIT_ROW_PX {
            ui.horizontal(orbit);
        } else {
            ui.vertical(orbit);
        }
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("Exposure");
            ui.add(
                egui::Slider::new(&mut s.exposure_ev, -6.0..=6.0)
                    .step_by(0.25)
                    .suffix(" EV"),
            )
            .labelled_by(l.id);
            let sampled = s.lighting != Lighting::Sun;
            ui.add_enabled(
                sampled,
                egui::Checkbox::new(&mut s.background, "Show the environment behind"),
            )
            .on_disabled_hover_text("A sun has no background to show");
        });
    }

    /// The render, as large as the panel allows: drag to orbit, scroll to zoom, click to
    /// pick.
    fn image_ui(&mut self, ui: &mut egui::Ui) {
        // Room below for the status lines.
        let room = ui.available_size() - egui::vec2(0.0, 60.0);
        let fit = (room.x.min(room.y).max(0.0) as u32 / VIEW_STEP_PX) * VIEW_STEP_PX;
        let view_px = fit.clamp(VIEW_PX, MAX_VIEW_PX);
        if view_px != self.view_px {
            self.view_px = view_px;
            self.dirty = true;
        }
        let side = view_px as f32;
        let (rect, response) =
            ui.allocate_exact_size(egui::vec2(side, side), egui::Sense::click_and_drag());
        response
            .widget_info(|| egui::WidgetInfo::labeled(egui::WidgetType::Other, true, "3-D view"));
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, egui::Color32::from_gray(12));
        if let Some(id) = self.texture_id() {
            painter.image(
                id,
                rect,
                egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                egui::Color32::WHITE,
            );
        } else if self.subject.is_some() {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "rendering…",
                egui::FontId::proportional(14.0),
                egui::Color32::GRAY,
            );
        }
        let s = &mut self.settings;
        if response.dragged() {
            let d = response.drag_delta();
            s.yaw_deg = (s.yaw_deg - d.x * 0.5 + 540.0).rem_euclid(360.0) - 180.0;
            s.pitch_deg = (s.pitch_deg + d.y * 0.5).clamp(-85.0, 85.0);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                s.distance = (s.distance * (1.0 - scroll * 0.002)).clamp(2.0, 12.0);
            }
        }
        if response.clicked()
            && let Some(pos) = response.interact_pointer_pos()
        {
            let (x, y) = (pos.x - rect.min.x, pos.y - rect.min.y);
            self.pick = if s.shape == Shape::Sphere {
                s.pick(x, y, view_px)
            } else {
                None
            };
        }
    }

    /// Whether *Save view* can save now: a view is shown and no pass is in flight.
    pub fn save_ready(&self) -> bool {
        self.refining.is_some()
    }

    /// *Save view*: the view as shown (its running mean at its exposure) as a PNG. The
    /// mean is taken between passes (read back from the device, where it is kept
    /// there); the encoding and the write run on a worker.
    fn save_view_ui(&mut self, ui: &mut egui::Ui, worker: &Worker) {
        if self.save_path.is_empty() {
            let name = self.subject.as_ref().map_or("view", |s| s.name.as_str());
            let stem = super::export::file_stem(name);
            let dir = std::env::current_dir().unwrap_or_else(|_| std::path::PathBuf::from("."));
            self.save_path = dir.join(format!("{stem}.png")).display().to_string();
        }
        // Wrapped: on a narrow panel the button goes below the path, never off it.
        ui.horizontal_wrapped(|ui| {
            let l = ui.label("Save view as PNG");
            let width = (ui.available_width() - 90.0).clamp(120.0, 260.0);
            ui.add(egui::TextEdit::singleline(&mut self.save_path).desired_width(width))
                .labelled_by(l.id);
            let ready = self.refining.is_some() && !self.save_path.trim().is_empty();
            let button = ui
                .add_enabled(ready, egui::Button::new("Save view"))
                .on_disabled_hover_text("Between passes, once the view has one");
            if button.clicked()
                && let Some(refining) = &self.refining
            {
                let gpu = self.gpu.as_ref().map(|g| &*g.renderer);
                match refining.linear_mean(gpu) {
                    Some(mean) => {
                        let (exposure, spp) = (refining.exposure_ev(), refining.samples);
                        let path = std::path::PathBuf::from(self.save_path.trim());
                        worker.spawn_local(move || {
                            let png = mean.to_srgb8(exposure);
                            Msg::ViewSaved(
                                png.save(&path)
                                    .map(|()| {
                                        format!(
                                            "Saved the view ({}×{} px, {spp} spp) to {}",
                                            png.width(),
                                            png.height(),
                                            path.display()
                                        )
                                    })
                                    .map_err(|e| format!("writing {}: {e}", path.display())),
                            )
                        });
                    }
                    None => self.save_status = Some(Err("the view has no pass to save yet".into())),
                }
            }
        });
        match &self.save_status {
            Some(Ok(said)) => {
                ui.label(said.as_str());
            }
            Some(Err(e)) => error_label(ui, e.as_str()),
            None => {}
        }
    }

    fn side_ui(&mut self, ui: &mut egui::Ui, worker: &Worker) {
        ui.heading("Light");
        ui.label("Drag the sun on the disk (it faces the camera; hollow: behind the object).");
        self.gizmo_ui(ui);
        ui.separator();
        if let Some(editor) = &mut self.analytic
            && let Some(material) = editor.ui(ui, worker)
        {
            // The edited model, shown at once (from the first, fast pass).
            if let Some(s) = &mut self.subject {
                s.material = material;
                self.dirty = true;
            }
        }
        if self.analytic.is_some() {
            ui.separator();
        }
        self.save_view_ui(ui, worker);
        let material = self.subject.as_ref().is_some_and(|s| !s.highlight);
        // Wrapped: a row wider than the panel would push the panel over the view.
        ui.horizontal_wrapped(|ui| {
            if ui
                .add_enabled(material, egui::Button::new("Compare with measurement"))
                .clicked()
            {
                self.request_compare(worker);
            }
            // An analytic model has no σ(r, s) to plot: offered for ISF materials only,
            // rather than answered by a 400 at the bottom of the window.
            let isf = material && self.analytic.is_none();
            let no_isf = "An analytic model has no σ(r, s) to plot: its parameters are above";
            if ui
                .add_enabled(isf, egui::Button::new("ISF heat map"))
                .on_disabled_hover_text(no_isf)
                .clicked()
            {
                self.request_plot(worker, "isf");
            }
            if ui
                .add_enabled(isf, egui::Button::new("Boundary curves"))
                .on_disabled_hover_text(no_isf)
                .clicked()
            {
                self.request_plot(worker, "curves");
            }
        });
        if let Some((t, note)) = &self.compare {
            ui.label("measured | fit | difference")
                .on_hover_text(note.as_str());
            ui.small(note.as_str());
            // Three square panels over the difference's colour bar: keep the aspect.
            let size = t.size_vec2();
            let w = ui.available_width().min(576.0);
            ui.add(egui::Image::new(t).fit_to_exact_size(egui::vec2(w, w * size.y / size.x)));
        }
        if let Some((kind, t)) = &self.plot {
            ui.label(if kind == "isf" {
                "σ(r, s), log scale"
            } else {
                "boundary curves σ(r, 0) and σ(0, s)"
            });
            let size = t.size_vec2();
            let w = ui.available_width().min(size.x);
            ui.add(egui::Image::new(t).fit_to_exact_size(egui::vec2(w, w * size.y / size.x)));
        }
    }

    /// The light gizmo: the hemisphere facing the camera, seen from the camera.
    /// A direction l shows at (l·right, l·up); a drag to (u, v) with u² + v² ≤ 1 sets
    /// l = u·right + v·up + √(1 − u² − v²)·back.
    fn gizmo_ui(&mut self, ui: &mut egui::Ui) {
        let side = 140.0;
        let (rect, response) = ui.allocate_exact_size(egui::vec2(side, side), egui::Sense::drag());
        response.widget_info(|| {
            egui::WidgetInfo::labeled(egui::WidgetType::Other, true, "Light direction")
        });
        let painter = ui.painter_at(rect);
        let radius = side * 0.45;
        let center = rect.center();
        painter.circle_filled(center, radius, egui::Color32::from_gray(30));
        painter.circle_stroke(center, radius, egui::Stroke::new(1.0, egui::Color32::GRAY));
        let frame = self.settings.frame();
        let back = [-frame.forward[0], -frame.forward[1], -frame.forward[2]];
        if let Some(pos) = response.interact_pointer_pos()
            && response.dragged()
        {
            let mut u = (pos.x - center.x) / radius;
            let mut v = (center.y - pos.y) / radius;
            let len = (u * u + v * v).sqrt();
            if len > 0.999 {
                (u, v) = (u / len * 0.999, v / len * 0.999);
            }
            let w = (1.0 - u * u - v * v).max(0.0).sqrt();
            self.settings.dir_to_light_world = normalize([
                u * frame.right[0] + v * frame.up[0] + w * back[0],
                u * frame.right[1] + v * frame.up[1] + w * back[1],
                u * frame.right[2] + v * frame.up[2] + w * back[2],
            ]);
        }
        let l = self.settings.dir_to_light_world;
        let dot_pos = egui::pos2(
            center.x + dot(l, frame.right) * radius,
            center.y - dot(l, frame.up) * radius,
        );
        let sun = egui::Color32::from_rgb(255, 210, 90);
        if dot(l, back) >= 0.0 {
            painter.circle_filled(dot_pos, 6.0, sun);
        } else {
            painter.circle_stroke(dot_pos, 6.0, egui::Stroke::new(2.0, sun));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The passes of a view, drawn on one prepared scene and added up, are the one-pass
    /// render of their total (to rounding, with an even split of the two strategies, and
    /// within a few per cent with the sky's own split, whose MIS weights differ per pass).
    #[test]
    fn a_views_passes_add_up_to_the_one_pass_render_of_their_total() {
        let settings = ViewSettings {
            lighting: Lighting::Sky,
            ..ViewSettings::default()
        };
        let material = Arc::new(render::RenderMaterial::Analytic(vec![
            render::fixtures::ggx_reference(),
        ]));
        let side = 32;
        let refined = |fraction: Option<f32>| {
            let mut refining =
                Refining::start(Err((settings.scene(side, 128), Arc::clone(&material))))
                    .expect("prepare");
            if let (Some(f), Some(env)) = (fraction, refining.prepared.env.as_mut()) {
                env.bsdf_fraction = f;
            }
            for total in [8, 32, 128] {
                let pass = refining.next_pass(total);
                let image = render::post::LinearImage {
                    width: side,
                    height: side,
                    pixels: render::cpu::render(&pass),
                };
                refining.add(&image, total);
            }
            assert_eq!(refining.samples, 128);
            let mean = refining.host_mean();
            // The one-pass render, prepared on its own.
            let one_pass = render::prepare(
                &settings.scene(side, 128),
                &render::SingleMaterial(Arc::clone(&material)),
                render::FileAccess::Allowed,
            )
            .expect("prepare");
            let mut one_pass = one_pass;
            if let (Some(f), Some(env)) = (fraction, one_pass.env.as_mut()) {
                env.bsdf_fraction = f;
                let bsdf = env.bsdf_share_of(128);
                env.set_samples_per_pixel(128 - bsdf, bsdf);
            }
            let whole = render::cpu::render(&one_pass);
            (mean.expect("passes").pixels, whole)
        };
        for (fraction, tolerance) in [(Some(0.5f32), 1e-4f32), (None, 0.05)] {
            let (mean, whole) = refined(fraction);
            let (mut diff, mut sum) = (0.0f32, 0.0f32);
            for (a, b) in mean.iter().zip(&whole) {
                for c in 0..3 {
                    diff += (a[c] - b[c]).abs();
                    sum += b[c].abs();
                }
            }
            assert!(sum > 0.0, "the sphere is lit");
            assert!(diff <= tolerance * sum, "{fraction:?}: {diff} of {sum}");
        }
    }
}
