//! `/v1/materials`: the library. Read by id (latest or a given version), list and
//! search, and `PATCH` name, description and tags, each change a new version.

use std::collections::HashMap;

use axum::extract::{Path, Query, State};
use axum::http::HeaderMap;
use axum::response::Response;
use axum::routing::get;
use axum::{Json, Router};
use proto::{Material, MaterialPatch};

use super::{AppState, JsonBody, json_with_etag};
use crate::error::AppError;
use crate::store::MaterialQuery;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/materials", get(list))
        .route("/v1/materials/{id}", get(read).patch(patch))
        .route("/v1/materials/{id}/versions/{version}", get(read_version))
}

async fn list(
    State(state): State<AppState>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let form = match q.get("form").map(String::as_str) {
        None | Some("") => None,
        Some("curves") => Some(proto::Form::Curves),
        Some("surface") => Some(proto::Form::Surface),
        Some(other) => {
            return Err(AppError::BadRequest(format!(
                "form={other:?}: expected curves or surface"
            )));
        }
    };
    let sort = match q.get("sort").map(String::as_str) {
        None | Some("") => None,
        Some(s @ ("name" | "created" | "error")) => Some(s.to_string()),
        Some(other) => {
            return Err(AppError::BadRequest(format!(
                "sort={other:?}: expected name, created or error"
            )));
        }
    };
    for key in q.keys() {
        if !["tag", "q", "form", "sort"].contains(&key.as_str()) {
            return Err(AppError::BadRequest(format!(
                "unknown query parameter {key:?} (tag, q, form, sort)"
            )));
        }
    }
    let query = MaterialQuery {
        tag: q.get("tag").filter(|t| !t.is_empty()).cloned(),
        text: q.get("q").filter(|t| !t.is_empty()).cloned(),
        form,
        sort,
    };
    let list = state.store.materials(query).await?;
    Ok(json_with_etag(&headers, &list))
}

async fn read(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let m = state
        .store
        .material(&id, None)
        .await?
        .ok_or(AppError::NotFound {
            what: "material",
            id,
        })?;
    Ok(json_with_etag(&headers, &m))
}

async fn read_version(
    State(state): State<AppState>,
    Path((id, version)): Path<(String, String)>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let n: u32 = version.parse().ok().filter(|n| *n >= 1).ok_or_else(|| {
        AppError::BadRequest(format!("version {version:?} is not a positive integer"))
    })?;
    let m = state
        .store
        .material(&id, Some(n))
        .await?
        .ok_or(AppError::NotFound {
            what: "material version",
            id: format!("{id} v{n}"),
        })?;
    Ok(json_with_etag(&headers, &m))
}

async fn patch(
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonBody(p): JsonBody<MaterialPatch>,
) -> Result<Json<Material>, AppError> {
    if p.name.as_ref().is_some_and(|n| n.trim().is_empty()) {
        return Err(AppError::BadRequest("name must not be empty".into()));
    }
    if let Some(tags) = &p.tags
        && let Some(bad) = tags.iter().find(|t| t.trim().is_empty() || t.len() > 64)
    {
        return Err(AppError::BadRequest(format!(
            "tag {bad:?} must be 1 to 64 characters"
        )));
    }
    let m = state
        .store
        .patch_material(&id, p)
        .await?
        .ok_or(AppError::NotFound {
            what: "material",
            id,
        })?;
    Ok(Json(m))
}
