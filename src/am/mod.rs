//! The `vocabtree` index access method.
//!
//! One file per phase: [`handler`] (the `IndexAmRoutine` and the SQL that
//! declares the access method and its operator class), [`options`]
//! (reloptions), [`build`] (`ambuild`, `ambuildempty`), [`insert`]
//! (`aminsert`), [`scan`] (reading the index into memory and the search
//! functions `motion_similar` and `motion_score`), [`vacuum`]
//! (`ambulkdelete`, `amvacuumcleanup`), [`cost`] (`amcostestimate`) and
//! [`check`] (`amvalidate` and `motion_index_check`).
//!
//! # Page layout
//!
//! Every page is a standard PostgreSQL page (`PageHeaderData`, line
//! pointers where it has items) whose special space holds a
//! [`PageOpaque`]: the page kind (`flags`), the magic [`PAGE_ID`], the next
//! block of the page's chain (`next`, [`INVALID_BLOCK`] at the end) and, on
//! the pages of a generation, the generation's number.
//!
//! The index is one **generation** of posting lists, written whole by
//! `CREATE INDEX`/`REINDEX` and rewritten by `VACUUM`, plus a **pending
//! list** of clip entries that inserts append to (as GIN's fast update).
//! A generation's pages never change once written; `VACUUM` writes the next
//! generation to free pages, switches the metapage to it in one WAL record,
//! and then frees the old one.
//!
//! * **Block 0, the metapage** ([`META_FLAG`]). Its contents (right after
//!   the page header, `pd_lower` just past them) are a [`MetaData`]: magic,
//!   format [`VERSION`], the heap's primary-key column (attribute number and
//!   type), whether clips are segmented, the current `generation` (0 while
//!   the index has no tree) with the heads of its three page chains and its
//!   number of clips, the highest generation number ever started, a `tree_version` that changes whenever a new tree is
//!   adopted, the build frames of the tree, and the pending page inserts go
//!   to (`insert_target`).
//! * **Tree pages** ([`TREE_FLAG`]), a chain from `tree_head`: the
//!   vocabulary tree as one byte stream split over the pages' contents
//!   (`pd_lower` marks the end of each page's share, always a whole number of
//!   nodes), node after node in arena order, [`NODE_BYTES`] bytes each,
//!   little-endian: exemplar pose (u64), parent (u32, `u32::MAX` for the
//!   root), first child (u32), number of children (u32), build frames (u32,
//!   saturated), **N_i** — the generation's clips with at least one frame
//!   through the node (u32) —, and for a leaf the first block of its posting
//!   list (u32, [`INVALID_BLOCK`] for an inner node or an empty leaf).
//! * **Posting pages** ([`POSTING_FLAG`]), a chain from `posting_head`: the
//!   posting list of every leaf, leaf after leaf in node order. Items are
//!   posting segments ([`encode_segment`]): the leaf's node number, then
//!   (heap TID, frames of the clip that reach the leaf — runs, when
//!   segmented) pairs ascending by TID, delta-coded varints. A long list
//!   spans several segments, each independently decodable; segments are cut
//!   to fill pages. The (node, m_i) counts of inner nodes are the sums over
//!   their leaves, so only leaves store postings.
//! * **Directory pages** ([`DIRECTORY_FLAG`]), a chain from
//!   `directory_head`: the per-clip data, one (heap TID, primary key) pair
//!   per clip of the generation, ascending by TID, in segments of the same
//!   form (tag [`DIRECTORY_TAG`], keys as zigzag deltas).
//! * **Pending pages** ([`CLIP_FLAG`]): items are clip entries
//!   ([`ClipEntry`]), one per row inserted since the generation was written
//!   (or several *parts* for a clip with very many distinct poses): the heap
//!   TID, the primary key, the part number and count, and the clip's units —
//!   its distinct poses in ascending order, each with the frames (or runs)
//!   it counts in scoring and how many times the build-frame sampling picks
//!   it (the core's `sample_build_segments` under the index's sampling
//!   options: an index created on an empty table builds its first tree from
//!   these) — as varints, poses delta-coded. A search descends them through
//!   the tree; `VACUUM` merges them into the next generation.
//! * **Deleted pages** ([`DELETED_FLAG`]): free, recorded in the free-space
//!   map, reused before the index grows.
//!
//! Statistics: N_i on the tree pages are those of the generation (checked
//! against its posting lists whenever it is read); a search adds the pending
//! clips, so N and N_i are always those of the entries present, and after
//! `VACUUM` exactly those of the table's rows.
//!
//! # WAL and locking
//!
//! Every change to a page goes through a [`PageWriter`], the one guard type
//! that starts a GenericXLog record, hands out the registered pages, and
//! finishes the record (or aborts it when dropped unfinished, e.g. when an
//! error unwinds). Buffers are locked exclusively before they are
//! registered and released after the record is finished. Lock order: the
//! metapage before any other page; no one holds two pending pages at once.
//!
//! Readers take share locks one page at a time. A search reads the metapage,
//! then the generation it names (checking every page's kind and generation
//! number), then the pending pages, then the metapage again, and starts over
//! when the generation changed meanwhile (on a standby, where replay does
//! not wait for readers). A clip can briefly be both in the generation and
//! pending (between `VACUUM`'s switch and its removal of the merged
//! entries): readers count it once. On a primary, `VACUUM` waits for the
//! searches that may still read the old generation before it removes merged
//! entries or frees pages (the reader interlock, see [`scan::rank`]).

