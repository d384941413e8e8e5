//! The page layer: every page of a vocabtree index is read and written
//! through these types.
//!
//! * [`Locked`] is a pinned buffer under a content lock whose mode is a type
//!   ([`Share`] or [`Exclusive`]); it unlocks and unpins on drop. The
//!   [`PageRef`] it lends (and the item slices that lends) borrow it, so no
//!   page pointer outlives its lock.
//! * [`PageWriter`] is the one way a page changes: it starts a GenericXLog
//!   record, takes exclusively locked buffers ([`PageWriter::register`]),
//!   lends their page images as [`PageMut`] (borrowing the writer), and
//!   finishes the record, or aborts it when dropped unfinished (an error
//!   unwinding).
//! * [`ChainWriter`] writes a chain of new pages of one kind; [`new_page`]
//!   and [`free_pages`] allocate and free pages; [`blocks`] and [`pages`]
//!   are the one pass over every page after the metapage.
//!
//! # Special space
//!
//! Every page is a standard PostgreSQL page whose special space (16 bytes)
//! is a [`PageOpaque`]: the next block of the page's chain, the generation a
//! tree, posting or directory page belongs to, 4 reserved bytes, the
//! [`PageKind`] (u16) and, in the last two bytes, the magic [`PAGE_ID`] —
//! where contrib/bloom, pgvector and pg_filedump look for a page id.

use std::marker::PhantomData;

use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use crate::pose::raise;

/// Magic in the last two bytes of every page's special space.
pub const PAGE_ID: u16 = 0xB0C5;
/// The metapage's block.
pub const META_BLOCK: pg_sys::BlockNumber = 0;
/// No block: the end of a chain.
pub const INVALID_BLOCK: pg_sys::BlockNumber = pg_sys::InvalidBlockNumber;

/// What a page holds.
#[repr(u16)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PageKind {
    /// Block 0: the [`super::meta::MetaData`].
    Meta = 1,
    /// The tree's bytes, a chain per generation.
    Tree = 2,
    /// Pending clip entries.
    Pending = 4,
    /// A free page.
    Deleted = 8,
    /// Posting segments, a chain per generation.
    Posting = 16,
    /// Directory segments, a chain per generation.
    Directory = 32,
    /// The clip table (fixed-size clip records), a chain per generation.
    Clips = 64,
    /// The forward records' byte stream, a chain per generation.
    Forward = 128,
}

impl PageKind {
    fn from_raw(v: u16) -> Option<PageKind> {
        Some(match v {
            1 => PageKind::Meta,
            2 => PageKind::Tree,
            4 => PageKind::Pending,
            8 => PageKind::Deleted,
            16 => PageKind::Posting,
            32 => PageKind::Directory,
            64 => PageKind::Clips,
            128 => PageKind::Forward,
            _ => return None,
        })
    }

    /// Whether pages of this kind belong to a generation.
    pub fn in_generation(self) -> bool {
        matches!(
            self,
            PageKind::Tree | PageKind::Posting | PageKind::Directory | PageKind::Clips | PageKind::Forward
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            PageKind::Meta => "meta",
            PageKind::Tree => "tree",
            PageKind::Pending => "pending",
            PageKind::Deleted => "deleted",
            PageKind::Posting => "posting",
            PageKind::Directory => "directory",
            PageKind::Clips => "clip table",
            PageKind::Forward => "forward",
        }
    }
}

/// Special space of every page.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct PageOpaque {
    /// The next block of the page's chain ([`INVALID_BLOCK`] at the end).
    pub next: u32,
    /// The generation a tree, posting or directory page belongs to.
    pub generation: u32,
    pub reserved: u32,
    /// A [`PageKind`].
    pub kind: u16,
    /// [`PAGE_ID`].
    pub page_id: u16,
}

/// The special space's size as `PageInit` lays it out (MAXALIGNed).
pub const SPECIAL_SIZE: usize = (std::mem::size_of::<PageOpaque>() + 7) & !7;
const HEADER_SIZE: usize = std::mem::size_of::<pg_sys::PageHeaderData>();

const _: () = assert!(std::mem::size_of::<PageOpaque>() == 16);
const _: () = assert!(SPECIAL_SIZE == std::mem::size_of::<PageOpaque>());
const _: () = assert!(std::mem::offset_of!(PageOpaque, page_id) == SPECIAL_SIZE - 2);
const _: () = assert!(HEADER_SIZE == 24);

