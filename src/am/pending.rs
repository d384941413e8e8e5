//! The pending list: clip entries that inserts (and a build without a
//! tree) append, that searches read, and that `VACUUM` merges and sweeps.
//!
//! Its pages form one chain, newest first: the metapage's `insert_target`
//! is the first page (the one inserts go to), and each page's `next` is
//! the page that was the target before it. A page joins the chain only at
//! its head (with the metapage, in one WAL record) and leaves it only when
//! `VACUUM` frees it, never the head (its predecessor relinked past it in
//! the same WAL record). Everyone walks the chain in order, holding the
//! lock on a page until the next one is locked (from the metapage on), so
//! no one follows a link to a page freed meanwhile, and locks are always
//! taken in chain order.

use std::collections::HashSet;

use pgmotion_core::index::{group_clips, ClipEntry, HeapTid, PendingClip};
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::heap::rel_name;
use super::meta::{meta_of, write_meta};
use super::page::{
    corrupt, nblocks, new_page, Exclusive, Locked, PageKind, PageRef, PageWriter, Share, INVALID_BLOCK, META_BLOCK,
};
use crate::pose::raise;

/// Appends one entry to the pending list: to the insert-target page, or to
/// a new one (a free page, else a new block) when it is full. One WAL record
/// over one pending page (plus the metapage when a page is added), so an
/// insert never waits on more than one pending page and never holds two.
///
/// # Safety
/// `index` must be an open vocabtree index relation; the caller holds no
/// page lock of it.
pub unsafe fn append_entry(index: pg_sys::Relation, bytes: &[u8]) {
    let name = rel_name(index);
    loop {
        let target = meta_of(&name, Locked::<Share>::read(index, META_BLOCK).page()).insert_target;
        if target != INVALID_BLOCK {
            let b = Locked::<Exclusive>::read(index, target);
            let page = b.page();
            if page.kind() == Some(PageKind::Pending) && page.fits(bytes.len()) {
                let mut w = PageWriter::start(index);
                let s = w.register(b, false);
                if !w.page(s).add_item(bytes) {
                    raise(
                        PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
                        "vocabtree: could not add an entry to a pending page",
                    );
                }
                w.finish();
                return;
            }
        }
        // The target is full (or there is none): add a page, under the
        // metapage's lock so that concurrent inserters add only one.
        let mb = Locked::<Exclusive>::read(index, META_BLOCK);
        let mut meta = meta_of(&name, mb.page());
        if meta.insert_target != target {
            continue; // someone else added a page meanwhile: try it
        }
        let nb = new_page(index);
        let blk = nb.block();
        let mut w = PageWriter::start(index);
        let ms = w.register(mb, false);
        let ns = w.register_new(nb, PageKind::Pending);
        // The new head of the chain: the old target follows it.
        w.page(ns).set_next(meta.insert_target);
        if !w.page(ns).add_item(bytes) {
            raise(
                PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
                "vocabtree: clip entry does not fit a page",
            );
        }
        meta.insert_target = blk;
        write_meta(&mut w.page(ms), &meta);
        w.finish();
        return;
    }
}

/// Decodes every item of a pending page.
pub fn page_entries(name: &str, blk: u32, page: PageRef) -> Vec<ClipEntry> {
    page.items()
        .map(|(off, bytes)| match ClipEntry::decode(bytes) {
            Some(e) => e,
            None => corrupt(name, format!("block {blk}, item {off} is not a clip entry")),
        })
        .collect()
}

/// Calls `f(block, page)` for every page of the pending chain, in chain
/// order, each under a share lock held until the next page is locked (from
/// the metapage's, so the first page cannot be freed meanwhile either).
///
/// # Safety
/// `index` must be an open vocabtree index relation; the caller holds no
/// page lock of it.
pub unsafe fn for_each_pending_page(index: pg_sys::Relation, vacuum_delay: bool, mut f: impl FnMut(u32, PageRef)) {
    let name = rel_name(index);
    let mut held = Locked::<Share>::read(index, META_BLOCK);
    let mut blk = meta_of(&name, held.page()).insert_target;
    let limit = nblocks(index);
    let mut seen = 0u32;
    while blk != INVALID_BLOCK {
        seen += 1;
        if blk >= limit || seen > limit {
            corrupt(&name, format!("the pending chain is broken at block {blk}"));
        }
        if vacuum_delay {
            pg_sys::vacuum_delay_point();
        }
        let b = Locked::<Share>::read(index, blk);
        held = b; // the previous page's lock goes now
        let page = held.page();
        if page.kind() != Some(PageKind::Pending) {
            corrupt(
                &name,
                format!("block {blk} is on the pending chain but is a {} page", kind_name(page)),
            );
        }
        f(blk, page);
        blk = page.next();
    }
}

