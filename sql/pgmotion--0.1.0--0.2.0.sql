-- pgmotion 0.1.0 -> 0.2.0 (ALTER EXTENSION pgmotion UPDATE).
--
-- Every release adds one such script from the previous release; it must
-- leave the extension exactly as a fresh install of the new version
-- (tests/upgrade/run.sh compares every member object, its definition and
-- comment). cargo pgrx install copies sql/pgmotion--*--*.sql into the
-- extension directory.
\echo Use "ALTER EXTENSION pgmotion UPDATE TO '0.2.0'" to load this file. \quit

-- The bit order of each cast, in the catalog (sql/pose_operators.sql).
COMMENT ON CAST (pose AS bit) IS 'bit(39), F1 leftmost (as the text form)';
COMMENT ON CAST (bit AS pose) IS 'from bit(39), F1 leftmost; another length is an error';
COMMENT ON CAST (pose AS bigint) IS 'the packed value: F_i is the bit of value 2^(i-1), F1 least significant (unlike pose::bit(39)::bigint)';
COMMENT ON CAST (bigint AS pose) IS 'from the packed value: F_i is the bit of value 2^(i-1) (0 .. 2^39-1), and a motion cue code + 1 in bits 39-45';

-- motion_bvh_excerpt (src/excerpt.rs): frames start..end of a BVH as a BVH.
CREATE FUNCTION "motion_bvh_excerpt_utf8"("bvh" bytea, "start_frame" INT, "end_frame" INT) RETURNS bytea
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_bvh_excerpt_utf8_wrapper';
CREATE FUNCTION motion_bvh_excerpt(bvh bytea, start_frame integer, end_frame integer) RETURNS text
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT pg_catalog.convert_from(@extschema@.motion_bvh_excerpt_utf8(bvh, start_frame, end_frame), 'UTF8') $$;
CREATE FUNCTION motion_bvh_excerpt(bvh text, start_frame integer, end_frame integer) RETURNS text
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT pg_catalog.convert_from(@extschema@.motion_bvh_excerpt_utf8(pg_catalog.convert_to(bvh, 'UTF8'),
                                                                            start_frame, end_frame), 'UTF8') $$;

-- Skeleton mappings (src/mapping.rs): motion_clip_info takes a mapping and
-- reports on rigs it cannot map (two more columns: missing, suggested);
-- named mappings in the table motion_mapping.
DROP FUNCTION motion_clip_info(text, text);
DROP FUNCTION motion_clip_info(text);
DROP FUNCTION motion_clip_info(bytea, bytea);
DROP FUNCTION motion_clip_info(bytea);

CREATE FUNCTION "motion_clip_info"(
	"asf" bytea,
	"amc" bytea,
	"mapping" jsonb DEFAULT NULL
) RETURNS TABLE (
	"format" TEXT,
	"frames" INT,
	"frame_rate" double precision,
	"joints_found" TEXT[],
	"mapping" TEXT,
	"mapped" jsonb,
	"up_axis" TEXT,
	"units" TEXT,
	"notes" TEXT[],
	"missing" TEXT[],
	"suggested" jsonb
)
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_clip_info_amc_bytea_wrapper';

CREATE FUNCTION "motion_clip_info"(
	"bvh" bytea,
	"mapping" jsonb DEFAULT NULL
) RETURNS TABLE (
	"format" TEXT,
	"frames" INT,
	"frame_rate" double precision,
	"joints_found" TEXT[],
	"mapping" TEXT,
	"mapped" jsonb,
	"up_axis" TEXT,
	"units" TEXT,
	"notes" TEXT[],
	"missing" TEXT[],
	"suggested" jsonb
)
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_clip_info_bvh_bytea_wrapper';

CREATE FUNCTION motion_clip_info(bvh text, mapping jsonb DEFAULT NULL) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[], missing text[], suggested jsonb)
    LANGUAGE sql IMMUTABLE PARALLEL SAFE
    SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(bvh, 'UTF8'), mapping) $$;
CREATE FUNCTION motion_clip_info(asf text, amc text, mapping jsonb DEFAULT NULL) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[], missing text[], suggested jsonb)
    LANGUAGE sql IMMUTABLE PARALLEL SAFE
    SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(asf, 'UTF8'),
                                                     pg_catalog.convert_to(amc, 'UTF8'), mapping) $$;

