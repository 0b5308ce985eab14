//! Content-addressed blobs on the local filesystem: `blobs/ab/abcdef…`. A blob is
//! written to a staging file, fsynced, then renamed into place, so a reader never sees
//! a partial blob and a crash leaves at most a stray staging file.

use std::path::{Path, PathBuf};

use super::{StoreError, StoreResult};

#[derive(Debug, Clone)]
pub struct Blobs {
    root: PathBuf,
}

impl Blobs {
    /// Opens the blob directories (created 0700).
    pub fn open(root: PathBuf) -> StoreResult<Blobs> {
        for dir in [root.join("staging"), root.join("blobs")] {
            std::fs::create_dir_all(&dir).map_err(|source| StoreError::Blob {
                path: dir.clone(),
                source,
            })?;
            restrict(&dir, 0o700);
        }
        Ok(Blobs { root })
    }

    /// Removes what a killed upload left in `staging/`. Only the server that takes
    /// uploads calls it, at its start, when nothing is being staged: a worker process
    /// sharing the directory must not, or it would delete an upload in flight.
    pub fn remove_staging_leftovers(&self) -> StoreResult<u64> {
        let staging = self.staging_dir();
        let leftovers = std::fs::read_dir(&staging).map_err(|source| StoreError::Blob {
            path: staging.clone(),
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
            tracing::warn!(files = removed, dir = %staging.display(), "removed staging leftovers of interrupted uploads");
        }
        Ok(removed)
    }

    pub fn staging_dir(&self) -> PathBuf {
        self.root.join("staging")
    }

    pub fn path(&self, id: &str) -> PathBuf {
        let prefix = id.get(..2).unwrap_or("xx");
        self.root.join("blobs").join(prefix).join(id)
    }

    /// Moves a staged (already fsynced) file into place under `id`; a blob already
    /// present wins and the staged file is removed.
    pub fn commit(&self, id: &str, staged: &Path) -> StoreResult<()> {
        let target = self.path(id);
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| StoreError::Blob { path, source }
        };
        if target.exists() {
            std::fs::remove_file(staged).map_err(io(staged))?;
            return Ok(());
        }
        let dir = target.parent().unwrap_or(&self.root).to_path_buf();
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        restrict(&dir, 0o700);
        std::fs::rename(staged, &target).map_err(io(&target))?;
        restrict(&target, 0o600);
        // Make the rename itself durable.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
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
