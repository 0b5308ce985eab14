//! Specula Studio, the egui desktop client: a library browser (materials and highlights
//! with preview thumbnails, search, tags, a detail panel), fit submission with the DCA's δ
//! plotted live from the job's events and cancel, and the highlight editor (sketch a
//! stroke on the sketching plane, fitted by least squares; scale; gradients; undo and
//! redo; the 3-D result re-rendered after each edit). It talks to the server only through
//! the typed [`crate::Client`], and **nothing blocks the UI thread**: every request and
//! every render runs on a worker thread and comes back as a [`Msg`].
//! [`Studio::show`] is the whole UI, so tests drive it with `egui_kittest` exactly as
//! `eframe` runs it.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use brdf::highlight::{Highlight, Key};
use eframe::egui;
use proto::{GradientKind, GradientStop, HighlightEdit, JobEvent, JobState};

use crate::Client;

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
    Fit,
    Highlight,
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
    pub fit: FitRun,
    pub editor: Editor,
    pub saved: Option<String>,
    ctx: Option<egui::Context>,
    last_refresh: Instant,
}

/// How often the library reloads on its own (new fits, other users' edits).
const RELOAD_EVERY: std::time::Duration = std::time::Duration::from_secs(3);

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
            fit: FitRun::default(),
            editor: Editor::new(base, None),
            saved: None,
            ctx: None,
            last_refresh: Instant::now(),
        };
        studio.refresh();
        studio
    }

    fn spawn(&self, job: impl FnOnce(&Client) -> Msg + Send + 'static) {
        let (client, tx, ctx) = (self.client.clone(), self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let _ = tx.send(job(&client));
            if let Some(ctx) = ctx {
                ctx.request_repaint();
            }
        });
    }

    /// Reloads the library.
    pub fn refresh(&mut self) {
        self.loading = true;
        self.last_refresh = Instant::now();
        self.spawn(|c| {
            Msg::Library(
                c.materials(None, None)
                    .and_then(|m| Ok((m, c.highlights()?)))
                    .map_err(|e| e.to_string()),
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
        let mut out: Vec<(String, String, bool)> = self
            .materials
            .iter()
            .filter(|m| keep(&m.name, &m.tags))
            .map(|m| (m.id.clone(), m.name.clone(), false))
            .collect();
        out.extend(
            self.highlights
                .iter()
                .filter(|h| keep(&h.name, &h.tags))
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
                }
                Msg::Library(Err(e)) | Msg::Detail(Err(e)) => {
                    self.loading = false;
                    self.error = Some(e);
                }
                Msg::Thumb(id, Ok(png)) => {
                    let tex = image::load_from_memory(&png).ok().map(|img| {
                        let rgba = img.to_rgba8();
                        let size = [rgba.width() as usize, rgba.height() as usize];
                        ctx.load_texture(
                            format!("thumb-{id}"),
                            egui::ColorImage::from_rgba_unmultiplied(size, rgba.as_raw()),
                            egui::TextureOptions::LINEAR,
                        )
                    });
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
            }
        }
    }

    fn thumb(&mut self, id: &str, highlight: bool) -> Option<egui::TextureHandle> {
        if let Some(t) = self.thumbs.get(id) {
            return t.clone();
        }
        self.thumbs.insert(id.to_string(), None);
        let id = id.to_string();
        self.spawn(move |c| {
            let png = if highlight {
                c.highlight_preview_png(&id, "sphere", "sun", 96)
            } else {
                c.preview_png(&id, "sphere", "sun", 96, false)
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
                    .map_err(|e| e.to_string())
            } else {
                c.material(&id, None)
                    .map(|m| Detail::Material(Box::new(m)))
                    .map_err(|e| e.to_string())
            })
        });
    }

    /// Submits a fit of the file at `fit_path` and follows its events.
    pub fn start_fit(&mut self) {
        self.fit = FitRun {
            state: "uploading".into(),
            ..Default::default()
        };
        let path = std::path::PathBuf::from(self.fit_path.trim());
        let (coeffs, model) = (self.fit_coeffs, self.fit_model.clone());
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
                        ..Default::default()
                    }
                } else {
                    proto::FitRequest {
                        measurement: info.id,
                        kind: Some(proto::FitKind::Analytic),
                        model: Some(model.clone()),
                        ..Default::default()
                    }
                };
                client.fit(&req)
            });
            let job = match request {
                Ok(created) => created.id,
                Err(e) => {
                    let _ = tx.send(Msg::FitStarted(Err(e.to_string())));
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
            let _ = tx.send(Msg::FitEnded(ended.map(|_| job).map_err(|e| e.to_string())));
            repaint();
        });
    }

    pub fn cancel_fit(&mut self) {
        if let Some(job) = self.fit.job.clone() {
            self.spawn(move |c| {
                Msg::FitEnded(c.cancel(&job).map(|j| j.id).map_err(|e| e.to_string()))
            });
        }
    }

    /// Re-renders the edited highlight on a worker thread.
    pub fn render_editor(&mut self) {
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
    pub fn fit_stroke(&mut self) {
        let points = std::mem::take(&mut self.editor.stroke);
        self.edit(HighlightEdit::FitStroke {
            key: self.editor.key.name().into(),
            points,
            arc_rad: None,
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
                    .map_err(|e| e.to_string()),
                (None, Ok(asset)) => c
                    .create_highlight(&proto::NewHighlight {
                        name: Some("studio highlight".into()),
                        tags: Some(vec!["studio".into()]),
                        preset: None,
                        points: None,
                        asset: Some(asset),
                    })
                    .map(|r| r.id)
                    .map_err(|e| e.to_string()),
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
        if undo {
            self.undo();
        }
        if redo {
            self.redo();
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
                ui.selectable_value(&mut self.tab, Tab::Fit, "Fit");
                ui.selectable_value(&mut self.tab, Tab::Highlight, "Highlight editor");
                if ui.button("Reload").clicked() {
                    self.refresh();
                }
                ui.label(self.client.base_url().to_string());
            });
            if let Some(e) = &self.error {
                ui.colored_label(egui::Color32::from_rgb(220, 80, 60), format!("Error: {e}"));
            }
        });
        match self.tab {
            Tab::Library => self.library_ui(ui),
            Tab::Fit => self.fit_ui(ui),
            Tab::Highlight => self.editor_ui(ui),
        }
    }

    fn library_ui(&mut self, ui: &mut egui::Ui) {
        egui::Panel::right("detail")
            .default_size(320.0)
            .show(ui, |ui| {
                ui.heading("Details");
                match &self.detail {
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
                                        "{:?}: E2 {:.3e}, Einf {:.3e}",
                                        e.channel, e.e2, e.einf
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
                                        "{:?}: E2 {:.3e}, Einf {:.3e}",
                                        e.channel, e.e2_raw, e.einf_raw
                                    ));
                                }
                            }
                        }
                        if let Some(r) = &m.report {
                            ui.label(format!(
                                "fit: {} coefficients, {:.0} ms, {:?}",
                                r.coefficients, r.wall_ms, r.stopped_because
                            ));
                        }
                    }
                    Some(Detail::Highlight(h)) => {
                        let (name, id) = (h.name.clone(), h.id.clone());
                        ui.label(format!("Highlight {name}"));
                        ui.label(format!(
                            "id {id} · version {} of {}",
                            h.version, h.latest_version
                        ));
                        ui.label(format!("tags: {}", h.tags.join(", ")));
                        if ui.button("Edit this highlight").clicked()
                            && let Ok(model) = brdf::highlight_asset::from_asset(&h.asset)
                        {
                            self.editor = Editor::new(model, Some(id));
                            self.tab = Tab::Highlight;
                            self.render_editor();
                        }
                    }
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
            });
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
            if self.fit_model == "isf" {
                ui.add(
                    egui::Slider::new(&mut self.fit_coeffs, 3..=20).text("coefficients per curve"),
                );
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
            });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label("Key");
                for k in Key::ALL {
                    ui.selectable_value(&mut self.editor.key, k, k.name());
                }
                if ui.button("Undo").clicked() {
                    self.undo();
                }
                if ui.button("Redo").clicked() {
                    self.redo();
                }
            });
            ui.horizontal(|ui| {
                let key = Some(self.editor.key.name().to_string());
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
                for (label, rgb) in [
                    ("Gold", [1.0, 0.7, 0.1]),
                    ("Blue", [0.1, 0.3, 1.0]),
                    ("White", [1.0, 1.0, 1.0]),
                ] {
                    if ui.button(label).clicked() {
                        self.edit(HighlightEdit::Gradient {
                            kind: GradientKind::Polar,
                            stops: vec![
                                GradientStop { at: 0.0, rgb },
                                GradientStop { at: 1.0, rgb },
                            ],
                            angle_deg: 0.0,
                            layer: proto::LayerName::Colour,
                            key: key.clone(),
                        });
                    }
                }
                if ui.button("Fit stroke").clicked() {
                    self.fit_stroke();
                }
            });
            if let Some(e) = &self.editor.error {
                ui.colored_label(egui::Color32::from_rgb(220, 80, 60), e.clone());
            }
            ui.label("Sketch the shape on the plane (drag), then Fit stroke:");
            self.sketch_plane(ui);
        });
    }

    /// The sketching plane: the key's curve, and the stroke being drawn. Plane
    /// coordinates span [−0.5, 0.5] over the canvas.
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
        painter.rect_filled(rect, 4.0, egui::Color32::from_gray(24));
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
        let stroke: Vec<egui::Pos2> = self.editor.stroke.iter().map(|p| to_screen(*p)).collect();
        if stroke.len() > 1 {
            painter.add(egui::Shape::line(
                stroke,
                egui::Stroke::new(2.0, egui::Color32::from_rgb(90, 180, 255)),
            ));
        }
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
            .finish_non_exhaustive()
    }
}

/// The window, and the smoke check `SPECULA_STUDIO_EXIT_AFTER_FRAMES=N` (close after N
/// frames, so CI can check that the app starts and renders under Xvfb).
struct Window {
    studio: Studio,
    frames: u64,
    exit_after: Option<u64>,
}

impl eframe::App for Window {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.studio.show(ui);
        self.frames += 1;
        if let Some(n) = self.exit_after {
            if self.frames >= n {
                eprintln!("specula studio: rendered {} frames, closing", self.frames);
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            } else {
                ui.ctx().request_repaint();
            }
        }
    }
}

/// Opens the Studio window on `client`'s server.
pub fn run(client: Client) -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("Specula Studio")
            .with_inner_size([1100.0, 720.0]),
        ..Default::default()
    };
    eframe::run_native(
        "Specula Studio",
        options,
        Box::new(|_cc| {
            Ok(Box::new(Window {
                studio: Studio::new(client),
                frames: 0,
                exit_after: std::env::var("SPECULA_STUDIO_EXIT_AFTER_FRAMES")
                    .ok()
                    .and_then(|v| v.parse().ok()),
            }))
        }),
    )
    .map_err(|e| e.to_string())
}
