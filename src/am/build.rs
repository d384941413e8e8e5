//! `ambuild` and `ambuildempty`: scan the table, build the vocabulary tree
//! from each clip's build samples (the core's `sample_build_segments`:
//! 1 in 10 of its segments, denser for short clips), descend every clip's
//! poses to the leaves, and write the metapage and generation 1: directory,
//! posting and tree pages ([`write_generation`], which `VACUUM` also uses).
//! A table without poses gets no tree: its clips become pending entries.
//!
//! Progress (`pg_stat_progress_create_index`): the heap scan reports blocks
//! as every index build does, in sub-phase *sampling*; then *clustering*
//! (affinity propagation), with `tuples_total` the build frames (build
//! samples counted with multiplicity) and `tuples_done` those that have
//! reached their leaf so far; then *populating* (writing the pages), with
//! `tuples_done` of `tuples_total` entries.
//!
//! Interrupts: `_PG_init` sets the core's interrupt hook to
//! `CHECK_FOR_INTERRUPTS` ([`install_interrupt_hook`]), which every long
//! loop of the clustering calls, and the loops here call it per clip: a
//! cancel, `statement_timeout` or `pg_terminate_backend` stops a build.
//! Memory: the clustering's matrices are accounted against
//! `maintenance_work_mem` ([`options::clustering_fits`]); a build that would need
//! more is refused with an ERROR naming the setting and `max_points`.
//!
//! The build records a dependency of the index on the table's primary-key
//! column (the clip id it stores): `ALTER TABLE ... DROP COLUMN` of that
//! column is refused unless `CASCADE` (which drops the index too).
//!
//! An index created on a table without poses has no tree; the insert that
//! takes it past `autobuild_pages` pages builds and stores one
//! ([`build_tree_when_ready`]) as `VACUUM` would.

use std::ffi::c_void;

use pgmotion_core::index::{aggregate_units, build_points, leaf_counts, split_entry, GenerationClip, Unit};
use pgmotion_core::vocabtree::{Sampling, VocabTree};
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::generation::{switch_to, write_generation};
use super::heap::{datum_poses, heap_tid, primary_key, rel_name, snapshot_any, KeyFetcher};
use super::meta::{init_meta, read_meta, MetaData};
use super::page::{nblocks, Exclusive, Locked, META_BLOCK};
use super::pending::append_entry;
use super::{options, too_many_parts};
use crate::pose::raise;

const PHASE_SAMPLING: i64 = 1;
const PHASE_CLUSTERING: i64 = 2;
const PHASE_POPULATING: i64 = 3;

/// Names of the build's sub-phases.
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuildphasename(phase: i64) -> *mut std::ffi::c_char {
    let name: &std::ffi::CStr = match phase {
        PHASE_SAMPLING => c"sampling",
        PHASE_CLUSTERING => c"clustering",
        PHASE_POPULATING => c"populating",
        _ => return std::ptr::null_mut(),
    };
    pg_sys::pstrdup(name.as_ptr())
}

fn progress(param: u32, value: i64) {
    unsafe { pg_sys::pgstat_progress_update_param(param as i32, value) }
}

/// Sets the core's interrupt hook (`pgmotion_core::ap::check_interrupts`)
/// to `CHECK_FOR_INTERRUPTS`, from `_PG_init`: clustering, wherever it
/// runs (CREATE INDEX, VACUUM, a search's provisional tree), stops with an
/// ERROR on a cancel, a timeout or a terminate.
pub fn install_interrupt_hook() {
    fn hook() {
        pgrx::check_for_interrupts!();
    }
    pgmotion_core::ap::set_interrupt_hook(Some(hook));
}

/// The ERROR of a clustering that does not fit into `maintenance_work_mem`.
fn clustering_too_large(name: &str, distinct: usize, max_points: i32, need: u64) -> ! {
    raise(
        PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
        options::clustering_too_large(name, distinct, max_points, need),
    )
}

/// The clear ERROR of an index whose table's primary key is no longer the
/// column (and type) it was built with: its clip ids would be another
/// column's. Writes and searches check it.
///
/// # Safety
/// `index` and `heap` must be open, the index a vocabtree index of `heap`.
pub unsafe fn check_primary_key(index: pg_sys::Relation, heap: pg_sys::Relation, meta: &MetaData) {
    let (attnum, typ) = primary_key(heap);
    if attnum != meta.pk_attnum || typ.to_u32() != meta.pk_type {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_TABLE_DEFINITION,
            format!(
                "vocabtree index \"{}\" was built with another primary key of table \"{}\" than it has now; REINDEX it",
                rel_name(index),
                rel_name(heap)
            ),
        );
    }
}