/// A page's kind for a message.
fn kind_name(page: PageRef) -> String {
    page.kind()
        .map_or_else(|| format!("kind-{}", page.raw_kind()), |k| k.name().to_string())
}

/// Every pending page's entries, grouped into clips.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn pending_clips(index: pg_sys::Relation, vacuum_delay: bool) -> Vec<PendingClip> {
    let name = rel_name(index);
    let mut entries = Vec::new();
    for_each_pending_page(index, vacuum_delay, |blk, page| {
        entries.extend(page_entries(&name, blk, page))
    });
    group_clips(entries.into_iter())
}

/// Removes from every pending page the entries of merged clips and of dead
/// ones, and frees a page left empty unless it is the first of the chain
/// (the insert target, or a page that was when the sweep began): walking
/// the chain from the metapage, each page locked exclusively while its
/// predecessor still is, so that an emptied page is unlinked (its
/// predecessor's `next` set past it) and freed in one WAL record, and no
/// insert can slip in between; returns the dead clips removed.
///
/// # Safety
/// `index` must be an open vocabtree index relation; the caller holds no
/// page lock of it.
pub unsafe fn sweep_pending(
    index: pg_sys::Relation,
    merged: &HashSet<HeapTid>,
    mut is_dead: impl FnMut(HeapTid) -> bool,
) -> u64 {
    let name = rel_name(index);
    let mut removed = 0u64;
    let limit = nblocks(index);
    let mb = Locked::<Share>::read(index, META_BLOCK);
    let mut blk = meta_of(&name, mb.page()).insert_target;
    // The predecessor in the chain, locked (the metapage before the first).
    let mut prev: Option<Locked<Exclusive>> = None;
    let mut meta_lock = Some(mb);
    let mut seen = 0u32;
    while blk != INVALID_BLOCK {
        seen += 1;
        if blk >= limit || seen > limit {
            corrupt(&name, format!("the pending chain is broken at block {blk}"));
        }
        pg_sys::vacuum_delay_point();
        let b = Locked::<Exclusive>::read(index, blk);
        // The first page is locked: the metapage can go (adding a page
        // takes it; the first page stays on the chain, not freed).
        meta_lock = None;
        let page = b.page();
        if page.kind() != Some(PageKind::Pending) {
            corrupt(
                &name,
                format!("block {blk} is on the pending chain but is a {} page", kind_name(page)),
            );
        }
        let next = page.next();
        let mut gone: Vec<pg_sys::OffsetNumber> = Vec::new();
        let mut total = 0;
        for (off, bytes) in page.items() {
            total += 1;
            let Some(e) = ClipEntry::decode(bytes) else {
                corrupt(&name, format!("block {blk}, item {off} is not a clip entry"));
            };
            if merged.contains(&e.tid) {
                gone.push(off);
            } else if is_dead(e.tid) {
                gone.push(off);
                if e.part == 0 {
                    removed += 1;
                }
            }
        }
        match prev.take() {
            Some(p) if gone.len() == total => {
                // Emptied, and not the first: unlinked and freed.
                let mut w = PageWriter::start(index);
                let ps = w.register(p, false);
                w.register_new(b, PageKind::Deleted);
                w.page(ps).set_next(next);
                let p = w.finish_keeping(ps);
                pg_sys::RecordFreeIndexPage(index, blk);
                prev = Some(p);
            }
            p => {
                drop(p);
                if !gone.is_empty() {
                    let mut w = PageWriter::start(index);
                    let s = w.register(b, false);
                    w.page(s).delete_items(&mut gone);
                    prev = Some(w.finish_keeping(s));
                } else {
                    prev = Some(b);
                }
            }
        }
        blk = next;
    }
    drop(meta_lock);
    removed
}
