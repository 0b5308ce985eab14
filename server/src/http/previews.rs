//! Previews and code: `GET /v1/materials/{id}/preview.png` (a preset scene),
//! `GET /v1/materials/{id}/compare.png` (measured | fit | difference),
//! `GET /v1/materials/{id}/code?lang=` (shader code to paste) and `POST /v1/previews`
//! (any scene, several materials). Renders go through the render queue and its cache;
//! every image says in `X-Specula-Renderer` whether the GPU path or the CPU reference
//! drew it.

use std::sync::Arc;

use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use proto::{LightPreset, MaterialRef, Scene, ScenePreset};
use render::material::RenderMaterial;
use render::scene::FileAccess;

use super::budget;
use super::query::{Checked, CodeQuery, PresetQuery, VersionQuery};
use super::{AppState, Caller, JsonBody, with_etag, with_etag_if};
use crate::digest::{Key, parts_hex, sha256_hex};
use crate::error::AppError;
use crate::jobs::remote_render::{self, RenderRequest, Resolved, Source};
use crate::jobs::render::{CacheStatus, Preview, Target};

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/materials/{id}/preview.png", get(preview))
        .route("/v1/materials/{id}/compare.png", get(compare))
        .route("/v1/materials/{id}/code", get(code))
        .route("/v1/materials/{id}/plots/{kind}", get(plot))
        .route("/v1/previews", post(scene_preview))
}

async fn resolve_refs(
    state: &AppState,
    caller: &Caller,
    scene: &Scene,
) -> Result<Resolved, AppError> {
    let mut out = Resolved::default();
    for (i, object) in scene.objects.iter().enumerate() {
        let r = &object.material;
        if out.materials.iter().any(|(known, _)| known == r) {
            continue;
        }
        let material = match r {
            MaterialRef::Library { id, version } => {
                let m = super::materials::visible(state, caller, id, *version).await?;
                let doc = serde_json::to_vec(&m.document)
                    .map_err(|e| AppError::Internal(format!("serialising a material: {e}")))?;
                out.hashes.push(sha256_hex(&doc));
                let material = RenderMaterial::from_document(&m.document)
                    .map_err(|e| AppError::BadScene(format!("objects[{i}].material {id}: {e}")))?;
                let document = Box::new(m.document);
                out.sources.push((r.clone(), Source::Document { document }));
                Arc::new(material)
            }
            MaterialRef::Highlight { id, version } => {
                let h = super::highlights::visible(state, caller, id, *version).await?;
                let doc = serde_json::to_vec(&h.asset)
                    .map_err(|e| AppError::Internal(format!("serialising a highlight: {e}")))?;
                out.hashes.push(sha256_hex(&doc));
                let material = RenderMaterial::from_highlight(&h.asset).map_err(|e| {
                    AppError::BadScene(format!("objects[{i}].material highlight {id}: {e}"))
                })?;
                let asset = Box::new(h.asset);
                out.sources.push((r.clone(), Source::Highlight { asset }));
                Arc::new(material)
            }
            MaterialRef::Measured { material_id } => {
                let m = super::materials::visible(state, caller, material_id, None).await?;
                let measurement = m.measurement.ok_or_else(|| {
                    AppError::BadScene(format!(
                        "objects[{i}].material: material {material_id} has no stored measurement"
                    ))
                })?;
                out.hashes.push(measurement.clone().into());
                let material = load_measured(state, &measurement).await?;
                out.sources.push((
                    r.clone(),
                    Source::Measurement {
                        id: measurement.into(),
                    },
                ));
                Arc::new(material)
            }
            // An inline document passes the checks a stored one does (PATCH's).
            MaterialRef::Isf { material } => {
                let doc = proto::MaterialDocument::Isf(material.clone());
                super::materials::check_document(&doc)
                    .map_err(|e| AppError::BadScene(format!("objects[{i}].material: {e}")))?;
                RenderMaterial::from_isf(material)
                    .map(Arc::new)
                    .map_err(|e| AppError::BadScene(format!("objects[{i}].material: {e}")))?
            }
            inline => render::scene::resolve_inline(inline)
                .unwrap_or_else(|| Err(render::RenderError::Scene("unknown material kind".into())))
                .map_err(|e| AppError::BadScene(format!("objects[{i}].material: {e}")))?,
        };
        out.materials.push((r.clone(), material));
    }
    Ok(out)
}

