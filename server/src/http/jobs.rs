//! `/v1/jobs`: list, read and cancel fit jobs, and follow one as server-sent events.

use std::convert::Infallible;
use std::time::Duration;

use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use futures_util::stream::{self, Stream};
use proto::{Job, JobEvent};
use tokio::sync::broadcast::error::RecvError;

use super::{AppState, Caller, json_with_etag};
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/jobs", get(list))
        .route("/v1/jobs/{id}", get(read).delete(cancel))
}

pub fn events_router() -> Router<AppState> {
    Router::new().route("/v1/jobs/{id}/events", get(events))
}

#[utoipa::path(get, operation_id = "list_jobs", path = "/v1/jobs", tag = "jobs",
    responses((status = 200, description = "The newest jobs", body = Vec<Job>)))]
pub(super) async fn list(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let jobs = state.store.jobs(200, caller.team.clone()).await?;
    Ok(json_with_etag(&headers, &jobs))
}

/// A job the caller may see; another team's job is reported as not found.
async fn visible_job(state: &AppState, caller: &Caller, id: &str) -> Result<Job, AppError> {
    match state.store.job(id).await? {
        Some(job) if caller.can_see(job.team.as_deref(), false) => Ok(job),
        _ => Err(AppError::NotFound {
            what: "job",
            id: id.into(),
        }),
    }
}

#[utoipa::path(get, operation_id = "read_job", path = "/v1/jobs/{id}", tag = "jobs", params(("id" = String, Path, description = "Job id")),
    responses((status = 200, description = "State, progress and material", body = Job), (status = 404, description = "Unknown job", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let job = visible_job(&state, &caller, &id).await?;
    Ok(json_with_etag(&headers, &job))
}

#[utoipa::path(delete, operation_id = "cancel_job", path = "/v1/jobs/{id}", tag = "jobs", params(("id" = String, Path, description = "Job id")),
    responses((status = 200, description = "Cancelled (a running fit stops at its next DCA iteration)", body = Job),
        (status = 404, description = "Unknown job", body = proto::Problem, content_type = "application/problem+json"), (status = 409, description = "Already final", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn cancel(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Json<Job>, AppError> {
    let job = visible_job(&state, &caller, &id).await?;
    caller.require_owner("job", &id, job.team.as_deref())?;
    Ok(Json(state.jobs.cancel(&id).await?))
}

fn sse_event(event: &JobEvent) -> Event {
    let name = match event {
        JobEvent::Iteration { .. } => "iteration",
        JobEvent::AnalyticStart { .. } => "analytic_start",
        JobEvent::State { .. } => "state",
    };
    Event::default()
        .event(name)
        .json_data(event)
        .unwrap_or_else(|_| Event::default().comment("unserialisable event"))
}

/// The current state first, then every event of the job until a final state.
#[utoipa::path(get, operation_id = "job_events", path = "/v1/jobs/{id}/events", tag = "jobs", params(("id" = String, Path, description = "Job id")),
    responses((status = 200, description = "Server-sent events: `iteration`, `analytic_start` and `state` (JSON data)", body = JobEvent,
        content_type = "text/event-stream"), (status = 404, description = "Unknown job", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn events(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let rx = state.jobs.subscribe();
    let job = visible_job(&state, &caller, &id).await?;
    let first = JobEvent::State {
        state: job.state,
        material: job.material.clone(),
        error: job.error.clone(),
    };
    let done = job.state.is_final();
    let stream: std::pin::Pin<Box<dyn Stream<Item = Result<Event, Infallible>> + Send>> = if done {
        Box::pin(stream::iter([Ok(sse_event(&first))]))
    } else {
        let live = stream::unfold((rx, false), move |(mut rx, finished)| {
            let id = id.clone();
            async move {
                if finished {
                    return None;
                }
                loop {
                    match rx.recv().await {
                        Ok((job_id, event)) if job_id == id => {
                            let final_state =
                                matches!(&event, JobEvent::State { state, .. } if state.is_final());
                            return Some((Ok(sse_event(&event)), (rx, final_state)));
                        }
                        Ok(_) => continue,
                        Err(RecvError::Lagged(n)) => {
                            let note = Event::default()
                                .comment(format!("{n} events dropped; the stream lagged"));
                            return Some((Ok(note), (rx, false)));
                        }
                        Err(RecvError::Closed) => return None,
                    }
                }
            }
        });
        Box::pin(stream::iter([Ok(sse_event(&first))]).chain(live))
    };
    Ok(Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(10)))
        .into_response())
}

use futures_util::StreamExt as _;
