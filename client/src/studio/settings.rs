//! What the Studio remembers between sessions, and where it keeps it: a JSON file
//! written atomically, loaded at start and saved when something changed.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::Studio;
use super::viewer::ViewSettings;

/// The library's form filter. Saved as the name the filter shows: `""` (any), a form's
/// wire name, or `highlight`; a name this build does not know reads as any.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(from = "String", into = "String")]
pub enum FormFilter {
    #[default]
    Any,
    Form(proto::Form),
    Highlight,
}

impl FormFilter {
    /// Every filter, in the order the combo box lists them.
    pub fn all() -> impl Iterator<Item = FormFilter> {
        std::iter::once(FormFilter::Any)
            .chain(proto::Form::ALL.into_iter().map(FormFilter::Form))
            .chain(std::iter::once(FormFilter::Highlight))
    }

    /// What the combo box shows.
    pub fn label(self) -> &'static str {
        match self {
            FormFilter::Any => "any",
            FormFilter::Form(f) => f.as_str(),
            FormFilter::Highlight => "highlight",
        }
    }

    /// Whether a material of form `form` passes.
    pub fn keeps_material(self, form: proto::Form) -> bool {
        matches!(self, FormFilter::Any) || self == FormFilter::Form(form)
    }

    /// Whether highlight assets pass.
    pub fn keeps_highlights(self) -> bool {
        matches!(self, FormFilter::Any | FormFilter::Highlight)
    }
}

impl From<String> for FormFilter {
    fn from(name: String) -> FormFilter {
        match name.as_str() {
            "highlight" => FormFilter::Highlight,
            other => proto::Form::parse(other).map_or(FormFilter::Any, FormFilter::Form),
        }
    }
}

impl From<FormFilter> for String {
    fn from(f: FormFilter) -> String {
        match f {
            FormFilter::Any => String::new(),
            other => other.label().to_string(),
        }
    }
}

/// The library grid's order. Materials come first, in this order, then highlights
/// (newest first, or by name with [`GridSort::Name`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GridSort {
    /// Newest first, as the server lists them.
    #[default]
    Newest,
    Name,
    /// By Elog (SPEC §10), lowest first: the material that renders closest to its
    /// measurement leads; materials with no measurement to compare with go last.
    Error,
}

impl GridSort {
    pub const ALL: [GridSort; 3] = [GridSort::Newest, GridSort::Name, GridSort::Error];

    /// What the combo box shows.
    pub fn label(self) -> &'static str {
        match self {
            GridSort::Newest => "newest",
            GridSort::Name => "name",
            GridSort::Error => "error (Elog)",
        }
    }
}

/// What the Studio remembers between sessions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Settings {
    pub search: String,
    pub tag: String,
    pub form: FormFilter,
    pub sort: GridSort,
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
            form: FormFilter::Any,
            sort: GridSort::Newest,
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

impl Studio {
    /// The settings as they are now.
    pub fn settings(&self) -> Settings {
        Settings {
            search: self.search.clone(),
            tag: self.tag.clone(),
            form: self.form,
            sort: self.sort,
            fit_model: self.fit_model.clone(),
            fit_coeffs: self.fit_coeffs,
            view: self.viewer.settings.clone(),
            brush_radius: self.brush_radius,
        }
    }

    pub fn apply_settings(&mut self, s: &Settings) {
        self.search = s.search.clone();
        self.tag = s.tag.clone();
        self.form = s.form;
        self.sort = s.sort;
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The filter saves as the name it shows, so settings files written when it was a
    /// string still load; a name this build does not know reads as "any".
    #[test]
    fn the_form_filter_round_trips_through_its_saved_name() {
        for f in FormFilter::all() {
            let json = serde_json::to_string(&f).expect("serialise");
            assert_eq!(serde_json::from_str::<FormFilter>(&json).expect("parse"), f);
        }
        let old: Settings = serde_json::from_str(r#"{"form": "surface"}"#).expect("old file");
        assert_eq!(old.form, FormFilter::Form(proto::Form::Surface));
        let any: Settings = serde_json::from_str(r#"{"form": ""}"#).expect("empty");
        assert_eq!(any.form, FormFilter::Any);
        let unknown: Settings = serde_json::from_str(r#"{"form": "voxels"}"#).expect("unknown");
        assert_eq!(unknown.form, FormFilter::Any);
        assert!(FormFilter::Highlight.keeps_highlights());
        assert!(!FormFilter::Highlight.keeps_material(proto::Form::Curves));
        assert!(FormFilter::Form(proto::Form::Curves).keeps_material(proto::Form::Curves));
        assert!(!FormFilter::Form(proto::Form::Curves).keeps_material(proto::Form::Surface));
    }
}
