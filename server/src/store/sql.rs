//! The SQL backend: one implementation over sqlx's `Any` driver for the embedded
//! SQLite file (WAL journal) and for PostgreSQL, with each dialect's own embedded
//! migrations (`server/migrations`, `server/migrations-postgres`), plus `Blobs` for
//! measurement bytes. The queries are written once in the SQL both accept (`$n`
//! parameters, `ON CONFLICT … DO NOTHING`, `RETURNING`, integers for booleans); the few
//! places where they differ go through [`Dialect`].

use std::path::{Path, PathBuf};

use proto::{
    FitRequest, Job, JobEvent, JobProgress, JobState, Material, MaterialPatch, MaterialSummary,
    MeasurementInfo,
};
use sqlx::AnyPool;
use sqlx::Row;

mod connect;
mod listing;
mod renders;
mod rows;
mod teams;
mod versions;

pub use connect::Dialect;
use rows::{corrupt, encode, json};

use super::blobs::{Blobs, Cache};
use super::{
    ElogPending, MaterialQuery, NewHighlightVersion, NewMaterial, Store, StoreError, StoreFuture,
    StoreResult, new_id, now_ms,
};

/// What `has_teams` remembers: a team exists (stays true), and when it last asked.
#[derive(Debug, Default)]
struct TeamsSeen {
    exist: std::sync::atomic::AtomicBool,
    checked_ms: std::sync::atomic::AtomicI64,
}

/// A SQL database (metadata, the queue) and a blob directory (measurement bytes).
#[derive(Debug, Clone)]
pub struct SqlStore {
    pool: AnyPool,
    dialect: Dialect,
    /// The URL it was opened on (may hold credentials: not for logs).
    database_url: String,
    blobs: Blobs,
    /// Whether a team exists, and when the database was last asked (`has_teams`).
    teams: std::sync::Arc<TeamsSeen>,
    /// Rows a listing skipped (`what id: why`), for `/readyz`.
    undecodable: std::sync::Arc<std::sync::Mutex<std::collections::BTreeSet<String>>>,
}

impl SqlStore {
    /// A measurement record: `team`'s own, else (unless `exact`) the team-less one;
    /// with no team given, the oldest record of any team.
    async fn measurement_of(
        &self,
        id: &str,
        team: Option<&str>,
        exact: bool,
    ) -> StoreResult<Option<MeasurementInfo>> {
        let select = "SELECT m.id, m.format, o.name, m.bytes, m.summary, o.created_ms \
             FROM measurements m JOIN measurement_owners o ON o.measurement_id = m.id WHERE m.id = $1";
        let sql = match (team, exact) {
            (None, _) => format!("{select} ORDER BY o.created_ms LIMIT 1"),
            (Some(_), true) => format!("{select} AND o.team_id = $2"),
            (Some(_), false) => {
                format!("{select} AND o.team_id IN ($2, '') ORDER BY o.team_id = '' LIMIT 1")
            }
        };
        let mut query = sqlx::query(&sql).bind(id);
        if let Some(team) = team {
            query = query.bind(team);
        }
        let Some(row) = query.fetch_optional(&self.pool).await? else {
            return Ok(None);
        };
        let summary: String = row.try_get("summary")?;
        let bytes: i64 = row.try_get("bytes")?;
        Ok(Some(MeasurementInfo {
            id: row.try_get::<String, _>("id")?.into(),
            format: row.try_get("format")?,
            name: row.try_get("name")?,
            bytes: bytes as u64,
            summary: json("measurement summary", &summary)?,
            created_ms: row.try_get("created_ms")?,
        }))
    }

    /// Logs a row a listing skips and remembers it for `/readyz`.
    fn skip_row(&self, what: &str, id: &str, e: &StoreError) {
        tracing::error!(what, id, error = %e, "skipping an undecodable row");
        if let Ok(mut set) = self.undecodable.lock()
            && set.len() < super::MAX_UNDECODABLE_REPORTED
        {
            set.insert(format!("{what} {id}: {e}"));
        }
    }

