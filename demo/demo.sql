-- pgmotion demo: poses and their Hamming distances.
\pset footer off
\echo 'A pose is one frame''s 39 boolean geometric features, F1 leftmost:'
SELECT n, name FROM pose_feature_names() WHERE n <= 6 OR n >= 37;

\echo 'Poses built from feature names, and what they contain:'
CREATE TEMP TABLE demo_poses (label text, p pose);
INSERT INTO demo_poses VALUES
  ('standing',        pose_from_features('{}')),
  ('right hand up',   pose_from_features('{rhand_above_neck,rhumerus_abducted,relbow_bent}')),
  ('both hands up',   pose_from_features('{rhand_above_neck,lhand_above_neck,rhumerus_abducted,lhumerus_abducted}')),
  ('squatting',       pose_from_features('{rknee_bent,lknee_bent,rfemur_abducted,lfemur_abducted,body_compressed}')),
  ('kicking (left)',  pose_from_features('{lfoot_raised,lfemur_abducted,lfoot_fast}')),
  ('running',         pose_from_features('{rknee_bent,lfoot_raised,rfoot_fast,root_fast,relbow_bent,lelbow_bent}'));
SELECT label, p, pose_count(p) AS features, pose_features(p) AS names FROM demo_poses;

\echo 'Hamming distances (<~>) between them: the nearest pose to each:'
SELECT a.label, b.label AS nearest, a.p <~> b.p AS distance
FROM demo_poses a
CROSS JOIN LATERAL (SELECT label, p FROM demo_poses b WHERE b.label <> a.label ORDER BY a.p <~> b.p, b.label LIMIT 1) b
ORDER BY a.label;

\echo 'The same distance from PostgreSQL''s own bit operations:'
SELECT a.label, b.label AS other, a.p <~> b.p AS pose_distance, bit_count(a.p::bit(39) # b.p::bit(39)) AS bit_count
FROM demo_poses a JOIN demo_poses b ON a.label < b.label
ORDER BY pose_distance, a.label, b.label LIMIT 6;
