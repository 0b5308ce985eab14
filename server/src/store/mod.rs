//! Persistence behind one trait: measurements (metadata + content-addressed blobs),
//! the job queue with its leases, and versioned materials. **Nothing outside `store/`
//! knows which backend runs**: the server holds an `Arc<dyn Store>`. One SQL backend
//! (`sql.rs`) runs on the embedded SQLite file (WAL, migrations) or on PostgreSQL, with
//! the blobs in a directory or an S3-compatible object store (`blobs/`).

mod blobs;
mod sql;

use std::future::Future;
use std::path::{Path, PathBuf};
use std::pin::Pin;

use proto::{
    FitReport, FitRequest, Job, JobEvent, JobProgress, JobState, Material, MaterialPatch,
    MaterialSummary, MeasurementInfo,
};

pub use blobs::Cache;
pub use sql::{Dialect, SqlStore};

/// Errors of a store backend.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    #[error("migrations: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("blob I/O at {path}: {source}")]
    Blob {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("object store at {key}: {source}")]
    Object {
        key: String,
        #[source]
        source: object_store::Error,
    },
    /// A worker's result for a job it no longer holds (its lease ran out and another
    /// worker took the job): nothing was stored.
    #[error("job {job} is no longer held by worker {worker}")]
    LeaseLost { job: String, worker: String },
    #[error("corrupt record {what}: {message}")]
    Corrupt { what: String, message: String },
    /// A value that cannot be stored as it is (nothing was written).
    #[error("cannot store the {what}: {message}")]
    Invalid { what: String, message: String },
}

impl StoreError {
    /// Whether the database refused for contention alone (SQLite busy or locked,
    /// PostgreSQL serialization failure, deadlock or lock timeout, or no pooled
    /// connection in time): the same request may succeed when retried.
    pub fn is_busy(&self) -> bool {
        match self {
            StoreError::Database(sqlx::Error::PoolTimedOut) => true,
            StoreError::Database(sqlx::Error::Database(db)) => {
                let code = db.code();
                // SQLite: 5 SQLITE_BUSY, 6 SQLITE_LOCKED and their extended codes
                // (517 BUSY_SNAPSHOT, 261 BUSY_RECOVERY, 262 LOCKED_SHAREDCACHE).
                matches!(
                    code.as_deref(),
                    Some("5" | "6" | "261" | "262" | "517" | "40001" | "40P01" | "55P03")
                ) || db.message().contains("database is locked")
            }
            _ => false,
        }
    }
}

/// `Result` with [`StoreError`].
pub type StoreResult<T> = Result<T, StoreError>;

/// A boxed future, so that the trait stays object safe.
pub type StoreFuture<'a, T> = Pin<Box<dyn Future<Output = StoreResult<T>> + Send + 'a>>;

/// A stored measurement's bytes, parsed (CPU work: call it on a blocking thread).
pub fn parse_measurement(bytes: &[u8]) -> Result<brdf::Measurement, brdf::BrdfError> {
    brdf::Measurement::read(std::io::Cursor::new(bytes))
}

/// A new material, as a finished fit produces it.
#[derive(Debug, Clone)]
pub struct NewMaterial {
    pub name: String,
    pub description: String,
    pub tags: Vec<String>,
    pub measurement: Option<String>,
    pub document: proto::MaterialDocument,
    pub report: Option<FitReport>,
    /// The owning team; `None` in single-team mode.
    pub team: Option<String>,
    /// The running job whose result this is: the material is stored only while the
    /// worker still holds the job, and that job succeeds with it in the same
    /// transaction, so a fit whose lease ran out (another worker took the job) stores no
    /// second material.
    pub finishes: Option<HeldJob>,
    /// A refit: the document becomes the next version of this material (its name,
    /// description and tags kept, `note` on the version) instead of a new material.
    pub refit_of: Option<String>,
    /// The new version's note (a refit's); a new material's first version has none.
    pub note: String,
}