    async fn highlight_at(
        &self,
        id: &str,
        version: Option<u32>,
    ) -> StoreResult<Option<proto::HighlightRecord>> {
        let row = sqlx::query(
            "SELECT h.id, h.team_id, h.shared, h.archived, h.latest_version, v.version, v.name, v.tags, v.base_version, v.edits, v.asset, v.note, v.created_ms \
             FROM highlights h JOIN highlight_versions v ON v.highlight_id = h.id \
             AND v.version = COALESCE($2, h.latest_version) WHERE h.id = $1",
        )
        .bind(id)
        .bind(version.map(i64::from))
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        let tags: String = row.try_get("tags")?;
        let edits: String = row.try_get("edits")?;
        let asset: String = row.try_get("asset")?;
        let v: i64 = row.try_get("version")?;
        let latest: i64 = row.try_get("latest_version")?;
        let base: i64 = row.try_get("base_version")?;
        Ok(Some(proto::HighlightRecord {
            base_version: base as u32,
            id: row.try_get::<String, _>("id")?.into(),
            version: v as u32,
            latest_version: latest as u32,
            name: row.try_get("name")?,
            tags: json("highlight tags", &tags)?,
            team: row.try_get("team_id")?,
            shared: row.try_get::<i64, _>("shared")? != 0,
            archived: row.try_get::<i64, _>("archived")? != 0,
            created_ms: row.try_get("created_ms")?,
            edits: json("highlight edits", &edits)?,
            asset: json("highlight asset", &asset)?,
            note: row.try_get("note")?,
        }))
    }

    async fn material_at(&self, id: &str, version: Option<u32>) -> StoreResult<Option<Material>> {
        let row = sqlx::query(
            "SELECT m.id, m.measurement_id, m.team_id, m.shared, m.archived, m.form, m.latest_version, v.version, v.name, v.description, v.tags, \
             v.document, v.report, v.note, v.created_ms FROM materials m JOIN material_versions v ON v.material_id = m.id \
             WHERE m.id = $1 AND v.version = COALESCE($2, m.latest_version)",
        )
        .bind(id)
        .bind(version.map(i64::from))
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(Self::material_from_row).transpose()
    }
}

/// The claim of a queue table's oldest claimable row, for worker `$2` with a lease
/// until `$3` (`$1` is now), writing `set` too and returning `returning`. Claimable:
/// queued, or running on a lease that ran out; the outer test keeps a row that changed
/// after the subquery chose it. PostgreSQL: `SKIP LOCKED` lets concurrent claimers take
/// different rows instead of queueing on the first (SQLite has one writer anyway).
pub(super) fn claim_sql(
    dialect: Dialect,
    table: &str,
    key: &str,
    set: &str,
    returning: &str,
) -> String {
    let lock = match dialect {
        Dialect::Sqlite => "",
        Dialect::Postgres => " FOR UPDATE SKIP LOCKED",
    };
    let claimable =
        "(state = 'queued' OR (state = 'running' AND COALESCE(lease_until_ms, 0) < $1))";
    format!(
        "UPDATE {table} SET state = 'running', updated_ms = $1, worker_id = $2, lease_until_ms = $3{set} \
         WHERE {key} = (SELECT {key} FROM {table} WHERE {claimable} ORDER BY created_ms, {key} LIMIT 1{lock}) \
         AND {claimable} RETURNING {returning}"
    )
}

