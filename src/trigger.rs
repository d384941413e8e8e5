//! The `motion_extract_poses` trigger: fills a `pose[]` column (and,
//! optionally, frame count, frame rate and duration columns) from a BVH or
//! ASF+AMC source column, with the automatic mapping, a fixed one or the
//! row's own; an UPDATE that leaves the source unchanged does not parse.

use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use pgmotion_core::formats::{self, Clip, LoadOptions};
use pgmotion_core::skeleton::SkeletonMapping;

use crate::mapping::mapping_from_text;
use crate::motion::{clip_cued_poses, clip_poses, motion_error, JsonText};
use crate::pose::{pose_type_oid, raise};

/// Reads a text, varchar or bytea datum's bytes (detoasted).
unsafe fn varlena_bytes<'a>(d: pg_sys::Datum) -> &'a [u8] {
    let v = pg_sys::pg_detoast_datum_packed(d.cast_mut_ptr());
    let len = pgrx::varlena::varsize_any_exhdr(v);
    let data = pgrx::varlena::vardata_any(v) as *const u8;
    std::slice::from_raw_parts(data, len)
}

/// The attribute number and type of column `name` of `tupdesc`, or an error.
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

fn check_type(table: &str, name: &str, typ: pg_sys::Oid, allowed: &[pg_sys::Oid], what: &str) {
    if !allowed.contains(&typ) {
        raise(
            PgSqlErrorCode::ERRCODE_DATATYPE_MISMATCH,
            format!("motion_extract_poses: column {table}.{name} must be {what}"),
        );
    }
}

/// Where the mapping of a trigger comes from.
enum MappingSpec {
    /// The automatic rules.
    Auto,
    /// A trigger argument (`mapping=NAME` or `mapping={...}`), read when a
    /// row is parsed.
    Fixed(String),
    /// A column of the row (`mapping_column=COL`, jsonb, json or text: a
    /// JSON object or a stored mapping's name; NULL = automatic).
    Column(i32, pg_sys::Oid),
}

/// The columns a trigger fills besides the poses, from the same parse.
#[derive(Clone, Copy)]
enum Fact {
    Frames,
    FrameRate,
    Duration,
}

/// A trigger's arguments: the source columns and the pose column, then
/// options `key=value`.
struct TriggerConfig {
    /// Names and attribute numbers of the source columns.
    sources: Vec<(String, i32)>,
    target: i32,
    mapping: MappingSpec,
    /// (fact, attribute, type) of each fact column.
    facts: Vec<(Fact, i32, pg_sys::Oid)>,
    /// Each pose carries its frame's motion cue (`cues=on`).
    cues: bool,
}

const USAGE: &str = "expected motion_extract_poses(bvh_column, poses_column [, option ...]) or \
                     motion_extract_poses(asf_column, amc_column, poses_column [, option ...]) with options \
                     mapping=NAME|{json}, mapping_column=COLUMN, frames=COLUMN, frame_rate=COLUMN, duration=COLUMN, cues=on|off";

