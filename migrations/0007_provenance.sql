-- Provenance of a result (the worker's build, machine and run: protocol's `Provenance`), as the
-- worker sent it with the result. NULL for results from before it was sent, and for points not
-- done.
ALTER TABLE points ADD COLUMN provenance_json TEXT;
