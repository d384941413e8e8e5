//! `amvalidate`, and `motion_index_check(index)`: an amcheck-style
//! verification of a vocabtree index.
//!
//! `motion_index_check` verifies, raising an error at the first problem:
//! * the metapage (magic, version, key column still the table's primary key);
//! * the generation the metapage names: its chains hold pages of its kind
//!   and number only, the tree decodes and is well formed (parents precede
//!   children, children ranges in bounds, one root at node 0), the
//!   directory's TIDs ascend, every posting list belongs to a leaf, ascends
//!   by TID, starts on the block its leaf names and lists only clips of
//!   the directory, and N_i on the tree pages is the number of clips whose
//!   postings reach the node;
//! * every page is a known kind; pages of the current generation are on its
//!   chains (pages of another generation are leftovers of an interrupted
//!   merge, counted, and freed by VACUUM); every pending page is on the
//!   pending chain from the metapage, and every pending item is a
//!   well-formed entry;
//! * every clip points into the table: a TID inside the heap whose tuple
//!   (any version, following HOT) has the clip's key and exactly the clip's
//!   counts, recomputed from the row's poses (leaf counts for a clip of the
//!   generation, units for a pending one); clips whose tuple is gone are
//!   dead ones that VACUUM removes, and are counted, not errors;
//! * every pending entry has all its parts; no two live clips share a key;
//! * the statistics agree: N is the number of clips, N_i of each node the
//!   number of clips with m_i > 0, and each inner node's m_i is the sum of
//!   its children's;
//! * every row the caller's snapshot sees with non-NULL poses (and, for a
//!   partial index, satisfying its predicate) has a clip.
//!
//! It reports on every clip of the index, so only the table's owner (or a
//! superuser) may run it, and only when row-level security hides no row
//! from that role (the owner under `FORCE ROW LEVEL SECURITY` is refused):
//! anyone else gets a permission ERROR.
//!
//! Like `bt_index_parent_check`, it holds a ShareLock on the table while it
//! runs, so that writers (and VACUUM) wait and the pages, the statistics and
//! the rows it compares are one state; readers are not blocked. (Only the
//! owner can take it this way, who could lock the table anyway.) On a
//! standby (where recovery allows no ShareLock) it runs without it: check
//! there when replay has caught up. It returns a
//! one-line summary.

use std::collections::{HashMap, HashSet};

use pgmotion_core::index::{aggregate_units, group_clips, leaf_counts, ClipRef, HeapTid, Unit};
use pgmotion_core::scoring::{ClipId, PostingSource};
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::generation::read_generation;
use super::heap::{datum_poses, open_target, rel_name, snapshot_any, sql_names, KeyFetcher};
use super::meta::read_meta;
use super::options;
use super::page::{corrupt, nblocks, pages, PageKind, Share, INVALID_BLOCK};
use super::pending::page_entries;
use super::reader::read_contents;
use crate::pose::raise;

/// `amvalidate`: the operator class must be for `pose[]` (its one member is
/// the ordering operator `<=>`, declared with the access method).
#[pgrx::pg_guard]
pub unsafe extern "C-unwind" fn amvalidate(opclass: pg_sys::Oid) -> bool {
    let tup = pg_sys::SearchSysCache1(pg_sys::SysCacheIdentifier::CLAOID as i32, pg_sys::Datum::from(opclass));
    if tup.is_null() {
        return false;
    }
    let form = pg_sys::GETSTRUCT(tup) as *mut pg_sys::FormData_pg_opclass;
    let intype = (*form).opcintype;
    pg_sys::ReleaseSysCache(tup);
    let pose_array = pg_sys::get_array_type(crate::pose::pose_type_oid());
    if intype != pose_array {
        pgrx::warning!("vocabtree operator classes must be for pose[]");
        return false;
    }
    true
}

