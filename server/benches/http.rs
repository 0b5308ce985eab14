//! The service under load, on loopback: requests/s and p50/p99 latency of
//! `GET /v1/materials/{id}` at 64 and 256 connections (wrk), against a trivial axum
//! handler measured in the same run; upload throughput of 35 MB MERL files; and peak RSS
//! after 8 concurrent uploads and a full queue. `cargo bench -p specula-server --bench http`
//! (needs `wrk`: `apt-get install wrk`).

use std::process::Command;
use std::time::Instant;

use brdf::analytic::{AnalyticModel, Brdf};

fn wrk(url: &str, connections: u32) -> Option<(f64, String, String)> {
    let out = Command::new("wrk")
        .args(["-t2", &format!("-c{connections}"), "-d5s", "--latency", url])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let rps = text
        .lines()
        .find(|l| l.starts_with("Requests/sec:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    let pct = |p: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(p))
            .and_then(|l| l.split_whitespace().nth(1))
            .unwrap_or("?")
            .to_string()
    };
    Some((rps, pct("50%"), pct("99%")))
}

fn merl_bytes(alpha: f64) -> Vec<u8> {
    let model = AnalyticModel::Ggx {
        kd: [0.1; 3],
        ks: [1.0; 3],
        alpha,
        f0: 0.04,
    };
    let mut out = Vec::new();
    brdf::merl::MerlBrdf::tabulate(|l, v| model.eval(l, v))
        .write(&mut out)
        .expect("merl");
    out
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .map(str::to_string)
        })
        .and_then(|l| {
            l.split_whitespace()
                .nth(1)
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let dir = std::env::temp_dir().join(format!("specula-bench-{}", std::process::id()));
    let mut config = server::Config::for_tests(dir.clone());
    config.queue_capacity = 4;
    let (addr, trivial, state) = runtime.block_on(async {
        let state = server::build(config).await.expect("server");
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        let app = server::app(state.clone());
        tokio::spawn(async move { axum::serve(listener, app).await });
        let trivial_listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let trivial = trivial_listener.local_addr().expect("addr");
        let router = axum::Router::new().route("/", axum::routing::get(|| async { "ok" }));
        tokio::spawn(async move { axum::serve(trivial_listener, router).await });
        (addr, trivial, state)
    });
    let base = format!("http://{addr}");
    let client: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();

    let (ids, mb, secs) = upload_three(&client, &base);

    // One material to read, fitted for real.
    let mut r = client
        .post(format!("{base}/v1/fits"))
        .send_json(serde_json::json!({"measurement": ids[0], "coeffs": 5}))
        .expect("fit");
    let job: proto::JobCreated = r.body_mut().read_json().expect("job");
    let material = loop {
        let j = runtime
            .block_on(state.store.job(&job.id))
            .expect("job")
            .expect("job");
        if j.state.is_final() {
            break j.material.expect("material");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };

    read_table(&client, &base, &material, trivial);
    println!();
    println!(
        "| upload of 3 × 35 MB MERL (validated, hashed, fsynced) | {mb:.0} MB in {secs:.2} s = {:.0} MB/s |",
        mb / secs
    );

    memory_row(&client, &base, &ids[1]);
    let _ = std::fs::remove_dir_all(&dir);
    std::process::exit(0);
}

/// Upload throughput: three distinct 35 MB files, one after the other; their ids, the
/// megabytes sent and the seconds it took.
fn upload_three(client: &ureq::Agent, base: &str) -> (Vec<String>, f64, f64) {
    let files: Vec<Vec<u8>> = [0.1, 0.2, 0.3].iter().map(|&a| merl_bytes(a)).collect();
    let started = Instant::now();
    let mut ids = Vec::new();
    for f in &files {
        let mut r = client
            .post(format!("{base}/v1/measurements"))
            .header("Content-Type", "application/octet-stream")
            .send(&f[..])
            .expect("upload");
        let info: proto::MeasurementInfo = r.body_mut().read_json().expect("info");
        ids.push(info.id.into_string());
    }
    let secs = started.elapsed().as_secs_f64();
    let mb = files.iter().map(|f| f.len()).sum::<usize>() as f64 / 1e6;

    (ids, mb, secs)
}

/// Reads of a material against the trivial handler, through wrk, at 64 and 256
/// connections.
fn read_table(client: &ureq::Agent, base: &str, material: &str, trivial: std::net::SocketAddr) {
    // What a read sends: the body, and (for the table) its size.
    let body_bytes = client
        .get(format!("{base}/v1/materials/{material}"))
        .call()
        .ok()
        .and_then(|mut r| r.body_mut().read_to_vec().ok())
        .map_or(0, |b| b.len());
    println!("material body: {body_bytes} bytes (the trivial handler's: 2)");
    println!("| what | connections | requests/s | p50 | p99 |");
    println!("|---|---|---|---|---|");
    for c in [64, 256] {
        for (name, url) in [
            (
                "GET /v1/materials/{id}",
                format!("{base}/v1/materials/{material}"),
            ),
            ("trivial axum handler", format!("http://{trivial}/")),
        ] {
            match wrk(&url, c) {
                Some((rps, p50, p99)) => println!("| {name} | {c} | {rps:.0} | {p50} | {p99} |"),
                None => println!("| {name} | {c} | wrk not found or failed | | |"),
            }
        }
    }
}

/// Peak RSS with 8 concurrent uploads and a full queue (fits of `measurement`).
fn memory_row(client: &ureq::Agent, base: &str, measurement: &str) {
    let more: Vec<Vec<u8>> = (0..8).map(|i| merl_bytes(0.05 + 0.01 * i as f64)).collect();
    std::thread::scope(|scope| {
        for f in &more {
            let client = client.clone();
            let base = base.to_string();
            scope.spawn(move || {
                let _ = client
                    .post(format!("{base}/v1/measurements"))
                    .header("Content-Type", "application/octet-stream")
                    .send(&f[..]);
            });
        }
    });
    let mut statuses = Vec::new();
    for _ in 0..8 {
        let r = client.post(format!("{base}/v1/fits")).send_json(
            serde_json::json!({"measurement": measurement, "form": "surface", "coeffs": 10}),
        );
        statuses.push(r.map(|r| r.status().as_u16()).unwrap_or(0));
    }
    println!(
        "| peak RSS after 8 concurrent uploads and a full queue (fit answers {statuses:?}) | {:.0} MB |",
        peak_rss_mb()
    );
}
