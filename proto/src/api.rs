//! The service's wire types: measurements, fit requests, jobs, materials and their
//! events, as `/v1` speaks them.

use serde::{Deserialize, Serialize};

use crate::analytic::MaterialDocument;
use crate::ids::{JobId, MaterialId, MeasurementId};
use crate::material::{Basis, Form};
use crate::report::{FitReport, IterationRecord};

/// A stored measurement: its id is the SHA-256 of its bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MeasurementInfo {
    pub id: MeasurementId,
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

/// `POST /v1/fits`: an ISF fit or an analytic fit of a stored measurement. Each kind
/// holds only its own settings. On the wire it is one flat object, [`FitRequestBody`],
/// whose `kind` (default `isf`) says which; a field of the other kind is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FitRequestBody", into = "FitRequestBody")]
pub enum FitRequest {
    Isf(IsfFitRequest),
    Analytic(AnalyticFitRequest),
}

/// What every fit request says: what to fit, what to call the result, how long to try.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FitCommon {
    /// The measurement id.
    pub measurement: MeasurementId,
    /// Name of the new material [default: the measurement's name].
    pub name: Option<String>,
    pub tags: Option<Vec<String>>,
    /// Wall-clock budget of the fit, seconds (capped by the server's limit).
    pub time_budget_s: Option<f64>,
    /// Store the result as a new version of this material (fitted from the same
    /// measurement), with a note, instead of as a new material.
    pub refit: Option<MaterialId>,
}

/// The rational ISF fit (Differential Correction).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IsfFitRequest {
    pub common: FitCommon,
    /// `render` (the weighted DCA of SPEC §10, splits and form chosen by Elog) or
    /// `absolute` (the thesis's L∞) [default: render].
    pub objective: Option<String>,
    /// `curves` or `surface` [default: chosen by Elog]; never `analytic`.
    pub form: Option<Form>,
    /// Coefficient budget ("at most"): per curve for curves, in total for surface.
    pub coeffs: Option<u32>,
    pub basis: Option<Basis>,
}

/// A nonlinear least-squares fit of an analytic model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AnalyticFitRequest {
    pub common: FitCommon,
    /// `ggx`, `cook-torrance`, `blinn-phong`, `ward`, `ashikhmin-shirley`, `lafortune` or
    /// `lambert`.
    pub model: String,
    /// Specular lobes, 1 or 2 [default: 1].
    pub lobes: Option<u32>,
    /// `ngan` or `isf` [default: ngan].
    pub objective: Option<String>,
    /// Fit every channel on its own instead of one shared lobe shape.
    pub per_channel: Option<bool>,
}

impl FitRequest {
    /// The default ISF fit of `measurement`.
    pub fn isf(measurement: impl Into<MeasurementId>) -> FitRequest {
        FitRequest::Isf(IsfFitRequest {
            common: FitCommon {
                measurement: measurement.into(),
                ..FitCommon::default()
            },
            ..IsfFitRequest::default()
        })
    }

    /// A one-lobe analytic fit of `model` to `measurement`.
    pub fn analytic(measurement: impl Into<MeasurementId>, model: impl Into<String>) -> FitRequest {
        FitRequest::Analytic(AnalyticFitRequest {
            common: FitCommon {
                measurement: measurement.into(),
                ..FitCommon::default()
            },
            model: model.into(),
            ..AnalyticFitRequest::default()
        })
    }

    pub fn kind(&self) -> FitKind {
        match self {
            FitRequest::Isf(_) => FitKind::Isf,
            FitRequest::Analytic(_) => FitKind::Analytic,
        }
    }

    pub fn common(&self) -> &FitCommon {
        match self {
            FitRequest::Isf(r) => &r.common,
            FitRequest::Analytic(r) => &r.common,
        }
    }

    pub fn common_mut(&mut self) -> &mut FitCommon {
        match self {
            FitRequest::Isf(r) => &mut r.common,
            FitRequest::Analytic(r) => &mut r.common,
        }
    }
}

/// `POST /v1/fits`, and a job's `request`: an ISF fit (`kind` absent or `isf`) or an
/// analytic fit (`kind` `analytic`, with a `model`); a field of the other kind is a 400.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(as = FitRequest))]
#[serde(deny_unknown_fields)]
pub struct FitRequestBody {
    /// The measurement id.
    pub measurement: MeasurementId,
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
    /// A material fitted from this measurement: the result becomes its next version
    /// (name, description and tags kept; the version's note says it is a refit)
    /// instead of a new material. Write access to the material is needed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refit: Option<MaterialId>,
}

