-- A partitioned table searched as one library: motion_similar and motion_score
-- on the parent search every partition's index with the partitions' summed
-- statistics and merge the results; compared with one table of the same rows
-- indexed on the same vocabulary.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;

CREATE TABLE pt (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
CREATE TABLE pt_1 PARTITION OF pt FOR VALUES FROM (1) TO (201);
CREATE TABLE pt_2 PARTITION OF pt FOR VALUES FROM (201) TO (401);
CREATE TABLE pt_3 PARTITION OF pt FOR VALUES FROM (401) TO (1000000);
CREATE TABLE pt_all (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO pt SELECT g, ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose
                               FROM generate_series(1, 6 + (g % 11)::int) f) FROM generate_series(1, 600) g;
INSERT INTO pt_all SELECT * FROM pt;
SELECT motion_tree_build('pt_vocab', 'SELECT poses FROM pt') > 5 AS built;
CREATE INDEX pt_motion ON pt USING vocabtree (poses) WITH (tree = 'pt_vocab');
CREATE INDEX pt_all_motion ON pt_all USING vocabtree (poses) WITH (tree = 'pt_vocab');
SELECT count(*) AS partition_indexes FROM pg_inherits i JOIN pg_class c ON c.oid = i.inhrelid
 WHERE i.inhparent = 'pt_motion'::regclass;

CREATE FUNCTION pt_agree(k int) RETURNS TABLE (queries bigint, same bigint, by_key bigint) LANGUAGE sql AS $$
  SELECT count(*),
         count(*) FILTER (WHERE p.r = w.r),
         count(*) FILTER (WHERE pk.r = w.r)
  FROM pt_all a
  CROSS JOIN LATERAL (SELECT array_agg(clip_id::text || ':' || round(score::numeric, 9)) r FROM motion_similar(a.poses, 'pt', k => k)) p
  CROSS JOIN LATERAL (SELECT array_agg(clip_id::text || ':' || round(score::numeric, 9)) r FROM motion_similar(a.id, 'pt', k => k)) pk
  CROSS JOIN LATERAL (SELECT array_agg(clip_id::text || ':' || round(score::numeric, 9)) r FROM motion_similar(a.poses, 'pt_all_motion', k => k)) w
  WHERE a.id % 37 = 1 $$;
SELECT * FROM pt_agree(10);
SELECT * FROM pt_agree(100);
SELECT count(*) = (SELECT count(*) FROM pt_all) AS all_ranked FROM motion_similar(7, 'pt');
SELECT max(abs(motion_score('pt', (SELECT poses FROM pt WHERE id = 7), poses)
               - motion_score('pt_all_motion', (SELECT poses FROM pt WHERE id = 7), poses))) < 1e-12 AS pair_equal
FROM pt;
-- a partition searched alone scores with its own statistics
SELECT (SELECT array_agg(score) FROM motion_similar(7, 'pt_1', k => 5))
    <> (SELECT array_agg(score) FROM motion_similar(7, 'pt', k => 5)) AS alone_differs;

-- ORDER BY poses <=> q on the parent: a Merge Append of the partitions' index
-- scans, each ranking with the library's statistics, so the order (and with
-- a filter that prunes partitions, the order of the rest) is that of one
-- index over all the rows; pt_all with the same WHERE is the reference, and
-- motion_similar on the parent for the unfiltered ranking.
CREATE FUNCTION pt_plan(q text) RETURNS text LANGUAGE plpgsql AS $$
DECLARE r record; t text := '';
BEGIN
  FOR r IN EXECUTE 'EXPLAIN (COSTS OFF) ' || q LOOP t := t || r."QUERY PLAN" || E'\n'; END LOOP;
  RETURN t;
END $$;
SELECT pt_plan('SELECT id FROM pt ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 10')
       ~ 'Merge Append.*Index Scan using pt_1_poses_idx on pt_1.*Order By: \(poses <=> motion_query\(\$0, ''pt''::regclass\)\)' AS merge_of_scans;
SELECT pt_plan('SELECT id FROM pt WHERE id > 250 ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 10')
       !~ 'on pt_1\M' AS pruned;
-- Ties (equal scores) come out of a Merge Append in no set order: a ranking
-- is compared as its scores in rank order and its ids ordered by (score, id)
-- below the last score.
CREATE FUNCTION pt_rows(q text) RETURNS text LANGUAGE plpgsql AS $$
DECLARE r text;
BEGIN
  EXECUTE format($f$
    WITH r AS (SELECT row_number() OVER () n, id, round(s::numeric, 9) s FROM (%s) x)
    SELECT array_agg(s ORDER BY n)::text || ' ' ||
           coalesce(array_agg(id ORDER BY s, id) FILTER (WHERE s < (SELECT max(s) FROM r)), '{}')::text FROM r$f$, q) INTO r;
  RETURN r;
END $$;
CREATE FUNCTION pt_ordered(k int, filter text) RETURNS TABLE (queries bigint, same bigint, scanned bigint) LANGUAGE plpgsql AS $$
DECLARE a record; q text; p text; w text; n bigint := 0; same bigint := 0; scanned bigint := 0;
BEGIN
  PERFORM set_config('enable_sort', 'off', true);
  FOR a IN SELECT id FROM pt_all WHERE id % 37 = 1 LOOP
    q := format('SELECT id, poses <=> (SELECT poses FROM pt_all WHERE id = %1$s) s FROM @table WHERE %2$s
                  ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = %1$s) LIMIT %3$s', a.id, filter, k);
    p := pt_rows(replace(q, '@table', 'pt'));
    w := pt_rows(replace(q, '@table', 'pt_all'));
    n := n + 1;
    same := same + (p = w)::int;
    scanned := scanned + (pt_plan(replace(q, '@table', 'pt')) ~ 'Merge Append.*Index Scan using pt_[23]_poses_idx')::int;
  END LOOP;
  PERFORM set_config('enable_sort', 'on', true);
  RETURN QUERY SELECT n, same, scanned;
