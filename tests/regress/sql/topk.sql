-- motion_similar's k argument: the best k visible clips, equal to the first
-- k of the exhaustive motion_score ranking (score on a 1e-12 grid, then
-- id), with pending clips, deletes, a rolled-back insert and after VACUUM.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;

-- Synthetic clips: poses from 400 values, so clips share nodes; clips whose
-- ids are equal modulo 97 are identical (ties at score 0).
CREATE FUNCTION topk_clip(g bigint) RETURNS pose[] LANGUAGE sql IMMUTABLE AS $$
  SELECT ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose
                 FROM generate_series(1, 6 + (g % 11)::int) f) $$;
CREATE TABLE topk_clips (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO topk_clips SELECT g, topk_clip(g) FROM generate_series(1, 300) g;
CREATE INDEX topk_motion ON topk_clips USING vocabtree (poses);

-- Rows where motion_similar(q, k => k) and the exhaustive ranking differ
-- (in clip or score, rank by rank); 0 when they agree.
CREATE FUNCTION topk_disagreements(q bigint, k int) RETURNS bigint LANGUAGE sql AS $$
  WITH a AS (SELECT row_number() OVER () AS n, clip_id, score FROM motion_similar(q, 'topk_motion', k => k)),
       b AS (SELECT row_number() OVER (ORDER BY round(s::numeric, 12), id) AS n, id, s
               FROM (SELECT id, motion_score('topk_motion', (SELECT poses FROM topk_clips WHERE id = q), poses) AS s
                       FROM topk_clips) x
              ORDER BY n LIMIT k)
  SELECT count(*) FROM a FULL JOIN b ON a.n = b.n
   WHERE a.clip_id IS DISTINCT FROM b.id OR NOT abs(a.score - b.s) <= 1e-9 $$;
CREATE VIEW topk_oracle AS
  SELECT k, sum(topk_disagreements(q, k)) AS disagreements
    FROM (VALUES (1), (10), (100), (400)) k(k), (VALUES (3), (17), (41), (77)) q(q)
   GROUP BY k ORDER BY k;

SELECT * FROM topk_oracle;
-- k counts rows; 0 gives none, NULL every clip; both forms, named or not
SELECT (SELECT count(*) FROM motion_similar(3, 'topk_motion', k => 10)) AS k10,
       (SELECT count(*) FROM motion_similar(3, 'topk_motion', 0)) AS k0,
       (SELECT count(*) FROM motion_similar(3, 'topk_motion', k => NULL)) AS all_clips,
       (SELECT count(*) FROM motion_similar((SELECT poses FROM topk_clips WHERE id = 3), 'topk_motion', k => 7)) AS poses_k7;
-- the first k of the full ranking
SELECT (SELECT array_agg(clip_id) FROM motion_similar(41, 'topk_motion', k => 25)) =
       (SELECT array_agg(clip_id) FROM (SELECT clip_id FROM motion_similar(41, 'topk_motion') LIMIT 25) x) AS prefix;
SELECT * FROM motion_similar(3, 'topk_motion', k => -1);

-- pending clips
INSERT INTO topk_clips SELECT g, topk_clip(g) FROM generate_series(301, 420) g;
SELECT * FROM topk_oracle;
-- deleted clips still in the index: clip 17's identical clips (its best
-- matches) and every fifth; the search goes on past them to k visible ones
DELETE FROM topk_clips WHERE (id % 97 = 17 AND id <> 17) OR id % 5 = 0;
SELECT count(*) AS k10_after_deletes FROM motion_similar(17, 'topk_motion', k => 10);
SELECT * FROM topk_oracle;
-- a rolled-back insert of clip 3's twins
BEGIN;
INSERT INTO topk_clips SELECT g, topk_clip(3) FROM generate_series(1000, 1020) g;
ROLLBACK;
SELECT count(*) AS rolled_back_found FROM motion_similar(3, 'topk_motion', k => 30) WHERE clip_id >= 1000;
SELECT * FROM topk_oracle;
-- after VACUUM (heap pages all-visible: the visibility-map shortcut)
VACUUM topk_clips;
SELECT * FROM topk_oracle;
DELETE FROM topk_clips WHERE id % 7 = 0 AND id NOT IN (3, 17, 41, 77);
INSERT INTO topk_clips SELECT g, topk_clip(g) FROM generate_series(421, 460) g;
VACUUM topk_clips;
SELECT * FROM topk_oracle;

-- a table stands for its one vocabtree index (other tables' vocabtree
-- indexes, e.g. those of the vocabtree suite, do not make it ambiguous)
SELECT (SELECT array_agg(clip_id) FROM motion_similar(3, 'topk_clips', k => 5)) =
       (SELECT array_agg(clip_id) FROM motion_similar(3, 'topk_motion', k => 5)) AS table_is_its_index,
       motion_score('topk_clips', (SELECT poses FROM topk_clips WHERE id = 3), (SELECT poses FROM topk_clips WHERE id = 41)) =
       motion_score('topk_motion', (SELECT poses FROM topk_clips WHERE id = 3), (SELECT poses FROM topk_clips WHERE id = 41)) AS score_too;
CREATE TABLE topk_noindex (id bigint PRIMARY KEY, poses pose[]);
SELECT * FROM motion_similar(3, 'topk_noindex');
CREATE INDEX topk_motion2 ON topk_clips USING vocabtree (poses);
SELECT * FROM motion_similar(3, 'topk_clips');
DROP INDEX topk_motion2;

-- statement_timeout stops a long first search (a new session decodes the
-- whole index), and the session goes on
CREATE TABLE topk_big (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO topk_big SELECT g, ARRAY(SELECT (abs(hashint8(g * 1000 + f)) % 4000)::bigint::bit(39)::pose
                                        FROM generate_series(1, 8) f)
  FROM generate_series(1, 20000) g;
CREATE INDEX topk_big_motion ON topk_big USING vocabtree (poses);
\c
SET statement_timeout = '1ms';
SELECT count(*) FROM motion_similar(1, 'topk_big', k => 5);
RESET statement_timeout;
SELECT count(*) AS after_timeout FROM motion_similar(1, 'topk_big', k => 5);

-- row estimates (the support function): k when constant, else the index's
-- clips (reltuples), else the default 1000
CREATE FUNCTION topk_plan_rows(q text) RETURNS int LANGUAGE plpgsql AS $$
DECLARE j json;
BEGIN
  EXECUTE 'EXPLAIN (FORMAT JSON) ' || q INTO j;
  RETURN (j -> 0 -> 'Plan' ->> 'Plan Rows')::int;
END $$;
SELECT topk_plan_rows('SELECT * FROM motion_similar(3, ''topk_motion'', k => 7)') AS k7,
       topk_plan_rows('SELECT * FROM motion_similar(3, ''topk_motion'')') =
         (SELECT reltuples::int FROM pg_class WHERE relname = 'topk_motion') AS index_clips,
       (SELECT reltuples::int FROM pg_class WHERE relname = 'topk_motion') > 0 AS counted,
       topk_plan_rows('SELECT * FROM motion_similar(3, ''topk_clips'')') =
         (SELECT reltuples::int FROM pg_class WHERE relname = 'topk_clips') AS table_rows,
       topk_plan_rows('SELECT * FROM motion_similar(3)') AS no_index;
