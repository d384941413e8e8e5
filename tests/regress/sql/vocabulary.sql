-- Named vocabularies: motion_tree_build / _export / _import, the table
-- motion_vocabulary, and indexes created WITH (tree = name).
-- Reads the synthetic corpus that scripts/regress.sh writes.
SET client_min_messages = warning;
CREATE EXTENSION IF NOT EXISTS pgmotion;
RESET client_min_messages;
\set corpus '/tmp/pgmotion/regress-corpus/'

CREATE TABLE vc (id bigserial PRIMARY KEY, name text, bvh bytea, poses pose[]);
CREATE TRIGGER vc_poses BEFORE INSERT ON vc FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
INSERT INTO vc (name, bvh)
SELECT regexp_replace(f, '\.bvh$', ''), pg_read_binary_file(:'corpus' || f)
FROM pg_ls_dir(:'corpus') f WHERE f LIKE '%.bvh' ORDER BY f;

-- Build once from a query; the table says what it is.
SELECT motion_tree_build('studio', 'SELECT poses FROM vc') > 10 AS many_nodes;
SELECT name, features, nodes > 10 AS many_nodes, build_frames > 100 AS frames,
       motion_vocabulary_check(vocabulary) AS valid FROM motion_vocabulary ORDER BY name;
SELECT motion_tree_build('studio_upper', 'SELECT poses FROM vc WHERE id % 2 = 0', features => 'upper_body', max_children => 8) > 5 AS upper;
SELECT name, features FROM motion_vocabulary ORDER BY name;
-- the same clips and options build the same tree (deterministic)
SELECT motion_tree_build('studio_again', 'SELECT poses FROM vc') = (SELECT nodes FROM motion_vocabulary WHERE name = 'studio') AS same_nodes;
SELECT motion_tree_export('studio_again') = motion_tree_export('studio') AS same_bytes;

-- Bad builds are clear errors.
SELECT motion_tree_build('studio', 'SELECT poses FROM vc');
SELECT motion_tree_build('', 'SELECT poses FROM vc');
SELECT motion_tree_build('empty', 'SELECT poses FROM vc WHERE false');
SELECT motion_tree_build('text', 'SELECT name FROM vc');
SELECT motion_tree_build('broken', 'SELECT nonsense FROM vc');
SELECT motion_tree_build('opts', 'SELECT poses FROM vc', min_children => 9, max_children => 4);
SELECT motion_tree_build('opts', 'SELECT poses FROM vc', features => 'no_such_set');
SELECT motion_tree_export('nosuch');

-- Indexes on the vocabulary: each takes its tree, whatever its own clips.
CREATE TABLE vc_a AS SELECT id, name, poses FROM vc WHERE id % 3 = 0;
CREATE TABLE vc_b AS SELECT id, name, poses FROM vc WHERE id % 3 <> 0;
ALTER TABLE vc_a ADD PRIMARY KEY (id);
ALTER TABLE vc_b ADD PRIMARY KEY (id);
CREATE INDEX vc_a_motion ON vc_a USING vocabtree (poses) WITH (tree = 'studio');
CREATE INDEX vc_b_motion ON vc_b USING vocabtree (poses) WITH (tree = 'studio');
CREATE INDEX vc_a_own ON vc_a USING vocabtree (poses);
SELECT motion_index_vocabulary('vc_a_motion') = motion_tree_export('studio') AS a_has_it,
       motion_index_vocabulary('vc_b_motion') = motion_tree_export('studio') AS b_has_it,
       motion_index_vocabulary('vc_a_own') = motion_tree_export('studio') AS own_same;
-- searches work, and a clip finds itself
SELECT count(*) FILTER (WHERE (SELECT clip_id FROM motion_similar(v.id, 'vc_b_motion', k => 1)) = v.id) = count(*) AS find_themselves FROM vc_b v;
-- an index created empty has the tree at once, inserts and VACUUM keep it
CREATE TABLE vc_c (id bigint PRIMARY KEY, poses pose[]);
CREATE INDEX vc_c_motion ON vc_c USING vocabtree (poses) WITH (tree = 'studio', autobuild_pages = 1);
SELECT motion_index_vocabulary('vc_c_motion') = motion_tree_export('studio') AS empty_has_it;
INSERT INTO vc_c SELECT id, poses FROM vc;
SELECT (SELECT clip_id FROM motion_similar(5, 'vc_c_motion', k => 1)) AS finds_5;
VACUUM vc_c;
SELECT motion_index_vocabulary('vc_c_motion') = motion_tree_export('studio') AS still_has_it;
REINDEX INDEX vc_c_motion;
SELECT motion_index_vocabulary('vc_c_motion') = motion_tree_export('studio') AS after_reindex;
-- features must match, and the name must exist
CREATE INDEX vc_a_upper ON vc_a USING vocabtree (poses) WITH (tree = 'studio_upper', features = 'upper_body');
SELECT motion_index_vocabulary('vc_a_upper') = motion_tree_export('studio_upper') AS upper_has_it;
CREATE INDEX vc_a_bad ON vc_a USING vocabtree (poses) WITH (tree = 'studio_upper');
CREATE INDEX vc_a_bad ON vc_a USING vocabtree (poses) WITH (tree = 'nosuch');
CREATE INDEX vc_a_bad ON vc_a USING vocabtree (poses) WITH (tree = ' ');

-- Export and import: the same bytes; changed or cut bytes are refused.
SELECT motion_tree_import('copy', motion_tree_export('studio')) = (SELECT nodes FROM motion_vocabulary WHERE name = 'studio') AS imported;
SELECT motion_tree_export('copy') = motion_tree_export('studio') AS same_bytes;
SELECT substr(motion_tree_export('studio'), 1, 8) AS magic_and_version;
SELECT motion_tree_import('bad', overlay(motion_tree_export('studio') placing '\xff'::bytea from 60));
SELECT motion_tree_import('bad', substr(motion_tree_export('studio'), 1, 100));
SELECT motion_tree_import('bad', '\x00'::bytea);
SELECT motion_tree_import('bad', overlay(motion_tree_export('studio') placing '\x02'::bytea from 5));
SELECT motion_tree_import('copy', motion_tree_export('studio'));
INSERT INTO motion_vocabulary (name, vocabulary, features, nodes, build_frames) VALUES ('raw', '\x0102'::bytea, 'whole_body', 1, 1);
SELECT name FROM motion_vocabulary ORDER BY name;
DROP TABLE vc, vc_a, vc_b, vc_c;
DELETE FROM motion_vocabulary;