unsafe fn trigger_config(tupdesc: pg_sys::TupleDesc, table: &str, args: &[String]) -> TriggerConfig {
    let (positional, opts): (Vec<&String>, Vec<&String>) = args.iter().partition(|a| !a.contains('='));
    let n = positional.len();
    if n != 2 && n != 3 {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "motion_extract_poses: {USAGE}; got {n} column argument{}",
                if n == 1 { "" } else { "s" }
            ),
        );
    }
    let sources = positional[..n - 1]
        .iter()
        .map(|name| {
            let (a, t) = column(tupdesc, table, name);
            check_type(
                table,
                name,
                t,
                &[pg_sys::TEXTOID, pg_sys::VARCHAROID, pg_sys::BYTEAOID],
                "text, varchar or bytea",
            );
            (name.to_string(), a)
        })
        .collect();
    let target_name = positional[n - 1];
    let (target, ttype) = column(tupdesc, table, target_name);
    if ttype != pg_sys::get_array_type(pose_type_oid()) {
        raise(
            PgSqlErrorCode::ERRCODE_DATATYPE_MISMATCH,
            format!("motion_extract_poses: column {table}.{target_name} must be pose[]"),
        );
    }
    let mut mapping = MappingSpec::Auto;
    let mut facts = Vec::new();
    let mut cues = false;
    for o in opts {
        let (k, v) = o.split_once('=').unwrap_or((o.as_str(), ""));
        let (k, v) = (k.trim(), v.trim());
        let fact = match k {
            "mapping" => {
                mapping = MappingSpec::Fixed(v.to_string());
                continue;
            }
            "mapping_column" => {
                let (a, t) = column(tupdesc, table, v);
                check_type(
                    table,
                    v,
                    t,
                    &[pg_sys::JSONBOID, pg_sys::JSONOID, pg_sys::TEXTOID, pg_sys::VARCHAROID],
                    "jsonb, json or text",
                );
                mapping = MappingSpec::Column(a, t);
                continue;
            }
            "cues" => {
                cues = match v {
                    "on" | "true" | "yes" | "1" => true,
                    "off" | "false" | "no" | "0" => false,
                    _ => raise(
                        PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                        format!("motion_extract_poses: cues must be on or off, got \"{v}\""),
                    ),
                };
                continue;
            }
            "frames" => Fact::Frames,
            "frame_rate" => Fact::FrameRate,
            "duration" => Fact::Duration,
            other => raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("motion_extract_poses: unknown option \"{other}\"; {USAGE}"),
            ),
        };
        let (a, t) = column(tupdesc, table, v);
        let (allowed, what): (&[pg_sys::Oid], &str) = match fact {
            Fact::Frames => (&[pg_sys::INT4OID, pg_sys::INT8OID], "integer or bigint"),
            Fact::FrameRate => (&[pg_sys::FLOAT8OID, pg_sys::FLOAT4OID], "double precision or real"),
            Fact::Duration => (
                &[pg_sys::FLOAT8OID, pg_sys::FLOAT4OID, pg_sys::INTERVALOID],
                "double precision (seconds), real or interval",
            ),
        };
        check_type(table, v, t, allowed, what);
        if a == target || facts.iter().any(|&(_, b, _)| b == a) {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("motion_extract_poses: column {table}.{v} is named twice"),
            );
        }
        facts.push((fact, a, t));
    }
    TriggerConfig {
        sources,
        target,
        mapping,
        facts,
        cues,
    }
}

/// The row's mapping, for a `mapping_column` (NULL: automatic).
unsafe fn row_mapping(
    tuple: pg_sys::HeapTuple,
    tupdesc: pg_sys::TupleDesc,
    a: i32,
    t: pg_sys::Oid,
    what: &str,
) -> Option<SkeletonMapping> {
    let mut isnull = false;
    let d = pg_sys::heap_getattr(tuple, a, tupdesc, &mut isnull);
    if isnull {
        return None;
    }
    let text = if t == pg_sys::JSONBOID {
        // As jsonb's own text: pgrx's JsonB fails with an internal error on
        // what serde_json refuses (deep nesting, 1e400).
        JsonText::from_datum(d, false).map(|j| j.0).unwrap_or_default()
    } else {
        String::from_utf8_lossy(varlena_bytes(d)).into_owned()
    };
    Some(mapping_from_text(&text, what))
}

/// The datum of a fact column (never NULL).
fn fact_datum(fact: Fact, typ: pg_sys::Oid, clip: &Clip) -> Option<pg_sys::Datum> {
    let frames = clip.info.frames;
    let rate = clip.info.frame_rate;
    let seconds = frames as f64 / rate;
    match (fact, typ) {
        (Fact::Frames, pg_sys::INT8OID) => (frames as i64).into_datum(),
        (Fact::Frames, _) => i32::try_from(frames).unwrap_or(i32::MAX).into_datum(),
        (Fact::FrameRate, pg_sys::FLOAT4OID) => (rate as f32).into_datum(),
        (Fact::FrameRate, _) => rate.into_datum(),
        (Fact::Duration, pg_sys::FLOAT4OID) => (seconds as f32).into_datum(),
        (Fact::Duration, pg_sys::INTERVALOID) => {
            pgrx::datum::Interval::from_micros((seconds * 1e6).round() as i64).into_datum()
        }
        (Fact::Duration, _) => seconds.into_datum(),
    }
}

