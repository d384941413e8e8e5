//! A generation of posting lists: what its pages hold, worked out and
//! checked without PostgreSQL. [`plan_generation`] gives the lists and N_i
//! a written generation stores; [`GenerationDecoder`] turns the items of
//! its pages back into a [`Generation`], checking them; [`plan_merge`]
//! decides what `VACUUM` carries into the next one.

use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use super::segment::{decode_segment, DIRECTORY_TAG};
use super::tree::{decode_tree, leaf_counts, node_counts_of_leaves, NodeStats};
use super::{HeapTid, PendingClip, Unit};
use crate::scoring::{clip_norms, idf, ClipId, MemIndex, PostingSource};
use crate::vocabtree::{TreeParams, VocabTree};

/// "No block": the end of a chain, a leaf without postings.
pub const NO_BLOCK: u32 = u32::MAX;

/// A clip of an index: heap TID and key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClipRef {
    pub tid: HeapTid,
    pub key: i64,
}

/// One clip of a generation to write: heap TID, key, and its (leaf,
/// frames) counts ascending by leaf.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerationClip {
    pub tid: HeapTid,
    pub key: i64,
    pub leaves: Vec<(u32, u64)>,
}

/// What the pages of a generation hold, before their blocks are known.
pub struct GenerationPlan {
    /// The directory: (TID number, key) ascending.
    pub directory: Vec<(u64, u64)>,
    /// Every leaf's posting list, (clip ordinal + 1, frames) ascending
    /// (see `clips`); empty for inner nodes.
    pub lists: Vec<Vec<(u64, u64)>>,
    /// The forward records' stream, and where each clip's starts.
    pub forward: Vec<u8>,
    pub forward_starts: Vec<usize>,
    /// N_i of every node; `posting_block` still [`NO_BLOCK`].
    pub stats: Vec<NodeStats>,
}

/// The lists and N_i of a generation of `clips` (ascending by TID).
pub fn plan_generation(tree: &VocabTree, clips: &[GenerationClip]) -> GenerationPlan {
    let n = tree.nodes.len();
    let directory = clips.iter().map(|c| (c.tid.number(), c.key as u64)).collect();
    let mut lists: Vec<Vec<(u64, u64)>> = vec![Vec::new(); n];
    let mut stats = vec![
        NodeStats {
            clips: 0,
            posting_block: NO_BLOCK
        };
        n
    ];
    let mut last_clip = vec![usize::MAX; n];
    for (k, c) in clips.iter().enumerate() {
        for &(leaf, m) in &c.leaves {
            lists[leaf as usize].push((k as u64 + 1, m));
            for i in tree.ancestors(leaf) {
                if last_clip[i as usize] != k {
                    last_clip[i as usize] = k;
                    stats[i as usize].clips = stats[i as usize].clips.saturating_add(1);
                }
            }
        }
    }
    let (forward, forward_starts) = super::clips::forward_stream(clips.iter().map(|c| c.leaves.clone()));
    GenerationPlan {
        directory,
        lists,
        forward,
        forward_starts,
        stats,
    }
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
    pub blocks: Vec<u32>,
}

impl Generation {
    /// The generation's clip at this TID.
    pub fn find(&self, tid: HeapTid) -> Option<usize> {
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

    /// Clip k as a clip to write again.
    pub fn clip(&self, k: usize) -> GenerationClip {
        GenerationClip {
            tid: self.clips[k].tid,
            key: self.clips[k].key,
            leaves: self.leaves(k),
        }
    }
}

/// Decodes and checks the items of a generation's pages, chain after chain:
/// the tree's bytes ([`GenerationDecoder::new`]), the directory's segments,
/// then the posting segments. Errors name the block and item.
pub struct GenerationDecoder {
    number: u32,
    tree: VocabTree,
    stats: Vec<NodeStats>,
    expected_clips: u64,
    clips: Vec<ClipRef>,
    last_directory_tid: u64,
    leaves: Vec<Vec<(u32, u64)>>,
    /// The current posting list: (leaf, last TID).
    cur: Option<(u32, u64)>,
}

impl GenerationDecoder {
    /// Starts with the tree pages' bytes; `tree_nodes` and `clips` are what
    /// the metapage says.
    pub fn new(number: u32, tree_bytes: &[u8], tree_nodes: u32, clips: u64) -> Result<GenerationDecoder, String> {
        let (tree, stats) = decode_tree(tree_bytes)?;
        if tree.nodes.len() != tree_nodes as usize {
            return Err(format!(
                "tree has {} nodes, the metapage says {}",
                tree.nodes.len(),
                tree_nodes
            ));
        }
        Ok(GenerationDecoder {
            number,
            tree,
            stats,
            expected_clips: clips,
            clips: Vec::with_capacity(clips.min(1 << 24) as usize),
            last_directory_tid: 0,
            leaves: Vec::new(),
            cur: None,
        })
    }

