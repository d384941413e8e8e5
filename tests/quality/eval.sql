-- Leave-one-out retrieval quality through motion_similar (labels with at least 5 clips):
-- the thesis's rank-weighted score, mean average precision, precision at 10,
-- averaged over labels. psql variables: tbl (the clips table), idx (its vocabtree index).
CREATE TEMP TABLE q AS
SELECT c.id, c.label, (SELECT count(*) FROM :tbl d WHERE d.label = c.label AND d.id <> c.id) AS r
FROM :tbl c WHERE (SELECT count(*) FROM :tbl d WHERE d.label = c.label) >= 5;
CREATE TEMP TABLE ranks AS
SELECT q.id, q.label, q.r, s.n, (d.label = q.label) AS rel
FROM q CROSS JOIN LATERAL (
  SELECT row_number() OVER () AS n, clip_id FROM motion_similar(q.id, :'idx') WHERE clip_id <> q.id) s
JOIN :tbl d ON d.id = s.clip_id;
WITH per_q AS (
  SELECT id, label, r,
         sum(CASE WHEN rel AND n <= r THEN r - n + 1 ELSE 0 END)::float8 / (r * (r + 1) / 2.0) AS rank_score,
         (SELECT avg(prec) FROM (SELECT (count(*) FILTER (WHERE rel) OVER (ORDER BY n))::float8 / n AS prec, rel FROM ranks x WHERE x.id = ranks.id ORDER BY n) y WHERE rel) AS ap,
         count(*) FILTER (WHERE rel AND n <= 10)::float8 / 10 AS p10
  FROM ranks GROUP BY id, label, r),
per_label AS (SELECT label, avg(rank_score) rs, avg(ap) ap, avg(p10) p10 FROM per_q GROUP BY label)
SELECT round(avg(rs)::numeric, 3) AS rank_score, round(avg(ap)::numeric, 3) AS map, round(avg(p10)::numeric, 3) AS p_at_10, count(*) AS labels FROM per_label;
