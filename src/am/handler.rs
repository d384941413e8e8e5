//! The access method's handler: the `IndexAmRoutine`, and the SQL that
//! declares `vocabtree` and its operator class for `pose[]`.
//!
//! The executor scans a vocabtree index only in order of the operator
//! `pose[] <=> pose[]` (`amcanorderbyop`, `amgettuple`; see [`super::scan`]):
//! `ORDER BY poses <=> q LIMIT k`. It has no `amgetbitmap` and no
//! searchable operator. Searches also go through `motion_similar` (see
//! [`super::search`]).

use pgrx::pg_sys;

use super::{build, check, cost, insert, options, scan, vacuum};

#[no_mangle]
#[doc(hidden)]
pub extern "C" fn pg_finfo_vocabtree_handler_wrapper() -> &'static pg_sys::Pg_finfo_record {
    const V1: pg_sys::Pg_finfo_record = pg_sys::Pg_finfo_record { api_version: 1 };
    &V1
}

/// `vocabtree_handler(internal) RETURNS index_am_handler`.
#[no_mangle]
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn vocabtree_handler_wrapper(_fcinfo: pg_sys::FunctionCallInfo) -> pg_sys::Datum {
    let r = pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexAmRoutine>()) as *mut pg_sys::IndexAmRoutine;
    let a = &mut *r;
    a.type_ = pg_sys::NodeTag::T_IndexAmRoutine;
    a.amstrategies = 0;
    a.amsupport = 0;
    a.amoptsprocnum = 0;
    a.amcanorder = false;
    a.amcanorderbyop = true;
    a.amcanbackward = false;
    a.amcanunique = false;
    a.amcanmulticol = false;
    a.amoptionalkey = true;
    a.amsearcharray = false;
    a.amsearchnulls = false;
    a.amstorage = false;
    a.amclusterable = false;
    a.ampredlocks = false;
    a.amcanparallel = false;
    a.amcaninclude = false;
    a.amusemaintenanceworkmem = true;
    a.amparallelvacuumoptions = 0;
    a.amkeytype = pg_sys::InvalidOid;
    a.ambuild = Some(build::ambuild);
    a.ambuildempty = Some(build::ambuildempty);
    a.aminsert = Some(insert::aminsert);
    a.ambulkdelete = Some(vacuum::ambulkdelete);
    a.amvacuumcleanup = Some(vacuum::amvacuumcleanup);
    a.amcanreturn = None;
    a.amcostestimate = Some(cost::amcostestimate);
    a.amoptions = Some(options::amoptions);
    a.amproperty = None;
    a.ambuildphasename = Some(build::ambuildphasename);
    a.amvalidate = Some(check::amvalidate);
    a.amadjustmembers = None;
    a.ambeginscan = Some(scan::ambeginscan);
    a.amrescan = Some(scan::amrescan);
    a.amgettuple = Some(scan::amgettuple);
    a.amgetbitmap = None;
    a.amendscan = Some(scan::amendscan);
    a.ammarkpos = None;
    a.amrestrpos = None;
    a.amestimateparallelscan = None;
    a.aminitparallelscan = None;
    a.amparallelrescan = None;
    pg_sys::Datum::from(r)
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION vocabtree_handler(internal) RETURNS index_am_handler
    AS 'MODULE_PATHNAME', 'vocabtree_handler_wrapper' LANGUAGE c;
CREATE ACCESS METHOD vocabtree TYPE INDEX HANDLER vocabtree_handler;
COMMENT ON ACCESS METHOD vocabtree IS
  'vocabulary tree of poses over pose[] clips, searched with motion_similar() or ORDER BY poses <=> query';
CREATE OPERATOR <=> (LEFTARG = pose[], RIGHTARG = pose[], FUNCTION = motion_score, COMMUTATOR = <=>);
COMMENT ON OPERATOR <=> (pose[], pose[]) IS
  'motion_score(a, b): dissimilarity of two clips (0 = alike, at most 2) under the vocabtree index being scanned, else the database''s only (whole-body) one';
CREATE OPERATOR CLASS pose_array_ops DEFAULT FOR TYPE pose[] USING vocabtree AS
    OPERATOR 1 <=> (pose[], pose[]) FOR ORDER BY pg_catalog.float_ops,
    STORAGE pose[];
"#,
    name = "vocabtree_am",
    requires = ["pose_type", am::search::motion_score_pair]
);
