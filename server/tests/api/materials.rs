//! The library: analytic materials beside ISF ones, teams and sharing, edited documents
//! measured again, and the OpenAPI description.

use super::*;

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
    let job = wait_final_as(&st, &created.id, Some(&a_write)).await;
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

/// The check every `send` makes (#36 L7) can fail: a status no operation declares, or
/// one that only another operation declares, is caught; documented statuses pass;
/// routes the document does not describe are left alone.
#[test]
fn every_observed_status_must_be_declared() {
    let caught = |method: &str, path: &str, status: StatusCode| {
        let (m, p) = (method.to_string(), path.to_string());
        std::panic::catch_unwind(move || assert_declared(&m, &p, status)).is_err()
    };
    assert!(caught("GET", "/healthz", StatusCode::IM_A_TEAPOT));
    assert!(caught("GET", "/v1/jobs", StatusCode::PRECONDITION_FAILED));
    assert!(!caught(
        "PATCH",
        "/v1/materials/abc",
        StatusCode::PRECONDITION_FAILED
    ));
    assert!(!caught(
        "GET",
        "/v1/materials/abc/versions/zz",
        StatusCode::BAD_REQUEST
    ));
    assert!(!caught("GET", "/v1/materials", StatusCode::UNAUTHORIZED));
    assert!(!caught("GET", "/no/such/route", StatusCode::NOT_FOUND));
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

    // The contract is committed in docs/, so that a change to it shows in review; the
    // test command validates that file with openapi-spec-validator (OpenAPI 3.1).
    // `SPECULA_BLESS=1` rewrites it after an intended change.
    let committed_path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/openapi.json");
    let pretty = serde_json::to_string_pretty(&doc).expect("pretty") + "\n";
    if std::env::var_os("SPECULA_BLESS").is_some() {
        std::fs::write(&committed_path, &pretty).expect("write docs/openapi.json");
    }
    let committed = std::fs::read_to_string(&committed_path).unwrap_or_default();
    let committed: serde_json::Value = serde_json::from_str(&committed).unwrap_or_default();
    assert!(
        committed == doc,
        "docs/openapi.json differs from /v1/openapi.json: run the api test with SPECULA_BLESS=1 and review the diff"
    );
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

/// Archiving leaves the library list and nothing else: the material is still read,
/// rendered and exported by id; `?archived=true` lists it; restoring brings it back;
/// both are versions with a note; only the owner may do either.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_archived_material_leaves_the_list_and_stays_readable_by_id() {
    let st = state("archive", |_| {}).await;
    let TwoTeams {
        a_write, b_write, ..
    } = two_teams(&st, "archive-a", "archive-b").await;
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
        serde_json::json!({"measurement": info.id, "form": "curves", "coeffs": 4}),
    );
    let (_, _, body) = send(&st, with_token(fit, &a_write)).await;
    let created: proto::JobCreated = serde_json::from_slice(&body).expect("created");
    let id = wait_final_as(&st, &created.id, Some(&a_write))
        .await
        .material
        .expect("material");
    let listed = |token: String, archived: bool| {
        let st = st.clone();
        async move {
            let uri = if archived {
                "/v1/materials?archived=true"
            } else {
                "/v1/materials"
            };
            let (status, _, body) = send(&st, with_token(get(uri), &token)).await;
            assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
            let list: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
            list.into_iter()
                .map(|m| (m.id, m.archived))
                .collect::<Vec<_>>()
        }
    };
    assert_eq!(listed(a_write.clone(), false).await, [(id.clone(), false)]);
    assert!(listed(a_write.clone(), true).await.is_empty());
    let archive = |archived: bool| {
        json_req(
            "PATCH",
            &format!("/v1/materials/{id}"),
            serde_json::json!({"archived": archived}),
        )
    };

    // Another team may not archive it.
    let (status, _, body) = send(&st, with_token(archive(true), &b_write)).await;
    assert!(
        status == StatusCode::FORBIDDEN || status == StatusCode::NOT_FOUND,
        "{status}: {}",
        String::from_utf8_lossy(&body)
    );
    assert_eq!(listed(a_write.clone(), false).await.len(), 1);

    let (status, _, body) = send(&st, with_token(archive(true), &a_write)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let m: Material = serde_json::from_slice(&body).expect("material");
    assert!(m.archived);
    assert_eq!((m.version, m.note.as_str()), (2, "archived"));
    assert!(
        listed(a_write.clone(), false).await.is_empty(),
        "left the list"
    );
    assert_eq!(listed(a_write.clone(), true).await, [(id.clone(), true)]);
    // Still read, exported and rendered by id.
    for uri in [
        format!("/v1/materials/{id}"),
        format!("/v1/materials/{id}/versions/1"),
        format!("/v1/materials/{id}/code?lang=glsl"),
        format!("/v1/materials/{id}/preview.png?size=16&spp=4"),
    ] {
        let (status, _, body) = send(&st, with_token(get(&uri), &a_write)).await;
        assert_eq!(
            status,
            StatusCode::OK,
            "{uri}: {}",
            String::from_utf8_lossy(&body)
        );
    }

    // Restored with a note of the caller's own.
    let restore = json_req(
        "PATCH",
        &format!("/v1/materials/{id}"),
        serde_json::json!({"archived": false, "note": "back for the spring show"}),
    );
    let (status, _, body) = send(&st, with_token(restore, &a_write)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let m: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(
        (m.archived, m.version, m.note.as_str()),
        (false, 3, "back for the spring show")
    );
    assert_eq!(listed(a_write, false).await, [(id, false)]);
}
