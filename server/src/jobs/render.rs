//! The render queue: previews run on blocking threads, at most `render_workers` at a
//! time, with at most `render_queue` more waiting (then 429). The renderer is opened on
//! first use: a wgpu device when an adapter exists, the CPU reference otherwise, which
//! is logged once and reported on every preview in `X-Specula-Renderer`. Finished PNGs
//! are cached on disk under the content hash of what was rendered, so a repeat costs
//! no render.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use render::Renderer;
use tokio::sync::{OnceCell, Semaphore};

use crate::error::AppError;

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
    cache_dir: PathBuf,
}

impl Renders {
    /// `force_cpu` skips adapter creation (`--renderer cpu`).
    pub fn new(
        workers: usize,
        queue_capacity: usize,
        force_cpu: bool,
        cache_dir: PathBuf,
    ) -> Arc<Renders> {
        Arc::new(Renders {
            force_cpu,
            renderer: OnceCell::new(),
            slots: Arc::new(Semaphore::new(workers.max(1))),
            in_system: Arc::new(AtomicUsize::new(0)),
            workers: workers.max(1),
            queue_capacity,
            cache_dir,
        })
    }

    /// The renderer, opened on first use (on a blocking thread: adapter creation can
    /// take a while on software drivers).
    pub async fn renderer(&self) -> Result<Arc<Renderer>, AppError> {
        self.renderer
            .get_or_try_init(|| async {
                let force_cpu = self.force_cpu;
                let r = tokio::task::spawn_blocking(move || {
                    if force_cpu {
                        Renderer::cpu("--renderer cpu")
                    } else {
                        Renderer::new()
                    }
                })
                    .await
                    .map_err(|e| AppError::Internal(format!("opening the renderer: {e}")))?;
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

    fn cache_path(&self, key: &str, ext: &str) -> PathBuf {
        self.cache_dir.join(format!("{key}.{ext}"))
    }

    /// Whether `key` (a file ending `.{ext}`) is in the cache.
    pub async fn is_cached(&self, key: &str, ext: &str) -> bool {
        tokio::fs::try_exists(self.cache_path(key, ext))
            .await
            .unwrap_or(false)
    }

    /// The cached PNG for `key`, if any.
    pub async fn cached(&self, key: &str) -> Option<Vec<u8>> {
        tokio::fs::read(self.cache_path(key, "png")).await.ok()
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
        let path = self.cache_path(key, ext);
        if let Ok(png) = tokio::fs::read(&path).await {
            return Ok(Preview {
                png,
                cache: CacheStatus::Hit,
                stats: None,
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
        let cache_dir = self.cache_dir.clone();
        let tmp = cache_dir.join(format!("{key}.{}.tmp", crate::store::new_id()));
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
            // Write-then-rename, so a reader never sees half a file.
            if tokio::fs::create_dir_all(&cache_dir).await.is_ok()
                && tokio::fs::write(&tmp, &bytes).await.is_ok()
            {
                let _ = tokio::fs::rename(&tmp, &path).await;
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
        })
    }
}

/// Calls a render off when the request that asked for it is dropped.
struct CancelOnDrop(render::Cancel);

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
