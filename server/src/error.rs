//! The server's error type and its one mapping to `application/problem+json`: every
//! variant has its status, its stable `code` and a detail that says what and where.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use proto::{Problem, problem};

use crate::store::StoreError;

/// Everything a handler can fail with.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    #[error("invalid measurement: {0}")]
    BadMeasurement(brdf::BrdfError),
    #[error("{what} {id} not found")]
    NotFound { what: &'static str, id: String },
    #[error("bad request: {0}")]
    BadRequest(String),
    #[error("the upload exceeds {limit} bytes")]
    TooLarge { limit: u64 },
    /// A JSON body over `--max-json-bytes`.
    #[error("the request body is too large: {0} (see --max-json-bytes)")]
    BodyTooLarge(String),
    #[error(
        "the upload is too slow: {received} bytes arrived, below the floor of {min_bytes_per_s} bytes/s on average (after a 10 s grace)"
    )]
    SlowUpload { min_bytes_per_s: u64, received: u64 },
    #[error(
        "fitting this measurement ({samples} samples) needs about {need_mib} MiB; this server's fits may hold {limit_mib} MiB (--fit-memory-mib)"
    )]
    FitTooLarge {
        samples: u64,
        need_mib: u64,
        limit_mib: u64,
    },
    #[error("the fit queue is full ({capacity} jobs); retry later")]
    QueueFull { capacity: usize, retry_after_s: u64 },
    #[error("authentication required: send Authorization: Bearer <token>")]
    AuthMissing,
    #[error("the token is not valid on this server")]
    AuthInvalid,
    #[error("forbidden: {0}")]
    Forbidden(String),
    #[error("the render queue is full ({capacity} waiting); retry later")]
    RenderQueueFull { capacity: usize },
    #[error("invalid scene: {0}")]
    BadScene(String),
    #[error("rendering failed: {0}")]
    Render(String),
    #[error("job {id} is already {state}")]
    Conflict { id: String, state: String },
    #[error("invalid highlight: {0}")]
    BadHighlight(String),
    #[error(
        "{what} {id} changed (now at version {latest}) while this edit was made; reload and retry"
    )]
    EditConflict {
        /// `highlight` or `material`.
        what: &'static str,
        id: String,
        latest: u32,
    },
    /// `If-Match` names no current tag of the item.
    #[error(
        "{what} {id} is no longer the version If-Match names (its ETag is now {etag}); reload and retry"
    )]
    PreconditionFailed {
        /// `highlight` or `material`.
        what: &'static str,
        id: String,
        etag: String,
    },
    #[error("invalid material document: {0}")]
    BadDocument(String),
    /// Work called off between its steps: its client left, or its time ran out.
    #[error("stopped: {0}")]
    Abandoned(String),
    #[error("store: {0}")]
    Store(#[from] StoreError),
    #[error("internal error: {0}")]
    Internal(String),
}

/// The one mapping of render errors: what the scene or its materials asked for is the
/// client's (400 `scene.invalid`); what the device, the encoder or a cancel did is the
/// server's (500 `render.failed`). Previews, comparisons and plots answer alike.
impl From<render::RenderError> for AppError {
    fn from(e: render::RenderError) -> AppError {
        use render::RenderError as E;
        match e {
            E::Scene(m) | E::Material(m) => AppError::BadScene(m),
            E::Environment { path, reason } => {
                AppError::BadScene(format!("environment map {path}: {reason}"))
            }
            E::Brdf(e) => AppError::BadScene(e.to_string()),
            e @ (E::NoGpu(_)
            | E::Pipeline(_)
            | E::Device(_)
            | E::Encode(_)
            | E::Plot(_)
            | E::Cancelled) => AppError::Render(e.to_string()),
        }
    }
}

