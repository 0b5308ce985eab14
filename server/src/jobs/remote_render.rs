//! Previews drawn by render worker processes (`specula-server worker --role render`),
//! so that a GPU machine serves an API server that has none. An API server on a shared
//! store queues a [`RenderRequest`] (the scene, with every library reference resolved
//! to the document it pointed at) when a render worker is alive, and waits for its
//! outcome; the worker draws it, puts the PNG in the render cache on the blob store
//! under the request's content key, and records the outcome. **A request carries what
//! the API server resolved**, so the worker draws exactly the versions the caller was
//! allowed to see, and needs no team or library access of its own (only the blob store,
//! for measured references).

use std::sync::Arc;
use std::time::Duration;

use proto::{HighlightAsset, MaterialDocument, MaterialRef, Scene};
use render::{FileAccess, MaterialResolver, RenderMaterial, Renderer};
use serde::{Deserialize, Serialize};

use crate::error::AppError;
use crate::store::{RenderOutcome, RenderTask, Store};

/// How often a render worker says it is alive.
pub const RENDER_HEARTBEAT_MS: i64 = 1_000;
/// A render worker not heard from for this long is taken for dead: API servers stop
/// queueing for it (its claimed renders are retaken when their leases run out).
pub const RENDER_WORKER_GONE_MS: i64 = 5_000;

/// Where a library reference of a scene pointed, as the API server resolved it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Source {
    Document {
        document: Box<MaterialDocument>,
    },
    Highlight {
        asset: Box<HighlightAsset>,
    },
    /// A stored measurement (drawn as the measured reference).
    Measurement {
        id: String,
    },
}

/// A scene and what its references resolved to: what a render worker draws.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RenderRequest {
    pub scene: Scene,
    /// One per distinct non-inline reference of `scene`.
    pub sources: Vec<(MaterialRef, Source)>,
}

/// A scene's material references, resolved before the blocking render.
#[derive(Debug, Default)]
pub struct Resolved {
    pub materials: Vec<(MaterialRef, Arc<RenderMaterial>)>,
    /// Content hashes of what library references pointed at, in order (for cache keys).
    pub hashes: Vec<String>,
    /// What the library references pointed at, for a render worker.
    pub sources: Vec<(MaterialRef, Source)>,
}

impl MaterialResolver for Resolved {
    fn resolve(&self, reference: &MaterialRef) -> render::Result<Arc<RenderMaterial>> {
        self.materials
            .iter()
            .find(|(r, _)| r == reference)
            .map(|(_, m)| Arc::clone(m))
            .ok_or_else(|| render::RenderError::Scene("unresolved material".into()))
    }
}

/// A stored measurement, read from the blob store and parsed on a blocking thread.
pub async fn read_measurement(store: &dyn Store, id: &str) -> Result<brdf::Measurement, AppError> {
    let bytes = store
        .measurement_bytes(id)
        .await
        .map_err(|e| AppError::Internal(format!("reading measurement {id}: {e}")))?;
    tokio::task::spawn_blocking(move || {
        crate::store::parse_measurement(&bytes).map_err(AppError::BadMeasurement)
    })
    .await
    .map_err(|e| AppError::Internal(format!("parsing measurement {id}: {e}")))?
}

/// The measured MERL data of a stored measurement, for reference renders.
pub async fn measured_material(store: &dyn Store, id: &str) -> Result<RenderMaterial, AppError> {
    Ok(RenderMaterial::measured(
        read_measurement(store, id).await?,
    )?)
}

impl RenderRequest {
    /// The render materials of every reference, as the API server resolved them.
    pub async fn resolve(&self, store: &dyn Store) -> Result<Resolved, AppError> {
        let mut out = Resolved::default();
        for (i, object) in self.scene.objects.iter().enumerate() {
            let r = &object.material;
            if out.materials.iter().any(|(known, _)| known == r) {
                continue;
            }
            let bad =
                |e: render::RenderError| AppError::BadScene(format!("objects[{i}].material: {e}"));
            let material = match self.sources.iter().find(|(known, _)| known == r) {
                Some((_, Source::Document { document })) => {
                    RenderMaterial::from_document(document).map_err(bad)?
                }
                Some((_, Source::Highlight { asset })) => {
                    RenderMaterial::from_highlight(asset).map_err(bad)?
                }
                Some((_, Source::Measurement { id })) => measured_material(store, id).await?,
                None => match render::scene::resolve_inline(r) {
                    Some(m) => Arc::unwrap_or_clone(m.map_err(bad)?),
                    None => {
                        return Err(AppError::BadScene(format!(
                            "objects[{i}].material: a library reference the request does not resolve"
                        )));
                    }
                },
            };
            out.materials.push((r.clone(), Arc::new(material)));
        }
        Ok(out)
    }
}

/// A progressive render (no sample count) stops at `max_spp` too, as a given count must.
pub fn cap_progressive(max_spp: u32, prepared: &mut render::PreparedScene) {
    if let Some(p) = prepared.env.as_mut().and_then(|e| e.progressive.as_mut()) {
        p.max_samples_per_pixel = p.max_samples_per_pixel.min(max_spp.max(2));
    }
}

