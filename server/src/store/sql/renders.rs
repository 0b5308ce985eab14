//! The render queue in the SQL backend (`render_jobs`, `render_workers`): claims by
//! `FOR UPDATE SKIP LOCKED` on PostgreSQL, leases that a dead worker lets run out, and
//! outcomes as JSON. The PNGs themselves are in the render cache on the blob store.

use super::super::{RenderOutcome, RenderQueue, RenderTask, StoreFuture};
use super::rows::{encode, json};
use super::{SqlStore, claim_sql};

/// Finished renders are forgotten after this long (their PNGs stay cached).
const FINISHED_KEPT_MS: i64 = 10 * 60 * 1000;

impl RenderQueue for SqlStore {
    fn register_render_worker(&self, worker: &str, device: &str) -> StoreFuture<'_, ()> {
        let (worker, device) = (worker.to_string(), device.to_string());
        Box::pin(async move {
            sqlx::query(
                "INSERT INTO render_workers (id, device, seen_ms) VALUES ($1, $2, $3) \
                 ON CONFLICT(id) DO UPDATE SET device = excluded.device, seen_ms = excluded.seen_ms",
            )
            .bind(&worker)
            .bind(&device)
            .bind(self.clock().await?)
            .execute(&self.pool)
            .await?;
            Ok(())
        })
    }

    fn render_devices(&self, within_ms: i64) -> StoreFuture<'_, Vec<String>> {
        Box::pin(async move {
            let since_ms = self.clock().await? - within_ms;
            let devices: Vec<String> = sqlx::query_scalar(
                "SELECT DISTINCT device FROM render_workers WHERE seen_ms >= $1 ORDER BY device",
            )
            .bind(since_ms)
            .fetch_all(&self.pool)
            .await?;
            Ok(devices)
        })
    }

    fn submit_render(&self, key: &str, request: &str) -> StoreFuture<'_, ()> {
        let (key, request) = (key.to_string(), request.to_string());
        Box::pin(async move {
            let now = self.clock().await?;
            sqlx::query(
                "INSERT INTO render_jobs (key, request, state, created_ms, updated_ms) \
                 VALUES ($1, $2, 'queued', $3, $3) \
                 ON CONFLICT(key) DO UPDATE SET request = excluded.request, state = 'queued', \
                 worker_id = NULL, lease_until_ms = NULL, outcome = NULL, created_ms = excluded.created_ms, \
                 updated_ms = excluded.updated_ms WHERE render_jobs.state = 'failed'",
            )
            .bind(&key)
            .bind(&request)
            .bind(now)
            .execute(&self.pool)
            .await?;
            Ok(())
        })
    }

    fn claim_render(&self, worker: &str, lease_ms: i64) -> StoreFuture<'_, Option<RenderTask>> {
        let worker = worker.to_string();
        Box::pin(async move {
            let now = self.clock().await?;
            let sql = claim_sql(self.dialect, "render_jobs", "key", "", "key, request");
            let row: Option<(String, String)> = sqlx::query_as(&sql)
                .bind(now)
                .bind(&worker)
                .bind(now.saturating_add(lease_ms))
                .fetch_optional(&self.pool)
                .await?;
            Ok(row.map(|(key, request)| RenderTask { key, request }))
        })
    }

    fn renew_render(&self, key: &str, worker: &str, lease_ms: i64) -> StoreFuture<'_, bool> {
        let (key, worker) = (key.to_string(), worker.to_string());
        Box::pin(async move {
            let now = self.clock().await?;
            let renewed = sqlx::query(
                "UPDATE render_jobs SET lease_until_ms = $3, updated_ms = $4 \
                 WHERE key = $1 AND worker_id = $2 AND state = 'running'",
            )
            .bind(&key)
            .bind(&worker)
            .bind(now.saturating_add(lease_ms))
            .bind(now)
            .execute(&self.pool)
            .await?
            .rows_affected();
            Ok(renewed > 0)
        })
    }

    fn finish_render(
        &self,
        key: &str,
        worker: &str,
        outcome: RenderOutcome,
    ) -> StoreFuture<'_, bool> {
        let (key, worker) = (key.to_string(), worker.to_string());
        Box::pin(async move {
            let state = match outcome {
                RenderOutcome::Done { .. } => "done",
                RenderOutcome::Failed { .. } => "failed",
            };
            let now = self.clock().await?;
            let finished = sqlx::query(
                "UPDATE render_jobs SET state = $3, outcome = $4, updated_ms = $5, lease_until_ms = NULL \
                 WHERE key = $1 AND worker_id = $2 AND state = 'running'",
            )
            .bind(&key)
            .bind(&worker)
            .bind(state)
            .bind(encode("render outcome", &outcome)?)
            .bind(now)
            .execute(&self.pool)
            .await?
            .rows_affected();
            // Once per render, not per idle poll: forget what finished long ago.
            sqlx::query(
                "DELETE FROM render_jobs WHERE state IN ('done', 'failed') AND updated_ms < $1",
            )
            .bind(now - FINISHED_KEPT_MS)
            .execute(&self.pool)
            .await?;
            Ok(finished > 0)
        })
    }

    fn render_outcome(&self, key: &str) -> StoreFuture<'_, Option<RenderOutcome>> {
        let key = key.to_string();
        Box::pin(async move {
            let outcome: Option<Option<String>> =
                sqlx::query_scalar("SELECT outcome FROM render_jobs WHERE key = $1")
                    .bind(&key)
                    .fetch_optional(&self.pool)
                    .await?;
            outcome
                .flatten()
                .map(|text| json("render outcome", &text))
                .transpose()
        })
    }
}
