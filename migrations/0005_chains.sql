-- Chains (a sweep's "continue_along"): a point that starts from another's end state names that
-- point in after_point, and is leased only once it is done. hand_on marks a point whose end
-- state a successor still needs: its worker uploads it before the result, to
-- <data-dir>/states/<point_id>.end, which is removed when no successor waits for it.
ALTER TABLE points ADD COLUMN after_point INTEGER REFERENCES points (id);
ALTER TABLE points ADD COLUMN hand_on INTEGER NOT NULL DEFAULT 0;
CREATE INDEX points_after ON points (after_point);
