//! Reading a vocabtree index into memory, with each backend's cache, and
//! the reader interlock between searches and `VACUUM`. (A search for the
//! best few clips reads in place instead, [`super::view`]; this is the
//! reader of the searches that rank every clip, of VACUUM's merge and of
//! `motion_index_check`.)
//!
//! The index is read page by page (share locks, one page at a time; see
//! the protocol in the module `am`'s documentation): the generation's tree
//! (with N_i), its directory and every leaf's posting list, giving each
//! clip's (leaf, m) counts and, summed up the tree, its `(node, m_i)` list;
//! then the pending entries, whose units descend the tree. Together they
//! are one posting source (the core's `index::Postings`): N and N_i of the
//! generation plus the pending clips, and every clip's ‖d‖₁ under them.
//!
//! w_i = ln(N/N_i) changes with every insert, so every clip's norm changes
//! too: an exact score needs every clip's counts, which is why a search
//! reads all posting lists rather than only those of the query's leaves
//! (the backend's cache makes that a one-off per generation).
//!
//! Each backend caches what it decoded, per index: the generation (by its
//! number: a generation never changes) and each pending page's entries (by
//! the page's LSN), and the posting source as a whole while nothing changed.
//! Every search re-reads the metapage and every pending page's LSN, so a
//! committed insert is always seen.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use pgmotion_core::index::{build_points, build_tree, group_clips, ClipEntry, ClipRef, Generation, Postings};
use pgmotion_core::scoring::{node_counts, MemIndex};
use pgmotion_core::vocabtree::VocabTree;
use pgmotion_core::Pose;
use pgrx::pg_sys;
use pgrx::PgSqlErrorCode;

use super::generation::read_generation;
use super::heap::rel_name;
use super::meta::{read_meta, MetaData};
use super::options;
use super::page::{corrupt, nblocks, META_BLOCK};
use super::pending::{for_each_pending_page, page_entries};
use crate::pose::raise;

/// An index as read into memory.
pub struct Contents {
    pub tree: Rc<VocabTree>,
    /// The tree was built in memory (the index has none stored yet).
    pub provisional: bool,
    pub generation: Option<Rc<Generation>>,
    /// Every clip; clip id k of `postings` is `clips[k]`.
    pub clips: Vec<ClipRef>,
    pub postings: Postings,
    pub segmentation: bool,
    pub meta: MetaData,
    pub pages: usize,
    /// w_i of every node under these statistics, once a search needed them.
    pub weights: std::cell::OnceCell<Rc<Vec<f64>>>,
    /// Whether some leaf is reached by every clip, under these statistics.
    pub every_clip_leaf: std::cell::OnceCell<bool>,
    /// Every clip's norm under statistics given to a search (their
    /// fingerprint, the norms), kept for the next search with the same
    /// statistics ([`super::statistics::candidates`]).
    pub given_norms: std::cell::RefCell<Option<(u64, Rc<Vec<f64>>)>>,
}

impl Contents {
    /// The (node, count) list of a clip's poses (n_i of a query, m_i of a
    /// clip), as [`query_counts`] gives it.
    pub fn query_counts(&self, query: &[Pose]) -> Vec<(u32, u64)> {
        query_counts(&self.tree, &self.meta, query)
    }
}

/// The (node, count) list of a clip's poses under an index's tree and
/// settings: the poses projected onto the index's features first, made
/// units with its segmentation setting.
pub fn query_counts(tree: &VocabTree, meta: &MetaData, query: &[Pose]) -> Vec<(u32, u64)> {
    counts_in(tree, meta, query)
}

/// As [`query_counts`], descending through any vocabulary over the tree
/// (a memoized one).
pub fn counts_in<V: pgmotion_core::scoring::Vocabulary + ?Sized>(
    tree: &V,
    meta: &MetaData,
    query: &[Pose],
) -> Vec<(u32, u64)> {
    node_counts(tree, &units_in(meta, query))
}

/// A clip's poses as an index's tree counts them: projected onto the
/// index's features, made units with its segmentation setting.
pub fn units_in(meta: &MetaData, query: &[Pose]) -> Vec<(Pose, u32)> {
    let features = meta.features();
    // A whole-body index keeps every feature: no copy of the query.
    let projected;
    let query = if features.is_whole_body() {
        query
    } else {
        projected = features.project_all(query);
        &projected
    };
    pgmotion_core::segment::units(query, meta.segmented())
}

