//! A material or a highlight for the tools studios render with:
//! `GET /v1/{materials,highlights}/{id}/interchange`, its OpenPBR Surface approximation
//! (fitted by Elog, with its Elog beside the material's own), and
//! `GET /v1/{materials,highlights}/{id}/export/{format}`, that approximation as
//! MaterialX (`mtlx`, `?shader=standard_surface` for older tools), glTF 2.0 (`gltf`, a
//! `.glb` sphere) or USD (`usd`). The approximation takes a second or so of CPU: it is
//! made once per version, one at a time server-wide, and kept in the render cache under
//! the item's id and version; the files are written from it on request. A highlight has
//! no measurement: its approximation is judged against the highlight itself.

use axum::Router;
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use brdf::interchange::Format;
use proto::{HighlightRecord, Interchange, Material};
use render::material::RenderMaterial;
use tokio::sync::Semaphore;

use super::query::{Checked, ExportFileQuery, VersionQuery};
use super::{AppState, Caller, with_etag};
use crate::digest::sha256_hex;
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/materials/{id}/interchange", get(read_interchange))
        .route("/v1/materials/{id}/export/{format}", get(export))
        .route(
            "/v1/highlights/{id}/interchange",
            get(read_highlight_interchange),
        )
        .route("/v1/highlights/{id}/export/{format}", get(export_highlight))
}

/// What an approximation is made of: a library material or a highlight asset, at one
/// version.
enum Subject {
    Material(Box<Material>),
    Highlight(Box<HighlightRecord>),
}

impl Subject {
    /// (`material` or `highlight`, id, version).
    fn key(&self) -> (&'static str, String, u32) {
        match self {
            Subject::Material(m) => ("material", m.id.to_string(), m.version),
            Subject::Highlight(h) => ("highlight", h.id.to_string(), h.version),
        }
    }

    fn name(&self) -> &str {
        match self {
            Subject::Material(m) => &m.name,
            Subject::Highlight(h) => &h.name,
        }
    }
}

/// Approximations fitted at once, server-wide: the others wait their turn.
static FITTING: Semaphore = Semaphore::const_new(1);

/// The cache's name for an approximation: bump the suffix when the fit changes.
fn cache_name(subject: &Subject) -> String {
    let (kind, id, version) = subject.key();
    match kind {
        "material" => format!("interchange-v1-{id}-{version}.json"),
        _ => format!("interchange-v1-{kind}-{id}-{version}.json"),
    }
}

/// The approximation of `subject`, from the cache or fitted now.
async fn interchange_of(state: &AppState, subject: &Subject) -> Result<Interchange, AppError> {
    let name = cache_name(subject);
    let cache = state.store.render_cache();
    let cached = async || {
        cache
            .get(&name)
            .await
            .and_then(|bytes| serde_json::from_slice::<Interchange>(&bytes).ok())
    };
    if let Some(found) = cached().await {
        return Ok(found);
    }
    // One fit at a time: a request that waited behind the same version's fit finds it
    // cached when its turn comes, and reads no measurement.
    let _turn = FITTING
        .acquire()
        .await
        .map_err(|e| AppError::Internal(e.to_string()))?;
    if let Some(found) = cached().await {
        return Ok(found);
    }
    // A material is fitted on its measurement's directions and judged against it; a
    // highlight against itself.
    let source = match subject {
        Subject::Material(m) => {
            let measurement = match &m.measurement {
                Some(id) => Some(super::measurements::load_measurement(state, id).await?),
                None => None,
            };
            Ok((m.document.clone(), measurement))
        }
        Subject::Highlight(h) => Err(h.asset.clone()),
    };
    let approx = tokio::task::spawn_blocking(move || match source {
        Ok((document, measurement)) => {
            RenderMaterial::interchange_of_document(&document, measurement.as_ref())
        }
        Err(asset) => RenderMaterial::from_highlight(&asset)
            .map(|h| h.interchange(None, None, brdf::interchange::Hint::None)),
    })
    .await
    .map_err(|e| AppError::Internal(e.to_string()))?
    .map_err(|e| AppError::Internal(e.to_string()))?;
    match serde_json::to_vec(&approx) {
        Ok(bytes) => {
            if let Err(e) = cache.put(&name, bytes).await {
                tracing::warn!(error = %e, "caching an approximation failed");
            }
        }
        Err(e) => tracing::warn!(error = %e, "serialising an approximation failed"),
    }
    Ok(approx)
}

/// The ETag of what is derived from `subject` by `what`.
fn etag_of(subject: &Subject, what: &str) -> String {
    let name = format!("{}:{what}", cache_name(subject));
    format!("\"{}\"", &sha256_hex(name.as_bytes())[..32])
}

