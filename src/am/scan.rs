//! Reading a vocabtree index into memory, and the search functions
//! `motion_similar` and `motion_score`.
//!
//! # How a search works
//!
//! The index is read page by page (share locks, one page at a time; see
//! the protocol in the module `am`'s documentation): the generation's tree
//! (with N_i), its directory and every leaf's posting list, giving each
//! clip's (leaf, m) counts and, summed up the tree, its `(node, m_i)` list;
//! then the pending entries, whose units descend the tree. Together they
//! are one posting source ([`Postings`]): N and N_i of the generation plus
//! the pending clips, and every clip's ‖d‖₁ under them. The query's `(node,
//! n_i)` list is scored against it by the core's `FastScorer`, which
//! touches only the nodes the query reaches. The result is exactly the
//! core's score, with the statistics of the clips present.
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
//!
//! # Visibility and privileges
//!
//! Results are verified against the heap in rank order, in growing batches,
//! with the query's snapshot (following HOT chains): rows rolled back,
//! deleted, or not yet visible never appear. The caller needs SELECT on the
//! table (or on its key and pose columns); with row-level security on, the
//! keys the caller may see are read through SQL, so policies apply.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use pgmotion_core::scoring::{idf, node_counts, rank_key, ClipId, FastScorer, MemIndex, PostingSource};
use pgmotion_core::vocabtree::VocabTree;
use pgmotion_core::Pose as CorePose;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::build::{build_tree, KeyFetcher};
use super::*;
use crate::pose::{raise, Pose};

/// One pending clip (all parts of its entry).
#[derive(Clone, Debug)]
pub struct ClipRec {
    pub tid: (u32, u16),
    pub key: i64,
    pub units: Vec<Unit>,
    pub parts: u16,
    pub nparts: u16,
}

impl ClipRec {
    pub fn tid(&self) -> pg_sys::ItemPointerData {
        tid_data(self.tid)
    }
    pub fn core_units(&self) -> Vec<(CorePose, u32)> {
        self.units
            .iter()
            .map(|&(p, c, _)| (CorePose::from_bits_truncate(p), c))
            .collect()
    }
}

/// The heap TID of a (block, offset).
pub fn tid_data((block, offset): (u32, u16)) -> pg_sys::ItemPointerData {
    ClipEntry {
        block,
        offset,
        part: 0,
        nparts: 1,
        key: 0,
        units: vec![],
    }
    .tid()
}

/// A clip of the index: heap TID and key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClipRef {
    pub tid: (u32, u16),
    pub key: i64,
}

/// A generation as read into memory.
pub struct Generation {
    pub number: u32,
    pub tree: Rc<VocabTree>,
    /// The directory, ascending by TID; clip k of `mem` is `clips[k]`.
    pub clips: Vec<ClipRef>,
    /// The generation's posting lists, with the inner nodes' unions (the
    /// clips' node counts; their norms are not used).
    pub mem: MemIndex,
    /// Every page of the generation.
    pub blocks: Vec<pg_sys::BlockNumber>,
}

impl Generation {
    /// The generation's clip at this TID.
    pub fn find(&self, tid: (u32, u16)) -> Option<usize> {
        self.clips.binary_search_by(|c| c.tid.cmp(&tid)).ok()
    }

    /// A clip's (leaf, frames) counts, ascending by leaf.
    pub fn leaves(&self, clip: usize) -> Vec<(u32, u64)> {
        self.mem
            .clip_counts(clip as u32)
            .unwrap_or(&[])
            .iter()
            .copied()
            .filter(|&(i, _)| self.tree.nodes[i as usize].is_leaf())
            .collect()
    }
}

/// The generation's posting lists and the pending clips' as one posting
/// source: N and N_i of both, every clip's norm under them. Clip ids: the
/// generation's first, then the pending ones.
pub struct Postings {
    base: Option<Rc<Generation>>,
    delta: MemIndex,
    offset: u32,
    num_clips: u64,
    norms: Vec<f64>,
}

