-- motion_index_check and rows whose TOAST chunks are gone: a row whose insert
-- aborted, or whose delete committed, keeps its index entry until VACUUM of
-- the table, while its TOAST chunks can already be removed by a VACUUM of the
-- TOAST table alone (as autovacuum does). The check must not detoast them.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
CREATE TABLE toasty (id bigint PRIMARY KEY, poses pose[]);
-- out of line and uncompressed: every clip's poses are TOAST chunks
ALTER TABLE toasty ALTER COLUMN poses SET STORAGE EXTERNAL;
CREATE FUNCTION toasty_clip(g int) RETURNS pose[] LANGUAGE sql AS $$
  SELECT array_agg((((g % 5) * 7919 + (i / 10) * 104729) % 549755813888)::bigint::pose ORDER BY i)
  FROM generate_series(1, 600) i
$$;
INSERT INTO toasty SELECT g, toasty_clip(g) FROM generate_series(1, 40) g;
SELECT pg_column_size(poses) < 600 * 8 AS compressed, pg_relation_size(reltoastrelid) > 0 AS out_of_line
FROM toasty, pg_class WHERE id = 1 AND oid = 'toasty'::regclass;
CREATE INDEX toasty_motion ON toasty USING vocabtree (poses);
BEGIN;
INSERT INTO toasty SELECT 100 + g, toasty_clip(g) FROM generate_series(1, 3) g;
ROLLBACK;
DELETE FROM toasty WHERE id <= 2;
SELECT reltoastrelid::regclass AS toast FROM pg_class WHERE oid = 'toasty'::regclass \gset
VACUUM :toast;
-- the index still holds the 2 deleted clips of its generation and the 3
-- rolled-back pending ones (43 clips, 38 live); their poses are not compared
SELECT regexp_replace(motion_index_check('toasty_motion'), '[0-9]+ nodes', 'N nodes');
VACUUM (INDEX_CLEANUP ON) toasty;
SELECT regexp_replace(motion_index_check('toasty_motion'), '[0-9]+ nodes', 'N nodes');
DROP TABLE toasty;
DROP FUNCTION toasty_clip;
