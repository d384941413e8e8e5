-- Rigs: motion_clip_info on a file the rules cannot map, stored mappings,
-- the trigger's mapping and fact options, no parse on an unchanged UPDATE.
-- Reads tests/rigs, which scripts/regress.sh copies beside the corpus.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
\set corpus '/tmp/pgmotion/regress-corpus/rigs/'

CREATE TEMP TABLE rigfiles AS
SELECT f AS file, pg_read_binary_file(:'corpus' || f) AS raw
FROM unnest(ARRAY['partial_upper_body.bvh', 't2m_leftshin.bvh', 'partial_hand.bvh']) f;

-- a rig the rules cannot map: a row with what was found, not an ERROR
SELECT file, mapping, frames, frame_rate, up_axis IS NULL AS no_up_axis, missing,
       suggested->>'root' AS root, suggested->>'lshoulder' AS lshoulder, suggested ? 'lhip' AS has_lhip
FROM rigfiles, motion_clip_info(raw) WHERE file <> 't2m_leftshin.bvh' ORDER BY file;
-- ... and the poses functions still refuse it
SELECT cardinality(motion_poses_from_bvh(raw)) FROM rigfiles WHERE file = 'partial_hand.bvh';
-- a mappable one: nothing missing, the mapping suggested back
SELECT mapping, missing, mapped->>'lhip' AS lhip, mapped->>'lknee' AS lknee, suggested->>'lhip' AS s_lhip,
       EXISTS (SELECT 1 FROM unnest(notes) n WHERE n LIKE 'lhip, lknee: the two joints above LeftFoot%') AS noted
FROM rigfiles, motion_clip_info(raw) WHERE file = 't2m_leftshin.bvh';
-- completing the suggestion maps it
SELECT mapping, missing, mapped->>'lankle' AS lankle
FROM rigfiles, motion_clip_info(raw, mapping => '{"lhip": "Spine", "rhip": "Spine", "lknee": "Spine1", "rknee": "Spine1",
  "lankle": "Spine2", "rankle": "Spine2", "ltoes": "Neck", "rtoes": "Neck"}')
WHERE file = 'partial_upper_body.bvh';

-- stored mappings: checked, dumped with the extension, found by name
INSERT INTO motion_mapping (name, mapping) VALUES ('upper_body', '{"lhip": "Spine", "rhip": "Spine",
  "lknee": "Spine1", "rknee": "Spine1", "lankle": "Spine2", "rankle": "Spine2", "ltoes": "Neck", "rtoes": "Neck"}');
INSERT INTO motion_mapping (name, mapping) VALUES ('bad', '{"elbowz": "X"}');
INSERT INTO motion_mapping (name, mapping) VALUES ('bad', '{"lhip": 3}');
SELECT 'motion_mapping'::regclass = ANY (extconfig) AS dumped FROM pg_extension WHERE extname = 'pgmotion';
SELECT cardinality(motion_poses_from_bvh(raw, mapping => motion_mapping('upper_body'))) AS frames
FROM rigfiles WHERE file = 'partial_upper_body.bvh';
SELECT motion_mapping('nosuch');

-- the trigger: a stored mapping and the fact columns from the same parse
CREATE TABLE takes (id int PRIMARY KEY, bvh bytea, poses pose[], n int, fps float8, secs float8, note text);
CREATE TRIGGER takes_poses BEFORE INSERT OR UPDATE ON takes FOR EACH ROW
  EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'mapping=upper_body', 'frames=n', 'frame_rate=fps', 'duration=secs');
INSERT INTO takes (id, bvh) SELECT 1, raw FROM rigfiles WHERE file = 'partial_upper_body.bvh';
SELECT cardinality(poses) AS poses, n, fps, round(secs::numeric, 3) AS secs FROM takes;
-- an UPDATE that leaves the source unchanged does not parse again: poses
-- edited behind the trigger's back stay as they are
ALTER TABLE takes DISABLE TRIGGER takes_poses;
UPDATE takes SET poses = poses[1:1], n = 1;
ALTER TABLE takes ENABLE TRIGGER takes_poses;
UPDATE takes SET note = 'seen';
SELECT cardinality(poses) AS poses, n, note FROM takes;
-- ... and direct edits of the trigger's columns are undone from the old row, without a parse
UPDATE takes SET n = 99, fps = 1;
SELECT cardinality(poses) AS poses, n, fps FROM takes;
-- the stored mapping is read only when a row is parsed: without it, an
-- UPDATE of other columns still succeeds (no parse), setting the poses to
-- NULL asks for one (and fails, naming the mapping)
UPDATE motion_mapping SET name = 'upper_body_renamed' WHERE name = 'upper_body';
UPDATE takes SET note = 'seen again';
SELECT cardinality(poses) AS poses, n, note FROM takes;
UPDATE takes SET poses = NULL;
UPDATE motion_mapping SET name = 'upper_body' WHERE name = 'upper_body_renamed';
UPDATE takes SET poses = NULL;
SELECT cardinality(poses) AS poses, n FROM takes;
-- a changed source is parsed
ALTER TABLE takes DISABLE TRIGGER takes_poses;
UPDATE takes SET poses = poses[1:1], n = 1;
ALTER TABLE takes ENABLE TRIGGER takes_poses;
UPDATE takes SET bvh = (SELECT raw FROM rigfiles WHERE file = 'partial_upper_body.bvh') || '\x0a'::bytea;
SELECT cardinality(poses) AS poses, n FROM takes;
-- a row that has no poses yet is parsed by an UPDATE that leaves the
-- source as it is (backfill after adding the trigger)
ALTER TABLE takes DISABLE TRIGGER takes_poses;
INSERT INTO takes (id, bvh) SELECT 2, raw FROM rigfiles WHERE file = 'partial_upper_body.bvh';
ALTER TABLE takes ENABLE TRIGGER takes_poses;
UPDATE takes SET bvh = bvh WHERE id = 2;
SELECT id, cardinality(poses) AS poses, n, fps FROM takes ORDER BY id;
-- a JSON mapping as the trigger argument, bigint and real fact columns
CREATE TABLE takes_json (id int PRIMARY KEY, bvh text, poses pose[], n bigint, fps real);
CREATE TRIGGER takes_json_poses BEFORE INSERT OR UPDATE ON takes_json FOR EACH ROW
  EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'frame_rate=fps', 'frames=n',
    'mapping={"lhip": "Spine", "rhip": "Spine", "lknee": "Spine1", "rknee": "Spine1", "lankle": "Spine2", "rankle": "Spine2", "ltoes": "Neck", "rtoes": "Neck"}');
