-- Each version's listing figures (Elog and its floor, E∞, coefficients, provenance
-- marker) as one small JSON object, written with the version, so that the library
-- listing reads no document. Versions from before are filled in when the store opens.
ALTER TABLE material_versions ADD COLUMN listing TEXT;
