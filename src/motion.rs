//! Motion ingestion in SQL: clips (BVH, ASF+AMC) to `pose[]`, a clip's
//! facts, adaptive segmentation, and the `motion_extract_poses` trigger.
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

use crate::pose::{pose_type_oid, raise, Pose};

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
fn motion_error(what: &str, err: MotionError) -> ! {
    raise(error_code(err.kind), format!("{what}: {err}"))
}

/// A `jsonb` argument as its text (`jsonb_out`), parsed by the caller:
/// pgrx's own `JsonB` panics with an internal error on what `serde_json`
/// refuses (nesting deeper than 128, numbers such as 1e400) and on text
/// that is not UTF-8.
pub(crate) struct JsonText(String);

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
fn options(frame_rate: Option<f64>, mapping: Option<JsonText>) -> LoadOptions {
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
        Ok(p) => p.into_iter().map(Pose).collect(),
        Err(e) => motion_error(what, e),
    }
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
"#,
    name = "motion_poses_text",
    requires = [motion_poses_from_bvh_bytea, motion_poses_from_amc_bytea]
);

// ---------------------------------------------------------------------------
// A clip's facts

type ClipFacts = TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, String),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
    ),
>;

fn facts(clip: Clip) -> ClipFacts {
    let i = clip.info;
    let mapped = serde_json::Value::Object(
        i.mapped
            .iter()
            .map(|(c, r)| (c.clone(), serde_json::Value::String(r.clone())))
            .collect(),
    );
    TableIterator::once((
        i.format.to_string(),
        i32::try_from(i.frames).unwrap_or(i32::MAX),
        i.frame_rate,
        i.joints_found,
        i.mapping,
        pgrx::JsonB(mapped),
        i.up_axis.to_string(),
        i.units,
        i.notes,
    ))
}

/// What reading a BVH file (raw bytes) found: frames, frame rate, rig
/// joints, the mapping onto the canonical joints, up axis, units. The text
/// forms are SQL wrappers (below).
#[pg_extern(immutable, parallel_safe, strict, name = "motion_clip_info")]
fn motion_clip_info_bvh_bytea(
    bvh: &[u8],
) -> TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, String),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
    ),
> {
    facts(read_bvh(bvh, &LoadOptions::default()))
}

/// The same for an ASF skeleton and AMC motion, as raw bytes.
#[pg_extern(immutable, parallel_safe, strict, name = "motion_clip_info")]
fn motion_clip_info_amc_bytea(
    asf: &[u8],
    amc: &[u8],
) -> TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, String),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
    ),
> {
    facts(read_asf_amc(asf, amc, &LoadOptions::default()))
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_clip_info(bvh text) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[])
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(bvh, 'UTF8')) $$;
CREATE FUNCTION motion_clip_info(asf text, amc text) RETURNS TABLE (
    format text, frames integer, frame_rate double precision, joints_found text[], mapping text,
    mapped jsonb, up_axis text, units text, notes text[])
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT * FROM @extschema@.motion_clip_info(pg_catalog.convert_to(asf, 'UTF8'), pg_catalog.convert_to(amc, 'UTF8')) $$;
"#,
    name = "motion_clip_info_text",
    requires = [motion_clip_info_bvh_bytea, motion_clip_info_amc_bytea]
);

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

// ---------------------------------------------------------------------------
// The trigger

/// Reads a text, varchar or bytea datum's bytes (detoasted).
unsafe fn varlena_bytes<'a>(d: pg_sys::Datum) -> &'a [u8] {
    let v = pg_sys::pg_detoast_datum_packed(d.cast_mut_ptr());
    let len = pgrx::varlena::varsize_any_exhdr(v);
    let data = pgrx::varlena::vardata_any(v) as *const u8;
    std::slice::from_raw_parts(data, len)
}

/// The attribute number of column `name` of `tupdesc`, or an error.
unsafe fn column(tupdesc: pg_sys::TupleDesc, table: &str, name: &str) -> (i32, pg_sys::Oid) {
    let cname = std::ffi::CString::new(name).unwrap_or_default();
    let attnum = pg_sys::SPI_fnumber(tupdesc, cname.as_ptr());
    if attnum <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_COLUMN,
            format!("motion_extract_poses: table {table} has no column \"{name}\""),
        );
    }
    let att = (*tupdesc).attrs.as_slice((*tupdesc).natts as usize)[attnum as usize - 1];
    (attnum, att.atttypid)
}

fn check_source_type(table: &str, name: &str, typ: pg_sys::Oid) {
    if ![pg_sys::TEXTOID, pg_sys::VARCHAROID, pg_sys::BYTEAOID].contains(&typ) {
        raise(
            PgSqlErrorCode::ERRCODE_DATATYPE_MISMATCH,
            format!("motion_extract_poses: column {table}.{name} must be text, varchar or bytea"),
        );
    }
}

#[no_mangle]
#[doc(hidden)]
pub extern "C" fn pg_finfo_motion_extract_poses_wrapper() -> &'static pg_sys::Pg_finfo_record {
    const V1: pg_sys::Pg_finfo_record = pg_sys::Pg_finfo_record { api_version: 1 };
    &V1
}