/// Records that the index depends on the table's primary-key column, once
/// (REINDEX, TRUNCATE and VACUUM FULL build again).
///
/// # Safety
/// `heap` and `index` must be open, the index's catalog row visible.
unsafe fn record_key_dependency(heap: pg_sys::Relation, index: pg_sys::Relation, pk_attnum: i16) {
    let class = pg_sys::RelationRelationId;
    pg_sys::deleteDependencyRecordsForSpecific(
        class,
        (*index).rd_id,
        pg_sys::DependencyType::DEPENDENCY_NORMAL as std::ffi::c_char,
        class,
        (*heap).rd_id,
    );
    let myself = pg_sys::ObjectAddress {
        classId: class,
        objectId: (*index).rd_id,
        objectSubId: 0,
    };
    let key = pg_sys::ObjectAddress {
        classId: class,
        objectId: (*heap).rd_id,
        objectSubId: pk_attnum as i32,
    };
    pg_sys::recordDependencyOn(&myself, &key, pg_sys::DependencyType::DEPENDENCY_NORMAL);
}

/// What the heap scan collects.
struct BuildState {
    fetcher: KeyFetcher,
    features: pgmotion_core::features::sets::FeatureSet,
    segmentation: bool,
    sampling: Sampling,
    snapshot: pg_sys::Snapshot,
    clips: Vec<(pgmotion_core::index::HeapTid, i64, Vec<Unit>)>,
}

#[pgrx::pg_guard]
unsafe extern "C-unwind" fn build_callback(
    _index: pg_sys::Relation,
    tid: pg_sys::ItemPointer,
    values: *mut pg_sys::Datum,
    isnull: *mut bool,
    alive: bool,
    state: *mut c_void,
) {
    let st = &mut *(state as *mut BuildState);
    if *isnull {
        return;
    }
    let poses = datum_poses(*values, "vocabtree", st.features);
    let tid = heap_tid(&*tid);
    // The key of the version the caller's snapshot sees, else of any
    // version: the TID of a HOT chain is its root's, and only after a
    // change of primary key can the key differ along a chain (an earlier
    // version may even have none; such a dead version is skipped).
    let key = st
        .fetcher
        .key(tid, st.snapshot)
        .or_else(|| st.fetcher.key(tid, snapshot_any()));
    let key = match key {
        Some(k) => k,
        None if !alive => return,
        None => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "vocabtree: could not read the key of a row being indexed",
        ),
    };
    let units = aggregate_units(&poses, st.segmentation, &st.sampling);
    st.clips.push((tid, key, units));
    pgrx::check_for_interrupts!();
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuild(
    heap: pg_sys::Relation,
    index: pg_sys::Relation,
    index_info: *mut pg_sys::IndexInfo,
) -> *mut pg_sys::IndexBuildResult {
    let name = rel_name(index);
    if nblocks(index) != 0 {
        raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            format!("index \"{name}\" already contains data"),
        );
    }
    let (pk_attnum, pk_type) = primary_key(heap);
    record_key_dependency(heap, index, pk_attnum);
    let opts = options::of(index);
    let features = options::features(index);
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_SAMPLING);
    let mut st = BuildState {
        fetcher: KeyFetcher::new(heap, pk_attnum, pk_type),
        features,
        segmentation: opts.segmentation,
        sampling: opts.sampling(),
        snapshot: pg_sys::RegisterSnapshot(pg_sys::GetTransactionSnapshot()),
        clips: Vec::new(),
    };
    let reltuples = pg_sys::table_index_build_scan(
        heap,
        index,
        index_info,
        true,
        true,
        Some(build_callback),
        &mut st as *mut BuildState as *mut c_void,
        std::ptr::null_mut(),
    );
    pg_sys::UnregisterSnapshot(st.snapshot);
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_CLUSTERING);
    let points = build_points(
        st.clips.iter().map(|c| c.2.as_slice()),
        opts.build_clips.max(0) as usize,
    );
    // A named vocabulary's tree (WITH (tree = name)), else one built here.
    let tree = match crate::vocabulary::index_tree(index) {
        Some(tree) => Some(tree),
        None => {
            let (fits, need) = options::clustering_fits(points.len(), opts.max_points);
            if !fits {
                clustering_too_large(&name, points.len(), opts.max_points, need);
            }
            (!points.is_empty()).then(|| {
                VocabTree::build_weighted(points, &opts.tree_params(), &mut |done, total| {
                    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_TOTAL, total as i64);
                    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, done as i64);
                })
            })
        }
    };
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_POPULATING);
    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_TOTAL, st.clips.len() as i64);
    let rows = st.clips.len();
    let clips = std::mem::take(&mut st.clips);
    drop(st);
    let b = Locked::extend(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    if b.block() != META_BLOCK {
        raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "vocabtree: metapage is not block 0",
        );
    }
    init_meta(
        index,
        b,
        &MetaData::new(pk_attnum, pk_type, opts.segmentation, options::features(index)),
    );
    match &tree {
        Some(tree) => {
            let mut gen: Vec<GenerationClip> = clips
                .into_iter()
                .enumerate()
                .map(|(k, (tid, key, units))| {
                    if k % 1024 == 0 {
                        progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, k as i64);
                    }
                    pgrx::check_for_interrupts!();
                    GenerationClip {
                        tid,
                        key,
                        leaves: leaf_counts(tree, &units),
                    }
                })
                .collect();
            gen.sort_unstable_by_key(|c| c.tid);
            let heads = write_generation(index, tree, 1, &gen, Vec::new());
            switch_to(index, &heads, tree, true);
        }
        None => {
            for (k, (tid, key, units)) in clips.into_iter().enumerate() {
                for e in split_entry(tid, key, units).unwrap_or_else(|_| too_many_parts()) {
                    append_entry(index, &e.encode());
                }
                if k % 1024 == 0 {
                    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, k as i64);
                }
            }
        }
    }
    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, rows as i64);
    let r = pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexBuildResult>()) as *mut pg_sys::IndexBuildResult;
    (*r).heap_tuples = reltuples;
    (*r).index_tuples = rows as f64;
    r
}

