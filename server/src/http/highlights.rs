//! `/v1/highlights`: sketched highlight assets as library items. `POST` creates one from a
//! preset or a document; `PATCH` applies a list of edit operations (or reverts to an
//! earlier version), every list one new version that records its edits, so edits replay
//! and undo; `GET` returns a version; `preview.png` renders it like a material.
//! **An invalid edit stores nothing**: the whole list is applied to a copy first, and a
//! concurrent edit of the same version is refused with 409 instead of being lost.

use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use proto::{HighlightPatch, HighlightRecord, HighlightSummary, MaterialRef, NewHighlight};

use super::previews::{render_preset, version_of};
use super::query::{Checked, HighlightListQuery, PresetQuery, VersionQuery};
use super::{AppState, Caller, JsonBody, budget, json_with_etag, limits};
use crate::error::AppError;
use crate::store::NewHighlightVersion;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/highlights", get(list).post(create))
        .route("/v1/highlights/{id}", get(read).patch(patch))
        .route("/v1/highlights/{id}/preview.png", get(preview))
}

/// A highlight the caller may see, or 404.
pub(super) async fn visible(
    state: &AppState,
    caller: &Caller,
    id: &str,
    version: Option<u32>,
) -> Result<HighlightRecord, AppError> {
    match state.store.highlight(id, version).await? {
        Some(h) if caller.can_see(h.team.as_deref(), h.shared) => Ok(h),
        _ => Err(match version {
            Some(n) => AppError::NotFound {
                what: "highlight version",
                id: format!("{id} v{n}"),
            },
            None => AppError::NotFound {
                what: "highlight",
                id: id.into(),
            },
        }),
    }
}

