//! Highlight assets: versioned library items edited by replayable operations.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn highlights_are_versioned_library_items_edited_by_replayable_operations() {
    let st = state("highlights", |_| {}).await;
    let v1: proto::HighlightRecord = create_highlight(
        &st,
        serde_json::json!({"preset": "clover", "tags": ["fig-2.6"]}),
    )
    .await;
    assert_eq!(
        (v1.version, v1.name.as_str(), v1.asset.keys.len()),
        (1, "clover", 3)
    );
    assert!(serde_json::to_vec(&v1.asset).expect("json").len() < 40 * 1024);
    let id = v1.id.clone();
    // A list of edits is one new version that records them.
    let edits = serde_json::json!({"edits": [
        {"op": "scale", "factor": 0.8, "key": "t"},
        {"op": "gradient", "kind": "polar", "key": "b", "stops": [
            {"at": 0.0, "rgb": [1.0, 0.8, 0.0]}, {"at": 1.0, "rgb": [0.0, 0.0, 0.0]}]},
        {"op": "filter", "filter": "gaussian", "size": 2.0, "key": "n"}
    ]});
    let (status, _, body) = send(
        &st,
        json_req("PATCH", &format!("/v1/highlights/{id}"), edits),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let v2: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!((v2.version, v2.base_version, v2.edits.len()), (2, 1, 3));
    assert!(v2.asset.keys[1].curve[0].radius < v1.asset.keys[1].curve[0].radius);
    assert_ne!(
        v2.asset.keys[2].layers.colour_png,
        v1.asset.keys[2].layers.colour_png
    );
    // Replaying v2's edits on v1 gives v2.
    let mut model = brdf::highlight_asset::from_asset(&v1.asset).expect("v1");
    for e in &v2.edits {
        brdf::highlight_asset::apply(&mut model, e).expect("replay");
    }
    assert_eq!(
        brdf::highlight_asset::to_asset(&model, v1.asset.name.clone()).expect("asset"),
        v2.asset
    );
    // A bad edit anywhere in the list stores nothing and names its index.
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/highlights/{id}"),
            serde_json::json!({"edits": [
                {"op": "scale", "factor": 0.9},
                {"op": "fit_stroke", "key": "n", "points": [[0.1, 0.0]]}
            ]}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let p = problem(&body);
    assert!(
        p.code == "highlight.invalid" && p.detail.contains("edits[1]"),
        "{}",
        p.detail
    );
    for bad in [
        serde_json::json!({"edits": [{"op": "paint_everything"}]}),
        serde_json::json!({"edits": [{"op": "scale", "factor": 0.5, "key": "q"}]}),
        serde_json::json!({"edits": [{"op": "import_layer", "png": "bm90IGEgcG5n"}]}),
    ] {
        let (status, _, body) = send(
            &st,
            json_req("PATCH", &format!("/v1/highlights/{id}"), bad.clone()),
        )
        .await;
        assert_eq!(
            status,
            StatusCode::BAD_REQUEST,
            "{bad}: {}",
            String::from_utf8_lossy(&body)
        );
    }
    let (_, _, body) = send(&st, get(&format!("/v1/highlights/{id}"))).await;
    let now: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!((now.version, &now.asset), (2, &v2.asset));
    // Undo: revert to v1 as a new version.
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/highlights/{id}"),
            serde_json::json!({"revert_to": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let v3: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!((v3.version, v3.base_version, &v3.asset), (3, 1, &v1.asset));
    let (_, _, body) = send(&st, get(&format!("/v1/highlights/{id}?version=2"))).await;
    let old: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!(old.asset, v2.asset);
    // A stale version cannot overwrite a newer one.
    let lost = st
        .store
        .add_highlight_version(
            &id,
            1,
            server::store::NewHighlightVersion {
                name: "stale".into(),
                tags: vec![],
                base_version: 1,
                edits: vec![],
                asset: v1.asset.clone(),
                shared: None,
                archived: None,
                note: String::new(),
            },
        )
        .await
        .expect("store");
    assert!(lost.is_none());
    // Previews render like a material's.
    let (status, headers, png) = send(
        &st,
        get(&format!(
            "/v1/highlights/{id}/preview.png?size=48&light=sun&version=2"
        )),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    assert_eq!(headers[header::CONTENT_TYPE], "image/png");
    // Listing, a document upload, and the errors.
    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/highlights",
            serde_json::json!({"asset": v2.asset, "name": "uploaded"}),
        ),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let (_, _, body) = send(&st, get("/v1/highlights")).await;
    let list: Vec<proto::HighlightSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(list.len(), 2);
    assert!(list.iter().all(|h| h.bytes > 0 && h.bytes < 40 * 1024));
    let mut broken = v2.asset.clone();
    broken.keys[0].layers.intensity_png = "AAAA".into();
    for (body, needle) in [
        (serde_json::json!({"preset": "teapot"}), "teapot"),
        (
            serde_json::json!({"asset": broken}),
            "keys[n].layers.intensity_png",
        ),
        (
            serde_json::json!({"preset": "circle", "points": 1000}),
            "points",
        ),
    ] {
        let (status, _, b) = send(&st, json_req("POST", "/v1/highlights", body)).await;
        assert_eq!(status, StatusCode::BAD_REQUEST);
        assert!(
            problem(&b).detail.contains(needle),
            "{}",
            problem(&b).detail
        );
    }
    let (status, _, _) = send(&st, get("/v1/highlights/nope")).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, _, _) = send(&st, get(&format!("/v1/highlights/{id}?version=9"))).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

/// A highlight is archived as a material is: out of the list (listed by
/// `?archived=true`), still read by id, restored with a version of its own.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_archived_highlight_leaves_the_list_and_stays_readable_by_id() {
    let st = state("archive-highlight", |_| {}).await;
    let star: proto::HighlightRecord =
        create_highlight(&st, serde_json::json!({"preset": "star"})).await;
    let listed = |archived: bool| {
        let st = st.clone();
        async move {
            let uri = if archived {
                "/v1/highlights?archived=true"
            } else {
                "/v1/highlights"
            };
            let (status, _, body) = send(&st, get(uri)).await;
            assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
            let list: Vec<proto::HighlightSummary> = serde_json::from_slice(&body).expect("list");
            list.into_iter()
                .map(|h| (h.id, h.archived))
                .collect::<Vec<_>>()
        }
    };
    let patch =
        |body: serde_json::Value| json_req("PATCH", &format!("/v1/highlights/{}", star.id), body);
    let (status, _, body) = send(&st, patch(serde_json::json!({"archived": true}))).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let record: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!(
        (record.archived, record.version, record.note.as_str()),
        (true, 2, "archived")
    );
    assert_eq!(record.asset, star.asset, "archiving changes no asset");
    assert!(listed(false).await.iter().all(|(id, _)| *id != star.id));
    assert_eq!(listed(true).await, [(star.id.clone(), true)]);
    let (status, _, _) = send(&st, get(&format!("/v1/highlights/{}", star.id))).await;
    assert_eq!(status, StatusCode::OK, "still read by id");
    let (status, _, body) = send(&st, patch(serde_json::json!({"archived": false}))).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let record: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!((record.archived, record.note.as_str()), (false, "restored"));
    assert!(listed(false).await.contains(&(star.id.clone(), false)));
    let (status, _, body) = send(&st, get("/v1/highlights?archived=maybe")).await;
    assert_eq!(
        status,
        StatusCode::BAD_REQUEST,
        "{}",
        String::from_utf8_lossy(&body)
    );
}

/// A gold highlight is gold in its preview (the library's thumbnail), as in the
/// Studio's editor: where it is brighter than white its hue is kept, not clamped white
/// (#38, item 4).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gold_highlight_previews_gold_not_white() {
    let st = state("gold-highlight", |_| {}).await;
    let star: proto::HighlightRecord =
        create_highlight(&st, serde_json::json!({"preset": "star"})).await;
    let gold = [1.0, 0.7, 0.1];
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/highlights/{}", star.id),
            serde_json::json!({"edits": [{"op": "gradient", "kind": "polar", "layer": "colour",
                "stops": [{"at": 0.0, "rgb": gold}, {"at": 1.0, "rgb": gold}]}]}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let (status, _, png) = send(
        &st,
        get(&format!(
            "/v1/highlights/{}/preview.png?size=96&light=sun",
            star.id
        )),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    let img = image::load_from_memory(&png).expect("png").to_rgba8();
    // The highlight's brightest pixels: saturated in red, and gold, not white.
    let peak: Vec<[u8; 4]> = img.pixels().map(|p| p.0).filter(|p| p[0] == 255).collect();
    assert!(
        !peak.is_empty(),
        "the highlight is brighter than white somewhere"
    );
    let whites = peak.iter().filter(|p| p[2] > 200).count();
    assert_eq!(whites, 0, "{whites} of {} peak pixels white", peak.len());
    let mean_blue = peak.iter().map(|p| f64::from(p[2])).sum::<f64>() / peak.len() as f64;
    assert!(mean_blue < 160.0, "gold, not white: mean blue {mean_blue}");
}
