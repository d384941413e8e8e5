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

-- motion_similar (src/am/search.rs) takes k: the best k visible clips
-- (NULL: all). A new trailing argument changes the signature, so the two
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
	"k" INT DEFAULT NULL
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
	"k" INT DEFAULT NULL
) RETURNS TABLE (
	"clip_id" bigint,
	"score" double precision
)
STABLE PARALLEL RESTRICTED SUPPORT "motion_similar_support"
LANGUAGE c
AS 'MODULE_PATHNAME', 'motion_similar_poses_k_wrapper';
