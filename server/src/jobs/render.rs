//! The render queue: previews run on blocking threads, at most `render_workers` at a
//! time, with at most `render_queue` more waiting (then 429). The renderer is opened on
//! first use: a wgpu device when an adapter exists, the CPU reference otherwise, which
//! is logged once and reported on every preview in `X-Specula-Renderer`. Finished PNGs
//! are cached on the blob store under the content hash of what was rendered (shared by
//! every process on the store), so a repeat costs no render. On a shared store with a
//! render worker process alive, previews are queued for the render workers instead
//! (`remote_render`), and this process only waits for them.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use render::Renderer;
use tokio::sync::{OnceCell, Semaphore};

use super::remote_render::{RENDER_WORKER_GONE_MS, RenderRequest};
use crate::error::AppError;
use crate::store::{Cache, RenderOutcome, Store};

/// Whether a preview came from the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheStatus {
    Hit,
    Miss,
}

/// A finished preview.
#[derive(Debug, Clone)]
pub struct Preview {
    pub png: Vec<u8>,
    pub cache: CacheStatus,
    /// Present when this request rendered (a miss).
    pub stats: Option<proto::RenderStats>,
    /// The render worker process that drew it, when one did.
    pub worker: Option<String>,
}

/// What draws a preview: this process's renderer, or the render worker processes.
#[derive(Debug, Clone)]
pub enum Target {
    Local(Arc<Renderer>),
    /// `description`: the live render workers' devices.
    Remote {
        description: String,
    },
}

impl Target {
    /// What draws, as `X-Specula-Renderer` says and cache keys hold.
    pub fn description(&self) -> String {
        match self {
            Target::Local(renderer) => renderer.description(),
            Target::Remote { description } => description.clone(),
        }
    }
}

/// The bounded render queue and its cache.
#[derive(Debug)]
pub struct Renders {
    renderer: OnceCell<Arc<Renderer>>,
    force_cpu: bool,
    slots: Arc<Semaphore>,
    /// Requests running or waiting.
    in_system: Arc<AtomicUsize>,
    workers: usize,
    queue_capacity: usize,
    cache: Cache,
    /// The shared store whose render workers may draw (`None`: always in process).
    remote: Option<Arc<dyn Store>>,
    /// The live render workers' devices, and when the store was last asked (ms).
    devices: std::sync::Mutex<(i64, Vec<String>)>,
}

impl Renders {
    /// `force_cpu` skips adapter creation (`--renderer cpu`); `remote`: the shared store
    /// whose render worker processes draw previews while any is alive.
    pub fn new(
        workers: usize,
        queue_capacity: usize,
        force_cpu: bool,
        cache: Cache,
        remote: Option<Arc<dyn Store>>,
    ) -> Arc<Renders> {
        Arc::new(Renders {
            force_cpu,
            renderer: OnceCell::new(),
            slots: Arc::new(Semaphore::new(workers.max(1))),
            in_system: Arc::new(AtomicUsize::new(0)),
            workers: workers.max(1),
            queue_capacity,
            cache,
            remote,
            devices: std::sync::Mutex::new((i64::MIN, Vec::new())),
        })
    }

    /// What draws the next preview: the render workers while any is alive, else this
    /// process's renderer.
    pub async fn target(&self) -> Result<Target, AppError> {
        let devices = self.remote_devices().await;
        if devices.is_empty() {
            Ok(Target::Local(self.renderer().await?))
        } else {
            Ok(Target::Remote {
                description: format!("render workers: {}", devices.join("; ")),
            })
        }
    }