/// `ambuildempty`: the init fork of an unlogged index: just a metapage,
/// WAL-logged as a full page (as GIN's `ginbuildempty` does): the generic
/// WAL record `init_meta` writes is skipped for an unlogged relation, and
/// crash recovery copies the init fork over the main fork, so without the
/// record the index would have no metapage after a crash.
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuildempty(index: pg_sys::Relation) {
    let b = Locked::<Exclusive>::extend(index, pg_sys::ForkNumber::INIT_FORKNUM);
    let blk = b.block();
    let (pk_attnum, pk_type) = {
        let heap = pg_sys::relation_open(pg_sys::IndexGetRelation((*index).rd_id, false), pg_sys::NoLock as i32);
        let r = primary_key(heap);
        pg_sys::relation_close(heap, pg_sys::NoLock as i32);
        r
    };
    let opts = options::of(index);
    init_meta(
        index,
        b,
        &MetaData::new(pk_attnum, pk_type, opts.segmentation, options::features(index)),
    );
    let buf = pg_sys::ReadBufferExtended(
        index,
        pg_sys::ForkNumber::INIT_FORKNUM,
        blk,
        pg_sys::ReadBufferMode::RBM_NORMAL,
        std::ptr::null_mut(),
    );
    pg_sys::LockBuffer(buf, pg_sys::BUFFER_LOCK_EXCLUSIVE as i32);
    pg_sys::CritSectionCount += 1;
    pg_sys::MarkBufferDirty(buf);
    pg_sys::log_newpage_buffer(buf, true);
    pg_sys::CritSectionCount -= 1;
    pg_sys::UnlockReleaseBuffer(buf);
}

/// For an index without a tree (created on a table without poses): once
/// the pending list takes it past `autobuild_pages` pages, builds the tree
/// from the pending clips and stores it as `VACUUM` does (its merge), so
/// that searches stop building a provisional tree in every session. Called
/// by `aminsert` after each insert; costs one look at the relation's size
/// until then. Runs only when it gets the table's SHARE UPDATE EXCLUSIVE
/// lock at once (the lock `VACUUM` holds: never beside a VACUUM or another
/// such build, while other inserts go on), and only when the clustering
/// fits into `maintenance_work_mem`; otherwise the next insert (or
/// `VACUUM`) tries again.
///
/// # Safety
/// `index` and `heap` must be open, the index a vocabtree index of `heap`.
pub unsafe fn build_tree_when_ready(index: pg_sys::Relation, heap: pg_sys::Relation, meta: &MetaData) {
    let opts = options::of(index);
    if meta.generation != 0 || opts.autobuild_pages <= 0 || nblocks(index) <= opts.autobuild_pages as u32 {
        return;
    }
    if pg_sys::RecoveryInProgress() || !options::clustering_fits(usize::MAX, opts.max_points).0 {
        return;
    }
    let lock = pg_sys::ShareUpdateExclusiveLock as pg_sys::LOCKMODE;
    if !pg_sys::ConditionalLockRelationOid((*heap).rd_id, lock) {
        return;
    }
    if read_meta(index).generation == 0 {
        super::vacuum::merge(index, None, true);
    }
    pg_sys::UnlockRelationOid((*heap).rd_id, lock);
}