impl Postings {
    pub fn new(base: Option<Rc<Generation>>, delta: MemIndex, num_nodes: usize) -> Postings {
        let offset = base.as_ref().map_or(0, |g| g.clips.len() as u32);
        let mut p = Postings {
            base,
            delta,
            offset,
            num_clips: 0,
            norms: Vec::new(),
        };
        p.num_clips = offset as u64 + p.delta.num_clips();
        let w: Vec<f64> = (0..num_nodes as u32)
            .map(|i| idf(p.num_clips, p.node_clips(i)))
            .collect();
        let norm = |c: &[(u32, u64)]| -> f64 { c.iter().map(|&(i, m)| m as f64 * w[i as usize]).sum() };
        let mut norms = Vec::with_capacity(p.clip_slots());
        if let Some(g) = &p.base {
            norms.extend((0..offset).map(|d| norm(g.mem.clip_counts(d).unwrap_or(&[]))));
        }
        norms.extend((0..p.delta.clip_slots() as u32).map(|d| norm(p.delta.clip_counts(d).unwrap_or(&[]))));
        p.norms = norms;
        p
    }

    /// A clip's node counts.
    pub fn counts(&self, clip: ClipId) -> &[(u32, u64)] {
        match (&self.base, clip.checked_sub(self.offset)) {
            (_, Some(d)) => self.delta.clip_counts(d).unwrap_or(&[]),
            (Some(g), None) => g.mem.clip_counts(clip).unwrap_or(&[]),
            (None, None) => &[],
        }
    }
}

impl PostingSource for Postings {
    fn num_clips(&self) -> u64 {
        self.num_clips
    }
    fn clip_slots(&self) -> usize {
        self.offset as usize + self.delta.clip_slots()
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.base.as_ref().map_or(0, |g| g.mem.node_clips(node)) + self.delta.node_clips(node)
    }
    fn clip_norm(&self, clip: ClipId) -> f64 {
        self.norms[clip as usize]
    }
    fn for_each_posting<F: FnMut(ClipId, u64)>(&self, node: u32, mut f: F) {
        if let Some(g) = &self.base {
            for &(c, m) in g.mem.postings(node) {
                f(c, m);
            }
        }
        for &(c, m) in self.delta.postings(node) {
            f(c + self.offset, m);
        }
    }
}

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
}

impl Contents {
    /// The query's (node, n_i) list.
    pub fn query_counts(&self, query: &[CorePose]) -> Vec<(u32, u64)> {
        node_counts(&*self.tree, &pgmotion_core::segment::units(query, self.segmentation))
    }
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

/// Decodes every item of a pending page.
pub unsafe fn page_entries(name: &str, blk: u32, page: pg_sys::Page) -> Vec<ClipEntry> {
    page_items(page)
        .map(|(off, bytes)| match ClipEntry::decode(bytes) {
            Some(e) => e,
            None => corrupt(name, format!("block {blk}, item {off} is not a clip entry")),
        })
        .collect()
}

/// The (offset, bytes) of a page's normal items.
pub unsafe fn page_items<'a>(page: pg_sys::Page) -> impl Iterator<Item = (u16, &'a [u8])> {
    let n = pg_sys::PageGetMaxOffsetNumber(page);
    (1..=n).filter_map(move |off| {
        let id = pg_sys::PageGetItemId(page, off);
        if (*id).lp_flags() != pg_sys::LP_NORMAL {
            return None;
        }
        let len = (*id).lp_len() as usize;
        let item = pg_sys::PageGetItem(page, id) as *const u8;
        Some((off, std::slice::from_raw_parts(item, len)))
    })
}

/// Follows a chain of generation pages, calling `f` on each; an error when
/// a page is not of the kind and generation the metapage names.
unsafe fn read_chain(
    index: pg_sys::Relation,
    meta: &MetaData,
    head: pg_sys::BlockNumber,
    flag: u16,
    blocks: &mut Vec<pg_sys::BlockNumber>,
    mut f: impl FnMut(pg_sys::BlockNumber, pg_sys::Page) -> Result<(), String>,
) -> Result<(), String> {
    let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
    let kind = match flag {
        TREE_FLAG => "tree",
        POSTING_FLAG => "posting",
        _ => "directory",
    };
    let mut blk = head;
    let mut seen = 0u32;
    while blk != INVALID_BLOCK {
        if blk == META_BLOCK || blk >= nblocks || seen >= nblocks {
            return Err(format!(
                "the {kind} pages of generation {} lead to block {blk}",
                meta.generation
            ));
        }
        let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
        let page = b.page();
        if page_flags(page) != flag || (*opaque(page)).generation != meta.generation {
            return Err(format!(
                "block {blk} is not a {kind} page of generation {}",
                meta.generation
            ));
        }
        f(blk, page)?;
        blocks.push(blk);
        blk = (*opaque(page)).next;
        seen += 1;
    }
    Ok(())
}

