-- Previews rendered by render worker processes (`specula-server worker --role render`):
-- a worker registers itself (and what draws: its renderer's description) every second,
-- and API servers queue a render here when one is alive, then wait for its outcome.
-- A render's key is the content hash of what it draws, and its PNG goes to the render
-- cache on the blob store under that key; a row whose lease ran out (its worker died)
-- is claimed again.
CREATE TABLE render_workers (
    id TEXT PRIMARY KEY,
    device TEXT NOT NULL,
    seen_ms BIGINT NOT NULL
);

CREATE TABLE render_jobs (
    key TEXT PRIMARY KEY,
    request TEXT NOT NULL,
    state TEXT NOT NULL,
    worker_id TEXT,
    lease_until_ms BIGINT,
    outcome TEXT,
    created_ms BIGINT NOT NULL,
    updated_ms BIGINT NOT NULL
);

CREATE INDEX render_jobs_claim ON render_jobs (state, created_ms);
