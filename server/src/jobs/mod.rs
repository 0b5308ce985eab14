//! The fit queue and its workers. The queue lives in the store: a worker claims a job
//! with a lease that its heartbeat (twice a second, with the progress) renews, and a job
//! whose worker died is claimed again once the lease runs out; the embedded server, its
//! queue's only worker, also requeues what it left running at start. Workers are async
//! tasks, in the server or in `specula-server worker` processes, that run each fit on a
//! blocking thread, never on the async runtime, with a panic guard, a time budget, live
//! progress and cancellation that reaches the DCA loop through its observer (from
//! another process through the heartbeat). Events of fits that run in another process
//! reach this one's streams through `watch_remote`, which polls the store.

pub mod backfill;
pub mod memory;
pub mod remote_render;
pub mod render;

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use brdf::analytic_fit::{AnalyticFit, AnalyticFitOptions, StartEvent};
use brdf::fit::{FitEvent, FitOptions, Part, Source};
use proto::{AnalyticFitRequest, FitRequest, IsfFitRequest, Job, JobEvent, JobProgress, JobState};
use tokio::sync::{Notify, broadcast};

use crate::error::AppError;
use crate::store::{HeldJob, NewMaterial, Store, StoreError};

/// Queue limits and the fit budget.
#[derive(Debug, Clone, Copy)]
pub struct JobLimits {
    pub queue_capacity: usize,
    pub fit_time_budget_s: f64,
    /// How long a claim lasts without a heartbeat, milliseconds.
    pub lease_ms: i64,
    /// Memory the running fits of this process may hold together, MiB (`memory`).
    pub fit_memory_mib: u64,
}

/// The job system shared by handlers and workers.
#[derive(Debug)]
pub struct Jobs {
    store: Arc<dyn Store>,
    limits: JobLimits,
    events: broadcast::Sender<(String, JobEvent)>,
    cancels: Mutex<HashMap<String, Arc<AtomicBool>>>,
    wake: Notify,
    /// This process's worker names start with it (`host:pid/`), so the job records say
    /// where each fit ran.
    worker_prefix: String,
    /// Serialises the capacity check with the insert, so a burst cannot overfill the
    /// queue (this process is the queue's only writer of new jobs).
    admission: tokio::sync::Mutex<()>,
    /// The running fits' memory budget.
    memory: memory::FitMemory,
    /// Told the id of a material before and after a refit writes its next version
    /// (the server forgets its cached bodies: `http::bodies`).
    written: std::sync::RwLock<Option<Written>>,
}

/// What [`Jobs::on_material_written`] calls.
pub type MaterialWritten = Arc<dyn Fn(&str) + Send + Sync>;

/// A [`MaterialWritten`] that a derived `Debug` can show.
struct Written(MaterialWritten);

impl std::fmt::Debug for Written {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Written(..)")
    }
}

impl Jobs {
    pub fn new(store: Arc<dyn Store>, limits: JobLimits) -> Arc<Jobs> {
        let (events, _) = broadcast::channel(4096);
        Arc::new(Jobs {
            store,
            events,
            cancels: Mutex::new(HashMap::new()),
            wake: Notify::new(),
            worker_prefix: worker_prefix(),
            admission: tokio::sync::Mutex::new(()),
            memory: memory::FitMemory::new(limits.fit_memory_mib),
            limits,
            written: std::sync::RwLock::new(None),
        })
    }

    /// Calls `f` with a material's id just before and just after a refit stores its
    /// next version, in the worker, so that nothing cached of the old version outlives
    /// the write by more than the store's commit (the job's success is committed with
    /// the version: whoever sees it succeed finds the cache already cleared).
    pub fn on_material_written(&self, f: MaterialWritten) {
        if let Ok(mut w) = self.written.write() {
            *w = Some(Written(f));
        }
    }

    fn material_written(&self, id: &str) {
        if let Ok(w) = self.written.read()
            && let Some(Written(f)) = w.as_ref()
        {
            f(id);
        }
    }

    /// The running fits' memory budget (`POST /v1/fits` refuses a fit past it).
    pub fn memory(&self) -> &memory::FitMemory {
        &self.memory
    }

