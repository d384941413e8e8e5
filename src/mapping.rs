//! Skeleton mappings in SQL: named mappings stored in the `motion_mapping`
//! table (dumped with the extension), `motion_mapping(name)`, and
//! `motion_clip_info`, which also reports on a rig the rules cannot map.
//!
//! A mapping is a JSON object from canonical joint names to rig joint names
//! (README, "Describing a new rig"); joints it leaves out follow the
//! automatic rules of `pgmotion_core::skeleton`.

use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use pgmotion_core::canonical::Joint;
use pgmotion_core::formats::{self, Clip, ErrorKind};
use pgmotion_core::skeleton::{self, SkeletonMapping};

use crate::motion::{motion_error, options, read_asf_amc, JsonText};
use crate::pose::raise;

// ---------------------------------------------------------------------------
// Stored mappings

/// Parses a mapping and checks that its keys are canonical joint names;
/// `what` prefixes the ERROR.
pub(crate) fn checked_mapping(text: &str, what: &str) -> SkeletonMapping {
    let m = match SkeletonMapping::from_json(text) {
        Ok(m) => m,
        Err(e) => motion_error(what, e),
    };
    let unknown: Vec<&str> = m
        .joints
        .keys()
        .filter(|k| skeleton::joint_by_name(k).is_none())
        .map(String::as_str)
        .collect();
    if !unknown.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "{what}: {} {} not {} (expected one of {})",
                unknown.join(", "),
                if unknown.len() == 1 { "is" } else { "are" },
                if unknown.len() == 1 {
                    "a canonical joint name"
                } else {
                    "canonical joint names"
                },
                Joint::ALL.iter().map(|j| j.name()).collect::<Vec<_>>().join(", ")
            ),
        );
    }
    m
}

/// Checks a mapping for the `motion_mapping` table: a JSON object of
/// strings whose keys are canonical joint names. Raises an ERROR naming
/// what is wrong; true otherwise.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_mapping_check(mapping: pgrx::JsonB) -> bool {
    checked_mapping(&mapping.0.to_string(), "mapping");
    true
}

pgrx::extension_sql!(
    r#"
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
"#,
    name = "motion_mapping_table",
    requires = [motion_mapping_check]
);

/// A stored mapping (`motion_mapping` table) by name, through
/// `motion_mapping(name)` in the extension's schema.
pub(crate) fn stored_mapping(name: &str, what: &str) -> SkeletonMapping {
    let schema = crate::pose::extension_schema().and_then(|nsp| unsafe {
        let n = pg_sys::get_namespace_name(nsp);
        (!n.is_null()).then(|| std::ffi::CStr::from_ptr(n).to_string_lossy().into_owned())
    });
    let schema = match schema {
        Some(s) => s,
        None => raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{what}: the pgmotion extension's schema was not found"),
        ),
    };
    let q = format!(
        "SELECT t.mapping::text FROM {}.motion_mapping t WHERE t.name = $1",
        pgrx::spi::quote_identifier(&schema)
    );
    let text = match Spi::get_one_with_args::<String>(&q, &[name.into()]) {
        Ok(Some(t)) => t,
        Ok(None) | Err(pgrx::spi::SpiError::InvalidPosition) => raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{what}: no stored mapping named \"{name}\" (table motion_mapping)"),
        ),
        Err(e) => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            format!("{what}: reading stored mapping \"{name}\": {e}"),
        ),
    };
    checked_mapping(&text, &format!("{what}: stored mapping \"{name}\""))
}

/// A mapping given as text: a JSON object, else a stored mapping's name.
pub(crate) fn mapping_from_text(text: &str, what: &str) -> SkeletonMapping {
    if text.trim_start().starts_with('{') {
        checked_mapping(text, &format!("{what}: mapping"))
    } else {
        stored_mapping(text.trim(), what)
    }
}

// ---------------------------------------------------------------------------
// A clip's facts

/// A row of `motion_clip_info` (spelled out again in each `#[pg_extern]`
/// signature: pgrx reads the columns from there).
type ClipFacts = TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, Option<String>),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
        name!(missing, Vec<String>),
        name!(suggested, pgrx::JsonB),
    ),
>;

/// A JSON object of strings from (key, value) pairs.
fn json_object(pairs: &[(String, String)]) -> serde_json::Value {
    serde_json::Value::Object(
        pairs
            .iter()
            .map(|(c, r)| (c.clone(), serde_json::Value::String(r.clone())))
            .collect(),
    )
}

