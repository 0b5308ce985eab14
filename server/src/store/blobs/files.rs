//! The `file://` backend: blobs as files under one directory, by their key
//! (`blobs/ab/abcdef…`, `previews/KEY.png`). A staged upload is renamed into place and
//! a cache entry is written to a temporary file first, so a reader never sees a partial
//! blob and a crash leaves at most a stray temporary file.

use std::path::{Path, PathBuf};

use crate::store::{StoreError, StoreResult};

#[derive(Debug, Clone)]
pub struct FileBlobs {
    root: PathBuf,
}

/// The error of an I/O step at `path`.
fn at(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + use<> {
    let path = path.to_path_buf();
    move |source| StoreError::Blob { path, source }
}

impl FileBlobs {
    /// Blobs under `root` (created 0700).
    pub fn open(root: PathBuf) -> StoreResult<FileBlobs> {
        let blobs = root.join("blobs");
        std::fs::create_dir_all(&blobs).map_err(at(&blobs))?;
        restrict(&blobs, 0o700);
        Ok(FileBlobs { root })
    }

    fn path(&self, key: &str) -> PathBuf {
        self.root.join(key)
    }

    pub async fn read(&self, key: &str) -> StoreResult<Vec<u8>> {
        let path = self.path(key);
        tokio::fs::read(&path).await.map_err(at(&path))
    }

    /// The bytes under `key`, `None` when there are none (any I/O error included:
    /// for caches, which recompute what they cannot read).
    pub async fn read_if_present(&self, key: &str) -> Option<Vec<u8>> {
        tokio::fs::read(self.path(key)).await.ok()
    }

    pub async fn exists(&self, key: &str) -> bool {
        tokio::fs::try_exists(self.path(key)).await.unwrap_or(false)
    }

    /// Moves a staged (already fsynced) file into place under `key`; a blob already
    /// present wins and the staged file is removed.
    pub fn commit(&self, key: &str, staged: &Path) -> StoreResult<()> {
        let target = self.path(key);
        if target.exists() {
            std::fs::remove_file(staged).map_err(at(staged))?;
            return Ok(());
        }
        let dir = target.parent().unwrap_or(&self.root).to_path_buf();
        std::fs::create_dir_all(&dir).map_err(at(&dir))?;
        restrict(&dir, 0o700);
        std::fs::rename(staged, &target).map_err(at(&target))?;
        restrict(&target, 0o600);
        // Make the rename itself durable.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }

    /// Writes `bytes` under `key` through a temporary file and a rename; the file is
    /// created 0600 and its directory is 0700, as every stored blob is.
    pub async fn write(&self, key: &str, bytes: &[u8]) -> StoreResult<()> {
        use tokio::io::AsyncWriteExt as _;
        let target = self.path(key);
        let dir = target.parent().unwrap_or(&self.root).to_path_buf();
        tokio::fs::create_dir_all(&dir).await.map_err(at(&dir))?;
        restrict(&dir, 0o700);
        let tmp = dir.join(format!(".{}.tmp", crate::store::new_id()));
        let mut options = tokio::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        options.mode(0o600);
        let mut file = options.open(&tmp).await.map_err(at(&tmp))?;
        file.write_all(bytes).await.map_err(at(&tmp))?;
        file.flush().await.map_err(at(&tmp))?;
        drop(file);
        tokio::fs::rename(&tmp, &target).await.map_err(at(&target))
    }
}

/// Sets `path`'s permission bits (Unix; best effort: a filesystem without them is left
/// as it is). Stored data is readable by the service's user only.
pub fn restrict(path: &Path, mode: u32) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        if let Err(e) = std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)) {
            tracing::warn!(path = %path.display(), error = %e, "could not restrict permissions");
        }
    }
    #[cfg(not(unix))]
    let _ = (path, mode);
}