    /// The live render workers' devices, asked of the store at most once a second.
    async fn remote_devices(&self) -> Vec<String> {
        let Some(store) = &self.remote else {
            return Vec::new();
        };
        let now = crate::store::now_ms();
        if let Ok(seen) = self.devices.lock()
            && now.saturating_sub(seen.0) < 1_000
        {
            return seen.1.clone();
        }
        let devices = store
            .render_devices(RENDER_WORKER_GONE_MS)
            .await
            .unwrap_or_else(|e| {
                tracing::warn!(error = %e, "listing render workers failed; rendering here");
                Vec::new()
            });
        if let Ok(mut seen) = self.devices.lock() {
            *seen = (now, devices.clone());
        }
        devices
    }

    /// The PNG of `key` (a cache miss: the caller has looked) drawn by a render worker
    /// process from `request`; `None` when every render worker went away before
    /// drawing it (the caller then draws it itself). Admission is bounded as for local
    /// renders; a request that leaves early leaves the render queued (its PNG is
    /// cached for the next one).
    pub async fn render_remote(
        &self,
        key: &str,
        request: &RenderRequest,
    ) -> Result<Option<Preview>, AppError> {
        let name = format!("{key}.png");
        let store = self
            .remote
            .as_ref()
            .ok_or_else(|| AppError::Internal("no shared store to queue renders on".into()))?;
        let admitted = self.in_system.fetch_add(1, Ordering::SeqCst);
        let _leave = Leave(Arc::clone(&self.in_system));
        if admitted >= self.queue_capacity + self.workers {
            return Err(AppError::RenderQueueFull {
                capacity: self.queue_capacity,
            });
        }
        let text = serde_json::to_string(request)
            .map_err(|e| AppError::Internal(format!("serialising a render request: {e}")))?;
        store.submit_render(key, &text).await?;
        // A small query per look: every 10 ms at first, then every 50 ms.
        let mut wait = std::time::Duration::from_millis(10);
        loop {
            match store.render_outcome(key).await? {
                Some(RenderOutcome::Done { stats, worker }) => {
                    let png = self.cache.get(&name).await.ok_or_else(|| {
                        AppError::Render(format!(
                            "render worker {worker} drew {key}, but its PNG is not in the render cache"
                        ))
                    })?;
                    return Ok(Some(Preview {
                        png,
                        cache: CacheStatus::Miss,
                        stats: Some(stats),
                        worker: Some(worker),
                    }));
                }
                Some(RenderOutcome::Failed {
                    bad_scene: true,
                    message,
                }) => return Err(AppError::BadScene(message)),
                Some(RenderOutcome::Failed { message, .. }) => {
                    return Err(AppError::Render(message));
                }
                None if self.remote_devices().await.is_empty() => return Ok(None),
                None => {
                    tokio::time::sleep(wait).await;
                    wait = (wait * 2).min(std::time::Duration::from_millis(50));
                }
            }
        }
    }

    /// The renderer, opened on first use (on a blocking thread: adapter creation can
    /// take a while on software drivers).
    pub async fn renderer(&self) -> Result<Arc<Renderer>, AppError> {
        self.renderer
            .get_or_try_init(|| async {
                let r = open_renderer(self.force_cpu).await?;
                if r.gpu().is_some() {
                    tracing::info!(renderer = %r.description(), "previews render on the GPU path");
                } else {
                    tracing::warn!(renderer = %r.description(), "no GPU adapter: previews use the CPU reference renderer");
                }
                Ok(Arc::new(r))
            })
            .await
            .cloned()
    }

    /// Whether `key` (an entry ending `.{ext}`) is in the cache.
    pub async fn is_cached(&self, key: &str, ext: &str) -> bool {
        self.cache.contains(&format!("{key}.{ext}")).await
    }

    /// The cached PNG for `key`, if any.
    pub async fn cached(&self, key: &str) -> Option<Vec<u8>> {
        self.cache.get(&format!("{key}.png")).await
    }

    /// The cached PNG for `key`, or the result of `job` run on the render queue (and
    /// then cached). `job` is given a [`render::Cancel`] that is set when the request
    /// is dropped, to pass to the renderer. `key` must be the hex content hash of
    /// everything that determines the image.
    pub async fn render<F>(&self, key: &str, job: F) -> Result<Preview, AppError>
    where
        F: FnOnce(&Renderer, &render::Cancel) -> Result<(Vec<u8>, proto::RenderStats), AppError>
            + Send
            + 'static,
    {
        self.run_cached(key, "png", job).await
    }

