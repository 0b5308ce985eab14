//! The library tab: the grid of materials and highlights with their thumbnails, the
//! search, tag and form filters, and the detail panel: errors in plain words, the fit
//! report, the version list with each version's note, and the actions on the version
//! shown (open it in the viewer or the curve editor, revert to it, rename, retag).

use std::sync::Arc;

use eframe::egui;

use super::highlight::Editor;
use super::{FormFilter, GridSort, Msg, OpenedSubject, Studio, Tab, describe};

/// What the detail panel shows.
#[derive(Debug, Clone)]
pub enum Detail {
    Material(Box<proto::Material>),
    Highlight(Box<proto::HighlightRecord>),
}

impl Detail {
    /// The item and version shown.
    pub fn item(&self) -> ItemRef {
        match self {
            Detail::Material(m) => ItemRef::material(&m.id, Some(m.version)),
            Detail::Highlight(h) => ItemRef::highlight(&h.id, Some(h.version)),
        }
    }

    fn name(&self) -> &str {
        match self {
            Detail::Material(m) => &m.name,
            Detail::Highlight(h) => &h.name,
        }
    }

    fn tags(&self) -> &[String] {
        match self {
            Detail::Material(m) => &m.tags,
            Detail::Highlight(h) => &h.tags,
        }
    }

    fn versions(&self) -> (u32, u32) {
        match self {
            Detail::Material(m) => (m.version, m.latest_version),
            Detail::Highlight(h) => (h.version, h.latest_version),
        }
    }

    fn note(&self) -> &str {
        match self {
            Detail::Material(m) => &m.note,
            Detail::Highlight(h) => &h.note,
        }
    }
}

/// A library item's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ItemKind {
    Material,
    Highlight,
}

/// One library item at one version (`None`: the latest).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ItemRef {
    pub kind: ItemKind,
    pub id: String,
    pub version: Option<u32>,
}

impl ItemRef {
    pub fn material(id: &str, version: Option<u32>) -> ItemRef {
        ItemRef {
            kind: ItemKind::Material,
            id: id.to_string(),
            version,
        }
    }

    pub fn highlight(id: &str, version: Option<u32>) -> ItemRef {
        ItemRef {
            kind: ItemKind::Highlight,
            id: id.to_string(),
            version,
        }
    }
}

/// Where an opened item goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpenAs {
    /// The 3-D viewer.
    Viewer,
    /// The curve editor (ISF curves and Bézier materials).
    CurveEditor,
}

/// A change to the item in the detail panel, sent as one `PATCH`: a new version.
#[derive(Debug, Clone, PartialEq)]
pub enum ItemChange {
    Rename(String),
    Retag(Vec<String>),
    /// The new version has this one's content (coefficients, asset).
    RevertTo(u32),
    /// Archive (true) or restore (false): the item leaves (or rejoins) the library list
    /// and stays readable by id.
    Archive(bool),
}

/// A library grid entry.
#[derive(Debug, Clone, PartialEq)]
pub struct GridItem {
    pub item: ItemRef,
    pub name: String,
    pub latest_version: u32,
    /// A material's Elog (SPEC §10) against its measurement, as the library lists it.
    pub elog: Option<f64>,
}

/// The detail panel's text fields, for the item they were filled from.
#[derive(Debug, Clone, Default)]
pub struct DetailFields {
    for_item: Option<(String, u32)>,
    pub name: String,
    pub tags: String,
    /// The note Revert, Rename, Set tags and Archive save with (empty: a default that
    /// describes the change).
    pub note: String,
}

/// Side of a thumbnail, pixels.
const THUMB_PX: f32 = 96.0;

/// "1 item", "2 items".
pub fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Tags from a comma-separated field: trimmed, blanks dropped, each once.
pub fn parse_tags(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in text.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        if !out.iter().any(|o| o == t) {
            out.push(t.to_string());
        }
    }
    out
}

