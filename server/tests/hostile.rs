//! Hostile input, as regression tests: overflowing uploads, poisoned rows, edits out of
//! range, cross-team writes, loose fields, oversized scenes, slow uploads, idle
//! connection floods and crash leftovers. Each case is refused with a problem+json body
//! that says what and where, and nothing already stored is lost.

use std::io::{Read as _, Write as _};
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use proto::{HighlightRecord, Material, MaterialSummary, MeasurementInfo};
use server::store::TokenAccess;

mod common;
use common::*;

/// A text measurement whose first sample's red value is `value`.
fn text_with_value(value: f64) -> Vec<u8> {
    let text = String::from_utf8(text_measurement(0.3)).expect("utf-8");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let first = lines
        .iter()
        .position(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .expect("a sample line");
    let mut fields: Vec<String> = lines[first]
        .split_whitespace()
        .map(str::to_string)
        .collect();
    fields[4] = format!("{value:e}");
    lines[first] = fields.join(" ");
    lines.join("\n").into_bytes()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn overflowing_values_are_refused_at_upload_and_poisoned_rows_never_break_the_list() {
    let st = state("overflow", |_| {}).await;
    // 1e156 squared overflows the fit's sums: refused, named with its place.
    for value in [1e156, 1e300, 2e8] {
        let (status, headers, body) = send(&st, upload(text_with_value(value))).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{value}");
        assert_eq!(
            headers[header::CONTENT_TYPE],
            proto::problem::PROBLEM_CONTENT_TYPE
        );
        let p = problem(&body);
        assert_eq!(p.code, "measurement.out_of_range");
        assert!(
            p.detail.contains("sample 1") && p.detail.contains("red"),
            "{}",
            p.detail
        );
    }
    // A value at the limit's scale still fits.
    let material = fitted_material(&st).await;

    // A document that does not round-trip (NaN is written as null) is never stored.
    let mut poisoned = material.document.clone();
    if let proto::MaterialDocument::Isf(d) = &mut poisoned {
        d.provenance.errors[0].e2 = f64::NAN;
    }
    let err = st
        .store
        .create_material(server::store::NewMaterial {
            name: "poison".into(),
            description: String::new(),
            tags: Vec::new(),
            measurement: None,
            document: poisoned,
            report: None,
            team: None,
            finishes: None,
            refit_of: None,
            note: String::new(),
        })
        .await
        .expect_err("a NaN document must not be stored");
    assert!(err.to_string().contains("material document"), "{err}");

    // A row that is undecodable anyway (written by an older version, or by hand) is
    // skipped by the list, which keeps answering, and reported by /readyz.
    let db = st.config.data_dir.join("specula.db");
    {
        let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
            .await
            .expect("db");
        sqlx::query("INSERT INTO materials (id, measurement_id, form, latest_version, created_ms, team_id) VALUES ('bad', NULL, 'curves', 1, 1, NULL)")
            .execute(&pool).await.expect("insert");
        sqlx::query("INSERT INTO material_versions (material_id, version, name, description, tags, document, report, created_ms) VALUES ('bad', 1, 'bad', '', '[]', '{\"format\": null}', NULL, 1)")
            .execute(&pool).await.expect("insert");
        pool.close().await;
    }
    let (status, _, body) = send(&st, get("/v1/materials")).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert!(list.iter().any(|m| m.id == material.id));
    assert!(!list.iter().any(|m| m.id == "bad"));
    let (status, _, body) = send(&st, get("/v1/materials?q=a")).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let (_, _, body) = send(&st, get("/readyz")).await;
    let ready: serde_json::Value = serde_json::from_slice(&body).expect("readyz");
    assert_eq!(ready["undecodable_rows"], 1, "{ready}");
    assert!(
        ready["undecodable"][0]
            .as_str()
            .is_some_and(|s| s.contains("material bad"))
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn edits_stay_in_range_and_patches_are_strict() {
    let st = state("patch-range", |_| {}).await;
    let material = fitted_material(&st).await;
    let uri = format!("/v1/materials/{}", material.id);
    let mut doc = serde_json::to_value(&material.document).expect("doc");
    assert!(set_first(&mut doc, "sigma00", serde_json::json!(1e308)));
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &uri,
            serde_json::json!({"document": doc, "base_version": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let p = problem(&body);
    assert_eq!(p.code, "material.invalid");
    assert!(
        p.detail.contains("sigma00") && p.detail.contains("1e308"),
        "{}",
        p.detail
    );

    for (body, needle) in [
        (serde_json::json!({}), "changes nothing"),
        (serde_json::json!({"base_version": 1}), "changes nothing"),
        (
            serde_json::json!({"name": "x", "colour": "red"}),
            "unknown field",
        ),
        (serde_json::json!({"tags": ["ok", ""]}), "tags[1]"),
        (
            serde_json::json!({"name": "n".repeat(900_000)}),
            "name must be",
        ),
        (
            serde_json::json!({"note": "only a note"}),
            "changes nothing",
        ),
        (
            serde_json::json!({"name": "x", "note": "n".repeat(5000)}),
            "note is 5000 bytes",
        ),
        (
            serde_json::json!({"name": "x", "note": "bell \u{7}"}),
            "control character",
        ),
        (
            serde_json::json!({"revert_to": 1, "document": doc}),
            "not both",
        ),
        (serde_json::json!({"revert_to": 7}), "v7"),
        (serde_json::json!({"revert_to": 0}), "v0"),
    ] {
        let (status, _, answer) = send(&st, json_req("PATCH", &uri, body)).await;
        assert_eq!(
            status.as_u16() / 100,
            4,
            "{}",
            String::from_utf8_lossy(&answer)
        );
        let p = problem(&answer);
        assert!(p.detail.contains(needle), "{needle}: {}", p.detail);
    }
    // Fits: the same limits on names and tags, and no unknown fields.
    for body in [
        serde_json::json!({"measurement": material.measurement, "name": "n".repeat(10_000)}),
        serde_json::json!({"measurement": material.measurement, "tags": vec!["t"; 20_000]}),
        serde_json::json!({"measurement": material.measurement, "tags": [""]}),
        serde_json::json!({"measurement": material.measurement, "coefs": 4}),
    ] {
        let (status, _, answer) = send(&st, json_req("POST", "/v1/fits", body)).await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{}",
            String::from_utf8_lossy(&answer)
        );
        problem(&answer);
    }
    // Nothing stored changed: still version 1, same document.
    let (_, _, body) = send(&st, get(&uri)).await;
    let now: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!((now.latest_version, &now.document), (1, &material.document));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_owning_team_writes_and_read_only_tokens_start_no_expensive_work() {
    let st = state("owners", |_| {}).await;
    // Made before teams existed: read-only for every team afterwards.
    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/highlights",
            serde_json::json!({"preset": "circle"}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED);
    let teamless: HighlightRecord = serde_json::from_slice(&body).expect("highlight");
    let TwoTeams {
        b,
        a_write,
        b_write,
        b_read,
        ..
    } = two_teams(&st, "a", "b").await;

    let (_, _, body) = send(
        &st,
        with_token(
            json_req(
                "POST",
                "/v1/highlights",
                serde_json::json!({"preset": "star"}),
            ),
            &a_write,
        ),
    )
    .await;
    let mine: HighlightRecord = serde_json::from_slice(&body).expect("highlight");
    let uri = format!("/v1/highlights/{}", mine.id);
    let (status, _, _) = send(
        &st,
        with_token(
            json_req("PATCH", &uri, serde_json::json!({"shared": true})),
            &a_write,
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    // Team B sees the shared highlight but may not edit, revert, rename or re-share it.
    for patch in [
        serde_json::json!({"name": "mine now"}),
        serde_json::json!({"revert_to": 1}),
        serde_json::json!({"tags": ["b"]}),
        serde_json::json!({"shared": false}),
    ] {
        let (status, _, body) =
            send(&st, with_token(json_req("PATCH", &uri, patch), &b_write)).await;
        assert_eq!(
            status,
            StatusCode::FORBIDDEN,
            "{}",
            String::from_utf8_lossy(&body)
        );
        assert!(problem(&body).detail.contains("another team"));
    }
    let teamless_uri = format!("/v1/highlights/{}", teamless.id);
    let (status, _, body) = send(
        &st,
        with_token(
            json_req("PATCH", &teamless_uri, serde_json::json!({"name": "x"})),
            &a_write,
        ),
    )
    .await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    assert!(problem(&body).detail.contains("predates teams"));
    // An admin token may change it (and only it: team A's highlight stays A's).
    let admin = st
        .store
        .create_token(&b.id, TokenAccess::Admin)
        .await
        .expect("token");
    let (status, _, body) = send(
        &st,
        with_token(
            json_req(
                "PATCH",
                &teamless_uri,
                serde_json::json!({"name": "renamed by an admin", "note": "tidy"}),
            ),
            &admin,
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let renamed: HighlightRecord = serde_json::from_slice(&body).expect("highlight");
    assert_eq!(
        (renamed.name.as_str(), renamed.note.as_str()),
        ("renamed by an admin", "tidy")
    );
    let (status, _, _) = send(
        &st,
        with_token(
            json_req("PATCH", &uri, serde_json::json!({"name": "taken"})),
            &admin,
        ),
    )
    .await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let (_, _, body) = send(&st, with_token(get(&uri), &a_write)).await;
    let after: HighlightRecord = serde_json::from_slice(&body).expect("highlight");
    assert_eq!(
        (after.latest_version, after.name.as_str()),
        (2, mine.name.as_str())
    );

    // A custom scene is expensive: not for read-only tokens, and within the limits.
    let scene = |w: u32, spp: u32| {
        serde_json::json!({
            "width_px": w, "height_px": w,
            "lights": [{"kind": "environment", "samples_per_pixel": spp}],
            "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "highlight", "id": mine.id}}],
        })
    };
    let (status, _, body) = send(
        &st,
        with_token(json_req("POST", "/v1/previews", scene(64, 16)), &b_read),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::FORBIDDEN,
        "{}",
        String::from_utf8_lossy(&body)
    );
    for (body, needle) in [
        (scene(4096, 16), "width_px 4096"),
        (scene(256, 4096), "samples_per_pixel 4096"),
        (scene(2048, 1024), "million"),
    ] {
        let (status, _, answer) = send(
            &st,
            with_token(json_req("POST", "/v1/previews", body), &a_write),
        )
        .await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{}",
            String::from_utf8_lossy(&answer)
        );
        let p = problem(&answer);
        assert_eq!(p.code, "scene.invalid");
        assert!(p.detail.contains(needle), "{needle}: {}", p.detail);
    }
}

fn named_upload(bytes: Vec<u8>, name: &str, token: &str) -> Request<Body> {
    let mut req = upload(bytes);
    *req.uri_mut() = format!("/v1/measurements?name={name}")
        .parse()
        .expect("uri");
    with_token(req, token)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measurements_belong_to_the_teams_that_uploaded_them_and_tokens_can_be_revoked() {
    let st = state("measurement-owners", |_| {}).await;
    // Uploaded before teams existed: visible to every team afterwards.
    let (status, _, body) = send(&st, upload(text_measurement(0.5))).await;
    assert_eq!(status, StatusCode::CREATED);
    let teamless: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let TwoTeams {
        a_write,
        b_write,
        b_read,
        ..
    } = two_teams(&st, "a", "b").await;

    let bytes = text_measurement(0.3);
    let (status, _, body) = send(&st, named_upload(bytes.clone(), "secret-a", &a_write)).await;
    assert_eq!(status, StatusCode::CREATED);
    let of_a: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(of_a.name.as_deref(), Some("secret-a"));
    let uri = format!("/v1/measurements/{}", of_a.id);

    // Team B, knowing the hash, can neither read, download, fit nor compare it.
    let fit = serde_json::json!({"measurement": of_a.id, "coeffs": 4});
    for req in [
        get(&uri),
        get(&format!("{uri}/data")),
        get(&format!("{uri}/comparison")),
        json_req("POST", "/v1/fits", fit.clone()),
    ] {
        let what = format!("{} {}", req.method(), req.uri());
        let (status, _, body) = send(&st, with_token(req, &b_write)).await;
        assert_eq!(
            status,
            StatusCode::NOT_FOUND,
            "{what}: {}",
            String::from_utf8_lossy(&body)
        );
        assert!(!String::from_utf8_lossy(&body).contains("secret-a"));
    }
    // Its re-upload of the same bytes is its own record and reveals nothing of A's.
    let (status, _, body) = send(&st, named_upload(bytes.clone(), "b-name", &b_write)).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    assert!(!String::from_utf8_lossy(&body).contains("secret-a"));
    let of_b: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(
        (of_b.id.as_str(), of_b.name.as_deref()),
        (of_a.id.as_str(), Some("b-name"))
    );
    let (status, _, body) = send(&st, with_token(get(&uri), &b_read)).await;
    assert_eq!(status, StatusCode::OK);
    let seen: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(seen.name.as_deref(), Some("b-name"));
    // A still sees its own record; a second upload by A is idempotent.
    let (status, _, body) = send(&st, named_upload(bytes, "again", &a_write)).await;
    assert_eq!(status, StatusCode::OK);
    let again: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(
        (again.name.as_deref(), again.created_ms),
        (Some("secret-a"), of_a.created_ms)
    );
    // Once B has its own record, it may fit it.
    let (status, _, body) =
        send(&st, with_token(json_req("POST", "/v1/fits", fit), &b_write)).await;
    assert_eq!(
        status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    // The team-less measurement is visible to both.
    for token in [&a_write, &b_read] {
        let (status, _, _) = send(
            &st,
            with_token(get(&format!("/v1/measurements/{}", teamless.id)), token),
        )
        .await;
        assert_eq!(status, StatusCode::OK);
    }

    // Tokens: listed by a hash prefix (never the token), revoked by that id or by value.
    let listed = st.store.tokens().await.expect("tokens");
    assert_eq!(listed.len(), 3);
    assert!(
        listed
            .iter()
            .all(|t| t.id.len() == server::store::TOKEN_ID_HEX)
    );
    assert!(
        listed
            .iter()
            .all(|t| !a_write.contains(&t.id) && !b_read.contains(&t.id))
    );
    let b_read_id = listed
        .iter()
        .find(|t| t.team.name == "b" && t.access == TokenAccess::ReadOnly)
        .expect("b's read-only token")
        .id
        .clone();
    assert_eq!(
        st.store
            .revoke_token(&b_read_id[..8])
            .await
            .expect("revoke"),
        0,
        "a short prefix is ambiguous"
    );
    assert_eq!(st.store.revoke_token(&b_read_id).await.expect("revoke"), 1);
    assert_eq!(st.store.revoke_token(&b_write).await.expect("revoke"), 1);
    for token in [&b_read, &b_write] {
        let (status, _, body) = send(&st, with_token(get("/v1/materials"), token)).await;
        assert_eq!(
            status,
            StatusCode::UNAUTHORIZED,
            "{}",
            String::from_utf8_lossy(&body)
        );
    }
    let (status, _, _) = send(&st, with_token(get("/v1/materials"), &a_write)).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(st.store.tokens().await.expect("tokens").len(), 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn errors_from_layers_are_problem_json_and_a_degenerate_camera_is_refused() {
    let st = state("problems", |_| {}).await;
    let (status, headers, body) = send(
        &st,
        Request::delete("/v1/materials")
            .body(Body::empty())
            .expect("request"),
    )
    .await;
    assert_eq!(status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(
        headers[header::CONTENT_TYPE],
        proto::problem::PROBLEM_CONTENT_TYPE
    );
    assert_eq!(problem(&body).code, "http.405");
    let (status, _, body) = send(&st, get("/v1/materials/%FF%FE")).await;
    assert_eq!(status.as_u16() / 100, 4);
    problem(&body);
    // 414: a 20 KB query.
    let long = format!("/v1/materials?q={}", "x".repeat(20_000));
    let (status, _, body) = send(&st, get(&long)).await;
    assert_eq!(status, StatusCode::URI_TOO_LONG);
    let p = problem(&body);
    assert_eq!(p.code, "http.414");
    assert!(p.detail.contains("20016 bytes"), "{}", p.detail);
    // 413: a JSON body over --max-json-bytes.
    let big = serde_json::json!({"name": "x".repeat(2 * 1024 * 1024)});
    let (status, _, body) = send(&st, json_req("POST", "/v1/fits", big)).await;
    assert_eq!(
        status,
        StatusCode::PAYLOAD_TOO_LARGE,
        "{}",
        String::from_utf8_lossy(&body)
    );
    problem(&body);
    let scene = serde_json::json!({
        "width_px": 32, "height_px": 32,
        "camera": {"position": [0.0, 3.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2"}}}],
    });
    let (status, _, body) = send(&st, json_req("POST", "/v1/previews", scene)).await;
    assert_eq!(
        status,
        StatusCode::BAD_REQUEST,
        "{}",
        String::from_utf8_lossy(&body)
    );
    assert!(
        problem(&body).detail.contains("camera.up"),
        "{}",
        String::from_utf8_lossy(&body)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_upload_is_cut_off_and_leaves_nothing_behind() {
    let st = state("slow", |c| c.min_upload_bytes_per_s = 1024).await;
    // A byte every 3 s, as a slowloris client sends.
    let stream = futures_util::stream::unfold(0u32, |n| async move {
        tokio::time::sleep(Duration::from_secs(3)).await;
        (n < 100).then(|| {
            (
                Ok::<_, std::io::Error>(axum::body::Bytes::from_static(b"0")),
                n + 1,
            )
        })
    });
    let request = Request::post("/v1/measurements")
        .header(header::CONTENT_TYPE, "application/octet-stream")
        .body(Body::from_stream(stream))
        .expect("request");
    let started = Instant::now();
    let (status, _, body) = send(&st, request).await;
    assert_eq!(
        status,
        StatusCode::REQUEST_TIMEOUT,
        "{}",
        String::from_utf8_lossy(&body)
    );
    assert_eq!(problem(&body).code, "request.too_slow");
    assert!(started.elapsed() < Duration::from_secs(20));
    let staging = st.store.staging_dir();
    assert_eq!(std::fs::read_dir(&staging).expect("staging").count(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_upload_leaves_no_staging_file_after_restart_and_files_are_private() {
    let dir = temp_dir("leftovers");
    let config = server::Config::for_tests(dir.clone());
    let st = server::build(config.clone()).await.expect("server");
    let staging = st.store.staging_dir();
    // What `kill -9` mid-upload leaves: a partial staging file nobody will finish.
    std::fs::write(staging.join("upload-killed"), vec![7u8; 1 << 20]).expect("leftover");
    drop(st);
    let st = server::build(config).await.expect("server");
    assert_eq!(std::fs::read_dir(&staging).expect("staging").count(), 0);
    let (status, _, body) = send(&st, upload(text_measurement(0.2))).await;
    assert!(status.is_success(), "{}", String::from_utf8_lossy(&body));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode =
            |p: &std::path::Path| std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode(&dir), 0o700);
        assert_eq!(mode(&dir.join("specula.db")), 0o600);
        let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
        // Blobs live under blobs/<first two hex digits>/<id> in the data directory.
        let blob = dir.join("blobs").join(&info.id[..2]).join(info.id.as_str());
        assert_eq!(mode(&blob), 0o600);
    }
}

/// 300 idle connections against a cap of 200 (a process with a low open-file limit):
/// the service keeps answering `/healthz` on a fresh connection.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_cannot_starve_the_service() {
    let mut config = server::Config::for_tests(temp_dir("idle-flood"));
    config.max_connections = 200;
    let st = server::build(config).await.expect("server");
    let addr = serve_on_loopback(st).await;
    let answered = tokio::task::spawn_blocking(move || {
        let idle: Vec<std::net::TcpStream> = (0..300)
            .filter_map(|_| std::net::TcpStream::connect(addr).ok())
            .collect();
        std::thread::sleep(Duration::from_millis(300));
        let mut times = Vec::new();
        for _ in 0..5 {
            let started = Instant::now();
            let mut s = std::net::TcpStream::connect(addr).expect("connect");
            s.set_read_timeout(Some(Duration::from_secs(5)))
                .expect("timeout");
            s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
                .expect("write");
            let mut answer = String::new();
            let _ = s.read_to_string(&mut answer);
            assert!(answer.starts_with("HTTP/1.1 200"), "{answer:?}");
            times.push(started.elapsed());
        }
        drop(idle);
        times
    })
    .await
    .expect("client");
    let worst = answered.iter().max().expect("times");
    eprintln!("/healthz under 300 idle connections: worst {worst:?} of {answered:?}");
    assert!(*worst < Duration::from_millis(100), "{answered:?}");
}

/// Serves `st` on a loopback port, with the connection limits of its config.
async fn serve_on_loopback(st: server::AppState) -> std::net::SocketAddr {
    let limits = server::serve::ConnectionLimits::of(&st.config);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    tokio::spawn(server::serve::serve(
        listener,
        server::app(st),
        limits,
        std::future::pending(),
    ));
    addr
}

/// Sends `request` on a new connection and reads the answer to the end.
fn exchange(addr: std::net::SocketAddr, request: &[u8]) -> String {
    let mut s = std::net::TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    s.write_all(request).expect("write");
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    String::from_utf8_lossy(&answer).into_owned()
}

/// Reads one response with a `content-length` from a keep-alive connection.
fn read_one_response(s: &mut std::net::TcpStream) -> String {
    let mut answer = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        let text = String::from_utf8_lossy(&answer).into_owned();
        if let Some((head, body)) = text.split_once("\r\n\r\n") {
            let length = head
                .lines()
                .find_map(|l| {
                    l.to_ascii_lowercase()
                        .strip_prefix("content-length:")
                        .map(|v| v.trim().to_string())
                })
                .and_then(|v| v.parse::<usize>().ok())
                .expect("a content-length");
            if body.len() >= length {
                return text;
            }
        }
        let n = s.read(&mut chunk).expect("read");
        assert!(n > 0, "the connection closed mid-response: {text}");
        answer.extend_from_slice(&chunk[..n]);
    }
}

/// The status and problem body of a raw HTTP answer that should be a problem.
fn raw_problem(answer: &str) -> (u16, proto::Problem) {
    let (head, body) = answer.split_once("\r\n\r\n").expect("a head");
    assert!(
        head.to_ascii_lowercase()
            .contains("content-type: application/problem+json"),
        "{head}"
    );
    let status = head[9..12].parse().expect("status");
    (status, serde_json::from_str(body).expect("problem json"))
}

/// Heads that hyper would answer with a bare status line get problem+json on the
/// socket: a 70 KB URI (414), 70 KB of header fields (431), a target that is not ASCII
/// (400); also after requests with a body and a chunked body on the same keep-alive
/// connection.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn heads_hyper_refuses_are_problem_json_on_the_socket() {
    let st = state("long-heads", |_| {}).await;
    let addr = serve_on_loopback(st).await;
    tokio::task::spawn_blocking(move || {
        let long_uri = format!(
            "GET /v1/materials?q={} HTTP/1.1\r\nHost: x\r\n\r\n",
            "x".repeat(70_000)
        );
        let (status, p) = raw_problem(&exchange(addr, long_uri.as_bytes()));
        assert_eq!((status, p.code.as_str()), (414, "http.414"), "{}", p.detail);
        assert!(p.detail.contains("request line"), "{}", p.detail);
        let long_header = format!(
            "GET /healthz HTTP/1.1\r\nHost: x\r\nx-big: {}\r\n\r\n",
            "y".repeat(70_000)
        );
        let (status, p) = raw_problem(&exchange(addr, long_header.as_bytes()));
        assert_eq!((status, p.code.as_str()), (431, "http.431"), "{}", p.detail);
        let (status, p) = raw_problem(&exchange(
            addr,
            b"GET /v1/materials/\xff\xfe HTTP/1.1\r\nHost: x\r\n\r\n",
        ));
        assert_eq!(status, 400, "{}", p.detail);
        assert!(
            p.detail.contains("does not parse") || p.detail.contains("not a valid URI"),
            "{}",
            p.detail
        );
        // Raw UTF-8 in the target (`é`, which `http` would parse): 400, not a 404.
        let (status, p) = raw_problem(&exchange(
            addr,
            "GET /v1/materials/caf\u{e9} HTTP/1.1\r\nHost: x\r\n\r\n".as_bytes(),
        ));
        assert_eq!((status, p.code.as_str()), (400, "http.400"), "{}", p.detail);
        assert!(p.detail.contains("percent-encode"), "{}", p.detail);
        // Keep-alive: a request with a body and a chunked one are served, then a long
        // URI on the same connection is refused with a problem.
        let body = r#"{"name": 5}"#;
        let first = format!(
            "POST /v1/fits HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        );
        let mut s = std::net::TcpStream::connect(addr).expect("connect");
        s.set_read_timeout(Some(Duration::from_secs(60)))
            .expect("timeout");
        s.write_all(first.as_bytes()).expect("write");
        let first_answer = read_one_response(&mut s);
        assert!(first_answer.starts_with("HTTP/1.1 4"), "{first_answer}");
        assert!(!first_answer.contains("connection: close"), "{first_answer}");
        let chunked = format!(
            "POST /v1/fits HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n{:x}\r\n{body}\r\n0\r\n\r\n",
            body.len()
        );
        s.write_all(chunked.as_bytes()).expect("write");
        let second_answer = read_one_response(&mut s);
        assert!(second_answer.starts_with("HTTP/1.1 4"), "{second_answer}");
        s.write_all(long_uri.as_bytes()).expect("write");
        let mut second = Vec::new();
        let _ = s.read_to_end(&mut second);
        let (status, _) = raw_problem(&String::from_utf8_lossy(&second));
        assert_eq!(status, 414);
    })
    .await
    .expect("client");
}

/// A client that leaves during a long render frees the render slot: the render is
/// called off, and the next preview (one render worker) does not wait for it. The long
/// render (1024² at 1000 samples on the CPU reference, about a billion samples) would
/// hold the slot for minutes, past the 120 s request timeout set here.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_render_whose_client_left_is_cancelled() {
    let st = state("cancel-render", |c| {
        c.renderer = server::config::RendererChoice::Cpu;
        c.render_workers = 1;
        c.request_timeout_s = 120;
    })
    .await;
    let addr = serve_on_loopback(st).await;
    let post = |side: u32, spp: u32| {
        let scene = serde_json::json!({
            "width_px": side, "height_px": side,
            "lights": [{"kind": "environment", "samples_per_pixel": spp}],
            "objects": [{"geometry": {"kind": "sphere"},
                "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2"}}}],
        })
        .to_string();
        format!(
            "POST /v1/previews HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{scene}",
            scene.len()
        )
    };
    let waited = tokio::task::spawn_blocking(move || {
        let mut long = std::net::TcpStream::connect(addr).expect("connect");
        long.write_all(post(1024, 1000).as_bytes()).expect("write");
        std::thread::sleep(Duration::from_millis(1500));
        drop(long);
        let started = Instant::now();
        let answer = exchange(addr, post(32, 4).as_bytes());
        assert!(answer.starts_with("HTTP/1.1 200"), "{:.400}", answer);
        started.elapsed()
    })
    .await
    .expect("client");
    eprintln!("the next preview waited {waited:?} after the first client left");
    assert!(waited < Duration::from_secs(30), "{waited:?}");
}
