-- Extensions (POST /api/points/{id}/extend): a point with tighter targets or a larger budget
-- that goes on from the final snapshot of the point it extends (<data-dir>/states/<id>.final,
-- kept for points whose sweep asked to keep their state) instead of running from its start.
ALTER TABLE points ADD COLUMN extends_point INTEGER REFERENCES points (id);
