-- The PostgreSQL schema: the same tables as the embedded SQLite store after all of its
-- migrations (server/migrations), in one step. Integers are BIGINT and booleans are
-- BIGINT 0/1, as SQLite stores them, so that one set of queries serves both.
CREATE TABLE teams (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created_ms BIGINT NOT NULL
);

CREATE TABLE tokens (
    hash TEXT PRIMARY KEY,
    team_id TEXT NOT NULL REFERENCES teams(id),
    can_write BIGINT NOT NULL,
    created_ms BIGINT NOT NULL,
    admin BIGINT NOT NULL DEFAULT 0
);

CREATE TABLE measurements (
    id TEXT PRIMARY KEY,
    format TEXT NOT NULL,
    name TEXT,
    bytes BIGINT NOT NULL,
    summary TEXT NOT NULL,
    created_ms BIGINT NOT NULL
);

CREATE TABLE measurement_owners (
    measurement_id TEXT NOT NULL REFERENCES measurements(id),
    team_id TEXT NOT NULL DEFAULT '',
    name TEXT,
    created_ms BIGINT NOT NULL,
    PRIMARY KEY (measurement_id, team_id)
);

CREATE TABLE jobs (
    id TEXT PRIMARY KEY,
    measurement_id TEXT NOT NULL REFERENCES measurements(id),
    request TEXT NOT NULL,
    state TEXT NOT NULL,
    progress TEXT NOT NULL DEFAULT '{}',
    material_id TEXT,
    error TEXT,
    created_ms BIGINT NOT NULL,
    updated_ms BIGINT NOT NULL,
    team_id TEXT REFERENCES teams(id),
    worker_id TEXT,
    lease_until_ms BIGINT,
    cancel_requested BIGINT NOT NULL DEFAULT 0,
    last_event TEXT
);
CREATE INDEX jobs_by_state ON jobs(state, created_ms);
CREATE INDEX jobs_by_update ON jobs(updated_ms);

CREATE TABLE materials (
    id TEXT PRIMARY KEY,
    measurement_id TEXT REFERENCES measurements(id),
    form TEXT NOT NULL,
    latest_version BIGINT NOT NULL,
    created_ms BIGINT NOT NULL,
    team_id TEXT REFERENCES teams(id),
    shared BIGINT NOT NULL DEFAULT 0
);

CREATE TABLE material_versions (
    material_id TEXT NOT NULL REFERENCES materials(id),
    version BIGINT NOT NULL,
    name TEXT NOT NULL,
    description TEXT NOT NULL,
    tags TEXT NOT NULL,
    document TEXT NOT NULL,
    report TEXT,
    created_ms BIGINT NOT NULL,
    note TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (material_id, version)
);

CREATE TABLE highlights (
    id TEXT PRIMARY KEY,
    team_id TEXT REFERENCES teams(id),
    shared BIGINT NOT NULL DEFAULT 0,
    latest_version BIGINT NOT NULL,
    created_ms BIGINT NOT NULL
);

CREATE TABLE highlight_versions (
    highlight_id TEXT NOT NULL REFERENCES highlights(id),
    version BIGINT NOT NULL,
    name TEXT NOT NULL,
    tags TEXT NOT NULL,
    base_version BIGINT NOT NULL,
    edits TEXT NOT NULL,
    asset TEXT NOT NULL,
    created_ms BIGINT NOT NULL,
    note TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (highlight_id, version)
);
