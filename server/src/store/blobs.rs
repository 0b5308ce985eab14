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
    pub fn open(root: PathBuf) -> StoreResult<Blobs> {
        for dir in [root.join("staging"), root.join("blobs")] {
            std::fs::create_dir_all(&dir).map_err(|source| StoreError::Blob {
                path: dir.clone(),
                source,
            })?;
        }
        Ok(Blobs { root })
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
        std::fs::rename(staged, &target).map_err(io(&target))?;
        // Make the rename itself durable.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}
