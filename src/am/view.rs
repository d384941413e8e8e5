//! Searching a vocabtree index in place: the best k clips read from shared
//! buffers, without decoding the index into the backend.
//!
//! A backend keeps, per index and generation, only a [`View`]: the tree
//! with its N_i and each leaf's first posting block (the tree pages,
//! decoded one by one), its parents and depths packed 8 bytes a node (what
//! counting an evaluated clip's nodes reads), and the blocks of the clip
//! table (one page per 339 clips); and, per set of pending pages (by their
//! LSNs), the pending clips' node counts, with the weights and whether some
//! leaf is reached by every clip once a search needed them. A search
//! weighs the query with N and N_i of the generation plus the pending
//! clips, then runs the core's exact pruning (`index::topk`): the posting
//! lists of the query's most selective leaves are read page by page, and
//! each clip they name is read alone — its clip record (page k / 339 of
//! the clip table) and its forward record (its leaf counts) — and scored
//! exactly. Nothing else of the index is read.
//!
//! Every page read is checked to be of the kind and generation the
//! metapage named when the search started; a generation pages are never
//! rewritten, and generation numbers are never reused, so a page that
//! passes holds what the generation wrote. When one does not (a VACUUM
//! switched generations and freed the old one meanwhile), or the metapage
//! names another generation after the pending pages were read, the search
//! gives up here and the caller ranks from the index as read whole
//! ([`super::reader`]), which retries until it reads one consistent state.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use pgmotion_core::index::clips::decode_forward;
use pgmotion_core::index::topk::{top_k, ClipSource, TopKStats};
use pgmotion_core::index::{
    decode_segment, group_clips, node_counts_of_leaves_linked, records_per_page, ClipRecord, HeapTid, Links, NodeStats,
    TreeDecoder, CLIP_RECORD_BYTES, NO_BLOCK,
};
use pgmotion_core::scoring::node_counts;
use pgmotion_core::vocabtree::VocabTree;
use pgmotion_core::Pose as CorePose;
use pgrx::pg_sys;

use super::heap::rel_name;
use super::meta::{read_meta, MetaData};
use super::page::{nblocks, page_capacity, Locked, PageKind, PageRef, Share, INVALID_BLOCK, META_BLOCK};
use super::pending::{for_each_pending_page, page_entries};
use super::ranking::RankedClip;

/// What a backend keeps of a generation.
pub struct View {
    pub number: u32,
    pub tree: Rc<VocabTree>,
    /// The tree's parents and depths, packed (what evaluating a clip reads).
    pub links: Links,
    pub stats: Vec<NodeStats>,
    pub clips: u64,
    /// The clip table's pages, in chain order.
    pub table_blocks: Vec<u32>,
}

/// A pending clip: key, TID and node counts.
pub type PendingCounts = (i64, HeapTid, Vec<(u32, u64)>);

/// The pending clips not in the generation, and how many of them reach
/// each node.
pub struct PendingSet {
    signature: Vec<(u32, u64)>,
    /// Whether the signature identifies the pending pages (permanent
    /// index, every page with an LSN).
    reusable: bool,
    generation: u32,
    pub clips: Vec<PendingCounts>,
    pub node_clips: Vec<u64>,
    /// w_i of every node under these statistics, once a search needed them.
    weights: std::cell::OnceCell<Rc<Vec<f64>>>,
    /// Whether some leaf is reached by every clip, under these statistics.
    every_clip_leaf: std::cell::OnceCell<bool>,
}

#[derive(Default)]
struct Cached {
    relnode: u32,
    view: Option<Rc<View>>,
    pending: Option<Rc<PendingSet>>,
}

thread_local! {
    static CACHE: RefCell<HashMap<u32, Cached>> = RefCell::new(HashMap::new());
}

/// A page of the generation, share-locked; `None` when the block is not
/// one of the generation's pages of that kind.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn generation_page(
    index: pg_sys::Relation,
    blk: u32,
    kind: PageKind,
    generation: u32,
    limit: u32,
) -> Option<Locked<Share>> {
    if blk == META_BLOCK || blk == INVALID_BLOCK || blk >= limit {
        return None;
    }
    let b = Locked::<Share>::read(index, blk);
    b.page().is_of(kind, generation).then_some(b)
}

