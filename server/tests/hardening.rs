//! The second hostile probe's findings (issue #36), as regression tests through
//! `app().oneshot()`: work budgets checked before work starts (edit lists, preset
//! previews, comparisons, layer imports), edits that stop when their request is gone,
//! concurrent writers on SQLite, names that cannot spoof, `If-Match`, preview ETags,
//! private cache files, a deleted team's tokens, and strict ASTM rows. Each failed on
//! the code before the fix.

use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use proto::{HighlightRecord, Material, MeasurementInfo};

mod common;
use common::*;

/// Standard base64 (the tests build PNG edits by hand).
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, b)| n | u32::from(*b) << (16 - 8 * i));
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A highlight whose three keys have 1024² layers (the largest), created over HTTP.
async fn big_highlight(st: &server::AppState) -> HighlightRecord {
    use brdf::highlight::{Key, Layers, Parametrization};
    let mut h = brdf::highlight_asset::preset("circle", 40).expect("preset");
    for k in Key::ALL {
        h.key_mut(k).layers =
            Layers::uniform(1024, Parametrization::Polar, [1.0; 3], 1.0).expect("layers");
    }
    let asset = brdf::highlight_asset::to_asset(&h, Some("big".into())).expect("asset");
    create_highlight(st, serde_json::json!({"asset": asset})).await
}

async fn highlight_version(st: &server::AppState, id: &str) -> u32 {
    let (_, _, body) = send(st, get(&format!("/v1/highlights/{id}"))).await;
    serde_json::from_slice::<HighlightRecord>(&body)
        .expect("highlight")
        .latest_version
}

/// This process's CPU time (user + system), from `/proc/self/stat`.
#[cfg(target_os = "linux")]
fn cpu_time() -> Duration {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("stat");
    // Fields after the command name's closing parenthesis; utime and stime are the
    // 14th and 15th fields of the whole line, in clock ticks (100 a second on Linux).
    let rest = &stat[stat.rfind(')').expect("comm") + 2..];
    let fields: Vec<u64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .map(|f| f.parse().expect("ticks"))
        .collect();
    Duration::from_millis((fields[0] + fields[1]) * 10)
}

/// The peak resident memory of this process, MiB (`VmHWM`).
#[cfg(target_os = "linux")]
fn peak_rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("status");
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("VmHWM");
    kib / 1024.0
}

/// H1: 256 σ = 64 blurs of 1024² layers (about 2,000 CPU-seconds) are refused at once,
/// the costliest edit named; nothing is stored. A list within the budget still runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_edit_list_past_the_work_budget_is_refused_before_it_runs() {
    let st = state("edit-budget", |_| {}).await;
    let h = big_highlight(&st).await;
    let uri = format!("/v1/highlights/{}", h.id);
    let blur = serde_json::json!({"op": "filter", "filter": "gaussian", "size": 64});
    let started = Instant::now();
    let p = expect_problem(
        &st,
        json_req("PATCH", &uri, serde_json::json!({"edits": vec![blur; 256]})),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p.code, "highlight.invalid");
    assert!(
        p.detail.contains("--max-edit-megaops") && p.detail.contains("edits["),
        "{}",
        p.detail
    );
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(highlight_version(&st, &h.id).await, 1);
    // One small blur of one key fits.
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &uri,
            serde_json::json!({"edits": [{"op": "filter", "filter": "box", "size": 1, "key": "n"}]}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
}

