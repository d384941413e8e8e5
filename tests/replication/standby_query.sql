-- A query on the standby (pgbench, persistent sessions while the standby
-- replays): in one statement motion_similar must return exactly the rows
-- visible to it; the client aborts (division by zero) otherwise.
\set k random(1, :nsrc)
WITH s AS MATERIALIZED (SELECT clip_id FROM motion_similar(stress_variant(:k), 'clips_motion')),
     t AS MATERIALIZED (SELECT id FROM clips)
SELECT (SELECT count(*) FROM (SELECT clip_id FROM s EXCEPT ALL SELECT id FROM t) a)
     + (SELECT count(*) FROM (SELECT id FROM t EXCEPT ALL SELECT clip_id FROM s) b) AS wrong \gset
\if :wrong > 0
SELECT 1 / 0 AS "motion_similar on the standby did not return exactly the visible rows";
\endif
\sleep 100 ms