/// Bytes of contents a page holds (between header and special space).
pub const fn page_capacity() -> usize {
    pg_sys::BLCKSZ as usize - HEADER_SIZE - SPECIAL_SIZE
}

/// Raises an error about a damaged index.
pub fn corrupt(index: &str, what: impl std::fmt::Display) -> ! {
    raise(
        PgSqlErrorCode::ERRCODE_INDEX_CORRUPTED,
        format!("vocabtree index \"{index}\" is damaged: {what}"),
    )
}

// ---------------------------------------------------------------------------
// Locks

/// A buffer content lock mode.
pub trait LockMode {
    /// The `BUFFER_LOCK_*` value.
    const RAW: u32;
}

/// `BUFFER_LOCK_SHARE`.
pub struct Share;
/// `BUFFER_LOCK_EXCLUSIVE`.
pub struct Exclusive;

impl LockMode for Share {
    const RAW: u32 = pg_sys::BUFFER_LOCK_SHARE;
}
impl LockMode for Exclusive {
    const RAW: u32 = pg_sys::BUFFER_LOCK_EXCLUSIVE;
}

/// A pinned buffer locked in mode `M`, unlocked and released on drop.
pub struct Locked<M: LockMode> {
    buf: pg_sys::Buffer,
    _mode: PhantomData<M>,
}

/// Pins block `blk` of a fork of the index (`INVALID_BLOCK`: a new block).
///
/// # Safety
/// `index` must be an open relation; a new block needs the relation
/// extension lock (or no concurrent extenders).
unsafe fn pin(index: pg_sys::Relation, fork: pg_sys::ForkNumber::Type, blk: pg_sys::BlockNumber) -> pg_sys::Buffer {
    pg_sys::ReadBufferExtended(
        index,
        fork,
        blk,
        pg_sys::ReadBufferMode::RBM_NORMAL,
        std::ptr::null_mut(),
    )
}

/// The number of blocks of the index's main fork.
///
/// # Safety
/// `index` must be an open relation.
pub unsafe fn nblocks(index: pg_sys::Relation) -> pg_sys::BlockNumber {
    pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM)
}

impl<M: LockMode> Locked<M> {
    /// Reads block `blk` of `index` and locks it.
    ///
    /// # Safety
    /// `index` must be an open index relation with more than `blk` blocks,
    /// and the caller must follow the lock order of the module `am`.
    pub unsafe fn read(index: pg_sys::Relation, blk: pg_sys::BlockNumber) -> Locked<M> {
        let buf = pin(index, pg_sys::ForkNumber::MAIN_FORKNUM, blk);
        pg_sys::LockBuffer(buf, M::RAW as i32);
        Locked {
            buf,
            _mode: PhantomData,
        }
    }

    /// The locked page.
    pub fn page(&self) -> PageRef<'_> {
        // SAFETY: the buffer is pinned and locked while `self` lives.
        PageRef {
            page: unsafe { pg_sys::BufferGetPage(self.buf) },
            _lock: PhantomData,
        }
    }

    pub fn block(&self) -> pg_sys::BlockNumber {
        // SAFETY: the buffer is pinned.
        unsafe { pg_sys::BufferGetBlockNumber(self.buf) }
    }
}

impl Locked<Exclusive> {
    /// A new block at the end of the main fork (or, for `INIT_FORKNUM`, of
    /// that fork), locked exclusively.
    ///
    /// # Safety
    /// `index` must be an open index relation.
    pub unsafe fn extend(index: pg_sys::Relation, fork: pg_sys::ForkNumber::Type) -> Locked<Exclusive> {
        pg_sys::LockRelationForExtension(index, pg_sys::ExclusiveLock as i32);
        let buf = pin(index, fork, INVALID_BLOCK); // P_NEW
        pg_sys::LockBuffer(buf, pg_sys::BUFFER_LOCK_EXCLUSIVE as i32);
        pg_sys::UnlockRelationForExtension(index, pg_sys::ExclusiveLock as i32);
        Locked {
            buf,
            _mode: PhantomData,
        }
    }

    /// Block `blk` locked exclusively if it is still free (deleted, or never
    /// written) and no one else holds it: free-space information is a hint.
    ///
    /// # Safety
    /// `index` must be an open index relation with more than `blk` blocks.
    unsafe fn claim_free(index: pg_sys::Relation, blk: pg_sys::BlockNumber) -> Option<Locked<Exclusive>> {
        let buf = pin(index, pg_sys::ForkNumber::MAIN_FORKNUM, blk);
        if pg_sys::ConditionalLockBuffer(buf) {
            let b = Locked::<Exclusive> {
                buf,
                _mode: PhantomData,
            };
            let page = b.page();
            if page.is_new() || page.kind() == Some(PageKind::Deleted) {
                return Some(b);
            }
            return None; // dropping `b` unlocks and releases
        }
        pg_sys::ReleaseBuffer(buf);
        None
    }
}

