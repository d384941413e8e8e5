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

-- after inserts into one partition, deletes and VACUUM in another (the same on pt_all)
INSERT INTO pt SELECT g, ARRAY(SELECT (abs(hashint8(g % 89 * 1000 + f)) % 400)::bigint::bit(39)::pose
                               FROM generate_series(1, 5 + (g % 7)::int) f) FROM generate_series(601, 700) g;
INSERT INTO pt_all SELECT * FROM pt WHERE id > 600;
DELETE FROM pt WHERE id BETWEEN 201 AND 400 AND id % 4 = 0;
DELETE FROM pt_all WHERE id BETWEEN 201 AND 400 AND id % 4 = 0;
VACUUM pt_2;
VACUUM pt_all;
SELECT * FROM pt_agree(10);

-- partitions indexed over different trees, or not at all, are errors
CREATE TABLE pq (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
CREATE TABLE pq_1 PARTITION OF pq FOR VALUES FROM (1) TO (301);
CREATE TABLE pq_2 PARTITION OF pq FOR VALUES FROM (301) TO (1000000);
INSERT INTO pq SELECT * FROM pt_all;
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
CREATE INDEX pq_1_motion ON pq_1 USING vocabtree (poses);
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
CREATE INDEX pq_2_motion ON pq_2 USING vocabtree (poses);
SELECT count(*) FROM motion_similar(7, 'pq', k => 3);
CREATE TABLE pe (id bigint PRIMARY KEY, poses pose[]) PARTITION BY RANGE (id);
SELECT count(*) FROM motion_similar(7, 'pe', k => 3);
DROP TABLE pt, pt_all, pq, pe;
DELETE FROM motion_vocabulary WHERE name = 'pt_vocab';