/// Whether attribute `a` is the same in both tuples (NULL equals NULL).
unsafe fn same_column(old: pg_sys::HeapTuple, new: pg_sys::HeapTuple, tupdesc: pg_sys::TupleDesc, a: i32) -> bool {
    let (mut n1, mut n2) = (false, false);
    let d1 = pg_sys::heap_getattr(old, a, tupdesc, &mut n1);
    let d2 = pg_sys::heap_getattr(new, a, tupdesc, &mut n2);
    match (n1, n2) {
        (true, true) => true,
        (false, false) => {
            let att = (*tupdesc).attrs.as_slice((*tupdesc).natts as usize)[a as usize - 1];
            if att.attbyval {
                d1 == d2
            } else if att.attlen == -1 {
                d1 == d2 || varlena_bytes(d1) == varlena_bytes(d2)
            } else if att.attlen > 0 {
                let n = att.attlen as usize;
                std::slice::from_raw_parts(d1.cast_mut_ptr::<u8>(), n)
                    == std::slice::from_raw_parts(d2.cast_mut_ptr::<u8>(), n)
            } else {
                // cstring columns: the trigger compares only its own columns'
                // types, which are never cstring.
                false
            }
        }
        _ => false,
    }
}

/// `tuple` with attributes `cols` replaced.
unsafe fn replace(
    tuple: pg_sys::HeapTuple,
    tupdesc: pg_sys::TupleDesc,
    cols: &mut [i32],
    vals: &mut [pg_sys::Datum],
    nulls: &mut [bool],
) -> pg_sys::Datum {
    pg_sys::Datum::from(pg_sys::heap_modify_tuple_by_cols(
        tuple,
        tupdesc,
        cols.len() as i32,
        cols.as_mut_ptr(),
        vals.as_mut_ptr(),
        nulls.as_mut_ptr(),
    ))
}

#[no_mangle]
#[doc(hidden)]
pub extern "C" fn pg_finfo_motion_extract_poses_wrapper() -> &'static pg_sys::Pg_finfo_record {
    const V1: pg_sys::Pg_finfo_record = pg_sys::Pg_finfo_record { api_version: 1 };
    &V1
}

