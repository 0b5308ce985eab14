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

pub mod curves;
pub mod viewer;

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use brdf::highlight::{Highlight, Key};
use eframe::egui;
use proto::{GradientKind, GradientStop, HighlightEdit, JobEvent, JobState};

use crate::{Client, ClientError};
use curves::CurveEditor;
use viewer::{Subject, ViewSettings, Viewer};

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
    /// The viewer's render: image, milliseconds, renderer.
    Viewed(Result<(egui::ColorImage, f64, String), String>),
    /// The viewer's render on the window's device: the registered texture.
    ViewedOnDevice(Result<(egui::TextureId, f64, String), String>),
    /// measured | fit | difference, PNG.
    Compared(Result<Vec<u8>, String>),
    /// An ISF plot (`isf` or `curves`), PNG.
    Plotted(&'static str, Result<Vec<u8>, String>),
    CurvesRendered(Result<(egui::ColorImage, f64), String>),
    CurvesSaved(Result<Box<proto::Material>, String>),
    /// An image read for the highlight editor, as its import edit.
    Imported(Result<HighlightEdit, String>),
    /// A folder listed for the file browser.
    Listed(PathBuf, Result<Vec<(String, bool)>, String>),
    /// A library material or highlight opened for viewing (`highlight`), with the
    /// material to render.
    Opened(Result<OpenedSubject, String>),
}

/// What "View in 3-D" and "Edit curves" fetched.
#[derive(Debug)]
pub struct OpenedSubject {
    pub name: String,
    pub id: String,
    pub highlight: bool,
    pub material: Arc<render::RenderMaterial>,
    /// For "Edit curves": the material record.
    pub record: Option<Box<proto::Material>>,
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
        ClientError::Api(p) if p.code.starts_with("auth.") => format!(
            "The server refused the token ({}): {}. Set SPECULA_TOKEN or run `specula login`.",
            p.code, p.detail
        ),
        other => other.to_string(),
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

/// What the Studio remembers between sessions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Settings {
    pub search: String,
    pub tag: String,
    /// `""` (any), `curves`, `surface`, `bezier` or `analytic`.
    pub form: String,
    pub fit_model: String,
    pub fit_coeffs: u32,
    pub view: ViewSettings,
    pub brush_radius: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            search: String::new(),
            tag: String::new(),
            form: String::new(),
            fit_model: "isf".into(),
            fit_coeffs: 8,
            view: ViewSettings::default(),
            brush_radius: 0.15,
        }
    }
}

impl Settings {
    /// `$XDG_CONFIG_HOME/specula/studio.json`, else `~/.config/specula/studio.json`.
    pub fn default_path() -> Option<PathBuf> {
        let base = std::env::var_os("XDG_CONFIG_HOME")
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
        Some(base.join("specula").join("studio.json"))
    }

    /// The saved settings, or the defaults when there are none or they do not parse.
    pub fn load(path: &std::path::Path) -> Settings {
        std::fs::read(path)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    }

    /// Writes atomically (a temporary file renamed over the old one).
    pub fn save(&self, path: &std::path::Path) -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = path.with_extension("json.tmp");
        std::fs::write(
            &tmp,
            serde_json::to_vec_pretty(self).map_err(std::io::Error::other)?,
        )?;
        std::fs::rename(tmp, path)
    }
}

/// What the detail panel shows.
#[derive(Debug, Clone)]
pub enum Detail {
    Material(Box<proto::Material>),
    Highlight(Box<proto::HighlightRecord>),
}

/// The tabs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Library,
    Viewer,
    Curves,
    Fit,
    Highlight,
}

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

/// The live state of a submitted fit.
#[derive(Debug, Default)]
pub struct FitRun {
    pub job: Option<String>,
    /// (iteration count, δ) of every DCA iteration seen.
    pub deltas: Vec<[f64; 2]>,
    pub state: String,
    pub material: Option<String>,
}

/// The highlight being edited: its starting model, the edits applied to it (undo pops
/// them, redo pushes them back) and the model they give.
pub struct Editor {
    pub base: Highlight,
    pub edits: Vec<HighlightEdit>,
    pub undone: Vec<HighlightEdit>,
    pub model: Highlight,
    pub key: Key,
    /// The stroke being sketched, in plane coordinates.
    pub stroke: Vec<[f64; 2]>,
    pub preview: Option<egui::TextureHandle>,
    pub render_ms: Option<f64>,
    pub edit_ms: Option<f64>,
    generation: u64,
    pub error: Option<String>,
    /// The library highlight it came from, if any.
    pub library_id: Option<String>,
}

