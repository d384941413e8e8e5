//! IDF-weighted L1 scoring of clips against a query, as the founding thesis
//! defines it (after Nistér & Stewénius 2006), with an exhaustive reference
//! scorer and a fast one over posting lists.
//!
//! # Formulas
//!
//! A clip or a query is a sequence of *units* `(pose, count)` (frames, or
//! segments counting 1 each: [`crate::segment::units`]). Every unit passes
//! through the nodes of its path in the vocabulary ([`Vocabulary`]: for the
//! tree, the root-to-leaf path of its pose). For node i:
//!
//! ```text
//! n_i   = Σ count of the query's units passing through node i
//! m_i   = Σ count of database clip d's units passing through node i
//! N     = number of clips in the index
//! N_i   = number of clips with m_i > 0
//! w_i   = ln(N / N_i)            (w_i = 0 when N_i = 0: no clip to match)
//! q_i   = n_i · w_i,   d_i = m_i · w_i
//! s(q,d) = ‖ q/‖q‖₁ − d/‖d‖₁ ‖₁     summed over all nodes
//! ```
//!
//! 0 means identical normalised vectors, 2 means no node in common; lower is
//! better. A zero vector (‖·‖₁ = 0, e.g. every node it reaches holds every
//! clip) is left at 0 rather than divided.
//!
//! # The fast identity
//!
//! With q̂ = q/‖q‖₁ and d̂ = d/‖d‖₁ both non-negative, |a − b| = a + b −
//! 2·min(a, b) gives
//!
//! ```text
//! s(q,d) = ‖q̂‖₁ + ‖d̂‖₁ − 2 Σ_{i : n_i>0, m_i>0, w_i>0} min(q̂_i, d̂_i)
//! ```
//!
//! where ‖q̂‖₁, ‖d̂‖₁ ∈ {0, 1}. Only nodes that **both** sides reach
//! contribute, so [`FastScorer`] walks the posting lists of the query's
//! nodes only, accumulates the sum of minima per clip, and every clip it
//! never touches scores ‖q̂‖₁ + ‖d̂‖₁ (2 in general). It needs, from a
//! [`PostingSource`]: N, N_i for the query's nodes, each of those nodes'
//! postings `(clip, m_i)`, and each touched clip's ‖d‖₁.
//!
//! # What to store for ‖d‖₁
//!
//! ‖d‖₁ = Σ_i m_i ln(N/N_i) depends on N and on the N_i of the clip's nodes,
//! which change when clips are inserted or deleted. Splitting the logarithm
//! (every node with m_i > 0 has N_i ≥ 1):
//!
//! ```text
//! ‖d‖₁ = L_d · ln N − T_d,    L_d = Σ_i m_i (integer, fixed),
//!                             T_d = Σ_i m_i · ln N_i
//! ```
//!
//! ([`ClipNormParts`]). L_d never changes; a change of N alone costs nothing
//! (ln N is shared); a change of N_i by an insert or delete changes T_d by
//! m_i(d)·(ln N_i' − ln N_i) for exactly the clips in node i's posting list,
//! so an access method can store (L_d, T_d) per clip and update T_d along
//! the posting lists of the nodes an insert or delete touched — or store
//! nothing and recompute all norms in one pass over the postings
//! ([`MemIndex::refresh`] does the latter). Either way the norm is the one
//! of the **current** statistics, and the fast score equals the reference
//! to rounding (the tests check 1e-9).
//!
//! # What an index must store (for an access method)
//!
//! Everything [`FastScorer`] reads goes through [`PostingSource`]; an
//! implementation over index pages gives the same scores (to 1e-9, and
//! bit for bit if it follows the evaluation order below) when it stores:
//!
//! * **The tree**: [`VocabTree::nodes`] as they are (node ids are arena
//!   indices; a node's children are `first_child .. first_child +
//!   num_children`; each non-root node's exemplar). Descent is
//!   [`VocabTree::descend`] / [`VocabTree::path_into`]; the nodes a unit
//!   passes through are its whole root-to-leaf path, root included.
//! * **Per index**: N, the number of live clips.
//! * **Per node i**: its posting list of `(clip, m_i)` with m_i > 0 only,
//!   where m_i is the sum of the counts of the clip's units whose path
//!   passes through i — so an inner node's list is the union of its
//!   children's with the counts summed; and N_i, the number of live
//!   clips in that list (its length once deleted clips are removed). The
//!   root's N_i is always N (w = 0), so the root's list need not be stored:
//!   a node with N_i = N contributes nothing to any score and may be
//!   skipped.
//! * **Per clip d**: its id (the ranking tie-break: equal scores rank by
//!   ascending id, so ids must follow the same order as the clip keys the
//!   caller ranks by) and ‖d‖₁ = Σ_i m_i w_i under the current N and N_i —
//!   either recomputed, or from the two stored parts L_d = Σ_i m_i
//!   (integer, fixed at insert) and T_d = Σ_i m_i ln N_i (updated along the
//!   posting lists of the nodes whose N_i an insert or delete changed) as
//!   ‖d‖₁ = L_d ln N − T_d ([`ClipNormParts`], which snaps values within
//!   rounding of 0 to 0).
//! * **Per query** nothing is stored: n_i = [`node_counts`] of the query's
//!   units, made with the same segmentation setting as the clips'
//!   ([`crate::segment::units`]: segmented, a run of identical poses counts
//!   1; unsegmented, its length).
//!
//! The evaluation order of [`FastScorer::query`]: w_i = ln(N/N_i) ([`idf`]) for
//! the query's nodes in ascending node id, skipping w_i = 0; q̂_i = n_i w_i /
//! Σ_j n_j w_j; then for each such node in ascending id and each posting in
//! ascending clip id, `acc[d] += min(q̂_i, m_i w_i / ‖d‖₁)` in f64; finally
//! s = `score_from_parts(‖q‖₁ > 0, ‖d‖₁ > 0, acc[d])` ([`score_from_parts`]) for touched clips
//! and `score_from_parts(‖q‖₁ > 0, ‖d‖₁ > 0, 0)` for the others (a clip
//! reaching no weighted node: 1 or 2). Scores can come out a few ulps below
//! 0 for an identical clip; rankings compare [`rank_key`]s.
//!
//! # Rankings
//!
//! A ranking orders clips by score ascending; to make it immune to rounding
//! noise, scores are compared on a 1e-12 grid ([`rank_key`]), and ties are
//! broken by ascending clip id.

