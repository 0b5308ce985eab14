//! `GET /v1/measurements/{id}/comparison`: ISF budgets and analytic models fitted side by
//! side on a stored measurement, with the same ISF-space metrics, as JSON (`.csv`, a
//! chart in `.png`, and measured | best ISF | best analytic in `-render.png`). The fits
//! run on the render queue (bounded; 429 when full) and the table is cached on disk under
//! the hash of the measurement and the settings, so a repeat is free. A comparison that
//! outlives the request timeout still finishes and is cached: retry to get it.

use std::ops::ControlFlow;
use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use brdf::compare::CompareOptions;
use proto::Comparison;

use super::previews::png_response;
use super::query::{Checked, ComparisonQuery, ComparisonRenderQuery};
use super::{AppState, Caller};
use crate::digest::parts_hex;
use crate::error::AppError;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/measurements/{id}/comparison", get(json))
        .route("/v1/measurements/{id}/comparison.csv", get(csv))
        .route("/v1/measurements/{id}/comparison.png", get(chart))
        .route(
            "/v1/measurements/{id}/comparison-render.png",
            get(side_by_side),
        )
}

const DEFAULT_BUDGETS: &str = "4,8";
const DEFAULT_MODELS: &str = "ggx,blinn-phong";

/// The settings of a query, checked, and the cache key of the table they give.
fn settings(
    state: &AppState,
    id: &str,
    q: &ComparisonQuery,
) -> Result<(CompareOptions, String), AppError> {
    let budgets = q.budgets.as_deref().unwrap_or(DEFAULT_BUDGETS);
    let models = q.models.as_deref().unwrap_or(DEFAULT_MODELS);
    let lobes = match &q.lobes {
        None => 1,
        Some(l) => l
            .parse::<u32>()
            .map_err(|_| AppError::BadRequest(format!("lobes={l:?}: expected 1 or 2")))?,
    };
    let mut opts = CompareOptions::parse(budgets, models, lobes)
        .map_err(|e| AppError::BadRequest(e.to_string()))?;
    let budget =
        std::time::Duration::try_from_secs_f64(state.config.fit_time_budget_s.clamp(1.0, 600.0))
            .unwrap_or(std::time::Duration::from_secs(60));
    opts.isf.time_budget = budget;
    opts.analytic.time_budget = budget;
    // The key holds the parsed settings, so "4, 8" and "4,8" share one entry.
    let canonical = format!(
        "{:?}|{:?}|{}|{}",
        opts.budgets,
        opts.models.iter().map(|m| m.name()).collect::<Vec<_>>(),
        opts.lobes,
        state.config.fit_time_budget_s
    );
    // 2: RGL import v2 changed the data an RGL measurement's comparison fits.
    let key = parts_hex(&[b"specula-comparison-2", id.as_bytes(), canonical.as_bytes()]);
    Ok((opts, key))
}

/// The comparison's table, from the cache or computed on the render queue.
async fn comparison(
    state: &AppState,
    caller: &Caller,
    id: &str,
    q: &ComparisonQuery,
) -> Result<(Comparison, String), AppError> {
    let (opts, key) = settings(state, id, q)?;
    let info = state
        .store
        .measurement(id, caller.team.clone())
        .await?
        .ok_or_else(|| AppError::NotFound {
            what: "measurement",
            id: id.into(),
        })?;
    // Computing one runs several fits: expensive work, for writing tokens only.
    if !caller.can_write && !state.renders.is_cached(&key, "json").await {
        return Err(AppError::Forbidden(
            "this comparison is not computed yet, and computing it runs fits: a read-only token may only read computed comparisons".into(),
        ));
    }
    let measurement_id = id.to_string();
    // The measurement is read only when the comparison is not cached, on its thread.
    let (store, runtime) = (state.store.clone(), tokio::runtime::Handle::current());
    let done = state
        .renders
        .run_cached(&key, "json", move |_, cancel| {
            let measurement =
                super::measurements::load_measurement_blocking(&*store, &runtime, &measurement_id)?;
            let source = brdf::fit::Source {
                sha256: measurement_id.clone(),
                conversion: brdf::measured::conversion_of(&info.format),
                format: info.format.clone(),
                name: info.name.clone(),
            };
            let started = std::time::Instant::now();
            // The client leaving stops the fit in progress (DCA steps check the flag)
            // and the comparison.
            let go_on = || {
                if cancel.is_cancelled() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            };
            let stop_when_cancelled = |_: &brdf::fit::FitEvent| go_on();
            let outcome = brdf::compare::compare(&measurement, &source, &opts, &stop_when_cancelled, &|row| {
                tracing::info!(method = %row.method, e2 = row.e2, einf = row.einf, wall_ms = row.wall_ms, "comparison fit");
                go_on()
            })
            .map_err(|e| AppError::BadRequest(format!("comparing fits: {e}")))?;
            let json = serde_json::to_vec(&outcome.to_proto(&measurement_id))
                .map_err(|e| AppError::Internal(e.to_string()))?;
            Ok((
                json,
                proto::RenderStats {
                    renderer: "fit".into(),
                    device: "cpu".into(),
                    pipelines: 0,
                    pipelines_created: 0,
                    shader_bytes: 0,
                    render_ms: started.elapsed().as_secs_f64() * 1e3,
                    samples_per_pixel: 0,
                    noise_srgb8: None,
                },
            ))
        })
        .await?;
    let table: Comparison = serde_json::from_slice(&done.png)
        .map_err(|e| AppError::Internal(format!("a cached comparison is unreadable: {e}")))?;
    Ok((table, key))
}

