//! `ambulkdelete` and `amvacuumcleanup`.
//!
//! Bulk delete visits every clip page under an exclusive lock (one page at
//! a time) and removes the entries whose heap TID the callback reports
//! dead, in one GenericXLog record per changed page. Since the statistics
//! are counted from the entries, removing an entry is all it takes to take
//! a clip out of N and N_i.
//!
//! Cleanup reports the index's size and, for an index created on an empty
//! table (which has no stored tree yet), builds the tree from the clips
//! then present, writes it to new pages and switches the metapage to it.

use pgrx::pg_sys;

use super::build::{build_tree, write_tree};
use super::scan::{build_points, group_clips, page_entries};
use super::*;

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambulkdelete(
    info: *mut pg_sys::IndexVacuumInfo,
    stats: *mut pg_sys::IndexBulkDeleteResult,
    callback: pg_sys::IndexBulkDeleteCallback,
    callback_state: *mut std::ffi::c_void,
) -> *mut pg_sys::IndexBulkDeleteResult {
    let stats = if stats.is_null() {
        pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexBulkDeleteResult>()) as *mut pg_sys::IndexBulkDeleteResult
    } else {
        stats
    };
    let index = (*info).index;
    let name = rel_name(index);
    let meta = read_meta(index);
    let Some(callback) = callback else { return stats };
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut live = 0f64;
    for blk in 1..nblocks {
        if (meta.tree_start..meta.tree_start.saturating_add(meta.tree_nblocks)).contains(&blk) {
            continue;
        }
        pg_sys::vacuum_delay_point();
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_EXCLUSIVE);
        let page = b.page();
        if page_flags(page) != CLIP_FLAG {
            continue;
        }
        let n = pg_sys::PageGetMaxOffsetNumber(page);
        let mut dead: Vec<pg_sys::OffsetNumber> = Vec::new();
        for off in 1..=n {
            let id = pg_sys::PageGetItemId(page, off);
            let len = (*id).lp_len() as usize;
            let bytes = std::slice::from_raw_parts(pg_sys::PageGetItem(page, id) as *const u8, len);
            let Some(e) = ClipEntry::decode(bytes) else {
                corrupt(&name, format!("block {blk}, item {off} is not a clip entry"));
            };
            let mut tid = e.tid();
            if callback(&mut tid, callback_state) {
                dead.push(off);
            } else if e.part == 0 {
                live += 1.0;
            }
        }
        if !dead.is_empty() {
            let mut w = PageWriter::start(index);
            let p = w.register(b, false);
            pg_sys::PageIndexMultiDelete(p, dead.as_mut_ptr(), dead.len() as i32);
            w.finish();
            (*stats).tuples_removed += dead.len() as f64;
        }
    }
    (*stats).num_index_tuples = live;
    (*stats).num_pages = nblocks;
    if (*stats).tuples_removed > 0.0 {
        // Wait for searches that may have read the removed entries (see
        // scan::rank): after this the heap may mark those pages all-visible.
        pg_sys::LockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
        pg_sys::UnlockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
    }
    stats
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amvacuumcleanup(
    info: *mut pg_sys::IndexVacuumInfo,
    stats: *mut pg_sys::IndexBulkDeleteResult,
) -> *mut pg_sys::IndexBulkDeleteResult {
    if (*info).analyze_only {
        return stats;
    }
    let index = (*info).index;
    let name = rel_name(index);
    let meta = read_meta(index);
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let need_entries = stats.is_null() || meta.tree_nodes == 0;
    let mut clips = Vec::new();
    if need_entries {
        let mut entries = Vec::new();
        for blk in 1..nblocks {
            if (meta.tree_start..meta.tree_start.saturating_add(meta.tree_nblocks)).contains(&blk) {
                continue;
            }
            let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
            if page_flags(b.page()) == CLIP_FLAG {
                entries.extend(page_entries(&name, blk, b.page()));
            }
        }
        clips = group_clips(entries.into_iter());
    }
    let stats = if stats.is_null() {
        let s = pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexBulkDeleteResult>()) as *mut pg_sys::IndexBulkDeleteResult;
        (*s).num_index_tuples = clips.len() as f64;
        s
    } else {
        stats
    };
    if meta.tree_nodes == 0 && !clips.is_empty() {
        let opts = options::of(index);
        let points = build_points(clips.iter().map(|c| c.units.as_slice()), &opts);
        if !points.is_empty() {
            let tree = build_tree(points, &opts);
            let (start, n, bytes) = write_tree(index, &tree);
            let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
            let mut m = meta_of(&name, mb.page());
            m.tree_start = start;
            m.tree_nblocks = n;
            m.tree_nbytes = bytes;
            m.tree_nodes = tree.nodes.len() as u32;
            m.tree_version += 1;
            m.tree_frames = tree.nodes[0].build_frames;
            let mut w = PageWriter::start(index);
            let p = w.register(mb, false);
            write_meta(p, &m);
            w.finish();
        }
    }
    (*stats).num_pages = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    stats
}