impl Editor {
    fn new(base: Highlight, library_id: Option<String>) -> Editor {
        Editor {
            model: base.clone(),
            base,
            edits: Vec::new(),
            undone: Vec::new(),
            key: Key::N,
            stroke: Vec::new(),
            preview: None,
            render_ms: None,
            edit_ms: None,
            generation: 0,
            error: None,
            library_id,
        }
    }

    /// Applies one edit (kept for undo), or reports why it cannot be.
    pub fn apply(&mut self, edit: HighlightEdit) -> bool {
        let start = Instant::now();
        match brdf::highlight_asset::apply(&mut self.model, &edit) {
            Ok(()) => {
                self.edits.push(edit);
                self.undone.clear();
                self.error = None;
                self.edit_ms = Some(start.elapsed().as_secs_f64() * 1e3);
                true
            }
            Err(e) => {
                self.error = Some(e.to_string());
                false
            }
        }
    }

    /// Replays every edit but the last from the base.
    pub fn undo(&mut self) -> bool {
        let Some(last) = self.edits.pop() else {
            return false;
        };
        self.undone.push(last);
        self.replay();
        true
    }

    pub fn redo(&mut self) -> bool {
        let Some(next) = self.undone.pop() else {
            return false;
        };
        self.edits.push(next);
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
    thumbs: HashMap<String, Option<egui::TextureHandle>>,
    pub fit_path: String,
    pub fit_coeffs: u32,
    pub fit_model: String,
    /// The ISF form (curves or surface) and, for analytic fits, the lobe count.
    pub fit_form: proto::Form,
    pub fit_lobes: u32,
    /// The built-in file browser: its folder and entries (name, is a folder).
    pub browser: Option<(PathBuf, Vec<(String, bool)>)>,
    pub fit: FitRun,
    pub editor: Editor,
    pub saved: Option<String>,
    ctx: Option<egui::Context>,
    last_refresh: Instant,
    /// `""` or a form name: the library's form filter.
    pub form: String,
    pub viewer: Viewer,
    pub curves: Option<CurveEditor>,
    /// Why "Edit curves" could not open a material.
    pub curves_error: Option<String>,
    pub tool: Tool,
    pub brush_rgb: [f32; 3],
    pub brush_radius: f64,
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

/// Side of the 3-D result, pixels.
const PREVIEW_PX: u32 = 160;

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
            thumbs: HashMap::new(),
            fit_path: String::new(),
            fit_coeffs: 8,
            fit_model: "isf".into(),
            fit_form: proto::Form::Curves,
            fit_lobes: 1,
            browser: None,
            fit: FitRun::default(),
            editor: Editor::new(base, None),
            saved: None,
            ctx: None,
            last_refresh: Instant::now(),
            form: String::new(),
            viewer: Viewer::default(),
            curves: None,
            curves_error: None,
            tool: Tool::Sketch,
            brush_rgb: [1.0, 0.85, 0.3],
            brush_radius: 0.15,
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

    /// The settings as they are now.
    pub fn settings(&self) -> Settings {
        Settings {
            search: self.search.clone(),
            tag: self.tag.clone(),
            form: self.form.clone(),
            fit_model: self.fit_model.clone(),
            fit_coeffs: self.fit_coeffs,
            view: self.viewer.settings.clone(),
            brush_radius: self.brush_radius,
        }
    }

    pub fn apply_settings(&mut self, s: &Settings) {
        self.search = s.search.clone();
        self.tag = s.tag.clone();
        self.form = s.form.clone();
        self.fit_model = s.fit_model.clone();
        self.fit_coeffs = s.fit_coeffs.clamp(3, 20);
        self.viewer.settings = s.view.clone();
        self.brush_radius = s.brush_radius.clamp(0.01, 1.0);
    }

    /// Saves the settings when they changed, at most once a second (`force`: at once,
    /// changed or not, as at exit).
    pub fn persist_settings(&mut self, force: bool) {
        let Some(path) = &self.settings_path else {
            return;
        };
        if !force && self.settings_checked.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.settings_checked = Instant::now();
        let now = self.settings();
        if force || now != self.saved_settings {
            if let Err(e) = now.save(path) {
                self.error = Some(format!("saving settings to {}: {e}", path.display()));
            }
            self.saved_settings = now;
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

    /// Reloads the library.
    pub fn refresh(&mut self) {
        self.loading = true;
        self.last_refresh = Instant::now();
        self.spawn(|c| {
            Msg::Library(
                c.materials(None, None)
                    .and_then(|m| Ok((m, c.highlights()?)))
                    .map_err(|e| describe(&e)),
            )
        });
    }

    /// Materials and highlights that match the search text and the tag.
    pub fn visible_items(&self) -> Vec<(String, String, bool)> {
        let q = self.search.to_lowercase();
        let tag = self.tag.trim();
        let keep = |name: &str, tags: &[String]| {
            (q.is_empty() || name.to_lowercase().contains(&q))
                && (tag.is_empty() || tags.iter().any(|t| t == tag))
        };
        let form = self.form.as_str();
        let form_ok = |f: proto::Form| form.is_empty() || form_name(f) == form;
        let mut out: Vec<(String, String, bool)> = self
            .materials
            .iter()
            .filter(|m| keep(&m.name, &m.tags) && form_ok(m.form))
            .map(|m| (m.id.clone(), m.name.clone(), false))
            .collect();
        out.extend(
            self.highlights
                .iter()
                .filter(|h| keep(&h.name, &h.tags) && (form.is_empty() || form == "highlight"))
                .map(|h| (h.id.clone(), h.name.clone(), true)),
        );
        out
    }

    fn drain(&mut self, ctx: &egui::Context) {
        while let Ok(msg) = self.rx.try_recv() {
            match msg {
                Msg::Library(Ok((m, h))) => {
                    self.materials = m;
                    self.highlights = h;
                    self.loading = false;
                    self.error = None;
                    if let Some(want) = self.pending_open.take() {
                        let found = self
                            .materials
                            .iter()
                            .find(|m| m.name == want || m.id == want)
                            .map(|m| (m.id.clone(), false))
                            .or_else(|| {
                                self.highlights
                                    .iter()
                                    .find(|h| h.name == want || h.id == want)
                                    .map(|h| (h.id.clone(), true))
                            });
                        match found {
                            Some((id, highlight)) => self.open(id, highlight, false),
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
                Msg::FitStarted(Ok(job)) => {
                    self.fit.job = Some(job);
                    self.fit.state = "queued".into();
                }
                Msg::FitStarted(Err(e)) => {
                    self.fit.state = "failed".into();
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
                    self.fit.state = state.as_str().into();
                    if state == JobState::Succeeded {
                        self.fit.material = material;
                    }
                }
                Msg::FitEnded(r) => {
                    if let Err(e) = r {
                        self.error = Some(e);
                    }
                    self.refresh();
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
                        self.editor.library_id = Some(id);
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
                        self.thumbs.remove(&id);
                        self.select(id, false);
                        self.refresh();
                    }
                }
                Msg::Opened(Ok(o)) => {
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
                        self.viewer.show_subject(Subject {
                            name: o.name,
                            id: o.id,
                            highlight: o.highlight,
                            material: o.material,
                        });
                        self.tab = Tab::Viewer;
                    }
                }
                Msg::Opened(Err(e)) => self.error = Some(e),
                Msg::Imported(Ok(edit)) => self.edit(edit),
                Msg::Imported(Err(e)) => self.editor.error = Some(e),
                Msg::Listed(dir, Ok(entries)) => self.browser = Some((dir, entries)),
                Msg::Listed(_, Err(e)) => self.error = Some(e),
            }
        }
    }

    /// Opens the material (or highlight) `id` in the 3-D viewer, or (`edit`) its curves
    /// in the curve editor; the record is fetched on a worker thread.
    pub fn open(&mut self, id: String, highlight: bool, edit: bool) {
        self.spawn(move |c| {
            let opened = if highlight {
                c.highlight(&id, None)
                    .map_err(|e| describe(&e))
                    .and_then(|h| {
                        Ok(OpenedSubject {
                            material: Arc::new(
                                render::RenderMaterial::from_highlight(&h.asset)
                                    .map_err(|e| e.to_string())?,
                            ),
                            name: h.name,
                            id: h.id,
                            highlight: true,
                            record: None,
                        })
                    })
            } else {
                c.material(&id, None)
                    .map_err(|e| describe(&e))
                    .and_then(|m| {
                        Ok(OpenedSubject {
                            material: Arc::new(
                                render::RenderMaterial::from_document(&m.document)
                                    .map_err(|e| e.to_string())?,
                            ),
                            name: m.name.clone(),
                            id: m.id.clone(),
                            highlight: false,
                            record: edit.then(|| Box::new(m)),
                        })
                    })
            };
            Msg::Opened(opened)
        });
    }

    /// Shows one version of a material in the detail panel.
    pub fn select_version(&mut self, id: String, version: u32) {
        self.spawn(move |c| {
            Msg::Detail(
                c.material(&id, Some(version))
                    .map(|m| Detail::Material(Box::new(m)))
                    .map_err(|e| describe(&e)),
            )
        });
    }

    fn thumb(&mut self, id: &str, highlight: bool) -> Option<egui::TextureHandle> {
        if let Some(t) = self.thumbs.get(id) {
            return t.clone();
        }
        self.thumbs.insert(id.to_string(), None);
        let id = id.to_string();
        self.spawn(move |c| {
            let png = if highlight {
                c.highlight_preview_png(&id, "sphere", "sun", 96, None)
            } else {
                c.preview_png(&id, "sphere", "sun", 96, None, false)
            };
            Msg::Thumb(id, png.map(|f| f.bytes).map_err(|e| e.to_string()))
        });
        None
    }

    fn select(&mut self, id: String, highlight: bool) {
        self.spawn(move |c| {
            Msg::Detail(if highlight {
                c.highlight(&id, None)
                    .map(|h| Detail::Highlight(Box::new(h)))
                    .map_err(|e| describe(&e))
            } else {
                c.material(&id, None)
                    .map(|m| Detail::Material(Box::new(m)))
                    .map_err(|e| describe(&e))
            })
        });
    }

    /// Submits a fit of the file at `fit_path` and follows its events.
    pub fn start_fit(&mut self) {
        self.fit = FitRun {
            state: "uploading".into(),
            ..Default::default()
        };
        let path = PathBuf::from(self.fit_path.trim());
        let (coeffs, model, form, lobes) = (
            self.fit_coeffs,
            self.fit_model.clone(),
            self.fit_form,
            self.fit_lobes,
        );
        let (client, tx, ctx) = (self.client.clone(), self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let repaint = || {
                if let Some(c) = &ctx {
                    c.request_repaint();
                }
            };
            let request = client.upload_file(&path).and_then(|info| {
                let req = if model == "isf" {
                    proto::FitRequest {
                        measurement: info.id,
                        coeffs: Some(coeffs),
                        form: Some(form),
                        ..Default::default()
                    }
                } else {
                    proto::FitRequest {
                        measurement: info.id,
                        kind: Some(proto::FitKind::Analytic),
                        model: Some(model.clone()),
                        lobes: Some(lobes),
                        ..Default::default()
                    }
                };
                client.fit(&req)
            });
            let job = match request {
                Ok(created) => created.id,
                Err(e) => {
                    let _ = tx.send(Msg::FitStarted(Err(describe(&e))));
                    repaint();
                    return;
                }
            };
            let _ = tx.send(Msg::FitStarted(Ok(job.clone())));
            repaint();
            let ended = client.follow(&job, |ev| {
                let _ = tx.send(Msg::FitEvent(ev.clone()));
                repaint();
                ControlFlow::Continue(())
            });
            let _ = tx.send(Msg::FitEnded(ended.map(|_| job).map_err(|e| describe(&e))));
            repaint();
        });
    }

    /// Lists `dir` for the file browser, on a worker thread.
    pub fn list_folder(&mut self, dir: PathBuf) {
        self.worker().spawn_local(move || {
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
            Msg::Listed(dir, listed)
        });
    }

    /// The file browser: click a folder to enter it, a file to pick it.
    fn browser_ui(&mut self, ui: &mut egui::Ui) {
        let Some((dir, entries)) = &self.browser else {
            return;
        };
        let (dir, entries) = (dir.clone(), entries.clone());
        let mut go = None;
        let mut close = false;
        egui::Frame::group(ui.style()).show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("Folder {}", dir.display()));
                if ui.small_button("Up").clicked() {
                    go = Some(dir.join(".."));
                }
                if ui.small_button("Close").clicked() {
                    close = true;
                }
            });
            egui::ScrollArea::vertical()
                .max_height(160.0)
                .show(ui, |ui| {
                    for (name, is_dir) in &entries {
                        let label = if *is_dir {
                            format!("{name}/")
                        } else {
                            name.clone()
                        };
                        if ui.selectable_label(false, label).clicked() {
                            if *is_dir {
                                go = Some(dir.join(name));
                            } else {
                                self.fit_path = dir.join(name).display().to_string();
                                close = true;
                            }
                        }
                    }
                });
        });
        if close {
            self.browser = None;
        } else if let Some(d) = go {
            self.list_folder(d);
        }
    }

    pub fn cancel_fit(&mut self) {
        if let Some(job) = self.fit.job.clone() {
            self.spawn(move |c| {
                Msg::FitEnded(c.cancel(&job).map(|j| j.id).map_err(|e| describe(&e)))
            });
        }
    }

    /// Re-renders the edited highlight on a worker thread.
    pub fn render_editor(&mut self) {
        self.revision += 1;
        self.editor.generation += 1;
        let generation = self.editor.generation;
        let model = Arc::new(self.editor.model.clone());
        let (tx, ctx) = (self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let start = Instant::now();
            let result = renderer()
                .strip(
                    &[Arc::new(render::RenderMaterial::Highlight(model))],
                    "sphere",
                    "sun",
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
            let _ = tx.send(Msg::Rendered(generation, result));
            if let Some(c) = ctx {
                c.request_repaint();
            }
        });
    }

    fn edit(&mut self, edit: HighlightEdit) {
        if self.editor.apply(edit) {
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
        self.edit(HighlightEdit::FitStroke {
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
        let library = self.editor.library_id.clone();
        self.spawn(move |c| {
            let result = match (library, asset) {
                (Some(id), _) => c
                    .patch_highlight(
                        &id,
                        &proto::HighlightPatch {
                            edits,
                            revert_to: None,
                            name: None,
                            tags: None,
                            shared: None,
                        },
                    )
                    .map(|r| r.id)
                    .map_err(|e| describe(&e)),
                (None, Ok(asset)) => c
                    .create_highlight(&proto::NewHighlight {
                        name: Some("studio highlight".into()),
                        tags: Some(vec!["studio".into()]),
                        preset: None,
                        points: None,
                        asset: Some(asset),
                    })
                    .map(|r| r.id)
                    .map_err(|e| describe(&e)),
                (None, Err(e)) => Err(e.to_string()),
            };
            Msg::Saved(result)
        });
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
            ui.horizontal(|ui| {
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
                ui.colored_label(egui::Color32::from_rgb(220, 80, 60), format!("Error: {e}"));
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
                            ui.colored_label(egui::Color32::from_rgb(220, 80, 60), e.clone());
                        }
                    });
                }
            },
            Tab::Fit => self.fit_ui(ui),
            Tab::Highlight => self.editor_ui(ui),
        }
        self.persist_settings(false);
    }

    fn library_ui(&mut self, ui: &mut egui::Ui) {
        egui::Panel::right("detail")
            .default_size(320.0)
            .show(ui, |ui| {
                ui.heading("Details");
                // Taken for the frame so the buttons below can act on the studio.
                let detail = self.detail.take();
                match &detail {
                    None => {
                        ui.label("Select a material or a highlight.");
                    }
                    Some(Detail::Material(m)) => {
                        ui.label(format!("Material {}", m.name));
                        ui.label(format!(
                            "id {} · version {} of {}",
                            m.id, m.version, m.latest_version
                        ));
                        ui.label(format!("form {:?}", m.form).to_lowercase());
                        ui.label(format!("tags: {}", m.tags.join(", ")));
                        match &m.document {
                            proto::MaterialDocument::Isf(d) => {
                                for e in &d.provenance.errors {
                                    ui.label(format!(
                                        "{:?}: Elog {}{}, E2 {:.3e}, Einf {:.3e}",
                                        e.channel,
                                        e.elog.map_or("-".into(), |v| format!("{v:.4}")),
                                        e.elog_floor
                                            .map_or(String::new(), |f| format!(" (floor {f:.4})")),
                                        e.e2,
                                        e.einf
                                    ));
                                }
                                ui.label(format!(
                                    "source {} ({})",
                                    d.provenance.source_format,
                                    d.provenance.source_sha256.get(..12).unwrap_or("")
                                ));
                            }
                            proto::MaterialDocument::Analytic(d) => {
                                ui.label(format!("analytic {} ({} terms)", d.model, d.lobes.len()));
                                for e in &d.provenance.errors {
                                    ui.label(format!(
                                        "{:?}: Elog {}, E2 {:.3e}, Einf {:.3e}",
                                        e.channel,
                                        e.elog.map_or("-".into(), |v| format!("{v:.4}")),
                                        e.e2_raw,
                                        e.einf_raw
                                    ));
                                }
                            }
                        }
                        match &m.report {
                            Some(r) => {
                                ui.label(format!(
                                    "fit: {} coefficients, {:.0} ms, {:?}",
                                    r.coefficients, r.wall_ms, r.stopped_because
                                ));
                                if let (Some(elog), Some(floor)) = (r.elog, r.elog_floor) {
                                    ui.label(format!(
                                        "renders at Elog {elog:.4}, {:.2}x the (r, s) floor {floor:.4}",
                                        elog / floor.max(f64::MIN_POSITIVE)
                                    ));
                                }
                                if let Some(note) = &r.form_note {
                                    ui.label(format!("form: {note}"));
                                }
                            }
                            None => {
                                ui.label("edited: no fit report (errors measured on save)");
                            }
                        }
                        ui.label(match &m.measurement {
                            Some(id) => format!("measurement {id}"),
                            None => "no measurement".into(),
                        });
                        let (id, latest) = (m.id.clone(), m.latest_version);
                        ui.horizontal(|ui| {
                            if ui.button("View in 3-D").clicked() {
                                self.open(id.clone(), false, false);
                            }
                            if ui.button("Edit curves").clicked() {
                                self.open(id.clone(), false, true);
                            }
                        });
                        ui.horizontal_wrapped(|ui| {
                            ui.label("Versions");
                            for v in 1..=latest.min(50) {
                                if ui.small_button(format!("v{v}")).clicked() {
                                    self.select_version(id.clone(), v);
                                }
                            }
                        });
                    }
                    Some(Detail::Highlight(h)) => {
                        let (name, id) = (h.name.clone(), h.id.clone());
                        ui.label(format!("Highlight {name}"));
                        ui.label(format!(
                            "id {id} · version {} of {}",
                            h.version, h.latest_version
                        ));
                        ui.label(format!("tags: {}", h.tags.join(", ")));
                        ui.horizontal(|ui| {
                            if ui.button("View in 3-D").clicked() {
                                self.open(id.clone(), true, false);
                            }
                            if ui.button("Edit this highlight").clicked()
                                && let Ok(model) = brdf::highlight_asset::from_asset(&h.asset)
                            {
                                self.editor = Editor::new(model, Some(id.clone()));
                                self.tab = Tab::Highlight;
                                self.render_editor();
                            }
                        });
                    }
                }
                if self.detail.is_none() {
                    self.detail = detail;
                }
            });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.horizontal(|ui| {
                let label = ui.label("Search");
                ui.add(egui::TextEdit::singleline(&mut self.search).hint_text("name"))
                    .labelled_by(label.id);
                let label = ui.label("Tag");
                ui.add(
                    egui::TextEdit::singleline(&mut self.tag)
                        .hint_text("tag")
                        .desired_width(80.0),
                )
                .labelled_by(label.id);
                let label = ui.label("Form");
                egui::ComboBox::from_id_salt("form-filter")
                    .selected_text(if self.form.is_empty() {
                        "any"
                    } else {
                        &self.form
                    })
                    .show_ui(ui, |ui| {
                        for f in ["", "curves", "surface", "bezier", "analytic", "highlight"] {
                            ui.selectable_value(
                                &mut self.form,
                                f.to_string(),
                                if f.is_empty() { "any" } else { f },
                            );
                        }
                    })
                    .response
                    .labelled_by(label.id);
            });
            ui.label("Drop a measurement file on the window to fit it.");
            if self.loading {
                ui.label("Loading the library…");
            }
            let items = self.visible_items();
            ui.label(format!("{} items", items.len()));
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.horizontal_wrapped(|ui| {
                    for (id, name, highlight) in items {
                        let thumb = self.thumb(&id, highlight);
                        ui.vertical(|ui| {
                            match thumb {
                                Some(t) => {
                                    ui.add(
                                        egui::Image::new(&t)
                                            .fit_to_exact_size(egui::vec2(96.0, 96.0)),
                                    );
                                }
                                None => {
                                    ui.add_sized([96.0, 96.0], egui::Label::new("…"));
                                }
                            }
                            if ui.button(&name).clicked() {
                                self.select(id.clone(), highlight);
                            }
                        });
                    }
                });
            });
        });
    }

    fn fit_ui(&mut self, ui: &mut egui::Ui) {
        egui::CentralPanel::default().show(ui, |ui| {
            ui.heading("Fit a measurement");
            let label = ui.label("Measurement file (drop one on the window, or give its path)");
            ui.add(egui::TextEdit::singleline(&mut self.fit_path).hint_text("path"))
                .labelled_by(label.id);
            ui.horizontal(|ui| {
                ui.label("Model");
                for m in ["isf", "ggx", "cook-torrance", "blinn-phong"] {
                    ui.selectable_value(&mut self.fit_model, m.to_string(), m);
                }
            });
            if ui.button("Browse…").clicked() {
                let start = PathBuf::from(self.fit_path.trim());
                let dir = if start.is_dir() {
                    start
                } else {
                    start
                        .parent()
                        .filter(|p| p.is_dir())
                        .map(PathBuf::from)
                        .unwrap_or_else(|| PathBuf::from("."))
                };
                self.list_folder(dir);
            }
            self.browser_ui(ui);
            if self.fit_model == "isf" {
                ui.horizontal(|ui| {
                    ui.label("Form");
                    ui.selectable_value(&mut self.fit_form, proto::Form::Curves, "curves");
                    ui.selectable_value(&mut self.fit_form, proto::Form::Surface, "surface");
                });
                let per = if self.fit_form == proto::Form::Curves {
                    "coefficients per curve"
                } else {
                    "coefficients"
                };
                ui.add(egui::Slider::new(&mut self.fit_coeffs, 3..=20).text(per));
            } else {
                ui.add(egui::Slider::new(&mut self.fit_lobes, 1..=3).text("lobes"));
            }
            ui.horizontal(|ui| {
                let running = matches!(self.fit.state.as_str(), "uploading" | "queued" | "running");
                if ui
                    .add_enabled(!running, egui::Button::new("Start fit"))
                    .clicked()
                {
                    self.start_fit();
                }
                if ui
                    .add_enabled(
                        running && self.fit.job.is_some(),
                        egui::Button::new("Cancel fit"),
                    )
                    .clicked()
                {
                    self.cancel_fit();
                }
                ui.label(format!(
                    "Job state: {}",
                    if self.fit.state.is_empty() {
                        "-"
                    } else {
                        &self.fit.state
                    }
                ));
            });
            if let Some(m) = &self.fit.material {
                ui.label(format!("New material {m}"));
            }
            ui.label(format!(
                "{} iterations seen (log10 δ per iteration)",
                self.fit.deltas.len()
            ));
            egui_plot::Plot::new("delta")
                .height(220.0)
                .show(ui, |plot| {
                    plot.line(egui_plot::Line::new("log10 delta", self.fit.deltas.clone()));
                });
        });
    }

    fn editor_ui(&mut self, ui: &mut egui::Ui) {
        egui::Panel::right("result")
            .default_size(PREVIEW_PX as f32 + 40.0)
            .show(ui, |ui| {
                ui.heading("Result");
                if let Some(t) = &self.editor.preview {
                    ui.add(
                        egui::Image::new(t)
                            .fit_to_exact_size(egui::vec2(PREVIEW_PX as f32, PREVIEW_PX as f32)),
                    );
                }
                if let Some(ms) = self.editor.render_ms {
                    ui.label(format!("rendered in {ms:.0} ms"));
                }
                if let Some(ms) = self.editor.edit_ms {
                    ui.label(format!("last edit {ms:.1} ms"));
                }
                ui.label(format!("{} edits", self.editor.edits.len()));
                if ui.button("Save to library").clicked() {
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
                    ui.colored_label(egui::Color32::from_rgb(220, 80, 60), e.clone());
                }
                ui.horizontal_top(|ui| {
                    ui.vertical(|ui| {
                        ui.label(match self.tool {
                            Tool::Sketch => "Shape: sketch the outline (drag), then Fit stroke",
                            Tool::ReplaceArc => {
                                "Shape: sketch over part of the outline, then Fit stroke (replaces that arc)"
                            }
                            Tool::Brush => "Paint: drag to paint the colour layer",
                        });
                        self.sketch_plane(ui);
                    });
                    ui.vertical(|ui| self.gradient_zone(ui));
                });
            });
        });
    }

    fn key_name(&self) -> Option<String> {
        Some(self.editor.key.name().to_string())
    }

    fn editor_toolbar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label("Key");
            for k in Key::ALL {
                ui.selectable_value(&mut self.editor.key, k, k.name());
            }
            ui.separator();
            ui.label("Tool");
            ui.selectable_value(&mut self.tool, Tool::Sketch, "Sketch shape");
            ui.selectable_value(&mut self.tool, Tool::ReplaceArc, "Replace arc");
            ui.selectable_value(&mut self.tool, Tool::Brush, "Brush");
            ui.separator();
            if ui.button("Undo").clicked() {
                self.undo();
            }
            if ui.button("Redo").clicked() {
                self.redo();
            }
        });
        ui.horizontal(|ui| {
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
                    self.edit(HighlightEdit::SetShape {
                        shape,
                        points: 40,
                        key: key.clone(),
                    });
                }
            }
        });
    }

    /// The colour zone: a vector gradient (inner → outer stop, polar or linear), the
    /// brush, filters of the intensity layer, and image import.
    fn gradient_zone(&mut self, ui: &mut egui::Ui) {
        ui.heading("Colour gradient");
        // The gradient as it will be painted, inner stop at the left.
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
        ui.horizontal(|ui| {
            let l = ui.label("Inner colour");
            ui.color_edit_button_rgb(&mut self.gradient_inner)
                .labelled_by(l.id);
            let l = ui.label("Outer colour");
            ui.color_edit_button_rgb(&mut self.gradient_outer)
                .labelled_by(l.id);
        });
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.gradient_linear, false, "Polar");
            ui.selectable_value(&mut self.gradient_linear, true, "Linear");
            if self.gradient_linear {
                ui.add(
                    egui::Slider::new(&mut self.gradient_angle_deg, -180.0..=180.0).text("angle°"),
                );
            }
        });
        ui.horizontal(|ui| {
            if ui.button("Apply gradient").clicked() {
                let (inner, outer) = (self.gradient_inner, self.gradient_outer);
                self.edit(HighlightEdit::Gradient {
                    kind: if self.gradient_linear {
                        GradientKind::Linear
                    } else {
                        GradientKind::Polar
                    },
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
                    angle_deg: self.gradient_angle_deg,
                    layer: proto::LayerName::Colour,
                    key: self.key_name(),
                });
            }
            for (label, rgb) in [
                ("Gold", [1.0, 0.7, 0.1]),
                ("Blue", [0.1, 0.3, 1.0]),
                ("White", [1.0, 1.0, 1.0]),
            ] {
                if ui.small_button(label).clicked() {
                    self.edit(HighlightEdit::Gradient {
                        kind: GradientKind::Polar,
                        stops: vec![GradientStop { at: 0.0, rgb }, GradientStop { at: 1.0, rgb }],
                        angle_deg: 0.0,
                        layer: proto::LayerName::Colour,
                        key: self.key_name(),
                    });
                }
            }
        });
        ui.separator();
        ui.heading("Brush settings");
        ui.horizontal(|ui| {
            let l = ui.label("Brush colour");
            ui.color_edit_button_rgb(&mut self.brush_rgb)
                .labelled_by(l.id);
            ui.add(egui::Slider::new(&mut self.brush_radius, 0.02..=0.6).text("radius"));
        });
        ui.separator();
        ui.heading("Filters");
        ui.horizontal(|ui| {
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
        ui.separator();
        ui.heading("Import an image");
        ui.horizontal(|ui| {
            let l = ui.label("Image file");
            ui.add(
                egui::TextEdit::singleline(&mut self.import_path)
                    .hint_text("path to a PNG, JPEG, …"),
            )
            .labelled_by(l.id);
            if ui.button("Import as colour layer").clicked() {
                // Read and re-encode on a worker; the edit is applied when it is back.
                let (path, key) = (PathBuf::from(self.import_path.trim()), self.key_name());
                self.worker().spawn_local(move || {
                    Msg::Imported(crate::png_base64_of_image(&path).map(|png| {
                        HighlightEdit::ImportLayer {
                            png,
                            layer: proto::LayerName::Colour,
                            key,
                        }
                    }))
                });
            }
        });
    }

    /// The key's colour × intensity over the plane (inside the curve), redrawn when the
    /// model or the key changes: texel p has θ = atan2(p), d = |p|/R(θ).
    fn plane_texture(&mut self, ctx: &egui::Context) -> egui::TextureHandle {
        let stamp = (self.revision, self.editor.key);
        if let Some((n, k, t)) = &self.plane_texture
            && (*n, *k) == stamp
        {
            return t.clone();
        }
        const N: usize = 128;
        let config = self.editor.model.key(self.editor.key);
        let mut rgba = vec![0u8; N * N * 4];
        for j in 0..N {
            for i in 0..N {
                // The canvas spans [−0.5, 0.5]² of the plane, y up.
                let x = (i as f64 + 0.5) / N as f64 - 0.5;
                let y = 0.5 - (j as f64 + 0.5) / N as f64;
                let theta = y.atan2(x);
                let d = (x * x + y * y).sqrt() / config.curve.radius(theta).max(1e-9);
                let px = &mut rgba[(j * N + i) * 4..(j * N + i) * 4 + 4];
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
    fn sketch_plane(&mut self, ui: &mut egui::Ui) {
        let side = 320.0;
        let (response, painter) = ui.allocate_painter(egui::vec2(side, side), egui::Sense::drag());
        response.widget_info(|| {
            egui::WidgetInfo::labeled(egui::WidgetType::Other, true, "Sketching plane")
        });
        let rect = response.rect;
        let scale = side as f64;
        let to_screen = |p: [f64; 2]| {
            egui::pos2(
                rect.center().x + (p[0] * scale) as f32,
                rect.center().y - (p[1] * scale) as f32,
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
            let p = [
                f64::from(pos.x - rect.center().x) / scale,
                f64::from(rect.center().y - pos.y) / scale,
            ];
            if self.editor.stroke.last() != Some(&p) {
                self.editor.stroke.push(p);
            }
        }
        if response.drag_stopped() && self.tool == Tool::Brush {
            self.paint_stroke();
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
            layer: proto::LayerName::Colour,
            key: self.key_name(),
        });
    }
}

fn form_name(f: proto::Form) -> &'static str {
    match f {
        proto::Form::Curves => "curves",
        proto::Form::Surface => "surface",
        proto::Form::Bezier => "bezier",
        proto::Form::Analytic => "analytic",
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