/// Reads the generation the metapage names, checking it: its pages, the
/// tree, the directory, the posting lists (each TID in the directory, each
/// list ascending) and N_i. An error means a damaged index, or (on a
/// standby) a generation freed while it was read.
pub unsafe fn read_generation(index: pg_sys::Relation, meta: &MetaData) -> Result<Generation, String> {
    let mut blocks = Vec::new();
    // Tree.
    let mut bytes = Vec::with_capacity(meta.tree_nodes as usize * NODE_BYTES);
    read_chain(index, meta, meta.tree_head, TREE_FLAG, &mut blocks, |_, page| {
        let len = contents_len(page).min(page_capacity());
        bytes.extend_from_slice(std::slice::from_raw_parts(
            pg_sys::PageGetContents(page) as *const u8,
            len,
        ));
        Ok(())
    })?;
    let (tree, stats) = decode_tree(&bytes)?;
    drop(bytes);
    if tree.nodes.len() != meta.tree_nodes as usize {
        return Err(format!(
            "tree has {} nodes, the metapage says {}",
            tree.nodes.len(),
            meta.tree_nodes
        ));
    }
    // Directory.
    let mut clips: Vec<ClipRef> = Vec::with_capacity(meta.generation_clips.min(1 << 24) as usize);
    let mut last = 0u64;
    read_chain(
        index,
        meta,
        meta.directory_head,
        DIRECTORY_FLAG,
        &mut blocks,
        |blk, page| {
            for (off, item) in page_items(page) {
                let Some((DIRECTORY_TAG, pairs)) = decode_segment(item) else {
                    return Err(format!("block {blk}, item {off} is not a directory segment"));
                };
                for (tid, key) in pairs {
                    if tid <= last {
                        return Err(format!("block {blk}, item {off}: directory TIDs are not ascending"));
                    }
                    last = tid;
                    clips.push(ClipRef {
                        tid: tid_of_number(tid),
                        key: key as i64,
                    });
                }
            }
            Ok(())
        },
    )?;
    if clips.len() as u64 != meta.generation_clips {
        return Err(format!(
            "the directory has {} clips, the metapage says {}",
            clips.len(),
            meta.generation_clips
        ));
    }
    // Posting lists.
    let n = tree.nodes.len();
    let mut leaves: Vec<Vec<(u32, u64)>> = vec![Vec::new(); clips.len()];
    let mut cur: Option<(u32, u64)> = None; // (leaf, last TID)
    read_chain(
        index,
        meta,
        meta.posting_head,
        POSTING_FLAG,
        &mut blocks,
        |blk, page| {
            for (off, item) in page_items(page) {
                let at = || format!("block {blk}, item {off}");
                let Some((leaf, pairs)) = decode_segment(item) else {
                    return Err(format!("{} is not a posting segment", at()));
                };
                if leaf as usize >= n || !tree.nodes[leaf as usize].is_leaf() {
                    return Err(format!("{}: posting list of node {leaf}, which is not a leaf", at()));
                }
                let mut prev = match cur {
                    Some((l, t)) if l == leaf => t,
                    Some((l, _)) if l > leaf => return Err(format!("{}: posting lists are not in node order", at())),
                    _ => {
                        if stats[leaf as usize].posting_block != blk {
                            return Err(format!(
                                "{}: leaf {leaf}'s list starts here, its node says block {}",
                                at(),
                                stats[leaf as usize].posting_block
                            ));
                        }
                        0
                    }
                };
                for (tid, m) in pairs {
                    if tid <= prev {
                        return Err(format!("{}: leaf {leaf}'s TIDs are not ascending", at()));
                    }
                    prev = tid;
                    let t = tid_of_number(tid);
                    let Ok(k) = clips.binary_search_by(|c| c.tid.cmp(&t)) else {
                        return Err(format!(
                            "{}: leaf {leaf} lists ({},{}), which is not in the directory",
                            at(),
                            t.0,
                            t.1
                        ));
                    };
                    leaves[k].push((leaf, m));
                }
                cur = Some((leaf, prev));
            }
            Ok(())
        },
    )?;
    // Node counts and N_i.
    let mut mem = MemIndex::new(n);
    let mut scratch = vec![0u64; n];
    for l in &leaves {
        mem.insert(node_counts_of_leaves(&tree, l, &mut scratch));
    }
    drop(leaves);
    for (i, s) in stats.iter().enumerate() {
        let have = mem.node_clips(i as u32).min(u32::MAX as u64) as u32;
        if have != s.clips {
            return Err(format!(
                "node {i}: N_i is {} on the tree pages but {have} clips' postings reach it",
                s.clips
            ));
        }
        if tree.nodes[i].is_leaf() && (s.posting_block == INVALID_BLOCK) != mem.postings(i as u32).is_empty() {
            return Err(format!("leaf {i}: its posting list and its node disagree"));
        }
    }
    Ok(Generation {
        number: meta.generation,
        tree: Rc::new(tree),
        clips,
        mem,
        blocks,
    })
}

