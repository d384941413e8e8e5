-- The ordering operator pose[] <=> pose[]: ORDER BY poses <=> q LIMIT k is
-- an index scan of the vocabtree index whose rows equal the exhaustive
-- motion_score ranking of the rows the same WHERE keeps (score on a 1e-12
-- grid, then id), with pending clips, deletes, a rolled-back insert and
-- after VACUUM; and what <=> does outside an index scan. In a database of
-- its own, so that other suites' vocabtree indexes do not count.
DROP DATABASE IF EXISTS regress_ordering;
CREATE DATABASE regress_ordering;
\c regress_ordering
SET client_min_messages = warning;
CREATE EXTENSION pgmotion;
RESET client_min_messages;

-- Synthetic clips: poses from 400 values, so clips share nodes; clips whose
-- ids are equal modulo 97 are identical (ties at score 0).
CREATE FUNCTION ord_clip(g bigint) RETURNS pose[] LANGUAGE sql IMMUTABLE AS $$
  SELECT ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose
                 FROM generate_series(1, 6 + (g % 11)::int) f) $$;
CREATE TABLE ord_clips (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO ord_clips SELECT g, ord_clip(g) FROM generate_series(1, 300) g;
CREATE INDEX ord_motion ON ord_clips USING vocabtree (poses);
-- asset metadata: one clip in ten is the north studio's
CREATE TABLE ord_assets (clip_id bigint PRIMARY KEY, studio text, duration_s real);
INSERT INTO ord_assets SELECT g, CASE WHEN g % 10 = 3 THEN 'north' ELSE 'south' END, (g % 7)::real
  FROM generate_series(1, 3000) g;
ANALYZE ord_clips;
ANALYZE ord_assets;

-- The operator query: a query clip, k, and a filter on the assets.
CREATE FUNCTION ord_query(q bigint, k int, filter text) RETURNS text LANGUAGE sql AS $$
  SELECT format($f$SELECT c.id, c.poses <=> (SELECT poses FROM ord_clips WHERE id = %1$s) AS s
                     FROM ord_clips c JOIN ord_assets a ON a.clip_id = c.id WHERE %3$s
                    ORDER BY c.poses <=> (SELECT poses FROM ord_clips WHERE id = %1$s) LIMIT %2$s$f$, q, k, filter) $$;
-- Where the operator query and the exhaustive motion_score ranking of the
-- rows the same WHERE keeps (score on a 1e-12 grid, then id) differ: rank
-- by rank scores, each clip's own score, the number of rows, duplicates;
-- and, when the plan is an ordered scan of ord_motion (ties by key, as the
-- exhaustive ranking), rank by rank ids. A sort over <=> orders ties as it
-- likes. With sorts_off the operator query runs with enable_sort off (the
-- exhaustive side never does).
CREATE FUNCTION ord_disagreements(q bigint, k int, filter text, sorts_off boolean DEFAULT false)
RETURNS bigint LANGUAGE plpgsql AS $$
DECLARE n bigint; exact boolean; ids bigint[]; ss float8[]; saved text := current_setting('enable_sort');
BEGIN
  IF sorts_off THEN PERFORM set_config('enable_sort', 'off', true); END IF;
  exact := ord_plan(ord_query(q, k, filter)) ~ 'Index Scan using ord_motion';
  EXECUTE format('SELECT array_agg(id ORDER BY n), array_agg(s ORDER BY n)
                    FROM (SELECT row_number() OVER () AS n, id, s FROM (%s) y) x', ord_query(q, k, filter)) INTO ids, ss;
  PERFORM set_config('enable_sort', saved, true);
  EXECUTE format($f$
    WITH a AS (SELECT n, id, s FROM unnest($1::bigint[], $2::float8[]) WITH ORDINALITY u(id, s, n)),
         e AS (SELECT c.id, motion_score('ord_motion', (SELECT poses FROM ord_clips WHERE id = %1$s), c.poses) AS s
                 FROM ord_clips c JOIN ord_assets a ON a.clip_id = c.id WHERE %3$s),
         b AS (SELECT row_number() OVER (ORDER BY round(s::numeric, 12), id) AS n, id, s FROM e ORDER BY n LIMIT %2$s)
    SELECT (SELECT count(*) FROM a FULL JOIN b ON a.n = b.n WHERE NOT abs(a.s - b.s) <= 1e-9)
         + (SELECT count(*) FROM a LEFT JOIN e ON e.id = a.id WHERE NOT abs(a.s - e.s) <= 1e-9)
         + (SELECT count(*) - count(DISTINCT id) FROM a)
         + CASE WHEN %4$L THEN (SELECT count(*) FROM a FULL JOIN b ON a.n = b.n WHERE a.id IS DISTINCT FROM b.id)
                ELSE 0 END $f$, q, k, filter, exact) USING ids, ss INTO n;
  RETURN n;
END $$;
-- Whether the operator query, with enable_sort off, is an ordered scan of
-- ord_motion.
CREATE FUNCTION ord_through_index(q bigint, k int, filter text) RETURNS boolean LANGUAGE plpgsql AS $$
DECLARE r boolean; saved text := current_setting('enable_sort');
BEGIN
  PERFORM set_config('enable_sort', 'off', true);
  r := ord_plan(ord_query(q, k, filter)) ~ 'Index Scan using ord_motion';
  PERFORM set_config('enable_sort', saved, true);
  RETURN r;
END $$;
-- The scan nodes of a query's plan, outermost first.
CREATE FUNCTION ord_plan(q text) RETURNS text LANGUAGE plpgsql AS $$
DECLARE l text; r text[] := '{}';
BEGIN
  FOR l IN EXECUTE 'EXPLAIN (COSTS OFF) ' || q LOOP
    IF l ~ 'Scan' THEN r := r || regexp_replace(trim(l), '^->\s*', ''); END IF;
  END LOOP;
  RETURN array_to_string(r, E'\n');
END $$;
CREATE VIEW ord_cases AS
  SELECT f.name, f.filter, k, q
    FROM (VALUES ('none', 'true'), ('north', $$a.studio = 'north'$$),
                 ('north, longer than 2 s', $$a.studio = 'north' AND a.duration_s > 2$$)) f(name, filter),
         (VALUES (1), (10), (100), (400)) k(k), (VALUES (3), (17), (41)) q(q);
CREATE VIEW ord_oracle AS
  SELECT name, k, sum(ord_disagreements(q, k, filter)) AS disagreements FROM ord_cases
   GROUP BY name, k ORDER BY name, k;
-- With sorts off, every case is an ordered scan of ord_motion (so compared
-- id by id), however many rows the filter is estimated to keep.
CREATE VIEW ord_oracle_through_index AS
  SELECT count(*) AS cases,
         count(*) FILTER (WHERE ord_through_index(q, k, filter)) AS through_index,
         sum(ord_disagreements(q, k, filter, true)) AS disagreements
    FROM ord_cases;

SELECT * FROM ord_oracle;
SELECT * FROM ord_oracle_through_index;
SELECT ord_plan('SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20') AS plain;
SELECT ord_plan('SELECT id FROM ord_clips WHERE id > 20 ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20') AS filtered;
-- the ordered scan's first rows cost a pruned search, not the whole
-- index (so that with a filter the planner expects to reject most rows,
-- LIMIT k still finds the index cheaper than scoring every row): its
-- startup cost is a small part of its total
DO $$
DECLARE j json; node json;
BEGIN
  SET LOCAL enable_sort = off;
  EXECUTE 'EXPLAIN (FORMAT JSON) SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3)' INTO j;
  node := j -> 0 -> 'Plan';
  RAISE NOTICE '% using %: startup below a quarter of total: %', node ->> 'Node Type', node ->> 'Index Name',
    (node ->> 'Startup Cost')::float8 < (node ->> 'Total Cost')::float8 / 4;
END $$;
-- the index scan keeps going while the executor asks: a filter that keeps
-- one clip in ten still yields 20 rows
SELECT count(*) AS north_rows FROM (
  SELECT c.id FROM ord_clips c JOIN ord_assets a ON a.clip_id = c.id WHERE a.studio = 'north'
   ORDER BY c.poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20) x;

-- pending clips
INSERT INTO ord_clips SELECT g, ord_clip(g) FROM generate_series(301, 420) g;
SELECT * FROM ord_oracle;
SELECT * FROM ord_oracle_through_index;
-- deleted clips still in the index: clip 17's twins and every fifth clip
DELETE FROM ord_clips WHERE (id % 97 = 17 AND id <> 17) OR id % 5 = 0;
SELECT * FROM ord_oracle;
SELECT * FROM ord_oracle_through_index;
-- a rolled-back insert of clip 3's twins
BEGIN;
INSERT INTO ord_clips SELECT g, ord_clip(3) FROM generate_series(1000, 1020) g;
ROLLBACK;
SELECT count(*) AS rolled_back_found FROM (
  SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 30) x WHERE id >= 1000;
-- after VACUUM
VACUUM ord_clips;
SELECT * FROM ord_oracle;
SELECT * FROM ord_oracle_through_index;

-- a parameter, as a driver sends it
PREPARE ord_near(pose[]) AS SELECT array_agg(id) FROM (SELECT id FROM ord_clips ORDER BY poses <=> $1 LIMIT 8) x;
SELECT array_agg(clip_id) AS motion_similar_8 FROM motion_similar(41, 'ord_motion', k => 8);
SELECT poses::text AS q41 FROM ord_clips WHERE id = 41 \gset
EXECUTE ord_near(:'q41');
EXECUTE ord_near(NULL);

-- a NULL query: every clip, in no particular order; NULL scores
SELECT count(*) = (SELECT count(*) FROM ord_clips) AS all_clips,
       bool_and(s IS NULL) AS null_scores
  FROM (SELECT id, poses <=> NULL AS s FROM ord_clips ORDER BY poses <=> NULL LIMIT 10000) x;
-- an empty query is an error
SELECT id FROM ord_clips ORDER BY poses <=> '{}'::pose[] LIMIT 1;

-- Outside an index scan, a <=> b is motion_score with the database's only
-- vocabtree index (the definition, to 1e-12), computed as a search of it
-- computes it: bit for bit motion_similar's score of clip a for query b
SELECT abs(((SELECT poses FROM ord_clips WHERE id = 3) <=> (SELECT poses FROM ord_clips WHERE id = 41)) -
           motion_score('ord_motion', (SELECT poses FROM ord_clips WHERE id = 3), (SELECT poses FROM ord_clips WHERE id = 41))) < 1e-12
       AS standalone,
       ((SELECT poses FROM ord_clips WHERE id = 3) <=> (SELECT poses FROM ord_clips WHERE id = 41)) =
       (SELECT score FROM motion_similar((SELECT poses FROM ord_clips WHERE id = 41), 'ord_motion') WHERE clip_id = 3)
       AS as_a_search;
-- and so is poses <=> q in the select list of an ordered scan, row by row
SELECT count(*) AS rows, count(*) FILTER (WHERE o.s = m.score) AS as_motion_similar
  FROM (SELECT id, poses <=> (SELECT poses FROM ord_clips WHERE id = 3) s FROM ord_clips
         ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 50) o
  JOIN motion_similar((SELECT poses FROM ord_clips WHERE id = 3), 'ord_motion') m ON m.clip_id = o.id;
-- a sort over <=> (index scans off) gives the same rows, ties aside
SET enable_indexscan = off;
SELECT ord_plan('SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20') AS sorted;
SELECT * FROM ord_oracle WHERE k = 10;
RESET enable_indexscan;

-- a second table with its own vocabtree index: the index scan still
-- scores with the index it reads; a <=> b alone is ambiguous
CREATE TABLE ord_other (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO ord_other SELECT g, ord_clip(g + 5) FROM generate_series(1, 50) g;
CREATE INDEX ord_other_motion ON ord_other USING vocabtree (poses);
SELECT * FROM ord_oracle WHERE k = 10;
SELECT (SELECT poses FROM ord_clips WHERE id = 3) <=> (SELECT poses FROM ord_clips WHERE id = 41);
SELECT (SELECT array_agg(id) FROM (SELECT id FROM ord_other ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 5) x) =
       (SELECT array_agg(clip_id) FROM motion_similar((SELECT poses FROM ord_clips WHERE id = 3), 'ord_other', k => 5)) AS other_table;

-- an index over a feature subset beside the whole-body one: ORDER BY
-- means the whole body; alone, the subset index serves it with its scores
CREATE INDEX ord_upper ON ord_clips USING vocabtree (poses) WITH (features = 'upper_body');
SELECT ord_plan('SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20') AS with_subset;
DROP INDEX ord_motion;
SELECT ord_plan('SELECT id FROM ord_clips ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 20') AS subset_only;
SELECT bool_and(a.id = b.clip_id AND abs(a.s - b.score) < 1e-9) AND count(*) = 5 AS subset_scores
  FROM (SELECT row_number() OVER () AS n, * FROM (SELECT id, poses <=> (SELECT poses FROM ord_clips WHERE id = 3) AS s FROM ord_clips
         ORDER BY poses <=> (SELECT poses FROM ord_clips WHERE id = 3) LIMIT 5) x) a
  JOIN (SELECT row_number() OVER () AS n, * FROM motion_similar(3, 'ord_upper', k => 5)) b ON a.n = b.n;

-- statement_timeout stops a long ordered scan (a new session decodes the
-- whole index first), and the session goes on
CREATE TABLE ord_big (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO ord_big SELECT g, ARRAY(SELECT (abs(hashint8(g * 1000 + f)) % 4000)::bigint::bit(39)::pose
                                        FROM generate_series(1, 8) f)
  FROM generate_series(1, 20000) g;
CREATE INDEX ord_big_motion ON ord_big USING vocabtree (poses);
\c
SET statement_timeout = '1ms';
SELECT id FROM ord_big ORDER BY poses <=> (SELECT poses FROM ord_big WHERE id = 1) LIMIT 5;
RESET statement_timeout;
SELECT count(*) AS after_timeout FROM (SELECT id FROM ord_big ORDER BY poses <=> (SELECT poses FROM ord_big WHERE id = 1) LIMIT 5) x;

-- Row by row, <=> remembers each pose's leaf from one statement to the
-- next while the index's tree stays the same; another tree (REINDEX with
-- other settings) is descended anew: row by row it is motion_score again
SET enable_indexscan = off;
CREATE TEMP TABLE ord_q AS SELECT poses FROM ord_big WHERE id = 7;
SELECT count(*) FILTER (WHERE abs((b.poses <=> q.poses) - motion_score('ord_big_motion', q.poses, b.poses)) < 1e-12) AS same_tree
  FROM ord_big b, ord_q q WHERE b.id <= 2000;
SELECT count(*) FILTER (WHERE abs((b.poses <=> q.poses) - motion_score('ord_big_motion', q.poses, b.poses)) < 1e-12) AS again
  FROM ord_big b, ord_q q WHERE b.id <= 2000;
ALTER INDEX ord_big_motion SET (min_children = 2, max_children = 3);
REINDEX INDEX ord_big_motion;
SELECT count(*) FILTER (WHERE abs((b.poses <=> q.poses) - motion_score('ord_big_motion', q.poses, b.poses)) < 1e-12) AS another_tree
  FROM ord_big b, ord_q q WHERE b.id <= 2000;
RESET enable_indexscan;

\c pgmotion_regress
DROP DATABASE regress_ordering;