/// Render workers of one process: a renderer, a heartbeat, and `concurrency` loops that
/// claim queued renders.
#[derive(Debug)]
pub struct RenderWorkers {
    store: Arc<dyn Store>,
    renderer: Arc<Renderer>,
    lease_ms: i64,
    max_spp: u32,
}

impl RenderWorkers {
    /// Opens the renderer (a wgpu device when an adapter exists, else the CPU
    /// reference, or that with `force_cpu`) and starts `concurrency` render workers and
    /// their heartbeat on the current runtime; the renderer's description.
    pub async fn spawn(
        store: Arc<dyn Store>,
        force_cpu: bool,
        concurrency: usize,
        lease_ms: i64,
        max_spp: u32,
    ) -> Result<String, AppError> {
        let renderer = super::render::open_renderer(force_cpu).await?;
        let description = renderer.description();
        let workers = Arc::new(RenderWorkers {
            store,
            renderer: Arc::new(renderer),
            lease_ms,
            max_spp,
        });
        let prefix = super::worker_prefix();
        let heartbeat = Arc::clone(&workers);
        let (name, device) = (format!("{prefix}render"), description.clone());
        tokio::spawn(async move {
            loop {
                if let Err(e) = heartbeat.store.register_render_worker(&name, &device).await {
                    tracing::warn!(error = %e, "render worker heartbeat failed");
                }
                tokio::time::sleep(Duration::from_millis(RENDER_HEARTBEAT_MS as u64)).await;
            }
        });
        for n in 0..concurrency.max(1) {
            let worker = Arc::clone(&workers);
            let name = format!("{prefix}render{n}");
            tokio::spawn(async move { worker.run(name).await });
        }
        Ok(description)
    }

    async fn run(self: Arc<Self>, name: String) {
        loop {
            match self.store.claim_render(&name, self.lease_ms).await {
                Ok(Some(task)) => self.draw(&name, task).await,
                // An idle render worker looks 20 times a second (one small query).
                Ok(None) => tokio::time::sleep(Duration::from_millis(50)).await,
                Err(e) => {
                    tracing::warn!(error = %e, "claiming a render failed");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
            }
        }
    }

    /// Draws one claimed render, renewing its lease meanwhile (a render whose lease
    /// is lost is called off: another worker has it), and records the outcome.
    async fn draw(&self, name: &str, task: RenderTask) {
        let cancel = render::Cancel::default();
        let renewing = {
            let (store, key, name, cancel) = (
                Arc::clone(&self.store),
                task.key.clone(),
                name.to_string(),
                cancel.clone(),
            );
            let lease_ms = self.lease_ms;
            tokio::spawn(async move {
                loop {
                    tokio::time::sleep(Duration::from_millis((lease_ms / 3).max(100) as u64)).await;
                    if !store
                        .renew_render(&key, &name, lease_ms)
                        .await
                        .unwrap_or(true)
                    {
                        cancel.cancel();
                        return;
                    }
                }
            })
        };
        let drawn = self.render_task(&task, &cancel).await;
        renewing.abort();
        let outcome = match drawn {
            Ok((png, stats)) => {
                match self
                    .store
                    .render_cache()
                    .put(&format!("{}.png", task.key), png)
                    .await
                {
                    Ok(()) => RenderOutcome::Done {
                        stats,
                        worker: name.to_string(),
                    },
                    Err(e) => RenderOutcome::Failed {
                        bad_scene: false,
                        message: format!("storing the render: {e}"),
                    },
                }
            }
            Err(AppError::BadScene(message)) => RenderOutcome::Failed {
                bad_scene: true,
                message,
            },
            Err(e) => RenderOutcome::Failed {
                bad_scene: false,
                message: e.to_string(),
            },
        };
        if let Err(e) = self.store.finish_render(&task.key, name, outcome).await {
            tracing::warn!(error = %e, key = %task.key, "recording a render's outcome failed");
        }
    }

    async fn render_task(
        &self,
        task: &RenderTask,
        cancel: &render::Cancel,
    ) -> Result<(Vec<u8>, proto::RenderStats), AppError> {
        let request: RenderRequest = serde_json::from_str(&task.request)
            .map_err(|e| AppError::Internal(format!("a queued render does not parse: {e}")))?;
        let resolved = request.resolve(&*self.store).await?;
        let mut prepared = render::prepare(&request.scene, &resolved, FileAccess::Denied)?;
        cap_progressive(self.max_spp, &mut prepared);
        let tone = render::ToneMap::for_scene(&request.scene);
        let (renderer, cancel) = (Arc::clone(&self.renderer), cancel.clone());
        tokio::task::spawn_blocking(move || {
            let frame = renderer.render_cancellable(&prepared, &cancel)?;
            let png = frame.png_toned(tone)?;
            Ok((png, frame.stats))
        })
        .await
        .map_err(|e| AppError::Internal(format!("render task: {e}")))?
    }
}
