-- Gives a random clip new poses (a new index entry; the old one is dead).
\set k random(1, :nsrc)
UPDATE clips SET poses = stress_variant(:k), name = 'updated'
  WHERE id = (SELECT id FROM clips WHERE id >= (SELECT floor(random() * last_value) FROM clip_ids) ORDER BY id LIMIT 1);
