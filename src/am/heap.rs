//! The table side of an index: its primary key, fetching rows by TID and
//! reading their key, SQL names, row-level security, and opening an index
//! with its table for a search or a check.

use std::collections::HashSet;

use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::index::HeapTid;
use pgmotion_core::Pose;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::meta::read_meta;
use super::options::{check_features, describe};
use crate::pose::raise;

/// The relation's name.
///
/// # Safety
/// `rel` must be an open relation.
pub unsafe fn rel_name(rel: pg_sys::Relation) -> String {
    std::ffi::CStr::from_ptr((*(*rel).rd_rel).relname.data.as_ptr())
        .to_string_lossy()
        .into_owned()
}

/// The ItemPointer of a TID.
pub fn item_pointer(t: HeapTid) -> pg_sys::ItemPointerData {
    let mut p = pg_sys::ItemPointerData::default();
    p.ip_blkid.bi_hi = (t.block >> 16) as u16;
    p.ip_blkid.bi_lo = t.block as u16;
    p.ip_posid = t.offset;
    p
}

/// The TID of an ItemPointer.
pub fn heap_tid(p: &pg_sys::ItemPointerData) -> HeapTid {
    HeapTid::new(((p.ip_blkid.bi_hi as u32) << 16) | p.ip_blkid.bi_lo as u32, p.ip_posid)
}

/// The heap's single-column integer primary key: (attribute number, type).
///
/// # Safety
/// `heap` must be an open table.
pub unsafe fn primary_key(heap: pg_sys::Relation) -> (i16, pg_sys::Oid) {
    let table = rel_name(heap);
    let pk = pg_sys::RelationGetPrimaryKeyIndex(heap);
    let fail = || -> ! {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_TABLE_DEFINITION,
            format!(
                "vocabtree needs table \"{table}\" to have a single-column integer primary key (the clip id motion_similar returns)"
            ),
        )
    };
    if pk == pg_sys::InvalidOid {
        fail();
    }
    let idx = pg_sys::index_open(pk, pg_sys::AccessShareLock as i32);
    let form = (*idx).rd_index;
    let nkeys = (*form).indnkeyatts;
    let attnum = *(*form).indkey.values.as_ptr();
    pg_sys::index_close(idx, pg_sys::AccessShareLock as i32);
    if nkeys != 1 || attnum <= 0 {
        fail();
    }
    let tupdesc = (*heap).rd_att;
    let att = (*tupdesc).attrs.as_slice((*tupdesc).natts as usize)[attnum as usize - 1];
    if ![pg_sys::INT2OID, pg_sys::INT4OID, pg_sys::INT8OID].contains(&att.atttypid) {
        fail();
    }
    (attnum, att.atttypid)
}

/// The key of a primary-key datum of type `typ` (int2, int4 or int8): the
/// one decoding of keys.
pub fn key_of_datum(d: pg_sys::Datum, typ: pg_sys::Oid) -> i64 {
    match typ {
        pg_sys::INT2OID => d.value() as i16 as i64,
        pg_sys::INT4OID => d.value() as i32 as i64,
        _ => d.value() as i64,
    }
}

/// Fetches heap tuples by TID (following HOT chains) and reads their key.
pub struct KeyFetcher {
    fetch: *mut pg_sys::IndexFetchTableData,
    slot: *mut pg_sys::TupleTableSlot,
    attnum: i16,
    typ: pg_sys::Oid,
}

impl KeyFetcher {
    /// # Safety
    /// `heap` must be an open table that outlives the fetcher, `attnum` and
    /// `typ` its primary key's.
    pub unsafe fn new(heap: pg_sys::Relation, attnum: i16, typ: pg_sys::Oid) -> KeyFetcher {
        KeyFetcher {
            fetch: pg_sys::table_index_fetch_begin(heap),
            slot: pg_sys::table_slot_create(heap, std::ptr::null_mut()),
            attnum,
            typ,
        }
    }

    /// The key of the tuple at `tid` visible to `snapshot`, if any.
    ///
    /// # Safety
    /// `snapshot` must be a valid snapshot.
    pub unsafe fn key(&mut self, tid: HeapTid, snapshot: pg_sys::Snapshot) -> Option<i64> {
        let slot = self.fetch_slot(tid, snapshot)?;
        self.slot_key(slot)
    }