/// H1: an edit list the budget allows, whose request times out (1 s here), stops
/// between edits instead of burning a core for half a minute after the 408.
#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn edits_stop_once_their_request_has_timed_out() {
    let st = state("edit-stop", |c| {
        c.request_timeout_s = 1;
        c.max_edit_megaops = 1_000_000;
    })
    .await;
    let h = big_highlight(&st).await;
    let uri = format!("/v1/highlights/{}", h.id);
    // Each blurs one key's 1024² layer (~0.2 G texel operations); 40 take tens of seconds.
    let blur = serde_json::json!({"op": "filter", "filter": "gaussian", "size": 16, "key": "n"});
    let (status, _, body) = send(
        &st,
        json_req("PATCH", &uri, serde_json::json!({"edits": vec![blur; 40]})),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::REQUEST_TIMEOUT,
        "{}",
        String::from_utf8_lossy(&body)
    );
    // The edit in flight at the timeout may finish; then nothing runs.
    tokio::time::sleep(Duration::from_millis(2500)).await;
    let before = cpu_time();
    tokio::time::sleep(Duration::from_secs(2)).await;
    let burnt = cpu_time() - before;
    assert!(
        burnt < Duration::from_millis(600),
        "{burnt:?} of CPU in 2 s after the request timed out"
    );
    assert_eq!(highlight_version(&st, &h.id).await, 1);
}

/// H2: preset previews and comparisons are held to `--max-preview-megasamples` as posted
/// scenes are; small ones render, with an ETag, and `If-None-Match: *` gets a 304 only
/// once the image is cached (L6).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn preset_previews_obey_the_work_budget_and_send_etags() {
    let st = state("preset-budget", |c| {
        c.renderer = server::config::RendererChoice::Cpu;
    })
    .await;
    let material = fitted_material(&st).await;
    let id = material.id;
    for (query, needle) in [
        ("preview.png?size=2048&spp=1024&light=env", "million"),
        ("preview.png?size=2048&spp=300", "million"),
        ("compare.png?size=1024&spp=600", "2 renders"),
    ] {
        let (status, _, body) = send(&st, get(&format!("/v1/materials/{id}/{query}"))).await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{query}: {}",
            String::from_utf8_lossy(&body)
        );
        let p = problem(&body);
        assert_eq!(p.code, "scene.invalid", "{query}");
        assert!(p.detail.contains(needle), "{query}: {}", p.detail);
    }
    let small = format!("/v1/materials/{id}/preview.png?size=32&spp=4");
    let star = || {
        Request::get(&small)
            .header(header::IF_NONE_MATCH, "*")
            .body(Body::empty())
            .expect("request")
    };
    let (status, headers, body) = send(&st, star()).await;
    assert_eq!(status, StatusCode::OK, "a new image is sent, * or not");
    assert!(body.starts_with(b"\x89PNG"));
    let etag = headers[header::ETAG].to_str().expect("etag").to_string();
    let (status, _, _) = send(&st, star()).await;
    assert_eq!(status, StatusCode::NOT_MODIFIED, "cached now");
    let (status, headers, _) = send(
        &st,
        Request::get(&small)
            .header(header::IF_NONE_MATCH, &etag)
            .body(Body::empty())
            .expect("request"),
    )
    .await;
    assert_eq!(status, StatusCode::NOT_MODIFIED);
    assert_eq!(headers[header::ETAG], etag.as_str());

    // L4: the render cache is private.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let previews = st.config.data_dir.join("previews");
        let mode =
            |p: &std::path::Path| std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode(&previews), 0o700);
        let files: Vec<_> = std::fs::read_dir(&previews)
            .expect("previews")
            .filter_map(Result::ok)
            .collect();
        assert!(!files.is_empty());
        for f in files {
            assert_eq!(mode(&f.path()), 0o600, "{}", f.path().display());
        }
    }
}

/// M1: four clients patching one material 15 times each at once, on SQLite: every
/// patch lands (200); none gets a 500 "database is locked".
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_patches_on_sqlite_all_land() {
    let st = state("concurrent-patches", |_| {}).await;
    let material = fitted_material(&st).await;
    let id = material.id.to_string();
    let clients: Vec<_> = (0..4)
        .map(|c| {
            let (st, uri) = (st.clone(), format!("/v1/materials/{id}"));
            tokio::spawn(async move {
                let mut statuses = Vec::new();
                for i in 0..15 {
                    let description = format!("client {c}, edit {i}");
                    let (status, _, body) = send(
                        &st,
                        json_req(
                            "PATCH",
                            &uri,
                            serde_json::json!({"description": description}),
                        ),
                    )
                    .await;
                    statuses.push((status, String::from_utf8_lossy(&body).into_owned()));
                }
                statuses
            })
        })
        .collect();
    let mut all = Vec::new();
    for c in clients {
        all.extend(c.await.expect("client"));
    }
    let failed: Vec<_> = all.iter().filter(|(s, _)| *s != StatusCode::OK).collect();
    assert!(
        failed.is_empty(),
        "{} of 60 failed: {:?}",
        failed.len(),
        failed.first()
    );
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{id}"))).await;
    let m: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(m.latest_version, 61);
}

