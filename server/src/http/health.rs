//! `GET /healthz` (the process answers) and `GET /readyz` (the store answers).

use axum::extract::State;
use axum::routing::get;
use axum::{Json, Router};

use super::AppState;
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
}

#[utoipa::path(get, operation_id = "healthz", path = "/healthz", tag = "health", responses((status = 200, description = "The process answers")))]
pub(super) async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

#[utoipa::path(get, operation_id = "readyz", path = "/readyz", tag = "health", responses((status = 200, description = "The store answers"), (status = 500, description = "The store failed", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn readyz(
    State(state): State<AppState>,
) -> Result<Json<serde_json::Value>, AppError> {
    let materials = state.store.material_count().await?;
    let queued = state.store.queued_jobs().await?;
    // Rows the listings skipped: the service answers, but an operator should look.
    let undecodable = state.store.undecodable_rows();
    Ok(Json(serde_json::json!({
        "status": "ready",
        "materials": materials,
        "queued_jobs": queued,
        "undecodable_rows": undecodable.len(),
        "undecodable": undecodable,
    })))
}
