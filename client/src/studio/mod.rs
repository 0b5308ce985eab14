//! Specula Studio, the egui desktop client. It has five tabs:
//! - the **library** browser (materials and highlights with preview thumbnails, search,
//!   tag and form filters, a detail panel with errors, fit report, versions and
//!   provenance);
//! - the **3-D viewer** ([`viewer`]): orbit camera, light gizmo, lighting choice,
//!   measured | fit | difference, the ISF plots, and picking;
//! - the **curve editor** ([`curves`]): the boundary curves as rational quadratic
//!   Béziers, saved as a new version or refitted to rational form;
//! - **fit** submission with the DCA's δ plotted live from the job's events, and cancel;
//! - the **highlight editor** (thesis Fig. 2.2): sketch a stroke on the sketching plane
//!   (fitted by least squares, to the whole curve or to the arc it spans), scale, paint
//!   with a brush, vector gradients, filters, image import, undo and redo, and the 3-D
//!   result re-rendered after each edit.
//!
//! It talks to the server only through the typed [`crate::Client`], and **nothing blocks
//! the UI thread**: every request and every render runs on a worker thread and comes
//! back as a [`Msg`]. [`Studio::show`] is the whole UI, so tests drive it with
//! `egui_kittest` exactly as `eframe` runs it. Settings persist in a JSON file
//! ([`Settings`]) when the app runs as a window.

mod analytic;
pub mod axes;
mod browser;
pub mod curves;
pub mod export;
mod fit;
mod highlight;
mod library;
mod settings;
pub mod viewer;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use brdf::highlight::Key;
use eframe::egui;
use proto::{HighlightEdit, JobEvent, JobState};

use crate::{Client, ClientError};
use curves::CurveEditor;
use viewer::{Subject, Viewer};

/// A reply from a worker thread.
#[derive(Debug)]
pub enum Msg {
    Library(Result<(Vec<proto::MaterialSummary>, Vec<proto::HighlightSummary>), String>),
    Thumb(String, Result<Vec<u8>, String>),
    Detail(Result<Detail, String>),
    FitEvent(JobEvent),
    FitStarted(Result<String, String>),
    FitEnded(Result<String, String>),
    Rendered(u64, Result<(egui::ColorImage, f64), String>),
    Saved(Result<String, String>),
    /// A pass of the viewer's render: its image so far.
    Viewed(Result<viewer::ViewPass<egui::ColorImage>, String>),
    /// A pass of the viewer's render on the window's device: the registered texture.
    ViewedOnDevice(Result<viewer::ViewPass<egui::TextureId>, String>),
    /// measured | fit | difference, PNG.
    /// Measured | fit | difference (PNG) and where it was seen from.
    Compared(Result<(Vec<u8>, String), String>),
    /// An ISF plot (`isf` or `curves`), PNG.
    Plotted(&'static str, Result<Vec<u8>, String>),
    CurvesRendered(Result<(egui::ColorImage, f64), String>),
    CurvesSaved(Result<Box<proto::Material>, String>),
    /// An image read for the highlight editor, as its import edit.
    Imported(Result<HighlightEdit, String>),
    /// A folder listed for a file browser.
    Listed(Browse, PathBuf, Result<Vec<(String, bool)>, String>),
    /// A library material or highlight opened for viewing (`highlight`), with the
    /// material to render.
    Opened(Result<OpenedSubject, String>),
    /// The detail panel's item after a rename, retag or revert: its new version.
    Changed(Result<Detail, String>),
    /// Edited analytic parameters, saved.
    AnalyticSaved(Result<Box<proto::Material>, String>),
    /// The detail panel's export, written (what to say) or not.
    Exported(Result<String, String>),
    /// The viewer's *Save view*, written or not.
    ViewSaved(Result<String, String>),
}

/// What "View in 3-D" and "Edit curves" fetched.
#[derive(Debug)]
pub struct OpenedSubject {
    pub name: String,
    pub id: String,
    /// The version opened, and the latest when it was fetched.
    pub version: u32,
    pub latest_version: u32,
    pub highlight: bool,
    pub material: Arc<render::RenderMaterial>,
    /// For "Edit curves": the material record.
    pub record: Option<Box<proto::Material>>,
    /// An analytic material's document, for its parameter sliders.
    pub analytic: Option<Box<proto::AnalyticMaterial>>,
}

/// How the UI thread hands work to worker threads: each job runs on its own thread and
/// sends its [`Msg`] back, then wakes the UI.
#[derive(Clone)]
pub struct Worker {
    client: Client,
    tx: Sender<Msg>,
    ctx: Option<egui::Context>,
}

impl Worker {
    /// A job that talks to the server.
    pub fn spawn(&self, job: impl FnOnce(&Client) -> Msg + Send + 'static) {
        let client = self.client.clone();
        self.spawn_local(move || job(&client));
    }