use crate::pose::Pose;
use crate::vocabtree::VocabTree;
use std::collections::HashMap;

/// A clip's dense id in an index (0, 1, 2, …). An access method maps its
/// own keys (heap TIDs) to dense slots, e.g. through a clip directory.
pub type ClipId = u32;

/// Maps a pose to the nodes a unit of it passes through.
pub trait Vocabulary {
    /// Number of nodes (ids are `0..num_nodes()`).
    fn num_nodes(&self) -> usize;
    /// The nodes a pose passes through, written into `out` (cleared first).
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>);
}

impl Vocabulary for VocabTree {
    fn num_nodes(&self) -> usize {
        self.nodes.len()
    }
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>) {
        self.path_into(pose, out);
    }
}

/// A tree whose descents are remembered: each distinct pose descends once
/// while the memo holds fewer than its capacity (then the others descend
/// every time). For callers that weigh many clips over one tree (a select
/// list computing `poses <=> q` row by row): clips of a library share most
/// of their poses.
pub struct MemoTree<'a> {
    tree: &'a VocabTree,
    leaves: std::cell::RefCell<&'a mut LeafMemo>,
    capacity: usize,
}

/// Each remembered pose's leaf, by the pose's bits.
pub type LeafMemo = HashMap<u64, u32, std::hash::BuildHasherDefault<PoseHasher>>;

/// A hasher for a pose's bits (one `u64` each): a multiply and a shift,
/// where the default hasher runs SipHash over every key (a quarter of
/// `<=>`'s time row by row). Not for keys an adversary chooses to collide:
/// a memo's keys are the poses of the clips it weighs.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseHasher(u64);

impl std::hash::Hasher for PoseHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, x: u64) {
        // The high bits of the product depend on every bit of the key.
        self.0 = (self.0 ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(26);
    }
}

impl<'a> MemoTree<'a> {
    /// `leaves` must have been filled by descents of this tree only.
    pub fn new(tree: &'a VocabTree, leaves: &'a mut LeafMemo, capacity: usize) -> MemoTree<'a> {
        MemoTree {
            tree,
            leaves: std::cell::RefCell::new(leaves),
            capacity,
        }
    }

    /// A pose's leaf, remembered.
    fn leaf(&self, pose: Pose) -> u32 {
        let mut leaves = self.leaves.borrow_mut();
        match leaves.get(&pose.bits()) {
            Some(&l) => l,
            None => {
                let l = self.tree.descend(pose);
                if leaves.len() < self.capacity {
                    leaves.insert(pose.bits(), l);
                }
                l
            }
        }
    }

    /// [`node_counts`] of the units over the tree, bit for bit: each
    /// unit's leaf (remembered), then the counts above the leaves
    /// ([`crate::index::node_counts_of_leaves`]: depth by depth in a tree
    /// numbered breadth first) rather than every node of every path
    /// gathered and sorted.
    pub fn node_counts(&self, units: &[(Pose, u32)], scratch: &mut Vec<u64>) -> Vec<(u32, u64)> {
        let leaves: Vec<(u32, u64)> = units.iter().map(|&(p, c)| (self.leaf(p), c as u64)).collect();
        if scratch.len() != self.tree.nodes.len() {
            // Zeroed by the allocator: a tree numbered breadth first never
            // touches it.
            *scratch = vec![0; self.tree.nodes.len()];
        }
        crate::index::node_counts_of_leaves(self.tree, &leaves, scratch)
    }
}

impl Vocabulary for MemoTree<'_> {
    fn num_nodes(&self) -> usize {
        self.tree.nodes.len()
    }
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>) {
        let leaf = self.leaf(pose);
        self.tree.leaf_path_into(leaf, out);
    }
}

/// The flat-vocabulary baseline: every distinct pose of the vocabulary's
/// poses is a word (a node); a pose outside the vocabulary reaches no node.
#[derive(Clone, Debug, Default)]
pub struct FlatVocabulary {
    words: HashMap<u64, u32>,
}

impl FlatVocabulary {
    /// Words from the given poses, numbered in order of first appearance.
    pub fn new<I: IntoIterator<Item = Pose>>(poses: I) -> FlatVocabulary {
        let mut words = HashMap::new();
        for p in poses {
            let n = words.len() as u32;
            words.entry(p.bits()).or_insert(n);
        }
        FlatVocabulary { words }
    }
}

impl Vocabulary for FlatVocabulary {
    fn num_nodes(&self) -> usize {
        self.words.len()
    }
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>) {
        out.clear();
        if let Some(&w) = self.words.get(&pose.bits()) {
            out.push(w);
        }
    }
}