/// The caller must own the table and see all of its rows (see the module
/// documentation).
///
/// # Safety
/// `heap` must be open.
unsafe fn check_privileges(heap: pg_sys::Relation) {
    let table = rel_name(heap);
    if !pg_sys::pg_class_ownercheck((*heap).rd_id, pg_sys::GetUserId()) {
        raise(
            PgSqlErrorCode::ERRCODE_INSUFFICIENT_PRIVILEGE,
            format!("motion_index_check: must be owner of table {table}"),
        );
    }
    if pg_sys::check_enable_rls((*heap).rd_id, pg_sys::InvalidOid, false)
        == pg_sys::CheckEnableRlsResult::RLS_ENABLED as i32
    {
        raise(
            PgSqlErrorCode::ERRCODE_INSUFFICIENT_PRIVILEGE,
            format!(
                "motion_index_check: row-level security applies to table {table} for this role; run it as a role that sees every row (a superuser, a role with BYPASSRLS, or the owner without FORCE ROW LEVEL SECURITY)"
            ),
        );
    }
}

/// A partial index's predicate as ` AND (...)` for a query on its table
/// (empty for a full index).
///
/// # Safety
/// `index` must be open.
unsafe fn index_predicate(index: pg_sys::Relation) -> String {
    // A read-only SPI query (pgrx's get_one_with_args marks the
    // transaction mutable, which assigns an XID: an ERROR on a standby).
    let pred: Option<String> = Spi::connect(|c| {
        c.select(
            "SELECT pg_catalog.pg_get_expr(indpred, indrelid) FROM pg_catalog.pg_index \
             WHERE indexrelid OPERATOR(pg_catalog.=) $1",
            Some(1),
            &[(*index).rd_id.into()],
        )?
        .first()
        .get_one::<String>()
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    pred.map_or_else(String::new, |p| format!(" AND ({p})"))
}

fn fail(name: &str, what: impl std::fmt::Display) -> ! {
    corrupt(name, what)
}

/// Verifies a vocabtree index; see the module documentation.
#[pg_extern(volatile, strict)]
fn motion_index_check(index: pgrx::PgRelation) -> String {
    let t = open_target(Some(index.oid()), None, "motion_index_check");
    unsafe {
        check_privileges(t.heap);
        // A standby takes no ShareLock (recovery allows only AccessShareLock);
        // its only writer is WAL replay.
        if !pg_sys::RecoveryInProgress() {
            pg_sys::LockRelationOid((*t.heap).rd_id, pg_sys::ShareLock as i32);
        }
        let name = rel_name(t.index);
        let meta = read_meta(t.index);
        // (open_target checked that the primary key is the index's.)
        let pk_type = meta.pk_type();
        let nblocks = nblocks(t.index);
        let generation = if meta.generation > 0 {
            let g = read_generation(t.index, &meta).unwrap_or_else(|e| fail(&name, e));
            let tree = &g.tree;
            if tree.nodes.iter().filter(|n| n.parent == u32::MAX).count() != 1 || tree.nodes[0].parent != u32::MAX {
                fail(&name, "the tree does not have exactly one root, at node 0");
            }
            Some(g)
        } else {
            None
        };
        if meta.insert_target != INVALID_BLOCK && meta.insert_target >= nblocks {
            fail(
                &name,
                format!(
                    "insert target block {} is past the end ({nblocks} blocks)",
                    meta.insert_target
                ),
            );
        }
        // Pages and entries.
        let chains: HashSet<u32> = generation.iter().flat_map(|g| g.blocks.iter().copied()).collect();
        let mut entries = Vec::new();
        let mut leftover_pages = 0;
        let mut pending_pages = HashSet::new();
        for (blk, b) in pages::<Share>(t.index, false) {
            let page = b.page();
            match page.kind() {
                Some(kind) if kind.in_generation() => {
                    let g = page.generation();
                    if g == meta.generation && !chains.contains(&blk) {
                        fail(
                            &name,
                            format!("block {blk} belongs to generation {g} but is on none of its chains"),
                        );
                    }
                    if g != meta.generation {
                        leftover_pages += 1;
                    }
                }
                Some(PageKind::Pending) => {
                    pending_pages.insert(blk);
                    entries.extend(page_entries(&name, blk, page));
                }
                Some(PageKind::Deleted) => {}
                None if page.is_new() => leftover_pages += 1, // extended, never written (crash)
                _ => fail(&name, format!("block {blk} has page kind {}", page.raw_kind())),
            }
        }
        // Every pending page is on the pending chain (readers see only
        // those), and the chain holds only pending pages.
        let mut on_chain = HashSet::new();
        super::pending::for_each_pending_page(t.index, false, |blk, _| {
            on_chain.insert(blk);
        });
        if let Some(blk) = pending_pages.difference(&on_chain).min() {
            fail(&name, format!("pending block {blk} is not on the pending chain"));
        }
        let pending = group_clips(entries.into_iter());
        let opts = options::of(t.index);
        let sampling = opts.sampling();
        // Clips against the heap.
        let heap_blocks = pg_sys::RelationGetNumberOfBlocksInFork(t.heap, pg_sys::ForkNumber::MAIN_FORKNUM);
        let pose_att = t.pose_attnum();
        let mut fetcher = KeyFetcher::new(t.heap, meta.pk_attnum, pk_type);
        let mut dead = 0usize;
        let mut live_keys: HashMap<i64, HeapTid> = HashMap::new();
        // The row's units, None when the tuple is gone; checks TID and key.
        let mut row_units = |tid: HeapTid, key: i64| -> Option<Option<Vec<Unit>>> {
            if tid.block >= heap_blocks || tid.offset == 0 {
                fail(&name, format!("clip {key} points to {tid}, outside the table"));
            }
            let any = fetcher.fetch_slot(tid, snapshot_any())?;
            let any_key = fetcher.slot_key(any);
            // The poses are compared only for a row some transaction can
            // still see (committed, or inserted or deleted by one in
            // progress): the TOAST chunks of a row whose insert aborted, or
            // whose delete committed, may already be gone (the TOAST table
            // is vacuumed on its own), and detoasting them would fail with
            // "missing chunk number 0 for toast value". The key too is that
            // version's when there is one: a HOT chain's TID is its root's,
            // whose key may differ after a change of primary key.
            let mut dirty: pg_sys::SnapshotData = std::mem::zeroed();
            dirty.snapshot_type = pg_sys::SnapshotType::SNAPSHOT_DIRTY;
            let live = fetcher.fetch_slot(tid, &mut dirty);
            match live.map_or(any_key, |s| fetcher.slot_key(s)) {
                Some(k) if k == key => {}
                Some(k) => fail(&name, format!("clip {key} points to a row with key {k}")),
                None => fail(&name, format!("clip {key} points to a row with key NULL")),
            }
            let mut isnull = false;
            if pose_att <= 0 {
                return Some(None);
            }
            let Some(slot) = live else {
                return Some(None);
            };
            let d = pg_sys::slot_getattr(slot, pose_att as i32, &mut isnull);
            if isnull {
                fail(&name, format!("clip {key} points to a row without poses"));
            }
            Some(Some(aggregate_units(
                &datum_poses(d, "motion_index_check", meta.features()),
                meta.segmented(),
                &sampling,
            )))
        };
        let mut all: Vec<ClipRef> = Vec::new();
        if let Some(g) = &generation {
            for (k, c) in g.clips.iter().enumerate() {
                all.push(*c);
                match row_units(c.tid, c.key) {
                    None => dead += 1,
                    Some(Some(units)) if leaf_counts(&g.tree, &units) != g.leaves(k) => {
                        fail(&name, format!("clip {}'s postings do not match the row's poses", c.key))
                    }
                    Some(_) => {}
                }
            }
        }
        let mut merged_pending = 0;
        for c in &pending {
            if let Some(k) = generation.as_ref().and_then(|g| g.find(c.tid)) {
                if generation.as_ref().unwrap().clips[k].key != c.key {
                    fail(
                        &name,
                        format!(
                            "pending clip {} shares its TID with clip {} of the generation",
                            c.key,
                            generation.as_ref().unwrap().clips[k].key
                        ),
                    );
                }
                merged_pending += 1;
                continue;
            }
            all.push(ClipRef { tid: c.tid, key: c.key });
            match row_units(c.tid, c.key) {
                None => dead += 1,
                Some(Some(units)) if units != c.units => fail(
                    &name,
                    format!("entry for clip {} does not match the row's poses", c.key),
                ),
                Some(_) => {}
            }
            if c.parts != c.nparts {
                fail(
                    &name,
                    format!("entry for clip {} has {} of its {} parts", c.key, c.parts, c.nparts),
                );
            }
        }
        // Visible rows: each has exactly one entry. A snapshot taken now,
        // under the lock, sees what the SQL below sees.
        let snapshot = pg_sys::RegisterSnapshot(pg_sys::GetTransactionSnapshot());
        for c in &all {
            if fetcher.key(c.tid, snapshot) == Some(c.key) {
                if let Some(other) = live_keys.insert(c.key, c.tid) {
                    fail(
                        &name,
                        format!("clip {} has two live entries, at {other} and {}", c.key, c.tid),
                    );
                }
            }
        }
        drop(fetcher);
        let (table, pk) = sql_names(t.heap, meta.pk_attnum);
        let (_, col) = sql_names(t.heap, pose_att.max(1));
        // The rows are read under the same snapshot (the caller's statement
        // snapshot may predate the lock).
        pg_sys::PushActiveSnapshot(snapshot);
        let predicate = index_predicate(t.index);
        let visible: Vec<i64> = Spi::connect(|s| {
            s.select(
                &format!("SELECT {pk}::bigint FROM {table} WHERE {col} IS NOT NULL{predicate}"),
                None,
                &[],
            )?
            .map(|r| r.get::<i64>(1).map(|v| v.unwrap_or(i64::MIN)))
            .collect::<Result<Vec<i64>, pgrx::spi::Error>>()
        })
        .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
        pg_sys::PopActiveSnapshot();
        pg_sys::UnregisterSnapshot(snapshot);
        let indexed: HashSet<i64> = live_keys.keys().copied().collect();
        if pose_att > 0 {
            for k in &visible {
                if !indexed.contains(k) {
                    fail(&name, format!("row with key {k} has poses but no entry"));
                }
            }
        }
        // Statistics.
        let contents = read_contents(t.index);
        if contents.clips != all {
            fail(&name, "the cached contents disagree with the pages");
        }
        let tree = &contents.tree;
        let mut node_clips = vec![0u64; tree.nodes.len()];
        for d in 0..all.len() as ClipId {
            let counts = contents.postings.counts(d);
            let by: HashMap<u32, u64> = counts.iter().copied().collect();
            for &(i, m) in counts {
                node_clips[i as usize] += 1;
                let n = &tree.nodes[i as usize];
                if !n.is_leaf() {
                    let sum: u64 = n.children().map(|ch| by.get(&ch).copied().unwrap_or(0)).sum();
                    if sum != m {
                        fail(
                            &name,
                            format!(
                                "clip {}: node {i} counts {m} frames but its children {sum}",
                                all[d as usize].key
                            ),
                        );
                    }
                }
            }
        }
        for (i, &n) in node_clips.iter().enumerate() {
            if contents.postings.node_clips(i as u32) != n {
                fail(
                    &name,
                    format!(
                        "node {i}: N_i is {} but {n} clips reach it",
                        contents.postings.node_clips(i as u32)
                    ),
                );
            }
        }
        if contents.postings.num_clips() != all.len() as u64 {
            fail(&name, "N disagrees with the number of clips");
        }
        let in_generation = generation.as_ref().map_or(0, |g| g.clips.len());
        format!(
            "ok: {} clips ({} live, {dead} dead awaiting VACUUM; {in_generation} in posting lists, {} pending{}), tree of {} nodes{}{}{}",
            all.len(),
            live_keys.len(),
            all.len() - in_generation,
            if merged_pending > 0 { format!(", {merged_pending} merged awaiting removal") } else { String::new() },
            tree.nodes.len(),
            if meta.features().is_whole_body() {
                String::new()
            } else {
                format!(", features {}", super::options::describe(meta.features()))
            },
            if leftover_pages > 0 { format!(", {leftover_pages} leftover pages awaiting VACUUM") } else { String::new() },
            if contents.provisional { " (provisional: built in memory until VACUUM stores one)" } else { "" }
        )
    }
}
