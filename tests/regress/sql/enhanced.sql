-- Motion cues in poses, and vocabtree's enhanced scoring (WITH (scoring = 'enhanced')).
-- Reads the synthetic corpus that scripts/regress.sh writes.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
\set corpus '/tmp/pgmotion/regress-corpus/'
\set f1 '100000000000000000000000000000000000000'

-- A pose with a cue: text form after '/', the packed value above bit 38,
-- equality and order take it into account, the features ignore it.
SELECT (:'f1' || '/17')::pose AS cued, (:'f1' || ' / 17')::pose::text AS spaced;
SELECT (:'f1' || '/17')::pose::bigint = (1::bigint | (18::bigint << 39)) AS packed,
       ((:'f1' || '/17')::pose::bigint)::pose::text = :'f1' || '/17' AS bigint_round_trip,
       (:'f1' || '/17')::pose = :'f1'::pose AS equal_to_plain,
       (:'f1' || '/17')::pose::bit(39) = :'f1'::pose::bit(39) AS same_bits,
       (:'f1' || '/17')::pose <~> :'f1'::pose AS hamming,
       pose_count((:'f1' || '/17')::pose) AS count,
       ((:'f1' || '/17')::pose & :'f1'::pose)::text AS and_drops_cue;
SELECT p::text FROM unnest(ARRAY[(:'f1' || '/5')::pose, :'f1'::pose, (:'f1' || '/0')::pose,
                                 '010000000000000000000000000000000000000'::pose]) p ORDER BY p;
SELECT count(DISTINCT p) AS distinct_poses FROM unnest(ARRAY[(:'f1' || '/5')::pose, :'f1'::pose, (:'f1' || '/5')::pose]) p;
-- bad cues
SELECT (:'f1' || '/99')::pose;
SELECT (:'f1' || '/x')::pose;
SELECT (:'f1' || '/')::pose;
SELECT (1::bigint << 46)::pose;
SELECT (-1::bigint)::pose;

-- Cued poses from files: the features of motion_poses_from_bvh, every frame with a cue.
CREATE TEMP TABLE files AS
SELECT f AS file, pg_read_binary_file(:'corpus' || f) AS raw
FROM unnest(ARRAY['walk_000.bvh', 'run_000.bvh', 'squat_000.bvh', 'sit_000.bvh']) f;
SELECT file,
       ARRAY(SELECT p::bit(39) FROM unnest(motion_cued_poses_from_bvh(raw)) p)
         = ARRAY(SELECT p::bit(39) FROM unnest(motion_poses_from_bvh(raw)) p) AS same_features,
       (SELECT bool_and(p::text LIKE '%/%') FROM unnest(motion_cued_poses_from_bvh(raw)) p) AS every_frame_cued,
       motion_cued_poses_from_bvh(raw) = motion_cued_poses_from_bvh(convert_from(raw, 'UTF8')) AS text_eq_bytea
FROM files ORDER BY file;
-- a walk travels (most frames not "still": code / 3 > 0), a squat stays in place
SELECT file, round(avg((split_part(p::text, '/', 2)::int / 3 > 0)::int), 1) >= 0.5 AS mostly_travelling
FROM files, unnest(motion_cued_poses_from_bvh(raw)) p GROUP BY file ORDER BY file;

-- The trigger's cues option.
CREATE TABLE cued (id bigserial PRIMARY KEY, name text, bvh bytea, poses pose[]);
CREATE TRIGGER cued_poses BEFORE INSERT OR UPDATE ON cued
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'cues=on');
CREATE TABLE cued_bad (id bigserial PRIMARY KEY, bvh bytea, poses pose[]);
CREATE TRIGGER cued_bad_poses BEFORE INSERT ON cued_bad
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses', 'cues=maybe');
INSERT INTO cued_bad (bvh) SELECT raw FROM files LIMIT 1;
INSERT INTO cued (name, bvh)
SELECT regexp_replace(f, '\.bvh$', ''), pg_read_binary_file(:'corpus' || f)
FROM pg_ls_dir(:'corpus') f WHERE f LIKE '%.bvh' ORDER BY f;
SELECT count(*) AS clips, bool_and(poses = motion_cued_poses_from_bvh(bvh)) AS as_the_function FROM cued;