/// The measured MERL data behind a material, for reference renders.
pub(super) async fn load_measured(
    state: &AppState,
    measurement: &str,
) -> Result<RenderMaterial, AppError> {
    remote_render::measured_material(&*state.store, measurement).await
}

/// The cached PNG for `key` as a response, if the cache holds it.
pub(super) async fn cached_response(
    state: &AppState,
    headers: &HeaderMap,
    key: &str,
    renderer: &str,
) -> Option<Response> {
    let png = state.renders.cached(key).await?;
    let preview = Preview {
        png,
        cache: CacheStatus::Hit,
        stats: None,
        worker: None,
    };
    Some(png_response(headers, key, preview, renderer, &[]))
}

/// `size` from a query (`default` when absent), checked against the server's limit.
pub(super) fn size_of(state: &AppState, size: Option<&str>, default: u32) -> Result<u32, AppError> {
    match size {
        None => Ok(default),
        Some(s) => s
            .parse()
            .ok()
            .filter(|n| (16..=state.config.max_preview_px).contains(n))
            .ok_or_else(|| {
                AppError::BadRequest(format!(
                    "size={s:?}: expected an integer in 16..={}",
                    state.config.max_preview_px
                ))
            }),
    }
}

/// The preset scene a query asks for: `scene`, `light`, `size` and `spp`, each checked,
/// and `renders` renders of it within the work budget, as a posted scene must be
/// (`version` is the caller's, inside `material`).
fn preset_scene(
    state: &AppState,
    q: &PresetQuery,
    material: MaterialRef,
    renders: u64,
) -> Result<Scene, AppError> {
    let size = size_of(state, q.size.as_deref(), 512)?;
    let scene = q
        .scene
        .as_deref()
        .map_or(Ok(ScenePreset::Sphere), str::parse);
    let light = q.light.as_deref().map_or(Ok(LightPreset::Env), str::parse);
    let invalid = |e: String| AppError::BadRequest(format!("invalid scene: {e}"));
    let mut preset = render::scene::preset(
        scene.map_err(invalid)?,
        light.map_err(invalid)?,
        size,
        material,
    )
    .map_err(|e| AppError::BadRequest(e.to_string()))?;
    render::scene::set_samples_per_pixel(&mut preset, spp_of(state, q.spp.as_deref())?);
    budget::check_scene(state, &preset, renders)?;
    Ok(preset)
}

/// `spp`: environment samples per pixel, 1..=--max-preview-spp; absent: progressive.
fn spp_of(state: &AppState, spp: Option<&str>) -> Result<Option<u32>, AppError> {
    let max = state.config.max_preview_spp.min(4096);
    spp.map(|s| {
        s.parse()
            .ok()
            .filter(|n| (1..=max).contains(n))
            .ok_or_else(|| {
                AppError::BadRequest(format!("spp={s:?}: expected an integer in 1..={max}"))
            })
    })
    .transpose()
}

/// `version`: a positive integer; absent: the latest.
pub(super) fn version_of(version: Option<&str>) -> Result<Option<u32>, AppError> {
    version
        .map(|v| {
            v.parse::<u32>().ok().filter(|n| *n >= 1).ok_or_else(|| {
                AppError::BadRequest(format!("version={v:?}: expected a positive integer"))
            })
        })
        .transpose()
}