impl Studio {
    /// Reloads the library.
    pub fn refresh(&mut self) {
        self.loading = true;
        self.last_refresh = std::time::Instant::now();
        self.spawn(|c| {
            Msg::Library(
                c.materials(None, None)
                    .and_then(|m| Ok((m, c.highlights()?)))
                    .map_err(|e| describe(&e)),
            )
        });
    }

    /// Materials and highlights that match the search text, the tag and the form.
    pub fn visible_items(&self) -> Vec<GridItem> {
        let q = self.search.to_lowercase();
        let tag = self.tag.trim();
        let keep = |name: &str, tags: &[String]| {
            (q.is_empty() || name.to_lowercase().contains(&q))
                && (tag.is_empty() || tags.iter().any(|t| t == tag))
        };
        let form = self.form;
        let mut out: Vec<GridItem> = self
            .materials
            .iter()
            .filter(|m| keep(&m.name, &m.tags) && form.keeps_material(m.form))
            .map(|m| GridItem {
                item: ItemRef::material(&m.id, None),
                name: m.name.clone(),
                latest_version: m.latest_version,
                elog: m.elog,
            })
            .collect();
        let mut highlights: Vec<GridItem> = self
            .highlights
            .iter()
            .filter(|h| keep(&h.name, &h.tags) && form.keeps_highlights())
            .map(|h| GridItem {
                item: ItemRef::highlight(&h.id, None),
                name: h.name.clone(),
                latest_version: h.latest_version,
                elog: None,
            })
            .collect();
        // Stable sorts: equal keys keep the server's order (newest first).
        match self.sort {
            GridSort::Newest => {}
            GridSort::Name => {
                out.sort_by(|a, b| a.name.cmp(&b.name));
                highlights.sort_by(|a, b| a.name.cmp(&b.name));
            }
            GridSort::Error => out.sort_by(|a, b| match (a.elog, b.elog) {
                (Some(x), Some(y)) => x.total_cmp(&y),
                (Some(_), None) => std::cmp::Ordering::Less,
                (None, Some(_)) => std::cmp::Ordering::Greater,
                (None, None) => std::cmp::Ordering::Equal,
            }),
        }
        out.extend(highlights);
        out
    }

    /// Every tag in the library, sorted, each once: the tag fields' suggestions.
    pub fn library_tags(&self) -> Vec<String> {
        let mut tags: Vec<String> = self
            .materials
            .iter()
            .flat_map(|m| m.tags.iter())
            .chain(self.highlights.iter().flat_map(|h| h.tags.iter()))
            .cloned()
            .collect();
        tags.sort();
        tags.dedup();
        tags
    }

    /// Opens `item` at its version in the 3-D viewer or the curve editor; the record is
    /// fetched on a worker thread.
    pub fn open(&mut self, item: ItemRef, how: OpenAs) {
        self.spawn(move |c| {
            let opened = fetch(c, &item).and_then(|detail| {
                let (version, latest_version) = detail.versions();
                let material = match &detail {
                    Detail::Highlight(h) => render::RenderMaterial::from_highlight(&h.asset),
                    Detail::Material(m) => render::RenderMaterial::from_document(&m.document),
                }
                .map_err(|e| e.to_string())?;
                let mut opened = OpenedSubject {
                    name: detail.name().to_string(),
                    id: item.id.clone(),
                    version,
                    latest_version,
                    highlight: item.kind == ItemKind::Highlight,
                    material: Arc::new(material),
                    record: None,
                    analytic: None,
                };
                if let Detail::Material(m) = detail {
                    if let proto::MaterialDocument::Analytic(a) = &m.document {
                        opened.analytic = Some(a.clone());
                    }
                    opened.record = (how == OpenAs::CurveEditor).then_some(m);
                }
                Ok(opened)
            });
            Msg::Opened(opened)
        });
    }

    /// Shows `item` at its version in the detail panel.
    pub fn select(&mut self, item: ItemRef) {
        self.selected = Some(item.id.clone());
        self.spawn(move |c| Msg::Detail(fetch(c, &item)));
    }