impl<M: LockMode> Drop for Locked<M> {
    fn drop(&mut self) {
        // SAFETY: `buf` is pinned and locked by this guard.
        unsafe { pg_sys::UnlockReleaseBuffer(self.buf) }
    }
}

// ---------------------------------------------------------------------------
// Pages

/// A page to read, valid while the lock (or writer) it borrows lives.
#[derive(Clone, Copy)]
pub struct PageRef<'a> {
    page: pg_sys::Page,
    _lock: PhantomData<&'a ()>,
}

impl<'a> PageRef<'a> {
    fn header(&self) -> &'a pg_sys::PageHeaderData {
        // SAFETY: a buffer page starts with its header.
        unsafe { &*(self.page as *const pg_sys::PageHeaderData) }
    }

    /// Whether the page is all zeros (extended, never written).
    pub fn is_new(&self) -> bool {
        self.header().pd_upper == 0
    }

    /// The page's LSN.
    pub fn lsn(&self) -> u64 {
        let h = self.header();
        ((h.pd_lsn.xlogid as u64) << 32) | h.pd_lsn.xrecoff as u64
    }

    /// The special space, if the page is one of ours.
    pub fn opaque(&self) -> Option<PageOpaque> {
        if self.is_new() || self.header().pd_special as usize != pg_sys::BLCKSZ as usize - SPECIAL_SIZE {
            return None;
        }
        // SAFETY: the special space is SPECIAL_SIZE bytes inside the page.
        let o = unsafe {
            std::ptr::read_unaligned(
                (self.page as *const u8).add(pg_sys::BLCKSZ as usize - SPECIAL_SIZE) as *const PageOpaque
            )
        };
        (o.page_id == PAGE_ID).then_some(o)
    }

    /// The page kind, `None` for a new (all-zero) or foreign page.
    pub fn kind(&self) -> Option<PageKind> {
        PageKind::from_raw(self.opaque()?.kind)
    }

    /// The raw kind of a page of ours (for error messages about unknown kinds).
    pub fn raw_kind(&self) -> u16 {
        self.opaque().map_or(0, |o| o.kind)
    }

    /// The next block of the page's chain.
    pub fn next(&self) -> pg_sys::BlockNumber {
        self.opaque().map_or(INVALID_BLOCK, |o| o.next)
    }

    /// The generation a generation page belongs to.
    pub fn generation(&self) -> u32 {
        self.opaque().map_or(0, |o| o.generation)
    }

    /// Whether this is a page of the given kind and generation.
    pub fn is_of(&self, kind: PageKind, generation: u32) -> bool {
        self.kind() == Some(kind) && self.generation() == generation
    }

    /// The contents recorded by [`PageMut::set_contents`] (up to `pd_lower`).
    pub fn contents(&self) -> &'a [u8] {
        let len = (self.header().pd_lower as usize)
            .saturating_sub(HEADER_SIZE)
            .min(page_capacity());
        // SAFETY: the contents lie between the header and the special space.
        unsafe { std::slice::from_raw_parts((self.page as *const u8).add(HEADER_SIZE), len) }
    }

    /// Free space for one more item, as `PageGetFreeSpace`.
    pub fn free_space(&self) -> usize {
        // SAFETY: a valid page.
        unsafe { pg_sys::PageGetFreeSpace(self.page) }
    }

    /// Whether an item of `len` bytes fits.
    pub fn fits(&self, len: usize) -> bool {
        self.free_space() >= (len + 7) & !7
    }

    /// The (offset, bytes) of the page's normal items.
    pub fn items(&self) -> impl Iterator<Item = (u16, &'a [u8])> + 'a {
        let page = self.page;
        // SAFETY: line pointers and items lie inside the locked page.
        let n = unsafe { pg_sys::PageGetMaxOffsetNumber(page) };
        (1..=n).filter_map(move |off| unsafe {
            let id = pg_sys::PageGetItemId(page, off);
            if (*id).lp_flags() != pg_sys::LP_NORMAL {
                return None;
            }
            let len = (*id).lp_len() as usize;
            let item = pg_sys::PageGetItem(page, id) as *const u8;
            Some((off, std::slice::from_raw_parts(item, len)))
        })
    }
}