    /// A job that does not (a render, a refit).
    pub fn spawn_local(&self, job: impl FnOnce() -> Msg + Send + 'static) {
        let (tx, ctx) = (self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let _ = tx.send(job());
            if let Some(ctx) = ctx {
                ctx.request_repaint();
            }
        });
    }
}

impl std::fmt::Debug for Worker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Worker")
            .field("server", &self.client.base_url())
            .finish_non_exhaustive()
    }
}

/// A client error as the Studio shows it: what went wrong and what to do.
pub fn describe(e: &ClientError) -> String {
    match e {
        ClientError::Unreachable { url, message } => format!(
            "The server at {url} is unreachable ({message}). Start it with `specula serve`, or open the Studio with --server URL."
        ),
        ClientError::Api(p) if p.is_auth() => format!(
            "The server refused the token ({}): {}. Set SPECULA_TOKEN or run `specula login`.",
            p.code, p.detail
        ),
        other => other.to_string(),
    }
}

/// The colour every error line of the Studio is written in.
const ERROR_COLOUR: egui::Color32 = egui::Color32::from_rgb(220, 80, 60);

/// An error line.
fn error_label(ui: &mut egui::Ui, text: impl Into<egui::RichText>) {
    ui.colored_label(ERROR_COLOUR, text);
}

/// The "Version note" field beside every editor's save.
fn note_field(ui: &mut egui::Ui, note: &mut String, width: f32) {
    let l = ui.label("Version note");
    ui.add(
        egui::TextEdit::singleline(note)
            .hint_text("what this edit is for")
            .desired_width(width),
    )
    .labelled_by(l.id);
}

/// The note a save stores: the one typed, or `default` when none was.
fn note_or(note: &str, default: impl FnOnce() -> String) -> String {
    match note.trim() {
        "" => default(),
        note => note.to_string(),
    }
}

/// Decodes a PNG into a texture.
pub fn load_png(
    ctx: &egui::Context,
    name: &str,
    png: &[u8],
) -> Result<egui::TextureHandle, String> {
    let img = image::load_from_memory(png).map_err(|e| format!("not an image: {e}"))?;
    let rgba = img.to_rgba8();
    let size = [rgba.width() as usize, rgba.height() as usize];
    Ok(ctx.load_texture(
        name,
        egui::ColorImage::from_rgba_unmultiplied(size, rgba.as_raw()),
        egui::TextureOptions::LINEAR,
    ))
}

pub use analytic::AnalyticEditor;
pub use browser::{Browse, Browsed, FileBrowser};
pub use fit::{FitPhase, FitRun};
pub use highlight::{Editor, Tool, plane_picture};
pub use library::{Detail, DetailFields, GridItem, ItemChange, ItemKind, ItemRef, OpenAs};
pub use settings::{FormFilter, GridSort, Settings};

/// The tabs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Library,
    Viewer,
    Curves,
    Fit,
    Highlight,
}