pub mod build;
pub mod check;
pub mod cost;
pub mod handler;
pub mod insert;
pub mod options;
mod oracle_tests;
pub mod scan;
pub mod vacuum;

use pgmotion_core::Pose;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use crate::pose::raise;

/// Magic in every page's special space.
pub const PAGE_ID: u16 = 0xB0C5;
/// Magic of the metapage contents.
pub const META_MAGIC: u32 = 0x564F_4354; // "VOCT"
/// On-disk format version.
pub const VERSION: u32 = 2;
/// Page kinds.
pub const META_FLAG: u16 = 1;
pub const TREE_FLAG: u16 = 2;
/// Pending pages (clip entries).
pub const CLIP_FLAG: u16 = 4;
/// A free page.
pub const DELETED_FLAG: u16 = 8;
pub const POSTING_FLAG: u16 = 16;
pub const DIRECTORY_FLAG: u16 = 32;
/// Bytes per tree node on disk.
pub const NODE_BYTES: usize = 32;
/// Most bytes of units one clip entry part holds, so that parts pack pages.
pub const PART_BYTES: usize = 2000;
/// The tag of directory segments (posting segments carry their leaf).
pub const DIRECTORY_TAG: u32 = u32::MAX;
/// The metapage's block.
pub const META_BLOCK: pg_sys::BlockNumber = 0;
pub const INVALID_BLOCK: pg_sys::BlockNumber = pg_sys::InvalidBlockNumber;

/// Special space of every page.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct PageOpaque {
    pub flags: u16,
    pub page_id: u16,
    /// The next block of the page's chain.
    pub next: u32,
    /// The generation a tree, posting or directory page belongs to.
    pub generation: u32,
    pub _pad: u32,
}

/// Metapage contents.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct MetaData {
    pub magic: u32,
    pub version: u32,
    /// The heap's primary-key column and its type (int2, int4 or int8).
    pub pk_attnum: i16,
    pub segmentation: u8,
    pub _pad: u8,
    pub pk_type: u32,
    /// The current generation; 0 while the index has no tree.
    pub generation: u32,
    pub tree_head: u32,
    pub tree_nodes: u32,
    pub tree_version: u32,
    pub posting_head: u32,
    pub directory_head: u32,
    pub insert_target: u32,
    /// The highest generation number a build or merge has started (one that
    /// did not finish leaves pages of a number never reused).
    pub last_generation: u32,
    /// Clips in the generation.
    pub generation_clips: u64,
    /// Build frames the stored tree was built from.
    pub tree_frames: u64,
}

impl MetaData {
    /// The metapage of a new index, without a tree or pending pages yet.
    pub fn new(pk_attnum: i16, pk_type: pg_sys::Oid, segmentation: bool) -> MetaData {
        MetaData {
            magic: META_MAGIC,
            version: VERSION,
            pk_attnum,
            segmentation: segmentation as u8,
            _pad: 0,
            pk_type: pk_type.to_u32(),
            generation: 0,
            tree_head: INVALID_BLOCK,
            tree_nodes: 0,
            tree_version: 0,
            posting_head: INVALID_BLOCK,
            directory_head: INVALID_BLOCK,
            insert_target: INVALID_BLOCK,
            last_generation: 0,
            generation_clips: 0,
            tree_frames: 0,
        }
    }
}

// ---------------------------------------------------------------------------
// Page helpers

/// The page's LSN.
pub unsafe fn page_lsn(page: pg_sys::Page) -> u64 {
    let h = page as *const pg_sys::PageHeaderData;
    ((*h).pd_lsn.xlogid as u64) << 32 | (*h).pd_lsn.xrecoff as u64
}

/// The page's special space.
pub unsafe fn opaque(page: pg_sys::Page) -> *mut PageOpaque {
    pg_sys::PageGetSpecialPointer(page) as *mut PageOpaque
}

/// Initialises a page of this kind.
pub unsafe fn init_page(page: pg_sys::Page, flags: u16) {
    pg_sys::PageInit(page, pg_sys::BLCKSZ as usize, std::mem::size_of::<PageOpaque>());
    let o = opaque(page);
    (*o).flags = flags;
    (*o).page_id = PAGE_ID;
    (*o).next = INVALID_BLOCK;
    (*o).generation = 0;
    (*o)._pad = 0;
}

/// The page kind, or 0 for a new (all-zero) or foreign page.
pub unsafe fn page_flags(page: pg_sys::Page) -> u16 {
    if pg_sys::PageIsNew(page) {
        return 0;
    }
    let h = page as *const pg_sys::PageHeaderData;
    if (*h).pd_special as usize != pg_sys::BLCKSZ as usize - SPECIAL_SIZE {
        return 0;
    }
    let o = opaque(page);
    if (*o).page_id != PAGE_ID {
        return 0;
    }
    (*o).flags
}

/// Bytes of contents a page holds (between header and special space).
pub fn page_capacity() -> usize {
    pg_sys::BLCKSZ as usize - std::mem::size_of::<pg_sys::PageHeaderData>() - SPECIAL_SIZE
}

/// The special space's size as `PageInit` lays it out (MAXALIGNed).
pub const SPECIAL_SIZE: usize = (std::mem::size_of::<PageOpaque>() + 7) & !7;

/// Sets `pd_lower` just past `len` bytes of contents.
pub unsafe fn set_contents_len(page: pg_sys::Page, len: usize) {
    let h = page as *mut pg_sys::PageHeaderData;
    (*h).pd_lower = (std::mem::size_of::<pg_sys::PageHeaderData>() + len) as u16;
}

