-- Highlights are archived as materials are (0002): out of the list, readable by id.
ALTER TABLE highlights ADD COLUMN archived BIGINT NOT NULL DEFAULT 0;