/// The application state.
pub struct Studio {
    pub client: Client,
    tx: Sender<Msg>,
    rx: Receiver<Msg>,
    pub tab: Tab,
    /// The last error to show (server unreachable, token refused, …).
    pub error: Option<String>,
    pub loading: bool,
    pub materials: Vec<proto::MaterialSummary>,
    pub highlights: Vec<proto::HighlightSummary>,
    pub search: String,
    pub tag: String,
    pub detail: Option<Detail>,
    /// The id of the item selected in the grid.
    pub selected: Option<String>,
    pub detail_fields: DetailFields,
    thumbs: HashMap<String, Option<egui::TextureHandle>>,
    pub fit_path: String,
    pub fit_coeffs: u32,
    pub fit_model: String,
    /// The new material's name and tags (comma-separated); empty: the file's name.
    pub fit_name: String,
    pub fit_tags: String,
    /// The ISF form (curves or surface) and, for analytic fits, the lobe count.
    pub fit_form: proto::Form,
    pub fit_lobes: u32,
    /// The fit tab's file browser.
    pub browser: Option<FileBrowser>,
    pub fit: FitRun,
    pub editor: Editor,
    pub saved: Option<String>,
    ctx: Option<egui::Context>,
    last_refresh: Instant,
    /// The library's form filter.
    pub form: FormFilter,
    /// The library grid's order.
    pub sort: GridSort,
    pub viewer: Viewer,
    pub curves: Option<CurveEditor>,
    /// Why "Edit curves" could not open a material.
    pub curves_error: Option<String>,
    /// The detail panel's Export… menu.
    pub export: export::ExportPanel,
    pub tool: Tool,
    pub brush_rgb: [f32; 3],
    pub brush_radius: f64,
    /// The layer the brush paints: colour, or brightness (intensity).
    pub brush_layer: proto::LayerName,
    /// Whether a new outline resets the key's painting (else it is re-mapped inside).
    pub outline_resets_painting: bool,
    pub gradient_inner: [f32; 3],
    pub gradient_outer: [f32; 3],
    pub gradient_linear: bool,
    pub gradient_angle_deg: f64,
    pub filter_size: f64,
    pub import_path: String,
    /// The sketching plane's colour × intensity, and the edit count it shows.
    plane_texture: Option<(u64, Key, egui::TextureHandle)>,
    /// Bumped at every change of the edited highlight.
    revision: u64,
    /// A material or highlight (name or id) to open in the viewer once the library loads.
    pub pending_open: Option<String>,
    created: Instant,
    /// Where settings persist (`None`: they do not, as in tests).
    pub settings_path: Option<PathBuf>,
    saved_settings: Settings,
    settings_checked: Instant,
}

/// How often the library reloads on its own (new fits, other users' edits).
const RELOAD_EVERY: Duration = Duration::from_secs(3);

fn renderer() -> Arc<render::Renderer> {
    static R: OnceLock<Arc<render::Renderer>> = OnceLock::new();
    R.get_or_init(|| Arc::new(render::Renderer::new())).clone()
}

impl Studio {
    /// A studio on the server at `client`'s URL; it loads the library at once.
    pub fn new(client: Client) -> Studio {
        let (tx, rx) = channel();
        let base = brdf::highlight_asset::preset("circle", 40).unwrap_or_else(|_| {
            // The preset is a constant; this arm is never taken.
            brdf::highlight_asset::preset("petals", 40).expect("a preset")
        });
        let mut studio = Studio {
            client,
            tx,
            rx,
            tab: Tab::Library,
            error: None,
            loading: false,
            materials: Vec::new(),
            highlights: Vec::new(),
            search: String::new(),
            tag: String::new(),
            detail: None,
            selected: None,
            detail_fields: DetailFields::default(),
            thumbs: HashMap::new(),
            fit_path: String::new(),
            fit_coeffs: 8,
            fit_model: "isf".into(),
            fit_name: String::new(),
            fit_tags: String::new(),
            fit_form: proto::Form::Curves,
            fit_lobes: 1,
            browser: None,
            fit: FitRun::default(),
            editor: Editor::new(base, None),
            saved: None,
            ctx: None,
            last_refresh: Instant::now(),
            form: FormFilter::Any,
            sort: GridSort::Newest,
            viewer: Viewer::default(),
            curves: None,
            curves_error: None,
            export: export::ExportPanel::default(),
            tool: Tool::Sketch,
            brush_rgb: [1.0, 0.85, 0.3],
            brush_radius: 0.15,
            brush_layer: proto::LayerName::Colour,
            outline_resets_painting: false,
            gradient_inner: [1.0, 1.0, 1.0],
            gradient_outer: [1.0, 0.5, 0.1],
            gradient_linear: false,
            gradient_angle_deg: 0.0,
            filter_size: 2.0,
            import_path: String::new(),
            plane_texture: None,
            revision: 0,
            pending_open: None,
            created: Instant::now(),
            settings_path: None,
            saved_settings: Settings::default(),
            settings_checked: Instant::now(),
        };
        studio.refresh();
        studio
    }

