//! `ambulkdelete` and `amvacuumcleanup`: both merge the pending list into
//! a new generation.
//!
//! A merge ([`merge`]) reads the current generation and the pending
//! entries, drops the clips whose heap TID the bulk-delete callback reports
//! dead, descends the complete pending clips through the tree, and writes
//! the next generation (directory, posting lists, tree with N_i) to free
//! pages. One WAL record switches the metapage to it. Then it waits for the
//! searches that may still be reading the old generation (the reader
//! interlock, see `scan::rank`), removes the merged and dead entries from
//! the pending pages (one record per page), frees the old generation's
//! pages and the emptied pending pages, and waits once more when it removed
//! dead entries, so that no search still holds one when the heap's second
//! pass marks pages all-visible.
//!
//! Bulk delete merges when a clip of the generation is dead or the pending
//! list has clips; dead pending entries of a clip still being inserted
//! (some parts missing) are removed in place. Cleanup merges what is pending
//! (for an index created on an empty table, after building its first tree
//! from the pending clips' build samples), compacts (a merge writes the new
//! generation beside the old one: when it fits into the free pages below
//! it, it is written there again and the free tail truncated, see
//! [`compact`]), frees pages a crash left behind (pages of a generation the
//! metapage does not name, pages never written), and reports the index's
//! size.

use std::collections::HashSet;

use pgrx::pg_sys;

use super::build::{build_tree, write_generation, GenerationClip};
use super::scan::{build_points, group_clips, page_entries, read_generation, ClipRec};
use super::*;

type DeadCallback = (
    unsafe extern "C-unwind" fn(pg_sys::ItemPointer, *mut std::ffi::c_void) -> bool,
    *mut std::ffi::c_void,
);

unsafe fn is_dead(dead: Option<DeadCallback>, tid: (u32, u16)) -> bool {
    match dead {
        Some((f, state)) => {
            let mut t = scan::tid_data(tid);
            f(&mut t, state)
        }
        None => false,
    }
}

/// Waits for every search that started before (the reader interlock).
unsafe fn wait_for_searches(index: pg_sys::Relation) {
    pg_sys::LockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
    pg_sys::UnlockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
}

/// Every pending page's entries.
unsafe fn pending_clips(index: pg_sys::Relation) -> Vec<ClipRec> {
    let name = rel_name(index);
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut entries = Vec::new();
    for blk in 1..nblocks {
        pg_sys::vacuum_delay_point();
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
        if page_flags(b.page()) == CLIP_FLAG {
            entries.extend(page_entries(&name, blk, b.page()));
        }
    }
    group_clips(entries.into_iter())
}

/// What a merge did.
#[derive(Default)]
pub struct Merged {
    /// Clips in the generation written (or kept).
    pub clips: u64,
    /// Dead clips removed.
    pub removed: u64,
    /// Pending clips left pending (being inserted, or no tree yet), as read.
    pub pending: u64,
}