    /// One item of a directory page.
    pub fn directory_item(&mut self, blk: u32, off: u16, item: &[u8]) -> Result<(), String> {
        let Some((DIRECTORY_TAG, pairs)) = decode_segment(item) else {
            return Err(format!("block {blk}, item {off} is not a directory segment"));
        };
        for (tid, key) in pairs {
            if tid <= self.last_directory_tid {
                return Err(format!("block {blk}, item {off}: directory TIDs are not ascending"));
            }
            self.last_directory_tid = tid;
            self.clips.push(ClipRef {
                tid: HeapTid::from_number(tid),
                key: key as i64,
            });
        }
        Ok(())
    }

    /// After the directory: checks its number of clips.
    pub fn end_directory(&mut self) -> Result<(), String> {
        if self.clips.len() as u64 != self.expected_clips {
            return Err(format!(
                "the directory has {} clips, the metapage says {}",
                self.clips.len(),
                self.expected_clips
            ));
        }
        self.leaves = vec![Vec::new(); self.clips.len()];
        Ok(())
    }

    /// One item of a posting page.
    pub fn posting_item(&mut self, blk: u32, off: u16, item: &[u8]) -> Result<(), String> {
        let at = || format!("block {blk}, item {off}");
        let Some((leaf, pairs)) = decode_segment(item) else {
            return Err(format!("{} is not a posting segment", at()));
        };
        if leaf as usize >= self.tree.nodes.len() || !self.tree.nodes[leaf as usize].is_leaf() {
            return Err(format!("{}: posting list of node {leaf}, which is not a leaf", at()));
        }
        let mut prev = match self.cur {
            Some((l, t)) if l == leaf => t,
            Some((l, _)) if l > leaf => return Err(format!("{}: posting lists are not in node order", at())),
            _ => {
                if self.stats[leaf as usize].posting_block != blk {
                    return Err(format!(
                        "{}: leaf {leaf}'s list starts here, its node says block {}",
                        at(),
                        self.stats[leaf as usize].posting_block
                    ));
                }
                0
            }
        };
        for (ord, m) in pairs {
            if ord <= prev {
                return Err(format!("{}: leaf {leaf}'s clips are not ascending", at()));
            }
            prev = ord;
            let k = (ord - 1) as usize;
            if k >= self.clips.len() {
                return Err(format!(
                    "{}: leaf {leaf} lists clip {k}, the directory has {}",
                    at(),
                    self.clips.len()
                ));
            }
            self.leaves[k].push((leaf, m));
        }
        self.cur = Some((leaf, prev));
        Ok(())
    }

