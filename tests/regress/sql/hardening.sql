-- vocabtree hardening (issue 12): bounds on the options that make a build
-- quadratic and maintenance_work_mem; the primary-key column the index
-- depends on; a partial index in motion_index_check; who may run the
-- check; the tree an index created empty builds on its own.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;

-- max_points is at most 5000 (affinity propagation is quadratic in it)
CREATE TABLE h_clips (id bigint PRIMARY KEY, label text, poses pose[]);
CREATE INDEX h_big ON h_clips USING vocabtree (poses) WITH (max_points = 20000);
-- a clustering that needs more than maintenance_work_mem is refused, naming
-- the setting: 3,000 distinct poses, all build samples (sample_stride = 1)
INSERT INTO h_clips SELECT 1, 'walk',
  array_agg(((g * 2654435761) % 549755813888)::bigint::pose ORDER BY g) FROM generate_series(1, 3000) g;
SET maintenance_work_mem = '64MB';
CREATE INDEX h_mem ON h_clips USING vocabtree (poses) WITH (max_points = 3000, sample_stride = 1);
RESET maintenance_work_mem;

-- The index depends on the primary-key column: dropping it is refused.
DELETE FROM h_clips;
INSERT INTO h_clips SELECT g, 'walk', ARRAY[(g % 7)::bigint::pose, (g % 5)::bigint::pose] FROM generate_series(1, 30) g;
CREATE INDEX h_motion ON h_clips USING vocabtree (poses);
ALTER TABLE h_clips DROP COLUMN id;
-- A changed primary key: every write and search is a clear error until REINDEX.
ALTER TABLE h_clips ADD COLUMN id2 int;
UPDATE h_clips SET id2 = id + 100;
ALTER TABLE h_clips DROP CONSTRAINT h_clips_pkey;
ALTER TABLE h_clips ADD PRIMARY KEY (id2);
INSERT INTO h_clips (id, id2, label, poses) VALUES (31, 131, 'walk', ARRAY[1::bigint::pose]);
SELECT count(*) FROM motion_similar(ARRAY[1::bigint::pose], 'h_motion');
SELECT motion_index_check('h_motion');
REINDEX INDEX h_motion;
INSERT INTO h_clips (id, id2, label, poses) VALUES (31, 131, 'walk', ARRAY[1::bigint::pose]);
SELECT min(clip_id), max(clip_id), count(*) FROM motion_similar(ARRAY[1::bigint::pose], 'h_motion');
SELECT motion_index_check('h_motion');
-- now the old key column may go, the new one not; CASCADE drops the index
ALTER TABLE h_clips DROP COLUMN id;
ALTER TABLE h_clips DROP COLUMN id2;
ALTER TABLE h_clips DROP COLUMN id2 CASCADE;
SELECT count(*) FROM pg_class WHERE relname = 'h_motion';
DROP TABLE h_clips;

-- A partial index is healthy: rows outside its predicate need no clip.
CREATE TABLE h_part (id int PRIMARY KEY, label text, poses pose[]);
INSERT INTO h_part SELECT g, CASE WHEN g % 2 = 0 THEN 'walk' ELSE 'run' END,
  ARRAY[(g % 7)::bigint::pose, (g % 5)::bigint::pose] FROM generate_series(1, 40) g;
CREATE INDEX h_walk ON h_part USING vocabtree (poses) WHERE label = 'walk';
SELECT motion_index_check('h_walk');
INSERT INTO h_part VALUES (41, 'run', ARRAY[3::bigint::pose]), (42, 'walk', ARRAY[3::bigint::pose]);
SELECT motion_index_check('h_walk');

-- Only the owner, seeing every row, may run motion_index_check: a
-- SELECT-only role gets a permission error (and takes no SHARE lock that
-- would block writers), as does the owner under FORCE ROW LEVEL SECURITY.
CREATE ROLE regress_h_reader;
CREATE ROLE regress_h_owner;
GRANT SELECT ON h_part TO regress_h_reader;
SET ROLE regress_h_reader;
SELECT count(*) FROM motion_similar(ARRAY[3::bigint::pose], 'h_walk');
SELECT motion_index_check('h_walk');
RESET ROLE;
ALTER TABLE h_part OWNER TO regress_h_owner;
SET ROLE regress_h_owner;
SELECT motion_index_check('h_walk') LIKE 'ok: 21 clips%' AS owner_may_check;
RESET ROLE;
ALTER TABLE h_part ENABLE ROW LEVEL SECURITY;
CREATE POLICY h_walk_only ON h_part USING (id < 10);
SET ROLE regress_h_owner;
SELECT motion_index_check('h_walk') LIKE 'ok: 21 clips%' AS owner_may_check;
RESET ROLE;
ALTER TABLE h_part FORCE ROW LEVEL SECURITY;
SET ROLE regress_h_owner;
SELECT motion_index_check('h_walk');
RESET ROLE;
DROP TABLE h_part;
DROP ROLE regress_h_reader;
DROP ROLE regress_h_owner;