END $$;
SELECT * FROM pt_ordered(10, 'true');
SELECT * FROM pt_ordered(100, 'true');
SELECT * FROM pt_ordered(10, 'id > 250');
SELECT * FROM pt_ordered(20, 'id % 3 = 0');
-- the order is motion_similar's on the parent, and the scores <=> gives row
-- by row are the library's (those of pt_all, and of motion_score on the parent)
SELECT pt_rows('SELECT id, poses <=> (SELECT poses FROM pt WHERE id = 7) s FROM pt ORDER BY poses <=> (SELECT poses FROM pt WHERE id = 7) LIMIT 20')
     = pt_rows('SELECT clip_id AS id, score AS s FROM motion_similar(7, ''pt'', k => 20)') AS as_motion_similar;
SELECT count(*) AS rows, count(*) FILTER (WHERE o.s = m.score) AS exact_scores
  FROM (SELECT id, poses <=> (SELECT poses FROM pt WHERE id = 7) s FROM pt
         ORDER BY poses <=> (SELECT poses FROM pt WHERE id = 7) LIMIT 100) o
  JOIN motion_similar(7, 'pt') m ON m.clip_id = o.id;
SELECT max(abs(s - motion_score('pt', (SELECT poses FROM pt WHERE id = 7), poses))) < 1e-12 AS row_scores
  FROM (SELECT poses, poses <=> (SELECT poses FROM pt WHERE id = 7) s FROM pt) x;
SELECT max(abs(s - w)) < 1e-12 AS as_one_index
  FROM (SELECT id, poses <=> (SELECT poses FROM pt WHERE id = 7) s FROM pt) x
  JOIN (SELECT id, poses <=> (SELECT poses FROM pt WHERE id = 7) w FROM pt_all) y USING (id);
-- a partition queried itself ranks with its own statistics, as motion_similar on it
SELECT pt_rows('SELECT id, poses <=> (SELECT poses FROM pt WHERE id = 7) s FROM pt_1 ORDER BY poses <=> (SELECT poses FROM pt WHERE id = 7) LIMIT 20')
     = pt_rows('SELECT clip_id AS id, score AS s FROM motion_similar(7, ''pt_1'', k => 20)') AS partition_own;
-- a role with SELECT on the parent only
CREATE ROLE pt_reader;
GRANT SELECT ON pt, pt_all TO pt_reader;
SET ROLE pt_reader;
SELECT * FROM pt_ordered(10, 'id > 250');
SELECT count(*) FROM motion_similar(7, 'pt_1', k => 3);
RESET ROLE;

-- after inserts into one partition, deletes and VACUUM in another (the same on pt_all)
INSERT INTO pt SELECT g, ARRAY(SELECT (abs(hashint8(g % 89 * 1000 + f)) % 400)::bigint::bit(39)::pose
                               FROM generate_series(1, 5 + (g % 7)::int) f) FROM generate_series(601, 700) g;
INSERT INTO pt_all SELECT * FROM pt WHERE id > 600;
DELETE FROM pt WHERE id BETWEEN 201 AND 400 AND id % 4 = 0;
DELETE FROM pt_all WHERE id BETWEEN 201 AND 400 AND id % 4 = 0;
VACUUM pt_2;
VACUUM pt_all;
SELECT * FROM pt_agree(10);
SELECT * FROM pt_ordered(10, 'true');
SELECT * FROM pt_ordered(10, 'id > 250');

-- partitions indexed over different trees, or not at all, are errors
CREATE TABLE pq (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
CREATE TABLE pq_1 PARTITION OF pq FOR VALUES FROM (1) TO (301);
CREATE TABLE pq_2 PARTITION OF pq FOR VALUES FROM (301) TO (1000000);
INSERT INTO pq SELECT * FROM pt_all;
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
SELECT id FROM pq ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 3;
CREATE INDEX pq_1_motion ON pq_1 USING vocabtree (poses);
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
CREATE INDEX pq_2_motion ON pq_2 USING vocabtree (poses);
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
SELECT id FROM pq ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 3;
-- partitions with enhanced scoring have no summed statistics to order with
CREATE TABLE pn (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
CREATE TABLE pn_1 PARTITION OF pn FOR VALUES FROM (1) TO (301);
CREATE TABLE pn_2 PARTITION OF pn FOR VALUES FROM (301) TO (1000000);
INSERT INTO pn SELECT * FROM pt_all;
CREATE INDEX ON pn USING vocabtree (poses) WITH (tree = 'pt_vocab', scoring = 'enhanced');
SELECT id FROM pn ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 3;
SET enable_sort = off;
SELECT id FROM pn WHERE id > 400 ORDER BY poses <=> (SELECT poses FROM pt_all WHERE id = 7) LIMIT 3;
RESET enable_sort;
DROP TABLE pn;
CREATE TABLE pe (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
SELECT count(*) FROM motion_similar(7, 'pe', k => 3);
DROP TABLE pt, pt_all, pq, pe;
DROP ROLE pt_reader;
DELETE FROM motion_vocabulary WHERE name = 'pt_vocab';
