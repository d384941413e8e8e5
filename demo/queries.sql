-- pgmotion demo, part 2: pick the example queries (psql variable :idx is
-- the index name). One clip of each of up to three labels spread over the
-- alphabet (labels with at least 5 clips); without labels, the first three clips.
SET client_min_messages = warning;
DROP TABLE IF EXISTS demo_queries;
CREATE TABLE demo_queries AS
WITH labels AS (
  SELECT label, min(id) AS first_id, row_number() OVER (ORDER BY label) AS k, count(*) OVER () AS n
  FROM demo_clips WHERE label IS NOT NULL GROUP BY label HAVING count(*) >= 5
)
SELECT first_id AS id FROM labels
WHERE k IN (1, (n + 1) / 2, n)
UNION
SELECT id FROM (SELECT id FROM demo_clips ORDER BY id LIMIT 3) f
WHERE NOT EXISTS (SELECT 1 FROM labels);
