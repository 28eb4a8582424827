-- How each lease of a point ended, one row per lease, and whether it spent one of the point's
-- attempts (`points.attempts` counts the rows with `spent = 1`). `progress` is the fraction its
-- worker last reported (where a resumed lease started, if none). `ending`:
--   finished      its result was stored
--   no_end_state  its result came without the end state its chain needs: it runs again
--   failed        its worker reported a failure
--   released      its worker gave it back (told to stop)
--   expired       its worker stopped sending heartbeats while the server ran
--   restarted     the server restarted, and its worker never reported to the new one
--   cancelled     its sweep was cancelled
CREATE TABLE lease_endings (
    point_id   INTEGER NOT NULL REFERENCES points (id) ON DELETE CASCADE,
    lease_id   TEXT    NOT NULL,
    worker     TEXT,
    leased_at  INTEGER,
    ended_at   INTEGER NOT NULL,
    ending     TEXT    NOT NULL CHECK (ending IN ('finished', 'no_end_state', 'failed', 'released', 'expired',
                                                  'restarted', 'cancelled')),
    spent      INTEGER NOT NULL CHECK (spent IN (0, 1)),
    progress   REAL    NOT NULL,
    reason     TEXT
);

CREATE INDEX lease_endings_point ON lease_endings (point_id);
