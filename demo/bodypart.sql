-- pgmotion demo: search by body part (psql variables :qid, :idx). The
-- index demo_clips_upper keeps only the upper body's features
-- (WITH (features = 'upper_body')): what the legs do has no effect on its
-- scores. The same query, its top 5 by the whole body and by the upper
-- body side by side; features => picks the table's index over that set.
\pset footer off
WITH q AS (SELECT poses FROM demo_clips WHERE id = :qid),
whole AS (
  SELECT row_number() OVER (ORDER BY s.score, s.clip_id) AS rank, s.clip_id, s.score
  FROM q, motion_similar(q.poses, :'idx', k => 5) s
),
upper AS (
  SELECT row_number() OVER (ORDER BY s.score, s.clip_id) AS rank, s.clip_id, s.score
  FROM q, motion_similar(q.poses, 'demo_clips', k => 5, features => 'upper_body') s
)
SELECT w.rank,
       cw.name || coalesce(' (' || cw.label || ')', '') AS whole_body, round(w.score::numeric, 4) AS score,
       cu.name || coalesce(' (' || cu.label || ')', '') AS upper_body, round(u.score::numeric, 4) AS upper_score
FROM whole w JOIN upper u USING (rank)
JOIN demo_clips cw ON cw.id = w.clip_id
JOIN demo_clips cu ON cu.id = u.clip_id
ORDER BY w.rank;