/// The cache key: what was asked, what the references pointed at, and which renderer
/// draws it (GPU and CPU agree within tolerance, not bit for bit).
fn cache_key(
    kind: &str,
    scene: &Scene,
    resolved: &Resolved,
    renderer: &str,
) -> Result<String, AppError> {
    let scene_json = serde_json::to_vec(scene)
        .map_err(|e| AppError::Internal(format!("serialising a scene: {e}")))?;
    // 2: RGL import v2 changed what a measured reference of an RGL file renders, which
    // its key (the measurement's hash) does not show; every cached preview is redrawn.
    let key = Key::default()
        .part(b"specula-preview-2")
        .part(kind.as_bytes())
        .part(renderer.as_bytes())
        .part(&scene_json);
    // A scene of highlights is drawn keeping its hue (`ToneMap::for_scene`) since it
    // was clamped white: its key says so, and every other key is as it was.
    let key = match render::ToneMap::for_scene(scene) {
        render::ToneMap::KeepHue => key.part(b"tone-keep-hue"),
        render::ToneMap::Clamp => key,
    };
    // The references' hashes follow as they are, as the key has always had them.
    Ok(resolved
        .hashes
        .iter()
        .fold(key, |key, h| key.raw(h.as_bytes()))
        .hex())
}

pub(super) fn png_response(
    headers: &HeaderMap,
    key: &str,
    preview: Preview,
    renderer: &str,
    extra: &[(&str, String)],
) -> Response {
    let etag = format!("\"{}\"", &key[..32]);
    // `If-None-Match: *` matches a cached image only: one drawn for this request is
    // new to the client.
    let not_modified = match preview.cache {
        CacheStatus::Hit => super::etag_matches(headers, &etag),
        CacheStatus::Miss => super::etag_named(headers, &etag),
    };
    let mut response = with_etag_if(not_modified, &etag, || {
        (
            [(header::CONTENT_TYPE, HeaderValue::from_static("image/png"))],
            preview.png,
        )
            .into_response()
    });
    let h = response.headers_mut();
    let mut put = |name: &'static str, value: String| {
        if let Ok(v) = HeaderValue::from_str(&value) {
            h.insert(name, v);
        }
    };
    put(
        "x-specula-cache",
        match preview.cache {
            CacheStatus::Hit => "hit".into(),
            CacheStatus::Miss => "miss".into(),
        },
    );
    // What drew this image: the renderer's, unless a pipeline fell back to the CPU.
    let drawn_by = match &preview.stats {
        Some(s) if s.renderer == "gpu" || s.renderer == "cpu" => {
            format!("{}: {}", s.renderer, s.device)
        }
        _ => renderer.to_string(),
    };
    // A header holds one line of visible ASCII; a driver's message may not.
    let drawn_by: String = drawn_by
        .chars()
        .map(|c| {
            if c.is_ascii() && !c.is_ascii_control() {
                c
            } else {
                ' '
            }
        })
        .take(512)
        .collect();
    put("x-specula-renderer", drawn_by);
    if let Some(worker) = &preview.worker {
        put("x-specula-render-worker", worker.clone());
    }
    if let Some(s) = &preview.stats {
        put("x-specula-render-ms", format!("{:.1}", s.render_ms));
        if s.samples_per_pixel > 0 {
            put(
                "x-specula-samples-per-pixel",
                s.samples_per_pixel.to_string(),
            );
        }
        if let Some(noise) = s.noise_srgb8 {
            put("x-specula-noise-srgb8", format!("{noise:.2}"));
        }
        put("x-specula-pipelines", s.pipelines.to_string());
        put("x-specula-shader-bytes", s.shader_bytes.to_string());
    }
    for (name, value) in extra {
        if let (Ok(n), Ok(v)) = (
            header::HeaderName::from_bytes(name.as_bytes()),
            HeaderValue::from_str(value),
        ) {
            h.insert(n, v);
        }
    }
    response
}

/// A preset scene around one material or highlight, rendered through the queue and cache.
pub(super) async fn render_preset(
    state: &AppState,
    caller: &Caller,
    headers: &HeaderMap,
    q: &PresetQuery,
    material: MaterialRef,
) -> Result<Response, AppError> {
    let scene = preset_scene(state, q, material, 1)?;
    let resolved = resolve_refs(state, caller, &scene).await?;
    render_scene(state, headers, scene, resolved).await
}