/// The generation the metapage names: from the cache, else read. `Err`
/// when it could not be read because it changed meanwhile (retry).
unsafe fn generation_of(
    index: pg_sys::Relation,
    meta: &MetaData,
    cached: Option<&Rc<Generation>>,
) -> Result<Option<Rc<Generation>>, ()> {
    if meta.generation == 0 {
        return Ok(None);
    }
    if let Some(g) = cached.filter(|g| g.number == meta.generation) {
        return Ok(Some(g.clone()));
    }
    match read_generation(index, meta) {
        Ok(g) => Ok(Some(Rc::new(g))),
        Err(_) if read_meta(index).generation != meta.generation => Err(()),
        Err(e) => corrupt(&rel_name(index), e),
    }
}

/// The weighted build points of the tree: every clip's build samples (the
/// core's `sample_build_segments` rule, recorded per distinct pose when the
/// entry was made). They depend only on each clip, not on table order or on
/// how the index was built, so CREATE INDEX, REINDEX, the tree VACUUM
/// builds for an index created empty, and a restored dump all get the tree
/// the core builds from the same clips.
pub fn build_points<'a>(
    clips: impl Iterator<Item = &'a [Unit]>,
    opts: &options::VocabtreeOptions,
) -> HashMap<u64, u64> {
    let mut points = HashMap::new();
    let limit = if opts.build_clips > 0 {
        opts.build_clips as usize
    } else {
        usize::MAX
    };
    for units in clips.take(limit) {
        for &(p, _, s) in units {
            if s > 0 {
                *points.entry(p).or_insert(0) += s as u64;
            }
        }
    }
    points
}

/// Every clip entry of the index, grouped by heap TID, in index order.
pub fn group_clips(entries: impl Iterator<Item = ClipEntry>) -> Vec<ClipRec> {
    let mut clips: Vec<ClipRec> = Vec::new();
    let mut at: HashMap<(u32, u16), usize> = HashMap::new();
    for e in entries {
        let t = (e.block, e.offset);
        match at.get(&t) {
            Some(&k) if clips[k].key == e.key => {
                let c = &mut clips[k];
                c.units.extend(e.units);
                c.parts += 1;
            }
            _ => {
                at.insert(t, clips.len());
                clips.push(ClipRec {
                    tid: t,
                    key: e.key,
                    units: e.units,
                    parts: 1,
                    nparts: e.nparts,
                });
            }
        }
    }
    for c in &mut clips {
        if c.parts > 1 {
            c.units.sort_unstable();
        }
    }
    clips
}