/// The node counts of a unit sequence: `(node, Σ count)` for every node
/// reached, ascending by node. These are n_i (query) or m_i (clip).
pub fn node_counts<V: Vocabulary + ?Sized>(vocab: &V, units: &[(Pose, u32)]) -> Vec<(u32, u64)> {
    // Each distinct pose descends once: units sorted by pose, counts summed.
    let mut by_pose: Vec<(u64, u64)> = units.iter().map(|&(p, c)| (p.bits(), c as u64)).collect();
    by_pose.sort_unstable_by_key(|x| x.0);
    let mut acc: Vec<(u32, u64)> = Vec::with_capacity(by_pose.len() * 4);
    let mut path = Vec::new();
    let mut i = 0;
    while i < by_pose.len() {
        let bits = by_pose[i].0;
        let mut c = 0u64;
        while i < by_pose.len() && by_pose[i].0 == bits {
            c += by_pose[i].1;
            i += 1;
        }
        vocab.nodes_into(Pose::from_bits_truncate(bits), &mut path);
        acc.extend(path.iter().map(|&n| (n, c)));
    }
    // Then the (node, count) pairs summed per node, ascending.
    acc.sort_unstable_by_key(|x| x.0);
    let mut v: Vec<(u32, u64)> = Vec::with_capacity(acc.len());
    for (n, c) in acc {
        match v.last_mut() {
            Some(last) if last.0 == n => last.1 += c,
            _ => v.push((n, c)),
        }
    }
    v.retain(|x| x.1 > 0);
    v
}

/// w_i = ln(N / N_i), 0 when N_i = 0.
#[inline]
pub fn idf(num_clips: u64, node_clips: u64) -> f64 {
    if node_clips == 0 || num_clips == 0 {
        0.0
    } else {
        (num_clips as f64 / node_clips as f64).ln()
    }
}

/// w_i = ln(N/N_i) of nodes `0..num_nodes` ([`idf`] of each). Most nodes
/// of a large tree are reached by few clips, so the weights of the
/// smallest N_i are computed once each (the same values: the same
/// arguments to [`idf`]).
pub fn idf_weights(num_clips: u64, num_nodes: usize, node_clips: impl Fn(u32) -> u64) -> Vec<f64> {
    const KNOWN: usize = 1024;
    let mut known = [f64::NAN; KNOWN];
    (0..num_nodes as u32)
        .map(|i| {
            let n = node_clips(i);
            match known.get_mut(n as usize) {
                Some(w) if w.is_nan() => {
                    *w = idf(num_clips, n);
                    *w
                }
                Some(w) => *w,
                None => idf(num_clips, n),
            }
        })
        .collect()
}

/// ‖d‖₁ = Σ_i m_i w_i of each clip's node counts under the weights `w`
/// (0 for a deleted clip, `None`).
pub fn clip_norms<'a>(
    w: &'a [f64],
    clips: impl Iterator<Item = Option<&'a [(u32, u64)]>> + 'a,
) -> impl Iterator<Item = f64> + 'a {
    clips.map(move |c| c.unwrap_or(&[]).iter().map(|&(i, m)| m as f64 * w[i as usize]).sum())
}

/// A clip's node counts weighted by w_i = ln(N/N_i): `(node, m_i·w_i)` in
/// ascending node order, and their sum ‖d‖₁ (summed in that order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Weighted {
    entries: Vec<(u32, f64)>,
    norm: f64,
}

impl Weighted {
    /// Weighs node counts ([`node_counts`]: ascending nodes, each once; an
    /// unsorted list is sorted first) under the statistics N and N_i.
    pub fn new(num_clips: u64, node_clips: impl Fn(u32) -> u64, counts: &[(u32, u64)]) -> Weighted {
        Weighted::with_weights(|i| idf(num_clips, node_clips(i)), counts)
    }

    /// As [`Weighted::new`], with w_i given (`weight(i)` = ln(N/N_i), kept
    /// by a caller that weighs many clips under the same statistics): the
    /// same value, bit for bit.
    pub fn with_weights(weight: impl Fn(u32) -> f64, counts: &[(u32, u64)]) -> Weighted {
        let sorted;
        let counts = if counts.windows(2).all(|w| w[0].0 < w[1].0) {
            counts
        } else {
            let mut c = counts.to_vec();
            c.sort_unstable();
            c.dedup_by_key(|x| x.0);
            sorted = c;
            &sorted
        };
        let mut norm = 0.0;
        let entries = counts
            .iter()
            .map(|&(i, k)| {
                let v = k as f64 * weight(i);
                norm += v;
                (i, v)
            })
            .collect();
        Weighted { entries, norm }
    }

    /// s(q, d) = ‖q/‖q‖₁ − d/‖d‖₁‖₁ by the definition, over the union of
    /// the two clips' nodes in ascending order (a merge of the two lists).
    pub fn score(&self, clip: &Weighted) -> f64 {
        let share = |v: f64, n: f64| if n > 0.0 { v / n } else { 0.0 };
        let (q, d) = (&self.entries, &clip.entries);
        let (mut a, mut b) = (0, 0);
        // -0.0, as `Iterator::sum` of f64 starts (so no nodes gives -0.0).
        let mut sum = -0.0;
        while a < q.len() || b < d.len() {
            let (x, y) = match (q.get(a), d.get(b)) {
                (Some(&(i, v)), Some(&(j, w))) if i == j => {
                    a += 1;
                    b += 1;
                    (v, w)
                }
                (Some(&(i, v)), Some(&(j, _))) if i < j => {
                    a += 1;
                    (v, 0.0)
                }
                (Some(&(_, v)), None) => {
                    a += 1;
                    (v, 0.0)
                }
                (_, Some(&(_, w))) => {
                    b += 1;
                    (0.0, w)
                }
                (None, None) => unreachable!(),
            };
            sum += (share(x, self.norm) - share(y, clip.norm)).abs();
        }
        // An L1 distance of two unit vectors: at most 2, but the rounding of
        // the shares can overshoot by an ulp or so.
        sum.min(2.0)
    }
}