    /// The key in a slot this fetcher filled, `None` when NULL.
    ///
    /// # Safety
    /// `slot` must be this fetcher's slot, holding a tuple.
    pub unsafe fn slot_key(&self, slot: *mut pg_sys::TupleTableSlot) -> Option<i64> {
        let mut isnull = false;
        let d = pg_sys::slot_getattr(slot, self.attnum as i32, &mut isnull);
        (!isnull).then(|| key_of_datum(d, self.typ))
    }

    /// The pose column (attribute `att`) of the tuple at `tid` visible to
    /// `snapshot`, when its key is `key` and the column is not NULL (the
    /// datum lives in the fetcher's slot until the next fetch).
    ///
    /// # Safety
    /// `snapshot` must be a valid snapshot, `att` a column of the table.
    pub unsafe fn clip_column(
        &mut self,
        tid: HeapTid,
        key: i64,
        att: i16,
        snapshot: pg_sys::Snapshot,
    ) -> Option<pg_sys::Datum> {
        let slot = self.fetch_slot(tid, snapshot)?;
        if self.slot_key(slot) != Some(key) {
            return None;
        }
        let mut isnull = false;
        let d = pg_sys::slot_getattr(slot, att as i32, &mut isnull);
        (!isnull).then_some(d)
    }

    /// Fetches the tuple at `tid` visible to `snapshot` into the slot.
    ///
    /// # Safety
    /// `snapshot` must be a valid snapshot.
    pub unsafe fn fetch_slot(
        &mut self,
        tid: HeapTid,
        snapshot: pg_sys::Snapshot,
    ) -> Option<*mut pg_sys::TupleTableSlot> {
        let mut t = item_pointer(tid);
        let mut call_again = false;
        let mut all_dead = false;
        let found =
            pg_sys::table_index_fetch_tuple(self.fetch, &mut t, snapshot, self.slot, &mut call_again, &mut all_dead);
        found.then_some(self.slot)
    }
}

impl Drop for KeyFetcher {
    fn drop(&mut self) {
        // SAFETY: both were made by `new`.
        unsafe {
            pg_sys::table_index_fetch_end(self.fetch);
            pg_sys::ExecDropSingleTupleTableSlot(self.slot);
        }
    }
}

/// SnapshotAny.
pub fn snapshot_any() -> pg_sys::Snapshot {
    &raw mut pg_sys::SnapshotAnyData
}

/// The poses of a `pose[]` datum projected onto the index's features (the
/// one way heap poses enter the index); NULL elements are an error.
///
/// # Safety
/// `d` must be a non-NULL `pose[]` datum.
pub unsafe fn datum_poses(d: pg_sys::Datum, what: &str, features: FeatureSet) -> Vec<Pose> {
    use pgrx::FromDatum;
    let a = pgrx::Array::<crate::pose::Pose>::from_datum(d, false);
    match a {
        Some(a) => {
            let mut poses = crate::pose::array_poses(a, what);
            if !features.is_whole_body() {
                poses.iter_mut().for_each(|p| *p = features.project(*p));
            }
            poses
        }
        None => Vec::new(),
    }
}

/// The table's qualified name and a column's quoted name, for SQL.
///
/// # Safety
/// `heap` must be an open table with a column `att`.
pub unsafe fn sql_names(heap: pg_sys::Relation, att: i16) -> (String, String) {
    let nsp = pg_sys::get_namespace_name((*(*heap).rd_rel).relnamespace);
    let qual = pg_sys::quote_qualified_identifier(nsp, (*(*heap).rd_rel).relname.data.as_ptr());
    let tupdesc = (*heap).rd_att;
    let a = (*tupdesc).attrs.as_slice((*tupdesc).natts as usize)[att as usize - 1];
    let col = pg_sys::quote_identifier(a.attname.data.as_ptr());
    (
        std::ffi::CStr::from_ptr(qual).to_string_lossy().into_owned(),
        std::ffi::CStr::from_ptr(col).to_string_lossy().into_owned(),
    )
}

