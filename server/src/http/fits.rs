//! `POST /v1/fits`: queue a fit of a stored measurement; answers a job id at once.

use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::post;
use axum::{Json, Router};
use proto::{FitRequest, JobCreated};

use super::{AppState, Caller, JsonBody, limits};
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new().route("/v1/fits", post(create))
}

#[utoipa::path(post, operation_id = "create_fit", path = "/v1/fits", tag = "fits", request_body = proto::FitRequestBody,
    responses((status = 202, description = "Queued", body = JobCreated),
        (status = 400, description = "Invalid request", body = proto::Problem, content_type = "application/problem+json"), (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json"), (status = 429, description = "Queue full (see Retry-After)", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn create(
    State(state): State<AppState>,
    caller: Caller,
    JsonBody(request): JsonBody<FitRequest>,
) -> Result<(StatusCode, Json<JobCreated>), AppError> {
    caller.require_write()?;
    if let Some(name) = &request.common().name {
        limits::check_name("name", name)?;
    }
    if let Some(tags) = &request.common().tags {
        limits::check_tags(tags)?;
    }
    let job = state.jobs.submit(request, caller.team).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(JobCreated {
            id: job.id,
            state: job.state,
        }),
    ))
}