impl TryFrom<FitRequestBody> for FitRequest {
    type Error = String;

    /// The request of the kind `kind` names, when no field of the other kind is set.
    fn try_from(b: FitRequestBody) -> Result<FitRequest, String> {
        let common = FitCommon {
            measurement: b.measurement,
            name: b.name,
            tags: b.tags,
            time_budget_s: b.time_budget_s,
            refit: b.refit,
        };
        let first_set = |fields: &[(&'static str, bool)]| {
            fields.iter().find(|(_, set)| *set).map(|(field, _)| *field)
        };
        match b.kind.unwrap_or_default() {
            FitKind::Isf => {
                let analytic_only = [
                    ("model", b.model.is_some()),
                    ("lobes", b.lobes.is_some()),
                    ("per_channel", b.per_channel.is_some()),
                ];
                if let Some(field) = first_set(&analytic_only) {
                    return Err(format!(
                        "{field} applies to analytic fits; add \"kind\": \"analytic\""
                    ));
                }
                if b.form == Some(Form::Analytic) {
                    return Err(
                        "form analytic is not an ISF form; send \"kind\": \"analytic\" with a model"
                            .into(),
                    );
                }
                Ok(FitRequest::Isf(IsfFitRequest {
                    common,
                    objective: b.objective,
                    form: b.form,
                    coeffs: b.coeffs,
                    basis: b.basis,
                }))
            }
            FitKind::Analytic => {
                let isf_only = [
                    ("form", b.form.is_some()),
                    ("coeffs", b.coeffs.is_some()),
                    ("basis", b.basis.is_some()),
                ];
                if let Some(field) = first_set(&isf_only) {
                    return Err(format!("{field} applies to ISF fits, not to kind analytic"));
                }
                let model = b.model.ok_or_else(|| {
                    "an analytic fit needs a model (e.g. \"model\": \"ggx\")".to_string()
                })?;
                Ok(FitRequest::Analytic(AnalyticFitRequest {
                    common,
                    model,
                    lobes: b.lobes,
                    objective: b.objective,
                    per_channel: b.per_channel,
                }))
            }
        }
    }
}

impl From<FitRequest> for FitRequestBody {
    fn from(r: FitRequest) -> FitRequestBody {
        let kind = Some(r.kind());
        let (common, body) = match r {
            FitRequest::Isf(r) => (
                r.common,
                FitRequestBody {
                    objective: r.objective,
                    form: r.form,
                    coeffs: r.coeffs,
                    basis: r.basis,
                    ..FitRequestBody::default()
                },
            ),
            FitRequest::Analytic(r) => (
                r.common,
                FitRequestBody {
                    model: Some(r.model),
                    lobes: r.lobes,
                    objective: r.objective,
                    per_channel: r.per_channel,
                    ..FitRequestBody::default()
                },
            ),
        };
        FitRequestBody {
            measurement: common.measurement,
            kind,
            name: common.name,
            tags: common.tags,
            time_budget_s: common.time_budget_s,
            refit: common.refit,
            ..body
        }
    }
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
    pub id: JobId,
    pub state: JobState,
    pub measurement: MeasurementId,
    #[cfg_attr(feature = "openapi", schema(value_type = FitRequestBody))]
    pub request: FitRequest,
    #[serde(default)]
    pub progress: JobProgress,
    /// The new material's id, once `succeeded`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<MaterialId>,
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
    pub id: JobId,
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
        material: Option<MaterialId>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        error: Option<String>,
    },
}

/// A library material at one version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Material {
    pub id: MaterialId,
    pub version: u32,
    /// The newest version.
    pub latest_version: u32,
    pub name: String,
    pub description: String,
    pub tags: Vec<String>,
    pub form: Form,
    /// The measurement it was fitted to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement: Option<MeasurementId>,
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
    /// Why this material must be refitted, when it must: it was made by an import since
    /// found wrong (an RGL `.bsdf` read before import v2 took fr·cos θ_o for fr). A
    /// refit (`POST /v1/fits` with `refit`, `specula refit`) makes a corrected version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stale_import: Option<String>,
    /// The ISF coefficients (`specula-isf`) or the analytic model (`specula-analytic`).
    pub document: MaterialDocument,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<FitReport>,
}