/// A registered page image to change, valid while the writer it borrows.
pub struct PageMut<'a> {
    page: pg_sys::Page,
    _writer: PhantomData<&'a mut PageWriter>,
}

impl PageMut<'_> {
    pub fn as_ref(&self) -> PageRef<'_> {
        PageRef {
            page: self.page,
            _lock: PhantomData,
        }
    }

    fn opaque_mut(&mut self) -> &mut PageOpaque {
        // SAFETY: an initialised page of ours has its special space there.
        unsafe { &mut *((self.page as *mut u8).add(pg_sys::BLCKSZ as usize - SPECIAL_SIZE) as *mut PageOpaque) }
    }

    /// Initialises the page as an empty page of this kind.
    pub fn init(&mut self, kind: PageKind) {
        // SAFETY: the page image is BLCKSZ bytes.
        unsafe { pg_sys::PageInit(self.page, pg_sys::BLCKSZ as usize, SPECIAL_SIZE) };
        *self.opaque_mut() = PageOpaque {
            next: INVALID_BLOCK,
            generation: 0,
            reserved: 0,
            kind: kind as u16,
            page_id: PAGE_ID,
        };
    }

    pub fn set_next(&mut self, blk: pg_sys::BlockNumber) {
        self.opaque_mut().next = blk;
    }

    pub fn set_generation(&mut self, generation: u32) {
        self.opaque_mut().generation = generation;
    }

    /// Adds an item; false when it does not fit.
    pub fn add_item(&mut self, bytes: &[u8]) -> bool {
        if !self.as_ref().fits(bytes.len()) {
            return false;
        }
        // SAFETY: the item fits the page.
        let off = unsafe {
            pg_sys::PageAddItemExtended(
                self.page,
                bytes.as_ptr() as pg_sys::Item,
                bytes.len(),
                pg_sys::InvalidOffsetNumber,
                0,
            )
        };
        off != pg_sys::InvalidOffsetNumber
    }

    /// Removes these items.
    pub fn delete_items(&mut self, offsets: &mut [pg_sys::OffsetNumber]) {
        // SAFETY: the offsets are of items of this page.
        unsafe { pg_sys::PageIndexMultiDelete(self.page, offsets.as_mut_ptr(), offsets.len() as i32) }
    }

    /// Sets the page's contents (at most [`page_capacity`] bytes) and
    /// `pd_lower` just past them.
    pub fn set_contents(&mut self, bytes: &[u8]) {
        assert!(bytes.len() <= page_capacity());
        // SAFETY: the contents fit between header and special space.
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), (self.page as *mut u8).add(HEADER_SIZE), bytes.len());
            (*(self.page as *mut pg_sys::PageHeaderData)).pd_lower = (HEADER_SIZE + bytes.len()) as u16;
        }
    }
}

// ---------------------------------------------------------------------------
// Writing

/// A registered page of a [`PageWriter`].
#[derive(Clone, Copy)]
pub struct Slot(usize);

/// The one way pages are changed: a GenericXLog record over up to four
/// exclusively locked buffers. `register` takes a buffer; `page` lends its
/// image to modify; `finish` writes the record (and marks the buffers
/// dirty); dropping it unfinished aborts the record, leaving the pages as
/// they were. The buffers are released after the record, when the writer
/// is dropped.
pub struct PageWriter {
    state: *mut pg_sys::GenericXLogState,
    buffers: Vec<(Locked<Exclusive>, pg_sys::Page)>,
}

impl PageWriter {
    /// Starts a record for `index`.
    ///
    /// # Safety
    /// `index` must be an open index relation.
    pub unsafe fn start(index: pg_sys::Relation) -> PageWriter {
        PageWriter {
            state: pg_sys::GenericXLogStart(index),
            buffers: Vec::new(),
        }
    }

    /// Registers a buffer; `full` logs a full image (for new or
    /// re-initialised pages).
    pub fn register(&mut self, buffer: Locked<Exclusive>, full: bool) -> Slot {
        assert!(self.buffers.len() < 4, "GenericXLog takes at most four pages");
        let flags = if full {
            pg_sys::GENERIC_XLOG_FULL_IMAGE as i32
        } else {
            0
        };
        // SAFETY: the record is started and the buffer locked exclusively.
        let page = unsafe { pg_sys::GenericXLogRegisterBuffer(self.state, buffer.buf, flags) };
        self.buffers.push((buffer, page));
        Slot(self.buffers.len() - 1)
    }