    /// A studio whose settings persist in `path` (loaded now, saved as they change).
    pub fn with_settings(client: Client, path: PathBuf) -> Studio {
        let mut studio = Studio::new(client);
        let settings = Settings::load(&path);
        studio.apply_settings(&settings);
        studio.saved_settings = settings;
        studio.settings_path = Some(path);
        studio
    }

    /// Renders the 3-D viewer on the window's wgpu device and draws it through
    /// `egui_wgpu` (see [`viewer::GpuView`]); when the device cannot run the renderer,
    /// the viewer keeps rendering on its own and says why.
    pub fn attach_gpu(&mut self, state: &eframe::egui_wgpu::RenderState) {
        match viewer::GpuView::new(state) {
            Ok(g) => {
                self.viewer.gpu = Some(g);
                self.viewer.gpu_fallback = None;
            }
            Err(e) => self.viewer.gpu_fallback = Some(e),
        }
    }

    /// The handle worker jobs report through.
    pub fn worker(&self) -> Worker {
        Worker {
            client: self.client.clone(),
            tx: self.tx.clone(),
            ctx: self.ctx.clone(),
        }
    }

    fn spawn(&self, job: impl FnOnce(&Client) -> Msg + Send + 'static) {
        self.worker().spawn(job);
    }

    /// Applies every message the workers sent since the last frame.
    fn drain(&mut self, ctx: &egui::Context) {
        while let Ok(msg) = self.rx.try_recv() {
            match msg {
                Msg::Library(Ok((m, h))) => self.library_loaded(m, h),
                Msg::Library(Err(e)) | Msg::Detail(Err(e)) => {
                    self.loading = false;
                    self.error = Some(e);
                }
                Msg::Thumb(id, Ok(png)) => {
                    let tex = load_png(ctx, &format!("thumb-{id}"), &png).ok();
                    self.thumbs.insert(id, tex);
                }
                Msg::Thumb(id, Err(_)) => {
                    self.thumbs.insert(id, None);
                }
                Msg::Detail(Ok(d)) => self.detail = Some(d),
                Msg::Changed(Ok(d)) => {
                    self.detail = Some(d);
                    self.error = None;
                    self.refresh();
                }
                Msg::Changed(Err(e)) => self.error = Some(e),
                Msg::Exported(r) => self.export.done(r),
                Msg::ViewSaved(r) => self.viewer.save_status = Some(r),
                Msg::AnalyticSaved(r) => {
                    let saved = self.viewer.analytic.as_mut().and_then(|a| a.saved(r));
                    if let (Some(v), Some(s)) = (saved, &mut self.viewer.subject) {
                        s.version = v;
                        s.latest_version = v;
                        self.refresh();
                    }
                }
                msg @ (Msg::FitStarted(_) | Msg::FitEvent(_) | Msg::FitEnded(_)) => {
                    self.fit_message(msg)
                }
                Msg::Rendered(generation, Ok((img, ms))) => {
                    if generation == self.editor.generation {
                        self.editor.preview = Some(ctx.load_texture(
                            "highlight-result",
                            img,
                            egui::TextureOptions::LINEAR,
                        ));
                        self.editor.render_ms = Some(ms);
                    }
                }
                Msg::Rendered(_, Err(e)) => self.editor.error = Some(e),
                Msg::Saved(r) => match r {
                    Ok(id) => {
                        self.saved = Some(id.clone());
                        self.editor.rebase(id);
                        self.refresh();
                    }
                    Err(e) => self.error = Some(e),
                },
                Msg::Viewed(r) => self.viewer.rendered(ctx, r),
                Msg::ViewedOnDevice(r) => self.viewer.rendered_on_device(r),
                Msg::Compared(r) => self.viewer.compared(ctx, r),
                Msg::Plotted(kind, r) => self.viewer.plotted(ctx, kind, r),
                Msg::CurvesRendered(r) => {
                    if let Some(c) = &mut self.curves {
                        c.rendered(ctx, r);
                    }
                }
                Msg::CurvesSaved(r) => {
                    let saved = self.curves.as_mut().and_then(|c| c.saved(r));
                    if let Some(id) = saved {
                        self.select(ItemRef::material(&id, None));
                        self.refresh();
                    }
                }
                Msg::Opened(Ok(o)) => self.opened(o),
                Msg::Opened(Err(e)) => self.error = Some(e),
                Msg::Imported(Ok(edit)) => self.edit(edit),
                Msg::Imported(Err(e)) => self.editor.error = Some(e),
                Msg::Listed(purpose, dir, Ok(entries)) => {
                    let listed = Some(FileBrowser { dir, entries });
                    match purpose {
                        Browse::Measurement => self.browser = listed,
                        Browse::Environment => self.viewer.env_browser = listed,
                    }
                }
                Msg::Listed(_, _, Err(e)) => self.error = Some(e),
            }
        }
    }

