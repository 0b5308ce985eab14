//! The HTTP API through `app().oneshot()`: uploads (validation, idempotence, nothing
//! left behind), the fit job lifecycle, events, cancellation, queue limits, the
//! library's versions and ETags, and requeue after a restart.

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use brdf::analytic::{AnalyticModel, Brdf};
use proto::{Job, JobState, Material, MaterialSummary, MeasurementInfo};
use server::store::{SqliteStore, Store};
use server::{AppState, Config};

mod common;
use common::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_are_validated_idempotent_and_leave_nothing_on_error() {
    let st = state("upload", |c| c.max_upload_bytes = 40_000_000).await;
    let bytes = text_measurement(0.2);
    let (status, _, body) = send(&st, upload(bytes.clone())).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    assert_eq!(info.format, "text_samples");
    assert_eq!(
        info.id,
        brdf::fit::Source::of_bytes(&bytes, "", None).sha256
    );
    let (status, _, body) = send(&st, upload(bytes.clone())).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        serde_json::from_slice::<MeasurementInfo>(&body)
            .expect("info")
            .id,
        info.id
    );

    let (status, headers, _) = send(&st, get(&format!("/v1/measurements/{}", info.id))).await;
    assert_eq!(status, StatusCode::OK);
    let etag = headers.get(header::ETAG).expect("etag").clone();
    let cached = Request::get(format!("/v1/measurements/{}", info.id))
        .header(header::IF_NONE_MATCH, etag)
        .body(Body::empty())
        .expect("req");
    assert_eq!(send(&st, cached).await.0, StatusCode::NOT_MODIFIED);
    let (status, _, data) = send(&st, get(&format!("/v1/measurements/{}/data", info.id))).await;
    assert_eq!((status, data == bytes), (StatusCode::OK, true));

    // The same file as multipart/form-data: the same id, and the file name as its name.
    let boundary = "specula-test-boundary";
    let mut form = format!(
        "--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"ggx.txt\"\r\nContent-Type: text/plain\r\n\r\n"
    )
    .into_bytes();
    form.extend_from_slice(&bytes);
    form.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    let multipart = Request::post("/v1/measurements")
        .header(
            header::CONTENT_TYPE,
            format!("multipart/form-data; boundary={boundary}"),
        )
        .body(Body::from(form))
        .expect("request");
    let (status, _, body) = send(&st, multipart).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    assert_eq!(
        serde_json::from_slice::<MeasurementInfo>(&body)
            .expect("info")
            .id,
        info.id
    );

    // Bad uploads: each a 4xx problem with a stable code, nothing stored or staged.
    let mut merl = Vec::new();
    brdf::merl::MerlBrdf::tabulate(|l, v| AnalyticModel::Lambert { kd: [0.5; 3] }.eval(l, v))
        .write(&mut merl)
        .expect("merl");
    let mut wrong_dims = merl.clone();
    wrong_dims[0] = 91;
    let cases: Vec<(Vec<u8>, StatusCode, &str)> = vec![
        (
            merl[..1000].to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.truncated",
        ),
        (wrong_dims, StatusCode::BAD_REQUEST, "measurement.bad_dims"),
        (
            [merl.clone(), vec![0u8; 8]].concat(),
            StatusCode::PAYLOAD_TOO_LARGE,
            "request.too_large",
        ),
        (
            b"0.1 0.2 nonsense\n".to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.syntax",
        ),
        (
            b"\x7fELF\x01\x02garbage".to_vec(),
            StatusCode::BAD_REQUEST,
            "measurement.unknown_format",
        ),
        (Vec::new(), StatusCode::BAD_REQUEST, "measurement.empty"),
    ];
    let st_small = state("upload-small", |c| {
        c.max_upload_bytes = brdf::merl::FILE_BYTES
    })
    .await;
    for (bytes, want_status, want_code) in cases {
        let (status, headers, body) = send(&st_small, upload(bytes)).await;
        assert_eq!(
            status,
            want_status,
            "{want_code}: {}",
            String::from_utf8_lossy(&body)
        );
        assert_eq!(
            headers
                .get(header::CONTENT_TYPE)
                .and_then(|v| v.to_str().ok()),
            Some("application/problem+json")
        );
        let p = problem(&body);
        assert_eq!(p.code, want_code, "{}", p.detail);
    }
    let staging: Vec<_> = std::fs::read_dir(st_small.store.staging_dir())
        .expect("staging")
        .collect();
    assert!(staging.is_empty(), "staging left behind: {staging:?}");
    let (_, _, body) = send(&st_small, get("/readyz")).await;
    assert!(String::from_utf8_lossy(&body).contains("\"materials\":0"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fit_job_becomes_a_versioned_material() {
    let st = state("fit", |_| {}).await;
    let (_, _, body) = send(&st, upload(text_measurement(0.15))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (status, _, body) = send(
        &st,
        json_req("POST", "/v1/fits", serde_json::json!({"measurement": info.id, "form": "curves", "coeffs": 5, "tags": ["test"]})),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    let job = wait_final(&st, &created.id).await;
    assert_eq!(job.state, JobState::Succeeded, "{job:?}");
    assert!(job.progress.iterations > 0);
    let material_id = job.material.expect("material id");

    // Events of a finished job: its final state.
    let (status, _, body) = send(&st, get(&format!("/v1/jobs/{}/events", created.id))).await;
    assert_eq!(status, StatusCode::OK);
    let text = String::from_utf8_lossy(&body);
    assert!(
        text.contains("event: state") && text.contains("succeeded"),
        "{text}"
    );

    let (status, headers, body) = send(&st, get(&format!("/v1/materials/{material_id}"))).await;
    assert_eq!(status, StatusCode::OK);
    let m: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(
        (m.version, m.name.as_str(), m.document.form()),
        (1, "test", proto::Form::Curves)
    );
    let isf = m.document.isf().expect("an ISF document");
    assert_eq!(isf.format, proto::ISF_FORMAT);
    brdf::model::IsfModel::from_material(isf).expect("an evaluable document");
    let etag = headers.get(header::ETAG).expect("etag").clone();
    let cached = Request::get(format!("/v1/materials/{material_id}"))
        .header(header::IF_NONE_MATCH, etag.clone())
        .body(Body::empty())
        .expect("req");
    assert_eq!(send(&st, cached).await.0, StatusCode::NOT_MODIFIED);

    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{material_id}"),
            serde_json::json!({"name": "ggx", "tags": ["test", "glossy"]}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let m2: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!((m2.version, m2.name.as_str()), (2, "ggx"));
    assert_eq!(
        m2.document, m.document,
        "a metadata edit keeps the coefficients"
    );
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{material_id}/versions/1"))).await;
    assert_eq!(
        serde_json::from_slice::<Material>(&body).expect("v1").name,
        "test"
    );
    // A revert is a new version with the old document and fit report, and its note.
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{material_id}"),
            serde_json::json!({"revert_to": 1, "base_version": 2, "note": "back to the fit"}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let m3: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(
        (m3.version, m3.note.as_str(), m3.name.as_str()),
        (3, "back to the fit", "ggx")
    );
    assert_eq!((&m3.document, &m3.report), (&m.document, &m.report));
    let stale = Request::get(format!("/v1/materials/{material_id}"))
        .header(header::IF_NONE_MATCH, etag)
        .body(Body::empty())
        .expect("req");
    assert_eq!(
        send(&st, stale).await.0,
        StatusCode::OK,
        "a new version changes the ETag"
    );

    let (_, _, body) = send(&st, get("/v1/materials?tag=glossy&form=curves&sort=name")).await;
    let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(
        list.iter().map(|s| s.id.as_str()).collect::<Vec<_>>(),
        vec![material_id.as_str()]
    );
    let (_, _, body) = send(&st, get("/v1/materials?tag=absent")).await;
    assert_eq!(
        serde_json::from_slice::<Vec<MaterialSummary>>(&body)
            .expect("list")
            .len(),
        0
    );
    let (status, _, body) = send(&st, get("/v1/materials?form=round")).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::BAD_REQUEST, "request.invalid")
    );
    // A key the list does not know is refused by name, with the ones it knows.
    let (status, _, body) = send(&st, get("/v1/materials?colour=red")).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let detail = problem(&body).detail;
    assert!(
        detail.contains("colour") && detail.contains("tag"),
        "{detail}"
    );
    let (status, _, body) = send(&st, get("/v1/materials/nope/versions/7")).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::NOT_FOUND, "material_version.not_found")
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_analytic_fit_is_a_library_material_that_renders_exports_and_compares() {
    let st = state("analytic", |_| {}).await;
    let (_, _, body) = send(&st, upload(text_measurement(0.2))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    // Bad requests say which field is wrong, and queue nothing.
    for (request, needle) in [
        (serde_json::json!({"kind": "analytic"}), "model"),
        (
            serde_json::json!({"kind": "analytic", "model": "phong-ish"}),
            "phong-ish",
        ),
        (
            serde_json::json!({"kind": "analytic", "model": "ggx", "lobes": 3}),
            "lobes",
        ),
        (
            serde_json::json!({"kind": "analytic", "model": "ggx", "coeffs": 8}),
            "coeffs",
        ),
        (
            serde_json::json!({"kind": "analytic", "model": "ggx", "objective": "l1"}),
            "objective",
        ),
        (serde_json::json!({"model": "ggx"}), "kind"),
        (serde_json::json!({"kind": "spline"}), "kind"),
    ] {
        let mut request = request;
        request["measurement"] = serde_json::json!(info.id);
        let (status, _, body) = send(&st, json_req("POST", "/v1/fits", request.clone())).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{request}");
        let p = problem(&body);
        assert!(p.detail.contains(needle), "{request}: {}", p.detail);
    }
    assert!(st.store.jobs(10, None).await.expect("jobs").is_empty());

    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id, "kind": "analytic", "model": "ggx", "objective": "isf", "tags": ["analytic"]}),
        ),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    let job = wait_final(&st, &created.id).await;
    assert_eq!(job.state, JobState::Succeeded, "{job:?}");
    assert!(
        job.progress.iterations >= 2,
        "one progress step per solver start"
    );
    let id = job.material.expect("material");
    let (status, _, body) = send(&st, get(&format!("/v1/materials/{id}"))).await;
    assert_eq!(status, StatusCode::OK);
    let m: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(m.form, proto::Form::Analytic);
    let proto::MaterialDocument::Analytic(doc) = &m.document else {
        panic!("not an analytic document: {m:?}")
    };
    assert_eq!(
        (doc.format.as_str(), doc.model.as_str()),
        (proto::ANALYTIC_FORMAT, "ggx")
    );
    // The generating GGX had alpha 0.2: the fit recovers it.
    let Some(proto::ParamValue::Scalar(alpha)) = doc.lobes[0].get("alpha") else {
        panic!("no alpha: {:?}", doc.lobes)
    };
    assert!((alpha - 0.2).abs() < 0.02, "alpha {alpha}");
    assert_eq!(
        doc.lobes[0].keys().collect::<Vec<_>>(),
        ["alpha", "f0", "kd", "ks"],
        "exactly the parameters GGX needs"
    );
    assert_eq!(doc.provenance.source_sha256, info.id);
    assert_eq!(doc.provenance.parameters, 8);
    assert!(
        doc.provenance.errors.iter().all(|e| e.e2_raw < 1e-2),
        "{:?}",
        doc.provenance.errors
    );
    // Listed, filtered by form, patched into a new version like any material.
    let (_, _, body) = send(&st, get("/v1/materials?form=analytic")).await;
    let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(list.len(), 1);
    assert_eq!(
        (list[0].coefficients, list[0].form),
        (8, proto::Form::Analytic)
    );
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{id}"),
            serde_json::json!({"description": "baseline"}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let m2: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!((m2.version, &m2.document), (2, &m.document));
    // Exported as code with only its model's terms, and previewed.
    for lang in ["wgsl", "glsl", "hlsl", "brdf-explorer"] {
        let (status, _, body) =
            send(&st, get(&format!("/v1/materials/{id}/code?lang={lang}"))).await;
        assert_eq!(status, StatusCode::OK, "{lang}");
        let text = String::from_utf8(body).expect("utf-8");
        assert!(
            text.contains("specula_brdf") && text.contains("alpha"),
            "{lang}: {text}"
        );
        assert!(!text.contains("specula_sigma"), "{lang}: no ISF terms");
    }
    let (status, headers, png) = send(
        &st,
        get(&format!("/v1/materials/{id}/preview.png?size=32&light=sun")),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&png));
    assert_eq!(headers[header::CONTENT_TYPE], "image/png");
    // ISF plots do not apply, and say so.
    let (status, _, body) = send(&st, get(&format!("/v1/materials/{id}/plots/isf.png"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(problem(&body).detail.contains("analytic"));

    // The comparison of ISF budgets and analytic models on the measurement.
    let uri = format!(
        "/v1/measurements/{}/comparison?budgets=4&models=ggx,lambert",
        info.id
    );
    let (status, _, body) = send(&st, get(&uri)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let table: proto::Comparison = serde_json::from_slice(&body).expect("comparison");
    let methods: Vec<&str> = table.rows.iter().map(|r| r.method.as_str()).collect();
    // The ISF row names the form the default fit chose (surface or curves on this
    // scattered measurement, whichever renders better), then the analytic models.
    assert!(
        ["isf curves 4", "isf surface 4"].contains(&methods[0])
            && methods[1..] == ["ggx", "lambert"],
        "{methods:?}"
    );
    assert!(
        table
            .rows
            .iter()
            .all(|r| r.elog.is_some() && r.elog_floor.is_some())
    );
    let ggx = &table.rows[1];
    let lambert = &table.rows[2];
    assert!(
        ggx.e2 < lambert.e2 && ggx.coefficients == 8,
        "{:?}",
        table.rows
    );
    assert!(table.best_isf.is_some());
    assert_eq!(
        table.best_analytic.as_ref().map(|d| d.model.as_str()),
        Some("ggx")
    );
    let (status, _, body) = send(&st, get(&uri.replace("comparison?", "comparison.csv?"))).await;
    assert_eq!(status, StatusCode::OK);
    let csv = String::from_utf8(body).expect("csv");
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(csv.starts_with("method,kind,coefficients,elog,elog_floor,e2,einf,wall_ms"));
    let (status, _, png) = send(&st, get(&uri.replace("comparison?", "comparison.png?"))).await;
    assert_eq!(status, StatusCode::OK);
    assert!(image::load_from_memory(&png).is_ok());
    // Sample lists have no reference render; the error says so.
    let (status, _, body) = send(
        &st,
        get(&uri.replace("comparison?", "comparison-render.png?size=32&")),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(
        problem(&body).detail.contains("MERL"),
        "{}",
        problem(&body).detail
    );
    for (q, needle) in [
        ("budgets=x", "budgets"),
        ("models=phong-ish", "phong-ish"),
        ("lobes=5", "lobes"),
        ("colour=red", "colour"),
    ] {
        let (status, _, body) = send(
            &st,
            get(&format!("/v1/measurements/{}/comparison?{q}", info.id)),
        )
        .await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{q}");
        assert!(
            problem(&body).detail.contains(needle),
            "{q}: {}",
            problem(&body).detail
        );
    }
    let (status, _, _) = send(
        &st,
        get(&format!("/v1/measurements/{}/comparison", "0".repeat(64))),
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn highlights_are_versioned_library_items_edited_by_replayable_operations() {
    let st = state("highlights", |_| {}).await;
    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/highlights",
            serde_json::json!({"preset": "clover", "tags": ["fig-2.6"]}),
        ),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let v1: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_stops_a_running_fit_and_a_full_queue_answers_429() {
    let st = state("cancel", |_| {}).await;
    let mut merl = Vec::new();
    brdf::merl::MerlBrdf::tabulate(|l, v| {
        AnalyticModel::Ggx {
            kd: [0.1; 3],
            ks: [1.0; 3],
            alpha: 0.05,
            f0: 0.04,
        }
        .eval(l, v)
    })
    .write(&mut merl)
    .expect("merl");
    let (_, _, body) = send(&st, upload(merl)).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (_, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id, "form": "surface", "coeffs": 20}),
        ),
    )
    .await;
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    // Wait until it runs, then cancel: the LP loop must stop, not run to the end.
    for _ in 0..300 {
        let (_, _, body) = send(&st, get(&format!("/v1/jobs/{}", created.id))).await;
        if serde_json::from_slice::<Job>(&body).expect("job").state == JobState::Running {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let started = std::time::Instant::now();
    let (status, _, body) = send(
        &st,
        Request::delete(format!("/v1/jobs/{}", created.id))
            .body(Body::empty())
            .expect("req"),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let job = wait_final(&st, &created.id).await;
    assert_eq!(job.state, JobState::Cancelled, "{job:?}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "cancel took {:?}",
        started.elapsed()
    );
    let (status, _, body) = send(
        &st,
        Request::delete(format!("/v1/jobs/{}", created.id))
            .body(Body::empty())
            .expect("req"),
    )
    .await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::CONFLICT, "job.conflict")
    );

    let full = state("full", |c| c.queue_capacity = 0).await;
    let (_, _, body) = send(&full, upload(text_measurement(0.3))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (status, headers, body) = send(
        &full,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id}),
        ),
    )
    .await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::TOO_MANY_REQUESTS, "queue.full")
    );
    assert!(headers.get(header::RETRY_AFTER).is_some());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_left_running_by_a_stopped_server_is_requeued_and_finished() {
    let dir = temp_dir("restart");
    {
        // A server that accepted a fit and died while running it.
        let store = SqliteStore::open(&dir).await.expect("store");
        let bytes = text_measurement(0.25);
        let staged = store.staging_dir().join("x");
        std::fs::write(&staged, &bytes).expect("stage");
        let id = brdf::fit::Source::of_bytes(&bytes, "", None).sha256;
        let info = MeasurementInfo {
            id: id.clone(),
            format: "text_samples".into(),
            name: Some("restart".into()),
            bytes: bytes.len() as u64,
            summary: proto::MeasurementSummary {
                samples: 0,
                valid: [1; 3],
                brdf_max: [1.0; 3],
            },
            created_ms: 0,
        };
        store
            .put_measurement(info, &staged, None)
            .await
            .expect("put");
        let request = proto::FitRequest {
            measurement: id,
            coeffs: Some(5),
            ..Default::default()
        };
        store.create_job(request, None).await.expect("job");
        let running = store.claim_job().await.expect("claim").expect("a job");
        assert_eq!(running.state, JobState::Running);
    }
    let st = server::build(Config::for_tests(dir))
        .await
        .expect("restart");
    let jobs = st.store.jobs(10, None).await.expect("jobs");
    assert_eq!(jobs.len(), 1);
    let job = wait_final(&st, &jobs[0].id).await;
    assert_eq!(job.state, JobState::Succeeded, "{job:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn teams_see_their_own_and_shared_materials_only() {
    let st = state("teams", |_| {}).await;
    let TwoTeams {
        a,
        a_write,
        b_write,
        b_read,
        ..
    } = two_teams(&st, "studio-a", "studio-b").await;
    assert!(a_write.starts_with("spk_") && a_write.len() == 68);

    // Once a team exists, /v1 needs a valid token; health does not.
    let (status, _, body) = send(&st, upload(text_measurement(0.2))).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::UNAUTHORIZED, "auth.missing")
    );
    let (status, _, body) = send(&st, with_token(get("/v1/materials"), "spk_nope")).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::UNAUTHORIZED, "auth.invalid")
    );
    assert_eq!(send(&st, get("/healthz")).await.0, StatusCode::OK);

    let (status, _, body) = send(&st, with_token(upload(text_measurement(0.2)), &a_write)).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let fit = json_req(
        "POST",
        "/v1/fits",
        serde_json::json!({"measurement": info.id, "coeffs": 4}),
    );
    let (status, _, body) = send(&st, with_token(fit, &b_read)).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::FORBIDDEN, "auth.forbidden")
    );
    let fit = json_req(
        "POST",
        "/v1/fits",
        serde_json::json!({"measurement": info.id, "coeffs": 4}),
    );
    let (_, _, body) = send(&st, with_token(fit, &a_write)).await;
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    let job = loop {
        let (_, _, body) = send(
            &st,
            with_token(get(&format!("/v1/jobs/{}", created.id)), &a_write),
        )
        .await;
        let job: Job = serde_json::from_slice(&body).expect("job");
        if job.state.is_final() {
            break job;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(job.team.as_deref(), Some(a.id.as_str()));
    // Highlights follow the same rules: the owner's, until shared by the owner.
    let (status, _, body) = send(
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
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&body)
    );
    let star: proto::HighlightRecord = serde_json::from_slice(&body).expect("record");
    assert_eq!(star.team.as_deref(), Some(a.id.as_str()));
    let uri = format!("/v1/highlights/{}", star.id);
    assert_eq!(
        send(&st, with_token(get(&uri), &b_write)).await.0,
        StatusCode::NOT_FOUND
    );
    let (_, _, body) = send(&st, with_token(get("/v1/highlights"), &b_write)).await;
    assert_eq!(body, b"[]");
    let share = serde_json::json!({"shared": true});
    let (status, _, _) = send(
        &st,
        with_token(json_req("PATCH", &uri, share.clone()), &b_write),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::NOT_FOUND,
        "another team cannot even see it"
    );
    let (status, _, _) = send(&st, with_token(json_req("PATCH", &uri, share), &a_write)).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        send(&st, with_token(get(&uri), &b_read)).await.0,
        StatusCode::OK
    );
    let edit = serde_json::json!({"edits": [{"op": "scale", "factor": 0.5}]});
    let (status, _, _) = send(&st, with_token(json_req("PATCH", &uri, edit), &b_read)).await;
    assert_eq!(
        status,
        StatusCode::FORBIDDEN,
        "a read-only token cannot edit"
    );
    let material = job.material.expect("material");

    // Team B cannot see A's job or material, nor list it, nor change it.
    let (status, _, _) = send(
        &st,
        with_token(get(&format!("/v1/jobs/{}", created.id)), &b_write),
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, _, _) = send(
        &st,
        with_token(get(&format!("/v1/materials/{material}")), &b_write),
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (_, _, body) = send(&st, with_token(get("/v1/materials"), &b_read)).await;
    assert!(
        serde_json::from_slice::<Vec<MaterialSummary>>(&body)
            .expect("list")
            .iter()
            .all(|m| m.id != material)
    );

    // Shared by its owner, B can read it but still not change it.
    let share = json_req(
        "PATCH",
        &format!("/v1/materials/{material}"),
        serde_json::json!({"shared": true}),
    );
    let (status, _, body) = send(&st, with_token(share, &a_write)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let (status, _, body) = send(
        &st,
        with_token(get(&format!("/v1/materials/{material}")), &b_read),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        serde_json::from_slice::<Material>(&body)
            .expect("material")
            .shared
    );
    let rename = json_req(
        "PATCH",
        &format!("/v1/materials/{material}"),
        serde_json::json!({"name": "mine now"}),
    );
    let (status, _, body) = send(&st, with_token(rename, &b_write)).await;
    assert_eq!(
        (status, problem(&body).code.as_str()),
        (StatusCode::FORBIDDEN, "auth.forbidden")
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_is_described_as_openapi() {
    let st = state("openapi", |_| {}).await;
    let (status, _, body) = send(&st, get("/v1/openapi.json")).await;
    assert_eq!(status, StatusCode::OK);
    let doc: serde_json::Value = serde_json::from_slice(&body).expect("json");
    assert!(
        doc["openapi"].as_str().is_some_and(|v| v.starts_with("3.")),
        "{doc}"
    );
    for path in [
        "/v1/measurements",
        "/v1/measurements/{id}",
        "/v1/measurements/{id}/data",
        "/v1/fits",
        "/v1/jobs",
        "/v1/jobs/{id}",
        "/v1/jobs/{id}/events",
        "/v1/materials",
        "/v1/materials/{id}",
        "/v1/materials/{id}/versions/{version}",
        "/healthz",
        "/readyz",
        "/v1/measurements/{id}/comparison",
        "/v1/measurements/{id}/comparison-render.png",
    ] {
        assert!(
            doc["paths"][path].is_object(),
            "{path} missing from the OpenAPI document"
        );
    }
    // Every operation has its own id (client generators and validators need that).
    let mut ids = Vec::new();
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for (method, op) in item.as_object().expect("path item") {
            let id = op["operationId"].as_str();
            assert!(id.is_some(), "{method} {path} has no operationId");
            ids.extend(id.map(str::to_string));
        }
    }
    let operations = ids.len();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), operations, "repeated operationIds: {ids:?}");
    assert!(operations >= 28, "{operations} operations");
    for schema in [
        "IsfMaterial",
        "AnalyticMaterial",
        "MaterialDocument",
        "Comparison",
        "FitKind",
        "FitRequest",
        "Job",
        "JobState",
        "Material",
        "Problem",
        "FitReport",
    ] {
        assert!(
            doc["components"]["schemas"][schema].is_object(),
            "schema {schema} missing"
        );
    }
    assert!(doc["paths"]["/v1/materials/{id}"]["patch"].is_object());
}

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
    assert_eq!(img.dimensions(), (144, 48));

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
    let st = state("cpu-previews", |c| c.renderer = "cpu".into()).await;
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

