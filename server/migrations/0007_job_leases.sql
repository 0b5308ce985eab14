-- Job leases: the worker that runs a job (so a job records who ran it), the time its
-- lease ends (a worker renews it with every progress write; a job whose lease ran out
-- is claimed again), a cancel request that reaches a worker in another process, and
-- the last progress event, which an API server streams for a fit it does not run.
ALTER TABLE jobs ADD COLUMN worker_id TEXT;
ALTER TABLE jobs ADD COLUMN lease_until_ms INTEGER;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN last_event TEXT;
CREATE INDEX jobs_by_update ON jobs(updated_ms);
