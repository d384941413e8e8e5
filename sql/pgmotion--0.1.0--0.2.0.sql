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
COMMENT ON CAST (bigint AS pose) IS 'from the packed value: F_i is the bit of value 2^(i-1); 0 .. 2^39-1';

-- motion_bvh_excerpt (src/excerpt.rs): frames start..end of a BVH as a BVH.
CREATE FUNCTION "motion_bvh_excerpt"("bvh" bytea, "start_frame" INT, "end_frame" INT) RETURNS TEXT
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_bvh_excerpt_bytea_wrapper';
CREATE FUNCTION "motion_bvh_excerpt"("bvh" TEXT, "start_frame" INT, "end_frame" INT) RETURNS TEXT
IMMUTABLE STRICT PARALLEL SAFE
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_bvh_excerpt_text_wrapper';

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