/// A running job and the worker that holds it.
#[derive(Debug, Clone)]
pub struct HeldJob {
    pub job: String,
    pub worker: String,
}

/// A highlight version to store.
#[derive(Debug, Clone)]
pub struct NewHighlightVersion {
    pub name: String,
    pub tags: Vec<String>,
    /// The version the edits apply to (0 for a new highlight).
    pub base_version: u32,
    /// The edits that made it from `base_version`.
    pub edits: Vec<proto::HighlightEdit>,
    pub asset: proto::HighlightAsset,
    /// Visible to every team (`None`: unchanged, or false for a new highlight).
    pub shared: Option<bool>,
    /// Archived (`None`: unchanged, or false for a new highlight).
    pub archived: Option<bool>,
    /// What the version was saved for ("" for none).
    pub note: String,
}

/// A version whose Elog is to be measured (see [`Store::elog_pending`]).
#[derive(Debug, Clone)]
pub struct ElogPending {
    pub material: String,
    pub version: u32,
    pub measurement: String,
    pub document: proto::MaterialDocument,
}

/// Filters of `GET /v1/materials`.
#[derive(Debug, Clone, Default)]
pub struct MaterialQuery {
    pub tag: Option<String>,
    /// Case-insensitive substring of name or description.
    pub text: Option<String>,
    pub form: Option<proto::Form>,
    /// `name`, `created` (newest first, the default) or `error` (lowest E∞ first).
    pub sort: Option<String>,
    /// Only what this team may see (its own, shared and team-less materials); `None`: all.
    pub viewer: Option<String>,
    /// The archived materials instead of the library.
    pub archived: bool,
    /// Only the materials that must be refitted (a stale import).
    pub stale: bool,
}

/// What a token may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenAccess {
    /// Read what its team sees.
    ReadOnly,
    /// Also write its team's items.
    ReadWrite,
    /// Also change the items from before teams existed, which are read-only to the
    /// other tokens.
    Admin,
}

impl TokenAccess {
    pub fn can_write(self) -> bool {
        self != TokenAccess::ReadOnly
    }

    /// The `access` column of `admin list-tokens`.
    pub fn name(self) -> &'static str {
        match self {
            TokenAccess::ReadOnly => "read-only",
            TokenAccess::ReadWrite => "read-write",
            TokenAccess::Admin => "admin",
        }
    }
}

/// What a valid token grants.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TokenGrant {
    pub team: String,
    pub access: TokenAccess,
}

/// A token as `admin list-tokens` shows it: never the token itself, only an id (the
/// first 16 hex digits of its SHA-256) that `admin revoke-token` takes.
#[derive(Debug, Clone, PartialEq)]
pub struct TokenInfo {
    pub id: String,
    pub team: proto::Team,
    pub access: TokenAccess,
    pub created_ms: i64,
}

/// How often [`TeamStore::has_teams`] looks again while no team exists, milliseconds.
pub const TEAMS_RECHECK_MS: i64 = 1000;

/// How many hex digits of a token's hash name it in `admin list-tokens`.
pub const TOKEN_ID_HEX: usize = 16;