    /// A fresh library listing; opens the item `--open` named once it is listed.
    fn library_loaded(&mut self, m: Vec<proto::MaterialSummary>, h: Vec<proto::HighlightSummary>) {
        self.materials = m;
        self.highlights = h;
        self.loading = false;
        self.error = None;
        if let Some(want) = self.pending_open.take() {
            let found = self
                .materials
                .iter()
                .find(|m| m.name == want || m.id == want)
                .map(|m| (m.id.to_string(), false))
                .or_else(|| {
                    self.highlights
                        .iter()
                        .find(|h| h.name == want || h.id == want)
                        .map(|h| (h.id.to_string(), true))
                });
            match found {
                Some((id, highlight)) => {
                    let item = if highlight {
                        ItemRef::highlight(&id, None)
                    } else {
                        ItemRef::material(&id, None)
                    };
                    self.open(item, OpenAs::Viewer)
                }
                // A server still seeding its library gets a minute.
                None if self.created.elapsed() < Duration::from_secs(60) => {
                    self.pending_open = Some(want);
                }
                None => {
                    self.error = Some(format!(
                        "no material or highlight named {want:?} in the library"
                    ))
                }
            }
        }
    }

    /// The fit tab's job: submitted, its progress events, its end.
    fn fit_message(&mut self, msg: Msg) {
        match msg {
            Msg::FitStarted(Ok(job)) => {
                self.fit.job = Some(job);
                self.fit.phase = FitPhase::Job(JobState::Queued);
            }
            Msg::FitStarted(Err(e)) => {
                self.fit.phase = FitPhase::NotSubmitted;
                self.error = Some(e);
            }
            Msg::FitEvent(JobEvent::Iteration { record, .. }) => {
                let n = self.fit.deltas.len() as f64;
                self.fit.deltas.push([n, record.delta.max(1e-12).log10()]);
            }
            Msg::FitEvent(JobEvent::AnalyticStart { cost, .. }) => {
                let n = self.fit.deltas.len() as f64;
                self.fit.deltas.push([n, cost.max(1e-300).log10()]);
            }
            Msg::FitEvent(JobEvent::State {
                state, material, ..
            }) => {
                self.fit.phase = FitPhase::Job(state);
                if state == JobState::Succeeded
                    && let Some(id) = material
                {
                    // The result opens in the viewer and is selected in the library.
                    self.open(ItemRef::material(&id, None), OpenAs::Viewer);
                    self.select(ItemRef::material(&id, None));
                    self.fit.material = Some(id.into());
                }
            }
            Msg::FitEnded(r) => {
                if let Err(e) = r {
                    self.error = Some(e);
                }
                self.refresh();
            }
            _ => {}
        }
    }