/// The contents' length recorded by [`set_contents_len`].
pub unsafe fn contents_len(page: pg_sys::Page) -> usize {
    let h = page as *const pg_sys::PageHeaderData;
    ((*h).pd_lower as usize).saturating_sub(std::mem::size_of::<pg_sys::PageHeaderData>())
}

/// Raises an error about a damaged index.
pub fn corrupt(index: &str, what: impl std::fmt::Display) -> ! {
    raise(
        PgSqlErrorCode::ERRCODE_INDEX_CORRUPTED,
        format!("vocabtree index \"{index}\" is damaged: {what}"),
    )
}

/// A pinned, locked buffer, released on drop.
pub struct LockedBuffer {
    pub buf: pg_sys::Buffer,
}

/// Pins block `blk` of the index's main fork (not locked).
pub unsafe fn read_buffer(index: pg_sys::Relation, blk: pg_sys::BlockNumber) -> pg_sys::Buffer {
    pg_sys::ReadBufferExtended(
        index,
        pg_sys::ForkNumber::MAIN_FORKNUM,
        blk,
        pg_sys::ReadBufferMode::RBM_NORMAL,
        std::ptr::null_mut(),
    )
}

impl LockedBuffer {
    /// Reads block `blk` of `index` and locks it (`BUFFER_LOCK_SHARE` or
    /// `BUFFER_LOCK_EXCLUSIVE`).
    pub unsafe fn read(index: pg_sys::Relation, blk: pg_sys::BlockNumber, mode: u32) -> LockedBuffer {
        let buf = read_buffer(index, blk);
        pg_sys::LockBuffer(buf, mode as i32);
        LockedBuffer { buf }
    }

    /// A new block at the end of `index`, locked exclusively.
    pub unsafe fn extend(index: pg_sys::Relation) -> LockedBuffer {
        pg_sys::LockRelationForExtension(index, pg_sys::ExclusiveLock as i32);
        let buf = pg_sys::ReadBufferExtended(
            index,
            pg_sys::ForkNumber::MAIN_FORKNUM,
            pg_sys::InvalidBlockNumber, // P_NEW
            pg_sys::ReadBufferMode::RBM_NORMAL,
            std::ptr::null_mut(),
        );
        pg_sys::LockBuffer(buf, pg_sys::BUFFER_LOCK_EXCLUSIVE as i32);
        pg_sys::UnlockRelationForExtension(index, pg_sys::ExclusiveLock as i32);
        LockedBuffer { buf }
    }

    pub unsafe fn page(&self) -> pg_sys::Page {
        pg_sys::BufferGetPage(self.buf)
    }

    pub unsafe fn block(&self) -> pg_sys::BlockNumber {
        pg_sys::BufferGetBlockNumber(self.buf)
    }
}

impl Drop for LockedBuffer {
    fn drop(&mut self) {
        unsafe { pg_sys::UnlockReleaseBuffer(self.buf) }
    }
}

/// The one way pages are changed: a GenericXLog record over up to four
/// locked buffers. `register` hands out the page image to modify; `finish`
/// writes the record (and marks the buffers dirty); dropping it unfinished
/// aborts the record, leaving the pages as they were. The buffers are
/// released after the record, when the writer is dropped.
pub struct PageWriter {
    state: *mut pg_sys::GenericXLogState,
    buffers: Vec<LockedBuffer>,
}

impl PageWriter {
    /// Starts a record for `index`.
    pub unsafe fn start(index: pg_sys::Relation) -> PageWriter {
        PageWriter {
            state: pg_sys::GenericXLogStart(index),
            buffers: Vec::new(),
        }
    }

    /// Registers a buffer locked exclusively; returns the page to change.
    /// `full` logs a full image (for new or re-initialised pages).
    pub unsafe fn register(&mut self, buffer: LockedBuffer, full: bool) -> pg_sys::Page {
        assert!(self.buffers.len() < 4, "GenericXLog takes at most four pages");
        let flags = if full {
            pg_sys::GENERIC_XLOG_FULL_IMAGE as i32
        } else {
            0
        };
        let page = pg_sys::GenericXLogRegisterBuffer(self.state, buffer.buf, flags);
        self.buffers.push(buffer);
        page
    }

    /// Writes the record.
    pub unsafe fn finish(mut self) {
        let state = std::mem::replace(&mut self.state, std::ptr::null_mut());
        pg_sys::GenericXLogFinish(state);
        // `self` drops here: buffers are unlocked and released.
    }
}

impl Drop for PageWriter {
    fn drop(&mut self) {
        if !self.state.is_null() {
            unsafe { pg_sys::GenericXLogAbort(self.state) };
            self.state = std::ptr::null_mut();
        }
        // LockedBuffer's drop releases each buffer.
    }
}

/// Reads the metapage.
pub unsafe fn read_meta(index: pg_sys::Relation) -> MetaData {
    let name = rel_name(index);
    if pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM) == 0 {
        corrupt(&name, "it has no metapage");
    }
    let b = LockedBuffer::read(index, META_BLOCK, pg_sys::BUFFER_LOCK_SHARE);
    meta_of(&name, b.page())
}

