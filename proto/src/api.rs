//! The service's wire types: measurements, fit requests, jobs, materials and their
//! events, as `/v1` speaks them.

use serde::{Deserialize, Serialize};

use crate::analytic::MaterialDocument;
use crate::material::{Basis, Form};
use crate::report::{FitReport, IterationRecord};

/// A stored measurement: its id is the SHA-256 of its bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MeasurementInfo {
    pub id: String,
    /// `merl_binary` or `text_samples`.
    pub format: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub bytes: u64,
    pub summary: MeasurementSummary,
    /// Milliseconds since the Unix epoch.
    pub created_ms: i64,
}

/// What a measurement holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MeasurementSummary {
    pub samples: u64,
    /// Valid (measured, above the horizon) samples per channel.
    pub valid: [u64; 3],
    /// Largest BRDF value per channel, sr⁻¹.
    pub brdf_max: [f64; 3],
}

/// `POST /v1/fits`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FitRequest {
    /// The measurement id.
    pub measurement: String,
    /// `isf` (the rational fit) or `analytic` [default: isf].
    #[serde(default)]
    pub kind: Option<FitKind>,
    /// Analytic fits: `ggx`, `cook-torrance`, `blinn-phong`, `ward`, `ashikhmin-shirley`,
    /// `lafortune` or `lambert`.
    #[serde(default)]
    pub model: Option<String>,
    /// Analytic fits: specular lobes, 1 or 2 [default: 1].
    #[serde(default)]
    pub lobes: Option<u32>,
    /// Analytic fits: `ngan` or `isf` [default: ngan]. ISF fits: `render` (the weighted
    /// DCA of SPEC §10, splits and form chosen by Elog) or `absolute` (the thesis's L∞)
    /// [default: render].
    #[serde(default)]
    pub objective: Option<String>,
    /// Analytic fits: fit every channel on its own instead of one shared lobe shape.
    #[serde(default)]
    pub per_channel: Option<bool>,
    #[serde(default)]
    pub form: Option<Form>,
    /// Coefficient budget ("at most"): per curve for curves, in total for surface.
    #[serde(default)]
    pub coeffs: Option<u32>,
    #[serde(default)]
    pub basis: Option<Basis>,
    /// Name of the new material [default: the measurement's name].
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub tags: Option<Vec<String>>,
    /// Wall-clock budget of the fit, seconds (capped by the server's limit).
    #[serde(default)]
    pub time_budget_s: Option<f64>,
}

/// Which fit a job runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum FitKind {
    /// The rational ISF fit (Differential Correction).
    #[default]
    Isf,
    /// A nonlinear least-squares fit of an analytic model.
    Analytic,
}

/// The states of a job. These names are part of the API contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobState {
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }
    pub fn parse(s: &str) -> Option<JobState> {
        [
            JobState::Queued,
            JobState::Running,
            JobState::Succeeded,
            JobState::Failed,
            JobState::Cancelled,
        ]
        .into_iter()
        .find(|st| st.as_str() == s)
    }
    /// True once the job can no longer change.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            JobState::Succeeded | JobState::Failed | JobState::Cancelled
        )
    }
}

/// How far a running fit is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct JobProgress {
    /// DCA iterations seen so far, over every degree split and channel.
    pub iterations: u64,
    /// δ of the latest iteration (relative to the fitted part's maximum).
    pub last_delta: f64,
    pub elapsed_ms: f64,
}

/// A fit job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Job {
    pub id: String,
    pub state: JobState,
    pub measurement: String,
    pub request: FitRequest,
    #[serde(default)]
    pub progress: JobProgress,
    /// The new material's id, once `succeeded`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    /// Why it failed or was cancelled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The owning team (absent in single-team mode).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<String>,
    pub created_ms: i64,
    pub updated_ms: i64,
    /// The worker that runs or ran it (absent while it waits for its first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worker: Option<String>,
}

/// `POST /v1/fits` answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct JobCreated {
    pub id: String,
    pub state: JobState,
}

/// One server-sent event of `GET /v1/jobs/{id}/events` (`event:` is the variant name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum JobEvent {
    /// One DCA iteration of one degree split.
    Iteration {
        channel: usize,
        part: String,
        degrees: [u32; 2],
        record: IterationRecord,
    },
    /// One solver start of an analytic fit finished.
    AnalyticStart {
        /// The channels fitted together, e.g. `rgb` or `g`.
        channels: String,
        start: u32,
        /// ½‖residuals‖² of the start's result.
        cost: f64,
        evaluations: u64,
        elapsed_ms: f64,
    },
    /// The job changed state (the last event has a final state).
    State {
        state: JobState,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        material: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        error: Option<String>,
    },
}

/// A library material at one version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Material {
    pub id: String,
    pub version: u32,
    /// The newest version.
    pub latest_version: u32,
    pub name: String,
    pub description: String,
    pub tags: Vec<String>,
    pub form: Form,
    /// The measurement it was fitted to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement: Option<String>,
    /// The owning team (absent: created without authentication, visible to all).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<String>,
    /// Visible to every team, not only the owner.
    #[serde(default)]
    pub shared: bool,
    /// Archived: left out of the library list (`?archived=true` lists it), still read,
    /// rendered and exported by id, so that nothing that names it breaks.
    #[serde(default)]
    pub archived: bool,
    pub created_ms: i64,
    /// What this version was saved for, as its author wrote it ("" when none was given).
    #[serde(default)]
    pub note: String,
    /// The ISF coefficients (`specula-isf`) or the analytic model (`specula-analytic`).
    pub document: MaterialDocument,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<FitReport>,
}

/// A library listing entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MaterialSummary {
    pub id: String,
    pub latest_version: u32,
    pub name: String,
    pub description: String,
    pub tags: Vec<String>,
    pub form: Form,
    pub coefficients: u32,
    /// max over channels of E∞ (cluster medians).
    pub einf: f64,
    #[serde(default)]
    pub shared: bool,
    /// Listed only with `?archived=true`.
    #[serde(default)]
    pub archived: bool,
    pub created_ms: i64,
}

/// `PATCH /v1/materials/{id}`: every given field replaces the current one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct MaterialPatch {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
    #[serde(default)]
    pub tags: Option<Vec<String>>,
    /// Share with every team (owner only).
    #[serde(default)]
    pub shared: Option<bool>,
    /// Archive (true) or restore (false), owner only: an archived material leaves the
    /// library list but stays readable by id. Recorded as a version, like every change.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub archived: Option<bool>,
    /// A new document for the new version: an edited material (e.g. Bézier curves
    /// from the Studio's curve editor, or a refit of them). Validated like a file; when
    /// the material has a measurement, its errors are recomputed against it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub document: Option<MaterialDocument>,
    /// With `document`: the version the edit started from. The patch is refused (409)
    /// when the material has moved on since.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_version: Option<u32>,
    /// Revert: the new version's document and fit report are those of this earlier
    /// version (name, description and tags stay, or change as given). Not with
    /// `document`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revert_to: Option<u32>,
    /// A note on the new version: what the change is for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A team of a shared server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Team {
    pub id: String,
    pub name: String,
}