    /// A library item fetched for a view: the curve editor, or the 3-D viewer (with
    /// the analytic parameter editor for an analytic material).
    fn opened(&mut self, o: OpenedSubject) {
        if let Some(record) = o.record {
            match CurveEditor::open(&record) {
                Ok(editor) => {
                    self.curves = Some(editor);
                    self.curves_error = None;
                }
                Err(e) => self.curves_error = Some(e),
            }
            self.tab = Tab::Curves;
        } else {
            self.viewer.analytic = o
                .analytic
                .map(|d| AnalyticEditor::new(o.id.clone(), o.latest_version, *d));
            self.viewer.show_subject(Subject {
                name: o.name,
                id: o.id,
                version: o.version,
                latest_version: o.latest_version,
                highlight: o.highlight,
                material: o.material,
            });
            self.tab = Tab::Viewer;
        }
    }

    /// The whole UI, once per frame.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        if self.ctx.is_none() {
            self.ctx = Some(ctx.clone());
            self.render_editor();
        }
        self.drain(&ctx);
        // Shortcuts: Ctrl+Z undo, Ctrl+Y redo, Ctrl+R reload.
        let (undo, redo, reload, dropped) = ctx.input(|i| {
            (
                i.modifiers.command && i.key_pressed(egui::Key::Z),
                i.modifiers.command && i.key_pressed(egui::Key::Y),
                i.modifiers.command && i.key_pressed(egui::Key::R),
                i.raw
                    .dropped_files
                    .first()
                    .map(|f| f.path().to_path_buf())
                    .filter(|p| !p.as_os_str().is_empty()),
            )
        });
        // Undo and redo act on the editor of the tab shown.
        match (self.tab, &mut self.curves) {
            (Tab::Curves, Some(c)) => {
                if undo {
                    c.undo();
                }
                if redo {
                    c.redo();
                }
            }
            _ => {
                if undo {
                    self.undo();
                }
                if redo {
                    self.redo();
                }
            }
        }
        if reload || (!self.loading && self.last_refresh.elapsed() > RELOAD_EVERY) {
            self.refresh();
        }
        ctx.request_repaint_after(RELOAD_EVERY);
        if let Some(path) = dropped {
            self.fit_path = path.display().to_string();
            self.tab = Tab::Fit;
        }
        egui::Panel::top("tabs").show(ui, |ui| {
            // Wrapped, so that a narrow window does not widen every panel below.
            ui.horizontal_wrapped(|ui| {
                ui.heading("Specula Studio");
                ui.selectable_value(&mut self.tab, Tab::Library, "Library");
                ui.selectable_value(&mut self.tab, Tab::Viewer, "3-D viewer");
                ui.selectable_value(&mut self.tab, Tab::Curves, "Curve editor");
                ui.selectable_value(&mut self.tab, Tab::Fit, "Fit");
                ui.selectable_value(&mut self.tab, Tab::Highlight, "Highlight editor");
                if ui.button("Reload").clicked() {
                    self.refresh();
                }
                ui.label(self.client.base_url().to_string());
                ui.weak("Ctrl+Z undo · Ctrl+Y redo · Ctrl+R reload");
            });
            if let Some(e) = &self.error {
                let retry = if self.materials.is_empty() && self.highlights.is_empty() {
                    format!(" (retrying every {} s)", RELOAD_EVERY.as_secs())
                } else {
                    String::new()
                };
                error_label(ui, format!("Error: {e}{retry}"));
            }
        });
        let worker = self.worker();
        match self.tab {
            Tab::Library => self.library_ui(ui),
            Tab::Viewer => self.viewer.ui(ui, &worker),
            Tab::Curves => match &mut self.curves {
                Some(c) => c.ui(ui, &worker),
                None => {
                    egui::CentralPanel::default().show(ui, |ui| {
                        ui.label("Select a curves material in the library, then Edit curves.");
                        if let Some(e) = &self.curves_error {
                            error_label(ui, e.clone());
                        }
                    });
                }
            },
            Tab::Fit => self.fit_ui(ui),
            Tab::Highlight => self.editor_ui(ui),
        }
        self.persist_settings(false);
    }
}

