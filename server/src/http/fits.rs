//! `POST /v1/fits`: queue a fit of a stored measurement; answers a job id at once.

use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::post;
use axum::{Json, Router};
use proto::{FitRequest, JobCreated};

use super::{AppState, Caller, JsonBody};
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new().route("/v1/fits", post(create))
}

async fn create(
    State(state): State<AppState>,
    caller: Caller,
    JsonBody(request): JsonBody<FitRequest>,
) -> Result<(StatusCode, Json<JobCreated>), AppError> {
    caller.require_write()?;
    let job = state.jobs.submit(request, caller.team).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(JobCreated {
            id: job.id,
            state: job.state,
        }),
    ))
}
