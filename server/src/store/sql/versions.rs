//! A refit's version: the next version of an existing material, written in the
//! transaction that also finishes the job which fitted it (`SqlStore::create_material`).

use sqlx::Row;

use super::super::{NewMaterial, StoreResult};
use super::rows::{corrupt, encode};

/// Inserts `m`'s document as the next version of `target`, keeping the name,
/// description and tags of its latest version, with `m.note`, and moves the material's
/// latest version (and form) to it.
pub(super) async fn insert_refit(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    target: &str,
    m: &NewMaterial,
    now: i64,
) -> StoreResult<()> {
    let row = sqlx::query(
        "SELECT v.version, v.name, v.description, v.tags FROM materials m \
         JOIN material_versions v ON v.material_id = m.id AND v.version = m.latest_version WHERE m.id = $1",
    )
    .bind(target)
    .fetch_optional(&mut **tx)
    .await?
    .ok_or_else(|| corrupt("material", "the material a refit replaces is gone"))?;
    let next = row.try_get::<i64, _>("version")? + 1;
    sqlx::query(
        "INSERT INTO material_versions (material_id, version, name, description, tags, document, report, created_ms, note, listing) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
    )
    .bind(target)
    .bind(next)
    .bind(row.try_get::<String, _>("name")?)
    .bind(row.try_get::<String, _>("description")?)
    .bind(row.try_get::<String, _>("tags")?)
    .bind(encode("material document", &m.document)?)
    .bind(m.report.as_ref().map(|r| encode("material report", r)).transpose()?)
    .bind(now)
    .bind(&m.note)
    .bind(super::listing::listing_column(&m.document, m.report.as_ref())?)
    .execute(&mut **tx)
    .await?;
    sqlx::query("UPDATE materials SET latest_version = $2, form = $3 WHERE id = $1")
        .bind(target)
        .bind(next)
        .bind(m.document.form().as_str())
        .execute(&mut **tx)
        .await?;
    Ok(())
}
