//! `ambulkdelete` and `amvacuumcleanup`: both merge the pending list into
//! a new generation.
//!
//! A merge ([`merge`]) reads the current generation and the pending
//! entries, drops the clips whose heap TID the bulk-delete callback reports
//! dead, descends the complete pending clips through the tree, and writes
//! the next generation (directory, posting lists, tree with N_i) to free
//! pages. One WAL record switches the metapage to it. Then it waits for the
//! searches that may still be reading the old generation (the reader
//! interlock, see `search::rank`), removes the merged and dead entries from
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

use pgmotion_core::index::{build_points, build_tree, plan_merge, HeapTid};
use pgrx::pg_sys;

use super::generation::{is_generation_page, read_generation, start_generation, switch_to, write_generation};
use super::heap::{item_pointer, rel_name};
use super::meta::read_meta;
use super::options;
use super::page::{blocks, corrupt, free_pages, nblocks, pages, Locked, PageKind, Share, INVALID_BLOCK};
use super::pending::{pending_clips, sweep_pending};
use super::reader::wait_for_searches;

type DeadCallback = (
    unsafe extern "C-unwind" fn(pg_sys::ItemPointer, *mut std::ffi::c_void) -> bool,
    *mut std::ffi::c_void,
);

/// Whether the bulk-delete callback reports this heap TID dead (every 1024
/// calls, a vacuum delay point).
///
/// # Safety
/// The callback and its state must be those `ambulkdelete` was given.
unsafe fn is_dead(dead: Option<DeadCallback>, calls: &mut u64, tid: HeapTid) -> bool {
    if (*calls).is_multiple_of(1024) {
        pg_sys::vacuum_delay_point();
    }
    *calls += 1;
    match dead {
        Some((f, state)) => {
            let mut t = item_pointer(tid);
            f(&mut t, state)
        }
        None => false,
    }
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
///
/// # Safety
/// `index` must be an open vocabtree index relation (VACUUM's).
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
    let pending = pending_clips(index, true);
    let mut calls = 0u64;
    let mut plan = plan_merge(old.as_ref(), &pending, |t| is_dead(dead, &mut calls, t));
    let mut result = Merged::default();
    // An index on a named vocabulary whose tree is not stored (an unlogged
    // index after a crash) takes the vocabulary's, never one of its own.
    let mut named = if old.is_none() {
        crate::vocabulary::index_tree(index)
    } else {
        None
    };
    let tree = match &old {
        Some(g) => Some((g.tree.clone(), false)),
        None if named.is_some() => named.take().map(|t| (std::rc::Rc::new(t), true)),
        None if build && !plan.incoming.is_empty() => {
            let points = build_points(
                plan.incoming.iter().map(|&k| pending[k].units.as_slice()),
                opts.build_clips.max(0) as usize,
            );
            let (fits, need) = options::clustering_fits(points.len(), opts.max_points);
            if !fits {
                // Not an ERROR: an autovacuum would fail on it forever. The
                // index goes on without a stored tree until the setting allows.
                pgrx::warning!(
                    "{}; the tree is not built",
                    options::clustering_too_large(&name, points.len(), opts.max_points, need)
                );
            }
            (fits && !points.is_empty()).then(|| (std::rc::Rc::new(build_tree(points, &opts.tree_params())), true))
        }
        None => None,
    };
    let mut switched = false;
    if let Some((tree, new_tree)) = &tree {
        if plan.old_dead > 0 || !plan.incoming.is_empty() {
            plan.add_incoming(tree, &pending);
            let number = start_generation(index);
            let heads = write_generation(index, tree, number, &plan.kept, Vec::new());
            switch_to(index, &heads, tree, *new_tree);
            switched = true;
            result.removed += plan.old_dead;
        }
    }
    result.clips = if switched {
        plan.kept.len() as u64
    } else {
        old.as_ref().map_or(0, |g| g.clips.len() as u64)
    };
    result.pending = plan.unfinished + if switched { 0 } else { plan.incoming.len() as u64 };
    if switched {
        // Searches that read the old generation would miss what is merged
        // from the pending pages: wait for them first. (Leftovers of a merge
        // that did not finish are in the current generation already.)
        wait_for_searches(index);
    }
    // Pending pages: remove merged and dead entries; free emptied pages.
    let removed_pending = sweep_pending(index, &plan.merged, |t| is_dead(dead, &mut calls, t));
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
    (*stats).num_pages = nblocks(index);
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
    (*stats).num_pages = nblocks(index);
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
    let leftover = |page: super::page::PageRef| -> bool {
        match page.kind() {
            Some(k) if k.in_generation() => page.generation() != current,
            _ => page.is_new(),
        }
    };
    let mut stale = Vec::new();
    let mut free = 0;
    for (blk, b) in pages::<Share>(index, true) {
        if b.page().kind() == Some(PageKind::Deleted) {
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
///
/// # Safety
/// `index` must be an open vocabtree index relation (VACUUM's).
unsafe fn compact(index: pg_sys::Relation) {
    let name = rel_name(index);
    let meta = read_meta(index);
    if meta.generation == 0 {
        return;
    }
    let g = read_generation(index, &meta).unwrap_or_else(|e| corrupt(&name, e));
    let lowest = g.blocks.iter().copied().min().unwrap_or(INVALID_BLOCK);
    let free_below: Vec<u32> = blocks(index, false)
        .take_while(|&blk| blk < lowest)
        .filter(|&blk| Locked::<Share>::read(index, blk).page().kind() == Some(PageKind::Deleted))
        .collect();
    if free_below.len() >= g.blocks.len() {
        // The same clips give the same pages, so they fit.
        let clips: Vec<_> = (0..g.clips.len()).map(|k| g.clip(k)).collect();
        let number = start_generation(index);
        let heads = write_generation(index, &g.tree, number, &clips, free_below);
        switch_to(index, &heads, &g.tree, false);
        wait_for_searches(index);
        let old = g.number;
        free_pages(index, &g.blocks, |page| is_generation_page(page, old));
    }
    truncate_free_tail(index);
}

/// Truncates the free pages at the end of the index, if no other session
/// has it open.
///
/// # Safety
/// `index` must be an open vocabtree index relation (VACUUM's).
unsafe fn truncate_free_tail(index: pg_sys::Relation) {
    let last_free = |blk: u32| Locked::<Share>::read(index, blk).page().kind() == Some(PageKind::Deleted);
    let n = nblocks(index);
    if n <= 1 || !last_free(n - 1) {
        return;
    }
    if !pg_sys::ConditionalLockRelation(index, pg_sys::AccessExclusiveLock as i32) {
        return;
    }
    // Under the lock no one else reads or writes the index.
    let n = nblocks(index);
    let mut keep = n;
    while keep > 1 && last_free(keep - 1) {
        keep -= 1;
    }
    if keep < n {
        pg_sys::RelationTruncate(index, keep);
    }
    pg_sys::UnlockRelation(index, pg_sys::AccessExclusiveLock as i32);
}
