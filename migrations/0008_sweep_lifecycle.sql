-- A sweep's lifecycle (PATCH and DELETE /api/sweeps/{id}): its tags (a JSON array of distinct
-- strings, each 1-40 of A-Z a-z 0-9 _ . : -), a free-text note, and when it was archived
-- (archived sweeps are left out of the list unless asked for).
ALTER TABLE sweeps ADD COLUMN tags_json TEXT NOT NULL DEFAULT '[]';
ALTER TABLE sweeps ADD COLUMN note TEXT NOT NULL DEFAULT '';
ALTER TABLE sweeps ADD COLUMN archived_at INTEGER;

-- The highest id a deleted sweep or point had: new rows are numbered above it, so an id in a
-- link, a note or a worker's report never names another sweep or point later.
CREATE TABLE removed_ids (
    tbl     TEXT    PRIMARY KEY CHECK (tbl IN ('sweeps', 'points')),
    max_id  INTEGER NOT NULL
);

CREATE TRIGGER sweeps_removed AFTER DELETE ON sweeps BEGIN
    INSERT INTO removed_ids (tbl, max_id) VALUES ('sweeps', OLD.id)
    ON CONFLICT (tbl) DO UPDATE SET max_id = max(max_id, excluded.max_id);
END;

CREATE TRIGGER points_removed AFTER DELETE ON points BEGIN
    INSERT INTO removed_ids (tbl, max_id) VALUES ('points', OLD.id)
    ON CONFLICT (tbl) DO UPDATE SET max_id = max(max_id, excluded.max_id);
END;
