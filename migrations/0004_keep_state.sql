-- A sweep asked to keep the point's final state (its fields, as an .npz archive under
-- <data-dir>/states/<point_id>.npz, served at /api/points/{id}/state.npz): the lease says so,
-- and the worker uploads the state before its result.
ALTER TABLE points ADD COLUMN keep_state INTEGER NOT NULL DEFAULT 0;