impl Weighted {
    /// The same score as an index's search computes it ([`FastScorer`]):
    /// ‖q̂‖₁ + ‖d̂‖₁ − 2 Σ min(q̂_i, d̂_i) over the nodes the two share, summed
    /// in ascending node order (the query's), so bit for bit the score a
    /// search over an index holding `clip` gives it (not rounded as the
    /// definition's [`Weighted::score`] is).
    pub fn index_score(&self, clip: &Weighted) -> f64 {
        let (q, d) = (&self.entries, &clip.entries);
        let mut sum_min = 0.0;
        if self.norm > 0.0 {
            let mut b = 0;
            for &(i, v) in q {
                if v <= 0.0 {
                    continue;
                }
                while b < d.len() && d[b].0 < i {
                    b += 1;
                }
                match d.get(b) {
                    Some(&(j, w)) if j == i && w > 0.0 => {
                        let (qh, dh) = (v / self.norm, w / clip.norm);
                        sum_min += if qh < dh { qh } else { dh };
                    }
                    Some(_) => {}
                    None => break,
                }
            }
        }
        score_from_parts(self.norm > 0.0, clip.norm > 0.0, sum_min)
    }
}

/// s(q, d) = ‖q/‖q‖₁ − d/‖d‖₁‖₁ of one pair of node counts ([`node_counts`])
/// under the statistics N and N_i, by the definition: the sparse form of
/// [`reference_scores`] for one clip (the oracle of an index's search).
pub fn pair_score(num_clips: u64, node_clips: impl Fn(u32) -> u64, query: &[(u32, u64)], clip: &[(u32, u64)]) -> f64 {
    Weighted::new(num_clips, &node_clips, query).score(&Weighted::new(num_clips, &node_clips, clip))
}

/// The score from its parts: ‖q̂‖₁ + ‖d̂‖₁ − 2·Σ min.
#[inline]
pub fn score_from_parts(query_nonzero: bool, clip_nonzero: bool, sum_min: f64) -> f64 {
    (query_nonzero as u8 as f64) + (clip_nonzero as u8 as f64) - 2.0 * sum_min
}

/// The comparison key of a score in a ranking: the score on a 1e-12 grid.
#[inline]
pub fn rank_key(score: f64) -> i64 {
    (score * 1e12).round() as i64
}

/// Sorts `(clip, score)` by score (on the [`rank_key`] grid), then clip id.
pub fn sort_ranking(r: &mut [(ClipId, f64)]) {
    r.sort_by(|a, b| rank_key(a.1).cmp(&rank_key(b.1)).then(a.0.cmp(&b.0)));
}

/// ‖d‖₁ as stored parts (see the module documentation): L_d and T_d.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClipNormParts {
    /// L_d = Σ_i m_i (fixed for a clip).
    pub visits: u64,
    /// T_d = Σ_i m_i · ln N_i (changes with the N_i of the clip's nodes).
    pub log_sum: f64,
}

impl ClipNormParts {
    /// The parts from a clip's node counts and the current N_i.
    pub fn new<F: Fn(u32) -> u64>(counts: &[(u32, u64)], node_clips: F) -> ClipNormParts {
        let mut p = ClipNormParts::default();
        for &(i, m) in counts {
            p.visits += m;
            p.log_sum += m as f64 * (node_clips(i) as f64).ln();
        }
        p
    }
    /// Adjusts T_d for node i's N_i changing from `old` to `new` (both ≥ 1),
    /// where the clip has `m` there.
    pub fn node_changed(&mut self, m: u64, old: u64, new: u64) {
        self.log_sum += m as f64 * ((new as f64).ln() - (old as f64).ln());
    }
    /// ‖d‖₁ = L_d · ln N − T_d, snapped to 0 when it is within rounding of
    /// 0 (the exact value is 0 or at least ln(N/(N−1)) ≥ 1/N).
    pub fn norm(&self, num_clips: u64) -> f64 {
        let v = self.visits as f64 * (num_clips as f64).ln() - self.log_sum;
        let tol = 1e-12 * (self.visits as f64 * (num_clips.max(2) as f64).ln());
        if v <= tol {
            0.0
        } else {
            v
        }
    }
}

/// Everything the fast scorer reads from an index. Clip ids are dense:
/// `clip < clip_slots()`; deleted clips simply appear in no posting.
pub trait PostingSource {
    /// N: clips in the index.
    fn num_clips(&self) -> u64;
    /// Upper bound on clip ids (for the scorer's dense accumulators).
    fn clip_slots(&self) -> usize;
    /// N_i: clips with at least one unit through node i.
    fn node_clips(&self, node: u32) -> u64;
    /// ‖d‖₁ of a clip under the current N and N_i.
    fn clip_norm(&self, clip: ClipId) -> f64;
    /// Calls `f(clip, m_i)` for every clip with m_i > 0 at node i.
    fn for_each_posting<F: FnMut(ClipId, u64)>(&self, node: u32, f: F);
}

/// The result of one fast query: the clips sharing a weighted node with the
/// query, with their exact scores.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryResult {
    /// Whether ‖q‖₁ > 0.
    pub query_nonzero: bool,
    /// `(clip, score)` for every clip sharing a node of w_i > 0 with the
    /// query, in ascending clip id. Any other clip d scores
    /// `‖q̂‖₁ + ‖d̂‖₁` (see [`QueryResult::untouched_score`]).
    pub touched: Vec<(ClipId, f64)>,
}