/// Teams and their API tokens (part of every [`Store`]).
pub trait TeamStore: Send + Sync {
    fn create_team(&self, name: &str) -> StoreFuture<'_, proto::Team>;
    fn team_by_name(&self, name: &str) -> StoreFuture<'_, Option<proto::Team>>;
    fn team_count(&self) -> StoreFuture<'_, u64>;
    /// Whether any team exists, so whether requests need a token: asked by every
    /// request, so backends answer from memory. Once true it stays true in a running
    /// process (deleting the last team leaves it closed to every request, since no
    /// token is left, until it restarts); a team created through this store shows at
    /// once, one created by another process (`specula-server admin`) within
    /// [`TEAMS_RECHECK_MS`].
    fn has_teams(&self) -> StoreFuture<'_, bool>;
    /// Stores the hash of a new token and returns the token, which is never stored.
    fn create_token(&self, team_id: &str, access: TokenAccess) -> StoreFuture<'_, String>;
    fn token_grant(&self, token: &str) -> StoreFuture<'_, Option<TokenGrant>>;
    /// Every live token, oldest first.
    fn tokens(&self) -> StoreFuture<'_, Vec<TokenInfo>>;
    /// Revokes the tokens whose id (see [`TokenInfo::id`]) or whose full value is
    /// `id_or_token`; the number revoked (0 or 1: an id prefix shorter than
    /// [`TOKEN_ID_HEX`] is refused as ambiguous).
    fn revoke_token(&self, id_or_token: &str) -> StoreFuture<'_, u64>;
    /// Deletes team `team_id` in one transaction: its tokens (refused from the next
    /// request), its fit jobs (a running one's result is then refused: its lease is
    /// gone), its materials and highlights with every version, and its records of the
    /// measurements it uploaded (bytes another team also uploaded stay theirs). What
    /// was deleted, counted; `None` when no such team exists.
    fn delete_team(&self, team_id: &str) -> StoreFuture<'_, Option<DeletedTeam>>;
}

/// What [`TeamStore::delete_team`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeletedTeam {
    pub tokens: u64,
    pub jobs: u64,
    pub materials: u64,
    pub highlights: u64,
    pub measurements: u64,
}

/// A render another process asked for, as a render worker claims it.
#[derive(Debug, Clone)]
pub struct RenderTask {
    /// The content hash of what it draws: the PNG's key in the render cache.
    pub key: String,
    /// What to draw (JSON, `jobs::remote_render::RenderRequest`).
    pub request: String,
}

/// How a queued render ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderOutcome {
    /// The PNG is in the render cache under the task's key.
    Done {
        stats: proto::RenderStats,
        /// The render worker that drew it.
        worker: String,
    },
    /// `bad_scene`: the scene cannot render as asked (a 400); else the renderer failed.
    Failed { bad_scene: bool, message: String },
}

/// The queue of previews that render worker processes draw (part of every [`Store`]).
/// Only a shared store (PostgreSQL) has other processes to draw them; on the embedded
/// store no render worker ever registers, and API servers render in process.
pub trait RenderQueue: Send + Sync {
    /// A render worker is alive, and `device` draws its renders (sent every second).
    fn register_render_worker(&self, worker: &str, device: &str) -> StoreFuture<'_, ()>;
    /// The devices of the render workers heard from in the last `within_ms` (on the
    /// store's clock), sorted, each once.
    fn render_devices(&self, within_ms: i64) -> StoreFuture<'_, Vec<String>>;
    /// Queues a render of `key` unless one is queued, running or done (a failed one is
    /// queued again).
    fn submit_render(&self, key: &str, request: &str) -> StoreFuture<'_, ()>;
    /// Takes the oldest queued render, or a running one whose lease ran out, for
    /// `worker` with a lease of `lease_ms`.
    fn claim_render(&self, worker: &str, lease_ms: i64) -> StoreFuture<'_, Option<RenderTask>>;
    /// Renews `worker`'s lease; false when it no longer holds the render.
    fn renew_render(&self, key: &str, worker: &str, lease_ms: i64) -> StoreFuture<'_, bool>;
    /// Records how `worker`'s render ended; false when it no longer held it. Finished
    /// rows older than ten minutes are removed on the way (their PNGs stay cached).
    fn finish_render(
        &self,
        key: &str,
        worker: &str,
        outcome: RenderOutcome,
    ) -> StoreFuture<'_, bool>;
    /// How the render of `key` ended; `None` while it is queued or running, or when no
    /// render of it is known.
    fn render_outcome(&self, key: &str) -> StoreFuture<'_, Option<RenderOutcome>>;
}