/// The metapage contents of a page, checked.
pub unsafe fn meta_of(name: &str, page: pg_sys::Page) -> MetaData {
    if pg_sys::PageIsNew(page) {
        corrupt(name, "block 0 is not a metapage");
    }
    let m = std::ptr::read_unaligned(pg_sys::PageGetContents(page) as *const MetaData);
    if m.magic != META_MAGIC {
        corrupt(name, "bad metapage magic");
    }
    // Checked before the page kind: an older format's special space differs.
    if m.version != VERSION {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!(
                "vocabtree index \"{name}\" has format version {}, this pgmotion reads {VERSION}: REINDEX it",
                m.version
            ),
        );
    }
    if page_flags(page) != META_FLAG {
        corrupt(name, "block 0 is not a metapage");
    }
    m
}

/// Writes metapage contents into a (registered) page.
pub unsafe fn write_meta(page: pg_sys::Page, m: &MetaData) {
    std::ptr::write_unaligned(pg_sys::PageGetContents(page) as *mut MetaData, *m);
    set_contents_len(page, std::mem::size_of::<MetaData>());
}

/// The relation's name.
pub unsafe fn rel_name(rel: pg_sys::Relation) -> String {
    std::ffi::CStr::from_ptr((*(*rel).rd_rel).relname.data.as_ptr())
        .to_string_lossy()
        .into_owned()
}

// ---------------------------------------------------------------------------
// Page allocation and chains

/// A page to write, locked exclusively: a free one from the free-space map
/// (a deleted page, or one extended but never written), else a new block.
pub unsafe fn new_page(index: pg_sys::Relation) -> LockedBuffer {
    loop {
        let blk = pg_sys::GetFreeIndexPage(index);
        if blk == INVALID_BLOCK {
            return LockedBuffer::extend(index);
        }
        if let Some(b) = claim_free(index, blk) {
            return b;
        }
    }
}

/// Block `blk` locked exclusively if it is still free (deleted, or never
/// written) and no one else holds it: free-space information is a hint.
unsafe fn claim_free(index: pg_sys::Relation, blk: pg_sys::BlockNumber) -> Option<LockedBuffer> {
    let buf = read_buffer(index, blk);
    if pg_sys::ConditionalLockBuffer(buf) {
        let page = pg_sys::BufferGetPage(buf);
        if pg_sys::PageIsNew(page) || page_flags(page) == DELETED_FLAG {
            return Some(LockedBuffer { buf });
        }
        pg_sys::LockBuffer(buf, pg_sys::BUFFER_LOCK_UNLOCK as i32);
    }
    pg_sys::ReleaseBuffer(buf);
    None
}

/// Marks pages free (four to a WAL record) and records them in the
/// free-space map: those that, under their exclusive lock, still pass
/// `still_free` (they were chosen without it).
pub unsafe fn free_pages(
    index: pg_sys::Relation,
    blocks: &[pg_sys::BlockNumber],
    still_free: impl Fn(pg_sys::Page) -> bool,
) {
    for chunk in blocks.chunks(4) {
        let mut w = PageWriter::start(index);
        let mut freed = Vec::with_capacity(4);
        for &blk in chunk {
            let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_EXCLUSIVE);
            if still_free(b.page()) {
                let p = w.register(b, true);
                init_page(p, DELETED_FLAG);
                freed.push(blk);
            }
        }
        if freed.is_empty() {
            drop(w);
            continue;
        }
        w.finish();
        for blk in freed {
            pg_sys::RecordFreeIndexPage(index, blk);
        }
    }
}

/// Writes a chain of new pages of one kind and generation: items
/// ([`ChainWriter::add_item`]) or whole contents ([`ChainWriter::add_contents`]).
/// Each page is one WAL record (a full image), written when the next page
/// is started (its block is the page's `next`) or at [`ChainWriter::finish`].
pub struct ChainWriter {
    index: pg_sys::Relation,
    flags: u16,
    generation: u32,
    cur: Option<(PageWriter, pg_sys::Page, pg_sys::BlockNumber)>,
    /// The chain's first block ([`INVALID_BLOCK`] while empty).
    pub head: pg_sys::BlockNumber,
    /// Every block written.
    pub blocks: Vec<pg_sys::BlockNumber>,
    /// Free blocks to use first, lowest last (see [`ChainWriter::with_free`]).
    free: Vec<pg_sys::BlockNumber>,
}

impl ChainWriter {
    pub fn new(index: pg_sys::Relation, flags: u16, generation: u32) -> ChainWriter {
        ChainWriter {
            index,
            flags,
            generation,
            cur: None,
            head: INVALID_BLOCK,
            blocks: Vec::new(),
            free: Vec::new(),
        }
    }

    /// Uses these free blocks first, lowest first, before the free-space
    /// map (a block no longer free when its turn comes is skipped).
    pub fn with_free(mut self, mut blocks: Vec<pg_sys::BlockNumber>) -> ChainWriter {
        blocks.sort_unstable_by(|a, b| b.cmp(a));
        self.free = blocks;
        self
    }

    unsafe fn allocate(&mut self) -> LockedBuffer {
        while let Some(blk) = self.free.pop() {
            if let Some(b) = claim_free(self.index, blk) {
                return b;
            }
        }
        new_page(self.index)
    }

    /// Starts a new page, linking the current one to it.
    pub unsafe fn new_page(&mut self) {
        let b = self.allocate();
        let blk = b.block();
        if let Some((w, p, _)) = self.cur.take() {
            (*opaque(p)).next = blk;
            w.finish();
        }
        let mut w = PageWriter::start(self.index);
        let p = w.register(b, true);
        init_page(p, self.flags);
        (*opaque(p)).generation = self.generation;
        if self.head == INVALID_BLOCK {
            self.head = blk;
        }
        self.blocks.push(blk);
        self.cur = Some((w, p, blk));
    }