impl QueryResult {
    /// The score of a clip the query never touched, given its ‖d‖₁.
    pub fn untouched_score(&self, clip_norm: f64) -> f64 {
        score_from_parts(self.query_nonzero, clip_norm > 0.0, 0.0)
    }
}

/// The fast scorer: walks only the posting lists of the nodes the query
/// reaches. Keeps its scratch buffers between queries.
#[derive(Clone, Debug, Default)]
pub struct FastScorer {
    acc: Vec<f64>,
    seen: Vec<bool>,
    touched: Vec<ClipId>,
}

impl FastScorer {
    /// A scorer with empty scratch buffers.
    pub fn new() -> FastScorer {
        FastScorer::default()
    }

    /// Scores the query's node counts `(node, n_i)` (as [`node_counts`]
    /// gives them) against every clip sharing a weighted node with it.
    pub fn query<S: PostingSource>(&mut self, src: &S, query: &[(u32, u64)]) -> QueryResult {
        let big_n = src.num_clips();
        let slots = src.clip_slots();
        if self.acc.len() < slots {
            self.acc.resize(slots, 0.0);
            self.seen.resize(slots, false);
        }
        // q_i and ‖q‖₁ over the query's nodes.
        let mut qs: Vec<(u32, f64, f64)> = Vec::with_capacity(query.len()); // (node, q_i, w_i)
        let mut qnorm = 0.0;
        for &(i, n) in query {
            if n == 0 {
                continue;
            }
            let w = idf(big_n, src.node_clips(i));
            if w > 0.0 {
                let q = n as f64 * w;
                qnorm += q;
                qs.push((i, q, w));
            }
        }
        if qnorm > 0.0 {
            for &(i, q, w) in &qs {
                let qh = q / qnorm;
                let acc = &mut self.acc;
                let seen = &mut self.seen;
                let touched = &mut self.touched;
                src.for_each_posting(i, |d, m| {
                    let du = d as usize;
                    if !seen[du] {
                        seen[du] = true;
                        touched.push(d);
                    }
                    // ‖d‖₁ ≥ m·w > 0 here.
                    let dh = m as f64 * w / src.clip_norm(d);
                    acc[du] += if qh < dh { qh } else { dh };
                });
            }
        }
        if self.touched.len() > slots / 8 {
            // Most clips touched (lists of inner nodes): read off in
            // order, which costs less than sorting them.
            self.touched.clear();
            self.touched
                .extend((0..slots).filter(|&d| self.seen[d]).map(|d| d as ClipId));
        } else {
            self.touched.sort_unstable();
        }
        let mut out = Vec::with_capacity(self.touched.len());
        for &d in &self.touched {
            let du = d as usize;
            let nz = src.clip_norm(d) > 0.0;
            out.push((d, score_from_parts(qnorm > 0.0, nz, self.acc[du])));
            self.acc[du] = 0.0;
            self.seen[du] = false;
        }
        self.touched.clear();
        QueryResult {
            query_nonzero: qnorm > 0.0,
            touched: out,
        }
    }

    /// The full ranking of `clips` (every live clip id to rank) for a query.
    pub fn rank<S: PostingSource>(&mut self, src: &S, query: &[(u32, u64)], clips: &[ClipId]) -> Vec<(ClipId, f64)> {
        let r = self.query(src, query);
        let mut scored: HashMap<ClipId, f64> = r.touched.iter().copied().collect();
        let mut out: Vec<(ClipId, f64)> = clips
            .iter()
            .map(|&c| {
                (
                    c,
                    scored.remove(&c).unwrap_or_else(|| r.untouched_score(src.clip_norm(c))),
                )
            })
            .collect();
        sort_ranking(&mut out);
        out
    }
}

/// An in-memory index: per-node posting lists (inner nodes hold the union
/// of their children's, with summed counts), N_i, and cached ‖d‖₁.
#[derive(Clone, Debug, Default)]
pub struct MemIndex {
    postings: Vec<Vec<(ClipId, u64)>>,
    clips: Vec<Option<Vec<(u32, u64)>>>,
    num_clips: u64,
    norms: Vec<f64>,
    dirty: bool,
}

impl MemIndex {
    /// An empty index over a vocabulary of `num_nodes` nodes.
    pub fn new(num_nodes: usize) -> MemIndex {
        MemIndex {
            postings: vec![Vec::new(); num_nodes],
            ..MemIndex::default()
        }
    }

    /// Adds a clip from its node counts ([`node_counts`]); returns its id.
    /// Norms go stale until [`MemIndex::refresh`].
    pub fn insert(&mut self, counts: Vec<(u32, u64)>) -> ClipId {
        let id = self.clips.len() as ClipId;
        for &(i, m) in &counts {
            if m > 0 {
                self.postings[i as usize].push((id, m));
            }
        }
        self.clips.push(Some(counts));
        self.norms.push(0.0);
        self.num_clips += 1;
        self.dirty = true;
        id
    }

    /// Adds a clip from its units.
    pub fn insert_units<V: Vocabulary + ?Sized>(&mut self, vocab: &V, units: &[(Pose, u32)]) -> ClipId {
        self.insert(node_counts(vocab, units))
    }

