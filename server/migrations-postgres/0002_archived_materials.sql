-- Archived materials leave the library list but stay readable by id (as SQLite's 0008).
ALTER TABLE materials ADD COLUMN archived BIGINT NOT NULL DEFAULT 0;
