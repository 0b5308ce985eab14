//! The analytic material document (`specula-analytic`, version 1): an engine's own model
//! (GGX, Cook–Torrance, Blinn–Phong, Ward, Ashikhmin–Shirley, Lambert) with fitted
//! parameters by their conventional names, and how well it fits the measurement in the
//! same ISF-space metrics an ISF fit reports. `docs/analytic-format.md` gives the exact
//! formula of every model, so a third party can evaluate it without our code.
//!
//! A library material holds either document ([`MaterialDocument`]); both carry a
//! `format` field that says which.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::material::{Channel, Form, IsfMaterial};

/// The `format` field every analytic material carries.
pub const ANALYTIC_FORMAT: &str = "specula-analytic";
/// The current version of the analytic material document.
pub const ANALYTIC_VERSION: u32 = 1;

/// ρ(l, v) = Σ over `lobes` of `model` with that lobe's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AnalyticMaterial {
    /// Always [`ANALYTIC_FORMAT`].
    pub format: String,
    /// Always [`ANALYTIC_VERSION`] for this layout.
    pub version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `lambert`, `blinn-phong`, `cook-torrance`, `ggx`, `ward`, `ashikhmin-shirley` or
    /// `lafortune`.
    pub model: String,
    /// The summed terms, each with exactly the parameters `model` takes: `kd`, `ks`
    /// (`rd`, `rs` for Ashikhmin–Shirley) as r, g, b; `alpha` (GGX, Ward),
    /// `roughness` (Cook–Torrance's Beckmann m), `exponent` (Blinn–Phong,
    /// Ashikhmin–Shirley, Lafortune) and `f0` (Schlick) as numbers; Lafortune terms
    /// hold `kd`, `weight` (r, g, b), `c_xy`, `c_z` and `exponent`, one lobe each. The first term carries the
    /// diffuse albedo; a second lobe, or a channel fitted on its own, is another term.
    pub lobes: Vec<BTreeMap<String, ParamValue>>,
    pub provenance: AnalyticProvenance,
}

/// One parameter: a number, or an r, g, b triple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum ParamValue {
    Scalar(f64),
    Rgb([f64; 3]),
}

/// Where an analytic material came from, how it was fitted and how well it fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AnalyticProvenance {
    /// SHA-256 of the measurement file's bytes, lowercase hex.
    pub source_sha256: String,
    pub source_format: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conversion: Option<String>,
    pub settings: AnalyticSettings,
    /// ISF-space errors over every raw valid sample (SPEC §7), per channel.
    pub errors: Vec<RawChannelErrors>,
    /// Free parameters of the fit.
    pub parameters: u32,
    /// Solver starts tried, and residual evaluations over all of them.
    pub starts: u32,
    pub evaluations: u64,
    pub wall_ms: f64,
    /// Why the best start's solver stopped (`converged`, `evaluation cap`, `cancelled`, …).
    pub stopped_because: String,
    pub generator: String,
}

/// The settings an analytic fit ran with: enough to rerun it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AnalyticSettings {
    /// Specular lobes, 1 or 2.
    pub lobes: u32,
    /// One lobe shape for r, g, b (RGB albedos), or every channel fitted on its own.
    pub shared_lobe: bool,
    /// `ngan` (cosine-weighted ρ, θ beyond 80° dropped) or `isf` (σ).
    pub objective: String,
    /// Samples the solver used (a deterministic subsample).
    pub max_samples: u64,
    pub time_budget_s: f64,
}

/// ISF-space errors of one channel over every raw valid sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RawChannelErrors {
    pub channel: Channel,
    pub e2_raw: f64,
    pub einf_raw: f64,
    /// The rendering error Elog over the raw valid samples below 80° (SPEC §10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
}

/// The document of a library material: an ISF fit or an analytic model. Each carries
/// its own `format` field (`specula-isf` or `specula-analytic`), which tells them apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum MaterialDocument {
    Isf(Box<IsfMaterial>),
    Analytic(Box<AnalyticMaterial>),
}

impl MaterialDocument {
    /// The form listings and filters use: the ISF form, or [`Form::Analytic`].
    pub fn form(&self) -> Form {
        match self {
            MaterialDocument::Isf(m) => m.form,
            MaterialDocument::Analytic(_) => Form::Analytic,
        }
    }

    pub fn name(&self) -> Option<&str> {
        match self {
            MaterialDocument::Isf(m) => m.name.as_deref(),
            MaterialDocument::Analytic(m) => m.name.as_deref(),
        }
    }

    /// The ISF document, if this is one.
    pub fn isf(&self) -> Option<&IsfMaterial> {
        match self {
            MaterialDocument::Isf(m) => Some(m),
            MaterialDocument::Analytic(_) => None,
        }
    }

    /// Largest E∞ over channels, over every raw valid sample (both kinds report it).
    pub fn einf_raw(&self) -> f64 {
        match self {
            MaterialDocument::Isf(m) => m
                .provenance
                .errors
                .iter()
                .map(|e| e.einf_raw)
                .fold(0.0, f64::max),
            MaterialDocument::Analytic(m) => m
                .provenance
                .errors
                .iter()
                .map(|e| e.einf_raw)
                .fold(0.0, f64::max),
        }
    }

    /// SHA-256 of the measurement it was fitted to.
    pub fn source_sha256(&self) -> &str {
        match self {
            MaterialDocument::Isf(m) => &m.provenance.source_sha256,
            MaterialDocument::Analytic(m) => &m.provenance.source_sha256,
        }
    }
}

impl From<IsfMaterial> for MaterialDocument {
    fn from(m: IsfMaterial) -> Self {
        MaterialDocument::Isf(Box::new(m))
    }
}

impl From<AnalyticMaterial> for MaterialDocument {
    fn from(m: AnalyticMaterial) -> Self {
        MaterialDocument::Analytic(Box::new(m))
    }
}

/// One row of a comparison of fits on the same measurement (`specula compare`,
/// `GET /v1/measurements/{id}/comparison`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ComparisonRow {
    /// e.g. `isf curves 8`, `ggx`, `ggx x2`.
    pub method: String,
    /// `isf` or `analytic`.
    pub kind: String,
    /// Coefficients (ISF) or free parameters (analytic).
    pub coefficients: u32,
    /// Mean over r, g, b of E₂ over every raw valid sample (ISF space).
    pub e2: f64,
    /// Mean over r, g, b of E∞ over every raw valid sample.
    pub einf: f64,
    pub wall_ms: f64,
    /// The rendering error Elog over the raw valid samples below 80° (SPEC §10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    /// The measurement's (r, s) floor: the Elog no ISF beats at that resolution.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
}

/// A comparison of fits on one measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Comparison {
    pub measurement: String,
    pub rows: Vec<ComparisonRow>,
    /// The ISF fit with the lowest Elog, as a material document.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_isf: Option<IsfMaterial>,
    /// The analytic fit with the lowest Elog, as a material document.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_analytic: Option<AnalyticMaterial>,
}