// ---------------------------------------------------------------------------
// Resolving the index and the table

/// An open index and its table (closed on drop; locks stay to the end of
/// the transaction).
pub struct Target {
    pub index: pg_sys::Relation,
    pub heap: pg_sys::Relation,
}

impl Drop for Target {
    fn drop(&mut self) {
        // SAFETY: both were opened by `open_target`.
        unsafe {
            pg_sys::relation_close(self.heap, pg_sys::NoLock as i32);
            pg_sys::relation_close(self.index, pg_sys::NoLock as i32);
        }
    }
}

impl Target {
    /// The indexed pose column (0 for an expression).
    pub fn pose_attnum(&self) -> i16 {
        // SAFETY: an open index.
        unsafe { *(*(*self.index).rd_index).indkey.values.as_ptr() }
    }
}

fn vocabtree_am() -> pg_sys::Oid {
    unsafe { pg_sys::get_index_am_oid(c"vocabtree".as_ptr(), false) }
}

/// The vocabtree index that `ORDER BY col <=> q` on this table column goes
/// through, and that `<=>` on the column scores with: of the table's valid
/// vocabtree indexes on exactly that column, the first by (not partial,
/// over every feature, lowest OID). The planner never orders through
/// another one ([`super::cost`]), so an index scan and `<=>` computed row
/// by row agree.
///
/// # Safety
/// A backend in a transaction; the caller holds a lock on the table.
pub unsafe fn ordering_index(table: pg_sys::Oid, attnum: i16) -> Option<pg_sys::Oid> {
    if attnum <= 0 {
        return None;
    }
    let heap = pg_sys::try_relation_open(table, pg_sys::AccessShareLock as i32);
    if heap.is_null() {
        return None;
    }
    let am = vocabtree_am();
    let list = pgrx::PgList::<std::ffi::c_void>::from_pg(pg_sys::RelationGetIndexList(heap));
    let mut best: Option<((bool, bool, u32), pg_sys::Oid)> = None;
    for i in 0..list.len() {
        let oid = list.get_oid(i).unwrap_or(pg_sys::InvalidOid);
        let rel = pg_sys::index_open(oid, pg_sys::AccessShareLock as i32);
        let form = (*rel).rd_index;
        // A partitioned table's own indexes have no storage: its
        // partitions' indexes serve its scans.
        let usable = (*(*rel).rd_rel).relam == am
            && (*(*rel).rd_rel).relkind == pg_sys::RELKIND_INDEX as std::ffi::c_char
            && (*form).indisvalid
            && (*form).indnatts == 1
            && *(*form).indkey.values.as_ptr() == attnum;
        if usable {
            let partial = !pg_sys::heap_attisnull(
                (*rel).rd_indextuple,
                pg_sys::Anum_pg_index_indpred as i32,
                std::ptr::null_mut(),
            );
            let subset = !read_meta(rel).features().is_whole_body();
            let rank = (partial, subset, oid.to_u32());
            if best.is_none_or(|b| rank < b.0) {
                best = Some((rank, oid));
            }
        }
        pg_sys::index_close(rel, pg_sys::AccessShareLock as i32);
    }
    pg_sys::relation_close(heap, pg_sys::AccessShareLock as i32);
    best.map(|b| b.1)
}

/// (oid, name) of the indexes a catalog query lists.
fn index_list(sql: &str, args: &[pgrx::datum::DatumWithOid]) -> Vec<(pg_sys::Oid, String)> {
    Spi::connect(|c| {
        c.select(sql, None, args)?
            .map(|r| {
                Ok((
                    r.get::<pg_sys::Oid>(1)?.unwrap(),
                    r.get::<String>(2)?.unwrap_or_default(),
                ))
            })
            .collect::<Result<Vec<_>, pgrx::spi::Error>>()
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()))
}

