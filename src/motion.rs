//! Motion ingestion in SQL: clips (BVH, ASF+AMC) to `pose[]` and adaptive
//! segmentation. A clip's facts (`motion_clip_info`) and stored mappings
//! are in `mapping.rs`, the `motion_extract_poses` trigger in `trigger.rs`.
//!
//! Everything here is a thin wrapper over `pgmotion_core::formats` and
//! `pgmotion_core::features`. The parsers work on bytes, so the `bytea`
//! forms take files that are not valid UTF-8 (for example from
//! `pg_read_binary_file`). Malformed input is an `ERROR` naming the position
//! in the file and what was expected; the session goes on.

use pgrx::callconv::{Arg, ArgAbi};
use pgrx::pgrx_sql_entity_graph::metadata::{
    ArgumentError, ReturnsError, ReturnsRef, SqlMappingRef, SqlTranslatable, TypeOrigin,
};
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use pgmotion_core::formats::{self, Clip, ErrorKind, LoadOptions, MotionError};
use pgmotion_core::skeleton::SkeletonMapping;

use crate::pose::{raise, Pose};

/// The SQL error code for a load failure of this kind.
fn error_code(kind: ErrorKind) -> PgSqlErrorCode {
    match kind {
        ErrorKind::TooLarge => PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
        ErrorKind::Unsupported => PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
        ErrorKind::BadNumber => PgSqlErrorCode::ERRCODE_INVALID_TEXT_REPRESENTATION,
        ErrorKind::Mapping | ErrorKind::UnknownJoint => PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
        ErrorKind::OutOfMemory => PgSqlErrorCode::ERRCODE_OUT_OF_MEMORY,
        _ => PgSqlErrorCode::ERRCODE_DATA_EXCEPTION,
    }
}

/// Raises `err` as an SQL error, prefixed with what was being read.
pub(crate) fn motion_error(what: &str, err: MotionError) -> ! {
    raise(error_code(err.kind), format!("{what}: {err}"))
}

/// A `jsonb` argument as its text (`jsonb_out`), parsed by the caller:
/// pgrx's own `JsonB` panics with an internal error on what `serde_json`
/// refuses (nesting deeper than 128, numbers such as 1e400) and on text
/// that is not UTF-8.
pub(crate) struct JsonText(pub(crate) String);

unsafe impl SqlTranslatable for JsonText {
    const TYPE_IDENT: &'static str = pgrx::pgrx_resolved_type!(JsonText);
    const TYPE_ORIGIN: TypeOrigin = TypeOrigin::External;
    const ARGUMENT_SQL: Result<SqlMappingRef, ArgumentError> = Ok(SqlMappingRef::literal("jsonb"));
    const RETURN_SQL: Result<ReturnsRef, ReturnsError> = Ok(ReturnsRef::One(SqlMappingRef::literal("jsonb")));
}

impl FromDatum for JsonText {
    unsafe fn from_polymorphic_datum(datum: pg_sys::Datum, is_null: bool, _typoid: pg_sys::Oid) -> Option<JsonText> {
        if is_null {
            return None;
        }
        let d = pg_sys::pg_detoast_datum_packed(datum.cast_mut_ptr());
        let out = pgrx::direct_function_call::<&std::ffi::CStr>(pg_sys::jsonb_out, &[Some(pg_sys::Datum::from(d))])?;
        Some(JsonText(out.to_string_lossy().into_owned()))
    }
}

unsafe impl<'fcx> ArgAbi<'fcx> for JsonText {
    unsafe fn unbox_arg_unchecked(arg: Arg<'_, 'fcx>) -> Self {
        let index = arg.index();
        unsafe {
            arg.unbox_arg_using_from_datum()
                .unwrap_or_else(|| panic!("argument {index} must not be null"))
        }
    }
}

