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
