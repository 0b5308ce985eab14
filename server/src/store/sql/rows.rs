//! Rows to values and values to rows: the JSON columns (written only if they read
//! back as the same value) and the job and material rows.

use proto::{FitRequest, Job, JobProgress, JobState, Material};
use sqlx::Row;
use sqlx::any::AnyRow;

use super::super::{StoreError, StoreResult};
use super::SqlStore;

pub(super) fn corrupt(what: &str, e: impl std::fmt::Display) -> StoreError {
    StoreError::Corrupt {
        what: what.into(),
        message: e.to_string(),
    }
}

pub(super) fn json<T: serde::de::DeserializeOwned>(what: &str, text: &str) -> StoreResult<T> {
    serde_json::from_str(text).map_err(|e| corrupt(what, e))
}

/// `value` as the JSON that is stored, only if it reads back as the same value: JSON
/// has no NaN or ∞ (serde writes `null`), and a row that cannot be read back would
/// break every read of it.
pub(super) fn encode<T: serde::Serialize + serde::de::DeserializeOwned>(
    what: &str,
    value: &T,
) -> StoreResult<String> {
    let invalid = |message: String| StoreError::Invalid {
        what: what.into(),
        message,
    };
    let text = serde_json::to_string(value).map_err(|e| invalid(e.to_string()))?;
    let back: T = serde_json::from_str(&text).map_err(|e| {
        invalid(format!(
            "it does not read back ({e}); a non-finite number is the usual cause"
        ))
    })?;
    let again = serde_json::to_string(&back).map_err(|e| invalid(e.to_string()))?;
    if again != text {
        return Err(invalid(
            "it does not read back as the same value (a non-finite number?)".into(),
        ));
    }
    Ok(text)
}

impl SqlStore {
    pub(super) fn job_from_row(row: &AnyRow) -> StoreResult<Job> {
        let state: String = row.try_get("state")?;
        let progress: String = row.try_get("progress")?;
        let request: String = row.try_get("request")?;
        Ok(Job {
            id: row.try_get::<String, _>("id")?.into(),
            state: JobState::parse(&state).ok_or_else(|| corrupt("job state", &state))?,
            measurement: row.try_get::<String, _>("measurement_id")?.into(),
            request: json::<FitRequest>("job request", &request)?,
            progress: json::<JobProgress>("job progress", &progress).unwrap_or_default(),
            material: row
                .try_get::<Option<String>, _>("material_id")?
                .map(Into::into),
            error: row.try_get("error")?,
            team: row.try_get("team_id")?,
            created_ms: row.try_get("created_ms")?,
            updated_ms: row.try_get("updated_ms")?,
            worker: row.try_get("worker_id")?,
        })
    }

    pub(super) fn material_from_row(row: &AnyRow) -> StoreResult<Material> {
        let tags: String = row.try_get("tags")?;
        let document: String = row.try_get("document")?;
        let document: proto::MaterialDocument = json("material document", &document)?;
        let report: Option<String> = row.try_get("report")?;
        let version: i64 = row.try_get("version")?;
        let latest: i64 = row.try_get("latest_version")?;
        let (source_format, conversion) = document.source();
        let stale_import = brdf::measured::stale_import(source_format, conversion);
        Ok(Material {
            id: row.try_get::<String, _>("id")?.into(),
            version: version as u32,
            latest_version: latest as u32,
            name: row.try_get("name")?,
            description: row.try_get("description")?,
            tags: json("material tags", &tags)?,
            // Each version's own form: an edit can turn curves into Bézier curves.
            form: document.form(),
            measurement: row
                .try_get::<Option<String>, _>("measurement_id")?
                .map(Into::into),
            team: row.try_get("team_id")?,
            shared: row.try_get::<i64, _>("shared")? != 0,
            archived: row.try_get::<i64, _>("archived")? != 0,
            created_ms: row.try_get("created_ms")?,
            note: row.try_get("note")?,
            stale_import,
            document,
            report: report.map(|r| json("material report", &r)).transpose()?,
        })
    }
}
