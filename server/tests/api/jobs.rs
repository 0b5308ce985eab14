//! Fit jobs: the lifecycle to a versioned material, events, cancellation, the queue
//! limit and requeue after a restart.

use super::*;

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
    // A write drops every cached version of the material: version 1, read above when
    // the latest was 2, now says 3.
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{material_id}/versions/1"))).await;
    assert_eq!(
        serde_json::from_slice::<Material>(&body)
            .expect("v1")
            .latest_version,
        3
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
        let store = SqlStore::open(&dir).await.expect("store");
        let bytes = text_measurement(0.25);
        let staged = store.staging_dir().join("x");
        std::fs::write(&staged, &bytes).expect("stage");
        let id = brdf::fit::Source::of_bytes(&bytes, "", None).sha256;
        let info = MeasurementInfo {
            id: id.clone().into(),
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
        let request = proto::FitRequest::Isf(proto::IsfFitRequest {
            common: proto::FitCommon {
                measurement: id.into(),
                ..Default::default()
            },
            coeffs: Some(5),
            ..Default::default()
        });
        store.create_job(request, None).await.expect("job");
        let running = store
            .claim_job("a-dead-server", 60_000)
            .await
            .expect("claim")
            .expect("a job");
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

/// A material fitted from an RGL file by an import before v2 (which took fr·cos θ_o
/// for fr) is listed as stale, and one refit makes its corrected next version, with a
/// note, keeping its name; a refit takes only a material fitted from the same
/// measurement, and no name.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_material_from_a_stale_rgl_import_is_flagged_and_refitted_as_its_next_version() {
    let st = state("refit", |_| {}).await;
    let rgl = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared/data/paper_white_rgb.bsdf"),
    )
    .expect("../shared/data/paper_white_rgb.bsdf");
    let (status, _, body) = send(&st, upload(rgl)).await;
    assert!(status.is_success(), "{}", String::from_utf8_lossy(&body));
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let lambert =
        serde_json::json!({"measurement": info.id, "kind": "analytic", "model": "lambert"});
    let current = fit_job(&st, lambert.clone())
        .await
        .material
        .expect("material");
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{current}"))).await;
    let fresh: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!(
        fresh.stale_import, None,
        "a fit on today's import is current"
    );
    let (format, conversion) = fresh.document.source();
    assert_eq!(format, "rgl_bsdf");
    assert!(
        conversion.is_some_and(|c| c.starts_with("rgl import v2:")),
        "{conversion:?}"
    );

    // What a fit of this file stored before the fix: the same document with the old
    // import's note.
    let mut old_document = fresh.document.clone();
    if let proto::MaterialDocument::Analytic(a) = &mut old_document {
        a.provenance.conversion = Some(
            "RGL tensor evaluated as EPFL's powitacq_rgb at every MERL bin; θ beyond 85° unmeasured"
                .into(),
        );
    }
    let old = st
        .store
        .create_material(server::store::NewMaterial {
            name: "paper, fitted in 2025".into(),
            description: "kept".into(),
            tags: vec!["paper".into()],
            measurement: Some(info.id.clone().into()),
            document: old_document,
            report: None,
            team: None,
            finishes: None,
            refit_of: None,
            note: String::new(),
        })
        .await
        .expect("an old material");
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{}", old.id))).await;
    let read: Material = serde_json::from_slice(&body).expect("material");
    assert!(
        read.stale_import
            .as_deref()
            .is_some_and(|w| w.contains("refit")),
        "{:?}",
        read.stale_import
    );
    let (_, _, body) = send(&st, get("/v1/materials?stale=true")).await;
    let stale: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(
        stale.iter().map(|m| m.id.as_str()).collect::<Vec<_>>(),
        [old.id.as_str()]
    );
    let (_, _, body) = send(&st, get("/v1/materials")).await;
    let all: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert_eq!(all.len(), 2);

    // Refused: a name (a refit keeps it), another measurement, an unknown material.
    let mut named = lambert.clone();
    named["refit"] = old.id.to_string().into();
    named["name"] = "renamed".into();
    let (status, _, _) = send(&st, json_req("POST", "/v1/fits", named)).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let (_, _, body) = send(&st, upload(text_measurement(0.2))).await;
    let other: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let (status, _, body) = send(
        &st,
        json_req(
            "POST",
            "/v1/fits",
            serde_json::json!({"measurement": other.id, "kind": "analytic", "model": "lambert", "refit": old.id}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(
        problem(&body).detail.contains("fitted from measurement"),
        "{}",
        problem(&body).detail
    );
    let mut unknown = lambert.clone();
    unknown["refit"] = "no-such-material".into();
    let (status, _, _) = send(&st, json_req("POST", "/v1/fits", unknown)).await;
    assert_eq!(status, StatusCode::NOT_FOUND);

    // The refit: the next version of the same material, corrected, with a note.
    let mut refit = lambert;
    refit["refit"] = old.id.to_string().into();
    let job = fit_job(&st, refit).await;
    assert_eq!(job.state, JobState::Succeeded, "{job:?}");
    assert_eq!(job.material.as_deref(), Some(old.id.as_str()));
    // Read through the body cache, which held version 1.
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{}", old.id))).await;
    let refitted: Material = serde_json::from_slice(&body).expect("material");
    assert_eq!((refitted.version, refitted.latest_version), (2, 2));
    assert_eq!(refitted.stale_import, None);
    assert_eq!(refitted.name, "paper, fitted in 2025");
    assert_eq!(refitted.description, "kept");
    assert_eq!(refitted.tags, ["paper"]);
    assert!(
        refitted
            .note
            .starts_with("refit from its measurement (rgl import v2:"),
        "{}",
        refitted.note
    );
    // The same fit of the same data as the fresh material's.
    match (&refitted.document, &fresh.document) {
        (proto::MaterialDocument::Analytic(a), proto::MaterialDocument::Analytic(b)) => {
            assert_eq!(a.lobes, b.lobes);
            assert_eq!(a.name.as_deref(), Some("paper, fitted in 2025"));
        }
        other => panic!("analytic documents expected: {other:?}"),
    }
    let (_, _, body) = send(&st, get(&format!("/v1/materials/{}/versions/1", old.id))).await;
    let first: Material = serde_json::from_slice(&body).expect("version 1");
    assert!(
        first.stale_import.is_some(),
        "version 1 stays as it was, flagged"
    );
    let (_, _, body) = send(&st, get("/v1/materials?stale=true")).await;
    let stale: Vec<MaterialSummary> = serde_json::from_slice(&body).expect("list");
    assert!(stale.is_empty(), "{stale:?}");
}
