-- One clip through the motion_extract_poses trigger (BVH text, when the source has it).
\set k random(1, :nsrc)
INSERT INTO clips (id, name, bvh, poses)
  SELECT nextval('clip_ids'), name, bvh, CASE WHEN bvh IS NULL THEN poses END FROM src WHERE id = :k;
