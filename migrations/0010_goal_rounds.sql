-- Goal sweeps (docs/ADAPTIVE.md): where each one's goal stands, the rounds of points its planner
-- chose, and for each point its round and why it was chosen. A round's row and its points are
-- written in one transaction with the points themselves, so a server killed mid-round restarts
-- with the round whole or not at all; `(sweep_id, number)` is the key a second planning of the
-- same round runs into.

CREATE TABLE goal_sweeps (
    sweep_id    INTEGER PRIMARY KEY REFERENCES sweeps (id) ON DELETE CASCADE,
    -- Why it stopped; NULL while its planner runs.
    reason      TEXT CHECK (reason IN ('met', 'budget', 'no_candidate')),
    -- At the last fit, of the group farthest from its goal: the goal's value, its stated error
    -- and the error it must reach (NULL until there is a fit).
    value       REAL,
    error       REAL,
    bound       REAL,
    -- Core-hours its done points took, at the cost rates measured then.
    core_hours  REAL    NOT NULL DEFAULT 0,
    updated_at  INTEGER NOT NULL
);

CREATE TABLE rounds (
    sweep_id    INTEGER NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    number      INTEGER NOT NULL CHECK (number >= 1),
    -- running: some of its points are waiting or running; landed: all are done, failed or cancelled.
    state       TEXT    NOT NULL DEFAULT 'running' CHECK (state IN ('running', 'landed')),
    planned     INTEGER NOT NULL,
    -- Core-hours the planner expected its points to cost.
    predicted_core_hours REAL NOT NULL,
    -- Why the goal stopped after this round (the last round only).
    reason      TEXT CHECK (reason IN ('met', 'budget', 'no_candidate')),
    planned_at  INTEGER NOT NULL,
    PRIMARY KEY (sweep_id, number)
);

CREATE TABLE round_points (
    sweep_id    INTEGER NOT NULL,
    point_id    INTEGER NOT NULL REFERENCES points (id) ON DELETE CASCADE,
    number      INTEGER NOT NULL,
    -- Why the planner chose it (`initial design`, `new rate: ...`, `more at this rate: ...`).
    why         TEXT    NOT NULL,
    PRIMARY KEY (sweep_id, point_id),
    FOREIGN KEY (sweep_id, number) REFERENCES rounds (sweep_id, number) ON DELETE CASCADE
);