/// The index's contents, from the backend's cache where nothing changed.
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
            let nblocks = pg_sys::RelationGetNumberOfBlocksInFork(index, pg_sys::ForkNumber::MAIN_FORKNUM);
            // Pending pages: reuse decoded entries of pages whose LSN is unchanged.
            let mut signature = Vec::new();
            let mut pages: HashMap<u32, (u64, Rc<Vec<ClipEntry>>)> = HashMap::new();
            for blk in 1..nblocks {
                let b = LockedBuffer::read(index, blk, pg_sys::BUFFER_LOCK_SHARE);
                let page = b.page();
                if page_flags(page) != CLIP_FLAG {
                    continue;
                }
                let lsn = if cacheable { page_lsn(page) } else { 0 };
                let entries = match c.pages.get(&blk) {
                    Some((l, e)) if cacheable && *l == lsn && lsn != 0 => e.clone(),
                    _ => Rc::new(page_entries(&name, blk, page)),
                };
                signature.push((blk, lsn));
                pages.insert(blk, (lsn, entries));
            }
            if read_meta(index).generation != meta.generation {
                continue;
            }
            break (meta, generation, pages, signature, nblocks);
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
            None => (
                Rc::new(build_tree(
                    build_points(pending.iter().map(|c| c.units.as_slice()), &opts),
                    &opts,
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
            segmentation: meta.segmentation != 0,
            meta,
            pages: nblocks as usize,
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

// ---------------------------------------------------------------------------
// Resolving the index and the table

/// An open index and its table (closed on drop; locks stay to the end of
/// the transaction).
pub struct Target {
    pub index: pg_sys::Relation,
    pub heap: pg_sys::Relation,
}

impl Drop for Target {
    fn drop(&mut self) {
        unsafe {
            pg_sys::relation_close(self.heap, pg_sys::NoLock as i32);
            pg_sys::relation_close(self.index, pg_sys::NoLock as i32);
        }
    }
}

fn vocabtree_am() -> pg_sys::Oid {
    unsafe { pg_sys::get_index_am_oid(c"vocabtree".as_ptr(), false) }
}

/// The one vocabtree index of the database, or a clear error.
fn default_index(caller: &str) -> pg_sys::Oid {
    let found: Vec<(pg_sys::Oid, String)> = Spi::connect(|c| {
        c.select(
            "SELECT c.oid, c.oid::regclass::text FROM pg_class c JOIN pg_am a ON a.oid = c.relam
             JOIN pg_index i ON i.indexrelid = c.oid
             WHERE a.amname = 'vocabtree' AND c.relkind = 'i' AND i.indisvalid AND i.indisready AND i.indislive
             ORDER BY 2",
            None,
            &[],
        )?
        .map(|r| {
            Ok((
                r.get::<pg_sys::Oid>(1)?.unwrap(),
                r.get::<String>(2)?.unwrap_or_default(),
            ))
        })
        .collect::<Result<Vec<_>, pgrx::spi::Error>>()
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    match found.len() {
        1 => found[0].0,
        0 => raise(
            PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
            format!("{caller}: there is no vocabtree index in this database; create one with CREATE INDEX ... USING vocabtree (poses)"),
        ),
        _ => raise(
            PgSqlErrorCode::ERRCODE_AMBIGUOUS_PARAMETER,
            format!(
                "{caller}: there are {} vocabtree indexes ({}); name the one to search as the last argument",
                found.len(),
                found.iter().map(|f| f.1.as_str()).collect::<Vec<_>>().join(", ")
            ),
        ),
    }
}

/// Opens a vocabtree index and its table, checking the caller may read it.
pub fn open_target(index: Option<pg_sys::Oid>, caller: &str) -> Target {
    let oid = index.unwrap_or_else(|| default_index(caller));
    unsafe {
        let rel = pg_sys::try_relation_open(oid, pg_sys::AccessShareLock as i32);
        if rel.is_null() {
            raise(
                PgSqlErrorCode::ERRCODE_UNDEFINED_OBJECT,
                format!("{caller}: relation {oid:?} does not exist"),
            );
        }
        let name = rel_name(rel);
        if (*(*rel).rd_rel).relkind != pg_sys::RELKIND_INDEX as std::ffi::c_char
            || (*(*rel).rd_rel).relam != vocabtree_am()
        {
            pg_sys::relation_close(rel, pg_sys::AccessShareLock as i32);
            raise(
                PgSqlErrorCode::ERRCODE_WRONG_OBJECT_TYPE,
                format!("{caller}: \"{name}\" is not a vocabtree index"),
            );
        }
        let heap_oid = pg_sys::IndexGetRelation(oid, false);
        let heap = pg_sys::relation_open(heap_oid, pg_sys::AccessShareLock as i32);
        let t = Target { index: rel, heap };
        check_select(&t, caller);
        t
    }
}

/// The caller needs SELECT on the table, or on its key and pose columns.
unsafe fn check_select(t: &Target, caller: &str) {
    let heap_oid = (*t.heap).rd_id;
    let user = pg_sys::GetUserId();
    if pg_sys::pg_class_aclcheck(heap_oid, user, pg_sys::ACL_SELECT as pg_sys::AclMode)
        == pg_sys::AclResult::ACLCHECK_OK
    {
        return;
    }
    let meta = read_meta(t.index);
    let pose_att = *(*(*t.index).rd_index).indkey.values.as_ptr();
    let ok = |att: i16| {
        att > 0
            && pg_sys::pg_attribute_aclcheck(heap_oid, att, user, pg_sys::ACL_SELECT as pg_sys::AclMode)
                == pg_sys::AclResult::ACLCHECK_OK
    };
    if !(ok(meta.pk_attnum) && ok(pose_att)) {
        raise(
            PgSqlErrorCode::ERRCODE_INSUFFICIENT_PRIVILEGE,
            format!("{caller}: permission denied for table {}", rel_name(t.heap)),
        );
    }
}

/// The table's qualified name and a column's quoted name, for SQL.
pub unsafe fn sql_names(heap: pg_sys::Relation, att: i16) -> (String, String) {
    let nsp = pg_sys::get_namespace_name((*(*heap).rd_rel).relnamespace);
    let qual = pg_sys::quote_qualified_identifier(nsp, (*(*heap).rd_rel).relname.data.as_ptr());
    let tupdesc = (*heap).rd_att;
    let a = (*tupdesc).attrs.as_slice((*tupdesc).natts as usize)[att as usize - 1];
    let col = pg_sys::quote_identifier(a.attname.data.as_ptr());
    (
        std::ffi::CStr::from_ptr(qual).to_string_lossy().into_owned(),
        std::ffi::CStr::from_ptr(col).to_string_lossy().into_owned(),
    )
}

/// With row-level security on for the caller, the keys it may see.
unsafe fn rls_keys(t: &Target, pk_attnum: i16) -> Option<HashSet<i64>> {
    if pg_sys::check_enable_rls((*t.heap).rd_id, pg_sys::InvalidOid, false)
        != pg_sys::CheckEnableRlsResult::RLS_ENABLED as i32
    {
        return None;
    }
    let (table, pk) = sql_names(t.heap, pk_attnum);
    let keys: HashSet<i64> = Spi::connect(|c| {
        c.select(&format!("SELECT {pk}::bigint FROM {table}"), None, &[])?
            .map(|r| r.get::<i64>(1).map(|v| v.unwrap_or(i64::MIN)))
            .collect::<Result<HashSet<i64>, pgrx::spi::Error>>()
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    Some(keys)
}

/// The poses of the query argument, checked.
fn query_poses(query: &Array<Pose>, caller: &str) -> Vec<CorePose> {
    let poses = crate::pose::array_poses(query, caller);
    if poses.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: the query clip has no poses"),
        );
    }
    poses
}

// ---------------------------------------------------------------------------
// motion_similar

/// One ranked clip: ordered by score on the core's 1e-12 grid, then clip
/// key, then heap TID.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct RankedClip {
    grid: i64,
    key: i64,
    tid: (u32, u16),
    score_bits: u64,
}

/// Ranked clips, best first, verified against the heap table in batches
/// (PostgreSQL materialises a set-returning function in FROM, so every row
/// is verified; the visibility map makes that cheap, as for index-only
/// scans: a clip on an all-visible heap page is visible to every snapshot).
pub struct Ranked {
    /// The lock tag of the reader interlock while this search holds it (see
    /// [`rank`]).
    interlock: Option<pg_sys::LOCKTAG>,
    heap_oid: pg_sys::Oid,
    pk_attnum: i16,
    pk_type: pg_sys::Oid,
    order: std::vec::IntoIter<RankedClip>,
    left: usize,
    batch: usize,
    ready: std::collections::VecDeque<(i64, f64)>,
    allowed: Option<HashSet<i64>>,
}

impl Iterator for Ranked {
    type Item = (i64, f64);
    fn next(&mut self) -> Option<(i64, f64)> {
        while self.ready.is_empty() && self.left > 0 {
            let n = self.batch.min(self.left);
            self.left -= n;
            self.batch = (self.batch * 4).min(65536);
            unsafe {
                let heap = pg_sys::relation_open(self.heap_oid, pg_sys::AccessShareLock as i32);
                let snapshot = pg_sys::GetActiveSnapshot();
                let mut vmbuf: pg_sys::Buffer = pg_sys::InvalidBuffer as pg_sys::Buffer;
                {
                    let mut f = KeyFetcher::new(heap, self.pk_attnum, self.pk_type);
                    for _ in 0..n {
                        let Some(c) = self.order.next() else { break };
                        if let Some(a) = &self.allowed {
                            if !a.contains(&c.key) {
                                continue;
                            }
                        }
                        let t = tid_data(c.tid);
                        // No shortcut without the interlock (on a standby).
                        let all_visible = self.interlock.is_some()
                            && pg_sys::visibilitymap_get_status(heap, c.tid.0, &mut vmbuf)
                                & pg_sys::VISIBILITYMAP_ALL_VISIBLE as u8
                                != 0;
                        if all_visible || f.key(&t, snapshot) == Some(c.key) {
                            let score = f64::from_bits(c.score_bits);
                            // A clip's score against itself is 0 up to rounding.
                            self.ready.push_back((
                                c.key,
                                if score.abs() < 1e-12 {
                                    0.0
                                } else {
                                    score.clamp(0.0, 2.0)
                                },
                            ));
                        }
                    }
                }
                if vmbuf != pg_sys::InvalidBuffer as pg_sys::Buffer {
                    pg_sys::ReleaseBuffer(vmbuf);
                }
                pg_sys::relation_close(heap, pg_sys::AccessShareLock as i32);
            }
        }
        if self.left == 0 {
            self.release();
        }
        self.ready.pop_front()
    }
}

impl Ranked {
    /// Releases the interlock. By tag, without the relcache, since this may
    /// run when the set-returning function's memory is freed; not during
    /// transaction abort, which releases every lock itself.
    fn release(&mut self) {
        if let Some(tag) = self.interlock.take() {
            unsafe {
                if pg_sys::IsTransactionState() {
                    pg_sys::LockRelease(&tag, pg_sys::ShareLock as i32, false);
                }
            }
        }
    }
}

impl Drop for Ranked {
    fn drop(&mut self) {
        self.release();
    }
}

/// Ranks every clip of the index against the query.
///
/// Reader interlock: a search trusts the visibility map for clips it read
/// from the index, so VACUUM must not mark a heap page all-visible (after
/// removing dead tuples whose entries it deleted) while a search that read
/// those entries is still verifying. Searches hold a share lock on the
/// metapage's page lock from before reading the index until the last clip is
/// verified; `ambulkdelete`, when it removed entries, waits for them with a
/// momentary exclusive lock before the heap's second pass can run.
///
/// On a standby there is no such interlock (replay takes no heavyweight
/// locks, and may replay a VACUUM and a later insert that reuses a TID while
/// a search verifies), so there every clip is fetched from the heap and its
/// key compared, and the visibility map is not used.
pub fn rank(t: &Target, query: &[CorePose]) -> Ranked {
    unsafe {
        let interlock = (!pg_sys::RecoveryInProgress()).then(|| {
            pg_sys::LockPage(t.index, META_BLOCK, pg_sys::ShareLock as i32);
            // The tag LockPage used (SET_LOCKTAG_PAGE).
            let id = (*t.index).rd_lockInfo.lockRelId;
            pg_sys::LOCKTAG {
                locktag_field1: id.dbId.to_u32(),
                locktag_field2: id.relId.to_u32(),
                locktag_field3: META_BLOCK,
                locktag_field4: 0,
                locktag_type: pg_sys::LockTagType::LOCKTAG_PAGE as u8,
                locktag_lockmethodid: pg_sys::DEFAULT_LOCKMETHOD as u8,
            }
        });
        let t0 = std::time::Instant::now();
        let contents = read_contents(t.index);
        let t1 = t0.elapsed();
        let q = contents.query_counts(query);
        // The fast scorer gives the clips the query's nodes reach; every other
        // clip scores ‖q̂‖₁ + ‖d̂‖₁ (2, or 1 for a zero vector on one side).
        let r = FastScorer::new().query(&contents.postings, &q);
        let mut scores: Vec<f64> = (0..contents.clips.len() as u32)
            .map(|d| r.untouched_score(contents.postings.clip_norm(d)))
            .collect();
        for &(d, s) in &r.touched {
            scores[d as usize] = s;
        }
        let t2 = t0.elapsed();
        let mut order: Vec<RankedClip> = contents
            .clips
            .iter()
            .zip(&scores)
            .map(|(c, &s)| RankedClip {
                grid: rank_key(s),
                key: c.key,
                tid: c.tid,
                score_bits: s.to_bits(),
            })
            .collect();
        order.sort_unstable();
        let meta = contents.meta;
        pgrx::debug1!(
            "motion_similar: index read in {:.3} ms, {} clips scored in {:.3} ms, ordered in {:.3} ms",
            t1.as_secs_f64() * 1e3,
            order.len(),
            (t2 - t1).as_secs_f64() * 1e3,
            (t0.elapsed() - t2).as_secs_f64() * 1e3
        );
        Ranked {
            interlock,
            heap_oid: (*t.heap).rd_id,
            pk_attnum: meta.pk_attnum,
            pk_type: pg_sys::Oid::from(meta.pk_type),
            left: order.len(),
            order: order.into_iter(),
            batch: 64,
            ready: Default::default(),
            allowed: rls_keys(t, meta.pk_attnum),
        }
    }
}

/// Clips ranked by similarity to the query clip's poses, best first
/// (ascending score, ties by clip id), from the given vocabtree index or
/// the database's only one.
#[pg_extern(stable, parallel_restricted, name = "motion_similar")]
fn motion_similar_poses(
    query: Option<Array<Pose>>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(query) = query else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the query clip is NULL",
        )
    };
    let poses = query_poses(&query, "motion_similar");
    let t = open_target(index.map(|r| r.oid()), "motion_similar");
    TableIterator::new(rank(&t, &poses))
}

/// The same, for the clip with this key in the index's table.
#[pg_extern(stable, parallel_restricted, name = "motion_similar")]
fn motion_similar_key(
    clip_key: Option<i64>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(key) = clip_key else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the clip key is NULL",
        )
    };
    let t = open_target(index.map(|r| r.oid()), "motion_similar");
    let poses = unsafe { clip_poses_by_key(&t, key, "motion_similar") };
    TableIterator::new(rank(&t, &poses))
}