/// The storage the service runs on.
pub trait Store: TeamStore + RenderQueue + std::fmt::Debug {
    /// Stores a measurement whose bytes are in the file `staged` (moved into the blob
    /// store on success) as `team`'s (`None`: without a team, visible to all). The
    /// bytes are stored once per hash; each team has its own record (name, time).
    /// Idempotent per team: a record the team already has is returned with `false`.
    fn put_measurement(
        &self,
        info: MeasurementInfo,
        staged: &Path,
        team: Option<String>,
    ) -> StoreFuture<'_, (MeasurementInfo, bool)>;
    /// `viewer`'s record of a measurement (its own, or one without a team); `None`
    /// for `viewer` means any record (single-team mode and the workers).
    fn measurement(
        &self,
        id: &str,
        viewer: Option<String>,
    ) -> StoreFuture<'_, Option<MeasurementInfo>>;
    /// A measurement's bytes, as they were uploaded. The store hands out bytes, not
    /// paths, so that a blob store that is not a filesystem can implement it.
    fn measurement_bytes(&self, id: &str) -> StoreFuture<'_, Vec<u8>>;
    /// A local directory for staging uploads while they are hashed and validated
    /// (`put_measurement` then moves or puts the file into the blob store).
    fn staging_dir(&self) -> PathBuf;
    /// At the start of the server that takes uploads: removes what a killed upload
    /// left staged (never called by worker processes, which share the directory).
    fn remove_staging_leftovers(&self) -> StoreResult<u64>;
    /// The render cache on the blob store, shared by every process on this store.
    fn render_cache(&self) -> Cache;
    /// Where the blobs are (`file://…` or `s3://…`), for logs.
    fn blob_url(&self) -> &str;
    /// The clock that leases and job change times are on, ms since the Unix epoch: on a
    /// shared store the database server's, so that processes on machines whose clocks
    /// disagree agree on when a lease runs out.
    fn clock_ms(&self) -> StoreFuture<'_, i64>;

    fn create_job(&self, request: FitRequest, team: Option<String>) -> StoreFuture<'_, Job>;
    fn job(&self, id: &str) -> StoreFuture<'_, Option<Job>>;
    /// The newest jobs, of one team when `team` is given.
    fn jobs(&self, limit: u32, team: Option<String>) -> StoreFuture<'_, Vec<Job>>;
    fn queued_jobs(&self) -> StoreFuture<'_, u64>;
    /// Takes the oldest queued job, or a running job whose lease ran out (its worker
    /// died), and marks it running on `worker` with a lease of `lease_ms`.
    fn claim_job(&self, worker: &str, lease_ms: i64) -> StoreFuture<'_, Option<Job>>;
    /// A running job's worker reports progress (and its last event, which API servers
    /// in other processes stream) and renews its lease. `None`: `worker` no longer
    /// holds the job (it finished, or its lease ran out and another worker took it);
    /// `Some(true)`: a cancel was requested.
    fn heartbeat(
        &self,
        id: &str,
        worker: &str,
        progress: JobProgress,
        last_event: Option<JobEvent>,
        lease_ms: i64,
    ) -> StoreFuture<'_, Option<bool>>;
    /// Asks the worker of a running job to stop (it sees it at its next heartbeat);
    /// false if the job is not running.
    fn request_cancel(&self, id: &str) -> StoreFuture<'_, bool>;
    /// Jobs changed at or after `since_ms`, with their workers' last events, for the
    /// event streams of fits that run in another process.
    fn jobs_changed_since(&self, since_ms: i64) -> StoreFuture<'_, Vec<(Job, Option<JobEvent>)>>;
    /// Moves a job to a final state (only from queued or running, and with `worker`
    /// given, only while that worker holds it); false if it was final or held by
    /// another worker.
    fn finish_job(
        &self,
        id: &str,
        state: JobState,
        material: Option<String>,
        error: Option<String>,
        worker: Option<&str>,
    ) -> StoreFuture<'_, bool>;
    /// At the start of the embedded server, the only worker of its queue: jobs left
    /// running by a stopped server go back to the queue.
    fn requeue_running(&self) -> StoreFuture<'_, u64>;
    /// Whether other processes may share this store's queue (PostgreSQL), so that a
    /// job running elsewhere is not this process's to requeue.
    fn is_shared(&self) -> bool;

