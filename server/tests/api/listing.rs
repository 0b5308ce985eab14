//! The library listing speaks Elog (SPEC §10): each summary carries the Elog its fit
//! reported and the measurement's floor, `sort=error` orders by it, and a library
//! stored before the listing recorded it (documents without Elog) lists it after the
//! upgrade, measured once against the measurements.

use super::*;

/// Uploads the GGX text measurement, fits an ISF (curves, 5 coefficients), a GGX and a
/// Lambert model to it; the three materials and the parsed measurement.
async fn three_fits(st: &AppState) -> (Vec<Material>, brdf::Measurement) {
    let bytes = text_measurement(0.2);
    let (_, _, body) = send(st, upload(bytes.clone())).await;
    let info: MeasurementInfo = serde_json::from_slice(&body).expect("info");
    let mut out = Vec::new();
    for request in [
        serde_json::json!({"measurement": info.id, "form": "curves", "coeffs": 5, "name": "isf"}),
        serde_json::json!({"measurement": info.id, "kind": "analytic", "model": "ggx", "name": "ggx"}),
        serde_json::json!({"measurement": info.id, "kind": "analytic", "model": "lambert", "name": "lambert"}),
    ] {
        let job = fit_job(st, request).await;
        assert_eq!(job.state, JobState::Succeeded, "{job:?}");
        let id = job.material.expect("material");
        let (_, _, body) = send(st, get(&format!("/v1/materials/{id}"))).await;
        out.push(serde_json::from_slice(&body).expect("material"));
    }
    let m = server::store::parse_measurement(&bytes).expect("measurement");
    (out, m)
}

/// The Elog of `m`'s document, measured here from the measurement itself: the ISF
/// through its σ(r, s), an analytic model through ρ(l, v).
fn elog_measured_here(material: &Material, m: &brdf::Measurement) -> (f64, f64) {
    let samples = brdf::fidelity::ElogSamples::from_measurement(m);
    let elog = match &material.document {
        proto::MaterialDocument::Isf(d) => {
            samples.elog_of_model(&brdf::model::IsfModel::from_material(d).expect("model"))
        }
        proto::MaterialDocument::Analytic(a) => {
            let terms = brdf::analytic_fit::models_of(a).expect("terms");
            samples
                .elog_of_brdf(&|l, v| {
                    terms.iter().fold([0.0; 3], |acc, t| {
                        let rho = t.eval(l, v);
                        std::array::from_fn(|c| acc[c] + rho[c])
                    })
                })
                .expect("directions")
        }
    };
    (elog.overall, samples.floor().overall)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1e-12)
}

