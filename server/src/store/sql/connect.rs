//! Opening the SQL store: which dialect a `--database-url` speaks, the connection pool
//! (SQLite: WAL, foreign keys, a busy timeout) and each dialect's embedded migrations.

use std::path::Path;

use sqlx::any::AnyPoolOptions;

use super::super::blobs::{self, Blobs};
use super::super::{StoreError, StoreResult};
use super::SqlStore;

/// Where SQLite and PostgreSQL need different SQL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    Sqlite,
    Postgres,
}

impl Dialect {
    /// The dialect of a `--database-url`.
    pub fn of_url(url: &str) -> StoreResult<Dialect> {
        if url.starts_with("sqlite:") {
            Ok(Dialect::Sqlite)
        } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            Ok(Dialect::Postgres)
        } else {
            Err(StoreError::Invalid {
                what: "database URL".into(),
                message: format!(
                    "{:?} is neither sqlite://… nor postgres://…",
                    url.split('@').next_back().unwrap_or(url)
                ),
            })
        }
    }
}

impl SqlStore {
    /// Opens (creating if needed) the embedded store in `data_dir`: `specula.db` and
    /// the blobs beside it.
    pub async fn open(data_dir: &Path) -> StoreResult<SqlStore> {
        SqlStore::connect(None, None, data_dir).await
    }

    /// Opens the store on `database_url` (`sqlite://…` or `postgres://…`; `None`: the
    /// embedded SQLite file in `data_dir`), runs its migrations, and keeps the blobs on
    /// the backend `blob_url` names (`file://…` or `s3://…`; `None`: `data_dir`).
    pub async fn connect(
        database_url: Option<&str>,
        blob_url: Option<&str>,
        data_dir: &Path,
    ) -> StoreResult<SqlStore> {
        sqlx::any::install_default_drivers();
        std::fs::create_dir_all(data_dir).map_err(|source| StoreError::Blob {
            path: data_dir.to_path_buf(),
            source,
        })?;
        let url = database_url.map_or_else(
            || {
                format!(
                    "sqlite://{}?mode=rwc",
                    data_dir.join("specula.db").display()
                )
            },
            str::to_string,
        );
        let dialect = Dialect::of_url(&url)?;
        let blobs = Blobs::open(blob_url, data_dir)?;
        let pool = match dialect {
            Dialect::Sqlite => {
                AnyPoolOptions::new()
                    .max_connections(8)
                    .after_connect(|conn, _| {
                        Box::pin(async move {
                            use sqlx::Executor as _;
                            conn.execute(
                                "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; \
                                 PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 5000;",
                            )
                            .await?;
                            Ok(())
                        })
                    })
                    .connect(&url)
                    .await?
            }
            Dialect::Postgres => {
                AnyPoolOptions::new()
                    .max_connections(16)
                    .connect(&url)
                    .await?
            }
        };
        match dialect {
            Dialect::Sqlite => sqlx::migrate!("./migrations").run(&pool).await?,
            Dialect::Postgres => sqlx::migrate!("./migrations-postgres").run(&pool).await?,
        }
        blobs::restrict(data_dir, 0o700);
        for file in ["specula.db", "specula.db-wal", "specula.db-shm"] {
            let path = data_dir.join(file);
            if path.exists() {
                blobs::restrict(&path, 0o600);
            }
        }
        let store = SqlStore {
            pool,
            dialect,
            database_url: url,
            blobs,
            teams: Default::default(),
            undecodable: Default::default(),
        };
        super::listing::fill_missing(&store).await?;
        Ok(store)
    }

    /// The database URL this store was opened on (it may hold credentials).
    pub fn database_url(&self) -> &str {
        &self.database_url
    }

    /// The store's clock, ms since the Unix epoch: the database server's on PostgreSQL,
    /// so that the leases and change times that processes on different machines write
    /// are on one clock (a worker whose own clock runs ahead cannot take a live lease);
    /// this process's on the embedded SQLite store, its only process.
    pub async fn clock(&self) -> StoreResult<i64> {
        match self.dialect {
            Dialect::Sqlite => Ok(super::super::now_ms()),
            Dialect::Postgres => Ok(sqlx::query_scalar(
                "SELECT CAST(FLOOR(EXTRACT(EPOCH FROM clock_timestamp()) * 1000) AS BIGINT)",
            )
            .fetch_one(&self.pool)
            .await?),
        }
    }

    /// A transaction that writes. On SQLite it takes the write lock when it begins
    /// (`BEGIN IMMEDIATE`), so the busy timeout queues concurrent writers: a deferred
    /// transaction that reads first and then writes is refused at once ("database is
    /// locked") when another writer got in between, which the timeout cannot help.
    pub(in crate::store) async fn begin_write(
        &self,
    ) -> StoreResult<sqlx::Transaction<'static, sqlx::Any>> {
        Ok(match self.dialect {
            Dialect::Sqlite => self.pool.begin_with("BEGIN IMMEDIATE").await?,
            Dialect::Postgres => self.pool.begin().await?,
        })
    }

    /// Which SQL dialect the database speaks.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }
}