/// The poses of the row with this key (read through SQL, so privileges and
/// row-level security apply).
unsafe fn clip_poses_by_key(t: &Target, key: i64, caller: &str) -> Vec<CorePose> {
    let meta = read_meta(t.index);
    let pose_att = *(*(*t.index).rd_index).indkey.values.as_ptr();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!("{caller}: the index is on an expression; pass the query poses"),
        );
    }
    let (table, pk) = sql_names(t.heap, meta.pk_attnum);
    let (_, col) = sql_names(t.heap, pose_att);
    let poses: Option<Vec<Option<Pose>>> = Spi::connect(|c| {
        let mut r = c.select(
            &format!("SELECT {col} FROM {table} WHERE {pk} = $1"),
            Some(1),
            &[key.into()],
        )?;
        match r.next() {
            Some(row) => Ok::<_, pgrx::spi::Error>(row.get::<Vec<Option<Pose>>>(1)?.or(Some(vec![]))),
            None => Ok(None),
        }
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    let Some(poses) = poses else {
        raise(
            PgSqlErrorCode::ERRCODE_NO_DATA_FOUND,
            format!("{caller}: no clip with key {key} in table {table}"),
        )
    };
    let poses: Vec<CorePose> = poses
        .into_iter()
        .map(|p| {
            p.map(|p| p.0).unwrap_or_else(|| {
                raise(
                    PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                    format!("{caller}: clip {key} has a NULL pose"),
                )
            })
        })
        .collect();
    if poses.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: clip {key} has no poses"),
        );
    }
    poses
}