    /// Waits for `need_mib` of the fit memory budget while keeping the claimed `job`'s
    /// lease alive; `None` when the lease was lost meanwhile.
    async fn reserve_memory(
        &self,
        job: &Job,
        worker: &str,
        need_mib: u64,
    ) -> Option<tokio::sync::OwnedSemaphorePermit> {
        let mut reserve = std::pin::pin!(self.memory.reserve(need_mib));
        loop {
            match tokio::time::timeout(Duration::from_millis(500), &mut reserve).await {
                Ok(permit) => return Some(permit),
                Err(_) => {
                    tracing::debug!(job = %job.id, need_mib, "waiting for fit memory");
                    let beat = self
                        .store
                        .heartbeat(
                            &job.id,
                            worker,
                            JobProgress::default(),
                            None,
                            self.limits.lease_ms,
                        )
                        .await;
                    if let Ok(None) = beat {
                        return None;
                    }
                }
            }
        }
    }

    /// Starts `n` workers on the current runtime (none: the fits run elsewhere).
    pub fn spawn_workers(self: &Arc<Self>, n: usize) {
        for worker in 0..n {
            let jobs = Arc::clone(self);
            let name = format!("{}{worker}", self.worker_prefix);
            tokio::spawn(async move { jobs.worker_loop(name).await });
        }
    }

    /// When the queue is shared with other processes, relays the progress and state of
    /// the fits they run to this process's event streams: every 250 ms while anyone
    /// listens, the jobs changed since the last look (on the store's clock, with 2 s of
    /// slack for commits that lag), each update once.
    pub fn watch_remote(self: &Arc<Self>) {
        if !self.store.is_shared() {
            return;
        }
        let jobs = Arc::clone(self);
        tokio::spawn(async move {
            let mut seen: HashMap<String, (JobState, i64)> = HashMap::new();
            // The store's clock, which the workers' change times are on.
            let clock = || async {
                jobs.store
                    .clock_ms()
                    .await
                    .unwrap_or_else(|_| crate::store::now_ms())
            };
            let mut since_ms = clock().await;
            loop {
                tokio::time::sleep(Duration::from_millis(250)).await;
                if jobs.events.receiver_count() == 0 {
                    since_ms = clock().await;
                    seen.clear();
                    continue;
                }
                let now = clock().await;
                let changed = match jobs.store.jobs_changed_since(since_ms - 2_000).await {
                    Ok(changed) => changed,
                    Err(e) => {
                        tracing::warn!(error = %e, "watching the shared queue failed");
                        continue;
                    }
                };
                for (job, event) in changed {
                    jobs.relay(&mut seen, job, event);
                }
                seen.retain(|_, (_, updated)| *updated >= since_ms - 10_000);
                since_ms = now;
            }
        });
    }

    /// One changed job seen by `watch_remote`: its new state and its worker's last
    /// event, unless this process runs it (it emitted those itself) or it was relayed.
    fn relay(
        &self,
        seen: &mut HashMap<String, (JobState, i64)>,
        job: Job,
        event: Option<JobEvent>,
    ) {
        if job
            .worker
            .as_deref()
            .is_some_and(|w| w.starts_with(&self.worker_prefix))
        {
            return;
        }
        let before = seen.insert(job.id.clone().into(), (job.state, job.updated_ms));
        if before == Some((job.state, job.updated_ms)) {
            return;
        }
        let state_changed = before.map(|(state, _)| state) != Some(job.state);
        // A fit shorter than a poll shows up finished: its last event still goes first.
        if let Some(event) = event
            && (job.state == JobState::Running || state_changed)
        {
            self.emit(&job.id, event);
        }
        if state_changed {
            self.emit(
                &job.id,
                JobEvent::State {
                    state: job.state,
                    material: job.material,
                    error: job.error,
                },
            );
        }
    }

    /// Events of every job, tagged with the job id.
    pub fn subscribe(&self) -> broadcast::Receiver<(String, JobEvent)> {
        self.events.subscribe()
    }

