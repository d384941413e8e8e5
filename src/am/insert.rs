//! `aminsert`: a row's clip entry goes to the pending list
//! ([`super::pending::append_entry`]), part by part.

use pgmotion_core::index::{aggregate_units, split_entry};
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::heap::{datum_poses, heap_tid, snapshot_any, KeyFetcher};
use super::meta::read_meta;
use super::pending::append_entry;
use super::{options, too_many_parts};
use crate::pose::raise;

#[pgrx::pg_guard]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C-unwind" fn aminsert(
    index: pg_sys::Relation,
    values: *mut pg_sys::Datum,
    isnull: *mut bool,
    heap_tid_ptr: pg_sys::ItemPointer,
    heap: pg_sys::Relation,
    _check_unique: pg_sys::IndexUniqueCheck::Type,
    _index_unchanged: bool,
    _index_info: *mut pg_sys::IndexInfo,
) -> bool {
    if *isnull {
        return false;
    }
    let meta = read_meta(index);
    let poses = datum_poses(*values, "vocabtree", meta.features());
    super::build::check_primary_key(index, heap, &meta);
    let tid = heap_tid(&*heap_tid_ptr);
    let key = {
        let mut f = KeyFetcher::new(heap, meta.pk_attnum, meta.pk_type());
        match f.key(tid, snapshot_any()) {
            Some(k) => k,
            None => raise(
                PgSqlErrorCode::ERRCODE_INTERNAL_ERROR,
                "vocabtree: could not read the primary key of the row being indexed",
            ),
        }
    };
    let units = aggregate_units(&poses, meta.segmented(), &options::of(index).sampling());
    for e in split_entry(tid, key, units).unwrap_or_else(|_| too_many_parts()) {
        append_entry(index, &e.encode());
    }
    super::build::build_tree_when_ready(index, heap, &meta);
    false
}
