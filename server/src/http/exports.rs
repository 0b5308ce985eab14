//! Exports a renderer outside Specula loads: `GET /v1/materials/{id}/export.bsdf`, the
//! material (its fit, or with `measured=true` its measurement) as an RGL `.bsdf` tensor
//! file, which Mitsuba 3's `measured` plugin renders. A file takes a second or two of
//! CPU to tabulate: exports are made one at a time and kept in the render cache under
//! the material's id and version, so a repeated download costs a blob read.

use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use render::material::RenderMaterial;
use tokio::sync::Semaphore;

use super::query::{Checked, ExportQuery};
use super::{AppState, Caller, with_etag};
use crate::digest::sha256_hex;
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new().route("/v1/materials/{id}/export.bsdf", get(export_rgl))
}

/// Exports tabulated at once, server-wide: the others wait their turn.
static TABULATING: Semaphore = Semaphore::const_new(1);

/// The cache's name for an export: bump the suffix when the writer changes.
fn cache_name(id: &str, version: u32, measured: bool) -> String {
    let what = if measured { "measurement" } else { "fit" };
    format!("rgl-export-v1-{id}-{version}-{what}.bsdf")
}

#[utoipa::path(get, operation_id = "export_material_rgl", path = "/v1/materials/{id}/export.bsdf", tag = "materials",
    params(("id" = String, Path, description = "Material id"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)"),
        ("measured" = Option<bool>, Query, description = "true: the material's measurement instead of its fit")),
    responses((status = 200, description = "An RGL .bsdf tensor file (Dupuy & Jakob 2018), as Mitsuba 3's measured plugin loads it", content_type = "application/octet-stream"),
        (status = 400, description = "Invalid query, or a measurement that cannot be tabulated", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material, or no measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn export_rgl(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<ExportQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let version = super::previews::version_of(q.version.as_deref())?;
    let measured = q.measured.unwrap_or(false);
    let m = super::materials::visible(&state, &caller, &id, version).await?;
    if measured && m.measurement.is_none() {
        return Err(AppError::NotFound {
            what: "measurement",
            id: format!("of material {}", m.id),
        });
    }
    // The name says what the bytes are (material, version, fit or measurement, the
    // writer's version), so the ETag comes from it: a 304 reads no blob and hashes no
    // 6 MB file.
    let name = cache_name(&m.id, m.version, measured);
    let etag = format!("\"{}\"", &sha256_hex(name.as_bytes())[..32]);
    if super::etag_matches(&headers, &etag) {
        // It matches, so with_etag answers 304 and never makes a body.
        return Ok(with_etag(&headers, &etag, Response::default));
    }
    let cache = state.store.render_cache();
    let bytes = match cache.get(&name).await {
        Some(bytes) => bytes,
        None => {
            // A measurement of scattered samples is resampled onto the MERL grid first,
            // as `specula convert` does (inside the blocking task: it takes a while).
            let source = match &m.measurement {
                Some(measurement) if measured => {
                    Err(super::measurements::load_measurement(&state, measurement).await?)
                }
                _ => Ok(RenderMaterial::from_document(&m.document)
                    .map_err(|e| AppError::Internal(e.to_string()))?),
            };
            let description = format!(
                "Specula material {} \"{}\" v{}{}",
                m.id,
                m.name,
                m.version,
                if measured { ", its measurement" } else { "" }
            );
            let _turn = TABULATING
                .acquire()
                .await
                .map_err(|e| AppError::Internal(e.to_string()))?;
            let bytes = tokio::task::spawn_blocking(move || {
                let material = match source {
                    Ok(fit) => fit,
                    Err(data) => {
                        let grid =
                            brdf::measured::merl_grid(data, brdf::measured::EXPORT_RESAMPLE_RADIUS);
                        RenderMaterial::measured(brdf::Measurement::Merl(grid))?
                    }
                };
                material.rgl_bsdf(&description)
            })
            .await
            .map_err(|e| AppError::Internal(e.to_string()))?
            .map_err(|e| AppError::Internal(e.to_string()))?;
            if let Err(e) = cache.put(&name, bytes.clone()).await {
                tracing::warn!(error = %e, "caching an export failed");
            }
            bytes
        }
    };
    let filename = format!(
        "{}-v{}{}.bsdf",
        m.id,
        m.version,
        if measured { "-measured" } else { "" }
    );
    Ok(attachment(
        &headers,
        &etag,
        "application/octet-stream",
        bytes,
        &filename,
    ))
}

/// A downloadable file: `bytes` of `content_type`, with its ETag (304 when
/// `If-None-Match` holds it) and a `Content-Disposition` naming `filename`.
pub(super) fn attachment(
    headers: &HeaderMap,
    etag: &str,
    content_type: &'static str,
    bytes: impl Into<axum::body::Body>,
    filename: &str,
) -> Response {
    let body: axum::body::Body = bytes.into();
    let mut response = with_etag(headers, etag, || {
        (
            [(header::CONTENT_TYPE, HeaderValue::from_static(content_type))],
            body,
        )
            .into_response()
    });
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{filename}\"")) {
        response
            .headers_mut()
            .insert(header::CONTENT_DISPOSITION, v);
    }
    response
}
