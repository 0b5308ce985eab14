//! One suite for every store backend: the embedded SQLite file with blobs in a
//! directory, and PostgreSQL with blobs in an S3-compatible object store. Each test runs
//! on SQLite + files, and on a fresh PostgreSQL database when
//! `SPECULA_TEST_POSTGRES_URL` names a server (an admin URL such as
//! `postgres://postgres@127.0.0.1:5433/postgres`), with its blobs under a fresh prefix
//! of `SPECULA_TEST_S3_URL` (`s3://BUCKET`, endpoint and credentials in the AWS
//! variables) when that is set; the test command starts both servers. With
//! `SPECULA_REQUIRE_POSTGRES=1` (`SPECULA_REQUIRE_S3=1`) a missing URL fails instead of
//! skipping that backend.

use std::collections::HashSet;
use std::sync::Arc;
use std::time::Duration;

use proto::{FitRequest, JobEvent, JobProgress, JobState, MaterialPatch, MeasurementInfo};
use server::store::{HeldJob, NewMaterial, SqlStore, Store, TeamStore as _, TokenAccess};

#[path = "common/mod.rs"]
mod common;
use common::{fresh_blob_url, fresh_database, postgres_url, temp_dir, text_measurement};

/// The backends to run a test on: SQLite + files always, PostgreSQL + S3 when
/// configured (PostgreSQL + files when only PostgreSQL is).
async fn backends(name: &str) -> Vec<(&'static str, Arc<SqlStore>)> {
    let sqlite = SqlStore::open(&temp_dir(name)).await.expect("sqlite store");
    let mut out = vec![("sqlite+file", Arc::new(sqlite))];
    if let Some(admin_url) = postgres_url() {
        let url = fresh_database(&admin_url, name).await;
        let blobs = fresh_blob_url(name);
        let pg = SqlStore::connect(Some(&url), blobs.as_deref(), &temp_dir(name))
            .await
            .expect("postgres store");
        let label = if blobs.is_some() {
            "postgres+s3"
        } else {
            "postgres+file"
        };
        out.push((label, Arc::new(pg)));
    }
    out
}

/// A stored measurement (the text format's bytes), as the upload handler leaves it.
async fn put_measurement(store: &SqlStore, team: Option<&str>) -> MeasurementInfo {
    let bytes = text_measurement(0.3);
    let staged = store
        .staging_dir()
        .join(format!("t-{}", server::store::new_id()));
    std::fs::write(&staged, &bytes).expect("stage");
    let info = MeasurementInfo {
        id: brdf::fit::Source::of_bytes(&bytes, "", None).sha256.into(),
        format: "text_samples".into(),
        name: Some("paint".into()),
        bytes: bytes.len() as u64,
        summary: proto::MeasurementSummary {
            samples: 20000,
            valid: [20000; 3],
            brdf_max: [1.0; 3],
        },
        created_ms: 7,
    };
    let (record, _) = store
        .put_measurement(info, &staged, team.map(str::to_string))
        .await
        .expect("put");
    record
}

fn fit_request(measurement: &str) -> FitRequest {
    FitRequest::Isf(proto::IsfFitRequest {
        common: proto::FitCommon {
            measurement: measurement.into(),
            ..Default::default()
        },
        coeffs: Some(5),
        ..Default::default()
    })
}

/// A queued job of a fresh measurement, claimed by `worker` for `lease_ms` when given.
async fn job_on(store: &SqlStore, claim: Option<(&str, i64)>) -> proto::Job {
    let m = put_measurement(store, None).await;
    let job = store
        .create_job(fit_request(&m.id), None)
        .await
        .expect("job");
    let Some((worker, lease_ms)) = claim else {
        return job;
    };
    let claimed = store
        .claim_job(worker, lease_ms)
        .await
        .expect("claim")
        .expect("the queued job");
    assert_eq!(claimed.id, job.id);
    claimed
}

