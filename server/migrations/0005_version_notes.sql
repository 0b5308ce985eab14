-- A note on every version: what the edit was for ("warmer rim", "revert to v2"),
-- written by whoever saved it. Versions from before notes existed have none.
ALTER TABLE material_versions ADD COLUMN note TEXT NOT NULL DEFAULT '';
ALTER TABLE highlight_versions ADD COLUMN note TEXT NOT NULL DEFAULT '';