/// The one vocabtree index of the database, or a clear error.
fn default_index(features: Option<FeatureSet>, caller: &str) -> pg_sys::Oid {
    let found = index_list(
        // Qualified throughout: a temp table or an operator of the caller's
        // search_path must not answer instead of the catalogs.
        "SELECT c.oid, c.oid::pg_catalog.regclass::pg_catalog.text
         FROM pg_catalog.pg_class c JOIN pg_catalog.pg_am a ON a.oid OPERATOR(pg_catalog.=) c.relam
         JOIN pg_catalog.pg_index i ON i.indexrelid OPERATOR(pg_catalog.=) c.oid
         WHERE a.amname OPERATOR(pg_catalog.=) 'vocabtree'::pg_catalog.name
           AND c.relkind OPERATOR(pg_catalog.=) 'i'::pg_catalog.char
           AND i.indisvalid AND i.indisready AND i.indislive
         ORDER BY 2",
        &[],
    );
    if found.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{caller}: there is no vocabtree index in this database; create one with CREATE INDEX ... USING vocabtree (poses)"),
        );
    }
    let hint = if caller == "<=>" {
        "; order by it through an index scan (ORDER BY poses <=> query), or name the index with motion_score(index, a, b)"
    } else {
        "; name the one to search"
    };
    pick_index(found, features, caller, "this database", hint)
}

/// The one valid vocabtree index on a table, or a clear error: a table
/// named where an index is expected stands for its vocabtree index, so
/// indexes on other tables never make a call ambiguous.
/// A relation's name by OID (the OID itself when there is none).
pub fn rel_name_of(oid: pg_sys::Oid) -> String {
    // SAFETY: a catalog lookup.
    unsafe {
        let n = pg_sys::get_rel_name(oid);
        if n.is_null() {
            format!("{oid:?}")
        } else {
            std::ffi::CStr::from_ptr(n).to_string_lossy().into_owned()
        }
    }
}

fn table_index(table: pg_sys::Oid, features: Option<FeatureSet>, caller: &str) -> pg_sys::Oid {
    let found = table_indexes(table);
    let name = rel_name_of(table);
    if found.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{caller}: table \"{name}\" has no vocabtree index; create one with CREATE INDEX ... USING vocabtree (poses)"),
        );
    }
    pick_index(
        found,
        features,
        caller,
        &format!("table \"{name}\""),
        "; name the index to search",
    )
}

