//! The best k clips of an index without scoring every clip: exact pruning
//! over the posting lists of the query's nodes (MaxScore with exact
//! evaluation of each candidate from its own counts).
//!
//! # The bound
//!
//! With q̂ = q/‖q‖₁ and d̂ = d/‖d‖₁, the score is (see `scoring`)
//!
//! ```text
//! s(q,d) = ‖q̂‖₁ + ‖d̂‖₁ − 2 Σ_{i ∈ Q} min(q̂_i, d̂_i),
//! ```
//!
//! Q being the query's nodes of w_i > 0. Since min(q̂_i, d̂_i) ≤ q̂_i, a
//! clip that appears in none of the posting lists of the nodes Q \ R has
//! Σ ≤ Σ_{i ∈ R} q̂_i, hence (with ‖q̂‖₁ = ‖d̂‖₁ = 1)
//! s ≥ 2 − 2 Σ_{i ∈ R} q̂_i.
//!
//! The query's nodes are taken in a fixed order (most bound per clip
//! listed first: q̂_i / N_i descending, then node id); every clip of the
//! next node's list not seen yet is evaluated exactly, from its own node
//! counts, into a heap of the k best; the search stops when the k-th best
//! score lies below the bound of what is left, 2 − 2 Σ_{rest} q̂_i, by
//! more than a rounding margin ([`MARGIN`], far above the ranking grid's
//! 1e-12 and the few ulps of a sum of minima). An inner node's list is the
//! union of the lists of the leaves below it, read leaf by leaf.
//!
//! # Exactness
//!
//! A clip's exact evaluation follows [`crate::scoring::FastScorer`]'s
//! evaluation order (the norm summed over the clip's nodes ascending, the
//! minima added in ascending node order), so its score is bit for bit the
//! one the full scorer gives; every clip not evaluated scores worse than
//! the k-th returned. So the k returned are exactly the first k of the
//! full ranking (score on the 1e-12 grid, then the caller's tie-break).
//!
//! The bound needs ‖d̂‖₁ = 1 for every clip, i.e. no clip of norm 0; a
//! clip has norm 0 only when every leaf it reaches is reached by every
//! clip, so [`top_k`] declines (returns `None`) when some leaf has
//! N_i = N, or when the query itself has norm 0, or when fewer than k
//! clips share a weighted node with the query (the others all score 2
//! and would rank by their tie-break): the caller then ranks every clip.

use std::collections::BinaryHeap;

use crate::scoring::{rank_key, score_from_parts, MemIndex, PostingSource};
use crate::vocabtree::VocabTree;

/// What [`top_k`] reads of an index. Clips are dense ordinals
/// `0..clip_slots()`.
pub trait ClipSource {
    /// N: clips in the index.
    fn num_clips(&self) -> u64;
    /// N_i of node i.
    fn node_clips(&self, node: u32) -> u64;
    /// Upper bound on clip ordinals.
    fn clip_slots(&self) -> usize;
    /// Calls `f` with every clip listed at a leaf (clips of the leaf's
    /// posting list; clips [`top_k`] is told to evaluate anyway may be
    /// left out).
    fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32));
    /// A clip's node counts (as `scoring::node_counts`: ascending, m > 0)
    /// into `out` (cleared first), and its tie-break key (ascending keys
    /// rank first among equal scores).
    fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64);
    /// w_i = ln(N/N_i) of every node, when the source keeps them (they
    /// change only with N and N_i); computed per search otherwise.
    fn weights(&self) -> Option<std::rc::Rc<Vec<f64>>> {
        None
    }
    /// Whether some leaf of the tree is reached by every clip (N_i ≥ N),
    /// when the source keeps the answer with its statistics ([`top_k`]
    /// then declines); worked out per search otherwise
    /// ([`leaf_of_every_clip`], a pass over every node).
    fn leaf_of_every_clip(&self, _tree: &VocabTree) -> Option<bool> {
        None
    }
}

/// w_i = ln(N/N_i) of every node of a source.
pub fn node_weights<S: ClipSource + ?Sized>(src: &S, num_nodes: usize) -> Vec<f64> {
    crate::scoring::idf_weights(src.num_clips(), num_nodes, |i| src.node_clips(i))
}

