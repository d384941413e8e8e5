//! The metapage (block 0): its contents, reading them checked, and the one
//! read-modify-write of them ([`update_meta`]).

use pgmotion_core::features::sets::FeatureSet;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::heap::rel_name;
use super::page::{
    corrupt, nblocks, Exclusive, Locked, PageKind, PageMut, PageRef, PageWriter, Share, INVALID_BLOCK, META_BLOCK,
};
use crate::pose::raise;

/// Magic of the metapage contents.
pub const META_MAGIC: u32 = 0x564F_4354; // "VOCT"
/// On-disk format version. 3: the page id in the last two bytes of the
/// special space. 4: posting lists by clip ordinal, a clip table and
/// forward records per generation (a search reads single clips).
pub const VERSION: u32 = 4;

/// Metapage contents (right after the page header, `pd_lower` just past
/// them).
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
    /// Changes whenever a new tree is adopted.
    pub tree_version: u32,
    pub posting_head: u32,
    pub directory_head: u32,
    /// The pending page inserts go to.
    pub insert_target: u32,
    /// The highest generation number a build or merge has started (one that
    /// did not finish leaves pages of a number never reused).
    pub last_generation: u32,
    /// Clips in the generation.
    pub generation_clips: u64,
    /// Build frames the stored tree was built from.
    pub tree_frames: u64,
    /// The features the index keeps (bit i−1 = F_i; the `features` option
    /// at build time): every pose is projected onto them first.
    pub features: u64,
    /// The generation's clip table and forward records.
    pub clips_head: u32,
    pub forward_head: u32,
}

const _: () = assert!(std::mem::size_of::<MetaData>() == 80);
const _: () = assert!(std::mem::offset_of!(MetaData, version) == 4);
const _: () = assert!(std::mem::size_of::<MetaData>() <= super::page::page_capacity());

impl MetaData {
    /// The metapage of a new index, without a tree or pending pages yet.
    pub fn new(pk_attnum: i16, pk_type: pg_sys::Oid, segmentation: bool, features: FeatureSet) -> MetaData {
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
            features: features.mask(),
            clips_head: INVALID_BLOCK,
            forward_head: INVALID_BLOCK,
        }
    }

    /// The features the index keeps.
    pub fn features(&self) -> FeatureSet {
        FeatureSet::from_mask(self.features).unwrap_or_default()
    }

    pub fn segmented(&self) -> bool {
        self.segmentation != 0
    }

    pub fn pk_type(&self) -> pg_sys::Oid {
        pg_sys::Oid::from(self.pk_type)
    }
}

/// Reads the metapage (share lock, released at once).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn read_meta(index: pg_sys::Relation) -> MetaData {
    let name = rel_name(index);
    if nblocks(index) == 0 {
        corrupt(&name, "it has no metapage");
    }
    let b = Locked::<Share>::read(index, META_BLOCK);
    meta_of(&name, b.page())
}

/// The metapage contents of a page, checked: an index of another format
/// version is an error that says to REINDEX it.
pub fn meta_of(name: &str, page: PageRef) -> MetaData {
    let bytes = page.contents();
    if page.is_new() || bytes.len() < std::mem::size_of::<MetaData>() {
        corrupt(name, "block 0 is not a metapage");
    }
    // SAFETY: the contents hold a MetaData's bytes.
    let m = unsafe { std::ptr::read_unaligned(bytes.as_ptr() as *const MetaData) };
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
    if page.kind() != Some(PageKind::Meta) {
        corrupt(name, "block 0 is not a metapage");
    }
    m
}

/// Writes metapage contents into a (registered) page.
pub fn write_meta(page: &mut PageMut, m: &MetaData) {
    // SAFETY: MetaData is plain old data.
    let bytes =
        unsafe { std::slice::from_raw_parts(m as *const MetaData as *const u8, std::mem::size_of::<MetaData>()) };
    page.set_contents(bytes);
}

/// Initialises a locked new block 0 (of the main or the init fork) as the
/// metapage of a new index.
///
/// # Safety
/// `index` must be an open index relation and `b` its block 0.
pub unsafe fn init_meta(index: pg_sys::Relation, b: Locked<Exclusive>, m: &MetaData) {
    let mut w = PageWriter::start(index);
    let s = w.register_new(b, PageKind::Meta);
    write_meta(&mut w.page(s), m);
    w.finish();
}

/// The one read-modify-write of the metapage: under its exclusive lock,
/// applies `f` and writes the result in one WAL record.
///
/// # Safety
/// `index` must be an open vocabtree index relation, and the caller hold no
/// other page lock of it (the metapage comes first).
pub unsafe fn update_meta<R>(index: pg_sys::Relation, f: impl FnOnce(&mut MetaData) -> R) -> R {
    let mb = Locked::<Exclusive>::read(index, META_BLOCK);
    let mut m = meta_of(&rel_name(index), mb.page());
    let r = f(&mut m);
    let mut w = PageWriter::start(index);
    let s = w.register(mb, false);
    write_meta(&mut w.page(s), &m);
    w.finish();
    r
}