fn shared_data(name: &str) -> Vec<u8> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_measured_format_uploads_and_corrupted_ones_are_refused() {
    let st = state("formats", |_| {}).await;
    let model = AnalyticModel::Ggx {
        kd: [0.2; 3],
        ks: [0.5; 3],
        alpha: 0.3,
        f0: 0.04,
    };
    let mut astm = Vec::new();
    let mut rng = brdf::rng::SplitMix64::new(2);
    let samples = (0..500)
        .map(|_| {
            let s = brdf::text::Sample {
                theta_in_rad: rng.uniform() * 1.4,
                phi_in_rad: 0.0,
                theta_out_rad: rng.uniform() * 1.4,
                phi_out_rad: rng.uniform() * 6.0,
                rgb: [0.0; 3],
            };
            brdf::text::Sample {
                rgb: model.eval(s.dir_in(), s.dir_out()),
                ..s
            }
        })
        .collect();
    brdf::measured::astm::write(&mut astm, &brdf::text::SampleSet { samples }).expect("astm");
    let mut utia = Vec::new();
    brdf::measured::utia::write(&mut utia, |ti, pi, to, po| {
        model.eval(
            brdf::geometry::Vec3::from_spherical(ti, pi),
            brdf::geometry::Vec3::from_spherical(to, po),
        )
    })
    .expect("utia");
    let rgl = shared_data("paper_white_rgb.bsdf");
    let cornell = shared_data("acryl_blue.brdf");
    let mut ids = Vec::new();
    for (bytes, format) in [
        (rgl.clone(), "rgl_bsdf"),
        (cornell.clone(), "pbrt_irregular_isotropic"),
        (astm.clone(), "astm_e1392"),
        (utia.clone(), "utia_binary"),
    ] {
        let (status, _, body) = send(&st, upload(bytes)).await;
        assert_eq!(
            status,
            StatusCode::CREATED,
            "{format}: {}",
            String::from_utf8_lossy(&body)
        );
        let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
        assert_eq!(info.format, format);
        ids.push(info.id);
    }
    let astm_text = String::from_utf8(astm).expect("utf-8");
    let cut_rgl = rgl[..rgl.len() / 2].to_vec();
    let bad_cornell = String::from_utf8(cornell)
        .expect("utf-8")
        .replacen("0.872665", "zero", 1)
        .into_bytes();
    let bad_astm = astm_text
        .replace("NUM_POINTS 500", "NUM_POINTS 501")
        .into_bytes();
    let mut bad_utia = utia.clone();
    bad_utia[800..808].copy_from_slice(&f64::INFINITY.to_le_bytes());
    for (bytes, code, needle) in [
        (cut_rgl, "measurement.malformed", "RGL"),
        (
            bad_cornell,
            "measurement.malformed",
            "pbrt irregular isotropic",
        ),
        (bad_astm, "measurement.malformed", "NUM_POINTS"),
        (bad_utia, "measurement.malformed", "UTIA"),
        (
            b"\xff\xfe\x00\x01garbage-bytes".to_vec(),
            "measurement.unknown_format",
            "RGL .bsdf",
        ),
    ] {
        let (status, headers, body) = send(&st, upload(bytes)).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{needle}");
        assert_eq!(headers[header::CONTENT_TYPE], "application/problem+json");
        let p = problem(&body);
        assert_eq!(p.code, code, "{}", p.detail);
        assert!(p.detail.contains(needle), "{}", p.detail);
    }
    // The refusals left the stored measurements as they were, and no staging files.
    for id in &ids {
        let (status, _, _) = send(&st, get(&format!("/v1/measurements/{id}"))).await;
        assert_eq!(status, StatusCode::OK);
    }
    let staging = st.store.staging_dir();
    let left = std::fs::read_dir(&staging).map(|d| d.count()).unwrap_or(0);
    assert_eq!(left, 0, "staging files left in {}", staging.display());
}

