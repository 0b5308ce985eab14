-- Per-team measurements: the bytes stay deduplicated by hash (one `measurements` row,
-- one blob), and each team that uploaded them has its own record with its own name and
-- time. `team_id` '' is an upload without a team (single-team mode, the demo library):
-- visible to every team, as team-less materials are.
CREATE TABLE measurement_owners (
    measurement_id TEXT NOT NULL REFERENCES measurements(id),
    team_id TEXT NOT NULL DEFAULT '',
    name TEXT,
    created_ms INTEGER NOT NULL,
    PRIMARY KEY (measurement_id, team_id)
);

-- Measurements stored before this migration came without teams.
INSERT INTO measurement_owners (measurement_id, team_id, name, created_ms)
    SELECT id, '', name, created_ms FROM measurements;
