-- The newest valid snapshot of a running point (core/src/snapshot.rs), kept so that a new lease
-- of the point resumes from it. The bytes are a file, <data-dir>/snapshots/<point_id>.snap,
-- replaced atomically; this row says where the run was when it was taken. Deleted with the
-- file when the point is done or fails for good.
CREATE TABLE snapshots (
    point_id  INTEGER PRIMARY KEY REFERENCES points (id),
    -- Steps per replica done, the strain of the first replica, the fraction of the plan.
    steps     INTEGER NOT NULL,
    strain    REAL    NOT NULL,
    fraction  REAL    NOT NULL,
    bytes     INTEGER NOT NULL,
    worker    TEXT,
    saved_at  INTEGER NOT NULL
);

-- Leases of a point that resumed from a snapshot.
ALTER TABLE points ADD COLUMN resumes INTEGER NOT NULL DEFAULT 0;
