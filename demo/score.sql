-- pgmotion demo, part 3: the retrieval score of the whole run, in SQL.
-- Every labelled clip whose label has at least 5 clips queries the index
-- through motion_similar; leave-one-out: its own clip is removed from the
-- ranking and from R (the number of other clips with its label).
--   rank-weighted score (Rogers 2007): a relevant clip at rank i <= R adds
--     R - i + 1, divided by R(R+1)/2;
--   AP: the mean over the R relevant clips of the precision at each one's
--     rank (mAP: its mean over queries);
--   P@10: relevant clips among the first 10, over 10.
\pset footer off
SET client_min_messages = warning;
DROP TABLE IF EXISTS demo_run;
\echo 'Every query through motion_similar:'
\timing on
CREATE TABLE demo_run AS
WITH q AS (
  SELECT id, label, count(*) OVER (PARTITION BY label) - 1 AS r
  FROM demo_clips WHERE label IS NOT NULL
), ranked AS (
  SELECT q.id AS qid, q.label, q.r,
         row_number() OVER (PARTITION BY q.id ORDER BY s.score, s.clip_id) AS rank,
         c.label = q.label AS rel
  FROM q
  CROSS JOIN LATERAL motion_similar(q.id, :'idx') s
  JOIN demo_clips c ON c.id = s.clip_id
  WHERE q.r >= 4 AND s.clip_id <> q.id
), hits AS (
  SELECT *, sum(rel::int) OVER (PARTITION BY qid ORDER BY rank) AS hits_so_far FROM ranked
)
SELECT qid, label, r,
       sum(CASE WHEN rel AND rank <= r THEN r - rank + 1 ELSE 0 END)::float8 / (r * (r + 1) / 2) AS rank_score,
       sum(CASE WHEN rel THEN hits_so_far::float8 / rank ELSE 0 END) / r AS ap,
       count(*) FILTER (WHERE rel AND rank <= 10) / 10.0 AS p10
FROM hits GROUP BY qid, label, r;
\timing off

\echo 'Per label (mean over its queries):'
SELECT label, count(*) AS queries, round(100 * avg(rank_score)::numeric, 1) AS "rank score %",
       round(100 * avg(ap)::numeric, 1) AS "AP %", round(100 * avg(p10)::numeric, 1) AS "P@10 %"
FROM demo_run GROUP BY label ORDER BY label;
\echo 'The whole run:'
SELECT count(*) AS queries, round(100 * avg(rank_score)::numeric, 1) AS "rank score %",
       round(100 * avg(ap)::numeric, 1) AS "mAP %", round(100 * avg(p10)::numeric, 1) AS "P@10 %"
FROM demo_run;