/// Reads a generation's tree and the blocks of its clip table.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn read_view(index: pg_sys::Relation, meta: &MetaData) -> Option<View> {
    let limit = nblocks(index);
    // Decoded page by page (a tree at 10 M frames is about 3 MB of pages,
    // never gathered), for no more nodes than the index's pages can hold
    // whatever the metapage says.
    let mut decoder = TreeDecoder::with_capacity(
        (meta.tree_nodes as usize).min(limit as usize * (page_capacity() / pgmotion_core::index::NODE_BYTES)),
    );
    let mut blk = meta.tree_head;
    let mut seen = 0;
    while blk != INVALID_BLOCK {
        pg_sys::check_for_interrupts!();
        let b = generation_page(index, blk, PageKind::Tree, meta.generation, limit)?;
        decoder.add(b.page().contents()).ok()?;
        blk = b.page().next();
        seen += 1;
        if seen > limit {
            return None;
        }
    }
    let (tree, stats) = decoder.finish().ok()?;
    if tree.nodes.len() != meta.tree_nodes as usize {
        return None;
    }
    let mut table_blocks = Vec::new();
    let mut blk = meta.clips_head;
    while blk != INVALID_BLOCK {
        pg_sys::check_for_interrupts!();
        let b = generation_page(index, blk, PageKind::Clips, meta.generation, limit)?;
        table_blocks.push(blk);
        blk = b.page().next();
        if table_blocks.len() as u32 > limit {
            return None;
        }
    }
    let per_page = records_per_page(page_capacity()) as u64;
    if (table_blocks.len() as u64) < meta.generation_clips.div_ceil(per_page) {
        return None;
    }
    Some(View {
        number: meta.generation,
        links: Links::of(&tree),
        tree: Rc::new(tree),
        stats,
        clips: meta.generation_clips,
        table_blocks,
    })
}

/// The clip record of clip `k` of the generation.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn clip_record(index: pg_sys::Relation, view: &View, k: u64, limit: u32) -> Option<ClipRecord> {
    let per_page = records_per_page(page_capacity()) as u64;
    let blk = *view.table_blocks.get((k / per_page) as usize)?;
    let b = generation_page(index, blk, PageKind::Clips, view.number, limit)?;
    let at = (k % per_page) as usize * CLIP_RECORD_BYTES;
    ClipRecord::decode(b.page().contents().get(at..)?)
}

/// Whether the generation holds a clip of this TID (binary search over
/// the clip table); `None` when a page is not the generation's.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn in_generation(index: pg_sys::Relation, view: &View, tid: HeapTid, limit: u32) -> Option<bool> {
    let (mut lo, mut hi) = (0u64, view.clips);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        let r = clip_record(index, view, mid, limit)?;
        match r.tid.cmp(&tid) {
            std::cmp::Ordering::Less => lo = mid + 1,
            std::cmp::Ordering::Greater => hi = mid,
            std::cmp::Ordering::Equal => return Some(true),
        }
    }
    Some(false)
}

/// The pending clips not in the generation, as the full reader counts
/// them (every entry of the pending pages, grouped by clip, descended
/// through the tree).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
unsafe fn read_pending(
    index: pg_sys::Relation,
    view: &View,
    cached: Option<&Rc<PendingSet>>,
    cacheable: bool,
) -> Option<Rc<PendingSet>> {
    let name = rel_name(index);
    // First the pages' LSNs alone: an unchanged pending list is not
    // decoded again.
    if let Some(c) = cached.filter(|c| cacheable && c.reusable && c.generation == view.number) {
        let mut signature = Vec::with_capacity(c.signature.len());
        for_each_pending_page(index, false, |blk, page: PageRef| signature.push((blk, page.lsn())));
        if signature == c.signature {
            return Some(c.clone());
        }
    }
    let mut signature = Vec::new();
    let mut pages: Vec<(u32, Vec<pgmotion_core::index::ClipEntry>)> = Vec::new();
    let mut lsns_known = true;
    for_each_pending_page(index, false, |blk, page: PageRef| {
        let lsn = if cacheable { page.lsn() } else { 0 };
        lsns_known &= lsn != 0;
        signature.push((blk, lsn));
        pages.push((blk, page_entries(&name, blk, page)));
    });
    pages.sort_unstable_by_key(|p| p.0);
    let limit = nblocks(index);
    let mut clips = Vec::new();
    let mut node_clips = vec![0u64; view.tree.nodes.len()];
    for p in group_clips(pages.into_iter().flat_map(|p| p.1)) {
        if in_generation(index, view, p.tid, limit)? {
            continue;
        }
        let counts = node_counts(&*view.tree, &p.core_units());
        for &(i, _) in &counts {
            node_clips[i as usize] += 1;
        }
        clips.push((p.key, p.tid, counts));
    }
    Some(Rc::new(PendingSet {
        signature,
        reusable: cacheable && lsns_known,
        generation: view.number,
        clips,
        node_clips,
        weights: std::cell::OnceCell::new(),
        every_clip_leaf: std::cell::OnceCell::new(),
    }))
}