#[derive(Default)]
struct Cache {
    relnode: u32,
    generation: Option<Rc<Generation>>,
    pages: HashMap<u32, (u64, Rc<Vec<ClipEntry>>)>,
    signature: Vec<(u32, u64)>,
    contents: Option<Rc<Contents>>,
}

thread_local! {
    static CACHE: RefCell<HashMap<u32, Cache>> = RefCell::new(HashMap::new());
}

/// The generation changed while it was read: read the metapage again.
struct Changed;

/// The generation the metapage names: from the cache, else read.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn generation_of(
    index: pg_sys::Relation,
    meta: &MetaData,
    cached: Option<&Rc<Generation>>,
) -> Result<Option<Rc<Generation>>, Changed> {
    if meta.generation == 0 {
        return Ok(None);
    }
    if let Some(g) = cached.filter(|g| g.number == meta.generation) {
        return Ok(Some(g.clone()));
    }
    match read_generation(index, meta) {
        Ok(g) => Ok(Some(Rc::new(g))),
        Err(_) if read_meta(index).generation != meta.generation => Err(Changed),
        Err(e) => corrupt(&rel_name(index), e),
    }
}

/// The index's contents, from the backend's cache where nothing changed.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn read_contents(index: pg_sys::Relation) -> Rc<Contents> {
    let name = rel_name(index);
    let oid = (*index).rd_id.to_u32();
    let relnode = (*index).rd_node.relNode.to_u32();
    let cacheable = (*(*index).rd_rel).relpersistence == pg_sys::RELPERSISTENCE_PERMANENT as std::ffi::c_char;
    CACHE.with(|cache| {
        let mut cache = cache.borrow_mut();
        let c = cache.entry(oid).or_default();
        if !cacheable || c.relnode != relnode {
            *c = Cache {
                relnode,
                ..Cache::default()
            };
        }
        // Metapage, generation, pending pages, metapage again: start over
        // when the generation changed meanwhile.
        let mut attempt = 0;
        let (meta, generation, pages, signature, nblocks) = loop {
            attempt += 1;
            if attempt > 100 {
                raise(
                    PgSqlErrorCode::ERRCODE_OBJECT_NOT_IN_PREREQUISITE_STATE,
                    format!("vocabtree index \"{name}\" changed under every attempt to read it; try again"),
                );
            }
            let meta = read_meta(index);
            let Ok(generation) = generation_of(index, &meta, c.generation.as_ref()) else {
                continue;
            };
            let nblocks = nblocks(index);
            // Pending pages: reuse decoded entries of pages whose LSN is unchanged.
            let mut signature = Vec::new();
            let mut pending: HashMap<u32, (u64, Rc<Vec<ClipEntry>>)> = HashMap::new();
            for_each_pending_page(index, false, |blk, page| {
                let lsn = if cacheable { page.lsn() } else { 0 };
                let entries = match c.pages.get(&blk) {
                    Some((l, e)) if cacheable && *l == lsn && lsn != 0 => e.clone(),
                    _ => Rc::new(page_entries(&name, blk, page)),
                };
                signature.push((blk, lsn));
                pending.insert(blk, (lsn, entries));
            });
            if read_meta(index).generation != meta.generation {
                continue;
            }
            break (meta, generation, pending, signature, nblocks);
        };
        let same_generation = match (&generation, &c.generation) {
            (Some(a), Some(b)) => Rc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        if cacheable && same_generation && signature == c.signature && !signature.iter().any(|s| s.1 == 0) {
            if let Some(contents) = &c.contents {
                return contents.clone();
            }
        }
        let mut order: Vec<u32> = pages.keys().copied().collect();
        order.sort_unstable();
        let pending = group_clips(order.iter().flat_map(|b| pages[b].1.iter().cloned()));
        let opts = options::of(index);
        let (tree, provisional) = match &generation {
            Some(g) => (g.tree.clone(), false),
            // An index on a named vocabulary without its tree stored yet
            // (an unlogged one after a crash): the vocabulary's.
            None if options::tree_name(index).is_some() => (
                Rc::new(crate::vocabulary::index_tree(index).expect("the tree option is set")),
                true,
            ),
            None => (
                Rc::new(build_tree(
                    build_points(
                        pending.iter().map(|c| c.units.as_slice()),
                        opts.build_clips.max(0) as usize,
                    ),
                    &opts.tree_params(),
                )),
                true,
            ),
        };
        let mut clips: Vec<ClipRef> = generation.as_ref().map_or_else(Vec::new, |g| g.clips.clone());
        let mut delta = MemIndex::new(tree.nodes.len());
        for p in pending {
            // Pending entries of clips already in the generation (merged by
            // a VACUUM that has not removed them yet) count once.
            if generation.as_ref().is_some_and(|g| g.find(p.tid).is_some()) {
                continue;
            }
            delta.insert_units(&*tree, &p.core_units());
            clips.push(ClipRef { tid: p.tid, key: p.key });
        }
        let postings = Postings::new(generation.clone(), delta, tree.nodes.len());
        let contents = Rc::new(Contents {
            tree,
            provisional,
            generation: generation.clone(),
            clips,
            postings,
            segmentation: meta.segmented(),
            meta,
            pages: nblocks as usize,
            weights: std::cell::OnceCell::new(),
            every_clip_leaf: std::cell::OnceCell::new(),
            given_norms: std::cell::RefCell::new(None),
        });
        if cacheable {
            c.generation = generation;
            c.pages = pages;
            c.signature = signature;
            c.contents = Some(contents.clone());
        }
        contents
    })
}