/// `motion_extract_poses(source, poses [, option ...])` or
/// `motion_extract_poses(asf, amc, poses [, option ...])`: a BEFORE INSERT
/// OR UPDATE row trigger that fills the `pose[]` column `poses` from the
/// BVH column `source` (text or bytea), or from the ASF and AMC columns.
/// Options (`key=value` arguments): `mapping=NAME` (a stored mapping) or
/// `mapping={...}` (JSON); `mapping_column=COL` (the row's mapping, jsonb
/// or text: JSON or a stored mapping's name; NULL = automatic);
/// `frames=COL`, `frame_rate=COL`, `duration=COL` (seconds, or interval)
/// filled from the same parse. A NULL source leaves the row as given. An
/// UPDATE that leaves the source (and the mapping column) unchanged does
/// not parse again: the pose and fact columns keep the old row's values,
/// unless the old row had no poses or the UPDATE sets the pose column to
/// NULL (then it parses: `UPDATE t SET poses = NULL` recomputes).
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
    let args: Vec<String> = (0..(*trig).tgnargs as usize)
        .map(|i| {
            std::ffi::CStr::from_ptr(*(*trig).tgargs.add(i))
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let tupdesc = (*rel).rd_att;
    let cfg = trigger_config(tupdesc, &table, &args);

    let tuple = if op == pg_sys::TRIGGER_EVENT_UPDATE {
        (*td).tg_newtuple
    } else {
        (*td).tg_trigtuple
    };
    let mut values = Vec::with_capacity(cfg.sources.len());
    for (_, a) in &cfg.sources {
        let mut isnull = false;
        let d = pg_sys::heap_getattr(tuple, *a, tupdesc, &mut isnull);
        if isnull {
            // A row that arrives without its source keeps what it has.
            return pg_sys::Datum::from(tuple);
        }
        values.push(d);
    }

    // The columns the trigger writes.
    let mut targets = vec![cfg.target];
    targets.extend(cfg.facts.iter().map(|&(_, a, _)| a));

    if op == pg_sys::TRIGGER_EVENT_UPDATE {
        let old = (*td).tg_trigtuple;
        let mut same = cfg.sources.iter().all(|(_, a)| same_column(old, tuple, tupdesc, *a));
        if let MappingSpec::Column(a, _) = cfg.mapping {
            same &= same_column(old, tuple, tupdesc, a);
        }
        let (mut old_null, mut new_null) = (false, false);
        pg_sys::heap_getattr(old, cfg.target, tupdesc, &mut old_null);
        pg_sys::heap_getattr(tuple, cfg.target, tupdesc, &mut new_null);
        if same && !old_null && !new_null {
            // Nothing the parse depends on changed: keep the old row's
            // poses and facts (undoing any direct edit of them), no parse.
            if targets.iter().all(|&a| same_column(old, tuple, tupdesc, a)) {
                return pg_sys::Datum::from(tuple);
            }
            let mut vals = Vec::with_capacity(targets.len());
            let mut nulls = Vec::with_capacity(targets.len());
            for &a in &targets {
                let mut n = false;
                vals.push(pg_sys::heap_getattr(old, a, tupdesc, &mut n));
                nulls.push(n);
            }
            return replace(tuple, tupdesc, &mut targets, &mut vals, &mut nulls);
        }
    }

    let what = format!(
        "motion_extract_poses: {table}.{}",
        cfg.sources
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join("/")
    );
    let mapping = match &cfg.mapping {
        MappingSpec::Auto => None,
        MappingSpec::Fixed(text) => Some(mapping_from_text(text, "motion_extract_poses")),
        MappingSpec::Column(a, t) => row_mapping(tuple, tupdesc, *a, *t, &what),
    };
    let opts = LoadOptions {
        mapping,
        ..LoadOptions::default()
    };
    let bytes: Vec<&[u8]> = values.iter().map(|&d| varlena_bytes(d)).collect();
    let loaded = if bytes.len() == 1 {
        formats::load_bvh(bytes[0], &opts)
    } else {
        formats::load_asf_amc(bytes[0], bytes[1], &opts)
    };
    let clip = match loaded {
        Ok(c) => c,
        Err(e) => motion_error(&what, e),
    };
    let poses = if cfg.cues {
        clip_cued_poses(&clip, &what)
    } else {
        clip_poses(&clip, &what)
    };
    let datum = match poses.into_datum() {
        Some(d) => d,
        None => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "motion_extract_poses: could not build pose[]",
        ),
    };
    let mut vals = vec![datum];
    let mut nulls = vec![false];
    for &(fact, _, t) in &cfg.facts {
        let d = fact_datum(fact, t, &clip);
        nulls.push(d.is_none());
        vals.push(d.unwrap_or(pg_sys::Datum::from(0)));
    }
    replace(tuple, tupdesc, &mut targets, &mut vals, &mut nulls)
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_extract_poses() RETURNS trigger
    AS 'MODULE_PATHNAME', 'motion_extract_poses_wrapper' LANGUAGE c;
COMMENT ON FUNCTION motion_extract_poses() IS
  'BEFORE INSERT OR UPDATE row trigger: motion_extract_poses(bvh_column, poses_column [, option ...]) or motion_extract_poses(asf_column, amc_column, poses_column [, option ...]) fills the pose[] column from the clip; options mapping=NAME|{json}, mapping_column=COLUMN, frames=COLUMN, frame_rate=COLUMN, duration=COLUMN';
"#,
    name = "motion_extract_poses",
    requires = ["pose_type"]
);
