-- Three clips in one transaction.
\set k1 random(1, :nsrc)
\set k2 random(1, :nsrc)
\set k3 random(1, :nsrc)
BEGIN;
INSERT INTO clips (id, name, poses) VALUES (nextval('clip_ids'), 'multi', stress_variant(:k1));
INSERT INTO clips (id, name, poses) VALUES (nextval('clip_ids'), 'multi', stress_variant(:k2));
INSERT INTO clips (id, name, poses) VALUES (nextval('clip_ids'), 'multi', stress_variant(:k3));
COMMIT;