    /// The image of a registered page.
    pub fn page(&mut self, slot: Slot) -> PageMut<'_> {
        PageMut {
            page: self.buffers[slot.0].1,
            _writer: PhantomData,
        }
    }

    /// Registers a buffer and initialises its page as `kind` (a full image).
    pub fn register_new(&mut self, buffer: Locked<Exclusive>, kind: PageKind) -> Slot {
        let s = self.register(buffer, true);
        self.page(s).init(kind);
        s
    }

    /// The block of a registered page.
    pub fn block(&self, slot: Slot) -> pg_sys::BlockNumber {
        self.buffers[slot.0].0.block()
    }

    /// Writes the record and keeps the page of `slot` locked (the others
    /// are released): for walking a chain page by page.
    pub fn finish_keeping(mut self, slot: Slot) -> Locked<Exclusive> {
        let state = std::mem::replace(&mut self.state, std::ptr::null_mut());
        // SAFETY: the record was started and not finished.
        unsafe { pg_sys::GenericXLogFinish(state) };
        let mut buffers = std::mem::take(&mut self.buffers);
        buffers.swap_remove(slot.0).0
        // the other buffers drop here: unlocked and released
    }

    /// Writes the record.
    pub fn finish(mut self) {
        let state = std::mem::replace(&mut self.state, std::ptr::null_mut());
        // SAFETY: the record was started and not finished.
        unsafe { pg_sys::GenericXLogFinish(state) };
        // `self` drops here: buffers are unlocked and released.
    }
}

impl Drop for PageWriter {
    fn drop(&mut self) {
        if !self.state.is_null() {
            // SAFETY: the record was started and not finished.
            unsafe { pg_sys::GenericXLogAbort(self.state) };
            self.state = std::ptr::null_mut();
        }
        // Locked's drop releases each buffer.
    }
}

// ---------------------------------------------------------------------------
// Allocation and passes

/// A page to write, locked exclusively: a free one from the free-space map
/// (a deleted page, or one extended but never written), else a new block.
///
/// # Safety
/// `index` must be an open index relation; no page lock of the index held
/// except the metapage's.
pub unsafe fn new_page(index: pg_sys::Relation) -> Locked<Exclusive> {
    loop {
        let blk = pg_sys::GetFreeIndexPage(index);
        if blk == INVALID_BLOCK {
            return Locked::extend(index, pg_sys::ForkNumber::MAIN_FORKNUM);
        }
        if let Some(b) = Locked::claim_free(index, blk) {
            return b;
        }
    }
}

/// Marks pages free (four to a WAL record) and records them in the
/// free-space map: those that, under their exclusive lock, still pass
/// `still_free` (they were chosen without it).
///
/// # Safety
/// `index` must be an open index relation; `blocks` are blocks of it.
pub unsafe fn free_pages(
    index: pg_sys::Relation,
    blocks: &[pg_sys::BlockNumber],
    still_free: impl Fn(PageRef) -> bool,
) {
    for chunk in blocks.chunks(4) {
        let mut w = PageWriter::start(index);
        let mut freed = Vec::with_capacity(4);
        for &blk in chunk {
            let b = Locked::<Exclusive>::read(index, blk);
            if still_free(b.page()) {
                w.register_new(b, PageKind::Deleted);
                freed.push(blk);
            }
        }
        if freed.is_empty() {
            continue; // the empty record is aborted
        }
        w.finish();
        for blk in freed {
            pg_sys::RecordFreeIndexPage(index, blk);
        }
    }
}

/// Every block after the metapage, in order: the one pass over an index's
/// pages. `vacuum_delay` calls `vacuum_delay_point` before each.
///
/// # Safety
/// `index` must be an open index relation.
pub unsafe fn blocks(index: pg_sys::Relation, vacuum_delay: bool) -> impl Iterator<Item = pg_sys::BlockNumber> {
    (1..nblocks(index)).inspect(move |_| {
        if vacuum_delay {
            // SAFETY: called from a backend.
            unsafe { pg_sys::vacuum_delay_point() }
        }
    })
}

/// [`blocks`], each locked in mode `M` in its turn (one page at a time).
///
/// # Safety
/// `index` must be an open index relation.
pub unsafe fn pages<M: LockMode>(
    index: pg_sys::Relation,
    vacuum_delay: bool,
) -> impl Iterator<Item = (pg_sys::BlockNumber, Locked<M>)> {
    // SAFETY: the blocks are blocks of the index.
    blocks(index, vacuum_delay).map(move |blk| (blk, unsafe { Locked::<M>::read(index, blk) }))
}