    /// The most bytes an item added to the current page may have (0 when
    /// there is no current page).
    pub unsafe fn room(&self) -> usize {
        match &self.cur {
            Some((_, p, _)) => pg_sys::PageGetFreeSpace(*p) & !7,
            None => 0,
        }
    }

    /// Adds an item (to a new page when it does not fit); returns its block.
    pub unsafe fn add_item(&mut self, bytes: &[u8]) -> pg_sys::BlockNumber {
        if self.room() < bytes.len() {
            self.new_page();
        }
        let (_, p, blk) = self.cur.as_ref().unwrap();
        if !build::add_item(*p, bytes) {
            pgrx::error!("vocabtree: an item of {} bytes does not fit a page", bytes.len());
        }
        *blk
    }

    /// Fills a new page's contents with `bytes` (at most [`page_capacity`]).
    pub unsafe fn add_contents(&mut self, bytes: &[u8]) {
        self.new_page();
        let (_, p, _) = self.cur.as_ref().unwrap();
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), pg_sys::PageGetContents(*p) as *mut u8, bytes.len());
        set_contents_len(*p, bytes.len());
    }

    /// Writes the last page; returns the head, the blocks written and the
    /// free blocks not used.
    pub unsafe fn finish(mut self) -> (pg_sys::BlockNumber, Vec<pg_sys::BlockNumber>, Vec<pg_sys::BlockNumber>) {
        if let Some((w, _, _)) = self.cur.take() {
            w.finish();
        }
        (
            self.head,
            std::mem::take(&mut self.blocks),
            std::mem::take(&mut self.free),
        )
    }
}

/// Adds a sorted list of (TID, value) pairs as segments of `tag`, cut to
/// fill pages; returns the block of the first segment ([`INVALID_BLOCK`]
/// for an empty list).
pub unsafe fn put_segments(w: &mut ChainWriter, tag: u32, pairs: &[(u64, u64)]) -> pg_sys::BlockNumber {
    let mut first = INVALID_BLOCK;
    let mut i = 0;
    while i < pairs.len() {
        if w.room() < SEGMENT_HEADER + 64 {
            w.new_page();
        }
        let room = w.room();
        let mut seg = SegmentEncoder::new(tag);
        while i < pairs.len() && seg.try_push(pairs[i], room) {
            i += 1;
        }
        let blk = w.add_item(&seg.finish());
        if first == INVALID_BLOCK {
            first = blk;
        }
    }
    first
}

// ---------------------------------------------------------------------------
// Segments: (TID, value) lists of posting and directory pages

/// Bytes before a segment's pairs: tag (u32), number of pairs (u32).
pub const SEGMENT_HEADER: usize = 8;

/// A heap TID as one ordered number: block << 16 | offset.
pub fn tid_number(block: u32, offset: u16) -> u64 {
    (block as u64) << 16 | offset as u64
}

/// The (block, offset) of a [`tid_number`].
pub fn tid_of_number(n: u64) -> (u32, u16) {
    ((n >> 16) as u32, n as u16)
}

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// Encodes one segment, pair by pair: TIDs as deltas from the previous one
/// (the first from 0), values as varints (directory keys as zigzag deltas).
pub struct SegmentEncoder {
    out: Vec<u8>,
    n: u32,
    prev_tid: u64,
    prev_value: u64,
    directory: bool,
}

impl SegmentEncoder {
    pub fn new(tag: u32) -> SegmentEncoder {
        let mut out = Vec::with_capacity(256);
        out.extend_from_slice(&tag.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        SegmentEncoder {
            out,
            n: 0,
            prev_tid: 0,
            prev_value: 0,
            directory: tag == DIRECTORY_TAG,
        }
    }

    /// Appends a pair if the segment stays within `limit` bytes (the first
    /// pair always goes in).
    pub fn try_push(&mut self, (tid, value): (u64, u64), limit: usize) -> bool {
        debug_assert!(self.n == 0 || tid > self.prev_tid);
        let d = tid - self.prev_tid;
        let v = if self.directory {
            zigzag((value as i64).wrapping_sub(self.prev_value as i64))
        } else {
            value
        };
        if self.n > 0 && self.out.len() + varint_len(d) + varint_len(v) > limit {
            return false;
        }
        put_varint(&mut self.out, d);
        put_varint(&mut self.out, v);
        self.prev_tid = tid;
        self.prev_value = value;
        self.n += 1;
        true
    }

    pub fn finish(mut self) -> Vec<u8> {
        self.out[4..8].copy_from_slice(&self.n.to_le_bytes());
        self.out
    }
}

/// Encodes a whole segment.
pub fn encode_segment(tag: u32, pairs: &[(u64, u64)]) -> Vec<u8> {
    let mut e = SegmentEncoder::new(tag);
    for &p in pairs {
        e.try_push(p, usize::MAX);
    }
    e.finish()
}

/// Decodes a segment: (tag, pairs). `None` when the bytes are not a
/// well-formed segment (TIDs not strictly ascending, a posting count of 0,
/// trailing bytes).
pub fn decode_segment(b: &[u8]) -> Option<(u32, Vec<(u64, u64)>)> {
    if b.len() < SEGMENT_HEADER {
        return None;
    }
    let tag = u32::from_le_bytes(b[0..4].try_into().unwrap());
    let n = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    if n == 0 || n > b.len() {
        return None;
    }
    let directory = tag == DIRECTORY_TAG;
    let mut pos = SEGMENT_HEADER;
    let mut pairs = Vec::with_capacity(n);
    let (mut tid, mut value) = (0u64, 0u64);
    for k in 0..n {
        let d = get_varint(b, &mut pos)?;
        let v = get_varint(b, &mut pos)?;
        if (k > 0 && d == 0) || (!directory && v == 0) {
            return None;
        }
        tid = tid.checked_add(d)?;
        if tid >> 48 != 0 || tid & 0xFFFF == 0 {
            return None;
        }
        value = if directory {
            (value as i64).wrapping_add(unzigzag(v)) as u64
        } else {
            v
        };
        pairs.push((tid, value));
    }
    (pos == b.len()).then_some((tag, pairs))
}

// ---------------------------------------------------------------------------
// Tree encoding

/// What the tree pages store per node besides the tree itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// N_i: clips of the generation with a frame through the node.
    pub clips: u32,
    /// A leaf's first posting block.
    pub posting_block: u32,
}