/// A library listing entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MaterialSummary {
    pub id: MaterialId,
    pub latest_version: u32,
    pub name: String,
    pub description: String,
    pub tags: Vec<String>,
    pub form: Form,
    pub coefficients: u32,
    /// The latest version's rendering error Elog over its three channels (SPEC §10),
    /// against the measurement it was fitted to: what `sort=error` orders by, and the
    /// one figure an ISF and an analytic material share. Absent when the material has
    /// no measurement to compare with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    /// The measurement's (r, s) floor, the Elog no function of (r, s) beats; `elog /
    /// elog_floor` says how close the material comes to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog_floor: Option<f64>,
    /// Secondary, in ISF space: max over channels of E∞ (cluster medians for an ISF
    /// fit, every raw valid sample for an analytic one).
    pub einf: f64,
    #[serde(default)]
    pub shared: bool,
    /// Listed only with `?archived=true`.
    #[serde(default)]
    pub archived: bool,
    pub created_ms: i64,
    /// Why this material must be refitted (see [`Material::stale_import`]); `?stale=true`
    /// lists only these.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stale_import: Option<String>,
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

#[cfg(test)]
mod fit_request_tests {
    use super::*;

    fn parse(json: &str) -> Result<FitRequest, String> {
        serde_json::from_str(json).map_err(|e| e.to_string())
    }

    /// A request without `kind` is an ISF fit, as it always was; jobs stored before the
    /// type was an enum (no kind, nulls for the other kind's fields) read back.
    #[test]
    fn a_request_without_kind_is_an_isf_fit_and_old_stored_requests_read_back() {
        let r = parse(r#"{"measurement": "m", "coeffs": 6}"#).expect("isf");
        assert_eq!(r.kind(), FitKind::Isf);
        let FitRequest::Isf(isf) = &r else {
            panic!("{r:?}")
        };
        assert_eq!(
            (isf.common.measurement.as_str(), isf.coeffs),
            ("m", Some(6))
        );
        let stored = r#"{"measurement":"m","kind":null,"model":null,"lobes":null,
            "objective":null,"per_channel":null,"form":"curves","coeffs":8,"basis":null,
            "name":"n","tags":["a"],"time_budget_s":null}"#;
        let old = parse(stored).expect("stored");
        assert_eq!(old.common().tags.as_deref(), Some(&["a".to_string()][..]));
    }

    #[test]
    fn each_kind_round_trips_through_its_wire_form() {
        let mut analytic = FitRequest::analytic("m", "ggx");
        if let FitRequest::Analytic(a) = &mut analytic {
            a.lobes = Some(2);
            a.per_channel = Some(true);
        }
        analytic.common_mut().name = Some("gold".into());
        let mut isf = FitRequest::isf("m");
        if let FitRequest::Isf(i) = &mut isf {
            i.form = Some(Form::Surface);
            i.basis = Some(Basis::Bernstein);
        }
        for r in [analytic, isf] {
            let json = serde_json::to_string(&r).expect("serialise");
            assert!(
                json.contains(&format!(
                    "\"kind\":\"{}\"",
                    match r.kind() {
                        FitKind::Isf => "isf",
                        FitKind::Analytic => "analytic",
                    }
                )),
                "{json}"
            );
            assert_eq!(parse(&json).expect("parse back"), r);
        }
    }

    /// A field of the other kind, or an analytic fit without its model, is refused with
    /// the field named.
    #[test]
    fn fields_of_the_other_kind_are_refused_by_name() {
        for (json, field) in [
            (
                r#"{"measurement": "m", "model": "ggx"}"#,
                "model applies to analytic fits",
            ),
            (
                r#"{"measurement": "m", "lobes": 2}"#,
                "lobes applies to analytic fits",
            ),
            (
                r#"{"measurement": "m", "form": "analytic"}"#,
                "form analytic is not an ISF form",
            ),
            (
                r#"{"measurement": "m", "kind": "analytic", "model": "ggx", "coeffs": 4}"#,
                "coeffs applies to ISF fits",
            ),
            (
                r#"{"measurement": "m", "kind": "analytic", "model": "ggx", "basis": "bernstein"}"#,
                "basis applies to ISF fits",
            ),
            (
                r#"{"measurement": "m", "kind": "analytic"}"#,
                "needs a model",
            ),
            (
                r#"{"measurement": "m", "colour": "red"}"#,
                "unknown field `colour`",
            ),
        ] {
            let e = parse(json).expect_err(json);
            assert!(e.contains(field), "{json}: {e}");
        }
    }
}
