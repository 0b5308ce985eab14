//! The library listing. Each version row carries its listing figures in one small JSON
//! column, `listing` ([`Listing`]: Elog and its floor, E∞, the coefficient count and
//! the measurement's provenance marker), written with the version, so that a listing
//! never parses a document. Rows from before the column existed get theirs from their
//! documents when the store opens; where such a document records no Elog (it predates
//! Elog), the server measures it once against the measurement ([`Store::elog_pending`],
//! `jobs::backfill`).
//!
//! [`Store::elog_pending`]: super::super::Store::elog_pending

use proto::{MaterialDocument, MaterialSummary};
use serde::{Deserialize, Serialize};
use sqlx::Row;
use sqlx::any::AnyRow;

use super::super::{ElogPending, MaterialQuery, StoreResult};
use super::SqlStore;
use super::rows::{corrupt, encode, json};

/// A version's listing figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Listing {
    /// Elog over the three channels (SPEC §10), and the measurement's floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    elog: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    elog_floor: Option<f64>,
    /// Max over channels of E∞: cluster medians for an ISF fit, raw samples for an
    /// analytic one.
    einf: f64,
    coefficients: u32,
    source_format: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    conversion: Option<String>,
    /// The document had no Elog and it was measured afterwards (or found not to be
    /// measurable): not tried again.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    elog_measured: bool,
}

impl Listing {
    /// The figures of `document`, whose fit report (if it has one) gives the
    /// coefficient count.
    fn of(document: &MaterialDocument, report: Option<&proto::FitReport>) -> Listing {
        let (elog, elog_floor) = document.elog();
        let (source_format, conversion) = document.source();
        // ISF: E∞ over cluster medians, as the fit reports it; analytic fits report
        // raw-sample errors only.
        let (einf, coefficients) = match document {
            MaterialDocument::Isf(d) => (
                d.provenance
                    .errors
                    .iter()
                    .map(|e| e.einf)
                    .fold(0.0f64, f64::max),
                report.map_or_else(
                    || {
                        brdf::model::IsfModel::from_material(d).map_or(0, |model| {
                            (0..3).map(|c| model.coefficient_count(c) as u32).sum()
                        })
                    },
                    |r| r.coefficients,
                ),
            ),
            MaterialDocument::Analytic(d) => (document.einf_raw(), d.provenance.parameters),
        };
        Listing {
            elog,
            elog_floor,
            einf,
            coefficients,
            source_format: source_format.to_string(),
            conversion: conversion.map(str::to_string),
            elog_measured: false,
        }
    }
}

/// The `listing` column of a version with `document` and `report`.
pub(super) fn listing_column(
    document: &MaterialDocument,
    report: Option<&proto::FitReport>,
) -> StoreResult<String> {
    encode("material listing", &Listing::of(document, report))
}

/// The `listing` column of a version whose document and report are stored JSON.
pub(super) fn listing_of_stored(document: &str, report: Option<&str>) -> StoreResult<String> {
    let document: MaterialDocument = json("material document", document)?;
    let report: Option<proto::FitReport> =
        report.map(|r| json("material report", r)).transpose()?;
    listing_column(&document, report.as_ref())
}

/// Fills the `listing` of every version written before the column existed, from its
/// document (run when the store opens; a row that cannot be read stays empty and is
/// reported by the listing as undecodable). Returns how many were filled.
pub(super) async fn fill_missing(store: &SqlStore) -> StoreResult<u64> {
    let keys = sqlx::query(
        "SELECT material_id, version FROM material_versions WHERE listing IS NULL ORDER BY material_id, version",
    )
    .fetch_all(&store.pool)
    .await?;
    let mut filled = 0;
    for key in &keys {
        let id: String = key.try_get("material_id")?;
        let version: i64 = key.try_get("version")?;
        let row = sqlx::query(
            "SELECT document, report FROM material_versions WHERE material_id = $1 AND version = $2",
        )
        .bind(&id)
        .bind(version)
        .fetch_one(&store.pool)
        .await?;
        let listing = match listing_of_stored(
            &row.try_get::<String, _>("document")?,
            row.try_get::<Option<String>, _>("report")?.as_deref(),
        ) {
            Ok(listing) => listing,
            Err(e) => {
                tracing::warn!(material = %id, version, error = %e, "a version's listing cannot be computed");
                continue;
            }
        };
        filled += sqlx::query(
            "UPDATE material_versions SET listing = $3 WHERE material_id = $1 AND version = $2 AND listing IS NULL",
        )
        .bind(&id)
        .bind(version)
        .bind(&listing)
        .execute(&store.pool)
        .await?
        .rows_affected();
    }
    if filled > 0 {
        tracing::info!(
            versions = filled,
            "listing figures filled in from the documents"
        );
    }
    Ok(filled)
}

