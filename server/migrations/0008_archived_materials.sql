-- Archived materials leave the library list but stay readable by id: a shader pasted
-- from one, or a scene that names it, keeps working. Restoring clears the flag.
ALTER TABLE materials ADD COLUMN archived INTEGER NOT NULL DEFAULT 0;
