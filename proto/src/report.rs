//! The fit report: what a fit achieved (SPEC §7 errors), what it cost (wall time per
//! stage, DCA iterations) and why it stopped. The CLI prints it (`specula fit --json`)
//! and the service will stream and store it.

use serde::{Deserialize, Serialize};

use crate::material::{Basis, Channel, Form};

/// Why a DCA run, a channel or a whole fit stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The LP optimum reached −tol·δ: no further improvement is possible (L∞ optimum).
    Converged,
    /// The data are matched exactly (δ = 0, e.g. an all-zero channel).
    Exact,
    /// An LP step did not lower δ (solver tolerance reached); the best iterate is kept.
    NoImprovement,
    /// The iteration cap was hit; the best iterate is kept.
    IterationCap,
    /// The time budget ran out; the best iterate is kept.
    TimeBudget,
    /// An observer asked to stop (a cancelled job); the best iterate is kept.
    Cancelled,
}

impl StopReason {
    /// True when the stop means the optimum was reached.
    pub fn is_converged(self) -> bool {
        matches!(self, StopReason::Converged | StopReason::Exact)
    }
}

/// One DCA iteration, as reported to observers and stored in the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct IterationRecord {
    pub iteration: u32,
    /// L∞ error of the iterate, in units of the channel's max σ.
    pub delta: f64,
    /// The LP optimum z of the step that produced it (0 for the start).
    pub lp_value: f64,
    /// Milliseconds since this DCA run started.
    pub elapsed_ms: f64,
}

/// Numerator/denominator degrees of a rational.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DegreePair {
    pub numerator: u32,
    pub denominator: u32,
}

/// Degrees of a channel's model: `surface` for the surface form, `r_curve`/`s_curve` for curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelDegrees {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<DegreePair>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_curve: Option<DegreePair>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s_curve: Option<DegreePair>,
}

/// The per-curve relative L∞ of a curves-form channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CurveErrors {
    pub r_curve: f64,
    pub s_curve: f64,
}

/// The report of one channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChannelReport {
    pub channel: Channel,
    /// E₂ over cluster medians (SPEC §7).
    pub e2: f64,
    /// E∞ over cluster medians.
    pub einf: f64,
    /// E₂ over every raw valid sample.
    pub e2_raw: f64,
    /// E∞ over every raw valid sample.
    pub einf_raw: f64,
    /// max |σ − σ̂| / max σ over the cluster medians.
    pub relative_linf: f64,
    /// The rendering error Elog of this channel over the raw valid samples below 80°
    /// (SPEC §10), and the (r, s) floor of the measurement for the same samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
    /// Set for the curves form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curve_linf: Option<CurveErrors>,
    pub degrees: ChannelDegrees,
    /// Coefficients of this channel's model.
    pub coefficients: u32,
    /// DCA iterations of the chosen model (both curves summed for the curves form).
    pub iterations: u32,
    pub stopped_because: StopReason,
    /// δ history of the chosen model (the s-curve's, then the r-curve's, for curves).
    pub delta_history: Vec<IterationRecord>,
    /// Degree splits fitted for this channel, and how many of them failed validation.
    pub candidates_fitted: u32,
    pub candidates_rejected: u32,
    /// Why candidates were rejected (the first few), e.g. a pole left after refinement.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejections: Vec<String>,
    /// κ of each curve's homographic map (1 = identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<CurveKappa>,
}

/// κ of the two curves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CurveKappa {
    pub r_curve: f64,
    pub s_curve: f64,
}

/// Wall time per stage, in milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StageTimes {
    pub project_ms: f64,
    pub cluster_ms: f64,
    pub fit_ms: f64,
    pub select_ms: f64,
    /// The log-polynomial correction over the chosen form (0 when it was not tried).
    #[serde(default)]
    pub correct_ms: f64,
    pub report_ms: f64,
}

/// Statistics of the clustered ISF data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ClusterSummary {
    /// Clusters per channel (they differ when validity differs per channel).
    pub clusters: [u64; 3],
    pub r_axis: [u64; 3],
    pub s_axis: [u64; 3],
    pub valid_samples: [u64; 3],
    /// Median over clusters of each cluster's median absolute deviation, relative to max σ.
    pub median_spread: [f64; 3],
}

/// The whole report of a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FitReport {
    pub form: Form,
    pub basis: Basis,
    /// Total coefficients over the three channels.
    pub coefficients: u32,
    /// Wall time of the fit (projection to validated material), in milliseconds.
    pub wall_ms: f64,
    /// `converged` when every channel converged, otherwise the first channel's other reason.
    pub stopped_because: StopReason,
    pub channels: Vec<ChannelReport>,
    pub stages: StageTimes,
    pub clusters: ClusterSummary,
    pub lp_backend: String,
    pub lp_solves: u64,
    /// Elog over all three channels (SPEC §10), and the measurement's (r, s) floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
    /// `render` or `absolute` (see `FitSettings::objective`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objective: Option<String>,
    /// Why the form differs from the one asked for, or which forms were compared:
    /// e.g. a fallback to the surface form for a channel with σ(0, 0) = 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form_note: Option<String>,
}
