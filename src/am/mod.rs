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
//! [`PageOpaque`]: the page kind (`flags`) and the magic [`PAGE_ID`].
//!
//! * **Block 0, the metapage** ([`META_FLAG`]). Its contents (right after
//!   the page header, `pd_lower` just past them) are a [`MetaData`]: magic,
//!   format [`VERSION`], the heap's primary-key column (attribute number and
//!   type), whether clips are segmented, where the tree is
//!   (`tree_start`, `tree_nblocks`, `tree_nbytes`, `tree_nodes`), a
//!   `tree_version` that changes whenever a tree is written, and the block
//!   inserts go to (`insert_target`).
//! * **Tree pages** ([`TREE_FLAG`]), `tree_nblocks` consecutive blocks from
//!   `tree_start`: the vocabulary tree as one byte stream split over the
//!   pages' contents (`pd_lower` marks the end of each page's share), node
//!   after node in arena order, [`NODE_BYTES`] bytes each, little-endian:
//!   exemplar pose (u64), parent (u32, `u32::MAX` for the root), first child
//!   (u32), number of children (u32), build frames (u32, saturated). Tree
//!   pages never change once written; a new tree (built by `VACUUM` for an
//!   index created on an empty table) is written to new blocks and the
//!   metapage switched to it in one WAL record.
//! * **Clip pages** ([`CLIP_FLAG`]): every other block. Their items are
//!   clip entries ([`ClipEntry`]), one per indexed row (or several *parts*
//!   for a clip with very many distinct poses): the heap TID, the clip's
//!   primary key, the part number and count, and the clip's units — its
//!   distinct poses in ascending order, each with the frames (or, with
//!   segmentation, the runs) it counts in scoring and how many times the
//!   build-frame sampling picks it (the core's `sample_build_segments`
//!   under the index's sampling options: the tree is built from these) —
//!   as varints, poses delta-coded. This
//!   is the clip's posting data: the `(node, count)` lists of the scoring
//!   follow from it through the tree (see [`scan`] for why the index keeps
//!   it per clip rather than per leaf).
//!
//! Statistics (N, N_i) are not stored: they are counted from the entries
//! when the index is read, so an insert touches one clip page (and, when it
//! needs a new page, the metapage) and nothing else. "Current statistics"
//! are those of the entries present: after `VACUUM` removed the dead ones,
//! exactly those of the table's rows.
//!
//! # WAL and locking
//!
//! Every change to a page goes through a [`PageWriter`], the one guard type
//! that starts a GenericXLog record, hands out the registered pages, and
//! finishes the record (or aborts it when dropped unfinished, e.g. when an
//! error unwinds). Buffers are locked exclusively before they are
//! registered and released after the record is finished. Lock order: the
//! metapage before any other page; no one holds two clip pages at once.

pub mod build;
pub mod check;
pub mod cost;
pub mod handler;
pub mod insert;
pub mod options;
pub mod scan;
mod oracle_tests;
pub mod vacuum;

use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;
use pgmotion_core::Pose;

use crate::pose::raise;

/// Magic in every page's special space.
pub const PAGE_ID: u16 = 0xB0C5;
/// Magic of the metapage contents.
pub const META_MAGIC: u32 = 0x564F_4354; // "VOCT"
/// On-disk format version.
pub const VERSION: u32 = 1;
/// Page kinds.
pub const META_FLAG: u16 = 1;
pub const TREE_FLAG: u16 = 2;
pub const CLIP_FLAG: u16 = 4;
/// A page no longer in use (an old tree's pages).
pub const DELETED_FLAG: u16 = 8;
/// Bytes per tree node on disk.
pub const NODE_BYTES: usize = 24;
/// Most bytes of units one clip entry part holds, so that parts pack pages.
pub const PART_BYTES: usize = 2000;
/// The metapage's block.
pub const META_BLOCK: pg_sys::BlockNumber = 0;
pub const INVALID_BLOCK: pg_sys::BlockNumber = pg_sys::InvalidBlockNumber;

/// Special space of every page.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct PageOpaque {
    pub flags: u16,
    pub page_id: u16,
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
    pub tree_start: u32,
    pub tree_nblocks: u32,
    pub tree_nbytes: u32,
    pub tree_nodes: u32,
    pub tree_version: u32,
    pub insert_target: u32,
    /// Build frames the stored tree was built from.
    pub tree_frames: u64,
}

