-- Metadata and the job queue of the embedded store. Blobs (measurement bytes) live
-- on the filesystem under their SHA-256.
CREATE TABLE measurements (
    id TEXT PRIMARY KEY,
    format TEXT NOT NULL,
    name TEXT,
    bytes INTEGER NOT NULL,
    summary TEXT NOT NULL,
    created_ms INTEGER NOT NULL
);

CREATE TABLE jobs (
    id TEXT PRIMARY KEY,
    measurement_id TEXT NOT NULL REFERENCES measurements(id),
    request TEXT NOT NULL,
    state TEXT NOT NULL,
    progress TEXT NOT NULL DEFAULT '{}',
    material_id TEXT,
    error TEXT,
    created_ms INTEGER NOT NULL,
    updated_ms INTEGER NOT NULL
);
CREATE INDEX jobs_by_state ON jobs(state, created_ms);

CREATE TABLE materials (
    id TEXT PRIMARY KEY,
    measurement_id TEXT REFERENCES measurements(id),
    form TEXT NOT NULL,
    latest_version INTEGER NOT NULL,
    created_ms INTEGER NOT NULL
);

CREATE TABLE material_versions (
    material_id TEXT NOT NULL REFERENCES materials(id),
    version INTEGER NOT NULL,
    name TEXT NOT NULL,
    description TEXT NOT NULL,
    tags TEXT NOT NULL,
    document TEXT NOT NULL,
    report TEXT,
    created_ms INTEGER NOT NULL,
    PRIMARY KEY (material_id, version)
);