/// `motion_extract_poses(source, poses)` or `motion_extract_poses(asf, amc,
/// poses)`: a BEFORE INSERT OR UPDATE row trigger that fills the `pose[]`
/// column `poses` from the BVH column `source` (text or bytea), or from
/// the ASF and AMC columns. A NULL source leaves the pose column as given;
/// an UPDATE that changes neither the source nor the poses keeps them.
#[no_mangle]
#[pg_guard]
pub unsafe extern "C-unwind" fn motion_extract_poses_wrapper(fcinfo: pg_sys::FunctionCallInfo) -> pg_sys::Datum {
    let ctx = (*fcinfo).context;
    if ctx.is_null() || (*ctx).type_ != pg_sys::NodeTag::T_TriggerData {
        raise(
            PgSqlErrorCode::ERRCODE_E_R_I_E_TRIGGER_PROTOCOL_VIOLATED,
            "motion_extract_poses: not called by a trigger manager",
        );
    }
    let td = ctx as *mut pg_sys::TriggerData;
    let event = (*td).tg_event;
    let op = event & pg_sys::TRIGGER_EVENT_OPMASK;
    let row = event & pg_sys::TRIGGER_EVENT_ROW != 0;
    let before = event & pg_sys::TRIGGER_EVENT_TIMINGMASK == pg_sys::TRIGGER_EVENT_BEFORE;
    if !row || !before || !(op == pg_sys::TRIGGER_EVENT_INSERT || op == pg_sys::TRIGGER_EVENT_UPDATE) {
        raise(
            PgSqlErrorCode::ERRCODE_E_R_I_E_TRIGGER_PROTOCOL_VIOLATED,
            "motion_extract_poses: must be a BEFORE INSERT OR UPDATE ... FOR EACH ROW trigger",
        );
    }
    let rel = (*td).tg_relation;
    let table = pgrx::PgRelation::from_pg(rel).name().to_string();
    let trig = (*td).tg_trigger;
    let nargs = (*trig).tgnargs as usize;
    let args: Vec<String> = (0..nargs)
        .map(|i| {
            std::ffi::CStr::from_ptr(*(*trig).tgargs.add(i))
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    if nargs != 2 && nargs != 3 {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "motion_extract_poses: expected arguments (bvh_column, poses_column) or \
                 (asf_column, amc_column, poses_column), got {nargs}"
            ),
        );
    }
    let tupdesc = (*rel).rd_att;
    let sources: Vec<i32> = args[..nargs - 1]
        .iter()
        .map(|name| {
            let (n, t) = column(tupdesc, &table, name);
            check_source_type(&table, name, t);
            n
        })
        .collect();
    let target_name = &args[nargs - 1];
    let (target, ttype) = column(tupdesc, &table, target_name);
    let pose_array = pg_sys::get_array_type(pose_type_oid());
    if ttype != pose_array {
        raise(
            PgSqlErrorCode::ERRCODE_DATATYPE_MISMATCH,
            format!("motion_extract_poses: column {table}.{target_name} must be pose[]"),
        );
    }

    let tuple = if op == pg_sys::TRIGGER_EVENT_UPDATE {
        (*td).tg_newtuple
    } else {
        (*td).tg_trigtuple
    };
    let mut isnull = false;
    let mut values = Vec::with_capacity(sources.len());
    for &a in &sources {
        let d = pg_sys::heap_getattr(tuple, a, tupdesc, &mut isnull);
        if isnull {
            // A row that arrives without its source keeps the poses it has.
            return pg_sys::Datum::from(tuple);
        }
        values.push(d);
    }
    let bytes: Vec<&[u8]> = values.iter().map(|&d| varlena_bytes(d)).collect();

    if op == pg_sys::TRIGGER_EVENT_UPDATE {
        let old = (*td).tg_trigtuple;
        let same_source = sources.iter().zip(&bytes).all(|(&a, b)| {
            let mut n = false;
            let d = pg_sys::heap_getattr(old, a, tupdesc, &mut n);
            !n && varlena_bytes(d) == *b
        });
        let mut n_old = false;
        let mut n_new = false;
        let po = pg_sys::heap_getattr(old, target, tupdesc, &mut n_old);
        let pn = pg_sys::heap_getattr(tuple, target, tupdesc, &mut n_new);
        let same_poses = !n_old && !n_new && varlena_bytes(po) == varlena_bytes(pn);
        if same_source && same_poses {
            return pg_sys::Datum::from(tuple);
        }
    }

    let opts = LoadOptions {
        file_name: None,
        ..LoadOptions::default()
    };
    let clip = if bytes.len() == 1 {
        match formats::load_bvh(bytes[0], &opts) {
            Ok(c) => c,
            Err(e) => motion_error(&format!("motion_extract_poses: {table}.{}", args[0]), e),
        }
    } else {
        match formats::load_asf_amc(bytes[0], bytes[1], &opts) {
            Ok(c) => c,
            Err(e) => motion_error(&format!("motion_extract_poses: {table}.{}/{}", args[0], args[1]), e),
        }
    };
    let poses = clip_poses(&clip, &format!("motion_extract_poses: {table}"));
    let datum = match poses.into_datum() {
        Some(d) => d,
        None => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "motion_extract_poses: could not build pose[]",
        ),
    };
    let mut replace = [target];
    let mut vals = [datum];
    let mut nulls = [false];
    let newtuple = pg_sys::heap_modify_tuple_by_cols(
        tuple,
        tupdesc,
        1,
        replace.as_mut_ptr(),
        vals.as_mut_ptr(),
        nulls.as_mut_ptr(),
    );
    pg_sys::Datum::from(newtuple)
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_extract_poses() RETURNS trigger
    AS 'MODULE_PATHNAME', 'motion_extract_poses_wrapper' LANGUAGE c;
COMMENT ON FUNCTION motion_extract_poses() IS
  'BEFORE INSERT OR UPDATE row trigger: motion_extract_poses(bvh_column, poses_column) or motion_extract_poses(asf_column, amc_column, poses_column) fills the pose[] column from the clip';
"#,
    name = "motion_extract_poses",
    requires = ["pose_type"]
);
