//! The scaled-out service as an operator runs it: an API server with `--workers 0` and
//! two `specula-server worker` processes on one PostgreSQL queue and one blob store:
//! an S3 bucket when the test command's S3 server is there (`SPECULA_TEST_S3_URL`), so
//! that the processes share no directory, as on separate machines; else one blob
//! directory. Six fits spread over both workers, one worker is killed with SIGKILL in
//! the middle of a fit and the other finishes that job once its lease runs out, and the
//! API server streams the progress of fits it does not run and passes a cancel on to
//! the worker that runs one. Needs the test command's PostgreSQL
//! (`SPECULA_TEST_POSTGRES_URL`).
#![cfg(target_os = "linux")]

use std::io::{Read as _, Write as _};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use proto::{Job, JobState};

mod common;

/// A child process, killed (SIGKILL) when dropped.
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The store every process shares.
struct Shared {
    database_url: String,
    /// `s3://…`; `None`: the processes share `data_dir`'s blobs.
    blob_url: Option<String>,
    data_dir: std::path::PathBuf,
}

/// `specula-server` with the shared store's flags, then `extra`. With an object store,
/// each process has a data directory of its own (only uploads stage there).
fn spawn(shared: &Shared, extra: &[&str]) -> Process {
    let own_dir;
    let data_dir: &Path = match &shared.blob_url {
        Some(_) => {
            own_dir = common::temp_dir("workers-process");
            &own_dir
        }
        None => &shared.data_dir,
    };
    let mut command = Command::new(env!("CARGO_BIN_EXE_specula-server"));
    command
        .args(["--database-url", &shared.database_url, "--data-dir"])
        .arg(data_dir);
    if let Some(blob_url) = &shared.blob_url {
        command.args(["--blob-url", blob_url]);
    }
    let child = command
        .args(["--demo", "false", "--lease-s", "2"])
        .args(extra)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start specula-server");
    Process(child)
}

fn get_json<T: serde::de::DeserializeOwned>(base: &str, path: &str) -> T {
    ureq::get(format!("{base}{path}"))
        .call()
        .unwrap_or_else(|e| panic!("GET {path}: {e}"))
        .body_mut()
        .read_json()
        .unwrap_or_else(|e| panic!("GET {path}: {e}"))
}

/// The SSE stream of a job until its final state, as raw text.
fn read_events(addr: SocketAddr, id: &str) -> String {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(120)))
        .expect("timeout");
    write!(
        s,
        "GET /v1/jobs/{id}/events HTTP/1.1\r\nHost: x\r\nAccept: text/event-stream\r\n\r\n"
    )
    .expect("request");
    let mut text = String::new();
    let mut buf = [0u8; 4096];
    while !text.contains("\"state\":\"succeeded\"") && !text.contains("\"state\":\"failed\"") {
        let n = s.read(&mut buf).expect("events");
        assert!(n > 0, "the event stream ended early: {text}");
        text.push_str(&String::from_utf8_lossy(&buf[..n]));
    }
    text
}

/// An API server on `shared` with `extra` flags, once it answers; its base URL and
/// address.
fn api_server(shared: &Shared, extra: &[&str]) -> (Process, String, SocketAddr) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
    let base = format!("http://{addr}");
    let bind = addr.to_string();
    let mut args = vec!["--bind", bind.as_str()];
    args.extend_from_slice(extra);
    let process = spawn(shared, &args);
    let started = Instant::now();
    while ureq::get(format!("{base}/healthz")).call().is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the API server did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    (process, base, addr)
}

/// The store of one test: a fresh PostgreSQL database, and a fresh S3 prefix when the
/// test command's S3 server is there; `None` without PostgreSQL.
fn shared_store(name: &str) -> Option<Shared> {
    let admin_url = common::postgres_url()?;
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    Some(Shared {
        database_url: runtime.block_on(common::fresh_database(&admin_url, name)),
        blob_url: common::fresh_blob_url(name),
        data_dir: common::temp_dir(name),
    })
}