    /// Queues a fit of a stored measurement.
    pub async fn submit(&self, request: FitRequest, team: Option<String>) -> Result<Job, AppError> {
        if self
            .store
            .measurement(&request.common().measurement, team.clone())
            .await?
            .is_none()
        {
            return Err(AppError::NotFound {
                what: "measurement",
                id: request.common().measurement.clone().into(),
            });
        }
        validate_kind(&request)?;
        if let FitRequest::Isf(IsfFitRequest {
            coeffs: Some(c), ..
        }) = request
            && !(2..=brdf::fit::MAX_COEFFICIENTS).contains(&c)
        {
            return Err(AppError::BadRequest(format!(
                "coeffs {c} is outside [2, {}]",
                brdf::fit::MAX_COEFFICIENTS
            )));
        }
        if let Some(t) = request.common().time_budget_s
            && !(t.is_finite() && t > 0.0)
        {
            return Err(AppError::BadRequest(format!(
                "time_budget_s {t} must be a positive number"
            )));
        }
        let _admitted = self.admission.lock().await;
        let queued = self.store.queued_jobs().await? as usize;
        if queued >= self.limits.queue_capacity {
            return Err(AppError::QueueFull {
                capacity: self.limits.queue_capacity,
                retry_after_s: 30,
            });
        }
        let job = self.store.create_job(request, team).await?;
        self.wake.notify_one();
        Ok(job)
    }

    /// Cancels a queued or running job; a running fit stops at its next DCA iteration.
    pub async fn cancel(&self, id: &str) -> Result<Job, AppError> {
        let job = self
            .store
            .job(id)
            .await?
            .ok_or_else(|| AppError::NotFound {
                what: "job",
                id: id.into(),
            })?;
        if job.state.is_final() {
            return Err(AppError::Conflict {
                id: id.into(),
                state: job.state.as_str().into(),
            });
        }
        if let Some(flag) = self
            .cancels
            .lock()
            .map_err(|_| AppError::Internal("cancel table poisoned".into()))?
            .get(id)
        {
            flag.store(true, Ordering::Relaxed);
        }
        if job.state == JobState::Running {
            // The worker, in this process or another, sees it at its next heartbeat.
            self.store.request_cancel(id).await?;
        }
        if job.state == JobState::Queued
            && self
                .store
                .finish_job(
                    id,
                    JobState::Cancelled,
                    None,
                    Some("cancelled before it ran".into()),
                    None,
                )
                .await?
        {
            self.emit(
                id,
                JobEvent::State {
                    state: JobState::Cancelled,
                    material: None,
                    error: Some("cancelled before it ran".into()),
                },
            );
        }
        self.store.job(id).await?.ok_or_else(|| AppError::NotFound {
            what: "job",
            id: id.into(),
        })
    }

    fn emit(&self, id: &str, event: JobEvent) {
        // No subscriber is fine: events are a live view, the store is the record.
        let _ = self.events.send((id.to_string(), event));
    }

