//! The HTTP API: one router per resource under `/v1`, plus health. `app()` builds the
//! whole service for a given state; tests drive it with `oneshot`.

mod auth;
pub mod bodies;
mod budget;
mod comparisons;
mod exports;
mod fits;
mod health;
mod highlights;
mod interchange;
mod jobs;
pub mod limits;
mod materials;
mod measurements;
pub mod openapi;
mod previews;
mod query;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::FromRequest;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use sha2::{Digest, Sha256};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

use crate::config::Config;
use crate::error::AppError;
use crate::jobs::Jobs;
use crate::store::Store;

pub use auth::Caller;
pub(crate) use measurements::summary_of;

/// What every handler can reach.
#[derive(Debug, Clone)]
pub struct AppState {
    pub store: Arc<dyn Store>,
    pub jobs: Arc<Jobs>,
    pub config: Arc<Config>,
    /// The preview render queue and its cache.
    pub renders: Arc<crate::jobs::render::Renders>,
    /// Serialised material bodies and ETags (`bodies`); every material write forgets.
    pub bodies: Arc<bodies::MaterialBodies>,
}

/// The whole service.
pub fn app(state: AppState) -> Router {
    let timeout = Duration::from_secs(state.config.request_timeout_s.max(1));
    let json_limit = state.config.max_json_bytes;
    // Routes with a plain request/response get the timeout; uploads and event streams
    // are long by nature and are bounded by their own limits.
    let bounded = Router::new()
        .merge(health::router())
        .merge(openapi::router())
        .merge(fits::router())
        .merge(jobs::router())
        .merge(materials::router())
        .merge(previews::router())
        .merge(exports::router())
        .merge(interchange::router())
        .merge(comparisons::router())
        .merge(highlights::router())
        .merge(measurements::read_router())
        .layer(axum::extract::DefaultBodyLimit::max(json_limit))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            timeout,
        ));
    let unbounded = Router::new()
        .merge(measurements::upload_router(&state.config))
        .merge(jobs::events_router());
    let request_id = header::HeaderName::from_static("x-request-id");
    bounded
        .merge(unbounded)
        .fallback(|| async {
            AppError::NotFound {
                what: "route",
                id: "this path".into(),
            }
        })
        .layer(axum::middleware::from_fn(refuse_long_uris))
        .layer(axum::middleware::map_response(problem_for_bare_errors))
        .layer(
            tower::ServiceBuilder::new()
                .layer(SetRequestIdLayer::new(request_id.clone(), MakeRequestUuid))
                .layer(TraceLayer::new_for_http())
                .layer(PropagateRequestIdLayer::new(request_id))
                .layer(tower::limit::ConcurrencyLimitLayer::new(
                    state.config.concurrency_limit.max(1),
                )),
        )
        .with_state(state)
}

/// The longest request target (path and query) served, in bytes: a longer one gets a
/// problem+json 414 that says how long it was. Heads over 64 KiB never reach the router:
/// `serve::heads` refuses them on the socket, with the same body.
pub const MAX_URI_BYTES: usize = 8 * 1024;

async fn refuse_long_uris(
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let length = request
        .uri()
        .path_and_query()
        .map_or(0, |pq| pq.as_str().len());
    if length > MAX_URI_BYTES {
        return (
            StatusCode::URI_TOO_LONG,
            format!("the request target is {length} bytes; at most {MAX_URI_BYTES} are served"),
        )
            .into_response();
    }
    next.run(request).await
}

/// Every error answer is problem+json: errors that come from layers and extractors
/// rather than handlers (a 408 from the timeout, a 405, a path that is not UTF-8, a body
/// limit) are rewritten into the same body, their text kept as the detail.
async fn problem_for_bare_errors(response: Response) -> Response {
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| {
            v.as_bytes()
                .starts_with(proto::problem::PROBLEM_CONTENT_TYPE.as_bytes())
        });
    if !(status.is_client_error() || status.is_server_error()) || is_problem {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, 4096).await.unwrap_or_default();
    let reason = status.canonical_reason().unwrap_or("error");
    let detail = match String::from_utf8_lossy(&text).trim() {
        "" => match status {
            StatusCode::REQUEST_TIMEOUT => {
                "the request took longer than this server's request timeout".to_string()
            }
            _ => reason.to_string(),
        },
        t => t.to_string(),
    };
    let problem = problem_for_status(status, detail);
    let body = serde_json::to_vec(&problem).unwrap_or_default();
    parts.headers.remove(header::CONTENT_LENGTH);
    parts.headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(proto::problem::PROBLEM_CONTENT_TYPE),
    );
    Response::from_parts(parts, axum::body::Body::from(body))
}

/// The problem body of an error that has only a status and a text (`http.<status>`),
/// for errors from layers, extractors and the connection's head checks.
/// The note of a patch to a library item: the caller's, else, for a patch that archives
/// or restores the item (`archived` differs from `was_archived`), "archived" or
/// "restored", so that the version list says so.
pub(crate) fn patch_note(
    note: Option<&str>,
    archived: Option<bool>,
    was_archived: bool,
) -> Option<String> {
    match (note, archived) {
        (Some(note), _) => Some(note.to_string()),
        (None, Some(archived)) if archived != was_archived => {
            Some(if archived { "archived" } else { "restored" }.into())
        }
        (None, _) => None,
    }
}

