-- Sweeps, the points they expand into, and the results workers report.
-- Times are Unix milliseconds (INTEGER). See README.md in this folder: an applied migration is
-- never edited.

CREATE TABLE sweeps (
    id            INTEGER PRIMARY KEY,
    name          TEXT    NOT NULL,
    -- The sweep spec as submitted (JSON).
    spec_json     TEXT    NOT NULL,
    created_at    INTEGER NOT NULL,
    cancelled_at  INTEGER
);

-- A point is shared by every sweep that asks for it: `key` is sha256(canonical JSON of the
-- normalized point spec + solver version), so an identical point is stored and run once.
CREATE TABLE points (
    id                INTEGER PRIMARY KEY,
    key               TEXT    NOT NULL UNIQUE,
    -- The normalized point spec (every default filled in), canonical JSON.
    spec_json         TEXT    NOT NULL,
    seed              INTEGER NOT NULL,
    solver_version    TEXT    NOT NULL,
    status            TEXT    NOT NULL DEFAULT 'queued'
                      CHECK (status IN ('queued', 'leased', 'done', 'failed', 'cancelled')),
    attempts          INTEGER NOT NULL DEFAULT 0,
    lease_id          TEXT,
    worker            TEXT,
    lease_expires_at  INTEGER,
    progress          REAL    NOT NULL DEFAULT 0,
    phase             TEXT,
    last_error        TEXT,
    -- The outcome without its series and maps: scalars with errors, stationarity, warnings, steps.
    result_json       TEXT,
    -- The time series, JSON array of rows (columns: observe::SERIES_COLUMNS).
    series_json       TEXT,
    created_at        INTEGER NOT NULL,
    updated_at        INTEGER NOT NULL,
    finished_at       INTEGER
);

CREATE INDEX points_queue ON points (status, id);

CREATE TABLE sweep_points (
    sweep_id  INTEGER NOT NULL REFERENCES sweeps (id),
    point_id  INTEGER NOT NULL REFERENCES points (id),
    -- Order of the point in the sweep's expansion.
    position  INTEGER NOT NULL,
    -- Whether the point was already done when this sweep asked for it.
    reused    INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (sweep_id, point_id)
);

CREATE INDEX sweep_points_point ON sweep_points (point_id);

-- Series rows sent with heartbeats while a point runs, so the dashboard can plot it live;
-- replaced by points.series_json when the point is done.
CREATE TABLE partial_series (
    point_id  INTEGER NOT NULL REFERENCES points (id),
    seq       INTEGER NOT NULL,
    row_json  TEXT    NOT NULL,
    PRIMARY KEY (point_id, seq)
);

CREATE TABLE maps (
    point_id  INTEGER NOT NULL REFERENCES points (id),
    name      TEXT    NOT NULL,
    l         INTEGER NOT NULL,
    -- NumPy .npy bytes (float64, L x L, C order, axis 0 = x).
    npy       BLOB    NOT NULL,
    PRIMARY KEY (point_id, name)
);