/// Merges the pending list into a new generation, dropping dead clips;
/// see the module documentation. Without a stored tree, builds one from
/// the pending clips when `build` (cleanup), else only removes dead
/// pending entries.
pub unsafe fn merge(index: pg_sys::Relation, dead: Option<DeadCallback>, build: bool) -> Merged {
    let name = rel_name(index);
    let meta = read_meta(index);
    let opts = options::of(index);
    let old = if meta.generation > 0 {
        // VACUUM is the only writer of generations, so this one is stable.
        Some(read_generation(index, &meta).unwrap_or_else(|e| corrupt(&name, e)))
    } else {
        None
    };
    let pending = pending_clips(index);
    let mut result = Merged::default();
    // Which pending clips go into the new generation, which are dead.
    let mut merged: HashSet<(u32, u16)> = HashSet::new();
    let mut incoming: Vec<&ClipRec> = Vec::new();
    let mut unfinished = 0u64;
    for p in &pending {
        if is_dead(dead, p.tid) {
            // removed by the sweep below
        } else if old.as_ref().is_some_and(|g| g.find(p.tid).is_some()) {
            merged.insert(p.tid); // merged by a merge that did not finish
        } else if p.parts == p.nparts {
            incoming.push(p);
        } else {
            unfinished += 1;
        }
    }
    let mut kept: Vec<GenerationClip> = Vec::new();
    let mut old_dead = 0u64;
    if let Some(g) = &old {
        for (k, c) in g.clips.iter().enumerate() {
            if k % 1024 == 0 {
                pg_sys::vacuum_delay_point();
            }
            if is_dead(dead, c.tid) {
                old_dead += 1;
            } else {
                kept.push(GenerationClip {
                    tid: tid_number(c.tid.0, c.tid.1),
                    key: c.key,
                    leaves: g.leaves(k),
                });
            }
        }
    }
    let tree: Option<(std::rc::Rc<pgmotion_core::vocabtree::VocabTree>, bool)> = match &old {
        Some(g) => Some((g.tree.clone(), false)),
        None if build && !incoming.is_empty() => {
            let points = build_points(incoming.iter().map(|c| c.units.as_slice()), &opts);
            (!points.is_empty()).then(|| (std::rc::Rc::new(build_tree(points, &opts)), true))
        }
        None => None,
    };
    let mut switched = false;
    if let Some((tree, new_tree)) = &tree {
        if old_dead > 0 || !incoming.is_empty() {
            for p in &incoming {
                kept.push(GenerationClip {
                    tid: tid_number(p.tid.0, p.tid.1),
                    key: p.key,
                    leaves: leaf_counts(tree, &p.units),
                });
                merged.insert(p.tid);
            }
            kept.sort_unstable_by_key(|c| c.tid);
            let number = start_generation(index);
            let heads = write_generation(index, tree, number, &kept, Vec::new());
            let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
            let mut m = meta_of(&name, mb.page());
            heads.apply(&mut m, tree, *new_tree);
            let mut w = PageWriter::start(index);
            let p = w.register(mb, false);
            write_meta(p, &m);
            w.finish();
            switched = true;
            result.removed += old_dead;
        }
    }
    result.clips = if switched {
        kept.len() as u64
    } else {
        old.as_ref().map_or(0, |g| g.clips.len() as u64)
    };
    result.pending = unfinished + if switched { 0 } else { incoming.len() as u64 };
    if switched {
        // Searches that read the old generation would miss what is merged
        // from the pending pages: wait for them first. (Leftovers of a merge
        // that did not finish are in the current generation already.)
        wait_for_searches(index);
    }
    // Pending pages: remove merged and dead entries; free emptied pages.
    let removed_pending = sweep_pending(index, &merged, dead);
    result.removed += removed_pending;
    if let (true, Some(g)) = (switched, &old) {
        let number = g.number;
        free_pages(index, &g.blocks, |page| is_generation_page(page, number));
    }
    if removed_pending > 0 {
        wait_for_searches(index);
    }
    result
}

/// Removes from every pending page the entries of merged clips and of dead
/// ones, and frees a page left empty unless it is the insert target (in
/// the same WAL record, under the page's lock, so that no insert can slip
/// in between); returns the dead clips removed.
unsafe fn sweep_pending(index: pg_sys::Relation, merged: &HashSet<(u32, u16)>, dead: Option<DeadCallback>) -> u64 {
    let name = rel_name(index);
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut removed = 0u64;
    for blk in 1..nblocks {
        pg_sys::vacuum_delay_point();
        // The metapage first (lock order): the insert target cannot change
        // while it is held.
        let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_SHARE);
        let target = meta_of(&name, mb.page()).insert_target;
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_EXCLUSIVE);
        let page = b.page();
        if page_flags(page) != CLIP_FLAG {
            continue;
        }
        let mut gone: Vec<pg_sys::OffsetNumber> = Vec::new();
        let mut total = 0;
        for (off, bytes) in scan::page_items(page) {
            total += 1;
            let Some(e) = ClipEntry::decode(bytes) else {
                corrupt(&name, format!("block {blk}, item {off} is not a clip entry"));
            };
            let t = (e.block, e.offset);
            if merged.contains(&t) {
                gone.push(off);
            } else if is_dead(dead, t) {
                gone.push(off);
                if e.part == 0 {
                    removed += 1;
                }
            }
        }
        let empty = gone.len() == total && blk != target;
        if !gone.is_empty() || empty {
            let mut w = PageWriter::start(index);
            let p = w.register(b, empty);
            if empty {
                init_page(p, DELETED_FLAG);
            } else {
                pg_sys::PageIndexMultiDelete(p, gone.as_mut_ptr(), gone.len() as i32);
            }
            w.finish();
            if empty {
                pg_sys::RecordFreeIndexPage(index, blk);
            }
        }
        drop(mb);
    }
    removed
}

/// Reserves the next generation number (logged, so that pages of a merge
/// a crash interrupts never share a number with a later generation's).
unsafe fn start_generation(index: pg_sys::Relation) -> u32 {
    let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
    let mut m = meta_of(&rel_name(index), mb.page());
    m.last_generation = m.last_generation.max(m.generation) + 1;
    let mut w = PageWriter::start(index);
    let p = w.register(mb, false);
    write_meta(p, &m);
    w.finish();
    m.last_generation
}

/// Whether a page is one of the given generation's.
unsafe fn is_generation_page(page: pg_sys::Page, generation: u32) -> bool {
    matches!(page_flags(page), TREE_FLAG | POSTING_FLAG | DIRECTORY_FLAG) && (*opaque(page)).generation == generation
}