    async fn worker_loop(self: Arc<Self>, worker: String) {
        loop {
            match self.store.claim_job(&worker, self.limits.lease_ms).await {
                Ok(Some(job)) => {
                    tracing::info!(worker, job = %job.id, "fit started");
                    self.run(job, &worker).await;
                }
                Ok(None) => {
                    let _ =
                        tokio::time::timeout(Duration::from_secs(1), self.wake.notified()).await;
                }
                Err(e) => {
                    tracing::error!(worker, error = %e, "claiming a job failed");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
            }
        }
    }

    /// Runs one claimed job to its end: the fit on a blocking thread, supervised by a
    /// heartbeat, then its result recorded, unless another worker took the job.
    async fn run(&self, job: Job, worker: &str) {
        let cancel = Arc::new(AtomicBool::new(false));
        if let Ok(mut table) = self.cancels.lock() {
            table.insert(job.id.clone().into(), Arc::clone(&cancel));
        }
        self.emit(
            &job.id,
            JobEvent::State {
                state: JobState::Running,
                material: None,
                error: None,
            },
        );
        let info = self
            .store
            .measurement(&job.measurement, job.team.clone())
            .await
            .ok()
            .flatten();
        // The fit's memory, reserved before it starts (jobs/memory.rs).
        let need_mib = memory::fit_mib(info.as_ref().map_or(0, |i| i.summary.samples));
        let Some(_memory) = self.reserve_memory(&job, worker, need_mib).await else {
            tracing::warn!(job = %job.id, worker, "lost the job's lease while waiting for memory");
            if let Ok(mut table) = self.cancels.lock() {
                table.remove(job.id.as_str());
            }
            return;
        };
        let shared = FitShared {
            cancel,
            progress: Arc::new(Mutex::new(JobProgress::default())),
            last_event: Arc::new(Mutex::new(None)),
        };
        let fit = self.spawn_fit(&job, &shared).await;
        let (outcome, held) = self.supervise(&job, worker, fit, &shared).await;
        if let Ok(mut table) = self.cancels.lock() {
            table.remove(job.id.as_str());
        }
        if !held {
            tracing::warn!(job = %job.id, worker, "lost the job's lease; its result is dropped");
            return;
        }
        let cancelled = shared.cancel.load(Ordering::Relaxed);
        let Some((state, material, error)) = self
            .settle(&job, worker, info.as_ref(), outcome, cancelled)
            .await
        else {
            tracing::warn!(job = %job.id, worker, "lost the job's lease while storing its material; nothing was stored");
            return;
        };
        // A success was recorded with its material, in one transaction.
        let recorded = match state {
            JobState::Succeeded => Ok(true),
            _ => {
                self.store
                    .finish_job(
                        &job.id,
                        state,
                        material.clone(),
                        error.clone(),
                        Some(worker),
                    )
                    .await
            }
        };
        match recorded {
            Ok(true) => tracing::info!(job = %job.id, state = state.as_str(), "fit finished"),
            Ok(false) => {
                tracing::warn!(job = %job.id, worker, "lost the job's lease at its end; its result is dropped");
                return;
            }
            Err(e) => tracing::error!(job = %job.id, error = %e, "recording the job's end failed"),
        }
        self.emit(
            &job.id,
            JobEvent::State {
                state,
                material: material.map(Into::into),
                error,
            },
        );
    }

    /// The fit on a blocking thread, its panics caught; its events go to this
    /// process's subscribers and to `shared.last_event` for the heartbeat.
    async fn spawn_fit(&self, job: &Job, shared: &FitShared) -> tokio::task::JoinHandle<FitThread> {
        let bytes = self
            .store
            .measurement_bytes(&job.measurement)
            .await
            .map_err(|e| format!("the measurement's blob is unreadable: {e}"));
        let budget = job
            .request
            .common()
            .time_budget_s
            .unwrap_or(self.limits.fit_time_budget_s)
            .min(self.limits.fit_time_budget_s);
        let request = job.request.clone();
        let events = self.events.clone();
        let job_id = job.id.clone();
        let last_event = Arc::clone(&shared.last_event);
        let (cancel, progress) = (Arc::clone(&shared.cancel), Arc::clone(&shared.progress));
        let started = std::time::Instant::now();
        tokio::task::spawn_blocking(move || {
            std::panic::catch_unwind(AssertUnwindSafe(|| {
                let emit = |ev: JobEvent| {
                    if let Ok(mut last) = last_event.lock() {
                        *last = Some(ev.clone());
                    }
                    let _ = events.send((job_id.clone().into(), ev));
                };
                let watch = FitWatch {
                    cancel: &cancel,
                    progress: &progress,
                    started,
                    emit: &emit,
                };
                fit_blocking(&bytes?, &request, budget, &watch)
            }))
        })
    }

    /// Waits for the fit with a heartbeat twice a second: progress reaches the store,
    /// the lease is renewed, and a cancel from another process arrives. Returns the
    /// fit's outcome and whether this worker still holds the job.
    async fn supervise(
        &self,
        job: &Job,
        worker: &str,
        mut fit: tokio::task::JoinHandle<FitThread>,
        shared: &FitShared,
    ) -> (FitOutcome, bool) {
        let beat = async || {
            let p = shared.progress.lock().map(|p| *p).unwrap_or_default();
            let ev = shared.last_event.lock().ok().and_then(|mut e| e.take());
            match self
                .store
                .heartbeat(&job.id, worker, p, ev, self.limits.lease_ms)
                .await
            {
                Ok(Some(cancel_requested)) => {
                    if cancel_requested {
                        shared.cancel.store(true, Ordering::Relaxed);
                    }
                    true
                }
                Ok(None) => false,
                // A store that is briefly unreachable costs a beat, not the fit.
                Err(e) => {
                    tracing::warn!(job = %job.id, error = %e, "heartbeat failed");
                    true
                }
            }
        };
        let mut held = true;
        let outcome = loop {
            tokio::select! {
                res = &mut fit => break res,
                _ = tokio::time::sleep(Duration::from_millis(500)) => {
                    if !beat().await {
                        // Another worker took the job (this one's lease ran out) or it
                        // ended: stop, and leave its record to whoever holds it.
                        held = false;
                        shared.cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
        };
        let held = held && beat().await;
        (outcome, held)
    }

    /// The job's final state, material and error; `None` when `worker` lost the job
    /// while storing its material (another worker holds it, and nothing was stored).
    async fn settle(
        &self,
        job: &Job,
        worker: &str,
        info: Option<&proto::MeasurementInfo>,
        outcome: FitOutcome,
        cancelled: bool,
    ) -> Option<(JobState, Option<String>, Option<String>)> {
        Some(match outcome {
            Ok(Ok(Ok(out))) if cancelled || out.was_cancelled() => (
                JobState::Cancelled,
                None,
                Some("cancelled while running".to_string()),
            ),
            Ok(Ok(Ok(out))) => match self.store_material(job, worker, info, out).await {
                Ok(id) => (JobState::Succeeded, Some(id), None),
                Err(AppError::Store(StoreError::LeaseLost { .. })) => return None,
                Err(e) => (
                    JobState::Failed,
                    None,
                    Some(format!("storing the material failed: {e}")),
                ),
            },
            Ok(Ok(Err(e))) => (JobState::Failed, None, Some(e)),
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                (
                    JobState::Failed,
                    None,
                    Some(format!("the fit panicked: {what}")),
                )
            }
            Err(e) => (
                JobState::Failed,
                None,
                Some(format!("the fit task failed: {e}")),
            ),
        })
    }

    async fn store_material(
        &self,
        job: &Job,
        worker: &str,
        info: Option<&proto::MeasurementInfo>,
        out: FitDone,
    ) -> Result<String, AppError> {
        let refit_of = job.request.common().refit.clone().map(String::from);
        // A refit's document keeps the material's name.
        let refit_name = match &refit_of {
            Some(id) => self.store.material(id, None).await?.map(|m| m.name),
            None => None,
        };
        let name = refit_name
            .or_else(|| job.request.common().name.clone())
            .or_else(|| info.and_then(|i| i.name.clone()))
            .unwrap_or_else(|| {
                format!(
                    "material-{}",
                    &job.measurement[..8.min(job.measurement.len())]
                )
            });
        let format = info.map_or_else(|| "unknown".into(), |i| i.format.clone());
        let source = Source {
            sha256: job.measurement.clone().into(),
            conversion: brdf::measured::conversion_of(&format),
            format,
            name: info.and_then(|i| i.name.clone()),
        };
        // A refit says on its version what it is (the import it read the data with).
        let note = match &refit_of {
            Some(_) => format!(
                "refit from its measurement ({})",
                source.conversion.as_deref().unwrap_or(&source.format)
            ),
            None => String::new(),
        };
        let (document, report) = match out {
            FitDone::Isf { output, options } => (
                output.material(Some(name.clone()), source, &options).into(),
                Some(output.report),
            ),
            FitDone::Analytic { fit, options } => (
                fit.material(Some(name.clone()), &source, &options)
                    .map_err(|e| AppError::Internal(e.to_string()))?
                    .into(),
                None,
            ),
        };
        // The refitted material's cached bodies go just before and just after its write.
        let written = refit_of.clone();
        if let Some(id) = &written {
            self.material_written(id);
        }
        let material = self
            .store
            .create_material(NewMaterial {
                name,
                description: String::new(),
                tags: job.request.common().tags.clone().unwrap_or_default(),
                measurement: Some(job.measurement.clone().into()),
                document,
                report,
                team: job.team.clone(),
                finishes: Some(HeldJob {
                    job: job.id.clone().into(),
                    worker: worker.to_string(),
                }),
                refit_of,
                note,
            })
            .await;
        if let Some(id) = &written {
            self.material_written(id);
        }
        Ok(material?.id.into())
    }

    /// At the start of the embedded server: requeue what it left running. A shared
    /// queue's running jobs may belong to live workers elsewhere; a dead worker's job is
    /// claimed again when its lease runs out.
    pub async fn recover(&self) -> Result<u64, AppError> {
        if self.store.is_shared() {
            return Ok(0);
        }
        let n = self.store.requeue_running().await?;
        if n > 0 {
            tracing::warn!(jobs = n, "requeued jobs left running by the previous run");
            self.wake.notify_waiters();
        }
        Ok(n)
    }
}

/// `host:pid/`, the prefix of this process's worker names (`host:pid/n`).
pub(crate) fn worker_prefix() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into());
    format!("{host}:{}/", std::process::id())
}

/// A finished fit and the options it ran with.
#[derive(Debug)]
pub enum FitDone {
    Isf {
        output: Box<brdf::fit::FitOutput>,
        options: FitOptions,
    },
    Analytic {
        fit: Box<AnalyticFit>,
        options: AnalyticFitOptions,
    },
}

impl FitDone {
    /// True when the fit stopped because it was asked to (it still holds its best model).
    fn was_cancelled(&self) -> bool {
        match self {
            FitDone::Isf { output, .. } => {
                output.report.stopped_because == proto::StopReason::Cancelled
            }
            FitDone::Analytic { fit, .. } => fit.stopped_because == proto::AnalyticStop::Cancelled,
        }
    }
}

/// Checks the settings name what this server knows (an objective, a model), so a bad
/// request is a 400 before it is queued; that each field belongs to its kind of fit the
/// request's type already says.
fn validate_kind(request: &FitRequest) -> Result<(), AppError> {
    match request {
        FitRequest::Isf(r) => {
            if let Some(objective) = &r.objective {
                brdf::fit::Objective::parse(objective).map_err(|_| {
                    AppError::BadRequest(format!(
                        "objective {objective:?}: an ISF fit takes render or absolute (ngan and isf are analytic objectives)"
                    ))
                })?;
            }
            Ok(())
        }
        FitRequest::Analytic(r) => analytic_options(r, 60.0)
            .map(|_| ())
            .map_err(|e| AppError::BadRequest(e.to_string())),
    }
}

/// The options of an analytic fit request.
fn analytic_options(
    request: &AnalyticFitRequest,
    budget_s: f64,
) -> Result<AnalyticFitOptions, brdf::BrdfError> {
    let model = request.model.as_str();
    let lobes = request.lobes.unwrap_or(1);
    if !(1..=2).contains(&lobes) {
        return Err(brdf::BrdfError::param(
            "lobes",
            format!("{lobes} must be 1 or 2"),
        ));
    }
    let defaults = AnalyticFitOptions::default();
    Ok(AnalyticFitOptions {
        model: brdf::analytic_fit::ModelKind::parse(model)?,
        lobes,
        shared_lobe: !request.per_channel.unwrap_or(false),
        objective: match request.objective.as_deref() {
            Some(o) => brdf::analytic_fit::Objective::parse(o)?,
            None => defaults.objective,
        },
        time_budget: Duration::try_from_secs_f64(budget_s).unwrap_or(defaults.time_budget),
        ..defaults
    })
}

fn part_name(part: Part) -> &'static str {
    match part {
        Part::RCurve => "r_curve",
        Part::SCurve => "s_curve",
        Part::Surface => "surface",
    }
}