/// The index's contents when this backend already holds them and nothing
/// changed since (same generation, same pending pages by LSN); `None`
/// otherwise, without reading anything but the metapage and the pending
/// pages' headers.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn cached_contents(index: pg_sys::Relation) -> Option<Rc<Contents>> {
    let oid = (*index).rd_id.to_u32();
    let relnode = (*index).rd_node.relNode.to_u32();
    let (contents, signature) = CACHE.with(|cache| {
        let cache = cache.borrow();
        let c = cache.get(&oid).filter(|c| c.relnode == relnode)?;
        Some((c.contents.clone()?, c.signature.clone()))
    })?;
    let meta = read_meta(index);
    if meta.generation != contents.generation.as_ref().map_or(0, |g| g.number) || meta.generation == 0 {
        return None;
    }
    let mut now = Vec::with_capacity(signature.len());
    for_each_pending_page(index, false, |blk, page| now.push((blk, page.lsn())));
    (now == signature && !now.iter().any(|s| s.1 == 0) && read_meta(index).generation == meta.generation)
        .then_some(contents)
}

// ---------------------------------------------------------------------------
// The reader interlock

/// A search's share lock on the metapage's page lock (see
/// `search::rank`), released on drop or by [`Interlock::release`].
pub struct Interlock {
    tag: Option<pg_sys::LOCKTAG>,
}

impl Interlock {
    /// Takes the interlock (not on a standby, where there is none).
    ///
    /// # Safety
    /// `index` must be an open vocabtree index relation.
    pub unsafe fn take(index: pg_sys::Relation) -> Interlock {
        let tag = (!pg_sys::RecoveryInProgress()).then(|| {
            pg_sys::LockPage(index, META_BLOCK, pg_sys::ShareLock as i32);
            // The tag LockPage used (SET_LOCKTAG_PAGE).
            let id = (*index).rd_lockInfo.lockRelId;
            pg_sys::LOCKTAG {
                locktag_field1: id.dbId.to_u32(),
                locktag_field2: id.relId.to_u32(),
                locktag_field3: META_BLOCK,
                locktag_field4: 0,
                locktag_type: pg_sys::LockTagType::LOCKTAG_PAGE as u8,
                locktag_lockmethodid: pg_sys::DEFAULT_LOCKMETHOD as u8,
            }
        });
        Interlock { tag }
    }

    /// Whether it is held (false on a standby, or once released).
    pub fn held(&self) -> bool {
        self.tag.is_some()
    }

    /// Releases it. By tag, without the relcache, since this may run when
    /// the set-returning function's memory is freed; not during transaction
    /// abort, which releases every lock itself.
    pub fn release(&mut self) {
        if let Some(tag) = self.tag.take() {
            // SAFETY: the lock was taken with this tag.
            unsafe {
                if pg_sys::IsTransactionState() {
                    pg_sys::LockRelease(&tag, pg_sys::ShareLock as i32, false);
                }
            }
        }
    }
}

impl Drop for Interlock {
    fn drop(&mut self) {
        self.release();
    }
}

/// Waits for every search that started before (`VACUUM`'s side of the
/// interlock).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn wait_for_searches(index: pg_sys::Relation) {
    pg_sys::LockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
    pg_sys::UnlockPage(index, META_BLOCK, pg_sys::ExclusiveLock as i32);
}
