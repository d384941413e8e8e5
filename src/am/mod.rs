//! The `vocabtree` index access method.
//!
//! # Shape
//!
//! Shared layers, which the phases use and which never use a phase:
//!
//! * [`page`]: the typed page layer — buffers locked in a mode that is a
//!   type ([`page::Locked`]`<Share | Exclusive>`), page and item borrows
//!   that cannot outlive their lock ([`page::PageRef`]), [`page::PageKind`],
//!   the one writer of pages ([`page::PageWriter`], one GenericXLog record),
//!   chains ([`page::ChainWriter`]), page allocation and freeing, and the one
//!   pass over every page ([`page::blocks`], [`page::pages`]).
//! * [`meta`]: the metapage contents ([`meta::MetaData`]), reading them
//!   checked (an older format version asks for REINDEX), and the one
//!   read-modify-write ([`meta::update_meta`]).
//! * [`heap`]: the table side — primary key, fetching rows by TID and
//!   decoding their key, SQL names, row-level security, opening an index
//!   with its table, and the index a pose column is ordered through.
//! * [`generation`]: reading (checked) and writing a generation's chains.
//! * [`pending`]: the one append path of clip entries, reading them, and the
//!   sweep that removes merged and dead ones.
//! * [`reader`]: reading the whole index into memory with each backend's
//!   cache, and the reader interlock.
//! * [`ranking`]: every clip scored against a query and handed out best
//!   first in batches.
//!
//! What the pages hold — segment and entry codecs, varints, the tree's
//! bytes, posting lists and N_i, build points, merge planning, the combined
//! posting source — is the core's `pgmotion_core::index`, Postgres-free and
//! tested with `cargo test` (the decoders are also fuzz targets). Scores
//! are the core's (`FastScorer`, and `scoring::pair_score` for the oracle).
//!
//! Phases, one file each: [`handler`] (the `IndexAmRoutine` and the SQL that
//! declares the access method and its operator class), [`options`]
//! (reloptions), [`build`] (`ambuild`, `ambuildempty`), [`insert`]
//! (`aminsert`), [`search`] (`motion_similar`, `motion_score` and the
//! operator `<=>`), [`scan`] (the ordered index scan of `ORDER BY poses <=>
//! q`),
//! [`vacuum`] (`ambulkdelete`, `amvacuumcleanup`), [`cost`]
//! (`amcostestimate`) and [`check`] (`amvalidate` and `motion_index_check`).
//!
//! # Page layout
//!
//! Every page is a standard PostgreSQL page (`PageHeaderData`, line
//! pointers where it has items) whose 16-byte special space holds a
//! [`page::PageOpaque`]: the next block of the page's chain (`next`,
//! `InvalidBlockNumber` at the end), the generation number on the pages of
//! a generation, 4 reserved bytes, the [`page::PageKind`] (u16) and, in the
//! last two bytes, the magic [`page::PAGE_ID`] `0xB0C5` (where contrib/bloom,
//! pgvector and pg_filedump look for a page id). This is format version 4
//! ([`meta::VERSION`]); an index of an older version gives an ERROR that
//! says to REINDEX it.
//!
//! The index is one **generation** of posting lists, written whole by
//! `CREATE INDEX`/`REINDEX` and rewritten by `VACUUM`, plus a **pending
//! list** of clip entries that inserts append to (as GIN's fast update).
//! A generation's pages never change once written; `VACUUM` writes the next
//! generation to free pages, switches the metapage to it in one WAL record,
//! and then frees the old one.
//!
//! * **Block 0, the metapage** (kind `Meta`). Its contents (right after
//!   the page header, `pd_lower` just past them) are a [`meta::MetaData`]:
//!   magic, format version, the heap's primary-key column (attribute number
//!   and type), whether clips are segmented, the current `generation` (0
//!   while the index has no tree) with the heads of its five page chains
//!   and its number of clips, the highest generation number ever started, a
//!   `tree_version` that changes whenever a new tree is adopted, the build
//!   frames of the tree, the pending page inserts go to
//!   (`insert_target`), and the mask of the features the index keeps (the
//!   `features` option at build time; every pose is projected onto it
//!   before anything else sees it).
//! * **Tree pages** (kind `Tree`), a chain from `tree_head`: the
//!   vocabulary tree as one byte stream split over the pages' contents
//!   (`pd_lower` marks the end of each page's share, always a whole number of
//!   nodes), node after node in arena order, 32 bytes each, little-endian:
//!   exemplar pose (u64), parent (u32, `u32::MAX` for the root), first
//!   child (u32), number of children (u32), build frames (u32, saturated),
//!   **N_i** — the generation's clips with at least one frame through the
//!   node (u32) —, and for a leaf the first block of its posting list (u32,
//!   `InvalidBlockNumber` for an inner node or an empty leaf)
//!   (`pgmotion_core::index::tree`).
//! * **Posting pages** (kind `Posting`), a chain from `posting_head`: the
//!   posting list of every leaf, leaf after leaf in node order. Items are
//!   posting segments (`pgmotion_core::index::segment`): the leaf's node
//!   number, then (clip ordinal + 1 — the clip's place in the directory and
//!   the clip table —, frames of the clip that reach the leaf — runs, when
//!   segmented) pairs ascending, delta-coded varints. A long
//!   list spans several segments, each independently decodable; segments
//!   are cut to fill pages. The (node, m_i) counts of inner nodes are the
//!   sums over their leaves, so only leaves store postings.
//! * **Directory pages** (kind `Directory`), a chain from
//!   `directory_head`: the per-clip data, one (heap TID, primary key) pair
//!   per clip of the generation, ascending by TID, in segments of the same
//!   form (tag `u32::MAX`, keys as zigzag deltas).
//! * **Clip table pages** (kind `Clips`), a chain from `clips_head`: one
//!   24-byte record per clip, in directory order, 339 to a page (so clip k
//!   is record k mod 339 of the chain's page k / 339): heap TID (u64),
//!   primary key (i64), the block (u32) and byte offset (u16) where the
//!   clip's forward record starts, 2 zero bytes
//!   (`pgmotion_core::index::clips`).
//! * **Forward pages** (kind `Forward`), a chain from `forward_head`: the
//!   forward records as one byte stream over the pages' whole contents (a
//!   record may go on at the start of the next page): per clip, the number
//!   of leaves it reaches, then (leaf as a delta, frames) pairs, varints —
//!   the transpose of the posting lists, so that a search scores one clip
//!   by reading its record alone ([`view`]).
//! * **Pending pages** (kind `Pending`): items are clip entries
//!   (`pgmotion_core::index::entry`), one per row inserted since the
//!   generation was written (or several *parts* for a clip with very many
//!   distinct poses): the heap TID, the primary key, the part number and
//!   count, and the clip's units — its distinct poses in ascending order,
//!   each with the frames (or runs) it counts in scoring and how many times
//!   the build-frame sampling picks it (the core's `sample_build_segments`
//!   under the index's sampling options: an index created on an empty table
//!   builds its first tree from these) — as varints, poses delta-coded. A
//!   search descends them through the tree; `VACUUM` merges them into the
//!   next generation. The pending pages form one chain, newest first: the
//!   metapage's `insert_target` is its head and each page's `next` the page
//!   that was the target before it, so a search reads the pending pages
//!   without a pass over the whole index ([`pending`]).
//! * **Deleted pages** (kind `Deleted`): free, recorded in the free-space
//!   map, reused before the index grows.
//!
//! Statistics: N_i on the tree pages are those of the generation (checked
//! against its posting lists whenever it is read); a search adds the pending
//! clips, so N and N_i are always those of the entries present, and after
//! `VACUUM` exactly those of the table's rows.
//!
//! # WAL and locking
//!
//! Every change to a page goes through a [`page::PageWriter`], the one guard
//! type that starts a GenericXLog record, hands out the registered pages,
//! and finishes the record (or aborts it when dropped unfinished, e.g. when
//! an error unwinds). Buffers are locked exclusively before they are
//! registered and released after the record is finished. Lock order: the
//! metapage before any other page; pending pages in chain order (readers
//! and `VACUUM`'s sweep hold a page until the next is locked; inserts hold
//! one pending page at a time).
//!
//! Readers take share locks one page at a time (on the pending chain, a
//! page until the next one is locked). A search for the best few clips
//! reads only the tree, the posting lists of the query's most selective
//! leaves and the records of the clips they name, in place ([`view`],
//! which gives up when a page turns out not to be the generation's, and
//! the search goes on as below). A search that reads the index whole
//! reads the metapage, then the generation it names (checking every page's kind and generation
//! number), then the pending pages, then the metapage again, and starts over
//! when the generation changed meanwhile (on a standby, where replay does
//! not wait for readers). A clip can briefly be both in the generation and
//! pending (between `VACUUM`'s switch and its removal of the merged
//! entries): readers count it once. On a primary, `VACUUM` waits for the
//! searches that may still read the old generation before it removes merged
//! entries or frees pages (the reader interlock, see [`search::rank`]).