/// The columns a summary needs, with the document only where the row has no listing
/// (written by an older binary on a shared database).
const SUMMARY_QUERY: &str = "SELECT m.id, m.team_id, m.shared, m.archived, m.form, m.latest_version, v.name, \
     v.description, v.tags, v.listing, CASE WHEN v.listing IS NULL THEN v.document END AS document, \
     CASE WHEN v.listing IS NULL THEN v.report END AS report, m.created_ms \
     FROM materials m JOIN material_versions v ON v.material_id = m.id AND v.version = m.latest_version \
     ORDER BY m.created_ms DESC, m.id";

/// One listed row: its summary, and the team that owns it.
fn summary_of(row: &AnyRow) -> StoreResult<(MaterialSummary, Option<String>)> {
    let listing: Listing = match row.try_get::<Option<String>, _>("listing")? {
        Some(text) => json("material listing", &text)?,
        None => {
            let document: Option<String> = row.try_get("document")?;
            let document = document.ok_or_else(|| corrupt("material", "no document"))?;
            let report: Option<String> = row.try_get("report")?;
            json(
                "material listing",
                &listing_of_stored(&document, report.as_deref())?,
            )?
        }
    };
    let form: String = row.try_get("form")?;
    let tags: String = row.try_get("tags")?;
    let latest: i64 = row.try_get("latest_version")?;
    let summary = MaterialSummary {
        id: row.try_get::<String, _>("id")?.into(),
        latest_version: latest as u32,
        name: row.try_get("name")?,
        description: row.try_get("description")?,
        tags: json("material tags", &tags)?,
        form: proto::Form::parse(&form).ok_or_else(|| corrupt("material form", &form))?,
        coefficients: listing.coefficients,
        elog: listing.elog,
        elog_floor: listing.elog_floor,
        einf: listing.einf,
        shared: row.try_get::<i64, _>("shared")? != 0,
        archived: row.try_get::<i64, _>("archived")? != 0,
        created_ms: row.try_get("created_ms")?,
        stale_import: brdf::measured::stale_import(
            &listing.source_format,
            listing.conversion.as_deref(),
        ),
    };
    Ok((summary, row.try_get("team_id")?))
}

/// `sort=error`: by Elog, lowest first; materials without one (no measurement to
/// compare with) after every material with one, by E∞; ties by id.
fn by_error(a: &MaterialSummary, b: &MaterialSummary) -> std::cmp::Ordering {
    match (a.elog, b.elog) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.einf.total_cmp(&b.einf),
    }
    .then_with(|| a.id.cmp(&b.id))
}

impl SqlStore {
    /// The library listing `q` asks for, read from the listing columns.
    pub(super) async fn list_materials(
        &self,
        q: MaterialQuery,
    ) -> StoreResult<Vec<MaterialSummary>> {
        let rows = sqlx::query(SUMMARY_QUERY).fetch_all(&self.pool).await?;
        let mut out = Vec::new();
        for row in &rows {
            let (m, team) = match summary_of(row) {
                Ok(m) => m,
                Err(e) => {
                    let id: String = row.try_get("id").unwrap_or_default();
                    self.skip_row("material", &id, &e);
                    continue;
                }
            };
            let visible = q
                .viewer
                .as_ref()
                .is_none_or(|viewer| m.shared || team.is_none() || team.as_ref() == Some(viewer));
            let text = q.text.as_ref().map(|t| t.to_lowercase());
            let keep = visible
                && m.archived == q.archived
                && !(q.stale && m.stale_import.is_none())
                && q.form.is_none_or(|f| f == m.form)
                && q.tag.as_ref().is_none_or(|t| m.tags.iter().any(|x| x == t))
                && text.is_none_or(|t| {
                    m.name.to_lowercase().contains(&t) || m.description.to_lowercase().contains(&t)
                });
            if keep {
                out.push(m);
            }
        }
        match q.sort.as_deref() {
            Some("name") => out.sort_by(|a, b| a.name.cmp(&b.name).then(a.id.cmp(&b.id))),
            Some("error") => out.sort_by(by_error),
            _ => {}
        }
        Ok(out)
    }

