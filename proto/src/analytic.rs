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
    /// Why the best start's solver stopped.
    pub stopped_because: AnalyticStop,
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
    /// The measurement's (r, s) floor for the same samples: the Elog no function of
    /// (r, s) beats. Absent in documents written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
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

    /// The measurement's `source_format` and the reader's `conversion` note, from the
    /// provenance of either kind.
    pub fn source(&self) -> (&str, Option<&str>) {
        match self {
            MaterialDocument::Isf(m) => (
                &m.provenance.source_format,
                m.provenance.conversion.as_deref(),
            ),
            MaterialDocument::Analytic(m) => (
                &m.provenance.source_format,
                m.provenance.conversion.as_deref(),
            ),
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

    /// The material's Elog over its three channels (SPEC §10: Elog² is the mean of the
    /// channels' Elog²) and the measurement's floor the same way, from the per-channel
    /// figures the document records; `None` where a channel lacks one (a document from
    /// before Elog, or one with no measurement).
    pub fn elog(&self) -> (Option<f64>, Option<f64>) {
        let rms = |values: Vec<Option<f64>>| -> Option<f64> {
            let values: Option<Vec<f64>> = values.into_iter().collect();
            values
                .filter(|v| v.len() == 3)
                .map(|v| (v.iter().map(|e| e * e).sum::<f64>() / 3.0).sqrt())
        };
        match self {
            MaterialDocument::Isf(m) => {
                let e = &m.provenance.errors;
                (
                    rms(e.iter().map(|c| c.elog).collect()),
                    rms(e.iter().map(|c| c.elog_floor).collect()),
                )
            }
            MaterialDocument::Analytic(m) => {
                let e = &m.provenance.errors;
                (
                    rms(e.iter().map(|c| c.elog).collect()),
                    rms(e.iter().map(|c| c.elog_floor).collect()),
                )
            }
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
    pub measurement: crate::ids::MeasurementId,
    pub rows: Vec<ComparisonRow>,
    /// The ISF fit with the lowest Elog, as a material document.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_isf: Option<IsfMaterial>,
    /// The analytic fit with the lowest Elog, as a material document.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_analytic: Option<AnalyticMaterial>,
}

/// Why an analytic fit's best solver start stopped. The names are the API's (and the
/// ones stored documents hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum AnalyticStop {
    /// The steps became smaller than the solver's tolerances.
    #[serde(rename = "converged")]
    Converged,
    /// The residuals are zero: the model matches the data exactly.
    #[serde(rename = "exact")]
    Exact,
    /// The gradient is orthogonal to the residuals: a stationary point.
    #[serde(rename = "converged (gradient orthogonal)")]
    GradientOrthogonal,
    /// The cap on residual evaluations was reached; the best parameters are kept.
    #[serde(rename = "evaluation cap")]
    EvaluationCap,
    /// The fit was cancelled; the best start so far is kept.
    #[serde(rename = "cancelled")]
    Cancelled,
    /// Any other stop of the solver (no improvement possible within the tolerances, a
    /// numerical failure).
    #[serde(rename = "other", other)]
    Other,
}

impl AnalyticStop {
    /// The name the API uses.
    pub fn as_str(self) -> &'static str {
        match self {
            AnalyticStop::Converged => "converged",
            AnalyticStop::Exact => "exact",
            AnalyticStop::GradientOrthogonal => "converged (gradient orthogonal)",
            AnalyticStop::EvaluationCap => "evaluation cap",
            AnalyticStop::Cancelled => "cancelled",
            AnalyticStop::Other => "other",
        }
    }

    /// True when the stop means a (local) optimum was reached.
    pub fn is_converged(self) -> bool {
        matches!(
            self,
            AnalyticStop::Converged | AnalyticStop::Exact | AnalyticStop::GradientOrthogonal
        )
    }
}

impl std::fmt::Display for AnalyticStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::AnalyticStop;

    #[test]
    fn analytic_stops_read_what_stored_documents_hold() {
        // The names fits wrote before the enum existed, and any other solver stop
        // (they were its lowercase debug form), read back; each variant round-trips.
        for (text, stop) in [
            ("converged", AnalyticStop::Converged),
            ("exact", AnalyticStop::Exact),
            (
                "converged (gradient orthogonal)",
                AnalyticStop::GradientOrthogonal,
            ),
            ("evaluation cap", AnalyticStop::EvaluationCap),
            ("cancelled", AnalyticStop::Cancelled),
            ("noimprovementpossible(\"gtol\")", AnalyticStop::Other),
        ] {
            let read: AnalyticStop = serde_json::from_value(serde_json::json!(text)).expect(text);
            assert_eq!(read, stop, "{text}");
            let written = serde_json::to_value(stop).expect("write");
            assert_eq!(written, serde_json::json!(stop.as_str()));
            assert_eq!(stop.to_string(), stop.as_str());
        }
    }
}