CREATE FUNCTION "motion_mapping_check"(
	"mapping" jsonb
) RETURNS bool
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_mapping_check_wrapper';

CREATE TABLE motion_mapping (
    name text PRIMARY KEY,
    mapping jsonb NOT NULL CHECK (@extschema@.motion_mapping_check(mapping)),
    description text
);
COMMENT ON TABLE motion_mapping IS
  'Named skeleton mappings (canonical joint -> rig joint name), for motion_mapping(name) and the trigger options mapping=NAME and mapping_column';
SELECT pg_catalog.pg_extension_config_dump('motion_mapping', '');
GRANT SELECT ON motion_mapping TO PUBLIC;
CREATE FUNCTION motion_mapping(name text) RETURNS jsonb
    LANGUAGE plpgsql STABLE STRICT PARALLEL SAFE
    SET search_path = pg_catalog, pg_temp
    AS $$
DECLARE m jsonb;
BEGIN
    SELECT t.mapping INTO m FROM @extschema@.motion_mapping t WHERE t.name = motion_mapping.name;
    IF m IS NULL THEN
        RAISE EXCEPTION 'no stored mapping named "%"', motion_mapping.name
            USING ERRCODE = 'undefined_object',
                  HINT = 'INSERT INTO motion_mapping (name, mapping) VALUES (...) describes a rig once';
    END IF;
    RETURN m;
END $$;
COMMENT ON FUNCTION motion_mapping(text) IS
  'The stored mapping of that name (table motion_mapping); an ERROR if there is none';

-- The trigger's options (src/trigger.rs).
COMMENT ON FUNCTION motion_extract_poses() IS
  'BEFORE INSERT OR UPDATE row trigger: motion_extract_poses(bvh_column, poses_column [, option ...]) or motion_extract_poses(asf_column, amc_column, poses_column [, option ...]) fills the pose[] column from the clip; options mapping=NAME|{json}, mapping_column=COLUMN, frames=COLUMN, frame_rate=COLUMN, duration=COLUMN';
-- motion_locate (src/am/locate.rs): the best intervals of the index's clips.
CREATE FUNCTION "motion_locate"(
	"query" pose[],
	"index" regclass DEFAULT NULL,
	"k" INT DEFAULT 10,
	"min_length" double precision DEFAULT 0.75,
	"max_length" double precision DEFAULT 1.33,
	"features" TEXT DEFAULT NULL,
	"statistics" TEXT DEFAULT 'units',
	"counts" bytea DEFAULT NULL
) RETURNS TABLE (
	"clip_id" bigint,
	"start_frame" INT,
	"end_frame" INT,
	"score" double precision
)
STABLE PARALLEL RESTRICTED
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_locate_wrapper';

-- Feature sets (src/feature_sets.rs): the named subsets of F1-F39, checking a set, projecting a pose.
CREATE FUNCTION "motion_feature_sets"() RETURNS TABLE ("name" TEXT, "features" TEXT, "feature_numbers" INT[], "description" TEXT)
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_feature_sets_wrapper';
CREATE FUNCTION "motion_feature_set"("features" TEXT) RETURNS TABLE ("name" TEXT, "features" TEXT, "feature_numbers" INT[])
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_feature_set_wrapper';
CREATE FUNCTION "pose_project"("pose" pose, "features" TEXT) RETURNS pose
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'pose_project_wrapper';

