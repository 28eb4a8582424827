-- What a running point shows must not go back.
--
-- The series rows its workers had handed over when a snapshot was taken: a lease that resumes
-- from the snapshot keeps that many rows of `partial_series` (the resumed run sends the later
-- ones again), a lease that starts afresh keeps none. NULL for a snapshot kept before this
-- column: none are kept.
ALTER TABLE snapshots ADD COLUMN series_rows INTEGER;

-- The progress per second of the point's current lease, as its heartbeats measured it (a moving
-- average), for a running point's time left; NULL until a heartbeat of the lease moved it.
ALTER TABLE points ADD COLUMN progress_rate REAL;