INSERT INTO takes_json (id, bvh) SELECT 1, convert_from(raw, 'UTF8') FROM rigfiles WHERE file = 'partial_upper_body.bvh';
SELECT cardinality(poses) AS poses, n, fps, pg_typeof(n) AS n_type FROM takes_json;
-- the poses equal those of motion_poses_from_bvh with the same mapping
SELECT t.poses = motion_poses_from_bvh(r.raw, mapping => motion_mapping('upper_body')) AS same_poses
FROM takes_json t, rigfiles r WHERE r.file = 'partial_upper_body.bvh';

-- the row's own mapping: a column holding a stored mapping's name or JSON
CREATE TABLE takes2 (id int PRIMARY KEY, bvh bytea, rig text, poses pose[], dur interval);
CREATE TRIGGER takes2_poses BEFORE INSERT OR UPDATE ON takes2 FOR EACH ROW
  EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'mapping_column=rig', 'duration=dur');
INSERT INTO takes2 (id, bvh, rig) SELECT 1, raw, NULL FROM rigfiles WHERE file = 't2m_leftshin.bvh';
INSERT INTO takes2 (id, bvh, rig) SELECT 2, raw, 'upper_body' FROM rigfiles WHERE file = 'partial_upper_body.bvh';
INSERT INTO takes2 (id, bvh, rig) SELECT 3, raw, NULL FROM rigfiles WHERE file = 'partial_upper_body.bvh';
SELECT id, cardinality(poses) AS poses, dur FROM takes2 ORDER BY id;
-- changing only the mapping column parses again (poses cut to one frame
-- behind the trigger first: a parse gives back every frame)
ALTER TABLE takes2 DISABLE TRIGGER takes2_poses;
UPDATE takes2 SET poses = poses[1:1] WHERE id = 2;
ALTER TABLE takes2 ENABLE TRIGGER takes2_poses;
SELECT id, cardinality(poses) AS cut_to FROM takes2 WHERE id = 2;
UPDATE takes2 SET rig = '{"lhip": "Spine", "rhip": "Spine", "lknee": "Spine1", "rknee": "Spine1", "lankle": "Neck",
  "rankle": "Neck", "ltoes": "Head", "rtoes": "Head"}' WHERE id = 2;
SELECT id, cardinality(poses) AS poses FROM takes2 WHERE id = 2;

-- motion_clip_info: the text form, a NULL file, a malformed file
SELECT mapping, frames FROM rigfiles, motion_clip_info(convert_from(raw, 'UTF8')) WHERE file = 't2m_leftshin.bvh';
SELECT count(*) FROM motion_clip_info(NULL::bytea);
SELECT * FROM motion_clip_info('HIERARCHY'::bytea);
SELECT mapping, missing, notes[1] FROM rigfiles, motion_clip_info(raw, mapping => '{"nosuch": "Hips"}')
WHERE file = 't2m_leftshin.bvh';

-- misconfigured options
CREATE TABLE t3 (id int PRIMARY KEY, bvh text, poses pose[], n text);
CREATE TRIGGER t3d BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'frames=nosuch');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t3d ON t3;
CREATE TRIGGER t3e BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'mapping={"lhip": 1}');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t3e ON t3;
CREATE TRIGGER t3f BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('poses', 'frames=id');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t3f ON t3;
CREATE TRIGGER t3a BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'frames=n');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t3a ON t3;
CREATE TRIGGER t3b BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'colour=red');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TRIGGER t3b ON t3;
CREATE TRIGGER t3c BEFORE INSERT ON t3 FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'mapping=nosuch');
INSERT INTO t3 (id, bvh) VALUES (1, 'x');
DROP TABLE t3, takes, takes2, takes_json;
DELETE FROM motion_mapping;