/// The generation and pending clips as the pruned search reads them.
struct PageSource<'a> {
    index: pg_sys::Relation,
    view: &'a View,
    pending: &'a PendingSet,
    limit: u32,
    /// A page was not the generation's: the results are void.
    failed: bool,
    scratch: Vec<u64>,
    ords: Vec<u32>,
    /// Statistics to score under instead of the index's own, and their
    /// weights.
    given: Option<(&'a pgmotion_core::index::statistics::Statistics, std::rc::Rc<Vec<f64>>)>,
}

impl PageSource<'_> {
    /// A clip's leaf counts from the forward record its clip record names.
    ///
    /// # Safety
    /// `index` must be an open vocabtree index relation.
    unsafe fn leaves(&mut self, rec: &ClipRecord) -> Option<Vec<(u32, u64)>> {
        let nodes = self.view.tree.nodes.len();
        let mut blk = rec.forward_block;
        let mut bytes = Vec::new();
        let mut first = true;
        loop {
            let b = generation_page(self.index, blk, PageKind::Forward, self.view.number, self.limit)?;
            let contents = b.page().contents();
            let decoded = if first {
                first = false;
                // Most records lie within one page: decoded where they are.
                let here = contents.get(rec.forward_offset as usize..)?;
                let d = decode_forward(here, nodes).ok()?;
                if d.is_none() {
                    bytes.extend_from_slice(here);
                }
                d
            } else {
                bytes.extend_from_slice(contents);
                decode_forward(&bytes, nodes).ok()?
            };
            if let Some(leaves) = decoded {
                let tree = &self.view.tree;
                return leaves
                    .iter()
                    .all(|&(l, _)| tree.nodes[l as usize].is_leaf())
                    .then_some(leaves);
            }
            blk = b.page().next();
        }
    }
}

impl PageSource<'_> {
    /// The index's own N.
    fn own_clips(&self) -> u64 {
        self.view.clips + self.pending.clips.len() as u64
    }
    /// The index's own N_i.
    fn own_node_clips(&self, node: u32) -> u64 {
        self.view.stats[node as usize].clips as u64 + self.pending.node_clips[node as usize]
    }
}

impl ClipSource for PageSource<'_> {
    fn num_clips(&self) -> u64 {
        match self.given {
            Some((s, _)) => s.clips,
            None => self.own_clips(),
        }
    }
    fn node_clips(&self, node: u32) -> u64 {
        match self.given {
            Some((s, _)) => s.node_clips[node as usize],
            None => self.own_node_clips(node),
        }
    }
    fn clip_slots(&self) -> usize {
        self.own_clips() as usize
    }

    fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
        let mut blk = self.view.stats[leaf as usize].posting_block;
        if self.failed || blk == NO_BLOCK {
            return;
        }
        self.ords.clear();
        // SAFETY: a search runs in a backend with the index open.
        unsafe {
            loop {
                let Some(b) = generation_page(self.index, blk, PageKind::Posting, self.view.number, self.limit) else {
                    self.failed = true;
                    return;
                };
                let mut goes_on = false;
                for (_, item) in b.page().items() {
                    // The tag first: other leaves' segments are not decoded.
                    let Some(tag) = item.get(..4).map(|t| u32::from_le_bytes(t.try_into().unwrap())) else {
                        self.failed = true;
                        return;
                    };
                    goes_on = tag == leaf;
                    if tag > leaf {
                        break;
                    }
                    if tag == leaf {
                        let Some((_, pairs)) = decode_segment(item) else {
                            self.failed = true;
                            return;
                        };
                        for (ord, _) in pairs {
                            if ord == 0 || ord > self.view.clips {
                                self.failed = true;
                                return;
                            }
                            self.ords.push((ord - 1) as u32);
                        }
                    }
                }
                blk = b.page().next();
                if !goes_on || blk == INVALID_BLOCK {
                    break;
                }
            }
        }
        for &c in &self.ords {
            f(c);
        }
    }
    fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
        out.clear();
        let clip = clip as u64;
        if clip >= self.view.clips {
            let (key, tid, counts) = &self.pending.clips[(clip - self.view.clips) as usize];
            out.extend_from_slice(counts);
            return (*key, tid.number());
        }
        // SAFETY: a search runs in a backend with the index open.
        let found =
            unsafe { clip_record(self.index, self.view, clip, self.limit).and_then(|r| Some((r, self.leaves(&r)?))) };
        let Some((rec, leaves)) = found else {
            self.failed = true;
            return (0, 0);
        };
        if !self.view.links.breadth_first() && self.scratch.len() != self.view.tree.nodes.len() {
            self.scratch = vec![0; self.view.tree.nodes.len()];
        }
        out.extend(node_counts_of_leaves_linked(
            &self.view.tree,
            &self.view.links,
            &leaves,
            &mut self.scratch,
        ));
        (rec.key, rec.tid.number())
    }
    fn leaf_of_every_clip(&self, tree: &VocabTree) -> Option<bool> {
        // The index's own statistics only (given ones are not kept).
        let own = self.given.is_none() && std::ptr::eq(tree, &*self.view.tree);
        own.then(|| {
            *self
                .pending
                .every_clip_leaf
                .get_or_init(|| pgmotion_core::index::topk::leaf_of_every_clip(self, tree))
        })
    }
    fn weights(&self) -> Option<Rc<Vec<f64>>> {
        if let Some(g) = &self.given {
            return Some(g.1.clone());
        }
        let nodes = self.view.tree.nodes.len();
        Some(
            self.pending
                .weights
                .get_or_init(|| Rc::new(pgmotion_core::index::topk::node_weights(self, nodes)))
                .clone(),
        )
    }
}