impl AppError {
    /// Status and stable code, through one exhaustive match.
    fn status_and_code(&self) -> (StatusCode, String) {
        match self {
            AppError::BadMeasurement(e) => (StatusCode::BAD_REQUEST, measurement_code(e).into()),
            AppError::NotFound { what, .. } => (
                StatusCode::NOT_FOUND,
                format!("{}.not_found", what.replace(' ', "_")),
            ),
            AppError::BadRequest(_) => (StatusCode::BAD_REQUEST, "request.invalid".into()),
            AppError::TooLarge { .. } | AppError::BodyTooLarge(_) => {
                (StatusCode::PAYLOAD_TOO_LARGE, "request.too_large".into())
            }
            AppError::SlowUpload { .. } => (StatusCode::REQUEST_TIMEOUT, "request.too_slow".into()),
            AppError::Abandoned(_) => (StatusCode::REQUEST_TIMEOUT, "request.stopped".into()),
            AppError::QueueFull { .. } => (StatusCode::TOO_MANY_REQUESTS, "queue.full".into()),
            AppError::FitTooLarge { .. } => (StatusCode::PAYLOAD_TOO_LARGE, "fit.too_large".into()),
            AppError::RenderQueueFull { .. } => {
                (StatusCode::TOO_MANY_REQUESTS, "render_queue.full".into())
            }
            AppError::BadScene(_) => (StatusCode::BAD_REQUEST, "scene.invalid".into()),
            AppError::Render(_) => (StatusCode::INTERNAL_SERVER_ERROR, "render.failed".into()),
            AppError::Conflict { .. } => (StatusCode::CONFLICT, "job.conflict".into()),
            AppError::BadHighlight(_) => (StatusCode::BAD_REQUEST, "highlight.invalid".into()),
            AppError::EditConflict { what, .. } => {
                (StatusCode::CONFLICT, format!("{what}.conflict"))
            }
            AppError::BadDocument(_) => (StatusCode::BAD_REQUEST, "material.invalid".into()),
            AppError::PreconditionFailed { what, .. } => (
                StatusCode::PRECONDITION_FAILED,
                format!("{what}.precondition_failed"),
            ),
            AppError::AuthMissing => (StatusCode::UNAUTHORIZED, problem::AUTH_MISSING.into()),
            AppError::AuthInvalid => (StatusCode::UNAUTHORIZED, problem::AUTH_INVALID.into()),
            AppError::Forbidden(_) => (StatusCode::FORBIDDEN, problem::AUTH_FORBIDDEN.into()),
            AppError::Store(StoreError::Invalid { .. }) => (
                StatusCode::UNPROCESSABLE_ENTITY,
                "store.invalid_value".into(),
            ),
            AppError::Store(e) if e.is_busy() => {
                (StatusCode::SERVICE_UNAVAILABLE, "store.busy".into())
            }
            AppError::Store(_) => (StatusCode::INTERNAL_SERVER_ERROR, "store.failed".into()),
            AppError::Internal(_) => (StatusCode::INTERNAL_SERVER_ERROR, "internal".into()),
        }
    }
}

impl AppError {
    /// The detail a response may carry: what the client can act on. A store failure
    /// names no database, path or driver text (that goes to the server's log, which
    /// `into_response` writes); the client learns that the store failed or was busy.
    fn public_detail(&self) -> String {
        match self {
            AppError::Store(e) if e.is_busy() => {
                "the store is busy with other writes; retry in a second (Retry-After)".into()
            }
            AppError::Store(StoreError::Invalid { .. }) => self.to_string(),
            AppError::Store(_) => {
                "the store failed to complete the request; the server's log has the cause".into()
            }
            _ => self.to_string(),
        }
    }
}