/// The score of one clip against a query, computed from scratch with the
/// index's tree and current statistics (N, N_i of the entries present): the
/// oracle `motion_similar` must agree with.
#[pg_extern(stable, parallel_restricted)]
fn motion_score(index: Option<pgrx::PgRelation>, query: Option<Array<Pose>>, clip: Option<Array<Pose>>) -> Option<f64> {
    let index = index?;
    let (query, clip) = (query?, clip?);
    let q = crate::pose::array_poses(&query, "motion_score");
    let d = crate::pose::array_poses(&clip, "motion_score");
    let t = open_target(Some(index.oid()), "motion_score");
    let contents = unsafe { read_contents(t.index) };
    Some(pair_score(&contents, &q, &d))
}

/// ‖q/‖q‖₁ − d/‖d‖₁‖₁ with the index's statistics, by the definition.
pub fn pair_score(c: &Contents, query: &[CorePose], clip: &[CorePose]) -> f64 {
    let n = c.postings.num_clips();
    let qc = c.query_counts(query);
    let dc = c.query_counts(clip);
    let weigh = |v: &[(u32, u64)]| -> (HashMap<u32, f64>, f64) {
        let mut m = HashMap::new();
        let mut norm = 0.0;
        for &(i, k) in v {
            let w = idf(n, c.postings.node_clips(i));
            m.insert(i, k as f64 * w);
            norm += k as f64 * w;
        }
        (m, norm)
    };
    let (qv, qn) = weigh(&qc);
    let (dv, dn) = weigh(&dc);
    let nodes: std::collections::BTreeSet<u32> = qv.keys().chain(dv.keys()).copied().collect();
    nodes
        .into_iter()
        .map(|i| {
            let a = if qn > 0.0 {
                qv.get(&i).copied().unwrap_or(0.0) / qn
            } else {
                0.0
            };
            let b = if dn > 0.0 {
                dv.get(&i).copied().unwrap_or(0.0) / dn
            } else {
                0.0
            };
            (a - b).abs()
        })
        .sum()
}