    /// Applies `change` to `item` as a new version, with `note`; `latest` is the
    /// latest version the caller saw (a revert is refused if another came since). The
    /// answer replaces the detail and reloads the library.
    pub fn change(&mut self, item: ItemRef, latest: u32, change: ItemChange, note: String) {
        self.spawn(move |c| {
            let note = (!note.trim().is_empty()).then_some(note);
            Msg::Changed(match item.kind {
                ItemKind::Material => {
                    let mut patch = proto::MaterialPatch {
                        note,
                        ..Default::default()
                    };
                    match change {
                        ItemChange::Rename(n) => patch.name = Some(n),
                        ItemChange::Retag(t) => patch.tags = Some(t),
                        ItemChange::RevertTo(v) => {
                            patch.revert_to = Some(v);
                            // Refused if someone saved since this panel was filled.
                            patch.base_version = Some(latest);
                        }
                        ItemChange::Archive(archived) => patch.archived = Some(archived),
                    }
                    c.patch_material(&item.id, &patch)
                        .map(|m| Detail::Material(Box::new(m)))
                        .map_err(|e| describe(&e))
                }
                ItemKind::Highlight => {
                    let mut patch = proto::HighlightPatch {
                        note,
                        ..Default::default()
                    };
                    match change {
                        ItemChange::Rename(n) => patch.name = Some(n),
                        ItemChange::Retag(t) => patch.tags = Some(t),
                        ItemChange::RevertTo(v) => patch.revert_to = Some(v),
                        ItemChange::Archive(archived) => patch.archived = Some(archived),
                    }
                    c.patch_highlight(&item.id, &patch)
                        .map(|h| Detail::Highlight(Box::new(h)))
                        .map_err(|e| describe(&e))
                }
            })
        });
    }

    /// Thumbnails fetched and decoded so far.
    pub fn thumbnails_loaded(&self) -> usize {
        self.thumbs.values().filter(|t| t.is_some()).count()
    }

    /// The thumbnail of an item's latest version, fetched once per version.
    pub(super) fn thumb(&mut self, g: &GridItem) -> Option<egui::TextureHandle> {
        let key = format!("{}@{}", g.item.id, g.latest_version);
        if let Some(t) = self.thumbs.get(&key) {
            return t.clone();
        }
        self.thumbs.insert(key.clone(), None);
        let (id, kind) = (g.item.id.clone(), g.item.kind);
        self.spawn(move |c| {
            let png = match kind {
                ItemKind::Highlight => c.highlight_preview_png(
                    &id,
                    proto::ScenePreset::Sphere,
                    proto::LightPreset::Sun,
                    THUMB_PX as u32,
                    None,
                ),
                ItemKind::Material => c.preview_png(
                    &id,
                    proto::ScenePreset::Sphere,
                    proto::LightPreset::Sun,
                    THUMB_PX as u32,
                    None,
                    false,
                ),
            };
            Msg::Thumb(key, png.map(|f| f.bytes).map_err(|e| e.to_string()))
        });
        None
    }

