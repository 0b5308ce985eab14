//! `/v1/materials`: the library. Read by id (latest or a given version), list and
//! search, and `PATCH` name, description, tags or the document itself (an edit from the
//! Studio's curve editor, checked and re-measured), each change a new version.

use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::Response;
use axum::routing::get;
use axum::{Json, Router};
use proto::{Material, MaterialPatch};

use super::bodies::CachedBody;
use super::query::{Checked, MaterialListQuery};
use super::{AppState, Caller, JsonBody, json_with_etag, limits};
use crate::error::AppError;
use crate::store::MaterialQuery;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/materials", get(list))
        .route("/v1/materials/{id}", get(read).patch(patch))
        .route("/v1/materials/{id}/versions/{version}", get(read_version))
}

#[utoipa::path(get, operation_id = "list_materials", path = "/v1/materials", tag = "materials",
    params(("tag" = Option<String>, Query, description = "Only materials with this tag"),
        ("q" = Option<String>, Query, description = "Text in name or description"),
        ("form" = Option<String>, Query, description = "curves, surface, bezier or analytic"),
        ("sort" = Option<String>, Query, description = "created (default, newest first), name, or error: by Elog (SPEC §10), lowest first, materials without one (no measurement) last"),
        ("archived" = Option<bool>, Query, description = "true: the archived materials instead of the library (default false)"),
        ("stale" = Option<bool>, Query, description = "true: only the materials that must be refitted, made by an import since found wrong (their stale_import says why)")),
    responses((status = 200, description = "The library", body = Vec<proto::MaterialSummary>), (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn list(
    State(state): State<AppState>,
    caller: Caller,
    Checked(q): Checked<MaterialListQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let form = match q.form.as_deref() {
        None | Some("") => None,
        Some("curves") => Some(proto::Form::Curves),
        Some("surface") => Some(proto::Form::Surface),
        Some("bezier") => Some(proto::Form::Bezier),
        Some("analytic") => Some(proto::Form::Analytic),
        Some(other) => {
            return Err(AppError::BadRequest(format!(
                "form={other:?}: expected curves, surface, bezier or analytic"
            )));
        }
    };
    let sort = match q.sort.as_deref() {
        None | Some("") => None,
        Some(s @ ("name" | "created" | "error")) => Some(s.to_string()),
        Some(other) => {
            return Err(AppError::BadRequest(format!(
                "sort={other:?}: expected name, created or error"
            )));
        }
    };
    let query = MaterialQuery {
        tag: q.tag.filter(|t| !t.is_empty()),
        text: q.q.filter(|t| !t.is_empty()),
        form,
        sort,
        viewer: caller.team.clone(),
        archived: q.archived.unwrap_or(false),
        stale: q.stale.unwrap_or(false),
    };
    let list = state.store.materials(query).await?;
    Ok(json_with_etag(&headers, &list))
}

/// The serialised body of a material (at `version`, or its latest) the caller may see,
/// from the cache (`bodies`) or read from the store and cached; another team's unshared
/// material is reported as not found, as by [`visible`].
async fn cached(
    state: &AppState,
    caller: &Caller,
    id: &str,
    version: Option<u32>,
) -> Result<std::sync::Arc<CachedBody>, AppError> {
    let body = match state.bodies.get(id, version) {
        Some(body) => body,
        None => {
            let generation = state.bodies.generation();
            match state.store.material(id, version).await? {
                Some(m) => state
                    .bodies
                    .put(generation, version, &m)
                    .map_err(|e| AppError::Internal(format!("serialising the material: {e}")))?,
                None => return Err(not_found(id, version)),
            }
        }
    };
    if caller.can_see(body.team.as_deref(), body.shared) {
        Ok(body)
    } else {
        Err(not_found(id, version))
    }
}

/// The 404 of a material, or of one of its versions.
fn not_found(id: &str, version: Option<u32>) -> AppError {
    match version {
        Some(n) => AppError::NotFound {
            what: "material version",
            id: format!("{id} v{n}"),
        },
        None => AppError::NotFound {
            what: "material",
            id: id.into(),
        },
    }
}

/// A material (at `version`, or its latest) the caller may see; another team's unshared
/// material is reported as not found.
pub(super) async fn visible(
    state: &AppState,
    caller: &Caller,
    id: &str,
    version: Option<u32>,
) -> Result<Material, AppError> {
    match state.store.material(id, version).await? {
        Some(m) if caller.can_see(m.team.as_deref(), m.shared) => Ok(m),
        _ => Err(not_found(id, version)),
    }
}

#[utoipa::path(get, operation_id = "read_material", path = "/v1/materials/{id}", tag = "materials", params(("id" = String, Path, description = "Material id")),
    responses((status = 200, description = "The latest version", body = Material),
        (status = 304, description = "Not modified (If-None-Match)"), (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    Ok(cached(&state, &caller, &id, None).await?.response(&headers))
}

#[utoipa::path(get, operation_id = "read_material_version", path = "/v1/materials/{id}/versions/{version}", tag = "materials",
    params(("id" = String, Path, description = "Material id"), ("version" = u32, Path, description = "Version, from 1")),
    responses((status = 200, description = "That version", body = Material),
        (status = 304, description = "Not modified (If-None-Match)"), (status = 404, description = "Unknown material or version", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read_version(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, version)): Path<(String, String)>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let n: u32 = version.parse().ok().filter(|n| *n >= 1).ok_or_else(|| {
        AppError::BadRequest(format!("version {version:?} is not a positive integer"))
    })?;
    Ok(cached(&state, &caller, &id, Some(n))
        .await?
        .response(&headers))
}

#[utoipa::path(patch, operation_id = "patch_material", path = "/v1/materials/{id}", tag = "materials", params(("id" = String, Path, description = "Material id")),
    request_body = MaterialPatch,
    responses((status = 200, description = "The new version", body = Material),
        (status = 400, description = "Invalid patch or document", body = proto::Problem, content_type = "application/problem+json"), (status = 409, description = "The material moved on since base_version", body = proto::Problem, content_type = "application/problem+json"), (status = 412, description = "If-Match names an ETag that is no longer the material's", body = proto::Problem, content_type = "application/problem+json"), (status = 503, description = "The store is busy; retry after Retry-After seconds", body = proto::Problem, content_type = "application/problem+json"), (status = 403, description = "Not the owner", body = proto::Problem, content_type = "application/problem+json"), (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn patch(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
    JsonBody(p): JsonBody<MaterialPatch>,
) -> Result<Json<Material>, AppError> {
    caller.require_write()?;
    // A note alone describes no change.
    if p == (MaterialPatch {
        base_version: p.base_version,
        note: p.note.clone(),
        ..MaterialPatch::default()
    }) {
        return Err(AppError::BadRequest(
            "the patch changes nothing: give name, description, tags, shared, archived, document or revert_to"
                .into(),
        ));
    }
    if p.document.is_some() && p.revert_to.is_some() {
        return Err(AppError::BadRequest(
            "give document or revert_to, not both: a revert restores an earlier version's document"
                .into(),
        ));
    }
    if let Some(note) = &p.note {
        limits::check_note(note)?;
    }
    if let Some(name) = &p.name {
        limits::check_name("name", name)?;
    }
    if let Some(description) = &p.description {
        limits::check_description(description)?;
    }
    if let Some(tags) = &p.tags {
        limits::check_tags(tags)?;
    }
    let current = visible(&state, &caller, &id, None).await?;
    caller.require_owner("material", &id, current.team.as_deref())?;
    // `If-Match` with the ETag a GET gave (the body cache's): the patch applies to that
    // version only (the store's compare-and-set on its version, as `base_version` does).
    let etag = async || Ok(cached(&state, &caller, &id, None).await?.etag.clone());
    let if_match = super::check_if_match(&headers, "material", &id, etag).await?;
    let pinned = matches!(if_match, super::IfMatch::Current(_));
    let mut p = p;
    if let super::IfMatch::Current(etag) = if_match {
        if p.base_version.is_some_and(|b| b != current.latest_version) {
            return Err(AppError::PreconditionFailed {
                what: "material",
                id,
                etag,
            });
        }
        p.base_version = Some(current.latest_version);
    }
    if let Some(v) = p.revert_to
        && (v == 0 || v > current.latest_version)
    {
        return Err(AppError::NotFound {
            what: "material version",
            id: format!("{id} v{v}"),
        });
    }
    p.note = super::patch_note(p.note.as_deref(), p.archived, current.archived);
    if let Some(doc) = p.document.take() {
        p.document = Some(checked_document(&state, &current, doc).await?);
    }
    let base = p.base_version;
    let patched = state.store.patch_material(&id, p).await;
    // Forget whatever the write did: a failed write may have half happened.
    state.bodies.forget(&id);
    match patched? {
        Some(m) => Ok(Json(m)),
        None => match state.store.material(&id, None).await? {
            Some(_) if pinned => Err(AppError::PreconditionFailed {
                what: "material",
                etag: cached(&state, &caller, &id, None).await?.etag.clone(),
                id,
            }),
            Some(now) if base.is_some() => Err(AppError::EditConflict {
                what: "material",
                id,
                latest: now.latest_version,
            }),
            _ => Err(AppError::NotFound {
                what: "material",
                id,
            }),
        },
    }
}

/// Validates an edited document as a material file is validated, checks that σ stays
/// finite and ≥ 0 over the whole (r, s) triangle (`brdf::fit::check_sigma`, on the fit's
/// own validation set: an edit must not make a pole or a negative lobe), and recomputes
/// the document's errors (SPEC §7 for the ISF, the raw sample errors for an analytic
/// model) against the material's measurement, when it has one: an edit reports how far
/// it moved from the data.
async fn checked_document(
    state: &AppState,
    current: &Material,
    doc: proto::MaterialDocument,
) -> Result<proto::MaterialDocument, AppError> {
    let bad = |e: String| AppError::BadDocument(e);
    check_renderable(&doc).map_err(bad)?;
    check_poles(&doc).map_err(bad)?;
    if let proto::MaterialDocument::Analytic(a) = &doc {
        brdf::analytic_fit::models_of(a).map_err(|e| bad(e.to_string()))?;
    }
    let Some(measurement) = &current.measurement else {
        return Ok(doc);
    };
    let m = super::measurements::load_measurement(state, measurement).await?;
    tokio::task::spawn_blocking(move || {
        let mut doc = doc;
        brdf::fit::remeasure(&mut doc, &m).map(|()| doc)
    })
    .await
    .map_err(|e| AppError::Internal(e.to_string()))?
    .map_err(|e| AppError::Internal(e.to_string()))
}

/// An ISF document's σ finite, ≥ 0 and within ±[`limits::MAX_NUMBER`] over the whole
/// (r, s) triangle (`brdf::fit::check_sigma`): no pole, no negative lobe.
fn check_poles(doc: &proto::MaterialDocument) -> Result<(), String> {
    match doc {
        proto::MaterialDocument::Isf(d) => {
            let model = brdf::model::IsfModel::from_material(d).map_err(|e| e.to_string())?;
            brdf::fit::check_sigma(&model, limits::MAX_NUMBER).map_err(|e| e.to_string())
        }
        proto::MaterialDocument::Analytic(_) => Ok(()),
    }
}

/// The checks every material document passes before it is stored or rendered, whether
/// a `PATCH` brings it or a posted scene holds it inline: [`check_renderable`] and
/// [`check_poles`].
pub(super) fn check_document(doc: &proto::MaterialDocument) -> Result<(), String> {
    check_renderable(doc)?;
    check_poles(doc)
}

/// Every number of the document within ±[`limits::MAX_NUMBER`], and the document
/// exports to every shader language: an edit the renderer or an export would refuse is
/// refused here, before it is stored.
fn check_renderable(doc: &proto::MaterialDocument) -> Result<(), String> {
    limits::check_numbers("document", doc)?;
    let material = render::RenderMaterial::from_document(doc).map_err(|e| e.to_string())?;
    for name in render::codegen::ExportTarget::NAMES {
        if let Some(target) = render::codegen::ExportTarget::parse(name) {
            material
                .export(target, "check")
                .map_err(|e| format!("the {name} export fails: {e}"))?;
        }
    }
    Ok(())
}