-- motion_similar (src/am/search.rs) takes k: the best k visible clips
-- (NULL: all), and features: of a table's indexes, the one over that
-- feature set (issue 14), and statistics: scores with those N, N_i (issue 16).
-- A new trailing argument changes the signature, so the two
-- forms are replaced (new C symbols; the old ones stay for a database not
-- yet updated); their planner support function gives the row estimate (k,
-- or the index's clips).
DROP FUNCTION "motion_similar"(bigint, regclass);
DROP FUNCTION "motion_similar"(pose[], regclass);
CREATE FUNCTION "motion_similar_support"("request" internal) RETURNS internal
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_similar_support_wrapper';
CREATE FUNCTION "motion_similar"(
	"clip_key" bigint,
	"index" regclass DEFAULT NULL,
	"k" INT DEFAULT NULL,
	"features" TEXT DEFAULT NULL,
	"statistics" bytea DEFAULT NULL
) RETURNS TABLE (
	"clip_id" bigint,
	"score" double precision
)
STABLE PARALLEL RESTRICTED SUPPORT "motion_similar_support"
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_similar_key_k_wrapper';
CREATE FUNCTION "motion_similar"(
	"query" pose[],
	"index" regclass DEFAULT NULL,
	"k" INT DEFAULT NULL,
	"features" TEXT DEFAULT NULL,
	"statistics" bytea DEFAULT NULL
) RETURNS TABLE (
	"clip_id" bigint,
	"score" double precision
)
STABLE PARALLEL RESTRICTED SUPPORT "motion_similar_support"
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_similar_poses_k_wrapper';

-- The text forms of the loaders take the file in the database encoding
-- (src/motion.rs): SQL functions over the bytea forms, their names
-- qualified and search_path pinned (issue 12, items 7 and 12).
CREATE OR REPLACE FUNCTION motion_poses_from_bvh(bvh text, frame_rate double precision DEFAULT NULL, mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_poses_from_bvh(pg_catalog.convert_to(bvh, 'UTF8'), frame_rate, mapping) $$;
CREATE OR REPLACE FUNCTION motion_poses_from_amc(asf text, amc text, frame_rate double precision DEFAULT NULL,
    mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_poses_from_amc(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8'),
                                                  frame_rate, mapping) $$;

-- The ordering operator pose[] <=> pose[] (src/am/search.rs, src/am/scan.rs):
-- ORDER BY poses <=> q LIMIT k is an index scan of a vocabtree index.
CREATE FUNCTION "motion_score_support"("request" internal) RETURNS internal
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_score_support_wrapper';
CREATE FUNCTION "motion_score"(
	"a" pose[],
	"b" pose[]
) RETURNS double precision
STABLE PARALLEL RESTRICTED SUPPORT "motion_score_support" COST 1000
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_score_pair_wrapper';
CREATE FUNCTION motion_query(query pose[], index regclass) RETURNS pose[]
    AS 'MODULE_PATHNAME', 'motion_query_wrapper' LANGUAGE c STABLE PARALLEL SAFE;
COMMENT ON FUNCTION motion_query(pose[], regclass) IS
  'the query itself; the planner writes col <=> q as col <=> motion_query(q, index) to name the index <=> scores with';
CREATE OPERATOR <=> (LEFTARG = pose[], RIGHTARG = pose[], FUNCTION = motion_score, COMMUTATOR = <=>);
COMMENT ON OPERATOR <=> (pose[], pose[]) IS
  'motion_score(a, b): dissimilarity of two clips (0 = alike, at most 2) under the vocabtree index being scanned, else the database''s only (whole-body) one';
ALTER OPERATOR FAMILY pose_array_ops USING vocabtree ADD
    OPERATOR 1 <=> (pose[], pose[]) FOR ORDER BY pg_catalog.float_ops;
COMMENT ON ACCESS METHOD vocabtree IS
  'vocabulary tree of poses over pose[] clips, searched with motion_similar() or ORDER BY poses <=> query';

-- Poses carrying each frame's motion cue (src/motion.rs), read by a vocabtree
-- index WITH (scoring = 'enhanced'); the pose type's functions keep the cue.
CREATE FUNCTION "motion_cued_poses_from_bvh"(
	"bvh" bytea,
	"frame_rate" double precision DEFAULT NULL,
	"mapping" jsonb DEFAULT NULL
) RETURNS pose[]
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_cued_poses_from_bvh_bytea_wrapper';
CREATE FUNCTION "motion_cued_poses_from_amc"(
	"asf" bytea,
	"amc" bytea,
	"frame_rate" double precision DEFAULT NULL,
	"mapping" jsonb DEFAULT NULL
) RETURNS pose[]
IMMUTABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_cued_poses_from_amc_bytea_wrapper';
CREATE FUNCTION motion_cued_poses_from_bvh(bvh text, frame_rate double precision DEFAULT NULL, mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_cued_poses_from_bvh(pg_catalog.convert_to(bvh, 'UTF8'), frame_rate, mapping) $$;
CREATE FUNCTION motion_cued_poses_from_amc(asf text, amc text, frame_rate double precision DEFAULT NULL,
    mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_cued_poses_from_amc(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8'),
                                                       frame_rate, mapping) $$;

-- Named vocabularies (src/vocabulary.rs): built once, stored in motion_vocabulary,
-- exported and imported as bytes, shared by indexes created WITH (tree = name).
CREATE  FUNCTION "motion_vocabulary_check"(
	"vocabulary" bytea
) RETURNS bool
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_vocabulary_check_wrapper';
CREATE TABLE motion_vocabulary (
    name text PRIMARY KEY,
    vocabulary bytea NOT NULL CHECK (@extschema@.motion_vocabulary_check(vocabulary)),
    features text NOT NULL,
    nodes integer NOT NULL,
    build_frames bigint NOT NULL,
    created timestamptz NOT NULL DEFAULT pg_catalog.now()
);
COMMENT ON TABLE motion_vocabulary IS
  'Named vocabulary trees (motion_tree_build, motion_tree_import), shared by vocabtree indexes created WITH (tree = name)';
SELECT pg_catalog.pg_extension_config_dump('motion_vocabulary', '');
GRANT SELECT ON motion_vocabulary TO PUBLIC;
CREATE  FUNCTION "motion_tree_build"(
	"name" TEXT,
	"query" TEXT,
	"features" TEXT DEFAULT NULL,
	"min_children" INT DEFAULT 5,
	"max_children" INT DEFAULT 20,
	"leaf_size" INT DEFAULT 20,
	"max_points" INT DEFAULT 1000,
	"sample_stride" INT DEFAULT 10,
	"sample_min" INT DEFAULT 20
) RETURNS INT
VOLATILE PARALLEL UNSAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_tree_build_wrapper';

CREATE  FUNCTION "motion_tree_export"(
	"name" TEXT
) RETURNS bytea
STRICT STABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_tree_export_wrapper';

CREATE  FUNCTION "motion_tree_import"(
	"name" TEXT,
	"vocabulary" bytea
) RETURNS INT
STRICT VOLATILE PARALLEL UNSAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_tree_import_wrapper';
CREATE  FUNCTION "motion_index_vocabulary"(
	"index" regclass
) RETURNS bytea
STRICT STABLE PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_index_vocabulary_wrapper';

-- Global statistics (src/am/statistics.rs): an index's N and N_i as bytes, their sum
-- over indexes on one vocabulary, and searches scoring with statistics passed in.
CREATE  FUNCTION "motion_index_statistics"(
	"index" regclass,
	"features" TEXT DEFAULT NULL,
	"statistics" TEXT DEFAULT 'clips'
) RETURNS bytea
STABLE PARALLEL RESTRICTED
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_index_statistics_wrapper';
-- Shards (src/am/shards.rs): what a coordinator asks a shard for when it
-- searches by key.
CREATE  FUNCTION "motion_clip_poses"(
	"index" regclass,
	"clip_key" bigint
) RETURNS pose[]
STRICT STABLE PARALLEL RESTRICTED
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_clip_poses_wrapper';
CREATE  FUNCTION "motion_score"(
	"index" regclass,
	"query" pose[],
	"clip" pose[],
	"statistics" bytea
) RETURNS double precision
STABLE PARALLEL RESTRICTED 
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_score_with_statistics_wrapper';
CREATE  FUNCTION "motion_statistics_add"(
	"a" bytea,
	"b" bytea
) RETURNS bytea
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_statistics_add_wrapper';

CREATE AGGREGATE motion_statistics_sum(bytea) (
    SFUNC = motion_statistics_add, STYPE = bytea, COMBINEFUNC = motion_statistics_add, PARALLEL = SAFE
);
COMMENT ON AGGREGATE motion_statistics_sum(bytea) IS
  'the sum of indexes'' statistics (motion_index_statistics) over one vocabulary: N and N_i of the union of their clips';

CREATE  FUNCTION "motion_statistics_info"(
	"statistics" bytea
) RETURNS TABLE (
	"clips" bigint, 
	"nodes" INT, 
	"tree" TEXT 
)
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_statistics_info_wrapper';