/// Load options from the optional SQL arguments.
pub(crate) fn options(frame_rate: Option<f64>, mapping: Option<JsonText>) -> LoadOptions {
    let mut opts = LoadOptions::default();
    if let Some(r) = frame_rate {
        if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("frame_rate must be a positive number of frames per second up to 10000, got {r}"),
            );
        }
        opts.frame_rate = Some(r);
    }
    if let Some(m) = mapping {
        match SkeletonMapping::from_json(&m.0) {
            Ok(m) => opts.mapping = Some(m),
            Err(e) => motion_error("mapping", e),
        }
    }
    opts
}

/// Parses a BVH file (raw bytes).
pub(crate) fn read_bvh(bytes: &[u8], opts: &LoadOptions) -> Clip {
    match formats::load_bvh(bytes, opts) {
        Ok(c) => c,
        Err(e) => motion_error("BVH", e),
    }
}

/// Parses an ASF skeleton and an AMC motion (raw bytes).
pub(crate) fn read_asf_amc(asf: &[u8], amc: &[u8], opts: &LoadOptions) -> Clip {
    match formats::load_asf_amc(asf, amc, opts) {
        Ok(c) => c,
        Err(e) => motion_error("ASF/AMC", e),
    }
}

/// One pose per frame of a clip (`what` names the source in errors).
pub(crate) fn clip_poses(clip: &Clip, what: &str) -> Vec<Pose> {
    match pgmotion_core::features::try_extract_poses(&clip.motion) {
        // (In place: a Vec of the same layout.)
        Ok(p) => p.into_iter().map(Pose::plain).collect(),
        Err(e) => motion_error(what, e),
    }
}

/// One pose per frame of a clip, each carrying its frame's motion cue
/// (travel direction and turning, `pgmotion_core::motion_cues` with its
/// default thresholds): what a vocabtree index `WITH (scoring = enhanced)`
/// reads beside the features.
pub(crate) fn clip_cued_poses(clip: &Clip, what: &str) -> Vec<Pose> {
    let poses = clip_poses(clip, what);
    let cues = pgmotion_core::motion_cues::frame_cues(&clip.motion, &pgmotion_core::motion_cues::CueParams::default());
    debug_assert_eq!(cues.len(), poses.len());
    poses
        .into_iter()
        .zip(cues)
        .map(|(p, c)| Pose(p.0, crate::pose::Cue::of(c)))
        .collect()
}

/// Makes the core's parsers, forward kinematics and feature extraction
/// check for cancel requests and statement_timeout every few thousand
/// frames (set once, when the library is loaded).
pub(crate) fn set_interrupt_hook() {
    pgmotion_core::formats::set_interrupt_hook(|| {
        pg_sys::check_for_interrupts!();
    });
}

// ---------------------------------------------------------------------------
// Poses from files

/// One pose per frame of a BVH file given as raw bytes. The text form is
/// an SQL wrapper (below) that converts from the database encoding.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_bvh")]
fn motion_poses_from_bvh_bytea(
    bvh: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<JsonText>, "NULL"),
) -> Option<Vec<Pose>> {
    let bvh = bvh?;
    Some(clip_poses(&read_bvh(bvh, &options(frame_rate, mapping)), "BVH"))
}

/// The C entry points of 0.1.0's text forms, which are SQL functions over
/// the bytea forms since 0.2.0: kept, with no SQL of their own, so that a
/// database still on 0.1.0's script works with this library until
/// `ALTER EXTENSION pgmotion UPDATE` (a text datum has the layout of a
/// bytea one: its bytes, in the database encoding, go to the parser).
#[pg_extern(sql = false, immutable, parallel_safe)]
fn motion_poses_from_bvh_text(
    bvh: Option<&[u8]>,
    frame_rate: Option<f64>,
    mapping: Option<JsonText>,
) -> Option<Vec<Pose>> {
    motion_poses_from_bvh_bytea(bvh, frame_rate, mapping)
}