    /// Removes a clip (its id is not reused). Returns whether it was live.
    pub fn remove(&mut self, id: ClipId) -> bool {
        let Some(slot) = self.clips.get_mut(id as usize) else {
            return false;
        };
        let Some(counts) = slot.take() else { return false };
        for (i, _) in counts {
            let p = &mut self.postings[i as usize];
            if let Ok(k) = p.binary_search_by_key(&id, |x| x.0) {
                p.remove(k);
            }
        }
        self.num_clips -= 1;
        self.dirty = true;
        true
    }

    /// Recomputes every ‖d‖₁ = Σ_i m_i w_i from the current statistics.
    pub fn refresh(&mut self) {
        let big_n = self.num_clips;
        let w: Vec<f64> = self.postings.iter().map(|p| idf(big_n, p.len() as u64)).collect();
        let norms: Vec<f64> = clip_norms(&w, self.clips.iter().map(|c| c.as_deref())).collect();
        self.norms = norms;
        self.dirty = false;
    }

    /// Whether norms are stale (an insert or remove since the last refresh).
    pub fn is_stale(&self) -> bool {
        self.dirty
    }

    /// Ids of the live clips, ascending.
    pub fn live_clips(&self) -> Vec<ClipId> {
        (0..self.clips.len() as ClipId)
            .filter(|&c| self.clips[c as usize].is_some())
            .collect()
    }

    /// A clip's node counts, if live.
    pub fn clip_counts(&self, id: ClipId) -> Option<&[(u32, u64)]> {
        self.clips.get(id as usize)?.as_deref()
    }

    /// The posting list of a node: `(clip, m_i)` ascending by clip.
    pub fn postings(&self, node: u32) -> &[(ClipId, u64)] {
        &self.postings[node as usize]
    }

    /// Total postings over all nodes.
    pub fn total_postings(&self) -> usize {
        self.postings.iter().map(|p| p.len()).sum()
    }
}

impl PostingSource for MemIndex {
    fn num_clips(&self) -> u64 {
        self.num_clips
    }
    fn clip_slots(&self) -> usize {
        self.clips.len()
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.postings[node as usize].len() as u64
    }
    fn clip_norm(&self, clip: ClipId) -> f64 {
        debug_assert!(!self.dirty, "MemIndex norms are stale: call refresh()");
        self.norms[clip as usize]
    }
    fn for_each_posting<F: FnMut(ClipId, u64)>(&self, node: u32, mut f: F) {
        for &(c, m) in &self.postings[node as usize] {
            f(c, m);
        }
    }
}

