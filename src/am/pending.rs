//! The pending list: clip entries that inserts (and a build without a
//! tree) append, that searches read, and that `VACUUM` merges and sweeps.

use std::collections::HashSet;

use pgmotion_core::index::{group_clips, ClipEntry, HeapTid, PendingClip};
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::heap::rel_name;
use super::meta::{meta_of, write_meta};
use super::page::{
    blocks, corrupt, new_page, pages, Exclusive, Locked, PageKind, PageRef, PageWriter, Share, INVALID_BLOCK,
    META_BLOCK,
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

/// Every pending page's entries, grouped into clips.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn pending_clips(index: pg_sys::Relation, vacuum_delay: bool) -> Vec<PendingClip> {
    let name = rel_name(index);
    let mut entries = Vec::new();
    for (blk, b) in pages::<Share>(index, vacuum_delay) {
        if b.page().kind() == Some(PageKind::Pending) {
            entries.extend(page_entries(&name, blk, b.page()));
        }
    }
    group_clips(entries.into_iter())
}

/// Removes from every pending page the entries of merged clips and of dead
/// ones, and frees a page left empty unless it is the insert target (in
/// the same WAL record, under the page's lock, so that no insert can slip
/// in between); returns the dead clips removed.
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
    for blk in blocks(index, true) {
        // The metapage first (lock order): the insert target cannot change
        // while it is held.
        let mb = Locked::<Share>::read(index, META_BLOCK);
        let target = meta_of(&name, mb.page()).insert_target;
        let b = Locked::<Exclusive>::read(index, blk);
        let page = b.page();
        if page.kind() != Some(PageKind::Pending) {
            continue;
        }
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
        let empty = gone.len() == total && blk != target;
        if !gone.is_empty() || empty {
            let mut w = PageWriter::start(index);
            if empty {
                w.register_new(b, PageKind::Deleted);
            } else {
                let s = w.register(b, false);
                w.page(s).delete_items(&mut gone);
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