/// Whether some leaf of `tree` is reached by every clip of the source.
pub fn leaf_of_every_clip<S: ClipSource + ?Sized>(src: &S, tree: &VocabTree) -> bool {
    let n = src.num_clips();
    tree.nodes
        .iter()
        .enumerate()
        .any(|(i, node)| node.is_leaf() && src.node_clips(i as u32) >= n)
}

/// One clip found: ordered by score grid, then tie-break key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Found {
    pub grid: i64,
    pub tie: (i64, u64),
    pub clip: u32,
    pub score_bits: u64,
}

impl Found {
    pub fn score(&self) -> f64 {
        f64::from_bits(self.score_bits)
    }
}

/// What a search read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TopKStats {
    /// Clips evaluated exactly.
    pub evaluated: usize,
    /// Leaf posting lists read.
    pub lists: usize,
    /// Query nodes (w > 0) and how many of them were processed.
    pub query_nodes: usize,
    pub processed_nodes: usize,
    /// Node counts scored, over every clip evaluated.
    pub counts: usize,
}

/// How much [`top_k`] may do before it gives up (returns `None`, and the
/// caller scores every clip).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Clips evaluated.
    pub evaluations: usize,
    /// Node counts scored, as a share of what scoring every clip by its
    /// postings reads: Σ N_i over the query's weighted nodes, plus N.
    /// `None`: no such limit.
    pub share_of_postings: Option<f64>,
}

impl From<usize> for Budget {
    /// At most this many clips evaluated.
    fn from(evaluations: usize) -> Budget {
        Budget {
            evaluations,
            share_of_postings: None,
        }
    }
}

thread_local! {
    /// [`QueryWeights::score`]'s (q̂_i, m_i w_i) where a clip meets Q.
    static SHARED: std::cell::RefCell<Vec<(f64, f64)>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The query's weights, per node (what one search computes once).
pub struct QueryWeights {
    /// w_i of every node under the current N and N_i.
    pub w: std::rc::Rc<Vec<f64>>,
    /// Q: (node, q̂_i), ascending by node.
    pub nodes: Vec<(u32, f64)>,
}

impl QueryWeights {
    /// As `FastScorer::query` weighs a query: q_i = n_i w_i over the
    /// query's nodes ascending, skipping w_i = 0, q̂_i = q_i / Σ q_j.
    pub fn new<S: ClipSource + ?Sized>(src: &S, num_nodes: usize, query: &[(u32, u64)]) -> QueryWeights {
        let w = src
            .weights()
            .filter(|w| w.len() == num_nodes)
            .unwrap_or_else(|| std::rc::Rc::new(node_weights(src, num_nodes)));
        let mut qs = Vec::with_capacity(query.len());
        let mut qnorm = 0.0;
        for &(i, c) in query {
            if c == 0 {
                continue;
            }
            let wi = w[i as usize];
            if wi > 0.0 {
                let q = c as f64 * wi;
                qnorm += q;
                qs.push((i, q));
            }
        }
        let mut nodes = Vec::with_capacity(qs.len());
        if qnorm > 0.0 {
            for (i, q) in qs {
                nodes.push((i, q / qnorm));
            }
        }
        QueryWeights { w, nodes }
    }

    /// The exact score of a clip from its node counts, ascending by node
    /// (`FastScorer`'s evaluation order: bit for bit its score). One pass
    /// sums ‖d‖₁ as `clip_norms` does and keeps m_i w_i where the clip
    /// meets Q (a merge of the two ascending lists); the second divides
    /// those few by ‖d‖₁.
    pub fn score(&self, counts: &[(u32, u64)]) -> f64 {
        SHARED.with(|shared| {
            let mut shared = shared.borrow_mut();
            // Room for every count: the loop below calls nothing.
            shared.clear();
            shared.resize(counts.len(), (0.0, 0.0));
            let mut met = 0;
            // Q from `at` on lies above the clip's nodes so far; a count
            // out of order (no caller's) looks its node up instead.
            let (mut at, mut last) = (0usize, None::<u32>);
            // As `clip_norms` sums (`Sum` for f64 folds from -0.0).
            let mut norm = -0.0f64;
            for &(i, m) in counts {
                let x = m as f64 * self.w[i as usize];
                norm += x;
                let found = if last.is_some_and(|l| l >= i) {
                    self.nodes.binary_search_by_key(&i, |n| n.0).ok()
                } else {
                    while at < self.nodes.len() && self.nodes[at].0 < i {
                        at += 1;
                    }
                    (at < self.nodes.len() && self.nodes[at].0 == i).then_some(at)
                };
                last = Some(i);
                if let Some(k) = found {
                    let h = self.nodes[k].1;
                    if h > 0.0 {
                        shared[met] = (h, x);
                        met += 1;
                    }
                }
            }
            let mut acc = 0.0;
            if norm > 0.0 {
                for &(qh, x) in &shared[..met] {
                    let dh = x / norm;
                    acc += if qh < dh { qh } else { dh };
                }
            }
            score_from_parts(!self.nodes.is_empty(), norm > 0.0, acc)
        })
    }
}

/// A [`MemIndex`] as a clip source (its leaf lists; ties by clip id).
pub struct MemClips<'a> {
    pub index: &'a MemIndex,
    pub tree: &'a VocabTree,
}