/// The exhaustive reference scorer: builds the dense vectors q and d over
/// all nodes for every clip from the units, from scratch, and returns
/// s(q, d) for each clip of `db` in order (`None` entries are deleted clips,
/// scored `f64::NAN` and not counted in N).
pub fn reference_scores<V: Vocabulary + ?Sized>(
    vocab: &V,
    db: &[Option<Vec<(Pose, u32)>>],
    query: &[(Pose, u32)],
) -> Vec<f64> {
    let nn = vocab.num_nodes();
    let mut path = Vec::new();
    let mut dense = |units: &[(Pose, u32)]| {
        let mut v = vec![0f64; nn];
        for &(p, c) in units {
            vocab.nodes_into(p, &mut path);
            for &i in &path {
                v[i as usize] += c as f64;
            }
        }
        v
    };
    let m: Vec<Option<Vec<f64>>> = db.iter().map(|c| c.as_ref().map(|u| dense(u))).collect();
    let big_n = m.iter().filter(|c| c.is_some()).count() as u64;
    let mut ni = vec![0u64; nn];
    for d in m.iter().flatten() {
        for (i, &x) in d.iter().enumerate() {
            if x > 0.0 {
                ni[i] += 1;
            }
        }
    }
    let w: Vec<f64> = ni.iter().map(|&x| idf(big_n, x)).collect();
    let normalise = |v: &[f64]| -> Vec<f64> {
        let x: Vec<f64> = v.iter().zip(&w).map(|(a, b)| a * b).collect();
        let s: f64 = x.iter().sum();
        if s > 0.0 {
            x.iter().map(|a| a / s).collect()
        } else {
            x
        }
    };
    let q = normalise(&dense(query));
    m.iter()
        .map(|d| match d {
            None => f64::NAN,
            Some(d) => {
                let d = normalise(d);
                q.iter().zip(&d).map(|(a, b)| (a - b).abs()).sum()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weights of repeated small N_i, computed once, are each node's
    /// `idf` bit for bit, and so are those of N_i past the table (and 0).
    #[test]
    fn idf_weights_are_each_nodes_idf() {
        for n in [1u64, 7, 1023, 1024, 5000, 1 << 40] {
            let counts: Vec<u64> = (0..4000u64).map(|i| (i * 2654435761) % (n + 1) + i % 3).collect();
            let w = idf_weights(n, counts.len(), |i| counts[i as usize]);
            for (i, &c) in counts.iter().enumerate() {
                assert_eq!(w[i].to_bits(), idf(n, c).to_bits(), "N {n}, N_i {c}");
            }
        }
    }

    /// A memoized descent reaches the nodes a plain one does, whether the
    /// memo has room or is full.
    #[test]
    fn memo_tree_counts_as_the_tree() {
        let mut x = 11u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let base: Vec<u64> = (0..200).map(|_| next() & ((1 << 39) - 1)).collect();
        let pts: HashMap<u64, u64> = base.iter().map(|&b| (b, 1 + next() % 5)).collect();
        let tree = VocabTree::build_weighted(pts, &crate::vocabtree::TreeParams::default(), &mut |_, _| {});
        let mut scratch = Vec::new();
        for capacity in [0usize, 10, 1 << 20] {
            let mut memo = LeafMemo::default();
            for _ in 0..20 {
                let units: Vec<(Pose, u32)> = (0..40)
                    .map(|_| {
                        let b = base[(next() % 200) as usize] ^ (1 << (next() % 39));
                        (Pose::from_bits_truncate(b), 1 + (next() % 3) as u32)
                    })
                    .collect();
                let plain = node_counts(&tree, &units);
                let memoized = node_counts(&MemoTree::new(&tree, &mut memo, capacity), &units);
                assert_eq!(plain, memoized, "capacity {capacity}");
                let by_leaves = MemoTree::new(&tree, &mut memo, capacity).node_counts(&units, &mut scratch);
                assert_eq!(plain, by_leaves, "capacity {capacity}, from the leaves");
            }
            assert!(memo.len() <= capacity);
            if capacity > 100 {
                assert!(memo.len() > 100, "the memo filled: {}", memo.len());
            }
        }
    }

    /// Weights given are the weights computed.
    #[test]
    fn weights_given_weigh_as_computed() {
        let counts = [(0u32, 3u64), (2, 5), (7, 1)];
        let nc = |i: u32| [40u64, 0, 12, 0, 0, 0, 0, 39][i as usize];
        let w: Vec<f64> = (0..8).map(|i| idf(40, nc(i))).collect();
        assert_eq!(
            Weighted::new(40, nc, &counts),
            Weighted::with_weights(|i| w[i as usize], &counts)
        );
        assert_ne!(
            Weighted::new(40, nc, &counts),
            Weighted::with_weights(|i| w[i as usize] * 2.0, &counts)
        );
    }

    /// The merge in [`Weighted::score`] computes bit for bit what the
    /// definition over hash maps and a sorted node set computes.
    #[test]
    fn pair_score_equals_the_map_definition() {
        fn by_maps(n: u64, nc: impl Fn(u32) -> u64, query: &[(u32, u64)], clip: &[(u32, u64)]) -> f64 {
            let weigh = |v: &[(u32, u64)]| -> (HashMap<u32, f64>, f64) {
                let mut m = HashMap::new();
                let mut norm = 0.0;
                for &(i, k) in v {
                    let w = idf(n, nc(i));
                    m.insert(i, k as f64 * w);
                    norm += k as f64 * w;
                }
                (m, norm)
            };
            let (qv, qn) = weigh(query);
            let (dv, dn) = weigh(clip);
            let nodes: std::collections::BTreeSet<u32> = qv.keys().chain(dv.keys()).copied().collect();
            let share = |v: &HashMap<u32, f64>, n: f64, i: u32| {
                if n > 0.0 {
                    v.get(&i).copied().unwrap_or(0.0) / n
                } else {
                    0.0
                }
            };
            let d: f64 = nodes
                .into_iter()
                .map(|i| (share(&qv, qn, i) - share(&dv, dn, i)).abs())
                .sum();
            d.min(2.0)
        }
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let nc = |i: u32| 1 + (i as u64 * 7919) % 50;
        let mut counts = || {
            let mut v: Vec<(u32, u64)> = (0..(next() % 40))
                .map(|_| ((next() % 200) as u32, 1 + next() % 9))
                .collect();
            v.sort_unstable();
            v.dedup_by_key(|x| x.0);
            v
        };
        for _ in 0..2000 {
            let (q, d) = (counts(), counts());
            let want = by_maps(60, nc, &q, &d);
            let got = pair_score(60, nc, &q, &d);
            assert_eq!(got.to_bits(), want.to_bits(), "{q:?} vs {d:?}: {got} != {want}");
            let mut shuffled = d.clone();
            shuffled.reverse();
            assert_eq!(pair_score(60, nc, &q, &shuffled).to_bits(), want.to_bits());
        }
    }

    #[test]
    fn pair_score_is_the_reference_score() {
        let db: Vec<Option<Vec<(Pose, u32)>>> = (0..40u64)
            .map(|k| {
                (k % 9 != 4).then(|| {
                    (0..12u64)
                        .map(|f| (p((k * 7 + f * f) % 23 + 1), (f % 3 + 1) as u32))
                        .collect()
                })
            })
            .collect();
        let vocab = FlatVocabulary::new((1..=23).map(p));
        let mut mem = MemIndex::new(vocab.num_nodes());
        let ids: Vec<Option<ClipId>> = db
            .iter()
            .map(|c| c.as_ref().map(|u| mem.insert_units(&vocab, u)))
            .collect();
        let query: Vec<(Pose, u32)> = vec![(p(3), 2), (p(5), 1), (p(40), 4)];
        let reference = reference_scores(&vocab, &db, &query);
        let q = node_counts(&vocab, &query);
        for (k, c) in db.iter().enumerate() {
            let Some(units) = c else { continue };
            let s = pair_score(mem.num_clips(), |i| mem.node_clips(i), &q, &node_counts(&vocab, units));
            assert!((s - reference[k]).abs() < 1e-12, "clip {k}: {s} vs {}", reference[k]);
            assert!(ids[k].is_some());
        }
    }

    #[test]
    fn index_score_is_the_fast_scorers_bit_for_bit() {
        // Clips over a small vocabulary, some deleted; queries of every shape.
        let vocab = FlatVocabulary::new((1..=31).map(p));
        let mut mem = MemIndex::new(vocab.num_nodes());
        let mut clips = Vec::new();
        for k in 0..120u64 {
            let units: Vec<(Pose, u32)> = (0..(3 + k % 17))
                .map(|f| (p((k * 13 + f * f * 7) % 31 + 1), (1 + (k + f) % 4) as u32))
                .collect();
            let id = mem.insert_units(&vocab, &units);
            clips.push((id, node_counts(&vocab, &units)));
        }
        for k in (0..120).step_by(7) {
            mem.remove(clips[k].0);
        }
        mem.refresh();
        let (n, nc) = (mem.num_clips(), |i| mem.node_clips(i));
        let mut differs = 0;
        for qk in 0..40u64 {
            let qu: Vec<(Pose, u32)> = (0..(1 + qk % 9))
                .map(|f| (p((qk * 5 + f * 11) % 33 + 1), (1 + f % 3) as u32))
                .collect();
            let q = node_counts(&vocab, &qu);
            let fast: HashMap<ClipId, f64> = FastScorer::new().query(&mem, &q).touched.into_iter().collect();
            let qw = Weighted::new(n, nc, &q);
            for (id, counts) in &clips {
                if !mem.live_clips().contains(id) {
                    continue;
                }
                let dw = Weighted::new(n, nc, counts);
                let want = fast
                    .get(id)
                    .copied()
                    .unwrap_or_else(|| score_from_parts(qw.norm > 0.0, dw.norm > 0.0, 0.0));
                let got = qw.index_score(&dw);
                assert_eq!(got.to_bits(), want.to_bits(), "query {qk}, clip {id}: {got} vs {want}");
                assert!((got - qw.score(&dw)).abs() < 1e-12);
                differs += (got.to_bits() != qw.score(&dw).to_bits()) as usize;
            }
        }
        // the definition rounds otherwise on some pairs: the test tells them apart
        assert!(differs > 0);
    }

    /// The clips a query touched come out ascending, each once, whether
    /// few clips were touched (sorted) or most (read off in order).
    #[test]
    fn touched_clips_ascend_few_or_many() {
        let vocab = FlatVocabulary::new((1..=31).map(p));
        let mut mem = MemIndex::new(vocab.num_nodes());
        let mut clips = Vec::new();
        for k in 0..200u64 {
            // Three clips in four share pose 1 (the last clip too); the
            // others have poses of their own.
            let units: Vec<(Pose, u32)> = if k % 4 != 0 {
                vec![(p(1), 1), (p(k % 20 + 2), 2)]
            } else {
                vec![(p(k % 9 + 22), 3)]
            };
            clips.push((mem.insert_units(&vocab, &units), units));
        }
        mem.refresh();
        let mut scorer = FastScorer::new();
        let (mut few, mut many) = (0, 0);
        for pose in [p(1), p(3), p(23), p(31)] {
            let q = (pose, 1u32);
            let counts = node_counts(&vocab, &[q]);
            let got: Vec<ClipId> = scorer.query(&mem, &counts).touched.iter().map(|t| t.0).collect();
            let want: Vec<ClipId> = clips
                .iter()
                .filter(|(_, u)| u.iter().any(|&(x, _)| x == q.0))
                .map(|c| c.0)
                .collect();
            assert_eq!(got, want, "query {:?}", q.0);
            if got.len() > 200 / 8 {
                many += 1;
            } else {
                few += 1;
            }
        }
        assert!(few > 0 && many > 0, "few {few}, many {many}");
    }

    fn p(b: u64) -> Pose {
        Pose::from_bits(b).unwrap()
    }

    #[test]
    fn flat_identical_and_disjoint() {
        let db: Vec<Vec<(Pose, u32)>> = vec![
            vec![(p(1), 2), (p(2), 1)],
            vec![(p(3), 1)],
            vec![(p(1), 2), (p(2), 1)],
            vec![(p(4), 5)],
        ];
        let vocab = FlatVocabulary::new(db.iter().flatten().map(|u| u.0));
        let mut idx = MemIndex::new(vocab.num_nodes());
        for c in &db {
            idx.insert_units(&vocab, c);
        }
        idx.refresh();
        let q = node_counts(&vocab, &db[0]);
        let r = FastScorer::new().rank(&idx, &q, &idx.live_clips());
        assert_eq!(r[0], (0, 0.0));
        assert_eq!(r[1], (2, 0.0));
        assert_eq!(r[2], (1, 2.0));
        assert_eq!(r[3], (3, 2.0));
        let refs = reference_scores(&vocab, &db.iter().cloned().map(Some).collect::<Vec<_>>(), &db[0]);
        assert_eq!(refs, vec![0.0, 2.0, 0.0, 2.0]);
    }

    #[test]
    fn norm_parts_follow_inserts() {
        let db: Vec<Vec<(Pose, u32)>> = (0..12u64)
            .map(|c| {
                (0..5u64)
                    .map(|j| (p((c * 7 + j * 3) % 9), 1 + (j % 2) as u32))
                    .collect()
            })
            .collect();
        let vocab = FlatVocabulary::new((0..9).map(p));
        let mut idx = MemIndex::new(vocab.num_nodes());
        let mut parts: Vec<ClipNormParts> = Vec::new();
        for c in &db {
            let counts = node_counts(&vocab, c);
            // N_i before and after this insert, for the nodes it touches.
            for &(i, _) in &counts {
                let old = idx.node_clips(i);
                if old > 0 {
                    for &(d, m) in idx.postings(i) {
                        parts[d as usize].node_changed(m, old, old + 1);
                    }
                }
            }
            let id = idx.insert(counts.clone());
            parts.push(ClipNormParts::new(&counts, |i| idx.node_clips(i)));
            assert_eq!(id as usize + 1, parts.len());
            idx.refresh();
            for d in idx.live_clips() {
                let a = parts[d as usize].norm(idx.num_clips());
                assert!((a - idx.clip_norm(d)).abs() < 1e-9, "{a} vs {}", idx.clip_norm(d));
            }
        }
    }
}