/// The curve editor's save: a Bézier edit of a fitted material becomes a new version
/// whose errors are measured again against the material's measurement; a negative
/// curve, a malformed document and an edit of a stale version are refused, and nothing
/// stored changes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_edited_document_is_checked_and_measured_again() {
    let st = state("edit-doc", |_| {}).await;
    let (_, _, body) = send(&st, upload(text_measurement(0.2))).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (_, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": info.id, "form": "curves", "coeffs": 5}),
        ),
    )
    .await;
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    let job = wait_final(&st, &created.id).await;
    let id = job.material.expect("material");
    let uri = format!("/v1/materials/{id}");
    let (_, _, body) = send(&st, get(&uri)).await;
    let fitted: Material = serde_json::from_slice(&body).expect("material");
    let isf = fitted.document.isf().expect("isf").clone();
    let model = brdf::model::IsfModel::from_material(&isf).expect("model");
    let edited = model.to_bezier().expect("curves have boundary curves");
    let mut doc = edited.to_material(isf.name.clone(), isf.provenance.clone(), [[0.0; 2]; 3]);
    doc.provenance.settings.form = proto::Form::Bezier;
    // Raise the red s-curve's control point: the edit moves away from the data.
    let red = doc.channels[0].bezier.as_mut().expect("bezier");
    red.s_curve.control[1] *= 3.0;
    red.s_curve.control[1] += 0.5;

    let negative = {
        let mut d = doc.clone();
        d.channels[1]
            .bezier
            .as_mut()
            .expect("bezier")
            .r_curve
            .control[1] = -50.0;
        d
    };
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &uri,
            serde_json::json!({"document": negative, "base_version": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let p = problem(&body);
    assert_eq!(p.code, "material.invalid");
    assert!(p.detail.contains("channel g"), "{}", p.detail);

    let mut malformed = serde_json::to_value(&doc).expect("json");
    malformed["channels"][2]["bezier"]["r_curve"]["weight"] = serde_json::json!(-1.0);
    let (status, _, body) = send(
        &st,
        json_req("PATCH", &uri, serde_json::json!({"document": malformed})),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(problem(&body).detail.contains("weight"));

    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &uri,
            serde_json::json!({"document": doc, "base_version": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let saved: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(
        (saved.version, saved.document.form()),
        (2, proto::Form::Bezier)
    );
    assert!(
        saved.report.is_none(),
        "the fit's report described version 1"
    );
    let errors = &saved.document.isf().expect("isf").provenance.errors;
    assert!(
        errors[0].einf > isf.provenance.errors[0].einf * 2.0,
        "red moved away from the data: {} vs {}",
        errors[0].einf,
        isf.provenance.errors[0].einf
    );
    // Green was not edited: its Bézier form renders about as well as a Bézier can, and
    // far better than the edited red (Elog, the error users see). One control point per
    // curve cannot follow every peak, nor the fit's correction over its rational curves:
    // here the fit is at 0.002 (0.016 without its correction), its Bézier form at 0.04,
    // and it was at 0.05 without the correction.
    let (green, green_fit, red) = (
        errors[1].elog.expect("elog measured"),
        isf.provenance.errors[1].elog.expect("elog"),
        errors[0].elog.expect("elog measured"),
    );
    assert!(
        green < 0.05 && green < 0.5 * red,
        "green renders close to its fit: Elog {green} vs {green_fit} (red, edited: {red}; E∞ {} vs {})",
        errors[1].einf,
        isf.provenance.errors[1].einf
    );

    // Version 1 keeps its curves; a second edit based on version 1 is a conflict.
    let (_, _, body) = send(&st, get(&format!("{uri}/versions/1"))).await;
    let v1: Material = serde_json::from_slice(&body).expect("v1");
    assert_eq!(v1.document, fitted.document);
    assert_eq!(v1.form, proto::Form::Curves);
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &uri,
            serde_json::json!({"document": doc, "base_version": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::CONFLICT);
    assert_eq!(problem(&body).code, "material.conflict");
    let (_, _, body) = send(&st, get("/v1/materials?form=bezier")).await;
    let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(list.len(), 1);
    // 7 Bézier numbers per channel, ρ_d in each channel that has a diffuse base, and the
    // coefficients of each channel's correction.
    let bases = doc
        .channels
        .iter()
        .filter(|c| c.bezier.as_ref().is_some_and(|b| b.diffuse_per_sr > 0.0))
        .count() as u32;
    let corrections: u32 = doc
        .channels
        .iter()
        .filter_map(|c| c.correction.as_ref())
        .map(|k| k.coefficients.len() as u32)
        .sum();
    assert_eq!(
        list[0].coefficients,
        21 + bases + corrections,
        "7 Bézier numbers per channel"
    );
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
