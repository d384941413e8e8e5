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

use std::collections::HashMap;
use std::ffi::c_void;

use pgmotion_core::vocabtree::{Sampling, VocabTree};
use pgmotion_core::Pose;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::*;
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

/// The heap's single-column integer primary key: (attribute number, type).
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

/// Fetches heap tuples by TID (following HOT chains) and reads their key.
pub struct KeyFetcher {
    fetch: *mut pg_sys::IndexFetchTableData,
    slot: *mut pg_sys::TupleTableSlot,
    attnum: i16,
    typ: pg_sys::Oid,
}

impl KeyFetcher {
    pub unsafe fn new(heap: pg_sys::Relation, attnum: i16, typ: pg_sys::Oid) -> KeyFetcher {
        KeyFetcher {
            fetch: pg_sys::table_index_fetch_begin(heap),
            slot: pg_sys::table_slot_create(heap, std::ptr::null_mut()),
            attnum,
            typ,
        }
    }

    /// The key of the tuple at `tid` visible to `snapshot`, if any.
    pub unsafe fn key(&mut self, tid: &pg_sys::ItemPointerData, snapshot: pg_sys::Snapshot) -> Option<i64> {
        self.fetch_slot(tid, snapshot)?;
        let mut isnull = false;
        let d = pg_sys::slot_getattr(self.slot, self.attnum as i32, &mut isnull);
        if isnull {
            return None;
        }
        Some(match self.typ {
            pg_sys::INT2OID => d.value() as i16 as i64,
            pg_sys::INT4OID => d.value() as i32 as i64,
            _ => d.value() as i64,
        })
    }

    /// Fetches the tuple at `tid` visible to `snapshot` into the slot.
    pub unsafe fn fetch_slot(
        &mut self,
        tid: &pg_sys::ItemPointerData,
        snapshot: pg_sys::Snapshot,
    ) -> Option<*mut pg_sys::TupleTableSlot> {
        let mut t = *tid;
        let mut call_again = false;
        let mut all_dead = false;
        let found =
            pg_sys::table_index_fetch_tuple(self.fetch, &mut t, snapshot, self.slot, &mut call_again, &mut all_dead);
        found.then_some(self.slot)
    }
}

impl Drop for KeyFetcher {
    fn drop(&mut self) {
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

/// The poses of a `pose[]` datum; NULL elements are an error.
pub unsafe fn datum_poses(d: pg_sys::Datum, what: &str) -> Vec<Pose> {
    use pgrx::FromDatum;
    let a = pgrx::Array::<crate::pose::Pose>::from_datum(d, false);
    match a {
        Some(a) => crate::pose::array_poses(&a, what),
        None => Vec::new(),
    }
}

/// What the heap scan collects.
struct BuildState {
    fetcher: KeyFetcher,
    segmentation: bool,
    sampling: Sampling,
    build_clips: usize,
    clips_seen: usize,
    points: HashMap<u64, u64>,
    clips: Vec<(pg_sys::ItemPointerData, i64, Vec<Unit>)>,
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
    let key = match st.fetcher.key(&*tid, snapshot_any()) {
        Some(k) => k,
        None => raise(
            PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
            "vocabtree: could not read the key of a row being indexed",
        ),
    };
    let units = aggregate_units(&poses, st.segmentation, &st.sampling);
    if st.build_clips == 0 || st.clips_seen < st.build_clips {
        for &(p, _, s) in &units {
            if s > 0 {
                *st.points.entry(p).or_insert(0) += s as u64;
            }
        }
    }
    st.clips_seen += 1;
    st.clips.push((*tid, key, units));
}

/// The tree from weighted build points.
pub fn build_tree(points: HashMap<u64, u64>, opts: &options::VocabtreeOptions) -> VocabTree {
    let mut pts: Vec<(Pose, u64)> = points
        .into_iter()
        .map(|(b, w)| (Pose::from_bits_truncate(b), w))
        .collect();
    pts.sort_unstable_by_key(|p| p.0.bits());
    VocabTree::build(&pts, &opts.tree_params())
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuild(
    heap: pg_sys::Relation,
    index: pg_sys::Relation,
    index_info: *mut pg_sys::IndexInfo,
) -> *mut pg_sys::IndexBuildResult {
    let name = rel_name(index);
    if pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM) != 0 {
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
        build_clips: opts.build_clips.max(0) as usize,
        clips_seen: 0,
        points: HashMap::new(),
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
    let points = std::mem::take(&mut st.points);
    let tree = (!points.is_empty()).then(|| build_tree(points, &opts));
    progress(pg_sys::PROGRESS_CREATEIDX_SUBPHASE, PHASE_POPULATING);
    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_TOTAL, st.clips.len() as i64);
    let rows = st.clips.len();
    let clips = std::mem::take(&mut st.clips);
    drop(st);
    let mut meta = MetaData::new(pk_attnum, pk_type, opts.segmentation);
    {
        let b = LockedBuffer::extend(index);
        if b.block() != META_BLOCK {
            raise(
                PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
                "vocabtree: metapage is not block 0",
            );
        }
        let mut w = PageWriter::start(index);
        let p = w.register(b, true);
        init_page(p, META_FLAG);
        write_meta(p, &meta);
        w.finish();
    }
    match &tree {
        Some(tree) => {
            let mut gen: Vec<GenerationClip> = clips
                .into_iter()
                .enumerate()
                .map(|(k, (tid, key, units))| {
                    if k % 1024 == 0 {
                        progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, k as i64);
                    }
                    let (b, o) = tid_parts(&tid);
                    GenerationClip {
                        tid: tid_number(b, o),
                        key,
                        leaves: leaf_counts(tree, &units),
                    }
                })
                .collect();
            gen.sort_unstable_by_key(|c| c.tid);
            let heads = write_generation(index, tree, 1, &gen, Vec::new());
            heads.apply(&mut meta, tree, true);
        }
        None => {
            for (k, (tid, key, units)) in clips.into_iter().enumerate() {
                for e in split_entry(&tid, key, units) {
                    meta.insert_target = append_new(index, meta.insert_target, &e.encode());
                }
                if k % 1024 == 0 {
                    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, k as i64);
                }
            }
        }
    }
    progress(pg_sys::PROGRESS_CREATEIDX_TUPLES_DONE, rows as i64);
    let b = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
    let mut w = PageWriter::start(index);
    let p = w.register(b, false);
    write_meta(p, &meta);
    w.finish();
    let r = pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexBuildResult>()) as *mut pg_sys::IndexBuildResult;
    (*r).heap_tuples = reltuples;
    (*r).index_tuples = rows as f64;
    r
}

