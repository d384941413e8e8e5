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
CREATE OR REPLACE FUNCTION motion_clip_info(bvh text) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[])
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(bvh, 'UTF8')) $$;
CREATE OR REPLACE FUNCTION motion_clip_info(asf text, amc text) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[])
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8')) $$;
