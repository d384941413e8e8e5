-- pgmotion demo, part 1: what a pose is (kept short).
\pset footer off
\echo 'A pose is one frame''s 39 boolean geometric features, stored in 8 bytes:'
SELECT label, p, pose_count(p) AS features, pose_features(p) AS names
FROM (VALUES
  ('right hand up', pose_from_features('{rhand_above_neck,rhumerus_abducted,relbow_bent}')),
  ('squatting',     pose_from_features('{rknee_bent,lknee_bent,rfemur_abducted,lfemur_abducted,body_compressed}')),
  ('running',       pose_from_features('{rknee_bent,lfoot_raised,rfoot_fast,root_fast,relbow_bent,lelbow_bent}'))
) v(label, p);
\echo 'Hamming distance (<~>) between poses, the same as bit_count over bit(39):'
SELECT 'right hand up' AS a, 'running' AS b,
       pose_from_features('{rhand_above_neck,rhumerus_abducted,relbow_bent}') <~> pose_from_features('{rknee_bent,lfoot_raised,rfoot_fast,root_fast,relbow_bent,lelbow_bent}') AS distance,
       bit_count(pose_from_features('{rhand_above_neck,rhumerus_abducted,relbow_bent}')::bit(39) # pose_from_features('{rknee_bent,lfoot_raised,rfoot_fast,root_fast,relbow_bent,lelbow_bent}')::bit(39)) AS bit_count;