pub mod build;
pub mod check;
pub mod cost;
pub mod enhanced;
mod feature_tests;
pub mod generation;
pub mod handler;
pub mod heap;
pub mod insert;
pub mod locate;
pub mod meta;
pub mod options;
mod oracle_tests;
pub mod page;
pub mod partitions;
pub mod pending;
pub mod ranking;
pub mod reader;
pub mod scan;
pub mod search;
pub mod shards;
pub mod statistics;
pub mod vacuum;
pub mod view;

use pgrx::PgSqlErrorCode;

/// The error of a clip with more distinct poses than an entry's parts hold.
fn too_many_parts() -> ! {
    crate::pose::raise(
        PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
        "vocabtree: clip has too many distinct poses",
    )
}

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgrx::prelude::*;

    use super::meta::{meta_of, write_meta, VERSION};
    use super::page::{Exclusive, Locked, PageWriter, META_BLOCK};

    /// Sets the metapage's format version of an index.
    fn set_version(index: &str, version: u32) {
        let oid = Spi::get_one::<pg_sys::Oid>(&format!("SELECT '{index}'::regclass::oid"))
            .unwrap()
            .unwrap();
        unsafe {
            let rel = pg_sys::index_open(oid, pg_sys::RowExclusiveLock as i32);
            let b = Locked::<Exclusive>::read(rel, META_BLOCK);
            let mut m = meta_of(index, b.page());
            m.version = version;
            let mut w = PageWriter::start(rel);
            let s = w.register(b, false);
            write_meta(&mut w.page(s), &m);
            w.finish();
            pg_sys::index_close(rel, pg_sys::RowExclusiveLock as i32);
        }
    }

    fn old_format_index() {
        Spi::run(
            "CREATE TABLE old_fmt (id int PRIMARY KEY, poses pose[]);
             INSERT INTO old_fmt SELECT g, ARRAY[(g % 7)::bigint::bit(39)::pose, (g % 5)::bigint::bit(39)::pose]
               FROM generate_series(1, 50) g;
             CREATE INDEX old_fmt_idx ON old_fmt USING vocabtree (poses);",
        )
        .unwrap();
        assert_eq!(VERSION, 4);
        set_version("old_fmt_idx", 3);
    }

    /// An index of format version 3 (posting lists by heap TID, no clip
    /// table) is refused with an ERROR naming REINDEX, by a
    /// search, an insert and VACUUM's merge; REINDEX makes it usable again.
    #[pg_test(error = "vocabtree index \"old_fmt_idx\" has format version 3, this pgmotion reads 4: REINDEX it")]
    fn old_format_search_asks_for_reindex() {
        old_format_index();
        Spi::run("SELECT * FROM motion_similar(1::bigint, 'old_fmt_idx'::regclass)").unwrap();
    }

    #[pg_test(error = "vocabtree index \"old_fmt_idx\" has format version 3, this pgmotion reads 4: REINDEX it")]
    fn old_format_insert_asks_for_reindex() {
        old_format_index();
        Spi::run("INSERT INTO old_fmt VALUES (1000, ARRAY[1::bigint::bit(39)::pose])").unwrap();
    }

    #[pg_test]
    fn old_format_reindex_repairs() {
        old_format_index();
        Spi::run("REINDEX INDEX old_fmt_idx").unwrap();
        let ok = Spi::get_one::<String>("SELECT motion_index_check('old_fmt_idx'::regclass)")
            .unwrap()
            .unwrap();
        assert!(ok.starts_with("ok: 50 clips"), "{ok}");
        let n = Spi::get_one::<i64>("SELECT count(*) FROM motion_similar(1::bigint, 'old_fmt_idx'::regclass)").unwrap();
        assert_eq!(n, Some(50));
    }
}