#[utoipa::path(get, operation_id = "compare_fits", path = "/v1/measurements/{id}/comparison", tag = "comparisons",
    params(("id" = String, Path, description = "Measurement id"),
        ("budgets" = Option<String>, Query, description = "ISF coefficient budgets, comma-separated (default 4,8)"),
        ("models" = Option<String>, Query, description = "Analytic models, comma-separated (default ggx,blinn-phong)"),
        ("lobes" = Option<u32>, Query, description = "Specular lobes of the analytic fits, 1 or 2 (default 1)")),
    responses((status = 200, description = "Coefficients, E2, Einf and wall time per fit, and the best document of each kind", body = Comparison),
        (status = 400, description = "Bad settings", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json"),
        (status = 429, description = "Render queue full", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn json(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<ComparisonQuery>,
) -> Result<Json<Comparison>, AppError> {
    Ok(Json(comparison(&state, &caller, &id, &q).await?.0))
}

#[utoipa::path(get, operation_id = "compare_fits_csv", path = "/v1/measurements/{id}/comparison.csv", tag = "comparisons",
    params(("id" = String, Path, description = "Measurement id"),
        ("budgets" = Option<String>, Query, description = "As for the JSON"),
        ("models" = Option<String>, Query, description = "As for the JSON"),
        ("lobes" = Option<u32>, Query, description = "As for the JSON")),
    responses((status = 200, description = "method,kind,coefficients,elog,elog_floor,e2,einf,wall_ms", content_type = "text/csv"),
        (status = 400, description = "Bad settings", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn csv(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<ComparisonQuery>,
) -> Result<Response, AppError> {
    let (table, _) = comparison(&state, &caller, &id, &q).await?;
    Ok((
        [(header::CONTENT_TYPE, HeaderValue::from_static("text/csv"))],
        brdf::compare::to_csv(&table.rows),
    )
        .into_response())
}

#[utoipa::path(get, operation_id = "compare_fits_chart", path = "/v1/measurements/{id}/comparison.png", tag = "comparisons",
    params(("id" = String, Path, description = "Measurement id"),
        ("budgets" = Option<String>, Query, description = "As for the JSON"),
        ("models" = Option<String>, Query, description = "As for the JSON"),
        ("lobes" = Option<u32>, Query, description = "As for the JSON")),
    responses((status = 200, description = "E2, and Elog with the (r, s) floor, against coefficients: one colour per method, named in a legend", content_type = "image/png"),
        (status = 400, description = "Bad settings", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn chart(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<ComparisonQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let (table, key) = comparison(&state, &caller, &id, &q).await?;
    let png = render::post::encode_png(&render::plot::comparison_chart(&table.rows)?)?;
    let preview = crate::jobs::render::Preview {
        png,
        cache: crate::jobs::render::CacheStatus::Hit,
        stats: None,
        worker: None,
    };
    Ok(png_response(
        &headers,
        &parts_hex(&[b"chart-2", key.as_bytes()]),
        preview,
        "plot",
        &[],
    ))
}

#[utoipa::path(get, operation_id = "compare_renders", path = "/v1/measurements/{id}/comparison-render.png", tag = "comparisons",
    params(("id" = String, Path, description = "Measurement id"),
        ("budgets" = Option<String>, Query, description = "As for the JSON"),
        ("models" = Option<String>, Query, description = "As for the JSON"),
        ("lobes" = Option<u32>, Query, description = "As for the JSON"),
        ("size" = Option<u32>, Query, description = "Panel side in pixels (default 256)")),
    responses((status = 200, description = "Measured | best ISF | best analytic, on a sphere under a sun", content_type = "image/png"),
        (status = 400, description = "Bad settings, or a measurement that is not a MERL table", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown measurement", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn side_by_side(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<ComparisonRenderQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let size = super::previews::size_of(&state, q.size.as_deref(), 256)?;
    let (table, key) = comparison(&state, &caller, &id, &q.settings()).await?;
    let (Some(isf), Some(analytic)) = (table.best_isf, table.best_analytic) else {
        return Err(AppError::BadRequest(
            "the render shows the best ISF beside the best analytic fit: give at least one budget and one model".into(),
        ));
    };
    let isf =
        render::RenderMaterial::from_isf(&isf).map_err(|e| AppError::Internal(e.to_string()))?;
    let analytic = render::RenderMaterial::from_analytic(&analytic)
        .map_err(|e| AppError::Internal(e.to_string()))?;
    let renderer = state.renders.renderer().await?;
    let description = renderer.description();
    let render_key = parts_hex(&[
        b"specula-comparison-render-1",
        key.as_bytes(),
        description.as_bytes(),
        &size.to_le_bytes(),
    ]);
    if let Some(response) =
        super::previews::cached_response(&state, &headers, &render_key, &description).await
    {
        return Ok(response);
    }
    let measured = super::previews::load_measured(&state, &id).await?;
    let preview = state
        .renders
        .render(&render_key, move |r, cancel| {
            let (img, stats) = r.strip_toned(
                &[Arc::new(measured), Arc::new(isf), Arc::new(analytic)],
                proto::ScenePreset::Sphere,
                proto::LightPreset::Sun,
                size,
                render::ToneMap::Clamp,
                cancel,
            )?;
            let png = render::post::encode_png(&img)?;
            Ok((png, stats))
        })
        .await?;
    Ok(png_response(
        &headers,
        &render_key,
        preview,
        &description,
        &[],
    ))
}
