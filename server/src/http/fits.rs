//! `POST /v1/fits`: queue a fit of a stored measurement; answers a job id at once.

use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::post;
use axum::{Json, Router};
use proto::{FitRequest, JobCreated};

use super::{AppState, JsonBody};
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new().route("/v1/fits", post(create))
}

async fn create(
    State(state): State<AppState>,
    JsonBody(request): JsonBody<FitRequest>,
) -> Result<(StatusCode, Json<JobCreated>), AppError> {
    let job = state.jobs.submit(request).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(JobCreated {
            id: job.id,
            state: job.state,
        }),
    ))
}
