//! `aminsert`: a row's clip entry goes to the pending list: the
//! insert-target pending page, or a new one (a free page, else a new
//! block) when it is full. Each part is one GenericXLog record over
//! one page (plus the metapage when a page is added), so an insert never
//! waits on more than one clip page and never holds two.

use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::build::{add_item, datum_poses, snapshot_any, KeyFetcher};
use super::*;
use crate::pose::raise;

#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn aminsert(
    index: pg_sys::Relation,
    values: *mut pg_sys::Datum,
    isnull: *mut bool,
    heap_tid: pg_sys::ItemPointer,
    heap: pg_sys::Relation,
    _check_unique: pg_sys::IndexUniqueCheck::Type,
    _index_unchanged: bool,
    _index_info: *mut pg_sys::IndexInfo,
) -> bool {
    if *isnull {
        return false;
    }
    let poses = datum_poses(*values, "vocabtree");
    let meta = read_meta(index);
    let key = {
        let mut f = KeyFetcher::new(heap, meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
        match f.key(&*heap_tid, snapshot_any()) {
            Some(k) => k,
            None => raise(
                PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
                "vocabtree: could not read the primary key of the row being indexed",
            ),
        }
    };
    for e in split_entry(
        &*heap_tid,
        key,
        aggregate_units(&poses, meta.segmentation != 0, &options::of(index).sampling()),
    ) {
        append_entry(index, &e.encode());
    }
    false
}

/// Appends one entry to the index.
pub unsafe fn append_entry(index: pg_sys::Relation, bytes: &[u8]) {
    loop {
        let target = read_meta(index).insert_target;
        if target != INVALID_BLOCK {
            let b = LockedBuffer::read(index, target, pg_sys::BUFFER_LOCK_EXCLUSIVE);
            let page = b.page();
            if page_flags(page) == CLIP_FLAG && pg_sys::PageGetFreeSpace(page) >= ((bytes.len() + 7) & !7) {
                let mut w = PageWriter::start(index);
                let p = w.register(b, false);
                if !add_item(p, bytes) {
                    raise(
                        PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
                        "vocabtree: could not add an entry to a clip page",
                    );
                }
                w.finish();
                return;
            }
        }
        // The target is full (or there is none): add a page, under the
        // metapage's lock so that concurrent inserters add only one.
        let mb = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_EXCLUSIVE);
        let mut meta = meta_of(&rel_name(index), mb.page());
        if meta.insert_target != target {
            continue; // someone else added a page meanwhile: try it
        }
        let nb = new_page(index);
        let blk = nb.block();
        let mut w = PageWriter::start(index);
        let mp = w.register(mb, false);
        let np = w.register(nb, true);
        init_page(np, CLIP_FLAG);
        if !add_item(np, bytes) {
            raise(
                PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
                "vocabtree: clip entry does not fit a page",
            );
        }
        meta.insert_target = blk;
        write_meta(mp, &meta);
        w.finish();
        return;
    }
}
