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

async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

async fn readyz(State(state): State<AppState>) -> Result<Json<serde_json::Value>, AppError> {
    let materials = state.store.material_count().await?;
    let queued = state.store.queued_jobs().await?;
    Ok(Json(
        serde_json::json!({ "status": "ready", "materials": materials, "queued_jobs": queued }),
    ))
}
