-- A query by poses through the default index (the one vocabtree index of
-- the database; during REINDEX CONCURRENTLY the new one is not valid yet).
-- In the same statement (one snapshot) motion_similar must return exactly
-- the visible rows of the table: the script fails (a division by zero
-- aborts the client) when it returns another id or misses one.
\set k random(1, :nsrc)
WITH s AS MATERIALIZED (SELECT clip_id FROM motion_similar(stress_variant(:k))),
     t AS MATERIALIZED (SELECT id FROM clips)
SELECT (SELECT count(*) FROM (SELECT clip_id FROM s EXCEPT ALL SELECT id FROM t) a)
     + (SELECT count(*) FROM (SELECT id FROM t EXCEPT ALL SELECT clip_id FROM s) b) AS wrong \gset
\if :wrong > 0
SELECT 1 / 0 AS "motion_similar did not return exactly the visible rows";
\endif