/// The table's valid vocabtree indexes, by name (as `regclass` prints
/// them), from the relation cache: no catalog query (a shard answers this
/// for every search it is sent).
fn table_indexes(table: pg_sys::Oid) -> Vec<(pg_sys::Oid, String)> {
    // SAFETY: relation-cache lookups in a transaction; the table is opened
    // with a share lock (kept to the end of the transaction, as the search
    // opens it next) and each index only to read its catalog row.
    unsafe {
        let heap = pg_sys::try_relation_open(table, pg_sys::AccessShareLock as i32);
        if heap.is_null() {
            return Vec::new();
        }
        let list = pg_sys::RelationGetIndexList(heap);
        let oids: Vec<pg_sys::Oid> = if list.is_null() {
            Vec::new()
        } else {
            (0..(*list).length as usize)
                .map(|i| (*(*list).elements.add(i)).oid_value)
                .collect()
        };
        pg_sys::list_free(list);
        pg_sys::relation_close(heap, pg_sys::NoLock as i32);
        let am = vocabtree_am();
        let mut found: Vec<(pg_sys::Oid, String)> = oids
            .into_iter()
            .filter_map(|oid| {
                let rel = pg_sys::try_relation_open(oid, pg_sys::AccessShareLock as i32);
                if rel.is_null() {
                    return None;
                }
                let ix = (*rel).rd_index;
                let ok = (*(*rel).rd_rel).relam == am && (*ix).indisvalid && (*ix).indisready && (*ix).indislive;
                pg_sys::relation_close(rel, pg_sys::NoLock as i32);
                ok.then(|| {
                    let text = pgrx::direct_function_call::<&std::ffi::CStr>(pg_sys::regclassout, &[oid.into_datum()])
                        .map(|c| c.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    (oid, text)
                })
            })
            .collect();
        found.sort_by(|a, b| a.1.cmp(&b.1));
        found
    }
}

/// The features a (valid) vocabtree index keeps, from its metapage.
fn index_features(oid: pg_sys::Oid) -> FeatureSet {
    unsafe {
        let rel = pg_sys::relation_open(oid, pg_sys::AccessShareLock as i32);
        let f = read_meta(rel).features();
        pg_sys::relation_close(rel, pg_sys::AccessShareLock as i32);
        f
    }
}

/// Of several vocabtree indexes (`found`, never empty): the one over the
/// feature set asked for; with none asked for, the only one, else the one
/// over every feature. Anything else is an ERROR naming each index with its
/// set.
fn pick_index(
    found: Vec<(pg_sys::Oid, String)>,
    features: Option<FeatureSet>,
    caller: &str,
    place: &str,
    hint: &str,
) -> pg_sys::Oid {
    if found.len() == 1 && features.is_none() {
        return found[0].0;
    }
    let sets: Vec<FeatureSet> = found.iter().map(|f| index_features(f.0)).collect();
    let want = features.unwrap_or(FeatureSet::WHOLE_BODY);
    let matching: Vec<usize> = (0..found.len()).filter(|&i| sets[i] == want).collect();
    if matching.len() == 1 {
        return found[matching[0]].0;
    }
    let list = found
        .iter()
        .zip(&sets)
        .map(|(f, s)| format!("{} ({})", f.1, describe(*s)))
        .collect::<Vec<_>>()
        .join(", ");
    let asked = match features {
        Some(f) => format!("features {}", describe(f)),
        None => "the whole body".to_string(),
    };
    if matching.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!(
                "{caller}: {place} has no vocabtree index over {asked}; its vocabtree indexes: {list}{}",
                if features.is_some() {
                    ""
                } else {
                    "; pass features => or name the index to search"
                }
            ),
        );
    }
    raise(
        PgSqlErrorCode::ERRCODE_AMBIGUOUS_PARAMETER,
        format!(
            "{caller}: {place} has {} vocabtree indexes over {asked} ({}){hint}",
            matching.len(),
            matching
                .iter()
                .map(|&i| found[i].1.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )
}

/// Opens a vocabtree index and its table, checking the caller may read it.
/// `index` may also be a table, standing for its vocabtree index over
/// `features` (or, with none given, its only one or else its whole-body
/// one); with no `index`, the database's. An index named with `features`
/// must keep exactly those.
pub fn open_target(index: Option<pg_sys::Oid>, features: Option<FeatureSet>, caller: &str) -> Target {
    open_index(index, features, caller, true)
}

/// As [`open_target`], without the caller's privileges checked: for a scan
/// through a partitioned parent, whose rows the executor checked the
/// caller may read, reading each partition's index statistics.
pub fn open_through_parent(index: Option<pg_sys::Oid>, features: Option<FeatureSet>, caller: &str) -> Target {
    open_index(index, features, caller, false)
}

fn open_index(index: Option<pg_sys::Oid>, features: Option<FeatureSet>, caller: &str, privileges: bool) -> Target {
    let mut oid = index.unwrap_or_else(|| default_index(features, caller));
    unsafe {
        let kind = pg_sys::get_rel_relkind(oid);
        if kind == pg_sys::RELKIND_RELATION as std::ffi::c_char || kind == pg_sys::RELKIND_MATVIEW as std::ffi::c_char {
            oid = table_index(oid, features, caller);
        }
        let rel = pg_sys::try_relation_open(oid, pg_sys::AccessShareLock as i32);
        if rel.is_null() {
            raise(
                PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
                format!("{caller}: relation {oid:?} does not exist"),
            );
        }
        let name = rel_name(rel);
        if (*(*rel).rd_rel).relkind != pg_sys::RELKIND_INDEX as std::ffi::c_char
            || (*(*rel).rd_rel).relam != vocabtree_am()
        {
            pg_sys::relation_close(rel, pg_sys::AccessShareLock as i32);
            raise(
                PgSqlErrorCode::ERRCODE_WRONG_OBJECT_TYPE,
                format!("{caller}: \"{name}\" is not a vocabtree index"),
            );
        }
        let heap_oid = pg_sys::IndexGetRelation(oid, false);
        let heap = pg_sys::relation_open(heap_oid, pg_sys::AccessShareLock as i32);
        let t = Target { index: rel, heap };
        if privileges {
            check_schema_usage(&t, caller);
            check_select(&t, caller);
        }
        let meta = read_meta(t.index);
        super::build::check_primary_key(t.index, t.heap, &meta);
        let kept = check_features(t.index, &meta);
        if let Some(f) = features.filter(|&f| f != kept) {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!(
                    "{caller}: index \"{name}\" keeps features {}, not {}",
                    describe(kept),
                    describe(f)
                ),
            );
        }
        t
    }
}

