-- When the point's current (or last) lease began, Unix milliseconds: a done point's
-- `finished_at - leased_at` is how long its successful attempt ran (the /metrics histogram).
ALTER TABLE points ADD COLUMN leased_at INTEGER;
