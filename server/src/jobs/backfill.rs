//! Elog for materials stored before documents recorded it: once after an upgrade, the
//! server measures each such latest version against its measurement, one at a time in
//! the background (`brdf::fit::remeasure`), and records the figure in the version's
//! listing (`Store::set_elog`), so that the library lists and sorts every material by
//! the same error. The stored document itself is left as it was written.

use std::sync::Arc;

use crate::store::{ElogPending, Store};

/// Measures every version [`Store::elog_pending`] lists; returns how many got an Elog.
pub async fn backfill_elog(store: Arc<dyn Store>) -> u64 {
    let pending = match store.elog_pending().await {
        Ok(p) => p,
        Err(e) => {
            tracing::warn!(error = %e, "listing the materials without Elog failed");
            return 0;
        }
    };
    if pending.is_empty() {
        return 0;
    }
    tracing::info!(
        versions = pending.len(),
        "measuring Elog for materials stored before it was recorded"
    );
    let mut measured = 0;
    for p in pending {
        let elog = match elog_of(&*store, &p).await {
            Ok(elog) => Some(elog),
            Err(e) => {
                tracing::warn!(material = %p.material, version = p.version, error = %e, "this material's Elog cannot be measured");
                None
            }
        };
        measured += u64::from(elog.is_some());
        if let Err(e) = store.set_elog(&p.material, p.version, elog).await {
            tracing::warn!(material = %p.material, error = %e, "recording a measured Elog failed");
        }
    }
    measured
}

/// Elog and the (r, s) floor of `p`'s document against its measurement.
async fn elog_of(store: &dyn Store, p: &ElogPending) -> Result<(f64, f64), String> {
    let m = super::remote_render::read_measurement(store, &p.measurement)
        .await
        .map_err(|e| e.to_string())?;
    let mut doc = p.document.clone();
    let doc = tokio::task::spawn_blocking(move || brdf::fit::remeasure(&mut doc, &m).map(|()| doc))
        .await
        .map_err(|e| e.to_string())?
        .map_err(|e| e.to_string())?;
    match doc.elog() {
        (Some(elog), Some(floor)) => Ok((elog, floor)),
        _ => Err("the measurement has no sample below 80° to compare with".into()),
    }
}
