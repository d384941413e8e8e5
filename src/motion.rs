//! Motion ingestion in SQL: clips (BVH, ASF+AMC) to `pose[]` and adaptive
//! segmentation. A clip's facts (`motion_clip_info`) and stored mappings
//! are in `mapping.rs`, the `motion_extract_poses` trigger in `trigger.rs`.
//!
//! Everything here is a thin wrapper over `pgmotion_core::formats` and
//! `pgmotion_core::features`. The parsers work on bytes, so the `bytea`
//! forms take files that are not valid UTF-8 (for example from
//! `pg_read_binary_file`). Malformed input is an `ERROR` naming the position
//! in the file and what was expected; the session goes on.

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
        _ => PgSqlErrorCode::ERRCODE_DATA_EXCEPTION,
    }
}

/// Raises `err` as an SQL error, prefixed with what was being read.
pub(crate) fn motion_error(what: &str, err: MotionError) -> ! {
    raise(error_code(err.kind), format!("{what}: {err}"))
}

/// Load options from the optional SQL arguments.
pub(crate) fn options(frame_rate: Option<f64>, mapping: Option<pgrx::JsonB>) -> LoadOptions {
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
        match SkeletonMapping::from_json(&m.0.to_string()) {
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

/// One pose per frame of a clip.
pub(crate) fn clip_poses(clip: &Clip) -> Vec<Pose> {
    pgmotion_core::features::extract_poses(&clip.motion)
        .into_iter()
        .map(Pose)
        .collect()
}

// ---------------------------------------------------------------------------
// Poses from files

/// One pose per frame of a BVH file given as text.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_bvh")]
fn motion_poses_from_bvh_text(
    bvh: Option<&str>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<pgrx::JsonB>, "NULL"),
) -> Option<Vec<Pose>> {
    let bvh = bvh?;
    Some(clip_poses(&read_bvh(bvh.as_bytes(), &options(frame_rate, mapping))))
}

/// One pose per frame of a BVH file given as raw bytes.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_bvh")]
fn motion_poses_from_bvh_bytea(
    bvh: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<pgrx::JsonB>, "NULL"),
) -> Option<Vec<Pose>> {
    let bvh = bvh?;
    Some(clip_poses(&read_bvh(bvh, &options(frame_rate, mapping))))
}

/// One pose per frame of an AMC motion on its ASF skeleton, as text.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_amc")]
fn motion_poses_from_amc_text(
    asf: Option<&str>,
    amc: Option<&str>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<pgrx::JsonB>, "NULL"),
) -> Option<Vec<Pose>> {
    let (asf, amc) = (asf?, amc?);
    Some(clip_poses(&read_asf_amc(
        asf.as_bytes(),
        amc.as_bytes(),
        &options(frame_rate, mapping),
    )))
}

/// One pose per frame of an AMC motion on its ASF skeleton, as raw bytes.
#[pg_extern(immutable, parallel_safe, name = "motion_poses_from_amc")]
fn motion_poses_from_amc_bytea(
    asf: Option<&[u8]>,
    amc: Option<&[u8]>,
    frame_rate: default!(Option<f64>, "NULL"),
    mapping: default!(Option<pgrx::JsonB>, "NULL"),
) -> Option<Vec<Pose>> {
    let (asf, amc) = (asf?, amc?);
    Some(clip_poses(&read_asf_amc(asf, amc, &options(frame_rate, mapping))))
}

// ---------------------------------------------------------------------------
// Segmentation

/// Adaptive segmentation: runs of identical consecutive poses, each with
/// its length in frames, in order.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_segments(poses: Array<Pose>) -> TableIterator<'static, (name!(pose, Pose), name!(frames, i32))> {
    let poses = crate::pose::array_poses(&poses, "motion_segments");
    let segs = pgmotion_core::segment::segment(&poses);
    TableIterator::new(segs.into_iter().map(|s| (Pose(s.pose), s.frames as i32)))
}