    pub(super) fn library_ui(&mut self, ui: &mut egui::Ui) {
        egui::Panel::right("detail")
            .default_size(340.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.detail_ui(ui));
            });
        egui::CentralPanel::default().show(ui, |ui| {
            self.filters_ui(ui);
            ui.label("Drop a measurement file on the window to fit it.");
            let items = self.visible_items();
            ui.label(if self.loading && self.materials.is_empty() {
                "Loading the library…".to_string()
            } else {
                plural(items.len(), "item", "items")
            });
            egui::ScrollArea::vertical().show(ui, |ui| self.grid_ui(ui, items));
        });
    }

    fn filters_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = ui.label("Search");
            ui.add(egui::TextEdit::singleline(&mut self.search).hint_text("name"))
                .labelled_by(label.id);
            let label = ui.label("Tag");
            let tags = self.library_tags();
            egui::ComboBox::from_id_salt("tag-filter")
                .selected_text(if self.tag.is_empty() {
                    "any"
                } else {
                    &self.tag
                })
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.tag, String::new(), "any");
                    for t in tags {
                        ui.selectable_value(&mut self.tag, t.clone(), t);
                    }
                })
                .response
                .labelled_by(label.id);
            let label = ui.label("Form");
            egui::ComboBox::from_id_salt("form-filter")
                .selected_text(self.form.label())
                .show_ui(ui, |ui| {
                    for f in FormFilter::all() {
                        ui.selectable_value(&mut self.form, f, f.label());
                    }
                })
                .response
                .labelled_by(label.id);
            let label = ui.label("Order");
            egui::ComboBox::from_id_salt("grid-order")
                .selected_text(self.sort.label())
                .show_ui(ui, |ui| {
                    for o in GridSort::ALL {
                        ui.selectable_value(&mut self.sort, o, o.label());
                    }
                })
                .response
                .on_hover_text("Error: by Elog, the rendering error against the measurement (SPEC §10), lowest first")
                .labelled_by(label.id);
        });
    }

    /// The grid: as many columns as fit the width, each cell a clickable thumbnail
    /// over its name; the selected item is framed.
    fn grid_ui(&mut self, ui: &mut egui::Ui, items: Vec<GridItem>) {
        let cell_w = THUMB_PX + 24.0;
        let columns = ((ui.available_width() / cell_w).floor() as usize).max(1);
        for row in items.chunks(columns) {
            ui.horizontal(|ui| {
                for g in row {
                    let selected = self.selected.as_deref() == Some(g.item.id.as_str());
                    let thumb = self.thumb(g);
                    let stroke = if selected {
                        egui::Stroke::new(2.0, ui.visuals().selection.stroke.color)
                    } else {
                        egui::Stroke::NONE
                    };
                    let clicked = egui::Frame::NONE
                        .stroke(stroke)
                        .inner_margin(2.0)
                        .show(ui, |ui| {
                            ui.set_width(cell_w - 8.0);
                            ui.vertical_centered(|ui| {
                                let image = match thumb {
                                    Some(t) => ui.add(
                                        egui::Image::new(&t)
                                            .fit_to_exact_size(egui::vec2(THUMB_PX, THUMB_PX))
                                            .sense(egui::Sense::click()),
                                    ),
                                    None => ui.add_sized(
                                        [THUMB_PX, THUMB_PX],
                                        egui::Label::new("…").sense(egui::Sense::click()),
                                    ),
                                };
                                let image = image.on_hover_text(&g.name);
                                image.widget_info(|| {
                                    egui::WidgetInfo::labeled(
                                        egui::WidgetType::Button,
                                        true,
                                        format!("Thumbnail of {}", g.name),
                                    )
                                });
                                let name = ui.add(
                                    egui::Button::selectable(selected, g.name.as_str()).truncate(),
                                );
                                if let Some(elog) = g.elog {
                                    ui.small(format!("Elog {}", crate::elog_text(elog)));
                                }
                                image.clicked() || name.clicked()
                            })
                            .inner
                        })
                        .inner;
                    if clicked {
                        self.select(g.item.clone());
                    }
                }
            });
        }
    }

    /// The detail panel of the selected item, at the version chosen in its list.
    fn detail_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Details");
        // Taken for the frame so the buttons below can act on the studio.
        let Some(detail) = self.detail.take() else {
            ui.label("Select a material or a highlight.");
            return;
        };
        let item = detail.item();
        let (version, latest) = detail.versions();
        if self.detail_fields.for_item != Some((item.id.clone(), latest)) {
            self.detail_fields = DetailFields {
                for_item: Some((item.id.clone(), latest)),
                name: detail.name().to_string(),
                tags: detail.tags().join(", "),
                note: String::new(),
            };
        }
        let kind = match item.kind {
            ItemKind::Material => "Material",
            ItemKind::Highlight => "Highlight",
        };
        ui.label(format!("{kind} {}", detail.name()));
        ui.label(format!("version {version} of {latest}"))
            .on_hover_text(format!("id {}", item.id));
        if !detail.note().is_empty() {
            ui.label(format!("note: {}", detail.note()));
        }
        // Actions on the version shown first, the facts below them.
        let at = ItemRef {
            version: Some(version),
            ..item.clone()
        };
        self.detail_actions(ui, &detail, &at);
        // The one note the panel's saves below take (Revert, Rename, Set tags, Archive).
        super::note_field(ui, &mut self.detail_fields.note, 240.0);
        self.versions_ui(ui, &item, version, latest);
        ui.separator();
        self.fields_ui(ui, &detail, &item, latest);
        self.tag_suggestions_ui(ui);
        self.archive_ui(ui, &detail, &item, latest);
        ui.separator();
        ui.label(format!("tags: {}", detail.tags().join(", ")));
        match &detail {
            Detail::Material(m) => material_facts(ui, m),
            Detail::Highlight(h) => {
                ui.label(format!(
                    "{} made from version {}",
                    plural(h.edits.len(), "edit", "edits"),
                    h.base_version
                ));
            }
        }
        if self.detail.is_none() {
            self.detail = Some(detail);
        }
    }
    /// View in 3-D, and Edit curves or Edit this highlight, for version `at`.
    fn detail_actions(&mut self, ui: &mut egui::Ui, detail: &Detail, at: &ItemRef) {
        let version = at.version.unwrap_or(1);
        ui.horizontal(|ui| {
            if ui
                .button("View in 3-D")
                .on_hover_text(format!("Opens version {version} in the 3-D viewer"))
                .clicked()
            {
                self.open(at.clone(), OpenAs::Viewer);
            }
            match detail {
                Detail::Material(m) => {
                    let editable = curves_editable(m);
                    let button = ui.add_enabled(editable.is_ok(), egui::Button::new("Edit curves"));
                    let button = match &editable {
                        Ok(()) => button.on_hover_text(format!(
                            "Opens version {version}'s boundary curves in the curve editor"
                        )),
                        Err(why) => button.on_disabled_hover_text(why.as_str()),
                    };
                    if button.clicked() {
                        self.open(at.clone(), OpenAs::CurveEditor);
                    }
                }
                Detail::Highlight(h) => {
                    if ui.button("Edit this highlight").clicked()
                        && let Ok(model) = brdf::highlight_asset::from_asset(&h.asset)
                    {
                        self.editor = Editor::new(model, Some(h.id.clone().into()));
                        self.editor.name = h.name.clone();
                        self.editor.revert_to =
                            (h.version != h.latest_version).then_some(h.version);
                        self.tab = Tab::Highlight;
                        self.render_editor();
                    }
                }
            }
        });
        if let Detail::Material(m) = detail {
            let worker = self.worker();
            self.export.ui(ui, &worker, m);
        }
    }

    /// The item's versions, newest first; a click selects one, and Revert saves the
    /// selected one as a new latest version.
    fn versions_ui(&mut self, ui: &mut egui::Ui, item: &ItemRef, version: u32, latest: u32) {
        ui.label("Versions");
        ui.horizontal_wrapped(|ui| {
            for v in (1..=latest).rev().take(50) {
                let label = if v == latest {
                    format!("v{v} (latest)")
                } else {
                    format!("v{v}")
                };
                if ui.selectable_label(v == version, label).clicked() && v != version {
                    self.select(ItemRef {
                        version: Some(v),
                        ..item.clone()
                    });
                }
            }
        });
        let revert = ui.add_enabled(
            version != latest,
            egui::Button::new(format!("Revert to v{version}")),
        );
        let revert = if version == latest {
            revert.on_disabled_hover_text("This is the latest version; pick an older one")
        } else {
            revert.on_hover_text(format!(
                "Saves version {} with version {version}'s coefficients (name and tags stay)",
                latest + 1
            ))
        };
        if revert.clicked() {
            self.change(
                item.clone(),
                latest,
                ItemChange::RevertTo(version),
                super::note_or(&self.detail_fields.note, || format!("revert to v{version}")),
            );
        }
    }

    /// Rename and retag, each a new version.
    fn fields_ui(&mut self, ui: &mut egui::Ui, detail: &Detail, item: &ItemRef, latest: u32) {
        ui.horizontal(|ui| {
            let l = ui.label("Name");
            ui.add(egui::TextEdit::singleline(&mut self.detail_fields.name).desired_width(160.0))
                .labelled_by(l.id);
            let name = self.detail_fields.name.trim().to_string();
            if ui
                .add_enabled(
                    !name.is_empty() && name != detail.name(),
                    egui::Button::new("Rename"),
                )
                .clicked()
            {
                self.change(
                    item.clone(),
                    latest,
                    ItemChange::Rename(name.clone()),
                    super::note_or(&self.detail_fields.note, || format!("renamed to {name}")),
                );
            }
        });
        ui.horizontal(|ui| {
            let l = ui.label("Tags");
            ui.add(
                egui::TextEdit::singleline(&mut self.detail_fields.tags)
                    .hint_text("comma-separated")
                    .desired_width(160.0),
            )
            .labelled_by(l.id);
            let tags = parse_tags(&self.detail_fields.tags);
            if ui
                .add_enabled(
                    tags.as_slice() != detail.tags(),
                    egui::Button::new("Set tags"),
                )
                .clicked()
            {
                self.change(
                    item.clone(),
                    latest,
                    ItemChange::Retag(tags),
                    super::note_or(&self.detail_fields.note, || "tags changed".into()),
                );
            }
        });
    }

    /// Autocomplete for the tags field: library tags that start with the word typed.
    fn tag_suggestions_ui(&mut self, ui: &mut egui::Ui) {
        let typing = self
            .detail_fields
            .tags
            .rsplit(',')
            .next()
            .unwrap_or("")
            .trim()
            .to_lowercase();
        let have = parse_tags(&self.detail_fields.tags);
        let suggestions: Vec<String> = self
            .library_tags()
            .into_iter()
            .filter(|t| !have.contains(t) || t.to_lowercase() == typing)
            .filter(|t| t.to_lowercase().starts_with(&typing) && t.to_lowercase() != typing)
            .take(8)
            .collect();
        if !suggestions.is_empty() {
            ui.horizontal_wrapped(|ui| {
                ui.weak("add:");
                for t in suggestions {
                    if ui.small_button(&t).clicked() {
                        let mut words = parse_tags(&self.detail_fields.tags);
                        if !typing.is_empty() {
                            words.pop();
                        }
                        words.push(t);
                        self.detail_fields.tags = words.join(", ") + ", ";
                    }
                }
            });
        }
    }

    /// Archive, or restore an archived item to the library list.
    fn archive_ui(&mut self, ui: &mut egui::Ui, detail: &Detail, item: &ItemRef, latest: u32) {
        let archived = match detail {
            Detail::Material(m) => m.archived,
            Detail::Highlight(h) => h.archived,
        };
        {
            let (label, hover, note) = if archived {
                (
                    "Restore to the library",
                    "Lists it in the library again (a new version)",
                    "restored",
                )
            } else {
                (
                    "Archive",
                    "Leaves the library list (a new version); stays readable by id, so scenes and exported shaders that name it keep working",
                    "archived",
                )
            };
            if archived {
                ui.label("archived: not in the library list");
            }
            if ui.button(label).on_hover_text(hover).clicked() {
                self.change(
                    item.clone(),
                    latest,
                    ItemChange::Archive(!archived),
                    super::note_or(&self.detail_fields.note, || note.into()),
                );
            }
        }
    }
}

