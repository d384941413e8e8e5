-- Global statistics: motion_index_statistics, motion_statistics_sum, and
-- searches with statistics => s, over tables sharing a vocabulary: three
-- partitions searched one by one with the sum of their statistics give the
-- ranking and the scores of one index over all their clips.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;

CREATE TABLE st_all (id bigint PRIMARY KEY, poses pose[]);
INSERT INTO st_all SELECT g, ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose
                                   FROM generate_series(1, 6 + (g % 11)::int) f) FROM generate_series(1, 600) g;
SELECT motion_tree_build('st_vocab', 'SELECT poses FROM st_all') > 5 AS built;
CREATE TABLE st_p0 AS SELECT * FROM st_all WHERE id % 3 = 0;
CREATE TABLE st_p1 AS SELECT * FROM st_all WHERE id % 3 = 1;
CREATE TABLE st_p2 AS SELECT * FROM st_all WHERE id % 3 = 2;
ALTER TABLE st_p0 ADD PRIMARY KEY (id);
ALTER TABLE st_p1 ADD PRIMARY KEY (id);
ALTER TABLE st_p2 ADD PRIMARY KEY (id);
CREATE INDEX st_all_motion ON st_all USING vocabtree (poses) WITH (tree = 'st_vocab');
CREATE INDEX st_p0_motion ON st_p0 USING vocabtree (poses) WITH (tree = 'st_vocab');
CREATE INDEX st_p1_motion ON st_p1 USING vocabtree (poses) WITH (tree = 'st_vocab');
CREATE INDEX st_p2_motion ON st_p2 USING vocabtree (poses) WITH (tree = 'st_vocab');

-- The partitions' statistics add up to the whole's, byte for byte.
CREATE FUNCTION st_sum() RETURNS bytea LANGUAGE sql AS $$
  SELECT motion_statistics_sum(motion_index_statistics(i::regclass))
    FROM unnest(ARRAY['st_p0_motion', 'st_p1_motion', 'st_p2_motion']) i $$;
SELECT st_sum() = motion_index_statistics('st_all_motion') AS sum_is_whole,
       (SELECT clips FROM motion_statistics_info(st_sum())) AS clips,
       (SELECT nodes FROM motion_statistics_info(st_sum())) = (SELECT nodes FROM motion_vocabulary WHERE name = 'st_vocab') AS nodes,
       (SELECT clips FROM motion_statistics_info(motion_index_statistics('st_p1_motion'))) AS p1_clips;

-- Merged top 10 of the three partitions = the whole index's top 10.
CREATE FUNCTION st_merged(q pose[], k int) RETURNS TABLE (clip_id bigint, score float8) LANGUAGE sql AS $$
  SELECT clip_id, score FROM (
    SELECT * FROM motion_similar(q, 'st_p0_motion', k => k, statistics => st_sum())
    UNION ALL SELECT * FROM motion_similar(q, 'st_p1_motion', k => k, statistics => st_sum())
    UNION ALL SELECT * FROM motion_similar(q, 'st_p2_motion', k => k, statistics => st_sum())) m
  ORDER BY round(score::numeric, 9), clip_id LIMIT k $$;
CREATE FUNCTION st_whole(q pose[], k int) RETURNS TABLE (clip_id bigint, score float8) LANGUAGE sql AS $$
  SELECT clip_id, score FROM motion_similar(q, 'st_all_motion', k => k) ORDER BY round(score::numeric, 9), clip_id $$;
CREATE FUNCTION st_agree(k int) RETURNS TABLE (queries bigint, same_ids bigint) LANGUAGE sql AS $$
  SELECT count(*), count(*) FILTER (WHERE m.ids = w.ids)
  FROM st_all a
  CROSS JOIN LATERAL (SELECT array_agg(clip_id ORDER BY round(score::numeric, 9), clip_id) ids FROM st_merged(a.poses, k)) m
  CROSS JOIN LATERAL (SELECT array_agg(clip_id ORDER BY round(score::numeric, 9), clip_id) ids FROM st_whole(a.poses, k)) w
  WHERE a.id % 37 = 1 $$;
CREATE FUNCTION st_score_diff(k int) RETURNS float8 LANGUAGE sql AS $$
  SELECT max(abs(m.score - w.score)) FROM st_all a
  CROSS JOIN LATERAL (SELECT row_number() OVER (ORDER BY round(score::numeric, 9), clip_id) n, * FROM st_merged(a.poses, k)) m
  JOIN LATERAL (SELECT row_number() OVER (ORDER BY round(score::numeric, 9), clip_id) n, * FROM st_whole(a.poses, k)) w ON w.n = m.n
  WHERE a.id % 37 = 1 $$;
SELECT queries, same_ids = queries AS all_same, st_score_diff(10) < 1e-9 AS scores_equal FROM st_agree(10);
SELECT queries, same_ids = queries AS all_same, st_score_diff(100) < 1e-9 AS scores_equal FROM st_agree(100);
-- motion_score with the statistics is the whole index's motion_score
SELECT max(abs(motion_score('st_p2_motion', (SELECT poses FROM st_all WHERE id = 5), poses, st_sum())
               - motion_score('st_all_motion', (SELECT poses FROM st_all WHERE id = 5), poses))) < 1e-12 AS pair_equal