impl MetaData {
    /// The metapage of a new index, without a tree or clip pages yet.
    pub fn new(pk_attnum: i16, pk_type: pg_sys::Oid, segmentation: bool) -> MetaData {
        MetaData {
            magic: META_MAGIC,
            version: VERSION,
            pk_attnum,
            segmentation: segmentation as u8,
            _pad: 0,
            pk_type: pk_type.to_u32(),
            tree_start: INVALID_BLOCK,
            tree_nblocks: 0,
            tree_nbytes: 0,
            tree_nodes: 0,
            tree_version: 0,
            insert_target: INVALID_BLOCK,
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
    raise(PgSqlErrorCode::ERRCODE_INDEX_CORRUPTED, format!("vocabtree index \"{index}\" is damaged: {what}"))
}

/// A pinned, locked buffer, released on drop.
pub struct LockedBuffer {
    pub buf: pg_sys::Buffer,
}

impl LockedBuffer {
    /// Reads block `blk` of `index` and locks it (`BUFFER_LOCK_SHARE` or
    /// `BUFFER_LOCK_EXCLUSIVE`).
    pub unsafe fn read(index: pg_sys::Relation, blk: pg_sys::BlockNumber, mode: u32) -> LockedBuffer {
        let buf = pg_sys::ReadBufferExtended(
            index,
            pg_sys::ForkNumber::MAIN_FORKNUM,
            blk,
            pg_sys::ReadBufferMode::RBM_NORMAL,
            std::ptr::null_mut(),
        );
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
        PageWriter { state: pg_sys::GenericXLogStart(index), buffers: Vec::new() }
    }

    /// Registers a buffer locked exclusively; returns the page to change.
    /// `full` logs a full image (for new or re-initialised pages).
    pub unsafe fn register(&mut self, buffer: LockedBuffer, full: bool) -> pg_sys::Page {
        assert!(self.buffers.len() < 4, "GenericXLog takes at most four pages");
        let flags = if full { pg_sys::GENERIC_XLOG_FULL_IMAGE as i32 } else { 0 };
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
    if page_flags(page) != META_FLAG {
        corrupt(name, "block 0 is not a metapage");
    }
    let m = std::ptr::read_unaligned(pg_sys::PageGetContents(page) as *const MetaData);
    if m.magic != META_MAGIC {
        corrupt(name, "bad metapage magic");
    }
    if m.version != VERSION {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!("vocabtree index \"{name}\" has format version {}, this pgmotion reads {VERSION}: REINDEX it", m.version),
        );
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
    std::ffi::CStr::from_ptr((*(*rel).rd_rel).relname.data.as_ptr()).to_string_lossy().into_owned()
}

// ---------------------------------------------------------------------------
// Tree encoding

/// The tree as the bytes of its pages.
pub fn encode_tree(tree: &pgmotion_core::vocabtree::VocabTree) -> Vec<u8> {
    let mut out = Vec::with_capacity(tree.nodes.len() * NODE_BYTES);
    for n in &tree.nodes {
        out.extend_from_slice(&n.exemplar.bits().to_le_bytes());
        out.extend_from_slice(&n.parent.to_le_bytes());
        out.extend_from_slice(&n.first_child.to_le_bytes());
        out.extend_from_slice(&n.num_children.to_le_bytes());
        out.extend_from_slice(&(n.build_frames.min(u32::MAX as u64) as u32).to_le_bytes());
    }
    out
}

/// The tree from the bytes of its pages, checked for well-formedness.
pub fn decode_tree(bytes: &[u8]) -> Result<pgmotion_core::vocabtree::VocabTree, String> {
    use pgmotion_core::vocabtree::{BuildStats, Node, TreeParams, VocabTree};
    if bytes.is_empty() || bytes.len() % NODE_BYTES != 0 {
        return Err(format!("tree has {} bytes, not a positive multiple of {NODE_BYTES}", bytes.len()));
    }
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let mut nodes: Vec<Node> = Vec::with_capacity(bytes.len() / NODE_BYTES);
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
    }
    let tree = VocabTree { nodes, params: TreeParams::default(), stats: BuildStats::default() };
    tree.validate()?;
    Ok(tree)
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
        Some(ClipEntry { block, offset, part, nparts, key, units })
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
    m.into_iter().map(|(p, (c, s))| (p, sat(c), sat(s).min(sat(c)))).collect()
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
        raise(PgSqlErrorCode::ERRCODE_PROGRAM_LIMIT_EXCEEDED, "vocabtree: clip has too many distinct poses");
    }
    parts
        .into_iter()
        .enumerate()
        .map(|(i, units)| ClipEntry { block, offset, part: i as u16, nparts, key, units })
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
        let units: Vec<Unit> = (0..5000u64).map(|i| (i * 7919 % (1 << 39), (i % 13 + 1) as u32, (i % 3 + 1).min(i % 13 + 1) as u32)).collect();
        let mut sorted = units.clone();
        sorted.sort();
        sorted.dedup_by_key(|u| u.0);
        let tid = ClipEntry { block: 70000, offset: 3, part: 0, nparts: 1, key: -5, units: vec![] }.tid();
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
}
