-- Teams, their API tokens (only SHA-256 hashes are stored), and ownership.
CREATE TABLE teams (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created_ms INTEGER NOT NULL
);

CREATE TABLE tokens (
    hash TEXT PRIMARY KEY,
    team_id TEXT NOT NULL REFERENCES teams(id),
    can_write INTEGER NOT NULL,
    created_ms INTEGER NOT NULL
);

-- NULL team: created without authentication (single-team mode, the demo library); such
-- materials are visible to every team.
ALTER TABLE materials ADD COLUMN team_id TEXT REFERENCES teams(id);
ALTER TABLE materials ADD COLUMN shared INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN team_id TEXT REFERENCES teams(id);