FROM st_p2;
-- without the statistics a partition scores with its own: other scores
SELECT (SELECT array_agg(score) FROM motion_similar((SELECT poses FROM st_all WHERE id = 5), 'st_p2_motion', k => 5))
    <> (SELECT array_agg(score) FROM motion_similar((SELECT poses FROM st_all WHERE id = 5), 'st_p2_motion', k => 5, statistics => st_sum()))
    AS own_statistics_differ;

-- After inserts (pending clips) and deletes + VACUUM on some partitions, done alike on the whole.
INSERT INTO st_all SELECT g, ARRAY(SELECT (abs(hashint8(g % 89 * 1000 + f)) % 400)::bigint::bit(39)::pose
                                   FROM generate_series(1, 5 + (g % 7)::int) f) FROM generate_series(601, 690) g;
INSERT INTO st_p1 SELECT * FROM st_all WHERE id > 600;
DELETE FROM st_all WHERE id <= 600 AND id % 3 = 2 AND id % 5 = 0;
DELETE FROM st_p2 WHERE id % 5 = 0;
VACUUM st_all;
VACUUM st_p2;
SELECT st_sum() = motion_index_statistics('st_all_motion') AS sum_is_whole_after_changes;
SELECT queries, same_ids = queries AS all_same, st_score_diff(10) < 1e-9 AS scores_equal FROM st_agree(10);

-- Unit counts (U, U_i, what motion_locate weighs with by default) add up
-- as well, in their own bytes; motion_locate on the three tables with the
-- summed counts, merged, locates as on st_all (both kinds of counts).
CREATE FUNCTION st_units() RETURNS bytea LANGUAGE sql AS $$
  SELECT motion_statistics_sum(motion_index_statistics(i::regclass, statistics => 'units'))
    FROM unnest(ARRAY['st_p0_motion', 'st_p1_motion', 'st_p2_motion']) i $$;
SELECT st_units() = motion_index_statistics('st_all_motion', statistics => 'units') AS units_sum_is_whole,
       (SELECT clips FROM motion_statistics_info(st_units())) > (SELECT clips FROM motion_statistics_info(st_sum())) AS more_units_than_clips;
CREATE FUNCTION st_located(q pose[], st text, counts bytea, tables text[]) RETURNS text LANGUAGE sql AS $$
  SELECT string_agg(clip_id || ':' || start_frame || '-' || end_frame || ':' || score, ' ' ORDER BY score, clip_id, start_frame)
    FROM (SELECT l.* FROM unnest(tables) i, motion_locate(q, i::regclass, k => 10, statistics => st, counts => counts) l
           ORDER BY score, clip_id, start_frame LIMIT 10) x $$;
SELECT count(*) AS queries,
       count(*) FILTER (WHERE st_located(q, 'units', st_units(), ARRAY['st_p0_motion', 'st_p1_motion', 'st_p2_motion'])
                            = st_located(q, 'units', NULL, ARRAY['st_all_motion'])) AS units_same,
       count(*) FILTER (WHERE st_located(q, 'clips', st_sum(), ARRAY['st_p0_motion', 'st_p1_motion', 'st_p2_motion'])
                            = st_located(q, 'clips', NULL, ARRAY['st_all_motion'])) AS clips_same,
       count(*) FILTER (WHERE st_located(q, 'units', NULL, ARRAY['st_p0_motion', 'st_p1_motion', 'st_p2_motion'])
                            = st_located(q, 'units', NULL, ARRAY['st_all_motion'])) AS own_counts_same
  FROM (SELECT poses[2:6] q FROM st_all WHERE id % 50 = 7) x;

-- Errors: statistics of another tree, bad bytes, enhanced indexes.
SELECT count(*) FROM motion_similar((SELECT poses FROM st_all WHERE id = 7), 'st_p0_motion', k => 5, statistics => st_units());
SELECT count(*) FROM motion_locate((SELECT poses[2:6] FROM st_all WHERE id = 7), 'st_p0_motion', counts => st_sum());
SELECT motion_statistics_sum(s) FROM (VALUES (st_units()), (st_sum())) v(s);
SELECT motion_index_statistics('st_p0_motion', statistics => 'frames');
CREATE INDEX st_p0_own ON st_p0 USING vocabtree (poses) WITH (features = 'upper_body');
SELECT count(*) FROM motion_locate((SELECT poses[2:6] FROM st_all WHERE id = 7), 'st_p0_own', counts => st_units());
SELECT count(*) FROM motion_similar((SELECT poses FROM st_all WHERE id = 7), 'st_p0_own', k => 5, statistics => st_sum());
SELECT motion_statistics_sum(s) FROM (VALUES (motion_index_statistics('st_p0_own')), (st_sum())) v(s);
SELECT count(*) FROM motion_similar((SELECT poses FROM st_all WHERE id = 7), 'st_p0_motion', k => 5, statistics => '\x00'::bytea);
SELECT * FROM motion_statistics_info(overlay(st_sum() placing '\x09'::bytea from 21));
ALTER INDEX st_p1_motion SET (scoring = 'enhanced');
SELECT count(*) FROM motion_similar((SELECT poses FROM st_all WHERE id = 7), 'st_p1_motion', k => 5, statistics => st_sum());
DROP TABLE st_all, st_p0, st_p1, st_p2;
DELETE FROM motion_vocabulary WHERE name = 'st_vocab';
