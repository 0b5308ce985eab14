//! `/v1/measurements`: upload (raw body or multipart, streamed to a staging file while
//! hashed, validated, then stored under its SHA-256), metadata, and the bytes back.
//! **A malformed upload leaves nothing behind**: the staging file is removed on every
//! error path, and the store only ever sees validated files.

use std::path::{Path as FsPath, PathBuf};

use axum::body::Body;
use axum::extract::{FromRequest, Multipart, Path, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::{Stream, StreamExt};
use proto::{MeasurementInfo, MeasurementSummary};
use sha2::{Digest, Sha256};
use tokio::io::AsyncWriteExt;

use super::query::{Checked, UploadQuery};
use super::{AppState, Caller, etag_matches, json_with_etag, with_etag};
use crate::config::Config;
use crate::error::AppError;
use crate::store::now_ms;

pub fn upload_router(config: &Config) -> Router<AppState> {
    // Multipart framing adds a little on top of the file itself.
    let limit = usize::try_from(config.max_upload_bytes)
        .unwrap_or(usize::MAX)
        .saturating_add(64 * 1024);
    Router::new()
        .route("/v1/measurements", post(upload))
        .layer(axum::extract::DefaultBodyLimit::max(limit))
}

pub fn read_router() -> Router<AppState> {
    Router::new()
        .route("/v1/measurements/{id}", get(read))
        .route("/v1/measurements/{id}/data", get(data))
}

/// Removes a staging file unless it was moved into the store.
struct Staged(PathBuf);

impl Drop for Staged {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[utoipa::path(post, operation_id = "upload_measurement", path = "/v1/measurements", tag = "measurements",
    params(("name" = Option<String>, Query, description = "Display name of the measurement")),
    request_body(content = Vec<u8>, content_type = "application/octet-stream",
        description = "A MERL .binary file or text samples (or multipart/form-data with a `file` field)"),
    responses((status = 201, description = "Stored", body = MeasurementInfo),
        (status = 200, description = "Already stored (same SHA-256)", body = MeasurementInfo),
        (status = 400, description = "Invalid measurement", body = proto::Problem, content_type = "application/problem+json"), (status = 401, description = "Authentication required", body = proto::Problem, content_type = "application/problem+json"), (status = 403, description = "Read-only token", body = proto::Problem, content_type = "application/problem+json"), (status = 413, description = "Too large", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn upload(
    State(state): State<AppState>,
    caller: Caller,
    Checked(q): Checked<UploadQuery>,
    request: Request,
) -> Result<Response, AppError> {
    caller.require_write()?;
    // The name becomes a fit's default material name: the same rule, before any byte.
    if let Some(name) = &q.name {
        super::limits::check_name("name", name)?;
    }
    let limit = state.config.max_upload_bytes;
    let min_rate = state.config.min_upload_bytes_per_s;
    let staged = Staged(
        state
            .store
            .staging_dir()
            .join(format!("upload-{}", crate::store::new_id())),
    );
    let is_multipart = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"));
    let (digest, bytes, file_name) = if is_multipart {
        let mut multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| AppError::BadRequest(format!("multipart: {}", e.body_text())))?;
        let mut found = None;
        while let Some(field) = multipart
            .next_field()
            .await
            .map_err(|e| AppError::BadRequest(format!("multipart: {e}")))?
        {
            if field.name() == Some("file") || field.file_name().is_some() {
                let name = field.file_name().map(str::to_string);
                let stream =
                    field.map(|chunk| chunk.map_err(|e| std::io::Error::other(e.to_string())));
                let (digest, bytes) = stream_to_file(stream, &staged.0, limit, min_rate).await?;
                found = Some((digest, bytes, name));
                break;
            }
        }
        found.ok_or_else(|| {
            AppError::BadRequest("multipart: no field named \"file\" (or with a file name)".into())
        })?
    } else {
        let stream = Body::into_data_stream(request.into_body())
            .map(|chunk| chunk.map_err(|e| std::io::Error::other(e.to_string())));
        let (digest, bytes) = stream_to_file(stream, &staged.0, limit, min_rate).await?;
        (digest, bytes, None)
    };
    if bytes == 0 {
        return Err(AppError::BadMeasurement(brdf::BrdfError::Empty(
            "the upload is empty".into(),
        )));
    }
    let path = staged.0.clone();
    let (format, summary) = tokio::task::spawn_blocking(move || summarise(&path))
        .await
        .map_err(|e| AppError::Internal(format!("validation task: {e}")))??;
    let info = MeasurementInfo {
        id: digest.into(),
        format,
        // A multipart file name that breaks the name rule is not kept as one.
        name: q
            .name
            .or(file_name.filter(|n| super::limits::check_name("name", n).is_ok())),
        bytes,
        summary,
        created_ms: now_ms(),
    };
    let (info, created) = state
        .store
        .put_measurement(info, &staged.0, caller.team.clone())
        .await?;
    let status = if created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, Json(info)).into_response())
}

/// Time an upload gets before its average rate must pass the floor.
const UPLOAD_GRACE: std::time::Duration = std::time::Duration::from_secs(10);

/// Writes a byte stream to `path` (created 0600, fsynced), hashing as it goes; refuses
/// past `limit` bytes, or when the average rate falls below `min_rate` bytes/s.
async fn stream_to_file(
    mut stream: impl Stream<Item = std::io::Result<axum::body::Bytes>> + Unpin,
    path: &FsPath,
    limit: u64,
    min_rate: u64,
) -> Result<(String, u64), AppError> {
    let io = |e: std::io::Error| AppError::Internal(format!("staging the upload: {e}"));
    let mut options = tokio::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    options.mode(0o600);
    let mut file = options.open(path).await.map_err(io)?;
    let mut hasher = Sha256::new();
    let mut bytes = 0u64;
    // The body-rate floor: after a grace period the average rate must stay above
    // `min_rate` bytes/s, so slow clients cannot hold upload slots for ever. The next
    // chunk is awaited until the moment the average would fall below the floor.
    let started = tokio::time::Instant::now();
    let min_rate = min_rate.max(1);
    loop {
        let deadline = started
            + UPLOAD_GRACE
            + std::time::Duration::from_secs_f64(bytes as f64 / min_rate as f64);
        let Ok(next) = tokio::time::timeout_at(deadline, stream.next()).await else {
            return Err(AppError::SlowUpload {
                min_bytes_per_s: min_rate,
                received: bytes,
            });
        };
        let Some(chunk) = next else { break };
        let chunk = chunk.map_err(|e| {
            if e.to_string().contains("length limit") {
                AppError::TooLarge { limit }
            } else {
                AppError::BadRequest(format!("reading the upload: {e}"))
            }
        })?;
        bytes += chunk.len() as u64;
        if bytes > limit {
            return Err(AppError::TooLarge { limit });
        }
        hasher.update(&chunk);
        file.write_all(&chunk).await.map_err(io)?;
    }
    file.sync_all().await.map_err(io)?;
    let digest = crate::digest::hex(&hasher.finalize());
    Ok((digest, bytes))
}

/// Parses and validates the staged file: its format and what it holds.
fn summarise(path: &FsPath) -> Result<(String, MeasurementSummary), AppError> {
    let file = std::fs::File::open(path)
        .map_err(|e| AppError::Internal(format!("reading the staged upload: {e}")))?;
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut std::io::BufReader::new(file), &mut bytes)
        .map_err(|e| AppError::Internal(format!("reading the staged upload: {e}")))?;
    let m = brdf::measured::read(&bytes, Default::default()).map_err(AppError::BadMeasurement)?;
    Ok((m.format.name().to_string(), summary_of(&m.data)?))
}

/// What a measurement holds; a channel with no valid sample is an error.
pub(crate) fn summary_of(m: &brdf::Measurement) -> Result<MeasurementSummary, AppError> {
    let mut samples = 0u64;
    let mut valid = [0u64; 3];
    let mut brdf_max = [0.0f64; 3];
    m.for_each_sample(|l, v, rgb| {
        samples += 1;
        if l.z > 0.0 && v.z > 0.0 {
            for c in 0..3 {
                if rgb[c] >= 0.0 {
                    valid[c] += 1;
                    brdf_max[c] = brdf_max[c].max(rgb[c]);
                }
            }
        }
    });
    if let Some(c) = (0..3).find(|&c| valid[c] == 0) {
        let channel = ["red", "green", "blue"][c];
        return Err(AppError::BadMeasurement(brdf::BrdfError::AllInvalid {
            channel,
        }));
    }
    Ok(MeasurementSummary {
        samples,
        valid,
        brdf_max,
    })
}

#[utoipa::path(get, operation_id = "read_measurement", path = "/v1/measurements/{id}", tag = "measurements",
    params(("id" = String, Path, description = "SHA-256 of the bytes")),
    responses((status = 200, description = "Metadata and summary", body = MeasurementInfo),
        (status = 304, description = "Not modified (If-None-Match)"), (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let info = state
        .store
        .measurement(&id, caller.team)
        .await?
        .ok_or(AppError::NotFound {
            what: "measurement",
            id,
        })?;
    Ok(json_with_etag(&headers, &info))
}

#[utoipa::path(get, operation_id = "measurement_data", path = "/v1/measurements/{id}/data", tag = "measurements",
    params(("id" = String, Path, description = "SHA-256 of the bytes")),
    responses((status = 200, description = "The bytes", body = Vec<u8>, content_type = "application/octet-stream"),
        (status = 304, description = "Not modified (If-None-Match)"), (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn data(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    if state.store.measurement(&id, caller.team).await?.is_none() {
        return Err(AppError::NotFound {
            what: "measurement",
            id,
        });
    }
    // Content-addressed: the id is the strongest possible ETag.
    let etag = format!("\"{id}\"");
    if etag_matches(&headers, &etag) {
        return Ok(with_etag(&headers, &etag, || {
            StatusCode::NOT_MODIFIED.into_response()
        }));
    }
    let bytes = state
        .store
        .measurement_bytes(&id)
        .await
        .map_err(|e| AppError::Internal(format!("reading measurement {id}: {e}")))?;
    Ok(with_etag(&headers, &etag, || {
        (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/octet-stream"),
            )],
            bytes,
        )
            .into_response()
    }))
}

/// A stored measurement, read from the store and parsed on a blocking thread.
pub(super) async fn load_measurement(
    state: &AppState,
    id: &str,
) -> Result<brdf::Measurement, AppError> {
    crate::jobs::remote_render::read_measurement(&*state.store, id).await
}

/// [`load_measurement`] from a blocking thread (a cached render's job, which reads the
/// measurement only on a cache miss): `runtime` is the server's.
pub(super) fn load_measurement_blocking(
    store: &dyn crate::store::Store,
    runtime: &tokio::runtime::Handle,
    id: &str,
) -> Result<brdf::Measurement, AppError> {
    let bytes = runtime
        .block_on(store.measurement_bytes(id))
        .map_err(|e| AppError::Internal(format!("reading the measurement: {e}")))?;
    crate::store::parse_measurement(&bytes).map_err(AppError::BadMeasurement)
}