fn new_stats(stats: *mut pg_sys::IndexBulkDeleteResult) -> *mut pg_sys::IndexBulkDeleteResult {
    if stats.is_null() {
        unsafe {
            pg_sys::palloc0(std::mem::size_of::<pg_sys::IndexBulkDeleteResult>()) as *mut pg_sys::IndexBulkDeleteResult
        }
    } else {
        stats
    }
}

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn ambulkdelete(
    info: *mut pg_sys::IndexVacuumInfo,
    stats: *mut pg_sys::IndexBulkDeleteResult,
    callback: pg_sys::IndexBulkDeleteCallback,
    callback_state: *mut std::ffi::c_void,
) -> *mut pg_sys::IndexBulkDeleteResult {
    let stats = new_stats(stats);
    let index = (*info).index;
    let Some(callback) = callback else { return stats };
    let m = merge(index, Some((callback, callback_state)), false);
    (*stats).tuples_removed += m.removed as f64;
    (*stats).num_index_tuples = (m.clips + m.pending) as f64;
    (*stats).num_pages = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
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
    let stats = new_stats(stats);
    let m = merge(index, None, true);
    compact(index);
    let free = free_leftovers(index);
    pg_sys::IndexFreeSpaceMapVacuum(index);
    (*stats).num_index_tuples = (m.clips + m.pending) as f64;
    (*stats).num_pages = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    (*stats).pages_free = free as u32;
    stats
}

/// Frees what a crash can leave: pages of a generation the metapage does not
/// name (written by a merge or build that did not finish) and pages
/// extended but never written; and records every free page in the
/// free-space map. Only VACUUM writes generations, and it runs alone, so
/// no such page is in use. Returns the number of free pages.
unsafe fn free_leftovers(index: pg_sys::Relation) -> usize {
    let current = read_meta(index).generation;
    let leftover = |page: pg_sys::Page| -> bool {
        match page_flags(page) {
            TREE_FLAG | POSTING_FLAG | DIRECTORY_FLAG => (*opaque(page)).generation != current,
            _ => pg_sys::PageIsNew(page),
        }
    };
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut stale = Vec::new();
    let mut free = 0;
    for blk in 1..nblocks {
        pg_sys::vacuum_delay_point();
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
        if page_flags(b.page()) == DELETED_FLAG {
            pg_sys::RecordFreeIndexPage(index, blk);
            free += 1;
        } else if leftover(b.page()) {
            stale.push(blk);
        }
    }
    free_pages(index, &stale, leftover);
    free + stale.len()
}

/// Gives back the space of a merge: when the generation could be written
/// again entirely into free pages below it (as after the first merge, which
/// writes the new generation past the old one), rewrites it there, frees
/// its old pages, and truncates the free pages at the end of the index —
/// when no other session has the index open (a conditional exclusive lock;
/// otherwise the free pages stay for reuse).
unsafe fn compact(index: pg_sys::Relation) {
    let name = rel_name(index);
    let meta = read_meta(index);
    if meta.generation == 0 {
        return;
    }
    let g = read_generation(index, &meta).unwrap_or_else(|e| corrupt(&name, e));
    let lowest = g.blocks.iter().copied().min().unwrap_or(INVALID_BLOCK);
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut free_below = Vec::new();
    for blk in 1..lowest.min(nblocks) {
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
        if page_flags(b.page()) == DELETED_FLAG {
            free_below.push(blk);
        }
    }
    if free_below.len() >= g.blocks.len() {
        // The same clips give the same pages, so they fit.
        let clips: Vec<GenerationClip> = g
            .clips
            .iter()
            .enumerate()
            .map(|(k, c)| GenerationClip {
                tid: tid_number(c.tid.0, c.tid.1),
                key: c.key,
                leaves: g.leaves(k),
            })
            .collect();
        let number = start_generation(index);
        let heads = write_generation(index, &g.tree, number, &clips, free_below);
        let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
        let mut m = meta_of(&name, mb.page());
        heads.apply(&mut m, &g.tree, false);
        let mut w = PageWriter::start(index);
        let p = w.register(mb, false);
        write_meta(p, &m);
        w.finish();
        wait_for_searches(index);
        let old = g.number;
        free_pages(index, &g.blocks, |page| is_generation_page(page, old));
    }
    truncate_free_tail(index);
}

/// Truncates the free pages at the end of the index, if no other session
/// has it open.
unsafe fn truncate_free_tail(index: pg_sys::Relation) {
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let last_free = |blk: u32| {
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
        page_flags(b.page()) == DELETED_FLAG
    };
    if nblocks <= 1 || !last_free(nblocks - 1) {
        return;
    }
    if !pg_sys::ConditionalLockRelation(index, pg_sys::AccessExclusiveLock as i32) {
        return;
    }
    // Under the lock no one else reads or writes the index.
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let mut keep = nblocks;
    while keep > 1 && last_free(keep - 1) {
        keep -= 1;
    }
    if keep < nblocks {
        pg_sys::RelationTruncate(index, keep);
    }
    pg_sys::UnlockRelation(index, pg_sys::AccessExclusiveLock as i32);
}
