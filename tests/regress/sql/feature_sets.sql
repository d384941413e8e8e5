-- Feature sets (issue 14): the named sets, checking a set, projecting a pose.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;

-- Every named set, with its features as ranges and as numbers.
SELECT name, features, cardinality(feature_numbers) AS n, description FROM motion_feature_sets();

-- The numbers and the ranges say the same thing; every set is valid and
-- reads back as itself.
SELECT name FROM motion_feature_sets() s
WHERE (SELECT feature_numbers FROM motion_feature_set(s.features)) <> s.feature_numbers
   OR (SELECT m.name FROM motion_feature_set(s.name) m) IS DISTINCT FROM s.name;

-- The upper and lower halves share no feature; with F37, F38 they are the whole body.
SELECT array(SELECT unnest(u.feature_numbers) INTERSECT SELECT unnest(l.feature_numbers)) AS shared,
       (SELECT feature_numbers FROM motion_feature_set(u.features || ',' || l.features || ',F37,F38')) =
       (SELECT feature_numbers FROM motion_feature_set('whole_body')) AS covers
FROM motion_feature_sets() u, motion_feature_sets() l
WHERE u.name = 'upper_body' AND l.name = 'lower_body';

-- Lists: numbers, ranges, feature names (as pose_feature_names gives them), set names.
SELECT * FROM motion_feature_set('F15-F26,F31');
SELECT * FROM motion_feature_set(' f20 , lknee_bent ');
SELECT * FROM motion_feature_set('right_arm,left_arm,hands');
SELECT * FROM motion_feature_set('F1-F39');
SELECT name, features FROM motion_feature_set((SELECT string_agg(name, ',') FROM pose_feature_names() WHERE n BETWEEN 15 AND 26));

-- Invalid sets are errors that say what is wrong.
SELECT * FROM motion_feature_set('');
SELECT * FROM motion_feature_set(' , ');
SELECT * FROM motion_feature_set('F0');
SELECT * FROM motion_feature_set('F40');
SELECT * FROM motion_feature_set('F26-F15');
SELECT * FROM motion_feature_set('upper_bod');
SELECT * FROM motion_feature_set('arms,nose');
SELECT * FROM motion_feature_set(NULL);

-- Projection keeps exactly the set's features.
SELECT pose_project(pose_from_features(ARRAY['rhand_forward','rknee_bent','root_fast']), 'legs')::bit(39)
     = pose_from_features(ARRAY['rknee_bent'])::bit(39) AS legs,
       pose_features(pose_project(pose_from_features(ARRAY['rhand_forward','rknee_bent','root_fast']), 'lower_body')) AS lower_body;
-- whole_body is the identity, projection is idempotent, and it is an AND with the set's mask.
WITH p AS (SELECT (floor(random() * 549755813888))::bigint::pose AS p FROM generate_series(1, 2000)),
     s AS (SELECT name, features FROM motion_feature_sets())
SELECT count(*) FILTER (WHERE pose_project(p, 'whole_body') <> p) AS not_identity,
       count(*) FILTER (WHERE pose_project(pose_project(p, s.name), s.name) <> pose_project(p, s.name)) AS not_idempotent,
       count(*) FILTER (WHERE pose_project(p, s.name)::bigint <>
                              (p::bigint & (SELECT sum(1::bigint << (f - 1)) FROM unnest((SELECT feature_numbers FROM motion_feature_set(s.features))) f)::bigint)) AS not_and
FROM p, s;
SELECT pose_project('000000000000000000000000000000000000000'::pose, 'F99');

-- Indexes over a feature subset: WITH (features = ...), a set or a list.
CREATE TABLE fs_clips (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO fs_clips
SELECT g, ARRAY(SELECT (abs(hashint8(g % 23 * 1000 + f)) % 549755813888)::bigint::pose FROM generate_series(1, 8 + g % 5) f)
FROM generate_series(1, 80) g;
CREATE INDEX fs_whole ON fs_clips USING vocabtree (poses);
CREATE INDEX fs_upper ON fs_clips USING vocabtree (poses) WITH (features = 'upper_body');
CREATE INDEX fs_legs ON fs_clips USING vocabtree (poses) WITH (features = 'F15-F26, F31');
-- An invalid set is refused when the index is created.
CREATE INDEX fs_bad ON fs_clips USING vocabtree (poses) WITH (features = 'F40');
CREATE INDEX fs_bad ON fs_clips USING vocabtree (poses) WITH (features = '');
CREATE INDEX fs_bad ON fs_clips USING vocabtree (poses) WITH (features = 'upper_bod');
-- The option is the index's (pg_class.reloptions, so pg_dump keeps it); the check names the set.
SELECT relname, reloptions FROM pg_class WHERE relname IN ('fs_whole', 'fs_upper', 'fs_legs') ORDER BY relname;
SELECT substring(motion_index_check('fs_upper') FROM ', features (.*)$') AS upper,
       substring(motion_index_check('fs_legs') FROM ', features (.*)$') AS legs,
       motion_index_check('fs_whole') ~ 'features' AS whole_names_features;
-- Chosen by name: features => picks the table's index over that set, the same rows as naming it.
SELECT (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_clips', k => 10, features => 'upper_body'))
     = (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_upper', k => 10)) AS upper_picked,
       (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_clips', k => 10, features => 'F15-F26,f31'))
     = (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_legs', k => 10)) AS legs_picked,
       (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_clips', k => 10))
     = (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_whole', k => 10)) AS whole_by_default,
       (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_clips', k => 10, features => 'upper_body'))
     = (SELECT array_agg(clip_id) FROM motion_similar(5::bigint, 'fs_whole', k => 10)) AS upper_same_as_whole;
SELECT (SELECT array_agg(clip_id ORDER BY clip_id) FROM motion_locate((SELECT poses[2:6] FROM fs_clips WHERE id = 5), 'fs_clips', features => 'upper_body'))
     = (SELECT array_agg(clip_id ORDER BY clip_id) FROM motion_locate((SELECT poses[2:6] FROM fs_clips WHERE id = 5), 'fs_upper')) AS locate_picked;
-- No index over the set, a named index over another set, an invalid set: errors that say so.
SELECT * FROM motion_similar(5::bigint, 'fs_clips', features => 'legs');
SELECT * FROM motion_similar(5::bigint, 'fs_upper', features => 'lower_body');
SELECT * FROM motion_similar(5::bigint, 'fs_clips', features => 'elbows');
SELECT * FROM motion_locate((SELECT poses FROM fs_clips WHERE id = 5), 'fs_clips', features => 'arms');
-- Two whole-body indexes: the table alone is ambiguous, and says which to name.
CREATE INDEX fs_whole_seg ON fs_clips USING vocabtree (poses) WITH (segmentation = on);
SELECT * FROM motion_similar(5::bigint, 'fs_clips');
DROP INDEX fs_whole_seg;
-- A set changed by ALTER INDEX leaves the index as built: searches say to REINDEX.
ALTER INDEX fs_upper SET (features = 'arms');
SELECT * FROM motion_similar(5::bigint, 'fs_upper', k => 3);
SELECT * FROM motion_similar(5::bigint, 'fs_clips', k => 3, features => 'arms');
REINDEX INDEX fs_upper;
SELECT substring(motion_index_check('fs_upper') FROM ', features (.*)$') AS upper_now;
SELECT count(*) FROM motion_similar(5::bigint, 'fs_clips', k => 3, features => 'arms');
DROP TABLE fs_clips;
