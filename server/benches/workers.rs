//! Fit throughput of the deployments, side by side in one run: the embedded default
//! (one `specula-server`, SQLite, its in-process worker), and an API server with
//! `--workers 0` on PostgreSQL with one and with two `specula-server worker` processes,
//! with the blobs in a shared directory and in an S3 bucket. Each uploads the same
//! synthetic suite (six MERL-grid measurements) and fits every one with the default
//! request; the table gives fits per minute, from the first submit to the last success.
//! A second table times previews (cache misses, one at a time) drawn by the API server
//! itself and by a render worker process on the same machine, which is the cost of the
//! queue between them.
//!
//! `cargo bench -p specula-server --bench workers`: starts its own throwaway PostgreSQL
//! and S3-protocol server through `scripts/postgres.sh` and `scripts/s3.sh`.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use brdf::analytic::{AnalyticModel, Brdf};

/// A child process, killed when dropped.
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn suite() -> Vec<Vec<u8>> {
    let ggx = |alpha: f64, kd: f64| AnalyticModel::Ggx {
        kd: [kd, kd * 1.5, kd * 2.0],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    };
    let models = [
        ggx(0.3, 0.1),
        ggx(0.05, 0.05),
        ggx(0.15, 0.2),
        AnalyticModel::CookTorrance {
            kd: [0.4, 0.05, 0.05],
            ks: [0.5; 3],
            roughness: 0.1,
            f0: 0.04,
        },
        AnalyticModel::BlinnPhong {
            kd: [0.05; 3],
            ks: [0.9; 3],
            exponent: 300.0,
            f0: 0.05,
        },
        AnalyticModel::AshikhminShirley {
            rd: [0.1, 0.3, 0.6],
            rs: [0.9, 0.5, 0.1],
            exponent: 200.0,
        },
    ];
    models
        .iter()
        .map(|m| {
            let mut out = Vec::new();
            brdf::merl::MerlBrdf::tabulate(|l, v| m.eval(l, v))
                .write(&mut out)
                .expect("merl");
            out
        })
        .collect()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port()
}

/// `specula-server ARGS` with `env` added, its log appended to
/// `specula-bench-workers.log` in the temporary directory.
fn spawn_with(args: &[String], env: &[(String, String)]) -> Process {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(std::env::temp_dir().join("specula-bench-workers.log"))
        .expect("log");
    Process(
        Command::new(env!("CARGO_BIN_EXE_specula-server"))
            .args(args)
            .envs(env.iter().map(|(k, v)| (k, v)))
            .env("RUST_LOG", "warn")
            .stdout(Stdio::from(log))
            .stderr(Stdio::null())
            .spawn()
            .expect("specula-server"),
    )
}

fn spawn(args: &[String]) -> Process {
    spawn_with(args, &[])
}