/// The caller needs USAGE on the table's schema, as for naming it: an
/// index passed by numeric OID must not reach a table in a schema the
/// caller may not enter.
///
/// # Safety
/// `t` must be open.
unsafe fn check_schema_usage(t: &Target, caller: &str) {
    let nsp = (*(*t.heap).rd_rel).relnamespace;
    if pg_sys::pg_namespace_aclcheck(nsp, pg_sys::GetUserId(), pg_sys::ACL_USAGE as pg_sys::AclMode)
        != pg_sys::AclResult::ACLCHECK_OK
    {
        let name = std::ffi::CStr::from_ptr(pg_sys::get_namespace_name(nsp))
            .to_string_lossy()
            .into_owned();
        raise(
            PgSqlErrorCode::ERRCODE_INSUFFICIENT_PRIVILEGE,
            format!("{caller}: permission denied for schema {name}"),
        );
    }
}

/// The caller needs SELECT on the table, or on its key and pose columns.
///
/// # Safety
/// `t` must be open.
unsafe fn check_select(t: &Target, caller: &str) {
    let heap_oid = (*t.heap).rd_id;
    let user = pg_sys::GetUserId();
    if pg_sys::pg_class_aclcheck(heap_oid, user, pg_sys::ACL_SELECT as pg_sys::AclMode)
        == pg_sys::AclResult::ACLCHECK_OK
    {
        return;
    }
    let meta = read_meta(t.index);
    let pose_att = t.pose_attnum();
    let ok = |att: i16| {
        att > 0
            && pg_sys::pg_attribute_aclcheck(heap_oid, att, user, pg_sys::ACL_SELECT as pg_sys::AclMode)
                == pg_sys::AclResult::ACLCHECK_OK
    };
    if !(ok(meta.pk_attnum) && ok(pose_att)) {
        raise(
            PgSqlErrorCode::ERRCODE_INSUFFICIENT_PRIVILEGE,
            format!("{caller}: permission denied for table {}", rel_name(t.heap)),
        );
    }
}

/// With row-level security on for the caller, the keys it may see.
///
/// # Safety
/// `t` must be open.
pub unsafe fn rls_keys(t: &Target, pk_attnum: i16) -> Option<HashSet<i64>> {
    if pg_sys::check_enable_rls((*t.heap).rd_id, pg_sys::InvalidOid, false)
        != pg_sys::CheckEnableRlsResult::RLS_ENABLED as i32
    {
        return None;
    }
    let (table, pk) = sql_names(t.heap, pk_attnum);
    let keys: HashSet<i64> = Spi::connect(|c| {
        c.select(&format!("SELECT {pk}::bigint FROM {table}"), None, &[])?
            .map(|r| r.get::<i64>(1).map(|v| v.unwrap_or(i64::MIN)))
            .collect::<Result<HashSet<i64>, pgrx::spi::Error>>()
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    Some(keys)
}

/// The current statement, as far as what it reads can change: the local
/// transaction, the active snapshot's xmin and xmax, and its command (a
/// cache keyed by it sees nothing committed, and no command of this
/// transaction, since it was filled).
pub fn statement_key() -> (u32, u32, u32, u32) {
    // SAFETY: a backend with a PGPROC; the active snapshot, if any.
    unsafe {
        let snap = pg_sys::GetActiveSnapshot();
        let (xmin, xmax, cid) = if snap.is_null() {
            (0, 0, 0)
        } else {
            ((*snap).xmin.into_inner(), (*snap).xmax.into_inner(), (*snap).curcid)
        };
        ((*pg_sys::MyProc).lxid, xmin, xmax, cid)
    }
}
