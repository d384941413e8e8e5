-- A query by clip key: the clip itself comes first at score 0 (or tied at
-- 0); the client aborts otherwise.
SELECT count(*) AS wrong FROM (SELECT id FROM clips WHERE id >= (SELECT floor(random() * last_value) FROM clip_ids) ORDER BY id LIMIT 1) c
  WHERE NOT EXISTS (
    SELECT 1 FROM (SELECT s.clip_id, s.score, max(s.score) OVER (ORDER BY s.rn ROWS BETWEEN UNBOUNDED PRECEDING AND 1 PRECEDING) before
                   FROM motion_similar(c.id, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn)) r
    WHERE r.clip_id = c.id AND abs(r.score) < 1e-9 AND coalesce(r.before, 0) < 1e-9) \gset
\if :wrong > 0
SELECT 1 / 0 AS "motion_similar(key) did not rank the clip itself first at score 0";
\endif
