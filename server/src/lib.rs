//! The Specula service: measurements in, fit jobs on a worker pool, a versioned material
//! library out, over HTTP (`http/`), with the queue and library in a `Store` (`store/`)
//! and the fits in `jobs/`. `build` wires a configured service; `app` is the router seam
//! that tests drive with `oneshot`.

pub mod config;
pub mod demo;
pub mod digest;
pub mod error;
pub mod http;
pub mod jobs;
pub mod serve;
pub mod store;

use std::sync::Arc;

pub use config::Config;
pub use http::{AppState, app};

use jobs::{JobLimits, Jobs};
use store::{SqlStore, Store, StoreError};

/// Opens the store (embedded, or the database and blob store --database-url and
/// --blob-url name).
pub async fn open_store(config: &Config) -> Result<Arc<dyn Store>, StoreError> {
    Ok(Arc::new(
        SqlStore::connect(
            config.database_url.as_deref(),
            config.blob_url.as_deref(),
            &config.data_dir,
        )
        .await?,
    ))
}

/// The job system on `store` with the configured limits.
pub fn job_system(store: Arc<dyn Store>, config: &Config) -> Arc<Jobs> {
    Jobs::new(
        store,
        JobLimits {
            queue_capacity: config.queue_capacity,
            fit_time_budget_s: config.fit_time_budget_s,
            lease_ms: config.lease_ms(),
            fit_memory_mib: config.fit_memory_mib,
        },
    )
}

/// Opens the store, requeues interrupted jobs, starts the workers and, on a first
/// start, seeds the demo library in the background.
pub async fn build(config: Config) -> Result<AppState, StoreError> {
    let store = open_store(&config).await?;
    store.remove_staging_leftovers()?;
    let jobs = job_system(Arc::clone(&store), &config);
    if let Err(e) = jobs.recover().await {
        tracing::error!(error = %e, "requeueing interrupted jobs failed");
    }
    if config.workers == 0 && !store.is_shared() {
        tracing::warn!(
            "--workers 0 on the embedded SQLite store: no process will run fits (worker processes need --database-url postgres://…)"
        );
    }
    jobs.spawn_workers(config.workers);
    jobs.watch_remote();
    let renders = jobs::render::Renders::new(
        config.render_workers,
        config.render_queue,
        config.renderer.forces_cpu(),
        store.render_cache(),
        store.is_shared().then(|| Arc::clone(&store)),
    );
    let state = AppState {
        store,
        jobs,
        renders,
        config: Arc::new(config),
        bodies: Arc::default(),
    };
    // A refit writes the next version of an existing material from a worker, outside
    // any handler: the worker forgets that material's cached bodies around the write.
    let bodies = Arc::clone(&state.bodies);
    state
        .jobs
        .on_material_written(Arc::new(move |id: &str| bodies.forget(id)));
    // Materials from before documents recorded Elog get it measured once.
    tokio::spawn(jobs::backfill::backfill_elog(Arc::clone(&state.store)));
    if state.config.demo {
        let seed_state = state.clone();
        tokio::spawn(async move {
            if let Err(e) = demo::seed(&seed_state).await {
                tracing::error!(error = %e, "seeding the demo library failed");
            }
        });
    }
    Ok(state)
}