/// The record of `item` at its version, from the server.
fn fetch(c: &crate::Client, item: &ItemRef) -> Result<Detail, String> {
    match item.kind {
        ItemKind::Highlight => c
            .highlight(&item.id, item.version)
            .map(|h| Detail::Highlight(Box::new(h))),
        ItemKind::Material => c
            .material(&item.id, item.version)
            .map(|m| Detail::Material(Box::new(m))),
    }
    .map_err(|e| describe(&e))
}

/// Why a material's curves cannot be edited, if they cannot.
fn curves_editable(m: &proto::Material) -> Result<(), String> {
    match &m.document {
        proto::MaterialDocument::Analytic(_) => Err(
            "An analytic model has no boundary curves: only ISF curves and Bézier materials do"
                .into(),
        ),
        proto::MaterialDocument::Isf(d) => match d.form {
            proto::Form::Curves | proto::Form::Bezier => Ok(()),
            _ => Err(
                "A surface fit has no boundary curves: refit it with the curves form to edit them"
                    .into(),
            ),
        },
    }
}

/// The material's errors, fit report and provenance, in plain words with the
/// symbols in tooltips.
fn material_facts(ui: &mut egui::Ui, m: &proto::Material) {
    if let Some(why) = &m.stale_import {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            format!("Needs a refit: {why} (`specula refit {}`)", m.id),
        );
    }
    ui.label(format!("form {}", m.form.as_str()));
    let tip = "Rendering error: Elog, the cosine-weighted RMS of log(1 + ρ cos θᵢ) (SPEC §10). \
               The (r, s) floor: the Elog of the best piecewise-constant function of (r, s) on \
               the floor's grid; a material can come under it where its shape follows the data \
               between grid cells. Typical error: E2, the RMS of σ. Peak error: E∞, the largest |σ error|.";
    match &m.document {
        proto::MaterialDocument::Isf(d) => {
            for e in &d.provenance.errors {
                ui.label(format!(
                    "{}: rendering error {}{}, typical {:.2e}, peak {:.2e}",
                    e.channel.name(),
                    e.elog.map_or("-".into(), crate::elog_text),
                    e.elog_floor.map_or(String::new(), |f| format!(
                        " (the (r, s) floor {})",
                        crate::elog_text(f)
                    )),
                    e.e2,
                    e.einf
                ))
                .on_hover_text(tip);
            }
            // The Lambertian base under the curves' lobes, where a channel has one.
            let bases: Vec<(proto::Channel, f64)> = d
                .channels
                .iter()
                .filter_map(|ch| {
                    let kd = ch
                        .curves
                        .as_ref()
                        .map(|c| c.diffuse_per_sr)
                        .or(ch.bezier.as_ref().map(|b| b.diffuse_per_sr))?;
                    (kd > 0.0).then_some((ch.channel, kd))
                })
                .collect();
            if !bases.is_empty() {
                let list: Vec<String> = bases
                    .iter()
                    .map(|(c, kd)| format!("{} {:.3}", c.name(), kd * std::f64::consts::PI))
                    .collect();
                ui.label(format!("diffuse base under the highlight, albedo {}", list.join(", ")))
                    .on_hover_text(
                        "A Lambertian term rho_d (albedo / pi) added to the curves' lobe in these channels",
                    );
            }
            ui.label(format!(
                "source {} ({})",
                d.provenance.source_format,
                d.provenance.source_sha256.get(..12).unwrap_or("")
            ));
        }
        proto::MaterialDocument::Analytic(d) => {
            ui.label(format!(
                "analytic {} ({})",
                d.model,
                plural(d.lobes.len(), "term", "terms")
            ));
            for e in &d.provenance.errors {
                ui.label(format!(
                    "{}: rendering error {}, typical {:.2e}, peak {:.2e}",
                    e.channel.name(),
                    e.elog.map_or("-".into(), crate::elog_text),
                    e.e2_raw,
                    e.einf_raw
                ))
                .on_hover_text(tip);
            }
        }
    }
    match &m.report {
        Some(r) => {
            ui.label(format!(
                "fit: {} coefficients in {:.1} s, stopped: {:?}",
                r.coefficients,
                r.wall_ms / 1e3,
                r.stopped_because
            ));
            if let (Some(elog), Some(floor)) = (r.elog, r.elog_floor) {
                ui.label(format!(
                    "renders {:.2}x the (r, s) floor, the error of the best function of (r, s) alone",
                    elog / floor.max(f64::MIN_POSITIVE)
                ))
                .on_hover_text(format!("Elog {elog:.4}; the (r, s) floor {floor:.4}"));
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
        Some(id) => format!("measurement {}", id.get(..12).unwrap_or(id)),
        None => "no measurement".into(),
    });
}
