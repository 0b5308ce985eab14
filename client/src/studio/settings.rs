//! What the Studio remembers between sessions, and where it keeps it: a JSON file
//! written atomically, loaded at start and saved when something changed.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::Studio;
use super::viewer::ViewSettings;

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

impl Studio {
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
}
