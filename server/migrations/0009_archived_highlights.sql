-- Highlights are archived as materials are (0008): out of the list, readable by id.
ALTER TABLE highlights ADD COLUMN archived INTEGER NOT NULL DEFAULT 0;