/// A PNG of `side`² one-bit grey pixels: a few hundred KB that decode to side² bytes.
fn huge_png(side: u32) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, side, side);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::One);
    let mut writer = encoder.write_header().expect("header");
    let row = (side as usize).div_ceil(8);
    writer
        .write_image_data(&vec![0u8; row * side as usize])
        .expect("data");
    writer.finish().expect("finish");
    out
}

/// M2: a 16384² PNG (a small file) sent as a layer import is refused from its header,
/// before a pixel is decoded: the process's peak memory does not grow by the 256 MiB
/// its pixels would take.
#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_huge_png_is_refused_from_its_header_before_decoding() {
    let st = state("png-header", |_| {}).await;
    let h: HighlightRecord = create_highlight(&st, serde_json::json!({"preset": "circle"})).await;
    let png = base64(&huge_png(16384));
    assert!(png.len() < 1 << 20, "{} bytes of base64", png.len());
    let before = peak_rss_mib();
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/highlights/{}", h.id),
            serde_json::json!({"edits": [{"op": "import_layer", "png": png}]}),
        ),
    )
    .await;
    let grown = peak_rss_mib() - before;
    assert_eq!(
        status,
        StatusCode::BAD_REQUEST,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let p = problem(&body);
    assert!(p.detail.contains("16384×16384"), "{}", p.detail);
    assert!(grown < 100.0, "peak memory grew {grown:.0} MiB");
}

/// L2: a brush radius past ±1e30 and a colour that overflows f32 are refused as the
/// edit they are (400 `highlight.invalid`), not stored or answered 422.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn brush_numbers_out_of_range_are_refused_as_edits() {
    let st = state("brush-range", |_| {}).await;
    let h: HighlightRecord = create_highlight(&st, serde_json::json!({"preset": "circle"})).await;
    let uri = format!("/v1/highlights/{}", h.id);
    for (radius, rgb, needle) in [
        (1e31, [1.0, 0.0, 0.0], "radius"),
        (1e300, [1.0, 0.0, 0.0], "radius"),
        (0.2, [1e300, 0.0, 0.0], "rgb"),
    ] {
        let edit = serde_json::json!({"op": "brush", "points": [[0.0, 0.0]], "radius": radius, "rgb": rgb});
        let (status, _, body) = send(
            &st,
            json_req("PATCH", &uri, serde_json::json!({"edits": [edit]})),
        )
        .await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{radius} {rgb:?}: {}",
            String::from_utf8_lossy(&body)
        );
        let p = problem(&body);
        assert_eq!(p.code, "highlight.invalid");
        assert!(p.detail.contains(needle), "{}", p.detail);
    }
    assert_eq!(highlight_version(&st, &h.id).await, 1);
}

/// L3: an inline ISF document in a posted scene passes the checks PATCH makes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_inline_document_passes_the_checks_a_stored_one_does() {
    let st = state("inline-doc", |_| {}).await;
    let material = fitted_material(&st).await;
    let mut isf = serde_json::to_value(material.document.isf().expect("an ISF")).expect("json");
    assert!(
        set_first(&mut isf, "sigma00", serde_json::json!(1e35)),
        "no sigma00 in the document"
    );
    let scene = serde_json::json!({
        "width_px": 16, "height_px": 16,
        "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "isf", "material": isf}}],
    });
    let p = expect_problem(
        &st,
        json_req("POST", "/v1/previews", scene),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p.code, "scene.invalid");
    assert!(
        p.detail.contains("sigma00") && p.detail.contains("1e35"),
        "{}",
        p.detail
    );
}

