-- Highlight assets (SPEC §9): versioned like materials; each version keeps the edits
-- that made it from the one before, so edits replay and undo.
CREATE TABLE highlights (
    id TEXT PRIMARY KEY,
    team_id TEXT REFERENCES teams(id),
    shared INTEGER NOT NULL DEFAULT 0,
    latest_version INTEGER NOT NULL,
    created_ms INTEGER NOT NULL
);

CREATE TABLE highlight_versions (
    highlight_id TEXT NOT NULL REFERENCES highlights(id),
    version INTEGER NOT NULL,
    name TEXT NOT NULL,
    tags TEXT NOT NULL,
    base_version INTEGER NOT NULL,
    edits TEXT NOT NULL,
    asset TEXT NOT NULL,
    created_ms INTEGER NOT NULL,
    PRIMARY KEY (highlight_id, version)
);