#[test]
fn two_worker_processes_share_the_queue_and_survive_a_sigkill() {
    let Some(shared) = shared_store("workers") else {
        return;
    };
    let (_api, base, addr) = api_server(&shared, &["--workers", "0"]);
    // Workers after the API server: it ran the migrations.
    let mut worker_a = Some(spawn(&shared, &["worker", "--concurrency", "1"]));
    let _worker_b = spawn(&shared, &["worker", "--concurrency", "1"]);
    let pid_a = worker_a.as_ref().map(|w| w.0.id()).expect("worker a");

    let measurement: proto::MeasurementInfo = ureq::post(format!("{base}/v1/measurements?name=w"))
        .header("content-type", "application/octet-stream")
        .send(&common::text_measurement(0.3))
        .expect("upload")
        .body_mut()
        .read_json()
        .expect("measurement");
    let ids: Vec<proto::JobId> = (0..6)
        .map(|k| {
            let created: proto::JobCreated = ureq::post(format!("{base}/v1/fits"))
                .send_json(serde_json::json!({
                    "measurement": measurement.id,
                    "name": format!("fit {k}"),
                }))
                .expect("submit")
                .body_mut()
                .read_json()
                .expect("created");
            created.id
        })
        .collect();
    // The last job waits behind five others: its whole stream comes through the API
    // server, which runs no fit.
    let events = std::thread::spawn({
        let id = ids[5].clone();
        move || read_events(addr, &id)
    });

    let on_a = |job: &Job| {
        job.worker
            .as_deref()
            .is_some_and(|w| w.contains(&format!(":{pid_a}/")))
    };
    let mut killed: Option<String> = None;
    let deadline = Instant::now() + Duration::from_secs(240);
    let jobs = loop {
        assert!(Instant::now() < deadline, "the fits did not finish");
        let jobs: Vec<Job> = ids
            .iter()
            .map(|id| get_json(&base, &format!("/v1/jobs/{id}")))
            .collect();
        if jobs.iter().all(|j| j.state.is_final()) {
            break jobs;
        }
        // Once worker a has finished a fit, kill it in the middle of its next one.
        if killed.is_none()
            && jobs
                .iter()
                .any(|j| j.state == JobState::Succeeded && on_a(j))
            && let Some(running) = jobs
                .iter()
                .find(|j| j.state == JobState::Running && on_a(j))
        {
            worker_a = None;
            killed = Some(running.id.clone().into());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    drop(worker_a);
    let killed = killed.expect("worker a never ran a second fit to kill it in");
    for job in &jobs {
        eprintln!(
            "job {} on {:?}: {} ms after submit{}",
            &job.id[..8],
            job.worker,
            job.updated_ms - job.created_ms,
            if job.id == killed {
                " (its first worker was killed mid-fit)"
            } else {
                ""
            }
        );
    }
    for job in &jobs {
        assert_eq!(job.state, JobState::Succeeded, "{job:?}");
        assert!(job.material.is_some(), "{job:?}");
    }
    assert!(
        jobs.iter().any(on_a),
        "worker a finished a fit before it was killed"
    );
    assert!(
        jobs.iter().any(|j| !on_a(j)),
        "worker b ran fits too: {jobs:?}"
    );
    let finished = jobs.iter().find(|j| j.id == killed).expect("killed job");
    assert!(
        !on_a(finished),
        "the job killed mid-fit was finished by the other worker: {finished:?}"
    );
    let stream = events.join().expect("event reader");
    assert!(
        stream.contains("event: iteration"),
        "the API server streamed a remote fit's iterations: {stream}"
    );
    assert!(stream.contains("\"state\":\"succeeded\""), "{stream}");
    // A cancel on the API server reaches the worker that runs the fit.
    let created: proto::JobCreated = ureq::post(format!("{base}/v1/fits"))
        .send_json(serde_json::json!({ "measurement": measurement.id, "name": "cancelled" }))
        .expect("submit")
        .body_mut()
        .read_json()
        .expect("created");
    let deadline = Instant::now() + Duration::from_secs(60);
    while get_json::<Job>(&base, &format!("/v1/jobs/{}", created.id)).state != JobState::Running {
        assert!(Instant::now() < deadline, "the last fit never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    ureq::delete(format!("{base}/v1/jobs/{}", created.id))
        .call()
        .expect("cancel");
    let cancelled = loop {
        let job: Job = get_json(&base, &format!("/v1/jobs/{}", created.id));
        if job.state.is_final() {
            break job;
        }
        assert!(
            Instant::now() < deadline,
            "the cancel never reached the worker"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(cancelled.state, JobState::Cancelled, "{cancelled:?}");
    assert!(cancelled.material.is_none(), "{cancelled:?}");

    let material: proto::Material = get_json(
        &base,
        &format!(
            "/v1/materials/{}",
            finished.material.as_deref().unwrap_or("")
        ),
    );
    assert_eq!(
        material.measurement.as_deref(),
        Some(measurement.id.as_str())
    );
    // Exactly one material per succeeded fit: the killed worker's fit stored none.
    let library: Vec<proto::MaterialSummary> = get_json(&base, "/v1/materials");
    assert_eq!(library.len(), ids.len(), "{library:?}");
}

/// A highlight's preview at `size` px: its `X-Specula-Cache`, `X-Specula-Render-Worker`
/// (present when a render worker process drew it) and `X-Specula-Renderer`.
fn preview(base: &str, id: &str, size: u32) -> (String, Option<String>, String) {
    let response = ureq::get(format!(
        "{base}/v1/highlights/{id}/preview.png?size={size}&spp=2"
    ))
    .call()
    .unwrap_or_else(|e| panic!("preview at {size} px: {e}"));
    let header = |name: &str| {
        response
            .headers()
            .get(name)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    };
    (
        header("x-specula-cache").unwrap_or_default(),
        header("x-specula-render-worker"),
        header("x-specula-renderer").unwrap_or_default(),
    )
}

#[test]
fn a_render_worker_process_draws_an_api_servers_previews_into_the_shared_cache() {
    let Some(shared) = shared_store("renders") else {
        return;
    };
    let cpu = ["--workers", "0", "--renderer", "cpu"];
    let (_api, base, _) = api_server(&shared, &cpu);
    let created: proto::HighlightRecord = ureq::post(format!("{base}/v1/highlights"))
        .send_json(serde_json::json!({ "preset": "clover" }))
        .expect("create a highlight")
        .body_mut()
        .read_json()
        .expect("record");
    let id = created.id;
    // No render worker yet: the API server draws its previews itself.
    let (cache, worker, _) = preview(&base, &id, 32);
    assert_eq!((cache.as_str(), worker), ("miss", None));

    let render_worker = spawn(
        &shared,
        &["--renderer", "cpu", "worker", "--role", "render"],
    );
    let pid = render_worker.0.id();
    // Once it has said it is alive, the API server queues its previews for it.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut size = 33;
    let drawn_by = loop {
        let (cache, worker, renderer) = preview(&base, &id, size);
        if let Some(worker) = worker {
            assert_eq!(cache, "miss");
            assert!(renderer.starts_with("cpu"), "{renderer}");
            break worker;
        }
        assert!(
            Instant::now() < deadline,
            "no preview was drawn by the render worker"
        );
        size += 1;
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        drawn_by.contains(&format!(":{pid}/render")),
        "drawn by the render worker process {pid}: {drawn_by}"
    );
    // Another API server on the same store, with nothing of its own, serves that PNG
    // from the cache on the blob store.
    let (_api2, base2, _) = api_server(&shared, &cpu);
    let (cache, worker, _) = preview(&base2, &id, size);
    assert_eq!((cache.as_str(), worker), ("hit", None));

    // With the render worker gone (SIGKILL), previews are drawn in process again.
    drop(render_worker);
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        size += 1;
        let (cache, worker, renderer) = preview(&base, &id, size);
        if worker.is_none() {
            assert_eq!(cache, "miss");
            assert!(renderer.starts_with("cpu"), "{renderer}");
            break;
        }
        assert!(
            Instant::now() < deadline,
            "previews still wait for a dead render worker"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}