-- An index created on an empty table builds and stores its tree at the
-- insert that takes it past autobuild_pages pages (no provisional tree
-- built in memory by every session's first search), and the search then
-- equals the oracle.
CREATE TABLE h_auto (id int PRIMARY KEY, poses pose[]);
CREATE INDEX h_auto_motion ON h_auto USING vocabtree (poses) WITH (autobuild_pages = 3);
INSERT INTO h_auto SELECT c, (SELECT array_agg((((c % 9) * 2654435761 + n * 97) % 549755813888)::bigint::pose ORDER BY n)
                              FROM generate_series(1, 60) n)
FROM generate_series(1, 200) c;
SELECT motion_index_check('h_auto_motion') NOT LIKE '%provisional%' AS stored,
       motion_index_check('h_auto_motion') LIKE 'ok: 200 clips (200 live, 0 dead%' AS all_clips;
SELECT count(*) AS off_oracle FROM motion_similar((SELECT poses FROM h_auto WHERE id = 7), 'h_auto_motion') s
  JOIN h_auto c ON c.id = s.clip_id
  WHERE abs(s.score - motion_score('h_auto_motion', (SELECT poses FROM h_auto WHERE id = 7), c.poses)) > 1e-9;
-- autobuild_pages = 0: only VACUUM builds the tree
CREATE TABLE h_manual (id int PRIMARY KEY, poses pose[]);
CREATE INDEX h_manual_motion ON h_manual USING vocabtree (poses) WITH (autobuild_pages = 0);
INSERT INTO h_manual SELECT id, poses FROM h_auto;
SELECT motion_index_check('h_manual_motion') LIKE '%provisional%' AS provisional;
VACUUM h_manual;
SELECT motion_index_check('h_manual_motion') LIKE '%provisional%' AS provisional;
DROP TABLE h_auto, h_manual;
-- A clip is a one-dimensional pose[]: two dimensions are an error
-- everywhere one enters (the index, a search, motion_score, segments), not
-- silently flattened.
CREATE TABLE h_dims (id int PRIMARY KEY, poses pose[]);
INSERT INTO h_dims SELECT g, ARRAY(SELECT ((g * 31 + f) % 64)::bigint::pose FROM generate_series(1, 12) f) FROM generate_series(1, 30) g;
CREATE INDEX h_dims_motion ON h_dims USING vocabtree (poses);
INSERT INTO h_dims VALUES (31, '{{000000000000000000000000000000000000001,000000000000000000000000000000000000010},{000000000000000000000000000000000000011,000000000000000000000000000000000000100}}');
SELECT count(*) FROM motion_similar('{{000000000000000000000000000000000000001},{000000000000000000000000000000000000011}}'::pose[], 'h_dims_motion');
SELECT motion_score('h_dims_motion', '{{000000000000000000000000000000000000001},{000000000000000000000000000000000000011}}'::pose[], (SELECT poses FROM h_dims WHERE id = 1));
SELECT count(*) FROM motion_locate('{{000000000000000000000000000000000000001},{000000000000000000000000000000000000011}}'::pose[], 'h_dims_motion');
SELECT * FROM motion_segments('{{000000000000000000000000000000000000001},{000000000000000000000000000000000000011}}'::pose[]);
-- a one-dimensional array with other bounds is a clip like any other
SELECT count(*) FROM motion_segments('[5:6]={000000000000000000000000000000000000001,000000000000000000000000000000000000011}'::pose[]);
SELECT count(*) FROM h_dims;
DROP TABLE h_dims;
-- VACUUM builds the tree of an index created empty only when the
-- clustering fits into maintenance_work_mem; otherwise it says so in a
-- WARNING (not an ERROR, which an autovacuum would hit forever) and the
-- index goes on without a stored tree until it fits.
CREATE TABLE h_vac (id bigint PRIMARY KEY, poses pose[]);
CREATE INDEX h_vac_motion ON h_vac USING vocabtree (poses) WITH (autobuild_pages = 0, sample_stride = 1);
INSERT INTO h_vac SELECT 1, array_agg(((g * 2654435761) % 549755813888)::bigint::pose ORDER BY g) FROM generate_series(1, 600) g;
SET maintenance_work_mem = '1MB';
VACUUM h_vac;
RESET maintenance_work_mem;
SELECT motion_index_check('h_vac_motion') LIKE '%provisional%' AS provisional;
VACUUM h_vac;
SELECT motion_index_check('h_vac_motion') LIKE '%provisional%' AS provisional;
DROP TABLE h_vac;