/// 0.1.0's C entry point of the ASF/AMC text form (see above).
#[pg_extern(sql = false, immutable, parallel_safe)]
fn motion_poses_from_amc_text(
    asf: Option<&[u8]>,
    amc: Option<&[u8]>,
    frame_rate: Option<f64>,
    mapping: Option<JsonText>,
) -> Option<Vec<Pose>> {
    motion_poses_from_amc_bytea(asf, amc, frame_rate, mapping)
}

/// One pose per frame of an AMC motion on its ASF skeleton, as raw bytes.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_amc")]
fn motion_poses_from_amc_bytea(
    asf: Option<&[u8]>,
    amc: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<JsonText>, "NULL"),
) -> Option<Vec<Pose>> {
    let (asf, amc) = (asf?, amc?);
    Some(clip_poses(
        &read_asf_amc(asf, amc, &options(frame_rate, mapping)),
        "ASF/AMC",
    ))
}

/// [`motion_poses_from_bvh_bytea`] with each frame's motion cue in its pose.
#[pg_extern(immutable, parallel_safe, name = "motion_cued_poses_from_bvh")]
fn motion_cued_poses_from_bvh_bytea(
    bvh: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<JsonText>, "NULL"),
) -> Option<Vec<Pose>> {
    let bvh = bvh?;
    Some(clip_cued_poses(&read_bvh(bvh, &options(frame_rate, mapping)), "BVH"))
}

/// [`motion_poses_from_amc_bytea`] with each frame's motion cue in its pose.
#[pg_extern(immutable, parallel_safe, name = "motion_cued_poses_from_amc")]
fn motion_cued_poses_from_amc_bytea(
    asf: Option<&[u8]>,
    amc: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<JsonText>, "NULL"),
) -> Option<Vec<Pose>> {
    let (asf, amc) = (asf?, amc?);
    Some(clip_cued_poses(
        &read_asf_amc(asf, amc, &options(frame_rate, mapping)),
        "ASF/AMC",
    ))
}

// The text forms take the file in the database encoding (UTF-8, LATIN1,
// SQL_ASCII, ...): convert_to hands the parsers its bytes in UTF-8 (from
// SQL_ASCII: the bytes as they are). Names are qualified and search_path
// is pinned, so that no object of the caller's search_path is used.
pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_poses_from_bvh(bvh text, frame_rate double precision DEFAULT NULL, mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_poses_from_bvh(pg_catalog.convert_to(bvh, 'UTF8'), frame_rate, mapping) $$;
CREATE FUNCTION motion_poses_from_amc(asf text, amc text, frame_rate double precision DEFAULT NULL,
    mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_poses_from_amc(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8'),
                                                  frame_rate, mapping) $$;
CREATE FUNCTION motion_cued_poses_from_bvh(bvh text, frame_rate double precision DEFAULT NULL, mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_cued_poses_from_bvh(pg_catalog.convert_to(bvh, 'UTF8'), frame_rate, mapping) $$;
CREATE FUNCTION motion_cued_poses_from_amc(asf text, amc text, frame_rate double precision DEFAULT NULL,
    mapping jsonb DEFAULT NULL)
    RETURNS pose[] LANGUAGE sql IMMUTABLE PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT @extschema@.motion_cued_poses_from_amc(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8'),
                                                       frame_rate, mapping) $$;
"#,
    name = "motion_poses_text",
    requires = [
        motion_poses_from_bvh_bytea,
        motion_poses_from_amc_bytea,
        motion_cued_poses_from_bvh_bytea,
        motion_cued_poses_from_amc_bytea
    ]
);

// ---------------------------------------------------------------------------
// Segmentation

/// Adaptive segmentation: runs of identical consecutive poses, each with
/// its length in frames, in order.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_segments(poses: Array<Pose>) -> TableIterator<'static, (name!(pose, Pose), name!(frames, i32))> {
    let poses = crate::pose::array_poses(poses, "motion_segments");
    let segs = pgmotion_core::segment::segment(&poses);
    TableIterator::new(segs.into_iter().map(|s| (Pose::plain(s.pose), s.frames as i32)))
}