/// Stable codes of measurement errors.
fn measurement_code(e: &brdf::BrdfError) -> &'static str {
    use brdf::BrdfError as E;
    match e {
        E::MerlDims(..) => "measurement.bad_dims",
        E::MerlTruncated { .. } => "measurement.truncated",
        E::MerlTrailing { .. } => "measurement.trailing_bytes",
        E::MerlNonFinite { .. } => "measurement.non_finite",
        E::ValueOutOfRange { .. } => "measurement.out_of_range",
        E::TextSyntax { .. } => "measurement.syntax",
        E::AllInvalid { .. } => "measurement.all_invalid",
        E::Empty(_) => "measurement.empty",
        E::UnknownFormat(_) => "measurement.unknown_format",
        E::Malformed { .. } => "measurement.malformed",
        E::Unsupported { .. } => "measurement.unsupported",
        E::Io { .. } => "measurement.io",
        E::InvalidParameter { .. } => "measurement.invalid_parameter",
        E::InvalidMaterial(_) => "material.invalid",
        E::Lp(_) | E::FitFailed { .. } | E::Rejected(_) => "fit.failed",
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let (status, code) = self.status_and_code();
        if status.is_server_error() {
            tracing::error!(error = %self, "request failed");
        }
        if status == StatusCode::SERVICE_UNAVAILABLE {
            tracing::warn!(error = %self, "store busy: answered 503");
        }
        let body = Problem {
            kind: format!("/problems/{}", code.replace('.', "-")),
            title: status.canonical_reason().unwrap_or("error").into(),
            code,
            status: status.as_u16(),
            detail: self.public_detail(),
            location: None,
        };
        let mut response = (status, axum::Json(body)).into_response();
        response.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(problem::PROBLEM_CONTENT_TYPE),
        );
        let retry_after_s = match &self {
            AppError::QueueFull { retry_after_s, .. } => Some(*retry_after_s),
            AppError::RenderQueueFull { .. } => Some(1),
            AppError::Store(e) if e.is_busy() => Some(1),
            _ => None,
        };
        if let Some(v) = retry_after_s.and_then(|s| HeaderValue::from_str(&s.to_string()).ok()) {
            response.headers_mut().insert(header::RETRY_AFTER, v);
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A store failure's body names no database text (M1 of #36: "(code: 5) database
    /// is locked" reached clients); a busy store is 503 with Retry-After.
    #[test]
    fn store_failures_keep_the_databases_words_out_of_the_body() {
        let failed = AppError::Store(StoreError::Database(sqlx::Error::Protocol(
            "near \"SELECT\": syntax error in /srv/specula/specula.db".into(),
        )));
        assert_eq!(
            failed.status_and_code(),
            (StatusCode::INTERNAL_SERVER_ERROR, "store.failed".into())
        );
        let detail = failed.public_detail();
        assert!(
            !detail.contains("SELECT") && !detail.contains("/srv"),
            "{detail}"
        );
        let busy = AppError::Store(StoreError::Database(sqlx::Error::PoolTimedOut));
        assert_eq!(
            busy.status_and_code(),
            (StatusCode::SERVICE_UNAVAILABLE, "store.busy".into())
        );
        let response = busy.into_response();
        assert_eq!(response.headers()[header::RETRY_AFTER], "1");
    }

    /// One render error answers the same wherever it comes from: the scene's faults are
    /// the client's, the device's and a cancel's are the server's.
    #[test]
    fn render_errors_map_once_by_whose_fault_they_are() {
        use render::RenderError as E;
        let answer = |e: E| AppError::from(e).status_and_code();
        for client in [
            E::Scene("width_px 0".into()),
            E::Material("no such highlight".into()),
            E::Environment {
                path: "sky.hdr".into(),
                reason: "not found".into(),
            },
        ] {
            assert_eq!(
                answer(client),
                (StatusCode::BAD_REQUEST, "scene.invalid".into())
            );
        }
        for server in [
            E::NoGpu("none".into()),
            E::Pipeline("bad wgsl".into()),
            E::Device("lost".into()),
            E::Encode("png".into()),
            E::Cancelled,
        ] {
            assert_eq!(
                answer(server),
                (StatusCode::INTERNAL_SERVER_ERROR, "render.failed".into())
            );
        }
    }
}