/// N and N_i of an index as a search sees them (the generation's and the
/// pending clips'), with its tree: what scoring one pair needs.
pub struct Statistics {
    pub meta: MetaData,
    pub view: Rc<View>,
    pub pending: Rc<PendingSet>,
}

impl Statistics {
    pub fn num_clips(&self) -> u64 {
        self.view.clips + self.pending.clips.len() as u64
    }
    pub fn node_clips(&self, node: u32) -> u64 {
        self.view.stats[node as usize].clips as u64 + self.pending.node_clips[node as usize]
    }
    pub fn query_counts(&self, poses: &[CorePose]) -> Vec<(u32, u64)> {
        super::reader::query_counts(&self.view.tree, &self.meta, poses)
    }
}

/// The statistics of the index as it stands, read in place (from the
/// backend's cache when unchanged); `None` when the index has no stored
/// tree yet, or changed while it was read (the caller reads it whole).
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn statistics(index: pg_sys::Relation) -> Option<Statistics> {
    let meta = read_meta(index);
    if meta.generation == 0 {
        return None;
    }
    let oid = (*index).rd_id.to_u32();
    let relnode = (*index).rd_node.relNode.to_u32();
    let cacheable = (*(*index).rd_rel).relpersistence == pg_sys::RELPERSISTENCE_PERMANENT as std::ffi::c_char;
    let (view, pending) = CACHE.with(|cache| {
        let mut cache = cache.borrow_mut();
        let c = cache.entry(oid).or_default();
        if !cacheable || c.relnode != relnode {
            *c = Cached {
                relnode,
                ..Cached::default()
            };
        }
        let view = match c.view.clone().filter(|v| v.number == meta.generation) {
            Some(v) => v,
            None => {
                let v = Rc::new(read_view(index, &meta)?);
                if cacheable {
                    c.view = Some(v.clone());
                }
                v
            }
        };
        let pending = read_pending(index, &view, c.pending.as_ref(), cacheable)?;
        if cacheable {
            c.pending = Some(pending.clone());
        }
        Some((view, pending))
    })?;
    // The pending clips read belong with this generation only if it is
    // still the metapage's (a merge may have moved them into the next).
    if read_meta(index).generation != meta.generation {
        return None;
    }
    Some(Statistics { meta, view, pending })
}

/// N, N_i and the tree of an index: in place, else from the index read
/// whole (an index without a stored tree yet, or one that changed while
/// read in place).
pub enum IndexStatistics {
    InPlace(Statistics),
    Whole(Rc<super::reader::Contents>),
}

