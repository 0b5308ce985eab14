//! The real `specula-server` binary as an attacker meets it: started as a user starts
//! it, flooded with idle connections under a low open-file limit, and killed with
//! SIGKILL in the middle of an upload. Each test reads the server's peak RSS
//! (`VmHWM`) from `/proc` and prints it, for `docs/security.md`.
#![cfg(target_os = "linux")]

use std::io::{Read as _, Write as _};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

/// A running `specula-server`, killed (SIGKILL) when dropped.
struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    /// Starts the binary on a free loopback port with `data_dir`, under an open-file
    /// limit of `fd_limit` when given, and waits until `/healthz` answers.
    fn start(data_dir: &Path, fd_limit: Option<u32>, extra: &[&str]) -> Server {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
        let binary = env!("CARGO_BIN_EXE_specula-server");
        let mut args = vec![
            "--bind".to_string(),
            addr.to_string(),
            "--data-dir".to_string(),
            data_dir.display().to_string(),
            "--demo".to_string(),
            "false".to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        // `ulimit -n` in a shell that then becomes the server: the limit a user sets.
        let script = match fd_limit {
            Some(n) => format!("ulimit -n {n} && exec \"$0\" \"$@\""),
            None => "exec \"$0\" \"$@\"".to_string(),
        };
        let child = Command::new("sh")
            .arg("-c")
            .arg(script)
            .arg(binary)
            .args(&args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start specula-server");
        let server = Server { child, addr };
        let started = Instant::now();
        while started.elapsed() < Duration::from_secs(30) {
            if server
                .get("/healthz")
                .is_some_and(|a| a.starts_with("HTTP/1.1 200"))
            {
                return server;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("specula-server did not answer /healthz within 30 s");
    }

    /// One request on a fresh connection; the whole answer, or `None` if none came.
    fn get(&self, path: &str) -> Option<String> {
        self.get_as(path, None)
    }

    /// `get` with `Authorization: Bearer token`.
    fn get_as(&self, path: &str, token: Option<&str>) -> Option<String> {
        let mut s = TcpStream::connect_timeout(&self.addr, Duration::from_secs(2)).ok()?;
        s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
        let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
        write!(
            s,
            "GET {path} HTTP/1.1\r\nHost: x\r\n{auth}Connection: close\r\n\r\n"
        )
        .ok()?;
        let mut answer = String::new();
        s.read_to_string(&mut answer).ok()?;
        Some(answer)
    }

    /// The server's peak resident set so far, in MiB (`VmHWM`).
    fn peak_rss_mib(&self) -> f64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()))
            .expect("/proc status");
        let kib: f64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("VmHWM");
        kib / 1024.0
    }

    /// One request with a body on a fresh connection: the status and the body.
    fn send(&self, method: &str, path: &str, content_type: &str, body: &[u8]) -> (u16, String) {
        let mut s =
            TcpStream::connect_timeout(&self.addr, Duration::from_secs(2)).expect("connect");
        s.set_read_timeout(Some(Duration::from_secs(60)))
            .expect("timeout");
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\r\n",
            body.len()
        )
        .expect("headers");
        s.write_all(body).expect("body");
        let mut answer = Vec::new();
        let _ = s.read_to_end(&mut answer);
        let answer = String::from_utf8_lossy(&answer).into_owned();
        let status = answer.get(9..12).and_then(|c| c.parse().ok()).unwrap_or(0);
        let body = answer
            .split_once("\r\n\r\n")
            .map_or("", |(_, b)| b)
            .to_string();
        (status, body)
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

#[test]
fn healthz_answers_fast_under_300_idle_connections_and_a_256_fd_limit() {
    let dir = common::temp_dir("process-idle");
    let server = Server::start(&dir, Some(256), &[]);
    let before_mib = server.peak_rss_mib();
    // 300 connections that never send a byte: more than the process may open.
    let idle: Vec<TcpStream> = (0..300)
        .filter_map(|_| TcpStream::connect_timeout(&server.addr, Duration::from_secs(2)).ok())
        .collect();
    std::thread::sleep(Duration::from_millis(500));
    let mut times = Vec::new();
    for _ in 0..20 {
        let started = Instant::now();
        let answer = server.get("/healthz").expect("an answer under the flood");
        times.push(started.elapsed());
        assert!(answer.starts_with("HTTP/1.1 200"), "{answer:?}");
    }
    let peak_mib = server.peak_rss_mib();
    drop(idle);
    times.sort();
    let (median, worst) = (times[times.len() / 2], times[times.len() - 1]);
    eprintln!(
        "idle flood: {} idle connections, fd limit 256; /healthz median {median:?}, worst {worst:?}; peak RSS {before_mib:.1} MiB before, {peak_mib:.1} MiB under the flood",
        300
    );
    assert!(worst < Duration::from_millis(100), "{times:?}");
    // Still healthy once the flood is gone.
    assert!(
        server
            .get("/healthz")
            .is_some_and(|a| a.starts_with("HTTP/1.1 200"))
    );
}

#[test]
fn sigkill_during_an_upload_leaves_a_clean_staging_directory_after_restart() {
    let dir = common::temp_dir("process-kill");
    let mut server = Server::start(&dir, None, &[]);
    let staging = dir.join("staging");
    let count = |p: &Path| std::fs::read_dir(p).map_or(0, |d| d.count());
    // An upload that announces 20 MB and sends 4 MB of it, quickly enough to be kept.
    let mut upload = TcpStream::connect(server.addr).expect("connect");
    write!(
        upload,
        "POST /v1/measurements?name=killed HTTP/1.1\r\nHost: x\r\nContent-Type: application/octet-stream\r\nContent-Length: {}\r\n\r\n",
        20 << 20
    )
    .expect("headers");
    let chunk = vec![b'0'; 64 << 10];
    for _ in 0..64 {
        upload.write_all(&chunk).expect("body");
    }
    let started = Instant::now();
    while count(&staging) == 0 && started.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(count(&staging), 1, "the upload is staged while it streams");
    let peak_mib = server.peak_rss_mib();
    server.kill();
    drop(upload);
    assert_eq!(
        count(&staging),
        1,
        "SIGKILL leaves the partial upload behind"
    );
    eprintln!("kill -9 mid-upload: peak RSS {peak_mib:.1} MiB while streaming");

    let server = Server::start(&dir, None, &[]);
    assert_eq!(count(&staging), 0, "the restart removed the leftover");
    // And the store still works: nothing that was stored is lost.
    let answer = server.get("/v1/materials").expect("list");
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}

/// Counts of each status in `statuses`, e.g. `202×9 429×31`.
fn tally(statuses: &[u16]) -> String {
    let mut counts = std::collections::BTreeMap::new();
    for s in statuses {
        *counts.entry(*s).or_insert(0) += 1;
    }
    counts
        .iter()
        .map(|(s, n)| format!("{s}×{n}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn floods_of_slow_uploads_fits_and_previews_are_bounded_and_the_service_answers() {
    let dir = common::temp_dir("process-floods");
    let server = std::sync::Arc::new(Server::start(
        &dir,
        None,
        &["--queue-capacity", "8", "--render-queue", "4"],
    ));
    let idle_mib = server.peak_rss_mib();

    // 1. 100 slow uploads (a byte a second): each is cut off by the rate floor, and a
    // normal upload is served meanwhile.
    let slow: Vec<_> = (0..100)
        .map(|_| {
            let addr = server.addr;
            std::thread::spawn(move || {
                let mut s = TcpStream::connect(addr).expect("connect");
                s.set_read_timeout(Some(Duration::from_secs(1))).expect("timeout");
                write!(
                    s,
                    "POST /v1/measurements HTTP/1.1\r\nHost: x\r\nContent-Type: application/octet-stream\r\nContent-Length: 1000000\r\n\r\n"
                )
                .expect("headers");
                let mut answer = Vec::new();
                for _ in 0..40 {
                    if s.write_all(b"0").is_err() {
                        break;
                    }
                    let mut buf = [0u8; 4096];
                    match s.read(&mut buf) {
                        Ok(0) => break,
                        Ok(n) => {
                            answer.extend_from_slice(&buf[..n]);
                            break;
                        }
                        Err(_) => {}
                    }
                }
                String::from_utf8_lossy(&answer).get(9..12).and_then(|c| c.parse().ok()).unwrap_or(0u16)
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(500));
    let started = Instant::now();
    let (status, body) = server.send(
        "POST",
        "/v1/measurements?name=normal",
        "application/octet-stream",
        &common::text_measurement(0.3),
    );
    let normal_upload = started.elapsed();
    assert_eq!(status, 201, "{body}");
    let measurement: proto::MeasurementInfo = serde_json::from_str(&body).expect("info");
    let slow: Vec<u16> = slow
        .into_iter()
        .map(|t| t.join().expect("slow client"))
        .collect();
    let slow_mib = server.peak_rss_mib();
    assert!(slow.iter().all(|s| *s == 408), "{}", tally(&slow));
    assert_eq!(
        std::fs::read_dir(dir.join("staging")).map_or(0, |d| d.count()),
        0
    );

    // 2. 40 fit requests at once against a queue of 8: the rest get 429.
    let fit = serde_json::json!({"measurement": measurement.id, "coeffs": 4}).to_string();
    let fits: Vec<u16> = (0..40)
        .map(|_| {
            let (server, fit) = (std::sync::Arc::clone(&server), fit.clone());
            std::thread::spawn(move || {
                server
                    .send("POST", "/v1/fits", "application/json", fit.as_bytes())
                    .0
            })
        })
        .collect::<Vec<_>>()
        .into_iter()
        .map(|t| t.join().expect("fit client"))
        .collect();
    let fit_mib = server.peak_rss_mib();
    let accepted = fits.iter().filter(|s| **s == 202).count();
    assert!(
        fits.iter().all(|s| *s == 202 || *s == 429),
        "{}",
        tally(&fits)
    );
    assert!((1..=9).contains(&accepted), "{}", tally(&fits));

    // 3. 24 different preview scenes at once against 1 render worker and 4 waiting.
    let previews: Vec<(u16, String)> = (0..24)
        .map(|i| {
            let server = std::sync::Arc::clone(&server);
            std::thread::spawn(move || {
                let scene = serde_json::json!({
                    "width_px": 64, "height_px": 64, "background_rgb": [f64::from(i) * 0.01, 0.0, 0.0],
                    "objects": [{"geometry": {"kind": "sphere"},
                                 "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2", "kd": "0.3"}}}],
                });
                server.send("POST", "/v1/previews", "application/json", scene.to_string().as_bytes())
            })
        })
        .collect::<Vec<_>>()
        .into_iter()
        .map(|t| t.join().expect("preview client"))
        .collect();
    let refused: Vec<&String> = previews
        .iter()
        .filter(|(s, _)| *s != 200 && *s != 429)
        .map(|(_, b)| b)
        .collect();
    assert!(refused.is_empty(), "{:?}", refused.first());
    let previews: Vec<u16> = previews.iter().map(|(s, _)| *s).collect();
    let preview_mib = server.peak_rss_mib();
    assert!(
        previews.iter().all(|s| *s == 200 || *s == 429),
        "{}",
        tally(&previews)
    );
    assert!(previews.contains(&200), "{}", tally(&previews));
    assert!(
        server
            .get("/healthz")
            .is_some_and(|a| a.starts_with("HTTP/1.1 200"))
    );
    eprintln!(
        "floods: idle {idle_mib:.1} MiB; 100 slow uploads ({}; a normal upload meanwhile took {normal_upload:?}) peak {slow_mib:.1} MiB; 40 fits ({}) peak {fit_mib:.1} MiB; 24 previews ({}) peak {preview_mib:.1} MiB",
        tally(&slow),
        tally(&fits),
        tally(&previews)
    );
}

/// `specula-server ARGS…` run to its end: whether it succeeded, its stdout, its stderr.
fn run_server(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_specula-server"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run specula-server");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn admin_lists_tokens_without_revealing_them_and_revokes_them() {
    let dir = common::temp_dir("process-admin");
    let data_dir = dir.display().to_string();
    let admin = |args: &[&str]| {
        let (ok, out, err) = run_server(&[&["--data-dir", &data_dir, "admin"], args].concat());
        (ok, out.trim().to_string(), err)
    };
    assert!(admin(&["create-team", "studio"]).0);
    let (ok, writer, _) = admin(&["create-token", "studio"]);
    assert!(ok && writer.starts_with("spk_"), "{writer}");
    let (ok, reader, _) = admin(&["create-token", "studio", "--read-only"]);
    assert!(ok && reader.starts_with("spk_"), "{reader}");
    let (ok, listed, _) = admin(&["list-tokens"]);
    assert!(ok);
    let rows: Vec<&str> = listed.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{listed}");
    assert!(
        !listed.contains(&writer[4..20]) && !listed.contains(&reader[4..20]),
        "{listed}"
    );
    let read_only_id = rows
        .iter()
        .find(|r| r.contains("read-only"))
        .and_then(|r| r.split_whitespace().next())
        .expect("the read-only token's row")
        .to_string();
    assert!(admin(&["revoke-token", &read_only_id]).0);
    let (ok, _, why) = admin(&["revoke-token", &read_only_id]);
    assert!(!ok && why.contains("no live token"), "{why}");
    let (_, listed, _) = admin(&["list-tokens"]);
    assert_eq!(listed.lines().count(), 2, "{listed}");

    let server = Server::start(&dir, None, &[]);
    let status = |token: &str| {
        server
            .get_as("/v1/materials", Some(token))
            .and_then(|a| a.get(9..12).map(str::to_string))
    };
    assert_eq!(status(&reader).as_deref(), Some("401"));
    assert_eq!(status(&writer).as_deref(), Some("200"));
    assert!(admin(&["revoke-token", &writer]).0);
    assert_eq!(status(&writer).as_deref(), Some("401"));

    // Deleting a team refuses its tokens from the next request, with the server running;
    // another team's token goes on working.
    assert!(admin(&["create-team", "other"]).0);
    let (_, other, _) = admin(&["create-token", "other"]);
    let (_, doomed, _) = admin(&["create-token", "studio"]);
    assert_eq!(status(&doomed).as_deref(), Some("200"));
    let (ok, said, why) = admin(&["delete-team", "studio"]);
    assert!(
        ok && said.contains("deleted team studio") && said.contains("1 tokens"),
        "{said}{why}"
    );
    assert_eq!(status(&doomed).as_deref(), Some("401"));
    assert_eq!(status(&other).as_deref(), Some("200"));
    let (ok, _, why) = admin(&["delete-team", "studio"]);
    assert!(!ok && why.contains("no team named"), "{why}");
}

/// The store and renderer flags are global: `specula-server worker --database-url …
/// --blob-url …`, as users type it, parses as the form with the flags first does (it
/// then asks for PostgreSQL, which a SQLite URL is not), and so do admin commands with
/// `--data-dir` after them.
#[test]
fn store_flags_parse_after_the_subcommand_as_before_it() {
    let dir = common::temp_dir("process-global-flags");
    let db = format!("sqlite://{}/worker.db?mode=rwc", dir.display());
    let blobs = format!("file://{}/blobs", dir.display());
    let run = run_server;
    let dir_arg = dir.display().to_string();
    for args in [
        vec![
            "worker",
            "--database-url",
            &db,
            "--blob-url",
            &blobs,
            "--data-dir",
            &dir_arg,
        ],
        vec![
            "--database-url",
            &db,
            "worker",
            "--blob-url",
            &blobs,
            "--data-dir",
            &dir_arg,
        ],
        vec![
            "worker",
            "--role",
            "render",
            "--renderer",
            "cpu",
            "--database-url",
            &db,
            "--data-dir",
            &dir_arg,
        ],
    ] {
        let (ok, _, why) = run(&args);
        assert!(!ok, "{args:?}");
        assert!(
            !why.contains("unexpected argument") && why.contains("PostgreSQL"),
            "{args:?}: {why}"
        );
    }
    let (ok, out, why) = run(&["admin", "create-team", "late-flags", "--data-dir", &dir_arg]);
    assert!(ok && out.contains("created team late-flags"), "{out}{why}");
}