/// The tree as the bytes of its pages.
pub fn encode_tree(tree: &pgmotion_core::vocabtree::VocabTree, stats: &[NodeStats]) -> Vec<u8> {
    let mut out = Vec::with_capacity(tree.nodes.len() * NODE_BYTES);
    for (n, s) in tree.nodes.iter().zip(stats) {
        out.extend_from_slice(&n.exemplar.bits().to_le_bytes());
        out.extend_from_slice(&n.parent.to_le_bytes());
        out.extend_from_slice(&n.first_child.to_le_bytes());
        out.extend_from_slice(&n.num_children.to_le_bytes());
        out.extend_from_slice(&(n.build_frames.min(u32::MAX as u64) as u32).to_le_bytes());
        out.extend_from_slice(&s.clips.to_le_bytes());
        out.extend_from_slice(&s.posting_block.to_le_bytes());
    }
    out
}

/// The tree from the bytes of its pages, checked for well-formedness.
pub fn decode_tree(bytes: &[u8]) -> Result<(pgmotion_core::vocabtree::VocabTree, Vec<NodeStats>), String> {
    use pgmotion_core::vocabtree::{BuildStats, Node, TreeParams, VocabTree};
    if bytes.is_empty() || bytes.len() % NODE_BYTES != 0 {
        return Err(format!(
            "tree has {} bytes, not a positive multiple of {NODE_BYTES}",
            bytes.len()
        ));
    }
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let mut nodes: Vec<Node> = Vec::with_capacity(bytes.len() / NODE_BYTES);
    let mut stats = Vec::with_capacity(bytes.len() / NODE_BYTES);
    for (k, b) in bytes.chunks_exact(NODE_BYTES).enumerate() {
        let bits = u64::from_le_bytes(b[0..8].try_into().unwrap());
        let exemplar = Pose::from_bits(bits).map_err(|e| format!("node {k}: {e}"))?;
        let parent = u32_at(b, 8);
        let depth = if parent == u32::MAX {
            0
        } else if (parent as usize) < k {
            nodes[parent as usize].depth + 1
        } else {
            return Err(format!("node {k}: parent {parent} does not precede it"));
        };
        nodes.push(Node {
            exemplar,
            parent,
            first_child: u32_at(b, 12),
            num_children: u32_at(b, 16),
            depth,
            build_frames: u32_at(b, 20) as u64,
        });
        stats.push(NodeStats {
            clips: u32_at(b, 24),
            posting_block: u32_at(b, 28),
        });
    }
    let tree = VocabTree {
        nodes,
        params: TreeParams::default(),
        stats: BuildStats::default(),
    };
    tree.validate()?;
    Ok((tree, stats))
}

/// A clip's leaf counts, from its units: (leaf, frames), ascending.
pub fn leaf_counts(tree: &pgmotion_core::vocabtree::VocabTree, units: &[Unit]) -> Vec<(u32, u64)> {
    let mut m: std::collections::BTreeMap<u32, u64> = std::collections::BTreeMap::new();
    for &(p, c, _) in units {
        *m.entry(tree.descend(Pose::from_bits_truncate(p))).or_insert(0) += c as u64;
    }
    m.into_iter().collect()
}

/// A clip's node counts (as the core's `node_counts`) from its leaf counts:
/// each leaf's frames count at the leaf and every ancestor. `scratch` has
/// one zero per node and is left so.
pub fn node_counts_of_leaves(
    tree: &pgmotion_core::vocabtree::VocabTree,
    leaves: &[(u32, u64)],
    scratch: &mut [u64],
) -> Vec<(u32, u64)> {
    let mut touched = Vec::with_capacity(leaves.len() * 4);
    for &(leaf, m) in leaves {
        let mut i = leaf;
        loop {
            if scratch[i as usize] == 0 {
                touched.push(i);
            }
            scratch[i as usize] += m;
            let p = tree.nodes[i as usize].parent;
            if p == u32::MAX {
                break;
            }
            i = p;
        }
    }
    touched.sort_unstable();
    touched
        .into_iter()
        .map(|i| {
            let m = std::mem::take(&mut scratch[i as usize]);
            (i, m)
        })
        .collect()
}

// ---------------------------------------------------------------------------
// Clip entries

/// One clip entry (or part of one), as stored on a clip page.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipEntry {
    pub block: u32,
    pub offset: u16,
    pub part: u16,
    pub nparts: u16,
    pub key: i64,
    /// Distinct poses ascending: (pose, count in scoring, build samples).
    pub units: Vec<Unit>,
}

