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
        (status = 400, description = "Invalid request", body = proto::Problem, content_type = "application/problem+json"), (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json"), (status = 413, description = "Fitting the measurement needs more memory than --fit-memory-mib", body = proto::Problem, content_type = "application/problem+json"), (status = 429, description = "Queue full (see Retry-After)", body = proto::Problem, content_type = "application/problem+json")))]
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
    if let Some(target) = &request.common().refit {
        check_refit(&state, &caller, &request, target).await?;
    }
    // A fit whose measurement needs more memory than this server's fits may hold.
    if let Some(info) = state
        .store
        .measurement(&request.common().measurement, caller.team.clone())
        .await?
        && let Err(need_mib) = state.jobs.memory().check(info.summary.samples)
    {
        return Err(AppError::FitTooLarge {
            samples: info.summary.samples,
            need_mib,
            limit_mib: state.jobs.memory().total_mib(),
        });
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

/// A refit replaces a material the caller owns with a fit of the measurement it was
/// fitted from; it keeps the material's name and tags, so it takes neither.
async fn check_refit(
    state: &AppState,
    caller: &Caller,
    request: &FitRequest,
    target: &proto::MaterialId,
) -> Result<(), AppError> {
    if request.common().name.is_some() || request.common().tags.is_some() {
        return Err(AppError::BadRequest(
            "a refit keeps the material's name and tags: drop name and tags, or PATCH them after"
                .into(),
        ));
    }
    let current = super::materials::visible(state, caller, target, None).await?;
    caller.require_owner("material", target, current.team.as_deref())?;
    let measurement = &request.common().measurement;
    if current.measurement.as_ref() != Some(measurement) {
        return Err(AppError::BadRequest(match &current.measurement {
            Some(m) => format!(
                "refit {target}: the material was fitted from measurement {m}, not {measurement}"
            ),
            None => format!("refit {target}: the material has no measurement to fit again"),
        }));
    }
    Ok(())
}