/// Renders `scene` (resolved by `resolved`) through the queue and cache.
async fn render_scene(
    state: &AppState,
    headers: &HeaderMap,
    scene: Scene,
    resolved: Resolved,
) -> Result<Response, AppError> {
    let target = state.renders.target().await?;
    let description = target.description();
    let key = cache_key("scene", &scene, &resolved, &description)?;
    if super::etag_named(headers, &format!("\"{}\"", &key[..32])) {
        return Ok(png_response(
            headers,
            &key,
            Preview {
                png: Vec::new(),
                cache: CacheStatus::Hit,
                stats: None,
                worker: None,
            },
            &description,
            &[],
        ));
    }
    if let Some(response) = cached_response(state, headers, &key, &description).await {
        return Ok(response);
    }
    // Validate before queueing, so a bad scene is a 400 and not a queued failure.
    let mut prepared = render::prepare(&scene, &resolved, FileAccess::Denied)?;
    let tone = render::ToneMap::for_scene(&scene);
    if let Target::Remote { .. } = target {
        let request = RenderRequest {
            scene,
            sources: resolved.sources,
        };
        if let Some(preview) = state.renders.render_remote(&key, &request).await? {
            return Ok(png_response(headers, &key, preview, &description, &[]));
        }
        // The render workers went away before drawing it: drawn here, under the key it
        // was asked by (the image is the same within the renderers' tolerance).
    }
    budget::cap_progressive(state, &mut prepared, 1);
    let preview = state
        .renders
        .render(&key, move |r, cancel| {
            let frame = r.render_cancellable(&prepared, cancel)?;
            let png = frame.png_toned(tone)?;
            Ok((png, frame.stats))
        })
        .await?;
    Ok(png_response(headers, &key, preview, &description, &[]))
}

