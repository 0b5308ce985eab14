//! The library listing at scale: `Store::materials` (what `GET /v1/materials?sort=error`
//! answers) over a library of copies of one real fit, read from the per-version
//! `listing` column, against the same rows with the column emptied, where the listing
//! parses every document and report as it did before the column existed; measured side
//! by side in one run. Then what the upgrade costs: filling the column when the store
//! opens, and measuring one Elog a document lacks. `cargo bench -p specula-server
//! --bench listing`.

use std::time::{Duration, Instant};

use server::store::{MaterialQuery, NewMaterial, SqlStore, Store};

#[path = "../tests/common/mod.rs"]
mod common;

/// Materials in the benchmark's library.
const MATERIALS: usize = 2000;
/// Listings timed per variant (the median is reported).
const ROUNDS: usize = 11;

/// The median of `ROUNDS` listings (after one untimed), and how many materials each
/// listed.
async fn time_listing(store: &dyn Store) -> (Duration, usize) {
    let list = || {
        store.materials(MaterialQuery {
            sort: Some("error".into()),
            ..MaterialQuery::default()
        })
    };
    let n = list().await.expect("list").len();
    let mut times = Vec::new();
    for _ in 0..ROUNDS {
        let start = Instant::now();
        list().await.expect("list");
        times.push(start.elapsed());
    }
    times.sort();
    (times[times.len() / 2], n)
}

fn main() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let state = common::state("bench-listing", |_| {}).await;
        let dir = state.config.data_dir.clone();
        // One real fit (the default ISF fit of a scattered measurement).
        let bytes = common::text_measurement(0.2);
        let (_, _, body) = common::send(&state, common::upload(bytes.clone())).await;
        let info: proto::MeasurementInfo = serde_json::from_slice(&body).expect("info");
        let job = common::fit_job(&state, serde_json::json!({"measurement": info.id})).await;
        let material = job.material.expect("the fit made a material");
        let fitted = state
            .store
            .material(&material, None)
            .await
            .expect("read")
            .expect("material");
        let document_bytes = serde_json::to_vec(&fitted.document).expect("json").len()
            + serde_json::to_vec(&fitted.report).expect("json").len();
        for i in 1..MATERIALS {
            state
                .store
                .create_material(NewMaterial {
                    name: format!("copy {i}"),
                    description: String::new(),
                    tags: vec!["bench".into()],
                    measurement: fitted.measurement.as_ref().map(|m| m.to_string()),
                    document: fitted.document.clone(),
                    report: fitted.report.clone(),
                    team: None,
                    finishes: None,
                    refit_of: None,
                    note: String::new(),
                })
                .await
                .expect("copy");
        }

        let (with_column, n) = time_listing(&*state.store).await;
        let db = dir.join("specula.db");
        let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
            .await
            .expect("db");
        sqlx::query("UPDATE material_versions SET listing = NULL")
            .execute(&pool)
            .await
            .expect("empty the column");
        let (parsing, _) = time_listing(&*state.store).await;
        let start = Instant::now();
        let reopened = SqlStore::open(&dir).await.expect("reopen");
        let fill = start.elapsed();
        let (after_fill, _) = time_listing(&reopened).await;

        let m = server::store::parse_measurement(&bytes).expect("measurement");
        let start = Instant::now();
        let mut doc = fitted.document.clone();
        brdf::fit::remeasure(&mut doc, &m).expect("remeasure");
        let remeasure = start.elapsed();

        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        println!(
            "library: {n} materials, each a copy of one real fit ({} coefficients, {document_bytes} bytes of document and report)",
            fitted.report.as_ref().map_or(0, |r| r.coefficients)
        );
        println!();
        println!("| what | median of {ROUNDS} | per material |");
        println!("|---|---|---|");
        for (what, d) in [
            ("listing, from the listing column", with_column),
            ("listing, parsing each document (no column: as before)", parsing),
            ("listing, after the column is filled at open", after_fill),
        ] {
            println!(
                "| {what} | {:.1} ms | {:.1} µs |",
                ms(d),
                ms(d) * 1e3 / n as f64
            );
        }
        println!(
            "| ratio, parsing / column | {:.1}x | |",
            parsing.as_secs_f64() / with_column.as_secs_f64()
        );
        println!("| upgrade: open + fill {n} listings | {:.0} ms | {:.2} ms |", ms(fill), ms(fill) / n as f64);
        println!(
            "| upgrade: one Elog measured against its measurement (20,000 samples) | {:.0} ms | |",
            ms(remeasure)
        );
        pool.close().await;
        let _ = std::fs::remove_dir_all(&dir);
    });
    std::process::exit(0);
}