impl IndexStatistics {
    /// # Safety
    /// `index` must be an open vocabtree index relation.
    pub unsafe fn of(index: pg_sys::Relation) -> IndexStatistics {
        match statistics(index) {
            Some(s) => IndexStatistics::InPlace(s),
            None => IndexStatistics::Whole(super::reader::read_contents(index)),
        }
    }
    pub fn num_clips(&self) -> u64 {
        use pgmotion_core::scoring::PostingSource;
        match self {
            IndexStatistics::InPlace(s) => s.num_clips(),
            IndexStatistics::Whole(c) => c.postings.num_clips(),
        }
    }
    pub fn node_clips(&self, node: u32) -> u64 {
        use pgmotion_core::scoring::PostingSource;
        match self {
            IndexStatistics::InPlace(s) => s.node_clips(node),
            IndexStatistics::Whole(c) => c.postings.node_clips(node),
        }
    }
    pub fn query_counts(&self, poses: &[CorePose]) -> Vec<(u32, u64)> {
        match self {
            IndexStatistics::InPlace(s) => s.query_counts(poses),
            IndexStatistics::Whole(c) => c.query_counts(poses),
        }
    }
    /// w_i = ln(N/N_i) of every node under these statistics: the ones the
    /// backend keeps with the index state (and a pruned search uses),
    /// computed the first time any caller needs them.
    pub fn weights(&self) -> Rc<Vec<f64>> {
        let compute = || {
            Rc::new(pgmotion_core::scoring::idf_weights(
                self.num_clips(),
                self.tree().nodes.len(),
                |i| self.node_clips(i),
            ))
        };
        match self {
            IndexStatistics::InPlace(s) => s.pending.weights.get_or_init(compute).clone(),
            IndexStatistics::Whole(c) => c.weights.get_or_init(compute).clone(),
        }
    }
    /// The metapage the statistics were read with (the index's settings).
    pub fn meta(&self) -> &MetaData {
        match self {
            IndexStatistics::InPlace(s) => &s.meta,
            IndexStatistics::Whole(c) => &c.meta,
        }
    }
    /// The tree the statistics count over.
    pub fn tree(&self) -> &VocabTree {
        self.shared_tree()
    }
    /// The same tree, as the backend keeps it (the same `Rc` while the
    /// index's tree is unchanged).
    pub fn shared_tree(&self) -> &Rc<VocabTree> {
        match self {
            IndexStatistics::InPlace(s) => &s.view.tree,
            IndexStatistics::Whole(c) => &c.tree,
        }
    }
}

/// The best `k` clips of the index for the query's poses, best first,
/// read in place (see the module documentation), or `None` when that does
/// not apply: the index has no stored tree yet, `k` is more than
/// `1/share` of its clips, the core's pruning declines or gives up, or
/// the index changed while it was read. The ranking is the one of
/// [`super::ranking::Candidates`] over the index read whole, bit for bit.
///
/// # Safety
/// `index` must be an open vocabtree index relation.
pub unsafe fn best(
    index: pg_sys::Relation,
    query: &[CorePose],
    k: usize,
    share: usize,
    given: Option<&pgmotion_core::index::statistics::Statistics>,
) -> Option<(Vec<RankedClip>, TopKStats)> {
    let Statistics { meta, view, pending } = statistics(index)?;
    let n = view.clips + pending.clips.len() as u64;
    if (k as u64).saturating_mul(share as u64) > n {
        return None;
    }
    let q = super::reader::query_counts(&view.tree, &meta, query);
    let mut src = PageSource {
        index,
        view: &view,
        pending: &pending,
        limit: nblocks(index),
        failed: false,
        scratch: Vec::new(),
        ords: Vec::new(),
        given: None,
    };
    if let Some(s) = given {
        // Statistics given must cover the index's own counts (see
        // `ranking::covers`), and count over its tree (checked by the caller).
        if s.node_clips.len() != view.tree.nodes.len() || !super::ranking::covers(s, n, |i| src.own_node_clips(i)) {
            return None;
        }
        src.given = Some((s, std::rc::Rc::new(super::ranking::given_weights(s))));
    }
    let always: Vec<u32> = (view.clips as u32..n as u32).collect();
    let (found, stats) = top_k(
        &mut src,
        &view.tree,
        &q,
        k,
        &always,
        super::ranking::pruned_budget(n, true),
        || {
            // SAFETY: called from a backend, outside any critical section.
            pg_sys::check_for_interrupts!();
        },
    )?;
    if src.failed {
        return None;
    }
    let clips = found
        .iter()
        .map(|f| RankedClip {
            grid: f.grid,
            key: f.tie.0,
            tid: HeapTid::from_number(f.tie.1),
            score_bits: f.score_bits,
        })
        .collect();
    Some((clips, stats))
}