impl ClipSource for MemClips<'_> {
    fn num_clips(&self) -> u64 {
        self.index.num_clips()
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.index.node_clips(node)
    }
    fn clip_slots(&self) -> usize {
        self.index.clip_slots()
    }
    fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
        debug_assert!(self.tree.nodes[leaf as usize].is_leaf());
        for &(c, _) in self.index.postings(leaf) {
            f(c);
        }
    }
    fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
        out.clear();
        out.extend_from_slice(self.index.clip_counts(clip).unwrap_or(&[]));
        (clip as i64, 0)
    }
}

/// The rounding margin of the stopping rule (in score units).
pub const MARGIN: f64 = 1e-9;

/// The best `k` clips for the query's node counts, best first, exactly as
/// the full ranking orders them; `always`: clips to evaluate whatever
/// the lists say (pending clips, which the source's lists do not hold).
/// `None` when the bound does not apply (see the module documentation),
/// or when it would do more than `budget` allows (where pruning costs
/// more than scoring every clip by its postings): a number of clips
/// evaluated, or a [`Budget`] that also bounds the node counts scored.
pub fn top_k<S: ClipSource + ?Sized>(
    src: &mut S,
    tree: &VocabTree,
    query: &[(u32, u64)],
    k: usize,
    always: &[u32],
    budget: impl Into<Budget>,
    mut interrupt: impl FnMut(),
) -> Option<(Vec<Found>, TopKStats)> {
    let budget = budget.into();
    let weights = QueryWeights::new(&*src, tree.nodes.len(), query);
    if weights.nodes.is_empty()
        || k == 0
        || src
            .leaf_of_every_clip(tree)
            .unwrap_or_else(|| leaf_of_every_clip(&*src, tree))
    {
        return None;
    }
    let most_counts = budget.share_of_postings.map_or(usize::MAX, |share| {
        let postings: u64 = weights.nodes.iter().map(|&(i, _)| src.node_clips(i)).sum();
        (share * (postings + src.num_clips()) as f64) as usize
    });
    let mut stats = TopKStats {
        query_nodes: weights.nodes.len(),
        ..TopKStats::default()
    };
    // Most bound per clip listed first.
    let mut order: Vec<(u32, f64)> = weights.nodes.clone();
    let per_clip = |&(i, h): &(u32, f64)| h / src.node_clips(i).max(1) as f64;
    order.sort_by(|a, b| per_clip(b).total_cmp(&per_clip(a)).then(a.0.cmp(&b.0)));
    // rest[j] = Σ_{t ≥ j} q̂ in that order.
    let mut rest = vec![0.0; order.len() + 1];
    for j in (0..order.len()).rev() {
        rest[j] = rest[j + 1] + order[j].1;
    }

    let slots = src.clip_slots();
    let mut seen = vec![0u64; slots.div_ceil(64)];
    // Leaves whose lists were read, a bit each.
    let mut leaf_done = vec![0u64; tree.nodes.len().div_ceil(64)];
    let mut heap: BinaryHeap<Found> = BinaryHeap::with_capacity(k.min(1 << 20) + 1);
    let mut counts = Vec::new();
    let mut evaluate = |src: &mut S, clip: u32, heap: &mut BinaryHeap<Found>, stats: &mut TopKStats| {
        let (w, b) = (clip as usize / 64, clip as usize % 64);
        if w >= seen.len() || seen[w] & (1 << b) != 0 {
            return;
        }
        seen[w] |= 1 << b;
        let tie = src.clip(clip, &mut counts);
        let s = weights.score(&counts);
        stats.evaluated += 1;
        stats.counts += counts.len();
        let f = Found {
            grid: rank_key(s),
            tie,
            clip,
            score_bits: s.to_bits(),
        };
        if heap.len() < k {
            heap.push(f);
        } else if f < *heap.peek().expect("k > 0") {
            heap.pop();
            heap.push(f);
        }
    };
    for &c in always {
        evaluate(src, c, &mut heap, &mut stats);
    }
    let mut stack = Vec::new();
    let mut leaf_clips = Vec::new();
    let mut exhausted = true;
    for (j, &(node, _)) in order.iter().enumerate() {
        if heap.len() == k {
            let kth = heap.peek().expect("k > 0").score();
            if 2.0 - 2.0 * rest[j] > kth + MARGIN {
                exhausted = false;
                break;
            }
        }
        interrupt();
        stats.processed_nodes += 1;
        // The leaves below the node (the node itself for a leaf).
        stack.push(node);
        while let Some(i) = stack.pop() {
            let n = &tree.nodes[i as usize];
            if n.is_leaf() {
                let (w, b) = (i as usize / 64, 1u64 << (i % 64));
                if leaf_done[w] & b == 0 {
                    leaf_done[w] |= b;
                    leaf_clips.clear();
                    src.for_each_leaf_clip(i, &mut |c| leaf_clips.push(c));
                    stats.lists += 1;
                    for &c in &leaf_clips {
                        evaluate(src, c, &mut heap, &mut stats);
                    }
                    if stats.evaluated > budget.evaluations || stats.counts > most_counts {
                        return None;
                    }
                }
            } else {
                stack.extend(n.children());
            }
        }
    }
    // Every clip sharing a weighted node with the query was evaluated; the
    // others score exactly 2 and rank by their tie-break among themselves:
    // when some of them belong in the k, the caller ranks every clip.
    if exhausted && (heap.len() < k || heap.peek().expect("k > 0").grid >= rank_key(2.0)) {
        return None;
    }
    let mut found = heap.into_vec();
    found.sort_unstable();
    Some((found, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scoring::{node_counts, rank_key, FastScorer, MemIndex, PostingSource};
    use crate::vocabtree::{TreeParams, VocabTree};
    use crate::Pose;

    /// A MemIndex as a clip source whose lists leave out the clips from
    /// `skip_from` on (the pending ones), ties by (id % 7, id).
    struct Mem<'a> {
        idx: &'a MemIndex,
        tree: &'a VocabTree,
        skip_from: u32,
    }

    impl ClipSource for Mem<'_> {
        fn num_clips(&self) -> u64 {
            self.idx.num_clips()
        }
        fn node_clips(&self, node: u32) -> u64 {
            self.idx.node_clips(node)
        }
        fn clip_slots(&self) -> usize {
            self.idx.clip_slots()
        }
        fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
            assert!(self.tree.nodes[leaf as usize].is_leaf());
            for &(c, _) in self.idx.postings(leaf) {
                if c < self.skip_from {
                    f(c);
                }
            }
        }
        fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
            out.clear();
            out.extend_from_slice(self.idx.clip_counts(clip).unwrap_or(&[]));
            (clip as i64 % 7, clip as u64)
        }
    }

    fn corpus(seed: u64, clips: usize) -> (VocabTree, MemIndex, Vec<Vec<(Pose, u32)>>) {
        let mut x = seed;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        // Clips as random walks over a few hundred base poses, so they share
        // nodes at every depth.
        let base: Vec<u64> = (0..300).map(|_| next() & ((1 << 39) - 1)).collect();
        let mut all = Vec::new();
        for _ in 0..clips {
            let len = 5 + (next() % 60) as usize;
            let mut at = (next() % 300) as usize;
            let mut units = Vec::new();
            for _ in 0..len {
                at = (at + (next() % 5) as usize) % 300;
                units.push((
                    Pose::from_bits_truncate(base[at] ^ (1 << (next() % 39))),
                    1 + (next() % 3) as u32,
                ));
            }
            all.push(units);
        }
        let mut pts = std::collections::HashMap::new();
        for &(p, c) in all.iter().flatten() {
            *pts.entry(p.bits()).or_insert(0u64) += c as u64;
        }
        let tree = VocabTree::build_weighted(pts, &TreeParams::default(), &mut |_, _| {});
        let mut idx = MemIndex::new(tree.nodes.len());
        for u in &all {
            idx.insert_units(&tree, u);
        }
        idx.refresh();
        (tree, idx, all)
    }

    #[test]
    fn equals_the_full_ranking() {
        for seed in [1u64, 7, 99] {
            let (tree, idx, all) = corpus(seed, 300);
            // The last 20 clips play the pending ones: left out of the lists.
            let skip_from = 280;
            let always: Vec<u32> = (skip_from..300).collect();
            let mut checked = 0;
            for (qn, q) in all.iter().enumerate().step_by(17) {
                let q = &q[..q.len().min(12)];
                let qc = node_counts(&tree, q);
                let r = FastScorer::new().query(&idx, &qc);
                let mut full: Vec<Found> = (0..idx.clip_slots() as u32)
                    .map(|c| {
                        let s = r
                            .touched
                            .iter()
                            .find(|t| t.0 == c)
                            .map_or_else(|| r.untouched_score(idx.clip_norm(c)), |t| t.1);
                        Found {
                            grid: rank_key(s),
                            tie: (c as i64 % 7, c as u64),
                            clip: c,
                            score_bits: s.to_bits(),
                        }
                    })
                    .collect();
                full.sort_unstable();
                for k in [1usize, 5, 10, 40, 300, 1000] {
                    let mut src = Mem {
                        idx: &idx,
                        tree: &tree,
                        skip_from,
                    };
                    let below_two = full.iter().filter(|f| f.grid < rank_key(2.0)).count();
                    let Some((got, _)) = top_k(&mut src, &tree, &qc, k, &always, usize::MAX, || {}) else {
                        assert!(below_two < k, "declined for query {qn}, k {k}");
                        continue;
                    };
                    let want = &full[..k.min(full.len())];
                    assert!(
                        got == want,
                        "seed {seed} query {qn} k {k}: {} found, first difference at {:?}",
                        got.len(),
                        got.iter().zip(want).position(|(a, b)| a != b)
                    );
                    checked += 1;
                }
            }
            assert!(checked > 10);
        }
    }

    /// `score` is the definition's arithmetic bit for bit: the norm as
    /// `clip_norms` sums it, then Σ min(q̂_i, m_i w_i / ‖d‖₁) over Q in
    /// the clip's order, for ascending counts and for counts out of order.
    #[test]
    fn score_is_the_definition_bit_for_bit() {
        let (tree, idx, all) = corpus(5, 120);
        let src = Mem {
            idx: &idx,
            tree: &tree,
            skip_from: 120,
        };
        for q in all.iter().step_by(11) {
            let qw = QueryWeights::new(&src, tree.nodes.len(), &node_counts(&tree, &q[..q.len().min(9)]));
            let qh = |i: u32| qw.nodes.iter().find(|n| n.0 == i).map_or(0.0, |n| n.1);
            for c in 0..120u32 {
                let mut counts = idx.clip_counts(c).unwrap_or(&[]).to_vec();
                for round in 0..2 {
                    let norm = crate::scoring::clip_norms(&qw.w, std::iter::once(Some(&counts[..])))
                        .next()
                        .unwrap();
                    let mut acc = 0.0;
                    if norm > 0.0 {
                        for &(i, m) in &counts {
                            let h = qh(i);
                            if h > 0.0 {
                                let dh = m as f64 * qw.w[i as usize] / norm;
                                acc += if h < dh { h } else { dh };
                            }
                        }
                    }
                    let want = score_from_parts(!qw.nodes.is_empty(), norm > 0.0, acc);
                    assert_eq!(qw.score(&counts).to_bits(), want.to_bits(), "clip {c}, round {round}");
                    counts.reverse();
                }
            }
        }
    }

    #[test]
    fn prunes_on_a_good_query() {
        let (tree, idx, all) = corpus(5, 2000);
        let qc = node_counts(&tree, &all[3]);
        let mut src = MemClips {
            index: &idx,
            tree: &tree,
        };
        let (got, stats) = top_k(&mut src, &tree, &qc, 10, &[], usize::MAX, || {}).expect("applies");
        assert_eq!(got[0].clip, 3);
        assert!(stats.evaluated < 2000, "{stats:?}");
    }

    #[test]
    fn gives_up_past_its_budget() {
        let (tree, idx, all) = corpus(5, 2000);
        let qc = node_counts(&tree, &all[3]);
        let mut src = MemClips {
            index: &idx,
            tree: &tree,
        };
        let (_, stats) = top_k(&mut src, &tree, &qc, 200, &[], usize::MAX, || {}).expect("applies");
        assert!(top_k(&mut src, &tree, &qc, 200, &[], stats.evaluated / 2, || {}).is_none());
        // The same search under a share of the postings: it applies with
        // room for the counts it scored, and gives up with half of them.
        let postings: u64 = QueryWeights::new(&src, tree.nodes.len(), &qc)
            .nodes
            .iter()
            .map(|&(i, _)| src.node_clips(i))
            .sum::<u64>()
            + src.num_clips();
        let share = |counts: usize| Budget {
            evaluations: usize::MAX,
            share_of_postings: Some(counts as f64 / postings as f64),
        };
        let (got, again) = top_k(&mut src, &tree, &qc, 200, &[], share(stats.counts + 1), || {}).expect("applies");
        assert_eq!(again, stats);
        assert_eq!(got.len(), 200);
        assert!(top_k(&mut src, &tree, &qc, 200, &[], share(stats.counts / 2), || {}).is_none());
    }

    /// Every clip has pose P, and one clip has nothing else: P's leaf has
    /// N_i = N (w = 0) and that clip's norm is 0, so it scores 1, in no
    /// list of Q. `top_k` declines; a source that kept the wrong answer to
    /// "is some leaf reached by every clip" would make it skip that clip.
    #[test]
    fn declines_when_a_leaf_holds_every_clip() {
        let (_, _, mut all) = corpus(11, 120);
        let p = Pose::from_bits_truncate(0x5555_5555);
        for u in &mut all {
            u.push((p, 2));
        }
        all.push(vec![(p, 3)]);
        let mut pts = std::collections::HashMap::new();
        for &(q, c) in all.iter().flatten() {
            *pts.entry(q.bits()).or_insert(0u64) += c as u64;
        }
        let tree = VocabTree::build_weighted(pts, &TreeParams::default(), &mut |_, _| {});
        let mut idx = MemIndex::new(tree.nodes.len());
        for u in &all {
            idx.insert_units(&tree, u);
        }
        idx.refresh();
        let zero = all.len() as u32 - 1;
        assert_eq!(idx.clip_norm(zero), 0.0);
        let qc = node_counts(&tree, &all[0]);
        let r = FastScorer::new().query(&idx, &qc);
        let score = |c: u32| {
            r.touched
                .iter()
                .find(|t| t.0 == c)
                .map_or_else(|| r.untouched_score(idx.clip_norm(c)), |t| t.1)
        };
        let mut full: Vec<(i64, u32)> = (0..all.len() as u32).map(|c| (rank_key(score(c)), c)).collect();
        full.sort_unstable();
        let k = 1 + full.iter().position(|f| f.1 == zero).unwrap();
        assert!(k < 100, "the clip of norm 0 ranks {k}th");
        let mut src = MemClips {
            index: &idx,
            tree: &tree,
        };
        assert!(leaf_of_every_clip(&src, &tree));
        assert!(top_k(&mut src, &tree, &qc, k, &[], usize::MAX, || {}).is_none());
        // Told otherwise, it prunes and misses the clip.
        struct Told<'a>(MemClips<'a>);
        impl ClipSource for Told<'_> {
            fn num_clips(&self) -> u64 {
                self.0.num_clips()
            }
            fn node_clips(&self, node: u32) -> u64 {
                self.0.node_clips(node)
            }
            fn clip_slots(&self) -> usize {
                self.0.clip_slots()
            }
            fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
                self.0.for_each_leaf_clip(leaf, f)
            }
            fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
                self.0.clip(clip, out)
            }
            fn leaf_of_every_clip(&self, _tree: &VocabTree) -> Option<bool> {
                Some(false)
            }
        }
        let mut told = Told(src);
        let (got, _) = top_k(&mut told, &tree, &qc, k, &[], usize::MAX, || {}).expect("prunes");
        assert!(got.iter().all(|f| f.clip != zero));
    }

    #[test]
    fn declines_a_query_of_norm_zero() {
        let (tree, idx, _) = corpus(3, 50);
        let mut src = MemClips {
            index: &idx,
            tree: &tree,
        };
        // The root only: w = 0.
        assert!(top_k(&mut src, &tree, &[(0, 5)], 10, &[], usize::MAX, || {}).is_none());
    }
}
