-- A goal sweep's standing over time (docs/ADAPTIVE.md, the dashboard's goal plot): per alpha
-- group, a row each time its standing, the sweep's done points or the round changed. Written with
-- the standing itself (`goal_sweeps`), in the same transaction, so the history and the standing
-- never disagree. What the done points cost is priced when read, at the rates measured then, so
-- every row of a history is priced alike.

CREATE TABLE goal_history (
    id          INTEGER PRIMARY KEY,
    sweep_id    INTEGER NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    -- The group, by its place in the goal's groups (the alpha axis's values, in order).
    grp         INTEGER NOT NULL CHECK (grp >= 0),
    -- The last round planned then.
    round       INTEGER NOT NULL CHECK (round >= 1),
    -- The sweep's points done then (the first that many done, in the order they finished).
    done_points INTEGER NOT NULL CHECK (done_points >= 0),
    -- The group's goal value, stated error and the error it must reach (NULL before a fit).
    value       REAL,
    error       REAL,
    bound       REAL,
    at          INTEGER NOT NULL
);

CREATE INDEX goal_history_by_sweep ON goal_history (sweep_id, grp, id);