    /// After the posting lists: the clips' node counts, checked against N_i
    /// and the leaves' first blocks.
    pub fn finish(self, blocks: Vec<u32>) -> Result<Generation, String> {
        let tree = self.tree;
        let n = tree.nodes.len();
        let mut mem = MemIndex::new(n);
        let mut scratch = vec![0u64; n];
        for l in &self.leaves {
            mem.insert(node_counts_of_leaves(&tree, l, &mut scratch));
        }
        for (i, s) in self.stats.iter().enumerate() {
            let have = mem.node_clips(i as u32).min(u32::MAX as u64) as u32;
            if have != s.clips {
                return Err(format!(
                    "node {i}: N_i is {} on the tree pages but {have} clips' postings reach it",
                    s.clips
                ));
            }
            if tree.nodes[i].is_leaf() && (s.posting_block == NO_BLOCK) != mem.postings(i as u32).is_empty() {
                return Err(format!("leaf {i}: its posting list and its node disagree"));
            }
        }
        Ok(Generation {
            number: self.number,
            tree: Rc::new(tree),
            clips: self.clips,
            mem,
            blocks,
        })
    }
}

/// The weighted build points of the tree: the build samples of the first
/// `limit` clips (0: all) — the core's `sample_build_segments` rule,
/// recorded per distinct pose when the entry was made. They depend only on
/// each clip, not on table order or on how the index was built, so CREATE
/// INDEX, REINDEX, the tree VACUUM builds for an index created empty, and a
/// restored dump all get the tree the core builds from the same clips.
pub fn build_points<'a>(clips: impl Iterator<Item = &'a [Unit]>, limit: usize) -> HashMap<u64, u64> {
    let mut points = HashMap::new();
    let limit = if limit > 0 { limit } else { usize::MAX };
    for units in clips.take(limit) {
        for u in units {
            if u.samples > 0 {
                *points.entry(u.pose).or_insert(0) += u.samples as u64;
            }
        }
    }
    points
}

/// The tree from weighted build points.
pub fn build_tree(points: HashMap<u64, u64>, params: &TreeParams) -> VocabTree {
    VocabTree::build_weighted(points, params, &mut |_, _| {})
}

/// A generation's posting lists and the pending clips' as one posting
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
        let mut norms = Vec::with_capacity(p.clip_slots());
        if let Some(g) = &p.base {
            norms.extend(clip_norms(&w, (0..offset).map(|d| g.mem.clip_counts(d))));
        }
        norms.extend(clip_norms(
            &w,
            (0..p.delta.clip_slots() as u32).map(|d| p.delta.clip_counts(d)),
        ));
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

/// What a merge carries into the next generation.
#[derive(Debug, Default)]
pub struct MergePlan {
    /// The generation's clips that stay, then (see [`MergePlan::add_incoming`])
    /// the pending ones merged.
    pub kept: Vec<GenerationClip>,
    /// The generation's clips that are dead.
    pub old_dead: u64,
    /// Indices (into the pending clips) of the complete, live pending clips
    /// not in the generation yet.
    pub incoming: Vec<usize>,
    /// Pending clips whose entry lacks parts (still being inserted).
    pub unfinished: u64,
    /// Pending entries to remove once merged (including those a merge that
    /// did not finish already put into the generation).
    pub merged: HashSet<HeapTid>,
}

/// Sorts the clips of the generation and the pending list into what stays,
/// what is dead, what comes in.
pub fn plan_merge(
    old: Option<&Generation>,
    pending: &[PendingClip],
    mut is_dead: impl FnMut(HeapTid) -> bool,
) -> MergePlan {
    let mut plan = MergePlan::default();
    for (k, p) in pending.iter().enumerate() {
        if is_dead(p.tid) {
            // removed by the sweep
        } else if old.is_some_and(|g| g.find(p.tid).is_some()) {
            plan.merged.insert(p.tid); // merged by a merge that did not finish
        } else if p.complete() {
            plan.incoming.push(k);
        } else {
            plan.unfinished += 1;
        }
    }
    if let Some(g) = old {
        for k in 0..g.clips.len() {
            if is_dead(g.clips[k].tid) {
                plan.old_dead += 1;
            } else {
                plan.kept.push(g.clip(k));
            }
        }
    }
    plan
}

