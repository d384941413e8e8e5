-- pgmotion demo: the top 10 of one query (psql variables :qid, :idx).
-- motion_similar ranks every clip by the IDF-weighted L1 score (0 = same
-- distribution of poses, 2 = nothing in common), best first; the join
-- brings the labels and metadata.
\pset footer off
SELECT row_number() OVER (ORDER BY s.score, s.clip_id) AS rank,
       c.name, c.label,
       CASE WHEN s.clip_id = q.id THEN 'itself'
            WHEN c.label = q.label THEN 'yes' ELSE '' END AS same_label,
       c.frame_count AS frames, round(s.score::numeric, 4) AS score
FROM (SELECT id, label, poses FROM demo_clips WHERE id = :qid) q
CROSS JOIN LATERAL motion_similar(q.poses, :'idx') s
JOIN demo_clips c ON c.id = s.clip_id
ORDER BY s.score, s.clip_id
LIMIT 10;