/// A small analytic material document (a Lambert fit of the test measurement).
fn document() -> proto::MaterialDocument {
    let bytes = text_measurement(0.3);
    let m = brdf::Measurement::read(bytes.as_slice()).expect("measurement");
    let options = brdf::analytic_fit::AnalyticFitOptions {
        model: brdf::analytic_fit::ModelKind::parse("lambert").expect("model"),
        ..Default::default()
    };
    let fit = brdf::analytic_fit::fit_analytic(&m, &options).expect("fit");
    let source = brdf::fit::Source::of_bytes(&bytes, "text_samples", None);
    fit.material(Some("lambert".into()), &source, &options)
        .expect("document")
        .into()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measurements_are_stored_once_per_hash_and_recorded_per_team() {
    for (backend, store) in backends("measurements").await {
        let team = store.create_team("lab").await.expect("team");
        let first = put_measurement(&store, None).await;
        let bytes = text_measurement(0.3);
        let staged = store.staging_dir().join("again");
        std::fs::write(&staged, &bytes).expect("stage");
        let (again, inserted) = store
            .put_measurement(first.clone(), &staged, None)
            .await
            .expect("put again");
        assert!(
            !inserted,
            "{backend}: the same team's second upload is a no-op"
        );
        assert_eq!(again, first, "{backend}");
        assert!(
            !staged.exists(),
            "{backend}: the duplicate's staged file is removed"
        );
        let theirs = put_measurement(&store, Some(&team.id)).await;
        assert_eq!(theirs.id, first.id, "{backend}");
        assert_eq!(
            store.measurement_bytes(&first.id).await.expect("blob"),
            bytes,
            "{backend}"
        );
        let seen = store
            .measurement(&first.id, Some(team.id.clone()))
            .await
            .expect("read");
        assert_eq!(seen.map(|m| m.summary.samples), Some(20000), "{backend}");
        assert!(
            store
                .measurement("0".repeat(64).as_str(), None)
                .await
                .expect("read")
                .is_none(),
            "{backend}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_claimed_job_is_held_by_its_heartbeat_and_cancelled_through_it() {
    for (backend, store) in backends("lease").await {
        let job = job_on(&store, None).await;
        assert_eq!(store.queued_jobs().await.expect("count"), 1, "{backend}");
        let claimed = store
            .claim_job("w-a", 60_000)
            .await
            .expect("claim")
            .expect("the queued job");
        assert_eq!(claimed.id, job.id, "{backend}");
        assert_eq!(claimed.state, JobState::Running, "{backend}");
        assert_eq!(claimed.worker.as_deref(), Some("w-a"), "{backend}");
        assert!(
            store
                .claim_job("w-b", 60_000)
                .await
                .expect("claim")
                .is_none(),
            "{backend}: a held job is not claimed twice"
        );
        let progress = JobProgress {
            iterations: 3,
            ..Default::default()
        };
        let event = JobEvent::State {
            state: JobState::Running,
            material: None,
            error: None,
        };
        let beat = store
            .heartbeat(&job.id, "w-a", progress, Some(event.clone()), 60_000)
            .await
            .expect("beat");
        assert_eq!(beat, Some(false), "{backend}");
        assert_eq!(
            store
                .heartbeat(&job.id, "w-b", progress, None, 60_000)
                .await
                .expect("beat"),
            None,
            "{backend}: only the holder beats"
        );
        let changed = store.jobs_changed_since(0).await.expect("changed");
        let (seen, last) = changed
            .iter()
            .find(|(j, _)| j.id == job.id)
            .expect("the job changed");
        assert_eq!(seen.progress.iterations, 3, "{backend}");
        assert_eq!(last.as_ref(), Some(&event), "{backend}");
        assert!(
            store.request_cancel(&job.id).await.expect("cancel"),
            "{backend}"
        );
        assert_eq!(
            store
                .heartbeat(&job.id, "w-a", progress, None, 60_000)
                .await
                .expect("beat"),
            Some(true),
            "{backend}: the cancel reaches the worker"
        );
        assert!(
            store
                .finish_job(
                    &job.id,
                    JobState::Cancelled,
                    None,
                    Some("asked".into()),
                    Some("w-a"),
                )
                .await
                .expect("finish"),
            "{backend}"
        );
        assert_eq!(
            store
                .heartbeat(&job.id, "w-a", progress, None, 60_000)
                .await
                .expect("beat"),
            None,
            "{backend}: a finished job has no holder"
        );
        assert!(
            !store.request_cancel(&job.id).await.expect("cancel"),
            "{backend}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_whose_lease_ran_out_is_claimed_by_another_worker() {
    for (backend, store) in backends("expiry").await {
        // Leases are on the store's clock (the database server's on PostgreSQL), which
        // on this one machine agrees with the process's.
        let skew_ms = store.clock_ms().await.expect("clock") - server::store::now_ms();
        assert!(skew_ms.abs() < 1_000, "{backend}: {skew_ms} ms");
        let job = job_on(&store, Some(("w-dead", 50))).await;
        tokio::time::sleep(Duration::from_millis(120)).await;
        let taken = store
            .claim_job("w-live", 60_000)
            .await
            .expect("claim")
            .expect("the expired job");
        assert_eq!(taken.id, job.id, "{backend}");
        assert_eq!(taken.worker.as_deref(), Some("w-live"), "{backend}");
        assert_eq!(
            store
                .heartbeat(&job.id, "w-dead", JobProgress::default(), None, 50)
                .await
                .expect("beat"),
            None,
            "{backend}: the dead worker's late heartbeat finds the job gone"
        );
        // The dead worker's late result stores nothing and ends nothing: the job is
        // the live worker's, whose material and success are one transaction.
        let materials = store.material_count().await.expect("count");
        let late = |worker: &str| NewMaterial {
            name: format!("by {worker}"),
            description: String::new(),
            tags: Vec::new(),
            measurement: Some(job.measurement.clone().into()),
            document: document(),
            report: None,
            team: None,
            finishes: Some(HeldJob {
                job: job.id.clone().into(),
                worker: worker.to_string(),
            }),
            refit_of: None,
            note: String::new(),
        };
        let err = store
            .create_material(late("w-dead"))
            .await
            .expect_err("a lost lease stores no material");
        assert!(
            matches!(err, server::store::StoreError::LeaseLost { .. }),
            "{backend}: {err}"
        );
        assert_eq!(store.material_count().await.expect("count"), materials);
        assert!(
            !store
                .finish_job(
                    &job.id,
                    JobState::Failed,
                    None,
                    Some("late".into()),
                    Some("w-dead")
                )
                .await
                .expect("finish"),
            "{backend}: a lost lease ends nothing"
        );
        let stored = store
            .create_material(late("w-live"))
            .await
            .expect("the holder stores its material");
        let done = store.job(&job.id).await.expect("read").expect("job");
        assert_eq!(done.state, JobState::Succeeded, "{backend}");
        assert_eq!(
            done.material.as_deref(),
            Some(stored.id.as_str()),
            "{backend}"
        );
        assert_eq!(store.material_count().await.expect("count"), materials + 1);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_claims_take_each_job_exactly_once() {
    for (backend, store) in backends("claims").await {
        let m = put_measurement(&store, None).await;
        let mut ids = HashSet::new();
        for _ in 0..12 {
            ids.insert(
                store
                    .create_job(fit_request(&m.id), None)
                    .await
                    .expect("job")
                    .id,
            );
        }
        let mut claimers = Vec::new();
        for w in 0..4 {
            let store = Arc::clone(&store);
            claimers.push(tokio::spawn(async move {
                let mut got = Vec::new();
                while let Some(job) = store
                    .claim_job(&format!("w-{w}"), 60_000)
                    .await
                    .expect("claim")
                {
                    got.push(job.id);
                }
                got
            }));
        }
        let mut claimed = Vec::new();
        for c in claimers {
            claimed.extend(c.await.expect("claimer"));
        }
        assert_eq!(claimed.len(), 12, "{backend}: {claimed:?}");
        assert_eq!(
            claimed.into_iter().collect::<HashSet<_>>(),
            ids,
            "{backend}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_embedded_restart_requeues_running_jobs() {
    for (backend, store) in backends("requeue").await {
        let job = job_on(&store, Some(("w", 60_000))).await;
        assert_eq!(
            store.requeue_running().await.expect("requeue"),
            1,
            "{backend}"
        );
        let back = store.job(&job.id).await.expect("read").expect("job");
        assert_eq!(back.state, JobState::Queued, "{backend}");
        assert_eq!(back.worker, None, "{backend}");
        assert_eq!(store.is_shared(), backend.starts_with("postgres"));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn materials_keep_every_version_and_refuse_a_stale_edit() {
    let document = document();
    for (backend, store) in backends("materials").await {
        let m = put_measurement(&store, None).await;
        let created = store
            .create_material(NewMaterial {
                name: "blue paint".into(),
                description: "satin".into(),
                tags: vec!["paint".into()],
                measurement: Some(m.id.clone().into()),
                document: document.clone(),
                report: None,
                team: None,
                finishes: None,
                refit_of: None,
                note: String::new(),
            })
            .await
            .expect("create");
        assert_eq!(
            (created.version, created.latest_version),
            (1, 1),
            "{backend}"
        );
        let renamed = store
            .patch_material(
                &created.id,
                MaterialPatch {
                    name: Some("navy paint".into()),
                    shared: Some(true),
                    note: Some("darker".into()),
                    ..Default::default()
                },
            )
            .await
            .expect("patch")
            .expect("material");
        assert_eq!(renamed.version, 2, "{backend}");
        assert!(renamed.shared, "{backend}");
        assert_eq!(renamed.note, "darker", "{backend}");
        let stale = store
            .patch_material(
                &created.id,
                MaterialPatch {
                    document: Some(document.clone()),
                    base_version: Some(1),
                    ..Default::default()
                },
            )
            .await
            .expect("patch");
        assert!(stale.is_none(), "{backend}: an edit of version 1 loses");
        let first = store
            .material(&created.id, Some(1))
            .await
            .expect("read")
            .expect("v1");
        assert_eq!(
            (first.name.as_str(), first.latest_version),
            ("blue paint", 2),
            "{backend}"
        );
        let list = store
            .materials(server::store::MaterialQuery {
                text: Some("NAVY".into()),
                tag: Some("paint".into()),
                ..Default::default()
            })
            .await
            .expect("list");
        assert_eq!(list.len(), 1, "{backend}");
        assert_eq!(list[0].latest_version, 2, "{backend}");
        assert_eq!(store.material_count().await.expect("count"), 1, "{backend}");
        // Archived: a version like any change, out of the list, listed on request.
        let archived = store
            .patch_material(
                &created.id,
                MaterialPatch {
                    archived: Some(true),
                    ..Default::default()
                },
            )
            .await
            .expect("patch")
            .expect("material");
        assert!(archived.archived && archived.version == 3, "{backend}");
        let listed = |archived: bool| {
            store.materials(server::store::MaterialQuery {
                archived,
                ..Default::default()
            })
        };
        assert!(listed(false).await.expect("list").is_empty(), "{backend}");
        let shelf = listed(true).await.expect("list");
        assert_eq!(shelf.len(), 1, "{backend}");
        assert!(shelf[0].archived, "{backend}");
        let read = store.material(&created.id, None).await.expect("read");
        assert!(
            read.is_some_and(|m| m.archived),
            "{backend}: still read by id"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn highlights_move_by_compare_and_set_and_teams_see_their_own() {
    for (backend, store) in backends("highlights").await {
        let a = store.create_team("a").await.expect("team");
        let shape = brdf::highlight_asset::preset("clover", 16).expect("preset");
        let asset = brdf::highlight_asset::to_asset(&shape, Some("glint".into())).expect("asset");
        let first = server::store::NewHighlightVersion {
            name: "glint".into(),
            tags: vec![],
            base_version: 0,
            edits: vec![],
            asset,
            shared: None,
            archived: None,
            note: String::new(),
        };
        let h = store
            .create_highlight(first.clone(), Some(a.id.clone()))
            .await
            .expect("create");
        assert!(!h.shared, "{backend}");
        let next = server::store::NewHighlightVersion {
            base_version: 1,
            shared: Some(true),
            archived: None,
            ..first.clone()
        };
        let v2 = store
            .add_highlight_version(&h.id, 1, next.clone())
            .await
            .expect("add")
            .expect("v2");
        assert_eq!((v2.version, v2.shared), (2, true), "{backend}");
        assert!(
            store
                .add_highlight_version(&h.id, 1, next)
                .await
                .expect("add")
                .is_none(),
            "{backend}: a second edit of version 1 loses"
        );
        let seen = store
            .highlights(Some("other".into()), false)
            .await
            .expect("list");
        assert_eq!(seen.len(), 1, "{backend}: shared, so every team sees it");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tokens_grant_their_access_and_are_revoked_by_id() {
    for (backend, store) in backends("tokens").await {
        let team = store.create_team("lab").await.expect("team");
        assert!(
            store.team_by_name("lab").await.expect("read").is_some(),
            "{backend}"
        );
        let token = store
            .create_token(&team.id, TokenAccess::ReadOnly)
            .await
            .expect("token");
        let grant = store
            .token_grant(&token)
            .await
            .expect("grant")
            .expect("valid");
        assert_eq!(grant.access, TokenAccess::ReadOnly, "{backend}");
        let listed = store.tokens().await.expect("list");
        assert_eq!(listed.len(), 1, "{backend}");
        assert_eq!(
            store.revoke_token(&listed[0].id).await.expect("revoke"),
            1,
            "{backend}"
        );
        assert!(
            store.token_grant(&token).await.expect("grant").is_none(),
            "{backend}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn opening_a_store_leaves_staged_uploads_alone_until_the_server_clears_them() {
    let dir = temp_dir("staging");
    let server = SqlStore::open(&dir).await.expect("store");
    let staged = server.staging_dir().join("upload-in-flight");
    std::fs::write(&staged, b"half an upload").expect("stage");
    // A worker process opening the same directory must not delete it.
    let _worker = SqlStore::open(&dir).await.expect("second store");
    assert!(
        staged.exists(),
        "a second process's open deleted an upload in flight"
    );
    assert_eq!(server.remove_staging_leftovers().expect("clean"), 1);
    assert!(!staged.exists());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn blobs_are_shared_by_every_process_on_the_store_and_ids_name_only_blobs() {
    for (backend, store) in backends("blobs").await {
        let info = put_measurement(&store, None).await;
        // A worker process opens the same database and blob store from elsewhere: it
        // reads the upload and the render cache the first process wrote.
        let database = store.database_url().to_string();
        let worker = SqlStore::connect(
            Some(&database),
            Some(store.blob_url()),
            &temp_dir("blobs-worker"),
        )
        .await
        .expect("second store");
        assert_eq!(
            worker.measurement_bytes(&info.id).await.expect("bytes"),
            text_measurement(0.3),
            "{backend}"
        );
        let cache = store.render_cache();
        let theirs = worker.render_cache();
        assert!(!theirs.contains("k1.png").await, "{backend}");
        assert_eq!(theirs.get("k1.png").await, None, "{backend}");
        cache
            .put("k1.png", b"png bytes".to_vec())
            .await
            .expect("cache put");
        assert!(theirs.contains("k1.png").await, "{backend}");
        assert_eq!(
            theirs.get("k1.png").await.as_deref(),
            Some(&b"png bytes"[..]),
            "{backend}"
        );
        // A missing blob is an error naming it; an id that is not a hash names nothing.
        let missing = "ab".repeat(32);
        let err = worker
            .measurement_bytes(&missing)
            .await
            .expect_err("missing blob")
            .to_string();
        assert!(err.contains(&missing), "{backend}: {err}");
        let err = store
            .measurement_bytes("../specula.db")
            .await
            .expect_err("path")
            .to_string();
        assert!(err.contains("not a hex content hash"), "{backend}: {err}");
    }
}

/// A refit's result is the next version of the material it replaces, on both backends:
/// name, description and tags kept, the note on the version, the job finished with
/// that material in the same transaction; a lost lease stores nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refit_is_the_next_version_and_finishes_its_job() {
    for (backend, store) in backends("refit").await {
        let m = put_measurement(&store, None).await;
        let first = store
            .create_material(NewMaterial {
                name: "paper".into(),
                description: "A4".into(),
                tags: vec!["rgl".into()],
                measurement: Some(m.id.clone().into()),
                document: document(),
                report: None,
                team: None,
                finishes: None,
                refit_of: None,
                note: String::new(),
            })
            .await
            .expect("create");
        let job = job_on(&store, Some(("w-refit", 60_000))).await;
        let refit = |worker: &str| NewMaterial {
            name: "ignored: a refit keeps the name".into(),
            description: String::new(),
            tags: Vec::new(),
            measurement: Some(m.id.clone().into()),
            document: document(),
            report: None,
            team: None,
            finishes: Some(HeldJob {
                job: job.id.clone().into(),
                worker: worker.to_string(),
            }),
            refit_of: Some(first.id.clone().into()),
            note: "refit from its measurement".into(),
        };
        let err = store
            .create_material(refit("w-other"))
            .await
            .expect_err("another worker's lease");
        assert!(
            matches!(err, server::store::StoreError::LeaseLost { .. }),
            "{backend}: {err}"
        );
        let unchanged = store.material(&first.id, None).await.expect("read");
        assert_eq!(unchanged.map(|m| m.latest_version), Some(1), "{backend}");
        let next = store
            .create_material(refit("w-refit"))
            .await
            .expect("refit");
        assert_eq!(
            (next.id.as_str(), next.version),
            (first.id.as_str(), 2),
            "{backend}"
        );
        assert_eq!(
            (
                next.name.as_str(),
                next.description.as_str(),
                next.tags.as_slice()
            ),
            ("paper", "A4", ["rgl".to_string()].as_slice()),
            "{backend}"
        );
        assert_eq!(next.note, "refit from its measurement", "{backend}");
        assert_eq!(store.material_count().await.expect("count"), 1, "{backend}");
        let done = store.job(&job.id).await.expect("job").expect("the job");
        assert_eq!(done.state, JobState::Succeeded, "{backend}");
        assert_eq!(
            done.material.as_deref(),
            Some(first.id.as_str()),
            "{backend}"
        );
    }
}