impl MergePlan {
    /// Adds the incoming pending clips, descended through `tree`, to the
    /// clips kept, and sorts them by TID.
    pub fn add_incoming(&mut self, tree: &VocabTree, pending: &[PendingClip]) {
        for &k in &self.incoming {
            let p = &pending[k];
            self.kept.push(GenerationClip {
                tid: p.tid,
                key: p.key,
                leaves: leaf_counts(tree, &p.units),
            });
            self.merged.insert(p.tid);
        }
        self.kept.sort_unstable_by_key(|c| c.tid);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::segment::encode_segment;
    use crate::index::tree::encode_tree;
    use crate::index::{aggregate_units, Unit};
    use crate::pose::Pose;
    use crate::vocabtree::Sampling;
    use proptest::prelude::*;

    fn clips(n: usize, seed: u64) -> Vec<(HeapTid, i64, Vec<Unit>)> {
        (0..n)
            .map(|k| {
                let poses: Vec<Pose> = (0..60u64)
                    .map(|f| {
                        Pose::from_bits_truncate(
                            (seed ^ (k as u64 * 31 + f / 3)).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 45,
                        )
                    })
                    .collect();
                (
                    HeapTid::new(k as u32 / 7, (k % 7 + 1) as u16),
                    k as i64 * 10 - 50,
                    aggregate_units(&poses, false, &Sampling::default()),
                )
            })
            .collect()
    }

    /// Writes a plan as pages of `cap` bytes (as the access method does,
    /// with made-up block numbers) and decodes them.
    fn write_and_read(tree: &VocabTree, gen: &[GenerationClip], cap: usize) -> Result<Generation, String> {
        let plan = plan_generation(tree, gen);
        let mut stats = plan.stats.clone();
        let mut blocks = Vec::new();
        let block = std::cell::Cell::new(1u32);
        let used = std::cell::Cell::new(0usize);
        let mut pages: Vec<(u32, Vec<Vec<u8>>)> = Vec::new();
        let chain = |tag: u32, pairs: &[(u64, u64)], pages: &mut Vec<(u32, Vec<Vec<u8>>)>| {
            crate::index::cut_segments(
                tag,
                pairs,
                || cap - used.get(),
                || {
                    block.set(block.get() + 1);
                    used.set(0);
                },
                |b: &[u8]| {
                    if cap - used.get() < b.len() {
                        block.set(block.get() + 1);
                        used.set(0);
                    }
                    used.set(used.get() + b.len());
                    if pages.last().map(|p| p.0) != Some(block.get()) {
                        pages.push((block.get(), Vec::new()));
                    }
                    pages.last_mut().unwrap().1.push(b.to_vec());
                    block.get()
                },
            )
        };
        chain(DIRECTORY_TAG, &plan.directory, &mut pages);
        let directory = std::mem::take(&mut pages);
        let mut postings = Vec::new();
        for (leaf, list) in plan.lists.iter().enumerate() {
            if let Some(b) = chain(leaf as u32, list, &mut postings) {
                stats[leaf].posting_block = b;
            }
        }
        let mut d = GenerationDecoder::new(5, &encode_tree(tree, &stats), tree.nodes.len() as u32, gen.len() as u64)?;
        for (blk, items) in &directory {
            blocks.push(*blk);
            for (i, it) in items.iter().enumerate() {
                d.directory_item(*blk, i as u16 + 1, it)?;
            }
        }
        d.end_directory()?;
        for (blk, items) in &postings {
            blocks.push(*blk);
            for (i, it) in items.iter().enumerate() {
                d.posting_item(*blk, i as u16 + 1, it)?;
            }
        }
        d.finish(blocks)
    }

    fn tree_of(c: &[(HeapTid, i64, Vec<Unit>)]) -> VocabTree {
        build_tree(
            build_points(c.iter().map(|c| c.2.as_slice()), 0),
            &TreeParams::default(),
        )
    }

    fn descend(tree: &VocabTree, c: &[(HeapTid, i64, Vec<Unit>)]) -> Vec<GenerationClip> {
        c.iter()
            .map(|(t, k, u)| GenerationClip {
                tid: *t,
                key: *k,
                leaves: leaf_counts(tree, u),
            })
            .collect()
    }

    #[test]
    fn written_generation_reads_back_with_the_core_counts() {
        let c = clips(120, 1);
        let tree = tree_of(&c);
        let gen = descend(&tree, &c);
        let g = write_and_read(&tree, &gen, 300).unwrap();
        assert_eq!(g.clips.len(), 120);
        let mut core = MemIndex::new(tree.nodes.len());
        for (k, (t, key, u)) in c.iter().enumerate() {
            assert_eq!(g.clips[k], ClipRef { tid: *t, key: *key });
            assert_eq!(g.leaves(k), gen[k].leaves);
            let units: Vec<(Pose, u32)> = u.iter().map(|u| (u.core_pose(), u.count)).collect();
            core.insert_units(&tree, &units);
            assert_eq!(g.mem.clip_counts(k as u32), core.clip_counts(k as u32));
        }
        for i in 0..tree.nodes.len() as u32 {
            assert_eq!(g.mem.node_clips(i), core.node_clips(i));
        }
        // A damaged N_i is found.
        let plan = plan_generation(&tree, &gen);
        let mut stats = plan.stats;
        stats[0].clips += 1;
        let mut d = GenerationDecoder::new(5, &encode_tree(&tree, &stats), tree.nodes.len() as u32, 0).unwrap();
        d.end_directory().unwrap();
        let e = d.finish(vec![]).err().unwrap();
        assert!(e.starts_with("node 0: N_i is 121 on the tree pages but 0"), "{e}");
    }

    #[test]
    fn merge_plan_sorts_clips() {
        let c = clips(30, 2);
        let tree = tree_of(&c);
        let gen = descend(&tree, &c[..20]);
        let g = write_and_read(&tree, &gen, 500).unwrap();
        // Pending: clips 15..30 (15..20 already merged), 25 incomplete; dead: 3 and 22.
        let pending: Vec<PendingClip> = c[15..]
            .iter()
            .enumerate()
            .map(|(i, (t, k, u))| PendingClip {
                tid: *t,
                key: *k,
                units: u.clone(),
                parts: if i + 15 == 25 { 1 } else { 2 },
                nparts: 2,
            })
            .collect();
        let dead = [c[3].0, c[22].0];
        let mut plan = plan_merge(Some(&g), &pending, |t| dead.contains(&t));
        assert_eq!(plan.old_dead, 1);
        assert_eq!(plan.unfinished, 1);
        assert_eq!(plan.merged.len(), 5);
        assert_eq!(plan.incoming.len(), 15 - 5 - 1 - 1);
        plan.add_incoming(&tree, &pending);
        assert_eq!(plan.kept.len(), 19 + 8);
        assert!(plan.kept.windows(2).all(|w| w[0].tid < w[1].tid));
        assert_eq!(plan.merged.len(), 13);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 8, .. ProptestConfig::default() })]

        #[test]
        fn generations_round_trip(n in 1usize..80, seed: u64, cap in 120usize..2000) {
            let c = clips(n, seed);
            let tree = tree_of(&c);
            let gen = descend(&tree, &c);
            let g = write_and_read(&tree, &gen, cap).unwrap();
            prop_assert_eq!(gen.len(), n);
            for (k, want) in gen.iter().enumerate() {
                prop_assert_eq!(g.clip(k), want.clone());
            }
        }

        #[test]
        fn arbitrary_items_never_panic(items in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..64), 0..20)) {
            let c = clips(10, 3);
            let tree = tree_of(&c);
            let stats = vec![NodeStats::default(); tree.nodes.len()];
            let mut d = GenerationDecoder::new(1, &encode_tree(&tree, &stats), tree.nodes.len() as u32, 0).unwrap();
            for (i, it) in items.iter().enumerate() {
                let _ = d.directory_item(1, i as u16, it);
            }
            let _ = d.end_directory();
            for (i, it) in items.iter().enumerate() {
                let _ = d.posting_item(2, i as u16, it);
                let _ = d.posting_item(2, i as u16, &encode_segment(i as u32, &[(65537, 1)]));
            }
            let _ = d.finish(vec![]);
        }
    }
}
