-- Admin tokens: a read-write token that may also change items from before teams
-- existed (the demo library, single-team uploads), which are read-only to other tokens.
ALTER TABLE tokens ADD COLUMN admin INTEGER NOT NULL DEFAULT 0;