/// The rig joints of a mapping (points synthesised or taken as a midpoint
/// are left out: the rules find them again).
fn rig_joints(mapped: &[(String, String)]) -> Vec<(String, String)> {
    mapped
        .iter()
        .filter(|(_, r)| r != "synthesised" && !r.starts_with("midpoint("))
        .cloned()
        .collect()
}

fn facts(clip: Clip) -> ClipFacts {
    let i = clip.info;
    let suggested = json_object(&rig_joints(&i.mapped));
    TableIterator::once((
        i.format.to_string(),
        i32::try_from(i.frames).unwrap_or(i32::MAX),
        i.frame_rate,
        i.joints_found,
        i.mapping,
        pgrx::JsonB(json_object(&i.mapped)),
        Some(i.up_axis.to_string()),
        i.units,
        i.notes,
        Vec::new(),
        pgrx::JsonB(suggested),
    ))
}

/// What reading a BVH file (raw bytes) found: frames, frame rate, rig
/// joints, the mapping onto the canonical joints (with `mapping` if given),
/// up axis, units, notes; `missing` is empty and `suggested` the mapping as
/// rig joint names. For a file whose rig cannot be mapped it still returns
/// a row: the joints found, the canonical joints `missing`, what was found
/// in `mapped`, a `suggested` partial mapping to complete, and `up_axis`
/// NULL. Malformed files are an ERROR; a NULL file gives no row. The text
/// forms are SQL wrappers.
// pgrx reads the result columns from the signature: no type alias here.
#[allow(clippy::type_complexity)]
#[pg_extern(immutable, parallel_safe, name = "motion_clip_info")]
fn motion_clip_info_bvh_bytea(
    bvh: Option<&[u8]>,
    mapping: default!(Option<JsonText>, "NULL"),
) -> TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, Option<String>),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
        name!(missing, Vec<String>),
        name!(suggested, pgrx::JsonB),
    ),
> {
    let Some(bvh) = bvh else {
        return TableIterator::empty();
    };
    let opts = options(None, mapping);
    match formats::load_bvh(bvh, &opts) {
        Ok(c) => facts(c),
        Err(e) if e.kind == ErrorKind::Mapping => {
            let d = match skeleton::diagnose_bvh(bvh, &opts) {
                Ok(d) => d,
                Err(e) => motion_error("BVH", e),
            };
            let mut notes = d.problems.clone();
            notes.extend(d.notes.iter().cloned());
            notes.push(format!("not mapped: {}", e.message));
            let suggested = d.suggested();
            TableIterator::once((
                "bvh".to_string(),
                i32::try_from(d.frames).unwrap_or(i32::MAX),
                d.frame_rate,
                d.joints_found,
                d.label,
                pgrx::JsonB(json_object(&d.found)),
                None,
                None,
                notes,
                d.missing,
                pgrx::JsonB(suggested),
            ))
        }
        Err(e) => motion_error("BVH", e),
    }
}

/// The same for an ASF skeleton and AMC motion, as raw bytes (an ASF rig
/// that cannot be mapped is an ERROR).
// pgrx reads the result columns from the signature: no type alias here.
#[allow(clippy::type_complexity)]
#[pg_extern(immutable, parallel_safe, name = "motion_clip_info")]
fn motion_clip_info_amc_bytea(
    asf: Option<&[u8]>,
    amc: Option<&[u8]>,
    mapping: default!(Option<JsonText>, "NULL"),
) -> TableIterator<
    'static,
    (
        name!(format, String),
        name!(frames, i32),
        name!(frame_rate, f64),
        name!(joints_found, Vec<String>),
        name!(mapping, String),
        name!(mapped, pgrx::JsonB),
        name!(up_axis, Option<String>),
        name!(units, Option<String>),
        name!(notes, Vec<String>),
        name!(missing, Vec<String>),
        name!(suggested, pgrx::JsonB),
    ),
> {
    match (asf, amc) {
        (Some(asf), Some(amc)) => facts(read_asf_amc(asf, amc, &options(None, mapping))),
        _ => TableIterator::empty(),
    }
}

pgrx::extension_sql!(
    r#"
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
"#,
    name = "motion_clip_info_text",
    requires = [motion_clip_info_bvh_bytea, motion_clip_info_amc_bytea]
);
