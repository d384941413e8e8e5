-- One clip: a random variant of a source clip.
\set k random(1, :nsrc)
INSERT INTO clips (id, name, poses) VALUES (nextval('clip_ids'), 'variant', stress_variant(:k));