/// During the build (no concurrent writers): adds an entry to the pending
/// page `target`, or to a new one; returns the page it went to.
unsafe fn append_new(index: pg_sys::Relation, target: pg_sys::BlockNumber, bytes: &[u8]) -> pg_sys::BlockNumber {
    if target != INVALID_BLOCK {
        let b = LockedBuffer::read(index, target, pg_sys::BUFFER_LOCK_EXCLUSIVE);
        if pg_sys::PageGetFreeSpace(b.page()) >= ((bytes.len() + 7) & !7) {
            let mut w = PageWriter::start(index);
            let p = w.register(b, false);
            add_item(p, bytes);
            w.finish();
            return target;
        }
    }
    let b = new_page(index);
    let blk = b.block();
    let mut w = PageWriter::start(index);
    let p = w.register(b, true);
    init_page(p, CLIP_FLAG);
    if !add_item(p, bytes) {
        raise(
            PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
            "vocabtree: clip entry does not fit a page",
        );
    }
    w.finish();
    blk
}

/// One clip of a generation: heap TID (as [`tid_number`]), key, and its
/// (leaf, frames) counts ascending by leaf.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerationClip {
    pub tid: u64,
    pub key: i64,
    pub leaves: Vec<(u32, u64)>,
}

/// Where a written generation is.
pub struct GenerationHeads {
    pub generation: u32,
    pub tree_head: u32,
    pub posting_head: u32,
    pub directory_head: u32,
    pub clips: u64,
    pub blocks: Vec<pg_sys::BlockNumber>,
}

impl GenerationHeads {
    /// Points the metapage at this generation; `new_tree` when its tree is
    /// not the one the metapage named before.
    pub fn apply(&self, m: &mut MetaData, tree: &VocabTree, new_tree: bool) {
        m.generation = self.generation;
        m.last_generation = m.last_generation.max(self.generation);
        m.tree_head = self.tree_head;
        m.tree_nodes = tree.nodes.len() as u32;
        m.posting_head = self.posting_head;
        m.directory_head = self.directory_head;
        m.generation_clips = self.clips;
        if new_tree {
            m.tree_version += 1;
            m.tree_frames = tree.nodes[0].build_frames;
        }
    }
}

