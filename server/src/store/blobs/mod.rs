//! Where the store keeps bytes: measurement blobs (content addressed, immutable) and
//! the render cache (previews, plots, comparisons, under the content hash of what was
//! rendered), on one of two backends chosen by `--blob-url`: a directory (`file://`,
//! the default, in the data directory) or an S3-compatible object store (`s3://`).
//! **Both backends lay bytes out by the same keys** (`blobs/ab/abcdef…`,
//! `previews/KEY.EXT`), and nothing outside this module sees a blob's path. Uploads are
//! staged on local disk (`staging/` in the data directory) while they are hashed and
//! validated; the staged file is then moved or put into the backend, before the row
//! that names it exists.

mod files;
mod objects;

use std::path::{Path, PathBuf};

use files::FileBlobs;
pub use files::restrict;
use objects::ObjectBlobs;

use super::{StoreError, StoreResult};

#[derive(Debug, Clone)]
enum Backend {
    Files(FileBlobs),
    Objects(ObjectBlobs),
}

/// The blob store and the local staging directory of uploads.
#[derive(Debug, Clone)]
pub struct Blobs {
    staging: PathBuf,
    backend: Backend,
    /// The backend's URL, for logs.
    url: String,
}

/// The key of a measurement's bytes. Ids are hex hashes; anything else is refused, so
/// that no id can name a key outside `blobs/`.
fn measurement_key(id: &str) -> StoreResult<String> {
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(StoreError::Invalid {
            what: "measurement id".into(),
            message: format!("{id:?} is not a hex content hash"),
        });
    }
    Ok(format!("blobs/{}/{id}", &id[..id.len().min(2)]))
}

impl Blobs {
    /// The backend `url` names (`file://PATH` or `s3://BUCKET/PREFIX`; `None`: the
    /// data directory), with uploads staged in `data_dir/staging` (created 0700).
    pub fn open(url: Option<&str>, data_dir: &Path) -> StoreResult<Blobs> {
        let staging = data_dir.join("staging");
        std::fs::create_dir_all(&staging).map_err(|source| StoreError::Blob {
            path: staging.clone(),
            source,
        })?;
        restrict(&staging, 0o700);
        let (backend, url) = match url {
            None => (
                Backend::Files(FileBlobs::open(data_dir.to_path_buf())?),
                format!("file://{}", data_dir.display()),
            ),
            Some(url) if url.starts_with("file://") => {
                let root = PathBuf::from(&url["file://".len()..]);
                (Backend::Files(FileBlobs::open(root)?), url.to_string())
            }
            Some(url) if url.starts_with("s3://") => {
                (Backend::Objects(ObjectBlobs::open(url)?), url.to_string())
            }
            Some(url) => {
                return Err(StoreError::Invalid {
                    what: "blob URL".into(),
                    message: format!("{url:?}: expected file://PATH or s3://BUCKET/PREFIX"),
                });
            }
        };
        Ok(Blobs {
            staging,
            backend,
            url,
        })
    }

    /// The backend's URL (`file://…` or `s3://…`).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// A local directory for staging uploads.
    pub fn staging_dir(&self) -> PathBuf {
        self.staging.clone()
    }

    /// Removes what a killed upload left in `staging/`. Only the server that takes
    /// uploads calls it, at its start, when nothing is being staged: a worker process
    /// sharing the directory must not, or it would delete an upload in flight.
    pub fn remove_staging_leftovers(&self) -> StoreResult<u64> {
        let leftovers = std::fs::read_dir(&self.staging).map_err(|source| StoreError::Blob {
            path: self.staging.clone(),
            source,
        })?;
        let mut removed = 0u64;
        for entry in leftovers.flatten() {
            if entry.file_type().is_ok_and(|t| t.is_file())
                && std::fs::remove_file(entry.path()).is_ok()
            {
                removed += 1;
            }
        }
        if removed > 0 {
            tracing::warn!(files = removed, dir = %self.staging.display(), "removed staging leftovers of interrupted uploads");
        }
        Ok(removed)
    }

    /// Moves (files) or puts (objects) a staged, fsynced upload under measurement `id`;
    /// bytes already stored under it win and the staged file is removed.
    pub async fn commit_measurement(&self, id: &str, staged: &Path) -> StoreResult<()> {
        let key = measurement_key(id)?;
        match &self.backend {
            Backend::Files(files) => {
                let (files, staged) = (files.clone(), staged.to_path_buf());
                tokio::task::spawn_blocking(move || files.commit(&key, &staged))
                    .await
                    .map_err(|e| StoreError::Invalid {
                        what: "measurement".into(),
                        message: format!("the commit task failed: {e}"),
                    })?
            }
            Backend::Objects(objects) => objects.commit(&key, staged).await,
        }
    }

    /// A measurement's bytes, as they were uploaded.
    pub async fn measurement(&self, id: &str) -> StoreResult<Vec<u8>> {
        let key = measurement_key(id)?;
        match &self.backend {
            Backend::Files(files) => files.read(&key).await,
            Backend::Objects(objects) => objects.read(&key).await,
        }
    }

    /// The render cache, on the same backend: shared by every process on this store.
    pub fn cache(&self) -> Cache {
        Cache {
            backend: self.backend.clone(),
        }
    }
}

/// Rendered bytes by content key (`KEY.EXT`, the hex hash of everything that determines
/// them): a hit is never stale, and a miss or an unreadable entry is recomputed.
#[derive(Debug, Clone)]
pub struct Cache {
    backend: Backend,
}

impl Cache {
    fn key(name: &str) -> String {
        format!("previews/{name}")
    }

    /// The bytes cached as `name`, if any.
    pub async fn get(&self, name: &str) -> Option<Vec<u8>> {
        let key = Cache::key(name);
        match &self.backend {
            Backend::Files(files) => files.read_if_present(&key).await,
            Backend::Objects(objects) => objects.read_if_present(&key).await,
        }
    }

    pub async fn contains(&self, name: &str) -> bool {
        let key = Cache::key(name);
        match &self.backend {
            Backend::Files(files) => files.exists(&key).await,
            Backend::Objects(objects) => objects.exists(&key).await,
        }
    }

    /// Caches `bytes` as `name`.
    pub async fn put(&self, name: &str, bytes: Vec<u8>) -> StoreResult<()> {
        let key = Cache::key(name);
        match &self.backend {
            Backend::Files(files) => files.write(&key, &bytes).await,
            Backend::Objects(objects) => objects.write(&key, bytes).await,
        }
    }
}
