//! Teams and API tokens in the SQL backend. Only a token's SHA-256 is stored; the
//! id `admin list-tokens` shows is a prefix of that hash, so listing reveals nothing
//! that authenticates.

use sqlx::Row;

use super::super::{
    DeletedTeam, StoreFuture, TEAMS_RECHECK_MS, TOKEN_ID_HEX, TeamStore, TokenAccess, TokenGrant,
    TokenInfo, new_id, new_token, now_ms, token_hash,
};
use super::SqlStore;

impl TeamStore for SqlStore {
    fn create_team(&self, name: &str) -> StoreFuture<'_, proto::Team> {
        let name = name.to_string();
        Box::pin(async move {
            let team = proto::Team { id: new_id(), name };
            sqlx::query("INSERT INTO teams (id, name, created_ms) VALUES ($1, $2, $3)")
                .bind(&team.id)
                .bind(&team.name)
                .bind(now_ms())
                .execute(&self.pool)
                .await?;
            self.teams
                .exist
                .store(true, std::sync::atomic::Ordering::Relaxed);
            Ok(team)
        })
    }

    fn team_by_name(&self, name: &str) -> StoreFuture<'_, Option<proto::Team>> {
        let name = name.to_string();
        Box::pin(async move {
            let row = sqlx::query("SELECT id, name FROM teams WHERE name = $1")
                .bind(&name)
                .fetch_optional(&self.pool)
                .await?;
            row.map(|r| {
                Ok(proto::Team {
                    id: r.try_get("id")?,
                    name: r.try_get("name")?,
                })
            })
            .transpose()
        })
    }

    fn team_count(&self) -> StoreFuture<'_, u64> {
        Box::pin(async move {
            let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM teams")
                .fetch_one(&self.pool)
                .await?;
            Ok(n as u64)
        })
    }

    fn has_teams(&self) -> StoreFuture<'_, bool> {
        use std::sync::atomic::Ordering;
        Box::pin(async move {
            let seen = &self.teams;
            if seen.exist.load(Ordering::Relaxed) {
                return Ok(true);
            }
            let now = now_ms();
            if now - seen.checked_ms.load(Ordering::Relaxed) < TEAMS_RECHECK_MS {
                return Ok(false);
            }
            let exist = self.team_count().await? > 0;
            seen.exist.fetch_or(exist, Ordering::Relaxed);
            seen.checked_ms.store(now, Ordering::Relaxed);
            Ok(exist)
        })
    }

    fn create_token(&self, team_id: &str, access: TokenAccess) -> StoreFuture<'_, String> {
        let team_id = team_id.to_string();
        Box::pin(async move {
            let token = new_token()?;
            sqlx::query(
                "INSERT INTO tokens (hash, team_id, can_write, created_ms, admin) VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(token_hash(&token))
            .bind(&team_id)
            .bind(i64::from(access.can_write()))
            .bind(now_ms())
            .bind(i64::from(access == TokenAccess::Admin))
            .execute(&self.pool)
            .await?;
            Ok(token)
        })
    }

    fn token_grant(&self, token: &str) -> StoreFuture<'_, Option<TokenGrant>> {
        let hash = token_hash(token);
        Box::pin(async move {
            // Joined with its team: a token whose team row is gone grants nothing.
            let row = sqlx::query(
                "SELECT t.team_id, t.can_write, t.admin FROM tokens t JOIN teams m ON m.id = t.team_id WHERE t.hash = $1",
            )
                .bind(&hash)
                .fetch_optional(&self.pool)
                .await?;
            row.map(|r| {
                Ok(TokenGrant {
                    team: r.try_get("team_id")?,
                    access: access_of(&r)?,
                })
            })
            .transpose()
        })
    }

    fn tokens(&self) -> StoreFuture<'_, Vec<TokenInfo>> {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT t.hash, t.can_write, t.admin, t.created_ms, m.id AS team_id, m.name AS team_name \
                 FROM tokens t JOIN teams m ON m.id = t.team_id ORDER BY t.created_ms, t.hash",
            )
            .fetch_all(&self.pool)
            .await?;
            rows.iter()
                .map(|r| {
                    let hash: String = r.try_get("hash")?;
                    Ok(TokenInfo {
                        id: hash.chars().take(TOKEN_ID_HEX).collect(),
                        team: proto::Team {
                            id: r.try_get("team_id")?,
                            name: r.try_get("team_name")?,
                        },
                        access: access_of(r)?,
                        created_ms: r.try_get("created_ms")?,
                    })
                })
                .collect()
        })
    }

    fn revoke_token(&self, id_or_token: &str) -> StoreFuture<'_, u64> {
        let given = id_or_token.trim().to_string();
        Box::pin(async move {
            let query = if given.starts_with("spk_") {
                sqlx::query("DELETE FROM tokens WHERE hash = $1").bind(token_hash(&given))
            } else if given.len() == TOKEN_ID_HEX && given.chars().all(|c| c.is_ascii_hexdigit()) {
                sqlx::query("DELETE FROM tokens WHERE substr(hash, 1, CAST($2 AS INTEGER)) = $1")
                    .bind(given.to_ascii_lowercase())
                    .bind(TOKEN_ID_HEX as i64)
            } else {
                return Ok(0);
            };
            Ok(query.execute(&self.pool).await?.rows_affected())
        })
    }

    fn delete_team(&self, team_id: &str) -> StoreFuture<'_, Option<DeletedTeam>> {
        let team = team_id.to_string();
        Box::pin(async move {
            let mut tx = self.begin_write().await?;
            let found: Option<String> = sqlx::query_scalar("SELECT id FROM teams WHERE id = $1")
                .bind(&team)
                .fetch_optional(&mut *tx)
                .await?;
            if found.is_none() {
                return Ok(None);
            }
            // Children first: versions before their items, everything before the team.
            let mut run = async |sql: &str| -> Result<u64, sqlx::Error> {
                Ok(sqlx::query(sql)
                    .bind(&team)
                    .execute(&mut *tx)
                    .await?
                    .rows_affected())
            };
            let deleted = DeletedTeam {
                tokens: run("DELETE FROM tokens WHERE team_id = $1").await?,
                jobs: run("DELETE FROM jobs WHERE team_id = $1").await?,
                materials: {
                    run("DELETE FROM material_versions WHERE material_id IN (SELECT id FROM materials WHERE team_id = $1)")
                        .await?;
                    run("DELETE FROM materials WHERE team_id = $1").await?
                },
                highlights: {
                    run("DELETE FROM highlight_versions WHERE highlight_id IN (SELECT id FROM highlights WHERE team_id = $1)")
                        .await?;
                    run("DELETE FROM highlights WHERE team_id = $1").await?
                },
                measurements: run("DELETE FROM measurement_owners WHERE team_id = $1").await?,
            };
            run("DELETE FROM teams WHERE id = $1").await?;
            tx.commit().await?;
            Ok(Some(deleted))
        })
    }
}

/// A token row's access: its `admin` and `can_write` columns.
fn access_of(r: &sqlx::any::AnyRow) -> Result<TokenAccess, sqlx::Error> {
    Ok(
        match (
            r.try_get::<i64, _>("admin")? != 0,
            r.try_get::<i64, _>("can_write")? != 0,
        ) {
            (true, _) => TokenAccess::Admin,
            (false, true) => TokenAccess::ReadWrite,
            (false, false) => TokenAccess::ReadOnly,
        },
    )
}