-- An enhanced index: every clip finds itself first with score 0, motion_similar
-- with k is the exhaustive motion_score ranking, the operator is an index scan.
CREATE INDEX cued_motion ON cued USING vocabtree (poses) WITH (scoring = 'enhanced', weights = '1,0.5,1,1', dtw_weight = 5);
SELECT count(*) AS clips,
       count(*) FILTER (WHERE (SELECT clip_id FROM motion_similar(c.id, 'cued_motion', k => 1)) = c.id) AS find_themselves,
       count(*) FILTER (WHERE (SELECT score FROM motion_similar(c.id, 'cued_motion', k => 1)) = 0) AS score_zero
FROM cued c;
CREATE FUNCTION top5_agree(q bigint) RETURNS boolean LANGUAGE sql AS $$
  SELECT array_agg(clip_id ORDER BY n) = (SELECT array_agg(id ORDER BY s, id) FROM (
           SELECT id, motion_score('cued_motion', (SELECT poses FROM cued WHERE id = q), poses) s FROM cued
           ORDER BY 2, 1 LIMIT 5) x)
  FROM (SELECT row_number() OVER () n, clip_id FROM motion_similar(q, 'cued_motion', k => 5)) y $$;
SELECT bool_and(top5_agree(id)) AS top5_is_exhaustive FROM cued;
EXPLAIN (COSTS OFF) SELECT id FROM cued ORDER BY poses <=> (SELECT poses FROM cued WHERE id = 1) LIMIT 5;
SELECT array_agg(id) = (SELECT array_agg(clip_id) FROM motion_similar(1, 'cued_motion', k => 5)) AS operator_agrees
FROM (SELECT id FROM cued ORDER BY poses <=> (SELECT poses FROM cued WHERE id = 1) LIMIT 5) x;
-- the enhanced words see the cues: without them the ranking changes
SELECT (SELECT array_agg(clip_id) FROM motion_similar(c.poses, 'cued_motion', k => 10))
       <> (SELECT array_agg(clip_id) FROM motion_similar(ARRAY(SELECT p::bit(39)::pose FROM unnest(c.poses) p), 'cued_motion', k => 10))
       AS cues_matter
FROM cued c WHERE name = 'walk_000';
-- the options take effect at the next search (no REINDEX), and are checked
SELECT round(motion_score('cued_motion', (SELECT poses FROM cued WHERE id = 1), (SELECT poses FROM cued WHERE id = 2))::numeric, 6) <> 0 AS scored;
CREATE TEMP TABLE before AS SELECT motion_score('cued_motion', (SELECT poses FROM cued WHERE id = 1), (SELECT poses FROM cued WHERE id = 2)) s;
ALTER INDEX cued_motion SET (weights = '0,0,1,0', dtw_weight = 0);
SELECT motion_score('cued_motion', (SELECT poses FROM cued WHERE id = 1), (SELECT poses FROM cued WHERE id = 2)) <> s AS changed FROM before;
ALTER INDEX cued_motion SET (weights = '1,0.5,1,1', dtw_weight = 5);
SELECT abs(motion_score('cued_motion', (SELECT poses FROM cued WHERE id = 1), (SELECT poses FROM cued WHERE id = 2)) - s) < 1e-12 AS restored FROM before;
ALTER INDEX cued_motion SET (scoring = 'fancy');
ALTER INDEX cued_motion SET (weights = '1,2');
ALTER INDEX cued_motion SET (weights = '1,x,1,1');
ALTER INDEX cued_motion SET (weights = '1,-1,1,1');
ALTER INDEX cued_motion SET (tf = 'cubic');
ALTER INDEX cued_motion SET (dtw_weight = -1);
ALTER INDEX cued_motion SET (weights = '0,0,0,0', dtw_weight = 0);
SELECT count(*) FROM motion_similar(1, 'cued_motion', k => 3);
ALTER INDEX cued_motion SET (weights = '1,0,1,1', dtw_weight = 0, tf = 'log');
SELECT count(*) AS ranked FROM motion_similar(1, 'cued_motion');
-- inserts are searchable at once; deletes leave the results
INSERT INTO cued (name, bvh) SELECT 'walk_again', pg_read_binary_file(:'corpus' || 'walk_000.bvh');
SELECT name, score FROM motion_similar((SELECT poses FROM cued WHERE name = 'walk_000'), 'cued_motion', k => 2)
  JOIN cued ON id = clip_id ORDER BY score, name;
DELETE FROM cued WHERE name = 'walk_again';
SELECT count(*) FILTER (WHERE clip_id = (SELECT max(id) FROM cued) + 1) AS deleted_found
FROM motion_similar((SELECT poses FROM cued WHERE name = 'walk_000'), 'cued_motion');
VACUUM cued;
SELECT count(*) AS ranked_after_vacuum FROM motion_similar(1, 'cued_motion');
DROP TABLE cued, cued_bad;