    /// The cached bytes for `key` (a file ending `.{ext}`), or the result of `job` run
    /// on the render queue (and then cached): previews, plots, and comparisons, whose
    /// fits run on this queue too so that one bound covers every slow read.
    pub async fn run_cached<F>(&self, key: &str, ext: &str, job: F) -> Result<Preview, AppError>
    where
        F: FnOnce(&Renderer, &render::Cancel) -> Result<(Vec<u8>, proto::RenderStats), AppError>
            + Send
            + 'static,
    {
        let name = format!("{key}.{ext}");
        if let Some(png) = self.cache.get(&name).await {
            return Ok(Preview {
                png,
                cache: CacheStatus::Hit,
                stats: None,
                worker: None,
            });
        }
        // Admission: `workers` renders run and at most `queue_capacity` more wait.
        let admitted = self.in_system.fetch_add(1, Ordering::SeqCst);
        let leave = Leave(Arc::clone(&self.in_system));
        if admitted >= self.queue_capacity + self.workers {
            return Err(AppError::RenderQueueFull {
                capacity: self.queue_capacity,
            });
        }
        let renderer = self.renderer().await?;
        let slots = Arc::clone(&self.slots);
        let cache = self.cache.clone();
        // The work runs in its own task, and is called off when the request that asked
        // for it is dropped (the client left, or the request timed out): a waiting
        // render gives up its turn, a running one stops at its next check and caches
        // nothing.
        let cancel = render::Cancel::default();
        let abandoned = CancelOnDrop(cancel.clone());
        let task = tokio::spawn(async move {
            let _leave = leave;
            let _permit = slots
                .acquire_owned()
                .await
                .map_err(|e| AppError::Internal(format!("render queue closed: {e}")))?;
            if cancel.is_cancelled() {
                return Err(AppError::Internal(
                    "the client left before its render started".into(),
                ));
            }
            let running = cancel.clone();
            let (bytes, stats) = tokio::task::spawn_blocking(move || job(&renderer, &running))
                .await
                .map_err(|e| AppError::Internal(format!("render task: {e}")))??;
            if cancel.is_cancelled() {
                return Err(AppError::Internal(
                    "the client left during its render".into(),
                ));
            }
            // A failure only costs a later render.
            if let Err(e) = cache.put(&name, bytes.clone()).await {
                tracing::warn!(error = %e, "caching a render failed");
            }
            Ok::<_, AppError>((bytes, stats))
        });
        let (png, stats) = task
            .await
            .map_err(|e| AppError::Internal(format!("render task: {e}")))??;
        // The work is done: the flag it no longer reads may be set.
        drop(abandoned);
        Ok(Preview {
            png,
            cache: CacheStatus::Miss,
            stats: Some(stats),
            worker: None,
        })
    }
}

/// Opens the renderer on a blocking thread (adapter creation can take a while on
/// software drivers): a wgpu device when an adapter exists, else the CPU reference, or
/// that with `force_cpu` (`--renderer cpu`).
pub async fn open_renderer(force_cpu: bool) -> Result<Renderer, AppError> {
    tokio::task::spawn_blocking(move || {
        if force_cpu {
            Renderer::cpu("--renderer cpu")
        } else {
            Renderer::new()
        }
    })
    .await
    .map_err(|e| AppError::Internal(format!("opening the renderer: {e}")))
}

/// Calls a render (or other blocking work) off when the request that asked for it is
/// dropped.
pub(crate) struct CancelOnDrop(pub(crate) render::Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// Leaves the render queue when dropped (also on error and cancellation).
struct Leave(Arc<AtomicUsize>);

impl Drop for Leave {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}