/// Writes a chain of new pages of one kind and generation: items
/// ([`ChainWriter::add_item`]) or whole contents ([`ChainWriter::add_contents`]).
/// Each page is one WAL record (a full image), written when the next page
/// is started (its block is the page's `next`) or at [`ChainWriter::finish`].
pub struct ChainWriter {
    index: pg_sys::Relation,
    kind: PageKind,
    generation: u32,
    cur: Option<PageWriter>,
    /// The chain's first block ([`INVALID_BLOCK`] while empty).
    pub head: pg_sys::BlockNumber,
    /// Every block written.
    pub blocks: Vec<pg_sys::BlockNumber>,
    /// Free blocks to use first, lowest last (see [`ChainWriter::with_free`]).
    free: Vec<pg_sys::BlockNumber>,
}

const CUR: Slot = Slot(0);

impl ChainWriter {
    pub fn new(index: pg_sys::Relation, kind: PageKind, generation: u32) -> ChainWriter {
        ChainWriter {
            index,
            kind,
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

    /// # Safety
    /// As [`new_page`].
    unsafe fn allocate(&mut self) -> Locked<Exclusive> {
        while let Some(blk) = self.free.pop() {
            if let Some(b) = Locked::claim_free(self.index, blk) {
                return b;
            }
        }
        new_page(self.index)
    }

    /// Starts a new page, linking the current one to it.
    ///
    /// # Safety
    /// As [`new_page`].
    pub unsafe fn new_page(&mut self) {
        let b = self.allocate();
        let blk = b.block();
        if let Some(mut w) = self.cur.take() {
            w.page(CUR).set_next(blk);
            w.finish();
        }
        let mut w = PageWriter::start(self.index);
        let s = w.register_new(b, self.kind);
        w.page(s).set_generation(self.generation);
        if self.head == INVALID_BLOCK {
            self.head = blk;
        }
        self.blocks.push(blk);
        self.cur = Some(w);
    }

    /// The most bytes an item added to the current page may have (0 when
    /// there is no current page).
    pub fn room(&mut self) -> usize {
        match &mut self.cur {
            Some(w) => w.page(CUR).as_ref().free_space() & !7,
            None => 0,
        }
    }

    /// Adds an item (to a new page when it does not fit); returns its block.
    ///
    /// # Safety
    /// As [`new_page`].
    pub unsafe fn add_item(&mut self, bytes: &[u8]) -> pg_sys::BlockNumber {
        if self.room() < bytes.len() {
            self.new_page();
        }
        let w = self.cur.as_mut().unwrap();
        if !w.page(CUR).add_item(bytes) {
            raise(
                PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED,
                format!("vocabtree: an item of {} bytes does not fit a page", bytes.len()),
            );
        }
        w.block(CUR)
    }

    /// Fills a new page's contents with `bytes` (at most [`page_capacity`]).
    ///
    /// # Safety
    /// As [`new_page`].
    pub unsafe fn add_contents(&mut self, bytes: &[u8]) {
        self.new_page();
        self.cur.as_mut().unwrap().page(CUR).set_contents(bytes);
    }

    /// Adds a sorted list of (TID, value) pairs as segments of `tag`, cut to
    /// fill pages; returns the block of the first segment ([`INVALID_BLOCK`]
    /// for an empty list).
    ///
    /// # Safety
    /// As [`new_page`].
    pub unsafe fn add_segments(&mut self, tag: u32, pairs: &[(u64, u64)]) -> pg_sys::BlockNumber {
        let this = std::cell::RefCell::new(self);
        pgmotion_core::index::cut_segments(
            tag,
            pairs,
            || this.borrow_mut().room(),
            // SAFETY: as this function.
            || unsafe { this.borrow_mut().new_page() },
            |seg| unsafe { this.borrow_mut().add_item(seg) },
        )
        .unwrap_or(INVALID_BLOCK)
    }

    /// Writes the last page; returns the head, the blocks written and the
    /// free blocks not used.
    pub fn finish(mut self) -> (pg_sys::BlockNumber, Vec<pg_sys::BlockNumber>, Vec<pg_sys::BlockNumber>) {
        if let Some(w) = self.cur.take() {
            w.finish();
        }
        (
            self.head,
            std::mem::take(&mut self.blocks),
            std::mem::take(&mut self.free),
        )
    }
}
