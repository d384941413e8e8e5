-- Motion ingestion: BVH/AMC to pose[], clip facts, segmentation, trigger.
-- Reads the synthetic corpus that scripts/regress.sh writes.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
\set corpus '/tmp/pgmotion/regress-corpus/'

CREATE TEMP TABLE files AS
SELECT f AS file, pg_read_binary_file(:'corpus' || f) AS raw
FROM unnest(ARRAY['walk_000.bvh', 'squat_000.bvh', 'wave_right_000.bvh', 'hop_000.bvh']) f;

-- text and bytea give the same poses; one pose per frame
SELECT file,
       cardinality(motion_poses_from_bvh(raw)) > 50 AS many_frames,
       motion_poses_from_bvh(raw) = motion_poses_from_bvh(convert_from(raw, 'UTF8')) AS text_eq_bytea,
       cardinality(motion_poses_from_bvh(raw)) =
         (regexp_match(convert_from(raw, 'UTF8'), 'Frames:\s*(\d+)'))[1]::int AS frames_match
FROM files ORDER BY file;

-- the features fire as the actions say
SELECT file,
       round(avg(pose_feature(p, 20)::int), 2) > 0.3 AS rknee_bent_often,
       round(avg(pose_feature(p, 21)::int), 2) > 0.3 AS lknee_bent_often
FROM files, unnest(motion_poses_from_bvh(raw)) p
WHERE file = 'squat_000.bvh' GROUP BY file;
SELECT sum(pose_feature(p, 3)::int) > 2 * sum(pose_feature(p, 4)::int) AS right_hand_up_more
FROM files, unnest(motion_poses_from_bvh(raw)) p WHERE file = 'wave_right_000.bvh';

-- facts
SELECT format, frames = cardinality(motion_poses_from_bvh(raw)) AS frames_ok, frame_rate IN (30, 60) AS rate_ok, mapping, up_axis, cardinality(joints_found) > 15 AS many_joints,
       mapped->>'root' AS root, mapped->>'lknee' AS lknee
FROM files, motion_clip_info(raw) WHERE file = 'walk_000.bvh';

-- frame-rate override changes velocities, not the frame count
SELECT cardinality(motion_poses_from_bvh(raw, frame_rate => 240)) = cardinality(motion_poses_from_bvh(raw)) AS same_count
FROM files WHERE file = 'walk_000.bvh';

-- adaptive segmentation: runs of identical poses, lengths summing to the frames
SELECT count(*) < cardinality(min(motion_poses_from_bvh(raw)::text)::pose[]) AS fewer_segments,
       sum(s.frames) = cardinality(min(motion_poses_from_bvh(raw)::text)::pose[]) AS lengths_sum
FROM files, motion_segments(motion_poses_from_bvh(raw)) s WHERE file = 'walk_000.bvh';

-- NULL in, NULL out
SELECT motion_poses_from_bvh(NULL::text) IS NULL AS null_text, motion_poses_from_bvh(NULL::bytea) IS NULL AS null_bytea,
       motion_poses_from_amc(NULL::text, 'x') IS NULL AS null_amc;

-- malformed input: clear errors, and the session goes on
SELECT motion_poses_from_bvh('');
SELECT motion_poses_from_bvh('HIERARCHY');
SELECT motion_poses_from_bvh(E'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n0 0 0 0 0 0\n0 0 0 0 0\n');
SELECT motion_poses_from_bvh(E'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 nan 0 0 0\n');
SELECT motion_poses_from_bvh(E'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.033333\n0 0 0 0 0 0\n');
SELECT motion_poses_from_bvh(E'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 0\nFrame Time: 0.033333\n');
SELECT motion_poses_from_bvh(E'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 0 0 0 0\n');
SELECT motion_poses_from_bvh('\xfffe00'::bytea);
SELECT motion_poses_from_bvh(raw, frame_rate => -1) FROM files WHERE file = 'walk_000.bvh';
SELECT motion_poses_from_bvh(raw, mapping => '[1,2]') FROM files WHERE file = 'walk_000.bvh';
SELECT motion_poses_from_amc('not an asf', 'not an amc');
SELECT motion_poses_from_amc(E':version 1.10\n:name x\n:units\n  mass 1.0\n  length 1.0\n  angle deg\n:root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n:hierarchy\nbegin\nend\n', E':FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0\n');
SELECT motion_clip_info('garbage'::text);
SELECT 'session still works' AS ok;

-- the trigger
CREATE TABLE clips (id bigint PRIMARY KEY, name text, bvh text, poses pose[]);
CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
INSERT INTO clips (id, name, bvh) SELECT 1, file, convert_from(raw, 'UTF8') FROM files WHERE file = 'walk_000.bvh';
SELECT id, cardinality(poses) > 50 AS many_frames, poses = motion_poses_from_bvh(bvh) AS same FROM clips;
-- a NULL source leaves the poses as given
INSERT INTO clips (id, name, poses) VALUES (2, 'given', '{000000000000000000000000000000000000001}');
SELECT id, poses FROM clips WHERE id = 2;
-- updating another column keeps the poses; updating the source recomputes them
CREATE TEMP TABLE before AS SELECT poses FROM clips WHERE id = 1;
UPDATE clips SET name = 'walk' WHERE id = 1;
SELECT poses = (SELECT poses FROM before) AS kept FROM clips WHERE id = 1;
UPDATE clips SET bvh = (SELECT convert_from(raw, 'UTF8') FROM files WHERE file = 'hop_000.bvh') WHERE id = 1;
SELECT poses = (SELECT motion_poses_from_bvh(raw) FROM files WHERE file = 'hop_000.bvh') AS recomputed FROM clips WHERE id = 1;
-- a bad file is an error naming the column; nothing is inserted
INSERT INTO clips (id, name, bvh) VALUES (3, 'bad', 'HIERARCHY');
SELECT count(*) FROM clips;
-- bytea sources work too
CREATE TABLE rawclips (id int PRIMARY KEY, data bytea, poses pose[]);
CREATE TRIGGER rawclips_poses BEFORE INSERT ON rawclips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('data', 'poses');
INSERT INTO rawclips SELECT 1, raw FROM files WHERE file = 'squat_000.bvh';
SELECT cardinality(poses) > 0 AS filled FROM rawclips;
-- misconfigured triggers
CREATE TABLE t1 (id int PRIMARY KEY, bvh text, poses pose[], n int);
CREATE TRIGGER t1a BEFORE INSERT ON t1 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('nosuch', 'poses');
INSERT INTO t1 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t1a ON t1;
CREATE TRIGGER t1b BEFORE INSERT ON t1 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'n');
INSERT INTO t1 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t1b ON t1;
CREATE TRIGGER t1c BEFORE INSERT ON t1 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('n', 'poses');
INSERT INTO t1 (id, bvh, n) VALUES (1, 'x', 1);
DROP TRIGGER t1c ON t1;
CREATE TRIGGER t1d BEFORE INSERT ON t1 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('poses');
INSERT INTO t1 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t1d ON t1;
CREATE TRIGGER t1e AFTER INSERT ON t1 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
INSERT INTO t1 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t1e ON t1;
-- ASF/AMC columns (three arguments)
CREATE TABLE amcclips (id int PRIMARY KEY, asf text, amc text, poses pose[]);
CREATE TRIGGER amc_poses BEFORE INSERT ON amcclips FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('asf', 'amc', 'poses');
INSERT INTO amcclips (id, asf, amc) VALUES (1, 'bad', 'bad');
INSERT INTO amcclips (id, poses) VALUES (2, '{}');
SELECT id, poses FROM amcclips;
DROP TABLE clips, rawclips, t1, amcclips;
