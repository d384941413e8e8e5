-- An insert rolled back: its entry must never appear in a result.
\set k random(1, :nsrc)
BEGIN;
INSERT INTO clips (id, name, poses) VALUES (nextval('clip_ids'), 'rolled back', stress_variant(:k));
ROLLBACK;