impl Store for SqlStore {
    fn put_measurement(
        &self,
        info: MeasurementInfo,
        staged: &Path,
        team: Option<String>,
    ) -> StoreFuture<'_, (MeasurementInfo, bool)> {
        let staged = staged.to_path_buf();
        Box::pin(async move {
            let team = team.unwrap_or_default();
            let known: Option<i64> = sqlx::query_scalar("SELECT 1 FROM measurements WHERE id = $1")
                .bind(info.id.as_str())
                .fetch_optional(&self.pool)
                .await?;
            if known.is_some() {
                let _ = tokio::fs::remove_file(&staged).await;
            } else {
                // Blob first, then the row: a row never points at a missing blob.
                self.blobs.commit_measurement(&info.id, &staged).await?;
            }
            // The bytes' row keeps no uploader's name or time: those are per team.
            sqlx::query(
                "INSERT INTO measurements (id, format, name, bytes, summary, created_ms) VALUES ($1, $2, NULL, $3, $4, $5) \
                 ON CONFLICT(id) DO NOTHING",
            )
            .bind(info.id.as_str())
            .bind(&info.format)
            .bind(info.bytes as i64)
            .bind(encode("measurement summary", &info.summary)?)
            .bind(info.created_ms)
            .execute(&self.pool)
            .await?;
            let inserted = sqlx::query(
                "INSERT INTO measurement_owners (measurement_id, team_id, name, created_ms) VALUES ($1, $2, $3, $4) \
                 ON CONFLICT(measurement_id, team_id) DO NOTHING",
            )
            .bind(info.id.as_str())
            .bind(&team)
            .bind(&info.name)
            .bind(info.created_ms)
            .execute(&self.pool)
            .await?
            .rows_affected();
            let record = self
                .measurement_of(&info.id, Some(&team), true)
                .await?
                .ok_or_else(|| corrupt("measurement", "vanished"))?;
            Ok((record, inserted > 0))
        })
    }

    fn measurement(
        &self,
        id: &str,
        viewer: Option<String>,
    ) -> StoreFuture<'_, Option<MeasurementInfo>> {
        let id = id.to_string();
        Box::pin(async move { self.measurement_of(&id, viewer.as_deref(), false).await })
    }

    fn measurement_bytes(&self, id: &str) -> StoreFuture<'_, Vec<u8>> {
        let id = id.to_string();
        Box::pin(async move { self.blobs.measurement(&id).await })
    }

    fn staging_dir(&self) -> PathBuf {
        self.blobs.staging_dir()
    }

    fn remove_staging_leftovers(&self) -> StoreResult<u64> {
        self.blobs.remove_staging_leftovers()
    }

    fn render_cache(&self) -> Cache {
        self.blobs.cache()
    }

    fn blob_url(&self) -> &str {
        self.blobs.url()
    }

    fn clock_ms(&self) -> StoreFuture<'_, i64> {
        Box::pin(self.clock())
    }

    fn create_job(&self, request: FitRequest, team: Option<String>) -> StoreFuture<'_, Job> {
        Box::pin(async move {
            let now = self.clock().await?;
            let job = Job {
                id: new_id().into(),
                state: JobState::Queued,
                measurement: request.common().measurement.clone(),
                request,
                progress: JobProgress::default(),
                material: None,
                error: None,
                team,
                created_ms: now,
                updated_ms: now,
                worker: None,
            };
            sqlx::query(
                "INSERT INTO jobs (id, measurement_id, request, state, progress, created_ms, updated_ms, team_id) \
                 VALUES ($1, $2, $3, 'queued', $4, $5, $5, $6)",
            )
            .bind(job.id.as_str())
            .bind(job.measurement.as_str())
            .bind(encode("job request", &job.request)?)
            .bind(encode("job progress", &job.progress)?)
            .bind(now)
            .bind(&job.team)
            .execute(&self.pool)
            .await?;
            Ok(job)
        })
    }

    fn job(&self, id: &str) -> StoreFuture<'_, Option<Job>> {
        let id = id.to_string();
        Box::pin(async move {
            let row = sqlx::query("SELECT * FROM jobs WHERE id = $1")
                .bind(&id)
                .fetch_optional(&self.pool)
                .await?;
            row.as_ref().map(Self::job_from_row).transpose()
        })
    }

    fn jobs(&self, limit: u32, team: Option<String>) -> StoreFuture<'_, Vec<Job>> {
        Box::pin(async move {
            let rows = sqlx::query("SELECT * FROM jobs WHERE $2 IS NULL OR team_id = $2 ORDER BY created_ms DESC, id LIMIT $1")
                .bind(i64::from(limit))
                .bind(team)
                .fetch_all(&self.pool)
                .await?;
            rows.iter().map(Self::job_from_row).collect()
        })
    }

    fn queued_jobs(&self) -> StoreFuture<'_, u64> {
        Box::pin(async move {
            let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE state = 'queued'")
                .fetch_one(&self.pool)
                .await?;
            Ok(n as u64)
        })
    }

    fn claim_job(&self, worker: &str, lease_ms: i64) -> StoreFuture<'_, Option<Job>> {
        let worker = worker.to_string();
        Box::pin(async move {
            let now = self.clock().await?;
            let sql = claim_sql(
                self.dialect,
                "jobs",
                "id",
                ", cancel_requested = 0, last_event = NULL",
                "*",
            );
            let row = sqlx::query(&sql)
                .bind(now)
                .bind(&worker)
                .bind(now.saturating_add(lease_ms))
                .fetch_optional(&self.pool)
                .await?;
            row.as_ref().map(Self::job_from_row).transpose()
        })
    }

    fn heartbeat(
        &self,
        id: &str,
        worker: &str,
        progress: JobProgress,
        last_event: Option<JobEvent>,
        lease_ms: i64,
    ) -> StoreFuture<'_, Option<bool>> {
        let (id, worker) = (id.to_string(), worker.to_string());
        Box::pin(async move {
            let now = self.clock().await?;
            let event = last_event
                .as_ref()
                .map(|e| encode("job event", e))
                .transpose()?;
            let cancel: Option<i64> = sqlx::query_scalar(
                "UPDATE jobs SET progress = $3, last_event = COALESCE($4, last_event), updated_ms = $5, \
                 lease_until_ms = $6 WHERE id = $1 AND worker_id = $2 AND state = 'running' \
                 RETURNING cancel_requested",
            )
            .bind(&id)
            .bind(&worker)
            .bind(encode("job progress", &progress)?)
            .bind(event)
            .bind(now)
            .bind(now.saturating_add(lease_ms))
            .fetch_optional(&self.pool)
            .await?;
            Ok(cancel.map(|c| c != 0))
        })
    }

    fn request_cancel(&self, id: &str) -> StoreFuture<'_, bool> {
        let id = id.to_string();
        Box::pin(async move {
            let n = sqlx::query(
                "UPDATE jobs SET cancel_requested = 1, updated_ms = $2 WHERE id = $1 AND state = 'running'",
            )
            .bind(&id)
            .bind(self.clock().await?)
            .execute(&self.pool)
            .await?
            .rows_affected();
            Ok(n > 0)
        })
    }

    fn jobs_changed_since(&self, since_ms: i64) -> StoreFuture<'_, Vec<(Job, Option<JobEvent>)>> {
        Box::pin(async move {
            let rows =
                sqlx::query("SELECT * FROM jobs WHERE updated_ms >= $1 ORDER BY updated_ms, id")
                    .bind(since_ms)
                    .fetch_all(&self.pool)
                    .await?;
            rows.iter()
                .map(|row| {
                    let event: Option<String> = row.try_get("last_event")?;
                    // An event that does not decode only costs the stream one update.
                    let event = event.and_then(|e| serde_json::from_str::<JobEvent>(&e).ok());
                    Ok((Self::job_from_row(row)?, event))
                })
                .collect()
        })
    }

    fn finish_job(
        &self,
        id: &str,
        state: JobState,
        material: Option<String>,
        error: Option<String>,
        worker: Option<&str>,
    ) -> StoreFuture<'_, bool> {
        let id = id.to_string();
        let worker = worker.map(str::to_string);
        Box::pin(async move {
            let held = if worker.is_some() {
                " AND state = 'running' AND worker_id = $6"
            } else {
                ""
            };
            let sql = format!(
                "UPDATE jobs SET state = $2, material_id = $3, error = $4, updated_ms = $5 \
                 WHERE id = $1 AND state IN ('queued', 'running'){held}"
            );
            let mut query = sqlx::query(&sql)
                .bind(&id)
                .bind(state.as_str())
                .bind(material)
                .bind(error)
                .bind(self.clock().await?);
            if let Some(worker) = &worker {
                query = query.bind(worker);
            }
            let changed = query.execute(&self.pool).await?.rows_affected();
            Ok(changed > 0)
        })
    }

    fn requeue_running(&self) -> StoreFuture<'_, u64> {
        Box::pin(async move {
            let n = sqlx::query(
                "UPDATE jobs SET state = 'queued', updated_ms = $1, worker_id = NULL, lease_until_ms = NULL \
                 WHERE state = 'running'",
            )
            .bind(self.clock().await?)
            .execute(&self.pool)
            .await?
            .rows_affected();
            Ok(n)
        })
    }

    fn is_shared(&self) -> bool {
        self.dialect == Dialect::Postgres
    }

    fn create_material(&self, m: NewMaterial) -> StoreFuture<'_, Material> {
        Box::pin(async move {
            let id = new_id();
            let now = now_ms();
            // The job's end is on the store's clock, read before the transaction opens.
            let finished_ms = match m.finishes {
                Some(_) => Some(self.clock().await?),
                None => None,
            };
            let mut tx = self.begin_write().await?;
            let id = match &m.refit_of {
                None => {
                    sqlx::query(
                        "INSERT INTO materials (id, measurement_id, form, latest_version, created_ms, team_id) VALUES ($1, $2, $3, 1, $4, $5)",
                    )
                    .bind(&id)
                    .bind(&m.measurement)
                    .bind(m.document.form().as_str())
                    .bind(now)
                    .bind(&m.team)
                    .execute(&mut *tx)
                    .await?;
                    sqlx::query(
                        "INSERT INTO material_versions (material_id, version, name, description, tags, document, report, created_ms, note, listing) \
                         VALUES ($1, 1, $2, $3, $4, $5, $6, $7, $8, $9)",
                    )
                    .bind(&id)
                    .bind(&m.name)
                    .bind(&m.description)
                    .bind(encode("material tags", &m.tags)?)
                    .bind(encode("material document", &m.document)?)
                    .bind(m.report.as_ref().map(|r| encode("material report", r)).transpose()?)
                    .bind(now)
                    .bind(&m.note)
                    .bind(listing::listing_column(&m.document, m.report.as_ref())?)
                    .execute(&mut *tx)
                    .await?;
                    id
                }
                // A refit: the next version of the material (sql/versions.rs).
                Some(target) => {
                    versions::insert_refit(&mut tx, target, &m, now).await?;
                    target.clone()
                }
            };
            if let (Some(held), Some(finished_ms)) = (&m.finishes, finished_ms) {
                let finished = sqlx::query(
                    "UPDATE jobs SET state = 'succeeded', material_id = $3, error = NULL, updated_ms = $4 \
                     WHERE id = $1 AND worker_id = $2 AND state = 'running'",
                )
                .bind(&held.job)
                .bind(&held.worker)
                .bind(&id)
                .bind(finished_ms)
                .execute(&mut *tx)
                .await?
                .rows_affected();
                if finished == 0 {
                    tx.rollback().await?;
                    return Err(StoreError::LeaseLost {
                        job: held.job.clone(),
                        worker: held.worker.clone(),
                    });
                }
            }
            tx.commit().await?;
            self.material_at(&id, None)
                .await?
                .ok_or_else(|| corrupt("material", "vanished after insert"))
        })
    }

    fn material(&self, id: &str, version: Option<u32>) -> StoreFuture<'_, Option<Material>> {
        let id = id.to_string();
        Box::pin(async move { self.material_at(&id, version).await })
    }

    fn materials(&self, q: MaterialQuery) -> StoreFuture<'_, Vec<MaterialSummary>> {
        Box::pin(self.list_materials(q))
    }

    fn elog_pending(&self) -> StoreFuture<'_, Vec<ElogPending>> {
        Box::pin(self.elog_pending_rows())
    }

    fn set_elog(&self, id: &str, version: u32, elog: Option<(f64, f64)>) -> StoreFuture<'_, ()> {
        let id = id.to_string();
        Box::pin(async move { self.set_listing_elog(&id, version, elog).await })
    }

    fn patch_material(&self, id: &str, patch: MaterialPatch) -> StoreFuture<'_, Option<Material>> {
        let id = id.to_string();
        Box::pin(async move {
            let mut tx = self.begin_write().await?;
            let row = sqlx::query(
                "SELECT v.version, v.name, v.description, v.tags, v.document, v.report, v.listing FROM materials m \
                 JOIN material_versions v ON v.material_id = m.id AND v.version = m.latest_version WHERE m.id = $1",
            )
            .bind(&id)
            .fetch_optional(&mut *tx)
            .await?;
            let Some(row) = row else { return Ok(None) };
            let version: i64 = row.try_get("version")?;
            // With a base version this is a compare-and-set: an edit made on an older
            // version loses (the caller reports the conflict).
            if patch.base_version.is_some_and(|b| i64::from(b) != version) {
                return Ok(None);
            }
            let name: String = patch.name.clone().map_or_else(|| row.try_get("name"), Ok)?;
            let description: String = patch
                .description
                .clone()
                .map_or_else(|| row.try_get("description"), Ok)?;
            let tags: String = match &patch.tags {
                Some(t) => encode("material tags", t)?,
                None => row.try_get("tags")?,
            };
            // A new document replaces the fit's: the report described the fit that made
            // the old one, so the edited version has none.
            // A revert restores an earlier version's document and the report of the fit
            // that made it.
            // The listing goes with the document: computed for a new one, kept otherwise.
            let (document, report, form, listing): (String, Option<String>, Option<&str>, _) =
                match (&patch.document, patch.revert_to) {
                    (Some(doc), _) => (
                        encode("material document", doc)?,
                        None,
                        Some(doc.form().as_str()),
                        Some(listing::listing_column(doc, None)?),
                    ),
                    (None, Some(to)) => {
                        let old = sqlx::query(
                            "SELECT document, report, listing FROM material_versions WHERE material_id = $1 AND version = $2",
                        )
                        .bind(&id)
                        .bind(i64::from(to))
                        .fetch_optional(&mut *tx)
                        .await?;
                        let Some(old) = old else { return Ok(None) };
                        let document: String = old.try_get("document")?;
                        let form =
                            json::<proto::MaterialDocument>("material document", &document)?.form();
                        (
                            document,
                            old.try_get("report")?,
                            Some(form.as_str()),
                            old.try_get::<Option<String>, _>("listing")?,
                        )
                    }
                    (None, None) => (
                        row.try_get("document")?,
                        row.try_get("report")?,
                        None,
                        row.try_get::<Option<String>, _>("listing")?,
                    ),
                };
            let listing = match listing {
                Some(listing) => listing,
                None => listing::listing_of_stored(&document, report.as_deref())?,
            };
            let next = version + 1;
            sqlx::query(
                "INSERT INTO material_versions (material_id, version, name, description, tags, document, report, created_ms, note, listing) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
            )
            .bind(&id)
            .bind(next)
            .bind(&name)
            .bind(&description)
            .bind(&tags)
            .bind(&document)
            .bind(&report)
            .bind(now_ms())
            .bind(patch.note.as_deref().unwrap_or(""))
            .bind(&listing)
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "UPDATE materials SET latest_version = $2, shared = COALESCE($3, shared), form = COALESCE($4, form), \
                 archived = COALESCE($5, archived) WHERE id = $1",
            )
                .bind(&id)
                .bind(next)
                .bind(patch.shared.map(i64::from))
                .bind(form)
                .bind(patch.archived.map(i64::from))
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            self.material_at(&id, None).await
        })
    }

    fn undecodable_rows(&self) -> Vec<String> {
        self.undecodable
            .lock()
            .map(|set| set.iter().cloned().collect())
            .unwrap_or_default()
    }

    fn material_count(&self) -> StoreFuture<'_, u64> {
        Box::pin(async move {
            let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM materials")
                .fetch_one(&self.pool)
                .await?;
            Ok(n as u64)
        })
    }

    fn create_highlight(
        &self,
        first: NewHighlightVersion,
        team: Option<String>,
    ) -> StoreFuture<'_, proto::HighlightRecord> {
        Box::pin(async move {
            let id = new_id();
            let now = now_ms();
            let mut tx = self.begin_write().await?;
            sqlx::query(
                "INSERT INTO highlights (id, team_id, shared, latest_version, created_ms) VALUES ($1, $2, $3, 1, $4)",
            )
            .bind(&id)
            .bind(&team)
            .bind(i64::from(first.shared.unwrap_or(false)))
            .bind(now)
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "INSERT INTO highlight_versions (highlight_id, version, name, tags, base_version, edits, asset, created_ms, note) \
                 VALUES ($1, 1, $2, $3, 0, $4, $5, $6, $7)",
            )
            .bind(&id)
            .bind(&first.name)
            .bind(encode("highlight tags", &first.tags)?)
            .bind(encode("highlight edits", &first.edits)?)
            .bind(encode("highlight asset", &first.asset)?)
            .bind(now)
            .bind(&first.note)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            self.highlight_at(&id, None)
                .await?
                .ok_or_else(|| corrupt("highlight", "vanished after insert"))
        })
    }

    fn highlight(
        &self,
        id: &str,
        version: Option<u32>,
    ) -> StoreFuture<'_, Option<proto::HighlightRecord>> {
        let id = id.to_string();
        Box::pin(async move { self.highlight_at(&id, version).await })
    }

    fn highlights(
        &self,
        viewer: Option<String>,
        archived: bool,
    ) -> StoreFuture<'_, Vec<proto::HighlightSummary>> {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT h.id, h.team_id, h.shared, h.archived, h.latest_version, h.created_ms, v.name, v.tags, length(v.asset) AS bytes \
                 FROM highlights h JOIN highlight_versions v ON v.highlight_id = h.id AND v.version = h.latest_version \
                 ORDER BY h.created_ms DESC, h.id",
            )
            .fetch_all(&self.pool)
            .await?;
            let mut out = Vec::new();
            for row in &rows {
                let team: Option<String> = row.try_get("team_id")?;
                let shared = row.try_get::<i64, _>("shared")? != 0;
                if (row.try_get::<i64, _>("archived")? != 0) != archived {
                    continue;
                }
                if let Some(v) = &viewer
                    && !(shared || team.is_none() || team.as_ref() == Some(v))
                {
                    continue;
                }
                let summary = (|| -> StoreResult<proto::HighlightSummary> {
                    let tags: String = row.try_get("tags")?;
                    let latest: i64 = row.try_get("latest_version")?;
                    let bytes: i64 = row.try_get("bytes")?;
                    Ok(proto::HighlightSummary {
                        id: row.try_get::<String, _>("id")?.into(),
                        latest_version: latest as u32,
                        name: row.try_get("name")?,
                        tags: json("highlight tags", &tags)?,
                        bytes: bytes as u64,
                        shared,
                        archived,
                        created_ms: row.try_get("created_ms")?,
                    })
                })();
                match summary {
                    Ok(summary) => out.push(summary),
                    Err(e) => {
                        let id: String = row.try_get("id").unwrap_or_default();
                        self.skip_row("highlight", &id, &e);
                    }
                }
            }
            Ok(out)
        })
    }

    fn add_highlight_version(
        &self,
        id: &str,
        after: u32,
        next: NewHighlightVersion,
    ) -> StoreFuture<'_, Option<proto::HighlightRecord>> {
        let id = id.to_string();
        Box::pin(async move {
            let mut tx = self.begin_write().await?;
            let version = i64::from(after) + 1;
            // The compare-and-set that makes concurrent edits safe: only one wins.
            let moved = sqlx::query(
                "UPDATE highlights SET latest_version = $1, shared = COALESCE($2, shared), archived = COALESCE($5, archived) \
                 WHERE id = $3 AND latest_version = $4",
            )
            .bind(version)
            .bind(next.shared.map(i64::from))
            .bind(&id)
            .bind(i64::from(after))
            .bind(next.archived.map(i64::from))
            .execute(&mut *tx)
            .await?
            .rows_affected();
            if moved == 0 {
                return Ok(None);
            }
            sqlx::query(
                "INSERT INTO highlight_versions (highlight_id, version, name, tags, base_version, edits, asset, created_ms, note) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
            )
            .bind(&id)
            .bind(version)
            .bind(&next.name)
            .bind(encode("highlight tags", &next.tags)?)
            .bind(i64::from(next.base_version))
            .bind(encode("highlight edits", &next.edits)?)
            .bind(encode("highlight asset", &next.asset)?)
            .bind(now_ms())
            .bind(&next.note)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            self.highlight_at(&id, None).await
        })
    }
}