/// The fit itself, on a blocking thread.
/// What the fit thread returns: the fit's result, or the panic it caught.
type FitThread = std::thread::Result<Result<FitDone, String>>;
/// The fit thread's result, or why the task could not be joined.
type FitOutcome = Result<FitThread, tokio::task::JoinError>;

/// What a running fit shares with its supervisor.
struct FitShared {
    cancel: Arc<AtomicBool>,
    progress: Arc<Mutex<JobProgress>>,
    /// The newest progress event, for the heartbeat (other processes stream it).
    last_event: Arc<Mutex<Option<JobEvent>>>,
}

/// What a fit thread reports to and hears from its supervisor, for both kinds of fit.
struct FitWatch<'a> {
    cancel: &'a AtomicBool,
    progress: &'a Mutex<JobProgress>,
    started: std::time::Instant,
    emit: &'a (dyn Fn(JobEvent) + Sync),
}

impl FitWatch<'_> {
    /// One step of the fit (a DCA iteration, a solver start): counted in the progress
    /// with its δ or cost, sent as `event`; stops the fit once it was cancelled.
    fn step(&self, last_delta: f64, event: JobEvent) -> ControlFlow<()> {
        if let Ok(mut p) = self.progress.lock() {
            p.iterations += 1;
            p.last_delta = last_delta;
            p.elapsed_ms = self.started.elapsed().as_secs_f64() * 1e3;
        }
        (self.emit)(event);
        if self.cancel.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

fn fit_blocking(
    measurement_bytes: &[u8],
    request: &FitRequest,
    budget_s: f64,
    watch: &FitWatch,
) -> Result<FitDone, String> {
    let measurement =
        crate::store::parse_measurement(measurement_bytes).map_err(|e| e.to_string())?;
    let request = match request {
        FitRequest::Isf(r) => r,
        FitRequest::Analytic(r) => {
            return fit_analytic_blocking(&measurement, r, budget_s, watch);
        }
    };
    let defaults = FitOptions::default();
    let options = FitOptions {
        form: request.form.unwrap_or(defaults.form),
        // A form asked for is kept; without one the fit picks the form that renders best.
        auto_form: request.form.is_none(),
        objective: match &request.objective {
            Some(name) => brdf::fit::Objective::parse(name).map_err(|e| e.to_string())?,
            None => defaults.objective,
        },
        basis: request.basis.unwrap_or(defaults.basis),
        coefficients: request.coeffs.unwrap_or(defaults.coefficients),
        time_budget: Duration::try_from_secs_f64(budget_s).unwrap_or(defaults.time_budget),
        ..defaults
    };
    let observer = |ev: &FitEvent| {
        let event = JobEvent::Iteration {
            channel: ev.channel,
            part: part_name(ev.part).into(),
            degrees: [ev.degrees.0, ev.degrees.1],
            record: ev.record,
        };
        watch.step(ev.record.delta, event)
    };
    let (_, output) =
        brdf::fit::fit_measurement(&measurement, &options, &observer).map_err(|e| e.to_string())?;
    Ok(FitDone::Isf {
        output: Box::new(output),
        options,
    })
}

/// An analytic fit, on the fit's blocking thread.
fn fit_analytic_blocking(
    measurement: &brdf::Measurement,
    request: &AnalyticFitRequest,
    budget_s: f64,
    watch: &FitWatch,
) -> Result<FitDone, String> {
    let options = analytic_options(request, budget_s).map_err(|e| e.to_string())?;
    let observer = |ev: &StartEvent| {
        let event = JobEvent::AnalyticStart {
            channels: ev.channels.iter().map(|&c| ["r", "g", "b"][c]).collect(),
            start: ev.start as u32,
            cost: ev.cost,
            evaluations: ev.evaluations as u64,
            elapsed_ms: ev.elapsed_ms,
        };
        watch.step(ev.cost, event)
    };
    let fit = brdf::analytic_fit::fit_analytic_observed(measurement, &options, &observer)
        .map_err(|e| e.to_string())?;
    Ok(FitDone::Analytic {
        fit: Box::new(fit),
        options,
    })
}
