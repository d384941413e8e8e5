-- The vocabtree index access method and the search API.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
\set corpus '/tmp/pgmotion/regress-corpus/'

CREATE TEMP TABLE labels (file text, label text);
COPY labels FROM '/tmp/pgmotion/regress-corpus/labels.csv' CSV HEADER;

-- no vocabtree index yet
SELECT * FROM motion_similar('{000000000000000000000000000000000000001}'::pose[]) LIMIT 1;

-- the table needs a single-column integer primary key
CREATE TABLE nokey (poses pose[]);
CREATE INDEX ON nokey USING vocabtree (poses);
CREATE TABLE textkey (id text PRIMARY KEY, poses pose[]);
CREATE INDEX ON textkey USING vocabtree (poses);
CREATE TABLE twokey (a int, b int, poses pose[], PRIMARY KEY (a, b));
CREATE INDEX ON twokey USING vocabtree (poses);
-- only pose[] columns, one column
CREATE TABLE other (id int PRIMARY KEY, p pose, n int, poses pose[]);
CREATE INDEX ON other USING vocabtree (p);
CREATE INDEX ON other USING vocabtree (n);
CREATE INDEX ON other USING vocabtree (poses, poses);
-- reloptions are checked
CREATE INDEX ON other USING vocabtree (poses) WITH (min_children = 9, max_children = 4);
CREATE INDEX ON other USING vocabtree (poses) WITH (leaf_size = 1);
CREATE INDEX ON other USING vocabtree (poses) WITH (nonsense = 1);
DROP TABLE nokey, textkey, twokey, other;

-- the user's story: table, trigger, index, inserts
CREATE TABLE clips (id bigint PRIMARY KEY, name text, label text, bvh text, poses pose[]);
CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
CREATE INDEX clips_motion ON clips USING vocabtree (poses);
INSERT INTO clips (id, name, label, bvh)
SELECT row_number() OVER (ORDER BY file), file, label, pg_read_file(:'corpus' || file) FROM labels;
SELECT count(*) AS clips, sum(cardinality(poses)) > 5000 AS many_frames FROM clips;
-- indexed at once: every clip finds itself first, at score 0 (a tree built
-- in memory until VACUUM stores one)
SELECT count(*) AS not_found_first FROM clips c
WHERE (SELECT s.clip_id FROM motion_similar(c.poses) s LIMIT 1) <> c.id
   OR (SELECT s.score FROM motion_similar(c.poses) s WHERE s.clip_id = c.id) <> 0;
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');
VACUUM clips;
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');

-- search by poses, by key, with the index named; joined with metadata
CREATE TEMP TABLE r_poses AS
SELECT row_number() OVER () AS n, s.clip_id, c.label, s.score
FROM motion_similar((SELECT poses FROM clips WHERE id = 1)) s JOIN clips c ON c.id = s.clip_id;
SELECT clip_id, label, score FROM r_poses WHERE n = 1;
SELECT (SELECT array_agg(clip_id ORDER BY n) FROM r_poses) =
       (SELECT array_agg(clip_id) FROM motion_similar(1)) AS by_key_same,
       (SELECT array_agg(clip_id) FROM motion_similar(1)) =
       (SELECT array_agg(clip_id) FROM motion_similar(1, 'clips_motion')) AS named_same,
       (SELECT count(*) FROM r_poses WHERE label IS NOT NULL) = (SELECT count(*) FROM clips) AS joined_all;
-- every row of the table, once, scores in [0, 2], best first, ties by id
SELECT count(*) = (SELECT count(*) FROM clips) AS all_rows, count(DISTINCT clip_id) = count(*) AS distinct_ids,
       bool_and(score BETWEEN 0 AND 2) AS in_range FROM motion_similar(5);
SELECT bool_and(ok) AS ordered FROM (
  SELECT (score, clip_id) >= (lag(score) OVER w, lag(clip_id) OVER w) IS NOT FALSE AS ok
  FROM (SELECT row_number() OVER () AS n, * FROM motion_similar(5)) r WINDOW w AS (ORDER BY n)) x;
-- the retrieval works: most of each clip's top 3 share its label
SELECT round(avg((SELECT count(*) FROM (SELECT s.clip_id FROM motion_similar(c.id) s WHERE s.clip_id <> c.id LIMIT 2) t
                  JOIN clips d ON d.id = t.clip_id WHERE d.label = c.label))::numeric / 2, 1) >= 0.5 AS mostly_right
FROM clips c;