/// The approximation of `subject` as JSON, with an ETag.
async fn interchange_response(
    state: &AppState,
    subject: Subject,
    headers: &HeaderMap,
) -> Result<Response, AppError> {
    let etag = etag_of(&subject, "json");
    if super::etag_matches(headers, &etag) {
        return Ok(with_etag(headers, &etag, Response::default));
    }
    let approx = interchange_of(state, &subject).await?;
    Ok(with_etag(headers, &etag, || {
        axum::Json(approx).into_response()
    }))
}

/// The approximation of `subject` in `format`, with an ETag, as an attachment.
async fn export_response(
    state: &AppState,
    subject: Subject,
    format: Format,
    headers: &HeaderMap,
) -> Result<Response, AppError> {
    let etag = etag_of(&subject, format.key());
    if super::etag_matches(headers, &etag) {
        return Ok(with_etag(headers, &etag, Response::default));
    }
    let approx = interchange_of(state, &subject).await?;
    let (kind, id, version) = subject.key();
    let title = format!("Specula {kind} {id} \"{}\" v{version}", subject.name());
    let bytes = format.write(subject.name(), &title, &approx);
    let filename = format!("{id}-v{version}.{}", format.extension());
    Ok(super::exports::attachment(
        headers,
        &etag,
        format.content_type(),
        bytes,
        &filename,
    ))
}

#[utoipa::path(get, operation_id = "read_material_interchange", path = "/v1/materials/{id}/interchange", tag = "materials",
    params(("id" = String, Path, description = "Material id"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)")),
    responses((status = 200, description = "The material's OpenPBR Surface approximation, with its Elog beside the material's own", body = Interchange),
        (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material or version", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read_interchange(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<VersionQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let version = super::previews::version_of(q.version.as_deref())?;
    let m = super::materials::visible(&state, &caller, &id, version).await?;
    interchange_response(&state, Subject::Material(Box::new(m)), &headers).await
}

#[utoipa::path(get, operation_id = "export_material", path = "/v1/materials/{id}/export/{format}", tag = "materials",
    params(("id" = String, Path, description = "Material id"),
        ("format" = String, Path, description = "mtlx (MaterialX 1.39), gltf (glTF 2.0 binary: a sphere carrying the material) or usd (USD text: UsdPreviewSurface with the MaterialX network as the mtlx render context)"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)"),
        ("shader" = Option<String>, Query, description = "mtlx only: open_pbr_surface (default) or standard_surface")),
    responses((status = 200, description = "The material's OpenPBR approximation in that format; its errors are in the file's metadata", content_type = "application/octet-stream"),
        (status = 400, description = "Unknown format or shader, or an invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material or version", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn export(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, format)): Path<(String, String)>,
    Checked(q): Checked<ExportFileQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let format = Format::parse(&format, q.shader.as_deref()).map_err(AppError::BadRequest)?;
    let version = super::previews::version_of(q.version.as_deref())?;
    let m = super::materials::visible(&state, &caller, &id, version).await?;
    export_response(&state, Subject::Material(Box::new(m)), format, &headers).await
}

#[utoipa::path(get, operation_id = "read_highlight_interchange", path = "/v1/highlights/{id}/interchange", tag = "highlights",
    params(("id" = String, Path, description = "Highlight id"),
        ("version" = Option<u32>, Query, description = "Highlight version (default: latest)")),
    responses((status = 200, description = "The highlight's OpenPBR Surface approximation, judged against the highlight itself", body = Interchange),
        (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown highlight or version", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn read_highlight_interchange(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<VersionQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let version = super::previews::version_of(q.version.as_deref())?;
    let h = super::highlights::visible(&state, &caller, &id, version).await?;
    interchange_response(&state, Subject::Highlight(Box::new(h)), &headers).await
}

#[utoipa::path(get, operation_id = "export_highlight", path = "/v1/highlights/{id}/export/{format}", tag = "highlights",
    params(("id" = String, Path, description = "Highlight id"),
        ("format" = String, Path, description = "mtlx, gltf or usd, as for materials"),
        ("version" = Option<u32>, Query, description = "Highlight version (default: latest)"),
        ("shader" = Option<String>, Query, description = "mtlx only: open_pbr_surface (default) or standard_surface")),
    responses((status = 200, description = "The highlight's OpenPBR approximation in that format; its errors are in the file's metadata", content_type = "application/octet-stream"),
        (status = 400, description = "Unknown format or shader, or an invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown highlight or version", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn export_highlight(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, format)): Path<(String, String)>,
    Checked(q): Checked<ExportFileQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let format = Format::parse(&format, q.shader.as_deref()).map_err(AppError::BadRequest)?;
    let version = super::previews::version_of(q.version.as_deref())?;
    let h = super::highlights::visible(&state, &caller, &id, version).await?;
    export_response(&state, Subject::Highlight(Box::new(h)), format, &headers).await
}
