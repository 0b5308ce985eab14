//! The scaled-out service as an operator runs it: an API server with `--workers 0` and
//! two `specula-server worker` processes on one PostgreSQL queue and one blob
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

/// `specula-server` with the shared store's flags, then `extra`.
fn spawn(database_url: &str, data_dir: &Path, extra: &[&str]) -> Process {
    let child = Command::new(env!("CARGO_BIN_EXE_specula-server"))
        .args(["--database-url", database_url, "--data-dir"])
        .arg(data_dir)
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

#[test]
fn two_worker_processes_share_the_queue_and_survive_a_sigkill() {
    let Some(admin_url) = common::postgres_url() else {
        return;
    };
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    let url = runtime.block_on(common::fresh_database(&admin_url, "workers"));
    let data_dir = common::temp_dir("workers");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
    let base = format!("http://{addr}");
    let _api = spawn(
        &url,
        &data_dir,
        &["--bind", &addr.to_string(), "--workers", "0"],
    );
    let started = Instant::now();
    while ureq::get(format!("{base}/healthz")).call().is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the API server did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Workers after the API server: it ran the migrations.
    let mut worker_a = Some(spawn(&url, &data_dir, &["worker", "--concurrency", "1"]));
    let _worker_b = spawn(&url, &data_dir, &["worker", "--concurrency", "1"]);
    let pid_a = worker_a.as_ref().map(|w| w.0.id()).expect("worker a");

    let measurement: proto::MeasurementInfo = ureq::post(format!("{base}/v1/measurements?name=w"))
        .header("content-type", "application/octet-stream")
        .send(&common::text_measurement(0.3))
        .expect("upload")
        .body_mut()
        .read_json()
        .expect("measurement");
    let ids: Vec<String> = (0..6)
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
            killed = Some(running.id.clone());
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
}