pub(crate) fn problem_for_status(status: StatusCode, detail: String) -> proto::Problem {
    proto::Problem {
        kind: format!("/problems/http-{}", status.as_u16()),
        title: status.canonical_reason().unwrap_or("error").into(),
        code: format!("http.{}", status.as_u16()),
        status: status.as_u16(),
        detail,
        location: None,
    }
}

/// JSON with an ETag; answers 304 when `If-None-Match` already holds it.
pub fn json_with_etag<T: Serialize>(headers: &HeaderMap, value: &T) -> Response {
    let body = match serde_json::to_vec(value) {
        Ok(b) => b,
        Err(e) => {
            return AppError::Internal(format!("serialising the response: {e}")).into_response();
        }
    };
    let etag = etag_of(&body);
    json_bytes_with_etag(headers, &etag, body)
}

/// The ETag of a response body: `"…"`, the first 16 bytes of its SHA-256 in hex.
pub fn etag_of(body: &[u8]) -> String {
    let digest = Sha256::digest(body);
    format!("\"{}\"", crate::digest::hex(&digest[..16]))
}

/// Serialised JSON with its ETag; answers 304 when `If-None-Match` already holds it.
pub fn json_bytes_with_etag(
    headers: &HeaderMap,
    etag: &str,
    body: impl Into<axum::body::Body>,
) -> Response {
    with_etag(headers, etag, || {
        (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            )],
            body.into(),
        )
            .into_response()
    })
}

/// True when `If-None-Match` names `etag` (or `*`).
pub fn etag_matches(headers: &HeaderMap, etag: &str) -> bool {
    if_none_match(headers).any(|t| t == "*" || t == etag || t.strip_prefix("W/") == Some(etag))
}

/// True when `If-None-Match` names `etag` itself (weakly or not); `*` does not count:
/// for a representation made on demand (a preview not drawn yet), `*` says nothing
/// about what the client holds.
pub fn etag_named(headers: &HeaderMap, etag: &str) -> bool {
    if_none_match(headers).any(|t| t == etag || t.strip_prefix("W/") == Some(etag))
}

fn if_none_match(headers: &HeaderMap) -> impl Iterator<Item = &str> {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
}

/// What `If-Match` asked of a write, once checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IfMatch {
    /// No `If-Match`.
    Absent,
    /// `*`: any current version will do.
    Any,
    /// The target's current ETag (given): the write applies to that version only.
    Current(String),
}

/// Checks `If-Match` against the target's current ETag, which `etag` computes only
/// when a tag other than `*` must be compared (a strong comparison: a weak tag never
/// matches); a write without the header costs nothing here. A list naming no current
/// tag is 412 Precondition Failed, naming it.
pub async fn check_if_match(
    headers: &HeaderMap,
    what: &'static str,
    id: &str,
    etag: impl AsyncFnOnce() -> Result<String, AppError>,
) -> Result<IfMatch, AppError> {
    let given: Vec<&str> = headers
        .get_all(header::IF_MATCH)
        .iter()
        .map(|v| v.to_str().unwrap_or(""))
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .collect();
    if given.is_empty() {
        return Ok(IfMatch::Absent);
    }
    if given.contains(&"*") {
        return Ok(IfMatch::Any);
    }
    let etag = etag().await?;
    if given.contains(&etag.as_str()) {
        Ok(IfMatch::Current(etag))
    } else {
        Err(AppError::PreconditionFailed {
            what,
            id: id.to_string(),
            etag,
        })
    }
}

/// `make()` with `etag`, or 304 Not Modified when the client has it.
pub fn with_etag(headers: &HeaderMap, etag: &str, make: impl FnOnce() -> Response) -> Response {
    with_etag_if(etag_matches(headers, etag), etag, make)
}

/// `make()` with `etag`, or 304 Not Modified when `not_modified`.
pub fn with_etag_if(not_modified: bool, etag: &str, make: impl FnOnce() -> Response) -> Response {
    let mut response = if not_modified {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        make()
    };
    if let Ok(v) = HeaderValue::from_str(etag) {
        response.headers_mut().insert(header::ETAG, v);
    }
    response
}

/// `Json<T>` whose rejections are problem+json errors that say what is wrong.
#[derive(Debug)]
pub struct JsonBody<T>(pub T);

impl<S, T> FromRequest<S> for JsonBody<T>
where
    axum::Json<T>: FromRequest<S, Rejection = axum::extract::rejection::JsonRejection>,
    S: Send + Sync,
{
    type Rejection = AppError;

    async fn from_request(req: axum::extract::Request, state: &S) -> Result<Self, Self::Rejection> {
        match axum::Json::<T>::from_request(req, state).await {
            Ok(axum::Json(v)) => Ok(JsonBody(v)),
            Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                Err(AppError::BodyTooLarge(e.body_text()))
            }
            Err(e) => Err(AppError::BadRequest(e.body_text())),
        }
    }
}