#[utoipa::path(post, operation_id = "create_highlight", path = "/v1/highlights", tag = "highlights", request_body = NewHighlight,
    responses((status = 201, description = "Created at version 1", body = HighlightRecord),
        (status = 400, description = "Unknown preset or invalid asset", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn create(
    State(state): State<AppState>,
    caller: Caller,
    JsonBody(new): JsonBody<NewHighlight>,
) -> Result<(StatusCode, Json<HighlightRecord>), AppError> {
    caller.require_write()?;
    let (asset, default_name) = match (&new.asset, &new.preset) {
        (Some(_), Some(_)) => {
            return Err(AppError::BadRequest(
                "give a preset or an asset, not both".into(),
            ));
        }
        (Some(asset), None) => {
            // Validate by reading it; store it as written back (canonical layers).
            let model = brdf::highlight_asset::from_asset(asset)
                .map_err(|e| AppError::BadHighlight(e.to_string()))?;
            let name = asset.name.clone().unwrap_or_else(|| "highlight".into());
            (
                brdf::highlight_asset::to_asset(&model, asset.name.clone())
                    .map_err(|e| AppError::Internal(e.to_string()))?,
                name,
            )
        }
        (None, preset) => {
            let preset = preset.as_deref().unwrap_or("circle");
            let points = new
                .points
                .unwrap_or(brdf::highlight_asset::DEFAULT_POINTS as u32);
            if !(3..=brdf::highlight::MAX_POINTS as u32).contains(&points) {
                return Err(AppError::BadRequest(format!(
                    "points {points} is outside [3, {}]",
                    brdf::highlight::MAX_POINTS
                )));
            }
            let model = brdf::highlight_asset::preset(preset, points as usize)
                .map_err(|e| AppError::BadHighlight(e.to_string()))?;
            (
                brdf::highlight_asset::to_asset(&model, Some(preset.into()))
                    .map_err(|e| AppError::Internal(e.to_string()))?,
                preset.to_string(),
            )
        }
    };
    let name = new.name.clone().unwrap_or(default_name);
    limits::check_name("name", &name)?;
    if let Some(tags) = &new.tags {
        limits::check_tags(tags)?;
    }
    limits::check_numbers("asset", &asset).map_err(AppError::BadHighlight)?;
    let record = state
        .store
        .create_highlight(
            NewHighlightVersion {
                name,
                tags: new.tags.clone().unwrap_or_default(),
                base_version: 0,
                edits: Vec::new(),
                asset,
                shared: None,
                archived: None,
                note: String::new(),
            },
            caller.team.clone(),
        )
        .await?;
    Ok((StatusCode::CREATED, Json(record)))
}

#[utoipa::path(get, operation_id = "list_highlights", path = "/v1/highlights", tag = "highlights",
    params(("archived" = Option<bool>, Query, description = "true: the archived highlights instead (default false)")),
    responses((status = 200, description = "Every visible highlight, newest first", body = [HighlightSummary]),
        (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn list(
    State(state): State<AppState>,
    caller: Caller,
    Checked(q): Checked<HighlightListQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let list = state
        .store
        .highlights(caller.team.clone(), q.archived.unwrap_or(false))
        .await?;
    Ok(json_with_etag(&headers, &list))
}

#[utoipa::path(get, operation_id = "read_highlight", path = "/v1/highlights/{id}", tag = "highlights",
    params(("id" = String, Path, description = "Highlight id"),
        ("version" = Option<u32>, Query, description = "Version (default: latest)")),
    responses((status = 200, description = "The asset at that version, with the edits that made it", body = HighlightRecord),
        (status = 404, description = "Unknown highlight", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<VersionQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let h = visible(&state, &caller, &id, version_of(q.version.as_deref())?).await?;
    Ok(json_with_etag(&headers, &h))
}

#[utoipa::path(patch, operation_id = "patch_highlight", path = "/v1/highlights/{id}", tag = "highlights", request_body = HighlightPatch,
    params(("id" = String, Path, description = "Highlight id")),
    responses((status = 200, description = "The new version", body = HighlightRecord),
        (status = 400, description = "An invalid edit (named by its index), or edits past --max-edit-megaops; nothing is stored", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown highlight or version", body = proto::Problem, content_type = "application/problem+json"),
        (status = 409, description = "Edited concurrently; reload and retry", body = proto::Problem, content_type = "application/problem+json"),
        (status = 408, description = "The edits ran past the request timeout and were stopped; nothing is stored", body = proto::Problem, content_type = "application/problem+json"),
        (status = 412, description = "If-Match names an ETag that is no longer the highlight's", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn patch(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
    JsonBody(p): JsonBody<HighlightPatch>,
) -> Result<Response, AppError> {
    let latest = visible(&state, &caller, &id, None).await?;
    caller.require_owner("highlight", &id, latest.team.as_deref())?;
    // `If-Match` with the ETag a GET of the highlight gave: refused (412) unless it is
    // still the latest version; the store's write is conditional on that version.
    let etag = || {
        serde_json::to_vec(&latest)
            .map(|body| super::etag_of(&body))
            .map_err(|e| AppError::Internal(e.to_string()))
    };
    let if_match = super::check_if_match(&headers, "highlight", &id, async || etag()).await?;
    // A note alone describes no change.
    if p == (HighlightPatch {
        note: p.note.clone(),
        ..HighlightPatch::default()
    }) {
        return Err(AppError::BadRequest(
            "the patch changes nothing: give edits, revert_to, name, tags, shared or archived"
                .into(),
        ));
    }
    if let Some(note) = &p.note {
        limits::check_note(note)?;
    }
    if let Some(tags) = &p.tags {
        limits::check_tags(tags)?;
    }
    if p.edits.len() > 256 {
        return Err(AppError::BadRequest(format!(
            "{} edits in one patch; at most 256",
            p.edits.len()
        )));
    }
    // The starting point: the latest version, or the one being reverted to.
    let (base_version, base) = match p.revert_to {
        Some(v) => (v, visible(&state, &caller, &id, Some(v)).await?.asset),
        None => (latest.version, latest.asset.clone()),
    };
    let edits = p.edits.clone();
    let note =
        super::patch_note(p.note.as_deref(), p.archived, latest.archived).unwrap_or_default();
    let name = p.name.clone().unwrap_or_else(|| latest.name.clone());
    limits::check_name("name", &name)?;
    // Every number of the list within range before anything is applied (a radius of
    // 1e300 is refused as a stored one would be).
    limits::check_numbers("edits", &edits).map_err(AppError::BadHighlight)?;
    let max_edit_megaops = state.config.max_edit_megaops;
    let asset = budget::blocking(&state, move |stop| {
        let mut model = brdf::highlight_asset::from_asset(&base)
            .map_err(|e| AppError::Internal(format!("the stored asset is unreadable: {e}")))?;
        // The whole list is costed before its first edit runs.
        budget::check_edits(max_edit_megaops, &model, &edits)?;
        for (i, edit) in edits.iter().enumerate() {
            stop.check()?;
            brdf::highlight_asset::apply(&mut model, edit)
                .map_err(|e| AppError::BadHighlight(format!("edits[{i}]: {e}")))?;
        }
        stop.check()?;
        brdf::highlight_asset::to_asset(&model, base.name.clone())
            .map_err(|e| AppError::Internal(e.to_string()))
    })
    .await?;
    limits::check_numbers("asset", &asset).map_err(AppError::BadHighlight)?;
    let record = state
        .store
        .add_highlight_version(
            &id,
            latest.latest_version,
            NewHighlightVersion {
                name,
                tags: p.tags.clone().unwrap_or_else(|| latest.tags.clone()),
                base_version,
                edits: p.edits.clone(),
                asset,
                shared: p.shared,
                archived: p.archived,
                note,
            },
        )
        .await?;
    match record {
        Some(r) => Ok(Json(r).into_response()),
        None if if_match != super::IfMatch::Absent => Err(AppError::PreconditionFailed {
            what: "highlight",
            etag: etag()?,
            id,
        }),
        None => {
            let now = state
                .store
                .highlight(&id, None)
                .await?
                .map_or(latest.latest_version, |h| h.latest_version);
            Err(AppError::EditConflict {
                what: "highlight",
                id,
                latest: now,
            })
        }
    }
}

#[utoipa::path(get, operation_id = "preview_highlight", path = "/v1/highlights/{id}/preview.png", tag = "highlights",
    params(("id" = String, Path, description = "Highlight id"),
        ("scene" = Option<String>, Query, description = "sphere (default), plane or shader_ball"),
        ("light" = Option<String>, Query, description = "env (default), sun or point"),
        ("size" = Option<u32>, Query, description = "Side in pixels, 16..=2048 (default 512)"),
        ("spp" = Option<u32>, Query, description = "Environment samples per pixel, 1..=--max-preview-spp (default: progressive, until the noise is ~1/255 or a second has passed; X-Specula-Samples-Per-Pixel says how many)"),
        ("version" = Option<u32>, Query, description = "Version (default: latest)")),
    responses((status = 200, description = "PNG; X-Specula-Renderer says gpu or cpu", content_type = "image/png"),
        (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown highlight", body = proto::Problem, content_type = "application/problem+json"),
        (status = 429, description = "Render queue full", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn preview(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<PresetQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let version = version_of(q.version.as_deref())?;
    render_preset(
        &state,
        &caller,
        &headers,
        &q,
        MaterialRef::Highlight {
            id: id.into(),
            version,
        },
    )
    .await
}
