-- Deletes a random clip.
DELETE FROM clips WHERE id = (SELECT id FROM clips WHERE id >= (SELECT floor(random() * last_value) FROM clip_ids) ORDER BY id LIMIT 1);