    fn create_material(&self, material: NewMaterial) -> StoreFuture<'_, Material>;
    /// A material at `version`, or its latest.
    fn material(&self, id: &str, version: Option<u32>) -> StoreFuture<'_, Option<Material>>;
    /// The materials `query` selects. A row that cannot be decoded is skipped (and
    /// logged, and counted in [`Store::undecodable_rows`]): one bad row never fails
    /// the list.
    fn materials(&self, query: MaterialQuery) -> StoreFuture<'_, Vec<MaterialSummary>>;
    /// Rows that listings skipped because they could not be decoded (`what id: why`),
    /// at most [`MAX_UNDECODABLE_REPORTED`] of them, for `/readyz`.
    fn undecodable_rows(&self) -> Vec<String>;
    /// Latest versions whose document records no Elog (it predates Elog) while their
    /// material has a measurement, and that were not measured since: what the server
    /// measures once, in the background, after an upgrade (`jobs::backfill`).
    fn elog_pending(&self) -> StoreFuture<'_, Vec<ElogPending>>;
    /// Records the Elog and floor measured for a version [`Store::elog_pending`] gave
    /// (`None`: it could not be measured); the version is not listed again either way.
    fn set_elog(&self, id: &str, version: u32, elog: Option<(f64, f64)>) -> StoreFuture<'_, ()>;
    /// Applies a patch as a new version; `None` when the material does not exist.
    fn patch_material(&self, id: &str, patch: MaterialPatch) -> StoreFuture<'_, Option<Material>>;
    fn material_count(&self) -> StoreFuture<'_, u64>;

    /// Stores a new highlight at version 1, owned by `team`.
    fn create_highlight(
        &self,
        first: NewHighlightVersion,
        team: Option<String>,
    ) -> StoreFuture<'_, proto::HighlightRecord>;
    /// A highlight at `version`, or its latest.
    fn highlight(
        &self,
        id: &str,
        version: Option<u32>,
    ) -> StoreFuture<'_, Option<proto::HighlightRecord>>;
    /// Every highlight this team may see (`None`: all).
    /// The highlights `viewer` may see (`None`: all): the archived ones with `archived`,
    /// else the others.
    fn highlights(
        &self,
        viewer: Option<String>,
        archived: bool,
    ) -> StoreFuture<'_, Vec<proto::HighlightSummary>>;
    /// Adds version `after + 1`, only if `after` is still the latest (else `Ok(None)`:
    /// someone else edited it first, and nothing is stored).
    fn add_highlight_version(
        &self,
        id: &str,
        after: u32,
        next: NewHighlightVersion,
    ) -> StoreFuture<'_, Option<proto::HighlightRecord>>;
}

/// How many undecodable rows `/readyz` names.
pub const MAX_UNDECODABLE_REPORTED: usize = 32;

/// SHA-256 of a token, as stored.
pub fn token_hash(token: &str) -> String {
    crate::digest::sha256_hex(token.as_bytes())
}

/// A new API token: `spk_` and 32 random bytes from the OS, in hex.
pub fn new_token() -> StoreResult<String> {
    let mut bytes = [0u8; 32];
    getrandom::getrandom(&mut bytes).map_err(|e| StoreError::Corrupt {
        what: "random source".into(),
        message: e.to_string(),
    })?;
    Ok(format!("spk_{}", crate::digest::hex(&bytes)))
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// A random 128-bit id in hex (job and material ids).
pub fn new_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    // Two independently seeded SipHash states mixed with time and a counter.
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut parts = [0u64; 2];
    for (i, part) in parts.iter_mut().enumerate() {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(n);
        h.write_i64(now_ms());
        h.write_usize(i);
        h.write_u32(std::process::id());
        *part = h.finish();
    }
    format!("{:016x}{:016x}", parts[0], parts[1])
}