/// L1 and L8: names and tags hold visible text of at most 200 bytes, on uploads, fits,
/// patches and highlights alike.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn names_cannot_be_long_or_spoof_listings() {
    let st = state("spoof-names", |_| {}).await;
    let named = |name: &str| {
        Request::post(format!("/v1/measurements?name={name}"))
            .header(header::CONTENT_TYPE, "application/octet-stream")
            .body(Body::from(text_measurement(0.3)))
            .expect("request")
    };
    for name in [
        "n".repeat(7000),
        "bell%07".into(),
        "a%E2%80%AEtxt".into(),
        "zw%E2%80%8B".into(),
    ] {
        let (status, _, body) = send(&st, named(&name)).await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{}: {}",
            &name[..name.len().min(20)],
            String::from_utf8_lossy(&body)
        );
        assert!(
            problem(&body).detail.starts_with("bad request: name"),
            "{}",
            problem(&body).detail
        );
    }
    let (status, _, body) = send(&st, named("paint%20%E2%80%94%20gloss")).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id, "name": "x\u{0}y"}),
        ),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::BAD_REQUEST,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let job = fit_job(
        &st,
        serde_json::json!({"measurement": info.id, "coeffs": 4}),
    )
    .await;
    let id = job.material.expect("material");
    let uri = format!("/v1/materials/{id}");
    for patch in [
        serde_json::json!({"name": "two\nlines"}),
        serde_json::json!({"name": "gpj.\u{202E}exe"}),
        serde_json::json!({"tags": ["fine", "\u{200B}"]}),
        serde_json::json!({"tags": ["\u{2066}x"]}),
    ] {
        let (status, _, body) = send(&st, json_req("PATCH", &uri, patch.clone())).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{patch}");
        assert!(
            problem(&body).detail.contains("U+"),
            "{}",
            problem(&body).detail
        );
    }
    let (status, _, _) = send(
        &st,
        json_req(
            "POST",
            "/v1/highlights",
            serde_json::json!({"preset": "circle", "name": "\u{7}"}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
}

/// L5: `If-Match` is honoured on both PATCH routes: a stale tag gets 412 and changes
/// nothing; the tag a GET gave applies the patch.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn if_match_guards_patches() {
    let st = state("if-match", |_| {}).await;
    let material = fitted_material(&st).await;
    let material_uri = format!("/v1/materials/{}", material.id);
    let h: HighlightRecord = create_highlight(&st, serde_json::json!({"preset": "circle"})).await;
    let highlight_uri = format!("/v1/highlights/{}", h.id);
    for uri in [&material_uri, &highlight_uri] {
        let patch = |tag: &str, name: &str| {
            let mut r = json_req("PATCH", uri, serde_json::json!({"name": name}));
            r.headers_mut()
                .insert(header::IF_MATCH, tag.parse().expect("tag"));
            r
        };
        let (_, headers, _) = send(&st, get(uri)).await;
        let etag = headers[header::ETAG].to_str().expect("etag").to_string();
        let (status, _, body) =
            send(&st, patch("\"0123456789abcdef0123456789abcdef\"", "stale")).await;
        assert_eq!(
            status,
            StatusCode::PRECONDITION_FAILED,
            "{uri}: {}",
            String::from_utf8_lossy(&body)
        );
        assert!(problem(&body).code.ends_with(".precondition_failed"));
        let (status, _, body) = send(&st, patch(&etag, "current")).await;
        assert_eq!(
            status,
            StatusCode::OK,
            "{uri}: {}",
            String::from_utf8_lossy(&body)
        );
        // The tag is now stale: the item moved on.
        let (status, _, _) = send(&st, patch(&etag, "again")).await;
        assert_eq!(status, StatusCode::PRECONDITION_FAILED, "{uri}");
        let (_, _, body) = send(&st, get(uri)).await;
        let now: serde_json::Value = serde_json::from_slice(&body).expect("json");
        assert_eq!(now["name"], "current", "{uri}");
    }
}

/// L10: a deleted team's tokens get 401 at once and its items are gone; the other
/// team's tokens and items are untouched.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deleted_teams_tokens_are_refused() {
    let st = state("delete-team", |_| {}).await;
    let TwoTeams {
        a,
        a_write,
        b_write,
        ..
    } = two_teams(&st, "leaving", "staying").await;
    let mut ids = Vec::new();
    for token in [&a_write, &b_write] {
        let (status, _, body) = send(
            &st,
            with_token(
                json_req(
                    "POST",
                    "/v1/highlights",
                    serde_json::json!({"preset": "circle"}),
                ),
                token,
            ),
        )
        .await;
        assert_eq!(status, StatusCode::CREATED);
        ids.push(
            serde_json::from_slice::<HighlightRecord>(&body)
                .expect("h")
                .id,
        );
    }
    let mut up = upload(text_measurement(0.3));
    up = with_token(up, &a_write);
    let (status, _, _) = send(&st, up).await;
    assert_eq!(status, StatusCode::CREATED);
    let deleted = st
        .store
        .delete_team(&a.id)
        .await
        .expect("delete")
        .expect("a team");
    assert_eq!(
        (deleted.tokens, deleted.highlights, deleted.measurements),
        (1, 1, 1)
    );
    for req in [get("/v1/materials"), upload(text_measurement(0.2))] {
        let (status, _, body) = send(&st, with_token(req, &a_write)).await;
        assert_eq!(
            status,
            StatusCode::UNAUTHORIZED,
            "{}",
            String::from_utf8_lossy(&body)
        );
    }
    let (status, _, _) = send(
        &st,
        with_token(get(&format!("/v1/highlights/{}", ids[1])), &b_write),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert!(st.store.delete_team(&a.id).await.expect("again").is_none());
}

/// L11: an ASTM row has the columns its VARS header names, no more.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn astm_rows_with_extra_columns_are_refused() {
    let st = state("astm-columns", |_| {}).await;
    let head = "SOURCE probe\nNUM_POINTS 1\nVARS theta_i,phi_i,theta_s,phi_s,R,G,B\n";
    let row = "0.5,0,0.5,3.14159,0.2,0.2,0.2";
    let wide = format!("{head}{row}{}\n", ",0".repeat(100_000));
    let p = expect_problem(&st, upload(wide.into_bytes()), StatusCode::BAD_REQUEST).await;
    assert!(
        p.detail.contains("line 4") && p.detail.contains("more than 7 columns"),
        "{}",
        p.detail
    );
    let (status, _, body) = send(&st, upload(format!("{head}{row}\n").into_bytes())).await;
    assert!(status.is_success(), "{}", String::from_utf8_lossy(&body));
}

/// M3: a fit whose measurement needs more memory than `--fit-memory-mib` is refused
/// when posted (413, with the figures), not run to exhaust the machine; within the
/// budget the same fit runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fit_past_the_memory_budget_is_refused_when_posted() {
    let st = state("fit-memory", |c| c.fit_memory_mib = 96).await;
    let (_, _, body) = send(&st, upload(text_measurement(0.3))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let p = expect_problem(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id}),
        ),
        StatusCode::PAYLOAD_TOO_LARGE,
    )
    .await;
    assert_eq!(p.code, "fit.too_large");
    assert!(
        p.detail.contains("--fit-memory-mib")
            && p.detail
                .contains(&format!("{} samples", info.summary.samples)),
        "{}",
        p.detail
    );
    let roomy = state("fit-memory-roomy", |c| c.fit_memory_mib = 200).await;
    let (_, _, body) = send(&roomy, upload(text_measurement(0.3))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let job = fit_job(
        &roomy,
        serde_json::json!({"measurement": info.id, "coeffs": 4}),
    )
    .await;
    assert!(job.material.is_some(), "{job:?}");
}
