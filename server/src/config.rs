//! Server configuration, from flags and environment variables.

use std::net::SocketAddr;
use std::path::PathBuf;

/// What draws previews (`--renderer`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RendererChoice {
    /// A wgpu adapter if one exists, else the CPU reference.
    Auto,
    /// The CPU reference renderer, always.
    Cpu,
}

impl RendererChoice {
    /// Whether the CPU reference is forced.
    pub fn forces_cpu(self) -> bool {
        self == RendererChoice::Cpu
    }
}

/// `specula-server` settings; every flag also reads `SPECULA_*` from the environment,
/// and is global: it may come before or after a subcommand (`specula-server worker
/// --database-url …` and `specula-server --database-url … worker` are the same).
#[derive(Debug, Clone, clap::Args)]
pub struct Config {
    /// Address to listen on.
    #[arg(
        long,
        global = true,
        env = "SPECULA_BIND",
        default_value = "127.0.0.1:8080"
    )]
    pub bind: SocketAddr,
    /// Where the store keeps its blobs, and the embedded database unless
    /// --database-url names another.
    #[arg(
        long,
        global = true,
        env = "SPECULA_DATA_DIR",
        default_value = "./specula-data"
    )]
    pub data_dir: PathBuf,
    /// The metadata and queue database: `sqlite://PATH` or `postgres://USER@HOST/DB`
    /// (credentials as libpq takes them). Default: `specula.db` in --data-dir.
    #[arg(long, global = true, env = "SPECULA_DATABASE_URL")]
    pub database_url: Option<String>,
    /// Where blobs (measurements, the render cache) are kept: `file://PATH`, or
    /// `s3://BUCKET/PREFIX` on an S3-compatible store whose endpoint and credentials come
    /// from the standard AWS variables (`AWS_ENDPOINT_URL`, `AWS_ACCESS_KEY_ID`,
    /// `AWS_SECRET_ACCESS_KEY`, `AWS_REGION`). Default: --data-dir. Uploads are staged
    /// in --data-dir either way.
    #[arg(long, global = true, env = "SPECULA_BLOB_URL")]
    pub blob_url: Option<String>,
    /// Fits run at once in this process (each on its own blocking thread); 0 runs an
    /// API server whose fits run in `specula-server worker` processes (PostgreSQL).
    #[arg(long, global = true, env = "SPECULA_WORKERS", default_value_t = 1)]
    pub workers: usize,
    /// Seconds a worker's claim on a running job lasts without a heartbeat (it sends
    /// one twice a second); a job whose worker died is taken by another after this.
    #[arg(long, global = true, env = "SPECULA_LEASE_S", default_value_t = 30.0)]
    pub lease_s: f64,
    /// Queued fits accepted before `POST /v1/fits` answers 429.
    #[arg(
        long,
        global = true,
        env = "SPECULA_QUEUE_CAPACITY",
        default_value_t = 64
    )]
    pub queue_capacity: usize,
    /// Largest accepted upload, bytes (a MERL file is 34,992,012).
    #[arg(long, global = true, env = "SPECULA_MAX_UPLOAD_BYTES", default_value_t = 64 * 1024 * 1024)]
    pub max_upload_bytes: u64,
    /// Largest accepted JSON body on other routes, bytes.
    #[arg(long, global = true, env = "SPECULA_MAX_JSON_BYTES", default_value_t = 1024 * 1024)]
    pub max_json_bytes: usize,
    /// Per-request timeout (uploads and event streams excepted), seconds.
    #[arg(
        long,
        global = true,
        env = "SPECULA_REQUEST_TIMEOUT_S",
        default_value_t = 30
    )]
    pub request_timeout_s: u64,
    /// Requests served at once.
    #[arg(
        long,
        global = true,
        env = "SPECULA_CONCURRENCY_LIMIT",
        default_value_t = 512
    )]
    pub concurrency_limit: usize,
    /// Time budget of one fit, seconds (a request may ask for less).
    #[arg(
        long,
        global = true,
        env = "SPECULA_FIT_TIME_BUDGET_S",
        default_value_t = 300.0
    )]
    pub fit_time_budget_s: f64,
    /// Memory the running fits of this process may hold together, MiB: each reserves
    /// 96 MiB + 400 bytes a sample of its measurement before it starts (a MERL table or
    /// the largest text upload: 650-860 MiB) and waits while the budget is spent; a fit
    /// needing more than all of it is refused (413).
    #[arg(
        long,
        global = true,
        env = "SPECULA_FIT_MEMORY_MIB",
        default_value_t = 2048
    )]
    pub fit_memory_mib: u64,
    /// Previews rendered at once.
    #[arg(
        long,
        global = true,
        env = "SPECULA_RENDER_WORKERS",
        default_value_t = 1
    )]
    pub render_workers: usize,
    /// Previews that may wait for a render slot before requests get 429.
    #[arg(
        long,
        global = true,
        env = "SPECULA_RENDER_QUEUE",
        default_value_t = 16
    )]
    pub render_queue: usize,
    /// `auto` (a wgpu adapter if one exists, else the CPU reference) or `cpu`.
    #[arg(long, global = true, env = "SPECULA_RENDERER", value_enum, default_value_t = RendererChoice::Auto)]
    pub renderer: RendererChoice,
    /// Largest preview side, in pixels.
    #[arg(
        long,
        global = true,
        env = "SPECULA_MAX_PREVIEW_PX",
        default_value_t = 2048
    )]
    pub max_preview_px: u32,
    /// Most light samples per pixel a preview scene may ask for.
    #[arg(
        long,
        global = true,
        env = "SPECULA_MAX_PREVIEW_SPP",
        default_value_t = 1024
    )]
    pub max_preview_spp: u32,
    /// Most work one preview may ask for, in millions of pixel × sample × object
    /// (a 2048² preset sphere at 256 samples is about 1,074).
    #[arg(
        long,
        global = true,
        env = "SPECULA_MAX_PREVIEW_MEGASAMPLES",
        default_value_t = 1100
    )]
    pub max_preview_megasamples: u64,
    /// Most work one highlight edit list may ask for, in millions of texel operations
    /// (a Gaussian blur of σ = 64 texels over all three keys of 1024² layers is about
    /// 2,300; the same at the default 128² layers about 36).
    #[arg(
        long,
        global = true,
        env = "SPECULA_MAX_EDIT_MEGAOPS",
        default_value_t = 2500
    )]
    pub max_edit_megaops: u64,
    /// Open connections at once; past it the longest-idle one is closed (and, when every
    /// one is busy, the new one). Kept below the process's open-file limit.
    #[arg(
        long,
        global = true,
        env = "SPECULA_MAX_CONNECTIONS",
        default_value_t = 1024
    )]
    pub max_connections: usize,
    /// Seconds a client has to send a request's headers, and that an idle keep-alive
    /// connection stays open.
    #[arg(
        long,
        global = true,
        env = "SPECULA_IDLE_TIMEOUT_S",
        default_value_t = 15
    )]
    pub idle_timeout_s: u64,
    /// Slowest accepted upload, bytes per second on average after a 10 s grace (408 below).
    #[arg(long, global = true, env = "SPECULA_MIN_UPLOAD_BYTES_PER_S", default_value_t = 16 * 1024)]
    pub min_upload_bytes_per_s: u64,
    /// Fit a small demo library from generated measurements at first start.
    #[arg(long, global = true, env = "SPECULA_DEMO", default_value_t = true, action = clap::ArgAction::Set)]
    pub demo: bool,
}

impl Config {
    /// `--lease-s` in milliseconds, within 1 s..=1 h.
    pub fn lease_ms(&self) -> i64 {
        (self.lease_s.clamp(1.0, 3600.0) * 1e3) as i64
    }

    /// Defaults for tests: a data directory, everything else as shipped, no demo.
    pub fn for_tests(data_dir: PathBuf) -> Config {
        Config {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            data_dir,
            database_url: None,
            blob_url: None,
            workers: 1,
            lease_s: 30.0,
            queue_capacity: 64,
            max_upload_bytes: 64 * 1024 * 1024,
            max_json_bytes: 1024 * 1024,
            request_timeout_s: 30,
            concurrency_limit: 512,
            fit_time_budget_s: 60.0,
            render_workers: 1,
            render_queue: 16,
            renderer: RendererChoice::Auto,
            max_preview_px: 2048,
            max_preview_spp: 1024,
            max_preview_megasamples: 1100,
            max_edit_megaops: 2500,
            fit_memory_mib: 2048,
            max_connections: 1024,
            idle_timeout_s: 15,
            min_upload_bytes_per_s: 16 * 1024,
            demo: false,
        }
    }
}