/// Writes a generation to free or new pages (the blocks of `free` first,
/// lowest first): the directory (`clips` must be ascending by TID), every
/// leaf's posting list, and the tree with N_i and the leaves' first posting
/// blocks. The metapage is not touched.
pub unsafe fn write_generation(
    index: pg_sys::Relation,
    tree: &VocabTree,
    generation: u32,
    clips: &[GenerationClip],
    free: Vec<pg_sys::BlockNumber>,
) -> GenerationHeads {
    let mut blocks = Vec::new();
    // Directory.
    let mut w = ChainWriter::new(index, DIRECTORY_FLAG, generation).with_free(free);
    let pairs: Vec<(u64, u64)> = clips.iter().map(|c| (c.tid, c.key as u64)).collect();
    put_segments(&mut w, DIRECTORY_TAG, &pairs);
    drop(pairs);
    let (directory_head, b, free) = w.finish();
    blocks.extend(b);
    // Posting lists, per leaf, and N_i.
    let n = tree.nodes.len();
    let mut lists: Vec<Vec<(u64, u64)>> = vec![Vec::new(); n];
    let mut stats = vec![
        NodeStats {
            clips: 0,
            posting_block: INVALID_BLOCK
        };
        n
    ];
    let mut last_clip = vec![usize::MAX; n];
    for (k, c) in clips.iter().enumerate() {
        for &(leaf, m) in &c.leaves {
            lists[leaf as usize].push((c.tid, m));
            let mut i = leaf;
            loop {
                if last_clip[i as usize] != k {
                    last_clip[i as usize] = k;
                    stats[i as usize].clips = stats[i as usize].clips.saturating_add(1);
                }
                let p = tree.nodes[i as usize].parent;
                if p == u32::MAX {
                    break;
                }
                i = p;
            }
        }
    }
    let mut w = ChainWriter::new(index, POSTING_FLAG, generation).with_free(free);
    for (leaf, list) in lists.iter().enumerate() {
        if !list.is_empty() {
            stats[leaf].posting_block = put_segments(&mut w, leaf as u32, list);
        }
    }
    drop(lists);
    let (posting_head, b, free) = w.finish();
    blocks.extend(b);
    // Tree.
    let bytes = encode_tree(tree, &stats);
    let cap = page_capacity() / NODE_BYTES * NODE_BYTES;
    let mut w = ChainWriter::new(index, TREE_FLAG, generation).with_free(free);
    for chunk in bytes.chunks(cap) {
        w.add_contents(chunk);
    }
    let (tree_head, b, _) = w.finish();
    blocks.extend(b);
    GenerationHeads {
        generation,
        tree_head,
        posting_head,
        directory_head,
        clips: clips.len() as u64,
        blocks,
    }
}

/// Adds an item to a page; false when it does not fit.
pub unsafe fn add_item(page: pg_sys::Page, bytes: &[u8]) -> bool {
    let need = (bytes.len() + 7) & !7;
    if pg_sys::PageGetFreeSpace(page) < need {
        return false;
    }
    let off = pg_sys::PageAddItemExtended(
        page,
        bytes.as_ptr() as pg_sys::Item,
        bytes.len(),
        pg_sys::InvalidOffsetNumber,
        0,
    );
    off != pg_sys::InvalidOffsetNumber
}

/// `ambuildempty`: the init fork of an unlogged index: just a metapage.
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambuildempty(index: pg_sys::Relation) {
    let buf = pg_sys::ReadBufferExtended(
        index,
        pg_sys::ForkNumber::INIT_FORKNUM,
        pg_sys::InvalidBlockNumber,
        pg_sys::ReadBufferMode::RBM_NORMAL,
        std::ptr::null_mut(),
    );
    pg_sys::LockBuffer(buf, pg_sys::BUFFER_LOCK_EXCLUSIVE as i32);
    let b = LockedBuffer { buf };
    let (pk_attnum, pk_type) = {
        let heap = pg_sys::relation_open(pg_sys::IndexGetRelation((*index).rd_id, false), pg_sys::NoLock as i32);
        let r = primary_key(heap);
        pg_sys::relation_close(heap, pg_sys::NoLock as i32);
        r
    };
    let opts = options::of(index);
    let meta = MetaData::new(pk_attnum, pk_type, opts.segmentation);
    let mut w = PageWriter::start(index);
    let p = w.register(b, true);
    init_page(p, META_FLAG);
    write_meta(p, &meta);
    w.finish();
}