/// Waits (up to 30 s) until the server at `base` answers `/healthz`.
fn wait_healthy(base: &str) {
    let started = Instant::now();
    while ureq::get(format!("{base}/healthz")).call().is_err() {
        assert!(started.elapsed() < Duration::from_secs(30), "no server");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Uploads and fits the suite on the server at `base`; fits per minute.
fn run_suite(base: &str, suite: &[Vec<u8>]) -> f64 {
    wait_healthy(base);
    let ids: Vec<String> = suite
        .iter()
        .map(|bytes| {
            let info: proto::MeasurementInfo = ureq::post(format!("{base}/v1/measurements"))
                .header("content-type", "application/octet-stream")
                .send(bytes)
                .expect("upload")
                .body_mut()
                .read_json()
                .expect("info");
            info.id.into_string()
        })
        .collect();
    let clock = Instant::now();
    let jobs: Vec<String> = ids
        .iter()
        .map(|id| {
            let created: proto::JobCreated = ureq::post(format!("{base}/v1/fits"))
                .send_json(serde_json::json!({ "measurement": id }))
                .expect("submit")
                .body_mut()
                .read_json()
                .expect("created");
            created.id.into_string()
        })
        .collect();
    for id in &jobs {
        loop {
            let job: proto::Job = ureq::get(format!("{base}/v1/jobs/{id}"))
                .call()
                .expect("job")
                .body_mut()
                .read_json()
                .expect("job");
            if job.state.is_final() {
                assert_eq!(job.state, proto::JobState::Succeeded, "{job:?}");
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    jobs.len() as f64 / clock.elapsed().as_secs_f64() * 60.0
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "specula-bench-{name}-{}-{}",
        std::process::id(),
        server::store::new_id()
    ));
    std::fs::create_dir_all(&dir).expect("dir");
    dir
}

fn base_args(port: u16, data_dir: &Path) -> Vec<String> {
    vec![
        "--bind".into(),
        format!("127.0.0.1:{port}"),
        "--data-dir".into(),
        data_dir.display().to_string(),
        "--demo".into(),
        "false".into(),
    ]
}

/// A throwaway server of this run (`scripts/NAME.sh start`), stopped when dropped (also
/// when a row panics); the variables its start printed.
struct Service {
    script: std::path::PathBuf,
    dir: String,
    exports: Vec<(String, String)>,
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = Command::new(&self.script)
            .args(["stop", &self.dir])
            .status();
    }
}

impl Service {
    /// Runs `scripts/{name}.sh start`; `dir_key` names the exported directory to stop.
    fn start(name: &str, dir_key: &str) -> Service {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scripts/{name}.sh"));
        let out = Command::new(&script)
            .arg("start")
            .output()
            .unwrap_or_else(|e| panic!("scripts/{name}.sh: {e}"));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        // `export A=1 B=2` lines.
        let exports: Vec<(String, String)> = text
            .lines()
            .filter_map(|l| l.strip_prefix("export "))
            .flat_map(|l| l.split_whitespace())
            .filter_map(|kv| kv.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        let dir = exports
            .iter()
            .find(|(k, _)| k == dir_key)
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("{name}: no {dir_key}"));
        Service {
            script,
            dir,
            exports,
        }
    }

    fn value(&self, key: &str) -> String {
        self.exports
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("no {key}"))
    }
}

/// A fresh database on the PostgreSQL of `admin_url`; its URL.
fn fresh_database(admin_url: &str, name: &str) -> String {
    let db = format!("specula_bench_{name}_{}", &server::store::new_id()[..8]);
    let status = Command::new("psql")
        .args([admin_url, "-qc", &format!("CREATE DATABASE {db}")])
        .status()
        .expect("psql");
    assert!(status.success());
    format!(
        "{}/{db}",
        admin_url.rsplit_once('/').map_or(admin_url, |(b, _)| b)
    )
}

/// A shared store: a database, and a bucket prefix or a shared directory.
struct Shared {
    database_url: String,
    blob_url: Option<String>,
    data_dir: std::path::PathBuf,
    env: Vec<(String, String)>,
}

impl Shared {
    fn new(admin_url: &str, s3: Option<&Service>, name: &str) -> Shared {
        Shared {
            database_url: fresh_database(admin_url, name),
            blob_url: s3.map(|s| {
                format!(
                    "{}/{name}-{}",
                    s.value("SPECULA_TEST_S3_URL"),
                    server::store::new_id()
                )
            }),
            data_dir: temp(name),
            env: s3.map(|s| s.exports.clone()).unwrap_or_default(),
        }
    }

    /// `specula-server` on this store with `pre` flags, then `post` (a subcommand).
    fn spawn(&self, pre: &[&str], post: &[&str]) -> Process {
        // With an object store each process has a data directory of its own.
        let data_dir = match self.blob_url {
            Some(_) => temp("process"),
            None => self.data_dir.clone(),
        };
        let mut args: Vec<String> = vec![
            "--database-url".into(),
            self.database_url.clone(),
            "--data-dir".into(),
            data_dir.display().to_string(),
            "--demo".into(),
            "false".into(),
        ];
        if let Some(url) = &self.blob_url {
            args.extend(["--blob-url".into(), url.clone()]);
        }
        args.extend(pre.iter().map(|s| s.to_string()));
        args.extend(post.iter().map(|s| s.to_string()));
        spawn_with(&args, &self.env)
    }

    /// An API server with no fit worker on this store; its base URL.
    fn api(&self, pre: &[&str]) -> (Process, String) {
        let port = free_port().to_string();
        let bind = format!("127.0.0.1:{port}");
        let mut flags = vec!["--bind", bind.as_str(), "--workers", "0"];
        flags.extend_from_slice(pre);
        let process = self.spawn(&flags, &[]);
        let base = format!("http://{bind}");
        wait_healthy(&base);
        (process, base)
    }
}

/// Fits per minute of the suite with `workers` worker processes on `shared`.
fn fit_row(shared: &Shared, suite: &[Vec<u8>], workers: usize) -> f64 {
    let (_api, base) = shared.api(&[]);
    // The API server ran the migrations; workers start once it answers.
    let _workers: Vec<Process> = (0..workers)
        .map(|_| shared.spawn(&[], &["worker"]))
        .collect();
    run_suite(&base, suite)
}

/// Milliseconds of `count` highlight previews at distinct sizes (each a miss), one at a
/// time, from the API server at `base`: median and worst, and whether a render worker
/// drew them.
fn preview_row(base: &str, count: u32) -> (f64, f64, bool) {
    let created: proto::HighlightRecord = ureq::post(format!("{base}/v1/highlights"))
        .send_json(serde_json::json!({ "preset": "clover" }))
        .expect("highlight")
        .body_mut()
        .read_json()
        .expect("record");
    let mut ms = Vec::new();
    let mut remote = true;
    for k in 0..count {
        let clock = Instant::now();
        let response = ureq::get(format!(
            "{base}/v1/highlights/{}/preview.png?size={}&spp=16",
            created.id,
            256 + k
        ))
        .call()
        .expect("preview");
        ms.push(clock.elapsed().as_secs_f64() * 1e3);
        remote &= response.headers().contains_key("x-specula-render-worker");
    }
    ms.sort_by(f64::total_cmp);
    (ms[ms.len() / 2], ms[ms.len() - 1], remote)
}

fn main() {
    let suite = suite();
    let pg = Service::start("postgres", "SPECULA_PG_DIR");
    let s3 = Service::start("s3", "SPECULA_S3_DIR");
    let admin_url = pg.value("SPECULA_TEST_POSTGRES_URL");
    let mut rows = Vec::new();

    let port = free_port();
    let data = temp("sqlite");
    {
        let _server = spawn(&base_args(port, &data));
        let rate = run_suite(&format!("http://127.0.0.1:{port}"), &suite);
        rows.push(("embedded: SQLite + files, 1 in-process worker", rate));
    }
    for (workers, label) in [
        (
            1usize,
            "PostgreSQL + shared files, --workers 0, 1 worker process",
        ),
        (
            2,
            "PostgreSQL + shared files, --workers 0, 2 worker processes",
        ),
    ] {
        let shared = Shared::new(&admin_url, None, &format!("files{workers}"));
        rows.push((label, fit_row(&shared, &suite, workers)));
    }
    let shared = Shared::new(&admin_url, Some(&s3), "s3");
    rows.push((
        "PostgreSQL + S3 (moto), --workers 0, 2 worker processes",
        fit_row(&shared, &suite, 2),
    ));

    let count = 15;
    let shared = Shared::new(&admin_url, Some(&s3), "previews");
    let (_api, base) = shared.api(&[]);
    let here = preview_row(&base, count);
    let _render = shared.spawn(&[], &["worker", "--role", "render"]);
    // The API server looks for render workers once a second.
    std::thread::sleep(Duration::from_millis(2500));
    let there = preview_row(&base, count);
    drop((pg, s3));

    println!(
        "\nfit throughput, {} synthetic MERL measurements, default fit request:",
        suite.len()
    );
    println!("| deployment | fits / min | vs embedded |");
    println!("|---|---|---|");
    let embedded = rows[0].1;
    for (name, rate) in &rows {
        println!("| {name} | {rate:.1} | {:.2} |", rate / embedded);
    }
    println!(
        "\n{count} highlight previews, 256-270 px, 16 spp, each a cache miss, one at a time (PostgreSQL + S3):"
    );
    println!("| drawn by | median ms | worst ms | drawn remotely |");
    println!("|---|---|---|---|");
    for (name, (median, worst, remote)) in [
        ("the API server (no render worker)", here),
        ("a render worker process (same machine)", there),
    ] {
        println!("| {name} | {median:.0} | {worst:.0} | {remote} |");
    }
}
