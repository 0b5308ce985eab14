//! Fit throughput of the deployments, side by side in one run: the embedded default
//! (one `specula-server`, SQLite, its in-process worker), and an API server with
//! `--workers 0` on PostgreSQL with one and with two `specula-server worker` processes.
//! Each uploads the same synthetic suite (six MERL-grid measurements) and fits every one
//! with the default request; the table gives fits per minute, from the first submit to
//! the last success.
//!
//! `cargo bench -p specula-server --bench workers`: starts its own throwaway PostgreSQL
//! through `scripts/postgres.sh` (Debian's `postgresql` package).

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

/// `specula-server ARGS`, its log appended to `specula-bench-workers.log` in the
/// temporary directory (printed where a run fails).
fn spawn(args: &[String]) -> Process {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(std::env::temp_dir().join("specula-bench-workers.log"))
        .expect("log");
    Process(
        Command::new(env!("CARGO_BIN_EXE_specula-server"))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::from(log))
            .stderr(Stdio::null())
            .spawn()
            .expect("specula-server"),
    )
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
            info.id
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
            created.id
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

/// The throwaway PostgreSQL of this run, stopped when dropped (also when a row panics).
struct Postgres {
    admin_url: String,
    dir: String,
}

impl Drop for Postgres {
    fn drop(&mut self) {
        let _ = Command::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/postgres.sh"))
            .args(["stop", &self.dir])
            .status();
    }
}

/// Starts PostgreSQL (scripts/postgres.sh).
fn postgres() -> Postgres {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/postgres.sh");
    let out = Command::new(&script)
        .arg("start")
        .output()
        .expect("scripts/postgres.sh");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let value = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("export {key}=")))
            .expect(key)
            .to_string()
    };
    Postgres {
        admin_url: value("SPECULA_TEST_POSTGRES_URL"),
        dir: value("SPECULA_PG_DIR"),
    }
}

fn main() {
    let suite = suite();
    let pg = postgres();
    let admin_url = pg.admin_url.clone();
    let mut rows = Vec::new();

    let port = free_port();
    let data = temp("sqlite");
    {
        let _server = spawn(&base_args(port, &data));
        let rate = run_suite(&format!("http://127.0.0.1:{port}"), &suite);
        rows.push(("embedded: SQLite, 1 in-process worker", rate));
    }
    for workers in [1usize, 2] {
        let db = format!("specula_bench_{workers}_{}", &server::store::new_id()[..8]);
        let status = Command::new("psql")
            .args([&admin_url, "-qc", &format!("CREATE DATABASE {db}")])
            .status()
            .expect("psql");
        assert!(status.success());
        let url = format!(
            "{}/{db}",
            admin_url.rsplit_once('/').map_or(&*admin_url, |(b, _)| b)
        );
        let port = free_port();
        let data = temp("pg");
        let mut args = base_args(port, &data);
        args.extend([
            "--database-url".into(),
            url.clone(),
            "--workers".into(),
            "0".into(),
        ]);
        let _api = spawn(&args);
        let base = format!("http://127.0.0.1:{port}");
        // The API server runs the migrations; workers start once it answers.
        wait_healthy(&base);
        let _workers: Vec<Process> = (0..workers)
            .map(|_| {
                spawn(&[
                    "--database-url".into(),
                    url.clone(),
                    "--data-dir".into(),
                    data.display().to_string(),
                    "worker".into(),
                ])
            })
            .collect();
        let rate = run_suite(&base, &suite);
        rows.push((
            if workers == 1 {
                "PostgreSQL, --workers 0, 1 worker process"
            } else {
                "PostgreSQL, --workers 0, 2 worker processes"
            },
            rate,
        ));
    }
    drop(pg);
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
}