const ENTRY_HEADER: usize = 4 + 2 + 2 + 2 + 2 + 8 + 4;

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn get_varint(b: &[u8], pos: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    let mut shift = 0;
    loop {
        let byte = *b.get(*pos)?;
        *pos += 1;
        if shift > 63 {
            return None;
        }
        v |= ((byte & 0x7f) as u64) << shift;
        if byte & 0x80 == 0 {
            return Some(v);
        }
        shift += 7;
    }
}

impl ClipEntry {
    /// The entry's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(ENTRY_HEADER + self.units.len() * 4);
        out.extend_from_slice(&self.block.to_le_bytes());
        out.extend_from_slice(&self.offset.to_le_bytes());
        out.extend_from_slice(&self.part.to_le_bytes());
        out.extend_from_slice(&self.nparts.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(&self.key.to_le_bytes());
        out.extend_from_slice(&(self.units.len() as u32).to_le_bytes());
        let mut prev = 0u64;
        for &(p, c, r) in &self.units {
            put_varint(&mut out, p - prev);
            put_varint(&mut out, c as u64);
            put_varint(&mut out, r as u64);
            prev = p;
        }
        out
    }

    /// Decodes an entry; `None` when the bytes are not a well-formed entry.
    pub fn decode(b: &[u8]) -> Option<ClipEntry> {
        if b.len() < ENTRY_HEADER {
            return None;
        }
        let u16_at = |i: usize| u16::from_le_bytes(b[i..i + 2].try_into().unwrap());
        let block = u32::from_le_bytes(b[0..4].try_into().unwrap());
        let offset = u16_at(4);
        let part = u16_at(6);
        let nparts = u16_at(8);
        let key = i64::from_le_bytes(b[12..20].try_into().unwrap());
        let n = u32::from_le_bytes(b[20..24].try_into().unwrap()) as usize;
        if part >= nparts || n > b.len() {
            return None;
        }
        let mut pos = ENTRY_HEADER;
        let mut units = Vec::with_capacity(n);
        let mut prev = 0u64;
        for k in 0..n {
            let d = get_varint(b, &mut pos)?;
            let c = get_varint(b, &mut pos)?;
            let r = get_varint(b, &mut pos)?;
            if (k > 0 && d == 0) || c == 0 || c > u32::MAX as u64 || r > c {
                return None;
            }
            prev = prev.checked_add(d)?;
            if prev > pgmotion_core::pose::POSE_MASK {
                return None;
            }
            units.push((prev, c as u32, r as u32));
        }
        if pos != b.len() {
            return None;
        }
        Some(ClipEntry {
            block,
            offset,
            part,
            nparts,
            key,
            units,
        })
    }

    /// The heap TID.
    pub fn tid(&self) -> pg_sys::ItemPointerData {
        let mut t = pg_sys::ItemPointerData::default();
        t.ip_blkid.bi_hi = (self.block >> 16) as u16;
        t.ip_blkid.bi_lo = self.block as u16;
        t.ip_posid = self.offset;
        t
    }
}

/// A TID's (block, offset).
pub fn tid_parts(t: &pg_sys::ItemPointerData) -> (u32, u16) {
    (((t.ip_blkid.bi_hi as u32) << 16) | t.ip_blkid.bi_lo as u32, t.ip_posid)
}

/// A distinct pose of a clip: (pose bits, count in scoring — frames, or
/// runs when segmented —, times the build-frame sampling picks it).
pub type Unit = (u64, u32, u32);

/// The units of a clip's poses, aggregated per distinct pose (ascending).
/// Build samples follow the core's `sample_build_segments` rule (what
/// `pgmotion eval` builds trees from), so a tree built from stored entries
/// is the one the core builds from the same clips.
pub fn aggregate_units(poses: &[Pose], segmented: bool, sampling: &pgmotion_core::vocabtree::Sampling) -> Vec<Unit> {
    let mut m: std::collections::BTreeMap<u64, (u64, u64)> = std::collections::BTreeMap::new();
    for (p, c) in pgmotion_core::segment::units(poses, segmented) {
        m.entry(p.bits()).or_insert((0, 0)).0 += c as u64;
    }
    for p in pgmotion_core::vocabtree::sample_build_segments(poses, sampling) {
        if let Some(e) = m.get_mut(&p.bits()) {
            e.1 += 1;
        }
    }
    let sat = |v: u64| v.min(u32::MAX as u64) as u32;
    m.into_iter()
        .map(|(p, (c, s))| (p, sat(c), sat(s).min(sat(c))))
        .collect()
}

/// Splits a clip's units into entry parts of at most [`PART_BYTES`].
pub fn split_entry(tid: &pg_sys::ItemPointerData, key: i64, units: Vec<Unit>) -> Vec<ClipEntry> {
    let (block, offset) = tid_parts(tid);
    let mut parts: Vec<Vec<Unit>> = vec![Vec::new()];
    let mut bytes = 0usize;
    let mut prev = 0u64;
    for (p, c, r) in units {
        let cost = varint_len(p - prev) + varint_len(c as u64) + varint_len(r as u64);
        if bytes + cost > PART_BYTES && !parts.last().unwrap().is_empty() {
            parts.push(Vec::new());
            bytes = 0;
            prev = 0;
        }
        let cost = varint_len(p - prev) + varint_len(c as u64) + varint_len(r as u64);
        parts.last_mut().unwrap().push((p, c, r));
        bytes += cost;
        prev = p;
    }
    let nparts = parts.len().min(u16::MAX as usize) as u16;
    if parts.len() > u16::MAX as usize {
        raise(
            PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
            "vocabtree: clip has too many distinct poses",
        );
    }
    parts
        .into_iter()
        .enumerate()
        .map(|(i, units)| ClipEntry {
            block,
            offset,
            part: i as u16,
            nparts,
            key,
            units,
        })
        .collect()
}