#[utoipa::path(get, operation_id = "preview_material", path = "/v1/materials/{id}/preview.png", tag = "previews",
    params(("id" = String, Path, description = "Material id"),
        ("scene" = Option<String>, Query, description = "sphere (default), plane or shader_ball"),
        ("light" = Option<String>, Query, description = "env (default: the procedural sky), sun or point"),
        ("size" = Option<u32>, Query, description = "Side in pixels, 16..=2048 (default 512)"),
        ("spp" = Option<u32>, Query, description = "Environment samples per pixel, 1..=--max-preview-spp (default: progressive, until the noise is ~1/255 or a second has passed; X-Specula-Samples-Per-Pixel says how many)"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)")),
    responses((status = 200, description = "PNG; X-Specula-Renderer says gpu or cpu, X-Specula-Cache hit or miss", content_type = "image/png"),
        (status = 400, description = "Invalid query", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json"),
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
        MaterialRef::Library {
            id: id.into(),
            version,
        },
    )
    .await
}

#[utoipa::path(post, operation_id = "preview_scene", path = "/v1/previews", tag = "previews", request_body = Scene,
    responses((status = 200, description = "PNG of the scene", content_type = "image/png"),
        (status = 400, description = "Invalid scene", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "A referenced material does not exist", body = proto::Problem, content_type = "application/problem+json"),
        (status = 429, description = "Render queue full", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn scene_preview(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    JsonBody(scene): JsonBody<Scene>,
) -> Result<Response, AppError> {
    // A custom scene is expensive work: writing tokens only, within the same limits
    // as the preset previews.
    caller.require_write()?;
    budget::check_scene(&state, &scene, 1)?;
    let resolved = resolve_refs(&state, &caller, &scene).await?;
    render_scene(&state, &headers, scene, resolved).await
}

#[utoipa::path(get, operation_id = "compare_material_render", path = "/v1/materials/{id}/compare.png", tag = "previews",
    params(("id" = String, Path, description = "Material id"),
        ("scene" = Option<String>, Query, description = "sphere (default), plane or shader_ball"),
        ("light" = Option<String>, Query, description = "env (default), sun or point"),
        ("size" = Option<u32>, Query, description = "Side of each panel, 16..=2048 (default 512)"),
        ("spp" = Option<u32>, Query, description = "Environment samples per pixel, 1..=--max-preview-spp (default: progressive, until the noise is ~1/255 or a second has passed; X-Specula-Samples-Per-Pixel says how many)")),
    responses((status = 200, description = "PNG: measured | fit | |measured − fit| heat map, with the heat map's colour bar (0 to its top, exposed linear luminance) underneath; X-Specula-Mean-Abs-Diff", content_type = "image/png"),
        (status = 400, description = "Invalid query, or the material has no MERL measurement", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn compare(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<PresetQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let version = version_of(q.version.as_deref())?;
    let fit = preset_scene(
        &state,
        &q,
        MaterialRef::Library {
            id: id.clone().into(),
            version,
        },
        2,
    )?;
    let mut measured = fit.clone();
    measured.objects[0].material = MaterialRef::Measured {
        material_id: id.clone().into(),
    };
    let mut resolved = resolve_refs(&state, &caller, &fit).await?;
    let renderer = state.renders.renderer().await?;
    let description = renderer.description();
    // The key needs only the measurement's id (its hash): a cache hit never reads it.
    let m = super::materials::visible(&state, &caller, &id, None).await?;
    let mut keyed = Resolved {
        hashes: resolved.hashes.clone(),
        ..Resolved::default()
    };
    keyed
        .hashes
        .push(m.measurement.clone().unwrap_or_default().into());
    let key = cache_key("compare", &fit, &keyed, &description)?;
    if let Some(response) = cached_response(&state, &headers, &key, &description).await {
        return Ok(response);
    }
    let more = resolve_refs(&state, &caller, &measured).await?;
    resolved.materials.extend(more.materials);
    resolved.hashes.extend(more.hashes);
    let mut fit_prepared = render::prepare(&fit, &resolved, FileAccess::Denied)?;
    let mut measured_prepared = render::prepare(&measured, &resolved, FileAccess::Denied)?;
    budget::cap_progressive(&state, &mut fit_prepared, 2);
    budget::cap_progressive(&state, &mut measured_prepared, 2);
    let preview = state
        .renders
        .render(&key, move |r, cancel| {
            let reference = r.render_cancellable(&measured_prepared, cancel)?;
            let fitted = r.render_cancellable(&fit_prepared, cancel)?;
            let (img, diff) =
                render::post::side_by_side(&reference.image, &fitted.image, fitted.exposure_ev)?;
            tracing::info!(
                mean_abs = diff.mean_abs,
                max_abs = diff.max_abs,
                "comparison rendered"
            );
            let png = render::post::encode_png(&img)?;
            let mut stats = fitted.stats;
            stats.render_ms += reference.stats.render_ms;
            stats.pipelines += reference.stats.pipelines;
            stats.shader_bytes += reference.stats.shader_bytes;
            Ok((png, stats))
        })
        .await?;
    Ok(png_response(&headers, &key, preview, &description, &[]))
}

#[utoipa::path(get, operation_id = "material_code", path = "/v1/materials/{id}/code", tag = "previews",
    params(("id" = String, Path, description = "Material id"),
        ("lang" = Option<String>, Query, description = "wgsl (default), glsl, hlsl or brdf-explorer"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)")),
    responses((status = 200, description = "Self-contained code holding only the terms the material uses", content_type = "text/plain"),
        (status = 400, description = "Unknown language", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn code(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Checked(q): Checked<CodeQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let lang = q.lang.as_deref().unwrap_or("wgsl");
    let target = render::codegen::ExportTarget::parse(lang).ok_or_else(|| {
        AppError::BadRequest(format!(
            "lang={lang:?}: expected one of {:?}",
            render::codegen::ExportTarget::NAMES
        ))
    })?;
    let m =
        super::materials::visible(&state, &caller, &id, version_of(q.version.as_deref())?).await?;
    let material = RenderMaterial::from_document(&m.document)
        .map_err(|e| AppError::Internal(e.to_string()))?;
    let title = format!("Specula material {} \"{}\" v{}", m.id, m.name, m.version);
    let text = material
        .export(target, &title)
        .map_err(|e| AppError::BadRequest(e.to_string()))?;
    let etag = format!("\"{}\"", &sha256_hex(text.as_bytes())[..32]);
    let filename = format!("{}-v{}.{}", m.id, m.version, target.extension());
    let mut response = with_etag(&headers, &etag, || {
        (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static(target.content_type()),
            )],
            text,
        )
            .into_response()
    });
    if let Ok(v) = HeaderValue::from_str(&format!("inline; filename=\"{filename}\"")) {
        response
            .headers_mut()
            .insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(response)
}

#[utoipa::path(get, operation_id = "material_plot", path = "/v1/materials/{id}/plots/{kind}", tag = "previews",
    params(("id" = String, Path, description = "Material id"),
        ("kind" = String, Path, description = "isf.png (heat map over (r, s), measured beside fit), curves.png (boundary curves with the measured medians) or convergence.png (δ per DCA iteration)"),
        ("version" = Option<u32>, Query, description = "Material version (default: latest)")),
    responses((status = 200, description = "PNG", content_type = "image/png"),
        (status = 400, description = "Unknown plot, or no data for it", body = proto::Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown material", body = proto::Problem, content_type = "application/problem+json")))]
pub(super) async fn plot(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, kind)): Path<(String, String)>,
    Checked(q): Checked<VersionQuery>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let kind = kind.strip_suffix(".png").unwrap_or(&kind).to_string();
    if !["isf", "curves", "convergence"].contains(&kind.as_str()) {
        return Err(AppError::BadRequest(format!(
            "plot {kind:?}: expected isf.png, curves.png or convergence.png"
        )));
    }
    let m =
        super::materials::visible(&state, &caller, &id, version_of(q.version.as_deref())?).await?;
    let Some(isf) = m.document.isf() else {
        return Err(AppError::BadRequest(format!(
            "material {id} is an analytic model, not an ISF fit: the {kind} plot is drawn over the ISF's (r, s) space; use preview.png or compare.png"
        )));
    };
    let doc = serde_json::to_vec(&m.document).map_err(|e| AppError::Internal(e.to_string()))?;
    let key = parts_hex(&[
        b"specula-plot-2",
        kind.as_bytes(),
        &doc,
        m.measurement.as_deref().unwrap_or("").as_bytes(),
    ]);
    let model =
        brdf::model::IsfModel::from_material(isf).map_err(|e| AppError::Internal(e.to_string()))?;
    let measurement_id = match (&kind[..], &m.measurement) {
        ("convergence", _) => None,
        (_, Some(id)) => Some(id.clone()),
        (_, None) => {
            return Err(AppError::BadRequest(format!(
                "material {id} has no stored measurement to plot"
            )));
        }
    };
    let report = m.report.clone();
    if kind == "convergence" && report.is_none() {
        return Err(AppError::BadRequest(format!(
            "material {id} has no fit report (it was not fitted here)"
        )));
    }
    let quantization = isf.provenance.settings.quantization;
    // The measurement is read only when the plot is not cached, on the render thread.
    let (store, runtime) = (state.store.clone(), tokio::runtime::Handle::current());
    let preview = state
        .renders
        .render(&key, move |_, _| {
            let img = match (kind.as_str(), measurement_id, report) {
                ("convergence", _, Some(report)) => render::plot::convergence(&report, 560, 320)?,
                (k, Some(measurement_id), _) => {
                    let measurement = super::measurements::load_measurement_blocking(
                        &*store,
                        &runtime,
                        &measurement_id,
                    )?;
                    let settings = brdf::cluster::ClusterSettings {
                        quantization: if quantization > 0.0 {
                            quantization
                        } else {
                            brdf::cluster::ClusterSettings::default().quantization
                        },
                    };
                    let data = brdf::cluster::IsfData::from_measurement(&measurement, settings)
                        .map_err(AppError::BadMeasurement)?;
                    if k == "isf" {
                        render::plot::isf_heatmap(&data, &model, 320)?
                    } else {
                        render::plot::boundary_curves(&data, &model, 280)?
                    }
                }
                _ => return Err(AppError::Internal("plot inputs".into())),
            };
            let png = render::post::encode_png(&img)?;
            Ok((
                png,
                proto::RenderStats {
                    renderer: "plot".into(),
                    device: "cpu".into(),
                    pipelines: 0,
                    pipelines_created: 0,
                    shader_bytes: 0,
                    render_ms: 0.0,
                    samples_per_pixel: 0,
                    noise_srgb8: None,
                },
            ))
        })
        .await?;
    Ok(png_response(&headers, &key, preview, "plot", &[]))
}