impl std::fmt::Debug for Studio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Studio")
            .field("server", &self.client.base_url())
            .field("tab", &self.tab)
            .field("materials", &self.materials.len())
            .field("highlights", &self.highlights.len())
            .field("fit", &self.fit)
            .field("editor", &self.editor)
            .field("viewer", &self.viewer)
            .field("curves", &self.curves)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

/// The window, and the smoke check `SPECULA_STUDIO_EXIT_AFTER_FRAMES=N` (close after N
/// frames, so CI can check that the app starts and renders under Xvfb).
struct Window {
    studio: Studio,
    frames: u64,
    exit_after: Option<u64>,
    /// Whether `--open` asked for a viewer at start.
    opening: bool,
    closing: bool,
    started: Instant,
}

impl eframe::App for Window {
    #[cfg(not(target_arch = "wasm32"))]
    fn on_exit(&mut self) {
        self.studio.persist_settings(true);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.studio.show(ui);
        self.frames += 1;
        if let Some(n) = self.exit_after {
            // With --open, also wait (up to a minute) for the viewer's first frame.
            let viewer = &self.studio.viewer;
            let waiting = self.studio.pending_open.is_some()
                || (viewer.subject.is_some() && viewer.renders == 0)
                || (self.opening && viewer.subject.is_none() && self.studio.error.is_none());
            if !self.closing
                && self.frames >= n
                && (!waiting || self.started.elapsed() > Duration::from_secs(60))
            {
                self.closing = true;
                eprintln!(
                    "specula studio: rendered {} frames; viewer: {} renders ({}){}{}, closing",
                    self.frames,
                    viewer.renders,
                    if viewer.renderer.is_empty() {
                        "none"
                    } else {
                        &viewer.renderer
                    },
                    viewer
                        .gpu_fallback
                        .as_ref()
                        .map(|e| format!("; egui_wgpu path unavailable: {e}"))
                        .unwrap_or_default(),
                    self.studio
                        .error
                        .as_ref()
                        .map(|e| format!("; error: {e}"))
                        .unwrap_or_default(),
                );
                self.studio.persist_settings(true);
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            } else {
                ui.ctx().request_repaint();
            }
        }
    }
}

/// Opens the Studio window on `client`'s server; `open` (a name or id) opens that
/// material or highlight in the 3-D viewer once the library has loaded.
pub fn run(client: Client, open: Option<String>) -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("Specula Studio")
            .with_inner_size([1100.0, 720.0]),
        ..Default::default()
    };
    eframe::run_native(
        "Specula Studio",
        options,
        Box::new(|cc| {
            let mut studio = match Settings::default_path() {
                Some(path) => Studio::with_settings(client, path),
                None => Studio::new(client),
            };
            if let Some(state) = &cc.wgpu_render_state {
                studio.attach_gpu(state);
            }
            let opening = open.is_some();
            studio.pending_open = open;
            Ok(Box::new(Window {
                studio,
                opening,
                closing: false,
                started: Instant::now(),
                frames: 0,
                exit_after: std::env::var("SPECULA_STUDIO_EXIT_AFTER_FRAMES")
                    .ok()
                    .and_then(|v| v.parse().ok()),
            }))
        }),
    )
    .map_err(|e| e.to_string())
}
