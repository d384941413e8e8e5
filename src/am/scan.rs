//! The ordered index scan: `ORDER BY poses <=> q` through a vocabtree
//! index (`ambeginscan`, `amrescan`, `amgettuple`, `amendscan`).
//!
//! On its first tuple the scan reads the index and ranks its clips against
//! the query exactly as `motion_similar` does ([`super::ranking`]: the
//! first batches by exact pruning, later ones from every clip scored),
//! handing the clips out best first, in batches that double (32 clips,
//! then 64, ... up to 65,536): the executor may ask for as many as it
//! needs — a `LIMIT` after a `WHERE` on other columns or a join keeps
//! asking until it has its rows — and only what it asked for is ordered.
//! The score of each clip goes out as the ORDER BY value, exact
//! (`xs_recheckorderby` is false).
//!
//! The executor fetches every returned TID from the heap with the query's
//! snapshot and drops what the snapshot does not see (rolled back, deleted,
//! not yet committed) and what row-level security hides, so the scan
//! returns every clip of the index, live or dead, and needs no reader
//! interlock: it never uses the visibility map, and a TID that VACUUM frees
//! and an insert reuses after the scan read the index holds a tuple the
//! scan's snapshot cannot see.
//!
//! A partition's scan of `ORDER BY poses <=> q` on its partitioned parent
//! (the planner writes the key `poses <=> motion_query(q, parent)`, see
//! [`super::search::ordered_library`]) ranks with the statistics of the
//! parent's library (every partition's and shard's, summed once a
//! statement), so the Merge Append of the partitions' scans is the ranking
//! of one index over all their rows, and partitions pruned by a filter
//! leave the others' scores unchanged.
//!
//! A scan without an ORDER BY (the planner may choose one for a partial
//! index whose predicate the query implies) or with a NULL query returns
//! every clip, in no particular order, with a NULL ORDER BY value.

use pgrx::prelude::*;
use pgrx::{PgMemoryContexts, PgSqlErrorCode};

use super::heap::item_pointer;
use super::ranking::{query_clip, QueryClip, RankedClip, Ranking};
use crate::pose::{raise, Pose};

/// First batch of clips handed out; each next one doubles, up to the last.
const FIRST_BATCH: usize = 32;
const LAST_BATCH: usize = 65_536;

/// A scan's state, owned by the scan's memory context.
struct ScanState {
    /// The query; `None` for a scan without a query.
    query: Option<QueryClip>,
    /// The ranking, once the first tuple was asked for.
    ranking: Option<Ranking>,
    /// The clips of the current batch not returned yet (reversed: the
    /// next is last).
    batch: Vec<RankedClip>,
    next_batch: usize,
    /// The partitioned table this scan serves `ORDER BY poses <=> q` of,
    /// if it is one partition's scan of it: ranked with the library's
    /// statistics.
    library: Option<pg_sys::Oid>,
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambeginscan(
    index: pg_sys::Relation,
    nkeys: std::ffi::c_int,
    norderbys: std::ffi::c_int,
) -> pg_sys::IndexScanDesc {
    let scan = pg_sys::RelationGetIndexScan(index, nkeys, norderbys);
    if norderbys > 0 {
        let n = norderbys as usize;
        (*scan).xs_orderbyvals = pg_sys::palloc0(n * std::mem::size_of::<pg_sys::Datum>()).cast();
        (*scan).xs_orderbynulls = pg_sys::palloc(n * std::mem::size_of::<bool>()).cast();
        std::ptr::write_bytes((*scan).xs_orderbynulls, 1, n);
    }
    let state = PgMemoryContexts::CurrentMemoryContext.leak_and_drop_on_delete(ScanState {
        query: None,
        ranking: None,
        batch: Vec::new(),
        next_batch: FIRST_BATCH,
        library: None,
    });
    (*scan).opaque = state.cast();
    scan
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amrescan(
    scan: pg_sys::IndexScanDesc,
    _keys: pg_sys::ScanKey,
    _nkeys: std::ffi::c_int,
    orderbys: pg_sys::ScanKey,
    norderbys: std::ffi::c_int,
) {
    let s = &mut *((*scan).opaque as *mut ScanState);
    s.ranking = None;
    s.batch = Vec::new();
    s.next_batch = FIRST_BATCH;
    s.query = None;
    s.library = None;
    if norderbys > 0 && !orderbys.is_null() {
        let key = &*orderbys;
        if key.sk_flags & pg_sys::SK_ISNULL as i32 == 0 {
            let Some(array) = Array::<Pose>::from_datum(key.sk_argument, false) else {
                raise(
                    PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                    "<=>: the query clip is NULL",
                )
            };
            s.query = Some(query_clip(array, "<=>"));
            s.library = super::search::ordered_library(key.sk_argument, (*scan).indexRelation);
        }
    }
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amgettuple(
    scan: pg_sys::IndexScanDesc,
    _direction: pg_sys::ScanDirection::Type,
) -> bool {
    let s = &mut *((*scan).opaque as *mut ScanState);
    let ranking = s.ranking.get_or_insert_with(|| {
        let index = (*scan).indexRelation;
        let features = super::options::check_features(index, &super::meta::read_meta(index));
        let ranking = Ranking::new(index, s.query.as_ref());
        match s.library {
            Some(parent) => {
                super::search::check_library_scoring(index, parent);
                let summed = super::partitions::statement_statistics(parent, Some(features), "<=>");
                ranking.with_statistics((*summed.statistics).clone(), "<=>")
            }
            None => ranking,
        }
    });
    if s.batch.is_empty() {
        pg_sys::check_for_interrupts!();
        s.batch = ranking.next(s.next_batch);
        s.batch.reverse();
        s.next_batch = (s.next_batch * 2).min(LAST_BATCH);
    }
    let Some(c) = s.batch.pop() else {
        return false;
    };
    (*scan).xs_heaptid = item_pointer(c.tid);
    (*scan).xs_recheck = false;
    (*scan).xs_recheckorderby = false;
    if (*scan).numberOfOrderBys > 0 {
        let null = s.query.is_none();
        *(*scan).xs_orderbynulls = null;
        *(*scan).xs_orderbyvals = if null {
            pg_sys::Datum::from(0usize)
        } else {
            ranking.score_of(&c).into_datum().unwrap()
        };
    }
    true
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amendscan(scan: pg_sys::IndexScanDesc) {
    // The state itself goes with the scan's memory context; its scores
    // can go now.
    let s = &mut *((*scan).opaque as *mut ScanState);
    s.ranking = None;
    s.batch = Vec::new();
    s.query = None;
}