-- the oracle: motion_similar's first rows equal the motion_score ordering
-- (a view, run again below with pending clips on top of the posting lists)
CREATE TEMP VIEW oracle_mismatches AS
SELECT count(*) AS mismatches FROM (
  SELECT q.id, a.n, a.clip_id AS a_id, round(a.score::numeric, 9) AS a_s, b.id AS b_id, round(b.s::numeric, 9) AS b_s
  FROM clips q
  CROSS JOIN LATERAL (SELECT row_number() OVER () AS n, * FROM motion_similar(q.poses, 'clips_motion') LIMIT 10) a
  JOIN LATERAL (SELECT row_number() OVER (ORDER BY round(motion_score('clips_motion', q.poses, c.poses)::numeric, 9), c.id) AS n,
                       c.id, motion_score('clips_motion', q.poses, c.poses) AS s FROM clips c) b ON b.n = a.n
  WHERE a.clip_id <> b.id OR round(a.score::numeric, 9) <> round(b.s::numeric, 9)) m;
SELECT * FROM oracle_mismatches;

-- deletes, updates and rolled-back inserts never appear
DELETE FROM clips WHERE id = 2;
SELECT count(*) AS deleted_found FROM motion_similar(1) WHERE clip_id = 2;
BEGIN;
INSERT INTO clips (id, name, label, bvh) SELECT 1000, name, label, bvh FROM clips WHERE id = 3;
SELECT clip_id, score FROM motion_similar(3) LIMIT 2;
ROLLBACK;
SELECT count(*) AS rolled_back_found FROM motion_similar(3) WHERE clip_id = 1000;
UPDATE clips SET bvh = (SELECT bvh FROM clips WHERE id = 10) WHERE id = 4;
SELECT clip_id, score FROM motion_similar((SELECT poses FROM clips WHERE id = 10)) WHERE score = 0 ORDER BY clip_id;
SELECT count(*) AS rows_for_4 FROM motion_similar(1) WHERE clip_id = 4;
-- dead entries stay until VACUUM (how many tuples pruning removed varies)
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ dead', 'D dead') ~ '^ok: \d+ clips \(35 live, D dead' AS checked;
VACUUM clips;
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');
REINDEX INDEX clips_motion;
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');
SELECT clip_id, score FROM motion_similar(1) LIMIT 1;

-- after VACUUM or REINDEX the posting lists hold every clip; new ones wait
-- in the pending list and are searched with them, with the statistics of
-- both, until the next VACUUM merges them
INSERT INTO clips (id, name, label, bvh) SELECT 2000 + id, name, label, bvh FROM clips WHERE id IN (5, 6);
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');
SELECT clip_id, score FROM motion_similar(2005) WHERE score = 0 ORDER BY clip_id;
SELECT * FROM oracle_mismatches;
CREATE TEMP TABLE before_merge AS SELECT array_agg(clip_id) AS ids, array_agg(round(score::numeric, 9)) AS scores FROM motion_similar(7);
VACUUM clips;
SELECT regexp_replace(motion_index_check('clips_motion'), '[0-9]+ nodes', 'N nodes');
SELECT ids = (SELECT array_agg(clip_id) FROM motion_similar(7)) AS same_ids,
       scores = (SELECT array_agg(round(score::numeric, 9)) FROM motion_similar(7)) AS same_scores FROM before_merge;
DELETE FROM clips WHERE id >= 2000;
VACUUM clips;

-- a search releases its reader interlock (a page lock) when it is done,
-- in SELECT-list form too, not at the end of the transaction
BEGIN;
SELECT count(*) > 0 AS found FROM motion_similar(1);
SELECT (motion_similar(1)).clip_id LIMIT 1;
SELECT count(*) AS page_locks_held FROM pg_locks WHERE locktype = 'page' AND pid = pg_backend_pid();
COMMIT;

-- the planner never uses the index for a query
EXPLAIN (COSTS OFF) SELECT id FROM clips WHERE poses = '{}';

-- errors
SELECT * FROM motion_similar('{}'::pose[]);
SELECT * FROM motion_similar(NULL::pose[]);
SELECT * FROM motion_similar(ARRAY[NULL]::pose[]);
SELECT * FROM motion_similar(NULL::bigint);
SELECT * FROM motion_similar(424242);
SELECT * FROM motion_similar(1, 'clips', k => 2);  -- a table stands for its vocabtree index
SELECT * FROM motion_similar(1, 'clips_pkey');
SELECT * FROM motion_similar(1, 'nosuchindex');
SELECT motion_score('clips_motion', '{}', NULL) IS NULL AS null_score;
SELECT motion_index_check('clips_pkey');
CREATE INDEX clips_motion_seg ON clips USING vocabtree (poses) WITH (segmentation = on, min_children = 3);
SELECT * FROM motion_similar(1) LIMIT 1;
SELECT count(*) > 0 AS segmented_works FROM motion_similar(1, 'clips_motion_seg');
SELECT regexp_replace(motion_index_check('clips_motion_seg'), '[0-9]+ nodes', 'N nodes');
DROP INDEX clips_motion_seg;

-- an index built on a populated table stores its tree at once
CREATE TABLE clips2 AS SELECT id, label, poses FROM clips;
ALTER TABLE clips2 ADD PRIMARY KEY (id);
CREATE INDEX clips2_motion ON clips2 USING vocabtree (poses) WITH (build_clips = 20);
SELECT regexp_replace(motion_index_check('clips2_motion'), '[0-9]+ nodes', 'N nodes');
SELECT count(*) > 0 AS ok FROM motion_similar(1, 'clips2_motion');
DROP TABLE clips2;

-- pages are reused: moving every clip to a new row (a non-HOT update) and
-- vacuuming, round after round, does not grow the index
CREATE TABLE clips3 AS SELECT id, poses FROM clips;
ALTER TABLE clips3 ADD PRIMARY KEY (id);
CREATE INDEX clips3_motion ON clips3 USING vocabtree (poses);
CREATE TEMP TABLE built AS SELECT pg_relation_size('clips3_motion') AS size;
UPDATE clips3 SET id = id + 1000;
VACUUM clips3;
UPDATE clips3 SET id = id + 1000;
VACUUM clips3;
CREATE TEMP TABLE sizes AS SELECT pg_relation_size('clips3_motion') AS second;
UPDATE clips3 SET id = id + 1000;
VACUUM clips3;
UPDATE clips3 SET id = id + 1000;
VACUUM clips3;
UPDATE clips3 SET id = id + 1000;
VACUUM clips3;
SELECT pg_relation_size('clips3_motion') <= second AS not_grown FROM sizes;
-- and VACUUM gives the space of its merges back: the index is the size it
-- had when built (plus at most a page), not twice that
SELECT pg_relation_size('clips3_motion') <= size + 8192 AS compact FROM built;
SELECT regexp_replace(motion_index_check('clips3_motion'), '[0-9]+ nodes', 'N nodes');
SELECT count(*) AS not_at_zero FROM clips3 c
WHERE (SELECT s.score FROM motion_similar(c.poses, 'clips3_motion') s WHERE s.clip_id = c.id) <> 0;
DROP TABLE clips3;

-- privileges and row-level security
SET client_min_messages = warning;
DROP ROLE IF EXISTS motion_nobody;
DROP ROLE IF EXISTS motion_reader;
RESET client_min_messages;
CREATE ROLE motion_nobody;
CREATE ROLE motion_reader;
GRANT SELECT ON clips TO motion_reader;
ALTER TABLE clips ENABLE ROW LEVEL SECURITY;
CREATE POLICY even ON clips FOR SELECT TO motion_reader USING (id % 2 = 0);
SET ROLE motion_nobody;
SELECT * FROM motion_similar('{000000000000000000000000000000000000001}'::pose[], 'clips_motion') LIMIT 1;
RESET ROLE;
SET ROLE motion_reader;
SELECT count(*) AS odd_ids_seen FROM motion_similar((SELECT poses FROM clips WHERE id = 6)) WHERE clip_id % 2 = 1;
CREATE TEMP TABLE reader_view AS
SELECT array_agg(clip_id) AS ids, array_agg(score) AS scores FROM motion_similar((SELECT poses FROM clips WHERE id = 6));
SELECT * FROM motion_similar(5);
RESET ROLE;
SELECT (SELECT ids FROM reader_view) = (SELECT array_agg(clip_id) FROM motion_similar(6) WHERE clip_id % 2 = 0) AS reader_sees_owner_filtered,
       (SELECT scores FROM reader_view) = (SELECT array_agg(score) FROM motion_similar(6) WHERE clip_id % 2 = 0) AS same_scores;
DROP POLICY even ON clips;
ALTER TABLE clips DISABLE ROW LEVEL SECURITY;
REVOKE ALL ON clips FROM motion_reader;
DROP ROLE motion_nobody;
DROP ROLE motion_reader;
DROP VIEW oracle_mismatches;
DROP TABLE clips;
