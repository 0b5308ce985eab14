//! Previews, comparisons and code: served and cached, the render queue limit, the CPU
//! fallback and the progressive sample cap.

use super::*;

async fn demo_library(st: &AppState) -> Vec<MaterialSummary> {
    for _ in 0..1200 {
        let (_, _, body) = send(st, get("/v1/materials")).await;
        let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
        if list.len() == 4 {
            return list;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("the demo library was not seeded in 120 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn previews_comparisons_and_code_are_served_and_cached() {
    let st = state("previews", |c| c.demo = true).await;
    let list = demo_library(&st).await;
    let gold = list
        .iter()
        .find(|m| m.name == "demo-gold-ggx")
        .expect("gold");
    let uri = format!("/v1/materials/{}/preview.png?size=64&light=sun", gold.id);
    let (status, headers, png) = send(&st, get(&uri)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    assert_eq!(headers[header::CONTENT_TYPE], "image/png");
    assert_eq!(headers["x-specula-cache"], "miss");
    assert_eq!(
        headers["x-specula-pipelines"], "1",
        "one material, one sun: one pipeline"
    );
    let renderer = headers["x-specula-renderer"]
        .to_str()
        .expect("renderer")
        .to_string();
    assert!(
        renderer.starts_with("gpu") || renderer.starts_with("cpu"),
        "{renderer}"
    );
    let img = image::load_from_memory(&png).expect("a PNG").to_rgba8();
    assert_eq!(img.dimensions(), (64, 64));
    // The sphere is lit: its centre is brighter than the background corner.
    let centre = img.get_pixel(32, 32).0;
    let corner = img.get_pixel(1, 1).0;
    assert!(centre[0] as u32 + centre[1] as u32 > corner[0] as u32 + corner[1] as u32 + 40);
    // A repeat costs no render, and a client that has it gets 304.
    let (status, headers2, png2) = send(&st, get(&uri)).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers2["x-specula-cache"], "hit");
    assert_eq!(png2, png);
    let etag = headers2[header::ETAG].to_str().expect("etag").to_string();
    let req = Request::get(&uri)
        .header(header::IF_NONE_MATCH, &etag)
        .body(Body::empty())
        .expect("request");
    assert_eq!(send(&st, req).await.0, StatusCode::NOT_MODIFIED);

    // Measured | fit | difference.
    let (status, _, png) = send(
        &st,
        get(&format!(
            "/v1/materials/{}/compare.png?size=48&light=sun",
            gold.id
        )),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    let img = image::load_from_memory(&png).expect("a PNG").to_rgba8();
    assert_eq!(
        img.dimensions(),
        (144, 48 + render::post::colour_bar_rows(48)),
        "three panels and the difference's colour bar"
    );

    // Plots of the fit: heat map, boundary curves, convergence.
    for kind in ["isf.png", "curves.png", "convergence.png"] {
        let (status, headers, png) =
            send(&st, get(&format!("/v1/materials/{}/plots/{kind}", gold.id))).await;
        assert_eq!(
            status,
            StatusCode::OK,
            "{kind}: {}",
            String::from_utf8_lossy(&png)
        );
        assert_eq!(headers[header::CONTENT_TYPE], "image/png");
        assert!(image::load_from_memory(&png).is_ok(), "{kind}");
    }
    let (status, _, body) = send(
        &st,
        get(&format!("/v1/materials/{}/plots/pie.png", gold.id)),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(problem(&body).detail.contains("isf.png"));

    // Code to paste, in every language.
    for lang in ["wgsl", "glsl", "hlsl", "brdf-explorer"] {
        let (status, _, body) = send(
            &st,
            get(&format!("/v1/materials/{}/code?lang={lang}", gold.id)),
        )
        .await;
        assert_eq!(status, StatusCode::OK);
        let text = String::from_utf8(body).expect("utf-8");
        assert!(text.contains("specula_brdf"), "{lang}");
    }
    let (status, _, body) = send(
        &st,
        get(&format!("/v1/materials/{}/code?lang=cobol", gold.id)),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(problem(&body).detail.contains("brdf-explorer"));

    // Bad queries say what is wrong.
    for (q, needle) in [
        ("size=99999", "size"),
        ("scene=teapot", "teapot"),
        ("light=laser", "laser"),
        ("colour=red", "colour"),
        ("spp=0", "spp"),
        ("spp=many", "spp"),
    ] {
        let (status, _, body) = send(
            &st,
            get(&format!("/v1/materials/{}/preview.png?{q}", gold.id)),
        )
        .await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{q}");
        assert!(problem(&body).detail.contains(needle), "{q}");
    }
    let (status, _, _) = send(&st, get("/v1/materials/nope/preview.png")).await;
    assert_eq!(status, StatusCode::NOT_FOUND);

    // Under the sky, a given sample count is rendered as asked; without one the render
    // is progressive and says how far it went and how noisy it is.
    let (status, headers, _) = send(
        &st,
        get(&format!(
            "/v1/materials/{}/preview.png?size=32&spp=24",
            gold.id
        )),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers["x-specula-samples-per-pixel"], "24");
    assert!(headers.get("x-specula-noise-srgb8").is_none());
    let (status, headers, _) = send(
        &st,
        get(&format!("/v1/materials/{}/preview.png?size=32", gold.id)),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    let spp: u32 = headers["x-specula-samples-per-pixel"]
        .to_str()
        .expect("ascii")
        .parse()
        .expect("a count");
    assert!((4..=1024).contains(&spp), "{spp}");
    if spp > 4 {
        let noise: f64 = headers["x-specula-noise-srgb8"]
            .to_str()
            .expect("ascii")
            .parse()
            .expect("a number");
        assert!(noise.is_finite() && noise >= 0.0, "{noise}");
    }

    // A full scene with two materials, one from the library and one analytic.
    let scene = serde_json::json!({
        "width_px": 80, "height_px": 48,
        "lights": [{"kind": "directional", "dir_to_light_world": [0.3, 1.0, 0.5], "irradiance_rgb": [2.0, 2.0, 2.0]}],
        "objects": [
            {"geometry": {"kind": "sphere"}, "material": {"kind": "library", "id": gold.id}, "translate_world": [-0.6, 0.0, 0.0], "scale": 0.5},
            {"geometry": {"kind": "shader_ball"}, "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.3", "kd": "0.4,0.1,0.1"}}, "translate_world": [0.6, 0.0, 0.0], "scale": 0.5}
        ]
    });
    let (status, headers, png) = send(&st, json_req("POST", "/v1/previews", scene.clone())).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    assert_eq!(headers["x-specula-pipelines"], "2");
    assert_eq!(
        image::load_from_memory(&png)
            .expect("png")
            .to_rgba8()
            .dimensions(),
        (80, 48)
    );
    let mut bad = scene.clone();
    bad["width_px"] = serde_json::json!(0);
    let (status, _, body) = send(&st, json_req("POST", "/v1/previews", bad)).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let p = problem(&body);
    assert_eq!(p.code, "scene.invalid");
    assert!(p.detail.contains("width_px"), "{}", p.detail);
    let mut file_env = scene.clone();
    file_env["lights"] = serde_json::json!([{"kind": "environment", "map": {"kind": "file", "path": "/etc/passwd"}}]);
    let (status, _, body) = send(&st, json_req("POST", "/v1/previews", file_env)).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(problem(&body).detail.contains("only read by local renders"));
    let mut missing = scene;
    missing["objects"][0]["material"]["id"] = serde_json::json!("no-such-material");
    assert_eq!(
        send(&st, json_req("POST", "/v1/previews", missing)).await.0,
        StatusCode::NOT_FOUND
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_render_queue_answers_429() {
    let st = state("render-queue", |c| {
        c.render_queue = 0;
        c.render_workers = 1;
    })
    .await;
    // Open the renderer first so that the requests race for the slot, not for it.
    st.renders.renderer().await.expect("renderer");
    let scene = |size: u32| {
        serde_json::json!({
            "width_px": size, "height_px": size,
            "lights": [{"kind": "environment", "samples_per_pixel": 512}],
            "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2"}}}]
        })
    };
    let mut tasks = Vec::new();
    for k in 0..4 {
        let st = st.clone();
        let body = scene(300 + k);
        tasks.push(tokio::spawn(async move {
            send(&st, json_req("POST", "/v1/previews", body)).await
        }));
    }
    let mut codes = Vec::new();
    for t in tasks {
        let (status, headers, body) = t.await.expect("task");
        if status == StatusCode::TOO_MANY_REQUESTS {
            assert_eq!(problem(&body).code, "render_queue.full");
            assert!(headers.contains_key(header::RETRY_AFTER));
        }
        codes.push(status);
    }
    assert!(codes.contains(&StatusCode::OK), "{codes:?}");
    assert!(codes.contains(&StatusCode::TOO_MANY_REQUESTS), "{codes:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_an_adapter_previews_come_from_the_cpu_renderer() {
    let st = state("cpu-previews", |c| {
        c.renderer = server::config::RendererChoice::Cpu
    })
    .await;
    let scene = serde_json::json!({
        "width_px": 40, "height_px": 30,
        "lights": [{"kind": "point", "position_world": [1.0, 2.0, 3.0], "intensity_rgb": [20.0, 20.0, 20.0]}],
        "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "analytic", "model": "lambert", "params": {"kd": "0.8"}}}]
    });
    let (status, headers, png) = send(&st, json_req("POST", "/v1/previews", scene)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    let renderer = headers["x-specula-renderer"].to_str().expect("header");
    assert!(renderer.starts_with("cpu"), "{renderer}");
    let img = image::load_from_memory(&png).expect("png").to_rgba8();
    assert_eq!(img.dimensions(), (40, 30));
    assert!(img.get_pixel(20, 15).0[0] > 60, "the lit sphere is visible");
}

/// A progressive preview stops at the server's --max-preview-spp, as a given count must.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_progressive_preview_stops_at_the_servers_sample_cap() {
    let st = state("progressive-cap", |c| c.max_preview_spp = 8).await;
    let scene = |spp: Option<u32>| {
        let mut light = serde_json::json!({"kind": "environment"});
        if let Some(n) = spp {
            light["samples_per_pixel"] = n.into();
        }
        serde_json::json!({
            "width_px": 24, "height_px": 24,
            "lights": [light],
            "objects": [{"geometry": {"kind": "sphere"}, "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2"}}}]
        })
    };
    let (status, headers, body) = send(&st, json_req("POST", "/v1/previews", scene(None))).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let spp: u32 = headers["x-specula-samples-per-pixel"]
        .to_str()
        .expect("ascii")
        .parse()
        .expect("a count");
    assert!((4..=8).contains(&spp), "{spp}");
    let (status, _, body) = send(&st, json_req("POST", "/v1/previews", scene(Some(16)))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(
        problem(&body).detail.contains("max-preview-spp"),
        "{}",
        problem(&body).detail
    );
}