    /// Latest versions whose listing has no Elog, whose material has a measurement, and
    /// that were not measured before.
    pub(super) async fn elog_pending_rows(&self) -> StoreResult<Vec<ElogPending>> {
        let rows = sqlx::query(
            "SELECT m.id, m.measurement_id, v.version, v.listing FROM materials m JOIN material_versions v \
             ON v.material_id = m.id AND v.version = m.latest_version \
             WHERE m.measurement_id IS NOT NULL AND v.listing IS NOT NULL ORDER BY m.created_ms, m.id",
        )
        .fetch_all(&self.pool)
        .await?;
        let mut out = Vec::new();
        for row in &rows {
            let listing: Listing =
                match json("material listing", &row.try_get::<String, _>("listing")?) {
                    Ok(l) => l,
                    Err(_) => continue,
                };
            if listing.elog.is_some() || listing.elog_measured {
                continue;
            }
            let id: String = row.try_get("id")?;
            let version: i64 = row.try_get("version")?;
            let document = sqlx::query(
                "SELECT document FROM material_versions WHERE material_id = $1 AND version = $2",
            )
            .bind(&id)
            .bind(version)
            .fetch_one(&self.pool)
            .await?;
            let Ok(document) = json::<MaterialDocument>(
                "material document",
                &document.try_get::<String, _>("document")?,
            ) else {
                continue;
            };
            out.push(ElogPending {
                material: id,
                version: version as u32,
                measurement: row.try_get("measurement_id")?,
                document,
            });
        }
        Ok(out)
    }

    /// Records the Elog measured for a version `elog_pending_rows` listed (`None`: it
    /// could not be measured); it is not measured again either way.
    pub(super) async fn set_listing_elog(
        &self,
        id: &str,
        version: u32,
        elog: Option<(f64, f64)>,
    ) -> StoreResult<()> {
        let mut tx = self.begin_write().await?;
        let row = sqlx::query(
            "SELECT listing FROM material_versions WHERE material_id = $1 AND version = $2",
        )
        .bind(id)
        .bind(i64::from(version))
        .fetch_optional(&mut *tx)
        .await?;
        let Some(text) = row
            .map(|r| r.try_get::<Option<String>, _>("listing"))
            .transpose()?
            .flatten()
        else {
            return Ok(());
        };
        let mut listing: Listing = json("material listing", &text)?;
        if let Some((elog, floor)) = elog {
            listing.elog = Some(elog);
            listing.elog_floor = Some(floor);
        }
        listing.elog_measured = true;
        sqlx::query(
            "UPDATE material_versions SET listing = $3 WHERE material_id = $1 AND version = $2",
        )
        .bind(id)
        .bind(i64::from(version))
        .bind(encode("material listing", &listing)?)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(id: &str, elog: Option<f64>, einf: f64) -> MaterialSummary {
        MaterialSummary {
            id: id.to_string().into(),
            latest_version: 1,
            name: id.into(),
            description: String::new(),
            tags: Vec::new(),
            form: proto::Form::Curves,
            coefficients: 8,
            elog,
            elog_floor: None,
            einf,
            shared: false,
            archived: false,
            created_ms: 0,
            stale_import: None,
        }
    }

    #[test]
    fn the_error_sort_is_by_elog_and_puts_unmeasured_materials_last() {
        let mut list = [
            summary("a", None, 0.1),
            summary("b", Some(0.3), 0.0),
            summary("c", Some(0.1), 50.0),
            summary("d", None, 0.01),
            summary("e", Some(0.1), 1.0),
        ];
        list.sort_by(by_error);
        let ids: Vec<&str> = list.iter().map(|m| m.id.as_str()).collect();
        assert_eq!(ids, ["c", "e", "b", "d", "a"]);
    }
}
