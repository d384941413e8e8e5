//! `ambuild` and `ambuildempty`: scan the table, build the vocabulary tree
//! from each clip's build samples (the core's `sample_build_segments`:
//! 1 in 10 of its segments, denser for short clips), descend every clip's
//! poses to the leaves, and write the metapage and generation 1: directory,
//! posting and tree pages ([`write_generation`], which `VACUUM` also uses).
//! A table without poses gets no tree: its clips become pending entries.
//!
//! Progress (`pg_stat_progress_create_index`): the heap scan reports blocks
//! as every index build does, in sub-phase *sampling*; then *clustering*
//! (affinity propagation), then *populating* (writing the pages), with
//! `tuples_done` of `tuples_total` entries.

use std::ffi::c_void;

use pgmotion_core::index::{aggregate_units, build_points, build_tree, leaf_counts, split_entry, GenerationClip, Unit};
use pgmotion_core::vocabtree::Sampling;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::generation::{switch_to, write_generation};
use super::heap::{datum_poses, heap_tid, primary_key, rel_name, snapshot_any, KeyFetcher};
use super::meta::{init_meta, MetaData};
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

/// What the heap scan collects.
struct BuildState {
    fetcher: KeyFetcher,
    segmentation: bool,
    sampling: Sampling,
    clips: Vec<(pgmotion_core::index::HeapTid, i64, Vec<Unit>)>,
}

#[pgrx::pg_guard]
unsafe extern "C-unwind" fn build_callback(
    _index: pg_sys::Relation,
    tid: pg_sys::ItemPointer,
    values: *mut pg_sys::Datum,
    isnull: *mut bool,
    _alive: bool,
    state: *mut c_void,
) {
    let st = &mut *(state as *mut BuildState);
    if *isnull {
        return;
    }
    let poses = datum_poses(*values, "vocabtree");
    let tid = heap_tid(&*tid);
    let key = match st.fetcher.key(tid, snapshot_any()) {
        Some(k) => k,
        None => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "vocabtree: could not read the key of a row being indexed",
        ),
    };
    let units = aggregate_units(&poses, st.segmentation, &st.sampling);
    st.clips.push((tid, key, units));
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
    let opts = options::of(index);
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_SAMPLING);
    let mut st = BuildState {
        fetcher: KeyFetcher::new(heap, pk_attnum, pk_type),
        segmentation: opts.segmentation,
        sampling: opts.sampling(),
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
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_CLUSTERING);
    let points = build_points(
        st.clips.iter().map(|c| c.2.as_slice()),
        opts.build_clips.max(0) as usize,
    );
    let tree = (!points.is_empty()).then(|| build_tree(points, &opts.tree_params()));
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
    init_meta(index, b, &MetaData::new(pk_attnum, pk_type, opts.segmentation));
    match &tree {
        Some(tree) => {
            let mut gen: Vec<GenerationClip> = clips
                .into_iter()
                .enumerate()
                .map(|(k, (tid, key, units))| {
                    if k % 1024 == 0 {
                        progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, k as i64);
                    }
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

/// `ambuildempty`: the init fork of an unlogged index: just a metapage.
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuildempty(index: pg_sys::Relation) {
    let b = Locked::<Exclusive>::extend(index, pg_sys::ForkNumber::INIT_FORKNUM);
    let (pk_attnum, pk_type) = {
        let heap = pg_sys::relation_open(pg_sys::IndexGetRelation((*index).rd_id, false), pg_sys::NoLock as i32);
        let r = primary_key(heap);
        pg_sys::relation_close(heap, pg_sys::NoLock as i32);
        r
    };
    let opts = options::of(index);
    init_meta(index, b, &MetaData::new(pk_attnum, pk_type, opts.segmentation));
}
