-- A goal sweep's standing over time (docs/ADAPTIVE.md, the dashboard's goal plot): per alpha
-- group, a row each time its standing, the core-hours its done points took or the round changed.
-- Written with the standing itself (`goal_sweeps`), in the same transaction, so the history and
-- the standing never disagree.

CREATE TABLE goal_history (
    id          INTEGER PRIMARY KEY,
    sweep_id    INTEGER NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    -- The group, by its place in the goal's groups (the alpha axis's values, in order).
    grp         INTEGER NOT NULL CHECK (grp >= 0),
    -- The last round planned then.
    round       INTEGER NOT NULL CHECK (round >= 1),
    -- Core-hours the sweep's done points took then, at the cost rates measured then.
    core_hours  REAL    NOT NULL CHECK (core_hours >= 0),
    -- The group's goal value, stated error and the error it must reach (NULL before a fit).
    value       REAL,
    error       REAL,
    bound       REAL,
    at          INTEGER NOT NULL
);

CREATE INDEX goal_history_by_sweep ON goal_history (sweep_id, grp, id);