async fn sorted_by_error(st: &AppState) -> Vec<MaterialSummary> {
    let (status, _, body) = send(st, get("/v1/materials?sort=error")).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    serde_json::from_slice(&body).expect("list")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_library_lists_and_sorts_by_the_elog_each_fit_reported() {
    let st = state("listing", |_| {}).await;
    let (materials, m) = three_fits(&st).await;
    let list = sorted_by_error(&st).await;
    assert_eq!(list.len(), 3);
    for material in &materials {
        let row = list.iter().find(|s| s.id == material.id).expect("listed");
        let elog = row.elog.expect("an Elog");
        let floor = row.elog_floor.expect("a floor");
        // What the fit reported: the ISF's report, the analytic document's channels.
        let reported = match (&material.report, &material.document) {
            (Some(report), _) => report.elog.expect("the report's Elog"),
            (None, doc) => doc.elog().0.expect("the document's Elog"),
        };
        assert!(close(elog, reported), "{}: {elog} vs {reported}", row.name);
        if let Some(report) = &material.report {
            assert!(
                close(floor, report.elog_floor.expect("floor")),
                "{}",
                row.name
            );
        }
        // And what the measurement says, computed here.
        let (here, floor_here) = elog_measured_here(material, &m);
        assert!(
            close(elog, here),
            "{}: {elog} listed, {here} measured",
            row.name
        );
        assert!(
            close(floor, floor_here),
            "{}: floor {floor} vs {floor_here}",
            row.name
        );
    }
    // Lowest Elog first: the GGX that made the data, then the ISF, then a Lambert
    // that cannot show the highlight at all.
    let elogs: Vec<f64> = list.iter().map(|s| s.elog.expect("elog")).collect();
    assert!(elogs.windows(2).all(|w| w[0] <= w[1]), "{elogs:?}");
    assert_eq!(
        list.last().map(|s| s.name.as_str()),
        Some("lambert"),
        "{list:?}"
    );
    // E∞ stays, as a secondary figure.
    assert!(list.iter().all(|s| s.einf.is_finite() && s.einf >= 0.0));

    // A version that keeps the document keeps its figures; an edited document is
    // measured again, and a revert restores the old figures.
    let isf = list.iter().find(|s| s.name == "isf").expect("isf").clone();
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{}", isf.id),
            serde_json::json!({"description": "described"}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let again = sorted_by_error(&st).await;
    let row = again.iter().find(|s| s.id == isf.id).expect("listed");
    assert_eq!(
        (row.latest_version, row.elog, row.elog_floor),
        (2, isf.elog, isf.elog_floor)
    );
    let material = materials.iter().find(|x| x.id == isf.id).expect("isf");
    // The curve editor's kind of edit: Bézier curves, red's s-curve raised.
    let doc = material.document.isf().expect("isf");
    let model = brdf::model::IsfModel::from_material(doc).expect("model");
    let bezier = model.to_bezier().expect("curves have boundary curves");
    let mut edited = bezier.to_material(doc.name.clone(), doc.provenance.clone(), [[0.0; 2]; 3]);
    edited.provenance.settings.form = proto::Form::Bezier;
    let red = edited.channels[0].bezier.as_mut().expect("bezier");
    red.s_curve.control[1] = red.s_curve.control[1] * 3.0 + 0.5;
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{}", isf.id),
            serde_json::json!({"document": edited, "base_version": 2}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let v3: Material = serde_json::from_slice(&body).expect("v3");
    let (v3_elog, _) = elog_measured_here(&v3, &m);
    let row = sorted_by_error(&st)
        .await
        .into_iter()
        .find(|s| s.id == isf.id)
        .expect("listed");
    assert!(
        close(row.elog.expect("elog"), v3_elog),
        "{row:?} vs {v3_elog}"
    );
    let (status, _, body) = send(
        &st,
        json_req(
            "PATCH",
            &format!("/v1/materials/{}", isf.id),
            serde_json::json!({"revert_to": 1}),
        ),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let row = sorted_by_error(&st)
        .await
        .into_iter()
        .find(|s| s.id == isf.id)
        .expect("listed");
    assert_eq!((row.latest_version, row.elog), (4, isf.elog));
}

/// Removes what the change added: the `listing` column (and its migration's record),
/// and every Elog the documents record, as documents stored before Elog had none.
async fn as_before_the_change(db: &std::path::Path) {
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
        .await
        .expect("db");
    let rows = sqlx::query_as::<_, (String, i64, String)>(
        "SELECT material_id, version, document FROM material_versions",
    )
    .fetch_all(&pool)
    .await
    .expect("versions");
    for (id, version, document) in rows {
        let mut doc: serde_json::Value = serde_json::from_str(&document).expect("json");
        for e in doc["provenance"]["errors"].as_array_mut().expect("errors") {
            let e = e.as_object_mut().expect("channel");
            e.remove("elog");
            e.remove("elog_floor");
        }
        sqlx::query("UPDATE material_versions SET document = $1, report = NULL WHERE material_id = $2 AND version = $3")
            .bind(doc.to_string())
            .bind(&id)
            .bind(version)
            .execute(&pool)
            .await
            .expect("update");
    }
    sqlx::query("ALTER TABLE material_versions DROP COLUMN listing")
        .execute(&pool)
        .await
        .expect("drop the column");
    sqlx::query("DELETE FROM _sqlx_migrations WHERE description = 'material listing'")
        .execute(&pool)
        .await
        .expect("forget the migration");
    pool.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_library_from_before_the_change_lists_elog_measured_once() {
    let dir = temp_dir("listing-migration");
    let st = server::build(Config::for_tests(dir.clone()))
        .await
        .expect("server");
    let (materials, m) = three_fits(&st).await;
    drop(st);
    as_before_the_change(&dir.join("specula.db")).await;

    let st = server::build(Config::for_tests(dir.clone()))
        .await
        .expect("the upgraded server");
    // The listing answers at once (E∞ from the documents); Elog follows, measured in
    // the background against each measurement.
    let first = sorted_by_error(&st).await;
    assert_eq!(first.len(), 3, "{first:?}");
    let mut list = first;
    for _ in 0..600 {
        if list.iter().all(|s| s.elog.is_some()) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        list = sorted_by_error(&st).await;
    }
    for material in &materials {
        let row = list.iter().find(|s| s.id == material.id).expect("listed");
        let (here, floor_here) = elog_measured_here(material, &m);
        let (elog, floor) = (row.elog.expect("an Elog"), row.elog_floor.expect("a floor"));
        assert!(close(elog, here), "{}: {elog} vs {here}", row.name);
        assert!(
            close(floor, floor_here),
            "{}: {floor} vs {floor_here}",
            row.name
        );
        assert_eq!(
            row.latest_version, 1,
            "the library's versions are as they were"
        );
    }
    let elogs: Vec<f64> = list.iter().map(|s| s.elog.expect("elog")).collect();
    assert!(elogs.windows(2).all(|w| w[0] <= w[1]), "{elogs:?}");
    // Measured once: nothing is left to measure on the next start.
    assert!(st.store.elog_pending().await.expect("pending").is_empty());
}