fn varint_len(v: u64) -> usize {
    (64 - v.max(1).leading_zeros() as usize).div_ceil(7).max(1)
}

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use super::*;
    use pgrx::prelude::*;

    #[pg_test]
    fn entry_round_trip_and_split() {
        let units: Vec<Unit> = (0..5000u64)
            .map(|i| {
                (
                    i * 7919 % (1 << 39),
                    (i % 13 + 1) as u32,
                    (i % 3 + 1).min(i % 13 + 1) as u32,
                )
            })
            .collect();
        let mut sorted = units.clone();
        sorted.sort();
        sorted.dedup_by_key(|u| u.0);
        let tid = ClipEntry {
            block: 70000,
            offset: 3,
            part: 0,
            nparts: 1,
            key: -5,
            units: vec![],
        }
        .tid();
        let parts = split_entry(&tid, -5, sorted.clone());
        assert!(parts.len() > 1);
        let mut back = Vec::new();
        for p in &parts {
            let b = p.encode();
            assert!(b.len() <= PART_BYTES + 64);
            let d = ClipEntry::decode(&b).unwrap();
            assert_eq!(&d, p);
            assert_eq!((d.block, d.offset), (70000, 3));
            back.extend(d.units);
        }
        assert_eq!(back, sorted);
        assert!(ClipEntry::decode(&[1, 2, 3]).is_none());
    }

    #[pg_test]
    fn segment_round_trip_and_damage() {
        let posting: Vec<(u64, u64)> = (1..3000u64)
            .map(|i| (tid_number((i * 37) as u32, (i % 200 + 1) as u16), i % 17 + 1))
            .collect();
        let b = encode_segment(42, &posting);
        assert_eq!(decode_segment(&b), Some((42, posting.clone())));
        let keys: Vec<(u64, u64)> = [
            (5, -3i64),
            (9, i64::MAX),
            (70000 << 16 | 4, i64::MIN),
            (70001 << 16 | 1, 0),
        ]
        .iter()
        .map(|&(t, k)| (t, k as u64))
        .collect();
        let b = encode_segment(DIRECTORY_TAG, &keys);
        assert_eq!(decode_segment(&b), Some((DIRECTORY_TAG, keys)));
        // A cut segment, trailing bytes, a zero count, descending TIDs.
        let b = encode_segment(1, &posting[..10]);
        assert!(decode_segment(&b[..b.len() - 1]).is_none());
        assert!(decode_segment(&[b.as_slice(), &[0]].concat()).is_none());
        assert!(decode_segment(&encode_segment(1, &[(5, 1), (9, 0)])).is_none());
        let mut e = SegmentEncoder::new(1);
        assert!(e.try_push((9, 1), usize::MAX));
        let mut bad = e.finish();
        bad.extend_from_slice(&[0, 1]); // delta 0
        bad[4] = 2;
        assert!(decode_segment(&bad).is_none());
        // The size limit cuts a segment after whole pairs.
        let mut e = SegmentEncoder::new(3);
        let mut n = 0;
        while n < posting.len() && e.try_push(posting[n], 100) {
            n += 1;
        }
        let b = e.finish();
        assert!(b.len() <= 100 && n > 10);
        assert_eq!(decode_segment(&b).unwrap().1, posting[..n].to_vec());
    }

    #[pg_test]
    fn tree_round_trip_with_statistics() {
        use pgmotion_core::vocabtree::{TreeParams, VocabTree};
        let pts: Vec<(Pose, u64)> = (0..400u64)
            .map(|i| {
                (
                    Pose::from_bits_truncate(i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 25),
                    1 + i % 3,
                )
            })
            .collect();
        let tree = VocabTree::build(&pts, &TreeParams::default());
        let stats: Vec<NodeStats> = (0..tree.nodes.len() as u32)
            .map(|i| NodeStats {
                clips: i * 3,
                posting_block: i + 7,
            })
            .collect();
        let (back, s) = decode_tree(&encode_tree(&tree, &stats)).unwrap();
        assert_eq!(s, stats);
        assert_eq!(back.nodes.len(), tree.nodes.len());
        for (a, b) in back.nodes.iter().zip(&tree.nodes) {
            assert_eq!(
                (a.exemplar, a.parent, a.first_child, a.num_children),
                (b.exemplar, b.parent, b.first_child, b.num_children)
            );
        }
        // Leaf counts expand to the core's node counts.
        let units: Vec<Unit> = pts.iter().take(50).map(|&(p, w)| (p.bits(), w as u32, 0)).collect();
        let mut scratch = vec![0; tree.nodes.len()];
        let core: Vec<(Pose, u32)> = units
            .iter()
            .map(|&(p, c, _)| (Pose::from_bits_truncate(p), c))
            .collect();
        assert_eq!(
            node_counts_of_leaves(&tree, &leaf_counts(&tree, &units), &mut scratch),
            pgmotion_core::scoring::node_counts(&tree, &core)
        );
        assert!(scratch.iter().all(|&v| v == 0));
        assert!(decode_tree(&[0u8; 31]).is_err());
    }
}
