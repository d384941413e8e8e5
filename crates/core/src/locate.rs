//! Locating a short query inside long clips (takes): the best
//! non-overlapping intervals of every clip, with scores.
//!
//! # The interval score
//!
//! An interval `[a, b]` of a clip is scored exactly as a clip would be
//! ([`crate::scoring`]) if it held only the units of that interval, with
//! the index's weights w_i, m_i(a, b) counting the interval's units through
//! node i:
//!
//! ```text
//! d_i(a,b) = m_i(a,b) · w_i,   D(a,b) = ‖d(a,b)‖₁ = Σ_i m_i(a,b) w_i
//! s(q; a,b) = ‖q̂ − d(a,b)/D(a,b)‖₁
//!           = ‖q̂‖₁ + [D > 0] − 2 Σ_{i ∈ Q} min(q̂_i, m_i(a,b) w_i / D(a,b))
//! ```
//!
//! where Q is the set of the query's nodes with n_i > 0 and w_i > 0. When
//! the interval is the whole clip, m_i(a,b) = m_i and the score is the clip
//! score computed with the same w_i (to rounding; the tests check 1e-9).
//!
//! # The statistics (a documented choice of the index)
//!
//! Which w_i: [`weights`] gives `motion_similar`'s, ln(N/N_i) over the
//! index's **clips** — then the interval score of a whole clip is exactly
//! `motion_similar`'s clip score. [`unit_weights`] gives ln(U/U_i) over its
//! **units** (frames unsegmented, segments segmented: U units in all, U_i
//! through node i, both sums of the postings' counts), the same formula
//! over one-unit windows; [`window_weights`] over fixed-length windows.
//! Whichever is chosen, the whole-clip interval score is the clip score
//! under those weights (tested). On takes, unit statistics locate better:
//! with a few long takes most nodes are in every take and the clip IDF
//! flattens (docs/locate-report.md has the figures).
//!
//! # Units and frames
//!
//! A clip is a sequence of units ([`crate::segment::units`]): unsegmented,
//! **one unit per frame** (count 1), so an interval is any frame range;
//! segmented, one unit per segment (count 1), and an interval is a range of
//! whole segments: a frame range cutting a segment has the same units as
//! the one extended to the segment's ends, so the located interval is the
//! extended one. Intervals are reported as frames, **1-based and
//! inclusive** (PostgreSQL `pose[]` subscripts: `poses[start:end]`).
//!
//! # The window space
//!
//! [`Space`] bounds an interval's length in frames: [`Space::around`] a
//! query of L frames allows `⌈r_lo·L⌉ ..= ⌊r_hi·L⌋` (`pgmotion eval
//! --locate` uses 0.75 and 1.33), [`Space::all`] every length. All searches
//! range over exactly the same windows.
//!
//! # Results and non-maximum suppression
//!
//! All windows of the space are ordered by score (on the [`rank_key`]
//! grid), then clip, start and end ascending; greedy NMS keeps a window
//! when it shares no frame with a window kept before it in the **same**
//! clip; the first k kept are the result. Windows of different clips never
//! suppress each other, so the result is the merge of each clip's own greedy
//! sequence.
//!
//! * [`oracle`] scores every window of the space and runs the greedy NMS —
//!   the definition, for tests and evaluation.
//! * The fast searches give the same result (same intervals, same scores,
//!   bit for bit: all call one window scorer, with D from one prefix sum)
//!   without scoring every window. A set of windows whose counts are at most
//!   M_i and whose D is at least D_min has similarity at most
//!   `Σ min(q̂_i, M_i w_i / D_min)`, so score at least `‖q̂‖₁ + 1 − 2·bound`.
//!   Sets are opened in ascending order of that bound; once the next bound
//!   is above the k-th window kept by the NMS of the windows already scored
//!   below it (NMS restricted to windows scoring below a bound keeps the
//!   same windows as on all windows: a window's fate depends only on better
//!   windows), the search stops.
//!   - [`locate_blocks`]: the sets are *block pairs* (start in one block of
//!     B units, end in another) of every clip; it costs the per-unit prefix
//!     counts of the query's nodes over every unit, one bound per block
//!     pair, and the windows of the pairs it opens.
//!   - [`locate_table`]: over a [`LocateTable`] (query-independent, built
//!     once per set of clips and weights), three levels: every window
//!     starting in a *chunk* of 64 units, bounded from the chunk posting
//!     lists of the query's nodes and the table's least D (no per-unit
//!     work for a chunk not opened); an opened chunk's start blocks; their
//!     block pairs. [`locate_clips`] builds the table for its call and runs
//!     it.
//!
//! # What an index must give it
//!
//! [`locate_clips`] takes, per clip, its unit sequence as leaves
//! ([`ClipSeq`]: the leaf each frame or segment reached, with the unit's
//! first frame), the tree's paths ([`PathTable`], from the parent links),
//! the weights w_i ([`weights`] from N and N_i, or [`unit_weights`]), and
//! the query's node counts. An access method storing each clip's per-frame
//! (or per-segment) leaf sequence can call it as it is; one that keeps a
//! [`LocateTable`] across queries (rebuilt when the clips or weights change)
//! calls [`locate_table`] and does no per-unit work for most of the index.

use crate::pose::Pose;
use crate::scoring::{idf, node_counts, rank_key, score_from_parts, ClipId, MemIndex, PostingSource, Vocabulary};
use crate::segment::segment;
use crate::vocabtree::{VocabTree, NO_PARENT};
use std::cmp::Ordering;

/// One located interval: frames 1-based, inclusive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// The clip (dense id in the index).
    pub clip: ClipId,
    /// First frame, 1-based.
    pub start: u32,
    /// Last frame, 1-based, inclusive.
    pub end: u32,
    /// The interval score (0 = identical, lower is better).
    pub score: f64,
}

impl Interval {
    /// Frames in the interval.
    pub fn len(&self) -> u32 {
        self.end + 1 - self.start
    }
    /// Never empty (start ≤ end); for clippy's `len` rule.
    pub fn is_empty(&self) -> bool {
        self.end < self.start
    }
}

/// Intersection over union of two frame ranges (1-based inclusive).
pub fn iou(a: (u32, u32), b: (u32, u32)) -> f64 {
    let lo = a.0.max(b.0);
    let hi = a.1.min(b.1);
    if hi < lo {
        return 0.0;
    }
    let inter = (hi - lo + 1) as f64;
    let union = (a.1 - a.0 + 1) as f64 + (b.1 - b.0 + 1) as f64 - inter;
    inter / union
}

/// The lengths (in frames) an interval may have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Space {
    /// Fewest frames (≥ 1).
    pub min_frames: u32,
    /// Most frames.
    pub max_frames: u32,
}

impl Space {
    /// Every length.
    pub fn all() -> Space {
        Space {
            min_frames: 1,
            max_frames: u32::MAX,
        }
    }
    /// `⌈lo·L⌉ ..= ⌊hi·L⌋` frames for a query of L frames (at least 1).
    pub fn around(query_frames: usize, lo: f64, hi: f64) -> Space {
        let l = query_frames as f64;
        let min = ((lo * l).ceil().max(1.0)) as u32;
        let max = ((hi * l).floor().max(min as f64)).min(u32::MAX as f64) as u32;
        Space {
            min_frames: min,
            max_frames: max,
        }
    }
}

/// Errors of a locate call.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LocateError {
    /// The query has no frames.
    EmptyQuery,
    /// k = 0.
    NoResults,
    /// min_frames > max_frames, or min_frames = 0.
    BadSpace,
    /// The [`LocateTable`] was built from other clips.
    TableMismatch,
}

impl std::fmt::Display for LocateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LocateError::EmptyQuery => write!(f, "the query has no frames"),
            LocateError::NoResults => write!(f, "k must be at least 1"),
            LocateError::BadSpace => write!(f, "the interval lengths are empty (min_frames > max_frames or 0)"),
            LocateError::TableMismatch => write!(f, "the locate table was built from other clips"),
        }
    }
}

impl std::error::Error for LocateError {}

/// Each node's root-to-node path, from the tree's parent links.
#[derive(Clone, Debug, Default)]
pub struct PathTable {
    parent: Vec<u32>,
}

impl PathTable {
    /// From a parent array ([`NO_PARENT`] for the root; parents first).
    pub fn from_parents(parent: Vec<u32>) -> PathTable {
        PathTable { parent }
    }
    /// From a tree.
    pub fn from_tree(tree: &VocabTree) -> PathTable {
        PathTable::from_parents(tree.nodes.iter().map(|n| n.parent).collect())
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.parent.len()
    }
    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }
    /// Calls `f` for every node from `node` up to the root (both included).
    #[inline]
    pub fn for_each_on_path<F: FnMut(u32)>(&self, node: u32, mut f: F) {
        let mut i = node;
        loop {
            f(i);
            let p = self.parent[i as usize];
            if p == NO_PARENT {
                break;
            }
            i = p;
        }
    }
}

/// w_i = ln(N / N_i) for every node of an index.
pub fn weights<S: PostingSource>(src: &S, num_nodes: usize) -> Vec<f64> {
    let n = src.num_clips();
    (0..num_nodes as u32).map(|i| idf(n, src.node_clips(i))).collect()
}

/// w_i = ln(U / U_i) with the **unit statistics** of an index: U units in
/// all (frames unsegmented, segments segmented) and U_i of them through
/// node i (U_i = Σ m_i over node i's postings, U = U_root; node 0 is the
/// root). The same formula as [`weights`] with units in place of clips;
/// it is [`window_weights`] with one-frame windows when unsegmented.
pub fn unit_weights<S: PostingSource>(src: &S, num_nodes: usize) -> Vec<f64> {
    let (u, ui) = unit_counts(src, num_nodes);
    ui.iter().map(|&x| idf(u, x)).collect()
}

/// U and every U_i of [`unit_weights`]: the units through each node (U_i =
/// Σ m_i over node i's postings) and U = U_root. Counts of indexes on one
/// tree add up to the counts of one index over their clips.
pub fn unit_counts<S: PostingSource>(src: &S, num_nodes: usize) -> (u64, Vec<u64>) {
    let ui: Vec<u64> = (0..num_nodes as u32)
        .map(|i| {
            let mut m = 0u64;
            src.for_each_posting(i, |_, x| m += x);
            m
        })
        .collect();
    (ui.first().copied().unwrap_or(0), ui)
}

/// Which statistics give the weights w_i of an in-memory [`LocateIndex`]
/// (a documented choice of the index: the interval score of a whole clip is
/// the clip score computed with the same w_i).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Statistics {
    /// N and N_i of the clips ([`weights`]): the interval score of a whole
    /// clip is `motion_similar`'s clip score.
    Clips,
    /// U and U_i of the units ([`unit_weights`]): what `pgmotion eval
    /// --locate` uses by default (see docs/locate-report.md).
    Units,
    /// Windows of `window` frames every `stride` frames ([`window_weights`]).
    Windows {
        /// Frames per window.
        window: u32,
        /// Frames between window starts.
        stride: u32,
    },
}

/// w_i = ln(N / N_i) over the fixed-length windows of the clips: every clip
/// is cut into windows of `window` frames starting every `stride` frames
/// (the last one ends at the clip's end; a clip shorter than `window` is
/// one window), N is the number of windows and N_i the number of windows
/// holding a unit whose path passes through node i (a unit belongs to a
/// window when they share a frame).
pub fn window_weights(clips: &[(ClipId, &ClipSeq)], paths: &PathTable, window: u32, stride: u32) -> Vec<f64> {
    let window = window.max(1);
    let stride = stride.max(1);
    let nn = paths.len();
    let mut ni = vec![0u64; nn];
    let mut stamp = vec![u64::MAX; nn];
    let mut n = 0u64;
    for &(_, seq) in clips {
        if seq.units() == 0 {
            continue;
        }
        let mut starts = Vec::new();
        if seq.frames <= window {
            starts.push(0);
        } else {
            let mut s = 0u32;
            while s + window < seq.frames {
                starts.push(s);
                s += stride;
            }
            starts.push(seq.frames - window);
        }
        for s in starts {
            let e = (s + window).min(seq.frames);
            let ua = seq.unit_of_frame(s);
            let ub = seq.unit_of_frame(e - 1);
            for u in ua..=ub {
                paths.for_each_on_path(seq.leaves[u], |i| {
                    if stamp[i as usize] != n {
                        stamp[i as usize] = n;
                        ni[i as usize] += 1;
                    }
                });
            }
            n += 1;
        }
    }
    ni.iter().map(|&c| idf(n, c)).collect()
}

/// A clip as its units: the leaf each unit reached, its count and its first
/// frame (0-based); `frames` is the clip's length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClipSeq {
    /// Leaf (any node: its path is used) of each unit.
    pub leaves: Vec<u32>,
    /// Count of each unit (1 per frame unsegmented, 1 per segment segmented).
    pub counts: Vec<u32>,
    /// 0-based first frame of each unit, ascending.
    pub starts: Vec<u32>,
    /// Frames in the clip.
    pub frames: u32,
}

impl ClipSeq {
    /// A clip's units under `tree`: one per frame, or one per segment when
    /// `segmented` (count 1 either way).
    pub fn from_poses(tree: &VocabTree, poses: &[Pose], segmented: bool) -> ClipSeq {
        let mut s = ClipSeq {
            frames: poses.len() as u32,
            ..ClipSeq::default()
        };
        for seg in segment(poses) {
            let leaf = tree.descend(seg.pose);
            if segmented {
                s.leaves.push(leaf);
                s.counts.push(1);
                s.starts.push(seg.start);
            } else {
                for f in 0..seg.frames {
                    s.leaves.push(leaf);
                    s.counts.push(1);
                    s.starts.push(seg.start + f);
                }
            }
        }
        s
    }
    /// Number of units.
    pub fn units(&self) -> usize {
        self.leaves.len()
    }
    /// The frame range (0-based, end exclusive) of units `ua ..= ub`.
    #[inline]
    fn span(&self, ua: usize, ub: usize) -> (u32, u32) {
        let end = self.starts.get(ub + 1).copied().unwrap_or(self.frames);
        (self.starts[ua], end)
    }
    /// The frames of the shortest and the longest window that starts in
    /// units `a0..a1` and ends in units `b0..b1`: the longest is
    /// a0 ..= b1 − 1, the shortest (a1 − 1) ..= b0, or one frame when
    /// those overlap.
    fn window_frames(&self, a0: usize, a1: usize, b0: usize, b1: usize) -> (u32, u32) {
        let frames = |ua, ub| {
            let (s, e) = self.span(ua, ub);
            e - s
        };
        let shortest = if a1 - 1 <= b0 { frames(a1 - 1, b0) } else { 1 };
        (shortest, frames(a0, b1 - 1))
    }
    /// The unit index holding frame `f` (0-based).
    fn unit_of_frame(&self, f: u32) -> usize {
        match self.starts.binary_search(&f) {
            Ok(u) => u,
            Err(u) => u.saturating_sub(1),
        }
    }
}

/// The query side: q̂_i and w_i for the nodes of Q, in ascending node id.
#[derive(Clone, Debug)]
pub struct Query {
    nodes: Vec<u32>,
    qhat: Vec<f64>,
    w: Vec<f64>,
    nonzero: bool,
    /// Frames of the query.
    pub frames: usize,
}

impl Query {
    /// From the query's node counts (`(node, n_i)`, as
    /// [`crate::scoring::node_counts`] gives them) and the weights.
    pub fn new(counts: &[(u32, u64)], weights: &[f64], frames: usize) -> Result<Query, LocateError> {
        if frames == 0 {
            return Err(LocateError::EmptyQuery);
        }
        let mut q = Query {
            nodes: Vec::new(),
            qhat: Vec::new(),
            w: Vec::new(),
            nonzero: false,
            frames,
        };
        let mut norm = 0.0;
        for &(i, n) in counts {
            let w = weights.get(i as usize).copied().unwrap_or(0.0);
            if n > 0 && w > 0.0 {
                let x = n as f64 * w;
                norm += x;
                q.nodes.push(i);
                q.qhat.push(x);
                q.w.push(w);
            }
        }
        if norm > 0.0 {
            for x in q.qhat.iter_mut() {
                *x /= norm;
            }
            q.nonzero = true;
        }
        Ok(q)
    }
    /// |Q|.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// Whether Q is empty (‖q‖₁ = 0).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// Prefix sums of count · Σ_{i ∈ path} w_i over a clip's units (length
/// units + 1), `path_w(leaf)` giving the path sums: the one computation of
/// D both searches use.
fn prefix_weights(seq: &ClipSeq, mut path_w: impl FnMut(u32) -> f64) -> Vec<f64> {
    let mut pw = Vec::with_capacity(seq.units() + 1);
    pw.push(0.0);
    let mut acc = 0.0;
    for k in 0..seq.units() {
        acc += seq.counts[k] as f64 * path_w(seq.leaves[k]);
        pw.push(acc);
    }
    pw
}

/// A region `base .. end` (units) of a clip prepared for one query: the
/// clip's prefix sums of the path weight, the prefix counts through each
/// node of Q (from `base`) at every `block`-th unit of the region (and at
/// its end), and, once asked for, at every unit.
struct Prepared<'a> {
    seq: &'a ClipSeq,
    /// Prefix of count · Σ_{i ∈ path} w_i over the whole clip, length units + 1.
    pw: std::borrow::Cow<'a, [f64]>,
    base: usize,
    end: usize,
    /// Prefix counts (from `base`) at units base, base + B, …, and at `end`:
    /// row-major `[(blocks + 1) × |Q|]`.
    snap: Vec<u32>,
    block: usize,
    /// Prefix counts at every unit of the region, `[(end − base + 1) × |Q|]`
    /// (empty until [`Prepared::fill`]).
    pc: Vec<u32>,
    q: usize,
}

impl<'a> Prepared<'a> {
    /// The whole clip, its prefix weights computed here.
    fn new(seq: &'a ClipSeq, query: &Query, cache: &mut LeafCache, block: usize) -> Prepared<'a> {
        let pw = prefix_weights(seq, |l| cache.get(l).0);
        Prepared::region(seq, std::borrow::Cow::Owned(pw), 0, seq.units(), query, cache, block)
    }

    /// Units `base .. end` of a clip whose prefix weights are `pw`.
    fn region(
        seq: &'a ClipSeq,
        pw: std::borrow::Cow<'a, [f64]>,
        base: usize,
        end: usize,
        query: &Query,
        cache: &mut LeafCache,
        block: usize,
    ) -> Prepared<'a> {
        let nq = query.len();
        let block = block.max(1);
        let nb = (end - base).div_ceil(block);
        let mut snap = Vec::with_capacity((nb + 1) * nq);
        let mut run = vec![0u32; nq];
        for k in base..end {
            if (k - base).is_multiple_of(block) {
                snap.extend_from_slice(&run);
            }
            let (_, slots) = cache.get(seq.leaves[k]);
            let c = seq.counts[k];
            for &j in slots {
                run[j as usize] += c;
            }
        }
        snap.extend_from_slice(&run);
        Prepared {
            seq,
            pw,
            base,
            end,
            snap,
            block,
            pc: Vec::new(),
            q: nq,
        }
    }

    /// Blocks of the region.
    fn blocks(&self) -> usize {
        (self.end - self.base).div_ceil(self.block)
    }

    /// First unit of local block `b` (clamped to the end).
    #[inline]
    fn block_start(&self, b: usize) -> usize {
        (self.base + b * self.block).min(self.end)
    }

    /// Computes the per-unit prefix counts (once).
    fn fill(&mut self, cache: &mut LeafCache) {
        if !self.pc.is_empty() {
            return;
        }
        self.fill_into(cache, Vec::new());
    }

    /// Computes the per-unit prefix counts into `buf` (its allocation reused).
    fn fill_into(&mut self, cache: &mut LeafCache, mut pc: Vec<u32>) {
        if self.q == 0 {
            return;
        }
        let n = self.end - self.base;
        let nq = self.q;
        pc.clear();
        pc.resize((n + 1) * nq, 0);
        for k in 0..n {
            let (_, slots) = cache.get(self.seq.leaves[self.base + k]);
            let c = self.seq.counts[self.base + k];
            let (prev, next) = pc.split_at_mut((k + 1) * nq);
            next[..nq].copy_from_slice(&prev[k * nq..]);
            for &j in slots {
                next[j as usize] += c;
            }
        }
        self.pc = pc;
    }

    /// The exact score of units `ua ..= ub` (clip units, inside the region):
    /// the one scorer both searches use (after [`Prepared::fill`]).
    #[inline]
    fn score(&self, query: &Query, ua: usize, ub: usize) -> f64 {
        let d = self.pw[ub + 1] - self.pw[ua];
        let s = if d > 0.0 && self.q > 0 {
            let (la, lb) = (ua - self.base, ub - self.base);
            let hi = &self.pc[(lb + 1) * self.q..(lb + 2) * self.q];
            let lo = &self.pc[la * self.q..(la + 1) * self.q];
            sum_min(query, hi, lo, d)
        } else {
            0.0
        };
        score_from_parts(query.nonzero, d > 0.0, s)
    }

    /// A lower bound on the score of windows with start in local block `sa`
    /// and end in local block `eb` (`sa ≤ eb`).
    fn bound(&self, query: &Query, sa: usize, eb: usize) -> f64 {
        let a1 = self.block_start(sa + 1);
        let b0 = self.block_start(eb);
        // Shortest window: latest start, earliest end.
        let dmin = if a1 - 1 <= b0 {
            self.pw[b0 + 1] - self.pw[a1 - 1]
        } else {
            0.0
        };
        if dmin <= 0.0 {
            // Some window may have D = 0 (score ‖q̂‖₁) or any similarity.
            return least_score(query);
        }
        let hi = &self.snap[(eb + 1) * self.q..(eb + 2) * self.q];
        let lo = &self.snap[sa * self.q..(sa + 1) * self.q];
        let s = sum_min(query, hi, lo, dmin);
        // Rounding: the exact scores of these windows are at least this.
        score_from_parts(query.nonzero, true, s.min(1.0)) - 1e-9
    }
}

/// The least score any window can have.
fn least_score(query: &Query) -> f64 {
    score_from_parts(query.nonzero, true, 1.0).min(score_from_parts(query.nonzero, false, 0.0))
}

/// Σ_j min(q̂_j, (hi_j − lo_j) w_j / d): the similarity of counts
/// `hi − lo` under the norm `d` (> 0).
#[inline]
fn sum_min(query: &Query, hi: &[u32], lo: &[u32], d: f64) -> f64 {
    let mut s = 0.0;
    for j in 0..hi.len() {
        let m = hi[j] - lo[j];
        if m > 0 {
            let dh = m as f64 * query.w[j] / d;
            let qh = query.qhat[j];
            s += if qh < dh { qh } else { dh };
        }
    }
    s
}

/// Σ w_i over a node's root-to-node path, summed from the root: the one
/// computation of a unit's weight.
fn path_weight(paths: &PathTable, weights: &[f64], node: u32) -> f64 {
    let mut path = Vec::new();
    paths.for_each_on_path(node, |i| path.push(i));
    let mut w = 0.0;
    for &i in path.iter().rev() {
        w += weights.get(i as usize).copied().unwrap_or(0.0);
    }
    w
}

/// Per node reached: (Σ w over its path, the Q slots on its path), dense
/// by node id.
struct LeafCache<'a> {
    slot: Vec<u32>,
    entries: Vec<(f64, Vec<u32>)>,
    paths: &'a PathTable,
    weights: &'a [f64],
    query: &'a Query,
}

impl<'a> LeafCache<'a> {
    fn new(paths: &'a PathTable, weights: &'a [f64], query: &'a Query) -> LeafCache<'a> {
        LeafCache {
            slot: vec![u32::MAX; paths.len()],
            entries: Vec::new(),
            paths,
            weights,
            query,
        }
    }

    #[inline]
    fn get(&mut self, leaf: u32) -> (f64, &[u32]) {
        let mut k = self.slot[leaf as usize];
        if k == u32::MAX {
            let w = path_weight(self.paths, self.weights, leaf);
            let mut slots = Vec::new();
            self.paths.for_each_on_path(leaf, |i| {
                if let Ok(j) = self.query.nodes.binary_search(&i) {
                    slots.push(j as u32);
                }
            });
            slots.reverse();
            k = self.entries.len() as u32;
            self.entries.push((w, slots));
            self.slot[leaf as usize] = k;
        }
        let e = &self.entries[k as usize];
        (e.0, &e.1)
    }
}

/// A scored window: units `ua ..= ub` of clip `clip`.
#[derive(Clone, Copy, Debug)]
struct Window {
    key: i64,
    score: f64,
    clip: ClipId,
    ua: u32,
    ub: u32,
}

fn window_order(a: &Window, b: &Window) -> Ordering {
    a.key
        .cmp(&b.key)
        .then(a.clip.cmp(&b.clip))
        .then(a.ua.cmp(&b.ua))
        .then(a.ub.cmp(&b.ub))
}

/// Greedy NMS within one clip over windows sorted by [`window_order`]:
/// keeps up to `k` windows sharing no unit with one kept before (the kept
/// ones are held sorted by start, so each test is a binary search).
fn nms_sorted(windows: &[Window], k: usize) -> Vec<Window> {
    let mut kept: Vec<Window> = Vec::new();
    let mut by_start: Vec<(u32, u32)> = Vec::new();
    for w in windows {
        if kept.len() >= k {
            break;
        }
        let i = by_start.partition_point(|x| x.0 <= w.ua);
        let left_free = i == 0 || by_start[i - 1].1 < w.ua;
        let right_free = i == by_start.len() || by_start[i].0 > w.ub;
        if left_free && right_free {
            by_start.insert(i, (w.ua, w.ub));
            kept.push(*w);
        }
    }
    kept
}

/// Public NMS over already scored intervals of any clips: orders them by
/// score (rank-key grid), clip, start, end, and keeps up to `k` that share
/// no frame with an interval kept before in the same clip.
pub fn nms(intervals: &[Interval], k: usize) -> Vec<Interval> {
    let mut v: Vec<Interval> = intervals.to_vec();
    v.sort_by(|a, b| {
        rank_key(a.score)
            .cmp(&rank_key(b.score))
            .then(a.clip.cmp(&b.clip))
            .then(a.start.cmp(&b.start))
            .then(a.end.cmp(&b.end))
    });
    let mut kept: Vec<Interval> = Vec::new();
    for w in v {
        if kept.len() >= k {
            break;
        }
        if kept
            .iter()
            .all(|x| x.clip != w.clip || x.end < w.start || w.end < x.start)
        {
            kept.push(w);
        }
    }
    kept
}

/// Whether units `ua ..= ub` have a length in the space.
#[inline]
fn in_space(seq: &ClipSeq, space: &Space, ua: usize, ub: usize) -> bool {
    let (s, e) = seq.span(ua, ub);
    let len = e - s;
    len >= space.min_frames && len <= space.max_frames
}

fn to_interval(seq: &ClipSeq, w: &Window) -> Interval {
    let (s, e) = seq.span(w.ua as usize, w.ub as usize);
    Interval {
        clip: w.clip,
        start: s + 1,
        end: e,
        score: w.score,
    }
}

fn check(query: &Query, k: usize, space: &Space) -> Result<(), LocateError> {
    if query.frames == 0 {
        return Err(LocateError::EmptyQuery);
    }
    if k == 0 {
        return Err(LocateError::NoResults);
    }
    if space.min_frames == 0 || space.min_frames > space.max_frames {
        return Err(LocateError::BadSpace);
    }
    Ok(())
}

/// Merges per-clip kept windows into the global first k.
fn merge(mut all: Vec<(Window, Interval)>, k: usize) -> Vec<Interval> {
    all.sort_by(|a, b| window_order(&a.0, &b.0));
    all.into_iter().take(k).map(|x| x.1).collect()
}

/// The oracle: every window of `space` in every clip, scored, greedy NMS,
/// the first `k`. `clips` are `(id, units)`.
pub fn oracle(
    clips: &[(ClipId, &ClipSeq)],
    paths: &PathTable,
    weights: &[f64],
    query: &Query,
    k: usize,
    space: &Space,
) -> Result<Vec<Interval>, LocateError> {
    check(query, k, space)?;
    let mut cache = LeafCache::new(paths, weights, query);
    let mut all = Vec::new();
    for &(id, seq) in clips {
        let mut p = Prepared::new(seq, query, &mut cache, seq.units().max(1));
        p.fill(&mut cache);
        let u = seq.units();
        let mut ws = Vec::new();
        for ua in 0..u {
            for ub in ua..u {
                let (s, e) = seq.span(ua, ub);
                if e - s > space.max_frames {
                    break;
                }
                if e - s < space.min_frames {
                    continue;
                }
                let score = p.score(query, ua, ub);
                ws.push(Window {
                    key: rank_key(score),
                    score,
                    clip: id,
                    ua: ua as u32,
                    ub: ub as u32,
                });
            }
        }
        ws.sort_by(window_order);
        for w in nms_sorted(&ws, k) {
            all.push((w, to_interval(seq, &w)));
        }
    }
    Ok(merge(all, k))
}

/// What a fast search did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LocateStats {
    /// Block pairs bounded.
    pub blocks: usize,
    /// Block pairs opened (every window scored).
    pub opened: usize,
    /// Windows scored.
    pub windows: usize,
    /// Chunks bounded and opened ([`locate_table`]).
    pub chunks: usize,
    /// Chunks opened.
    pub chunks_opened: usize,
    /// Regions whose per-unit counts were computed.
    pub filled: usize,
}

/// One block pair awaiting its turn.
#[derive(Clone, Copy, Debug)]
struct Block {
    bound: f64,
    clip: usize,
    a0: u32,
    a1: u32,
    b0: u32,
    b1: u32,
}

/// The block size (units) for a query: about an eighth of the shortest
/// window's units, between 2 and 32.
pub fn default_block(space: &Space, seqs: &[(ClipId, &ClipSeq)]) -> usize {
    let (mut f, mut u) = (0u64, 0u64);
    for (_, s) in seqs {
        f += s.frames as u64;
        u += s.units() as u64;
    }
    let frames_per_unit = if u > 0 { f as f64 / u as f64 } else { 1.0 };
    ((space.min_frames as f64 / frames_per_unit / 8.0) as usize).clamp(2, 32)
}

/// The fast search: the same result as [`oracle`], bit for bit. Builds a
/// [`LocateTable`] for this call's space ([`LocateTable::build_for`], chunks
/// of 64 units) and runs [`locate_table`] with block pairs of `block` units
/// (0: [`default_block`]). An index answering many queries over the same
/// clips should build the table once and call [`locate_table`].
pub fn locate_clips(
    clips: &[(ClipId, &ClipSeq)],
    paths: &PathTable,
    weights: &[f64],
    query: &Query,
    k: usize,
    space: &Space,
    block: usize,
) -> Result<(Vec<Interval>, LocateStats), LocateError> {
    check(query, k, space)?;
    let table = LocateTable::build_for(clips, paths, weights, 0, space);
    locate_table(&table, clips, paths, weights, query, k, space, block)
}

/// The block-pair search without chunks (see the module documentation):
/// the same result as [`oracle`], every unit of every clip prepared.
pub fn locate_blocks(
    clips: &[(ClipId, &ClipSeq)],
    paths: &PathTable,
    weights: &[f64],
    query: &Query,
    k: usize,
    space: &Space,
    block: usize,
) -> Result<(Vec<Interval>, LocateStats), LocateError> {
    check(query, k, space)?;
    let b = if block == 0 { default_block(space, clips) } else { block };
    let mut cache = LeafCache::new(paths, weights, query);
    let mut stats = LocateStats::default();
    let mut prepared: Vec<Prepared> = clips
        .iter()
        .map(|&(_, seq)| Prepared::new(seq, query, &mut cache, b))
        .collect();
    // Every block pair holding a window of the space, with its bound.
    let mut blocks: Vec<Block> = Vec::new();
    for (ci, p) in prepared.iter().enumerate() {
        let seq = p.seq;
        let u = seq.units();
        let nb = u.div_ceil(b);
        for sa in 0..nb {
            let a0 = sa * b;
            let a1 = (a0 + b).min(u);
            for eb in sa..nb {
                let b0 = eb * b;
                let b1 = (b0 + b).min(u);
                let (shortest, longest) = seq.window_frames(a0, a1, b0, b1);
                if shortest > space.max_frames {
                    break;
                }
                if longest < space.min_frames {
                    continue;
                }
                blocks.push(Block {
                    bound: p.bound(query, sa, eb),
                    clip: ci,
                    a0: a0 as u32,
                    a1: a1 as u32,
                    b0: b0 as u32,
                    b1: b1 as u32,
                });
            }
        }
    }
    stats.blocks = blocks.len();
    blocks.sort_by(|x, y| {
        x.bound
            .partial_cmp(&y.bound)
            .unwrap_or(Ordering::Equal)
            .then(x.clip.cmp(&y.clip))
            .then(x.a0.cmp(&y.a0))
            .then(x.b0.cmp(&y.b0))
    });
    let mut pools: Vec<Vec<Window>> = vec![Vec::new(); clips.len()];
    let mut next = 0usize;
    let mut batch = 16usize;
    loop {
        let stop = (next + batch).min(blocks.len());
        for blk in &blocks[next..stop] {
            let p = &mut prepared[blk.clip];
            p.fill(&mut cache);
            let p = &*p;
            let seq = p.seq;
            stats.opened += 1;
            for ua in blk.a0 as usize..blk.a1 as usize {
                for ub in (blk.b0 as usize).max(ua)..blk.b1 as usize {
                    if !in_space(seq, space, ua, ub) {
                        continue;
                    }
                    let score = p.score(query, ua, ub);
                    stats.windows += 1;
                    pools[blk.clip].push(Window {
                        key: rank_key(score),
                        score,
                        clip: clips[blk.clip].0,
                        ua: ua as u32,
                        ub: ub as u32,
                    });
                }
            }
        }
        next = stop;
        batch *= 2;
        // Every window scoring below `frontier` has been scored.
        let frontier = blocks.get(next).map(|x| rank_key(x.bound));
        let mut all = Vec::new();
        for (ci, pool) in pools.iter_mut().enumerate() {
            pool.sort_by(window_order);
            let below: &[Window] = match frontier {
                Some(f) => {
                    let n = pool.partition_point(|w| w.key < f);
                    &pool[..n]
                }
                None => &pool[..],
            };
            for w in nms_sorted(below, k) {
                all.push((w, to_interval(prepared[ci].seq, &w)));
            }
        }
        if frontier.is_none() || all.len() >= k {
            return Ok((merge(all, k), stats));
        }
    }
}

/// Levels of [`LocateTable`]'s shortest-window ladder: windows of at least
/// [`ladder_len`]`(l)` = ⌊2^(l/4)⌋ frames, l < LADDER (up to 2^20.75).
const LADDER: usize = 84;

/// Frames of ladder level l: ⌊2^(l/4)⌋ (non-decreasing in l).
fn ladder_len(l: usize) -> u64 {
    2f64.powf(l as f64 / 4.0).floor() as u64
}

/// Query-independent tables for [`locate_table`] over a fixed set of clips
/// and weights: each clip's prefix sums of the unit weights (D of any
/// window in two reads), its units cut into chunks of `chunk` units, per
/// node the chunks holding a unit through it with the count (a posting
/// list of chunks), and per chunk and level l the least D of a window
/// starting in the chunk and covering at least ⌊2^(l/4)⌋ frames. Built in
/// one pass over the units (units × path length) plus one per level; 8
/// bytes per (node, chunk) pair, 8 per unit and 4 per (chunk, level).
#[derive(Clone, Debug, Default)]
pub struct LocateTable {
    chunk: usize,
    levels: u128,
    pw: Vec<Vec<f64>>,
    first_chunk: Vec<usize>,
    node_off: Vec<usize>,
    node_chunk: Vec<u32>,
    node_count: Vec<u32>,
    /// Least D per level and chunk (level-major), rounded down to f32.
    dmin: Vec<Vec<f32>>,
    units: Vec<usize>,
}

impl LocateTable {
    /// The tables of `clips` (in this order) under `weights`, with chunks of
    /// `chunk` units (0: 64), for every window space.
    pub fn build(clips: &[(ClipId, &ClipSeq)], paths: &PathTable, weights: &[f64], chunk: usize) -> LocateTable {
        LocateTable::build_levels(clips, paths, weights, chunk, (1u128 << LADDER) - 1)
    }

    /// The tables for one window space only (what one call needs).
    pub fn build_for(
        clips: &[(ClipId, &ClipSeq)],
        paths: &PathTable,
        weights: &[f64],
        chunk: usize,
        space: &Space,
    ) -> LocateTable {
        LocateTable::build_levels(clips, paths, weights, chunk, 1u128 << ladder_level(space))
    }

    fn build_levels(
        clips: &[(ClipId, &ClipSeq)],
        paths: &PathTable,
        weights: &[f64],
        chunk: usize,
        levels: u128,
    ) -> LocateTable {
        let chunk = if chunk == 0 { 64 } else { chunk };
        let nn = paths.len();
        let mut memo = vec![f64::NAN; nn];
        let mut t = LocateTable {
            chunk,
            levels,
            first_chunk: vec![0],
            dmin: vec![Vec::new(); LADDER],
            ..LocateTable::default()
        };
        let mut per_node: Vec<Vec<(u32, u32)>> = vec![Vec::new(); nn];
        let mut acc = vec![0u32; nn];
        let mut touched: Vec<u32> = Vec::new();
        for &(_, seq) in clips {
            let pw = prefix_weights(seq, |l| {
                let m = &mut memo[l as usize];
                if m.is_nan() {
                    *m = path_weight(paths, weights, l);
                }
                *m
            });
            let u = seq.units();
            let nch = u.div_ceil(chunk);
            let c0 = *t.first_chunk.last().unwrap();
            for ch in 0..nch {
                for k in ch * chunk..((ch + 1) * chunk).min(u) {
                    let c = seq.counts[k];
                    paths.for_each_on_path(seq.leaves[k], |i| {
                        if acc[i as usize] == 0 {
                            touched.push(i);
                        }
                        acc[i as usize] += c;
                    });
                }
                for &i in &touched {
                    per_node[i as usize].push(((c0 + ch) as u32, acc[i as usize]));
                    acc[i as usize] = 0;
                }
                touched.clear();
            }
            // Shortest windows covering ≥ ladder_len(l) frames, per start;
            // least per chunk.
            let mut dm = vec![f32::INFINITY; nch * LADDER];
            for l in 0..LADDER {
                let len = ladder_len(l);
                if levels & (1u128 << l) == 0 {
                    continue;
                }
                if len > seq.frames as u64 {
                    break;
                }
                let mut e = 0usize;
                for s in 0..u {
                    e = e.max(s);
                    while e < u && ((seq.span(s, e).1 - seq.starts[s]) as u64) < len {
                        e += 1;
                    }
                    if e >= u {
                        break;
                    }
                    let d = pw[e + 1] - pw[s];
                    // Rounded down: a lower bound still.
                    let mut d32 = d as f32;
                    if d32 as f64 > d {
                        d32 = d32.next_down();
                    }
                    let x = &mut dm[(s / chunk) * LADDER + l];
                    if d32 < *x {
                        *x = d32;
                    }
                }
            }
            for (l, v) in t.dmin.iter_mut().enumerate() {
                v.extend((0..nch).map(|c| dm[c * LADDER + l]));
            }
            t.pw.push(pw);
            t.units.push(u);
            t.first_chunk.push(c0 + nch);
        }
        t.node_off.push(0);
        for v in &per_node {
            for &(c, m) in v {
                t.node_chunk.push(c);
                t.node_count.push(m);
            }
            t.node_off.push(t.node_chunk.len());
        }
        t
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.pw.iter().map(|p| p.len() * 8).sum::<usize>()
            + self.node_chunk.len() * 8
            + self.node_off.len() * 8
            + self.dmin.iter().map(|v| v.len() * 4).sum::<usize>()
    }

    fn matches(&self, clips: &[(ClipId, &ClipSeq)]) -> bool {
        self.units.len() == clips.len() && clips.iter().zip(&self.units).all(|(c, &u)| c.1.units() == u)
    }
}

/// An item of [`locate_table`]'s queue: a chunk (every window starting in
/// it) or a block pair of an opened chunk.
#[derive(Clone, Copy, Debug)]
struct Pending {
    bound: f64,
    /// Clip index.
    clip: u32,
    /// Chunk: first start unit; pair: region index.
    at: u32,
    /// Chunk: u32::MAX; pair: (start block, end block).
    sa: u32,
    eb: u32,
}

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Pending {
    /// Reversed: the least bound is the greatest (for a max-heap).
    fn cmp(&self, o: &Self) -> Ordering {
        o.bound
            .total_cmp(&self.bound)
            .then(o.clip.cmp(&self.clip))
            .then(o.at.cmp(&self.at))
            .then(o.sa.cmp(&self.sa))
            .then(o.eb.cmp(&self.eb))
    }
}

/// The fast search over a [`LocateTable`]: the same result as [`oracle`],
/// bit for bit. Windows are partitioned by the chunk of their start unit.
/// A chunk's windows lie in a region (the chunk plus the longest window),
/// so their similarity is at most `Σ_j min(q̂_j, M_j w_j / D_min)` with M_j
/// the counts of the chunks covering the region (from the table's posting
/// lists of the query's nodes: no per-unit work) and D_min the table's
/// least D of a window covering ⌊2^(l/4)⌋ ≤ min_frames frames from the
/// chunk. An opened chunk queues its start blocks (counts up to the
/// farthest end, exact least D over their starts), and an opened start
/// block its block pairs.
/// Chunks and, once a chunk is opened, its block pairs (as in
/// [`locate_clips`]) wait in one queue by bound; the search stops when
/// k windows kept by the NMS score below the least bound waiting. `clips`
/// must be the ones the table was built from, in the same order.
#[allow(clippy::too_many_arguments)]
pub fn locate_table(
    table: &LocateTable,
    clips: &[(ClipId, &ClipSeq)],
    paths: &PathTable,
    weights: &[f64],
    query: &Query,
    k: usize,
    space: &Space,
    block: usize,
) -> Result<(Vec<Interval>, LocateStats), LocateError> {
    locate_table_masked(table, clips, paths, weights, query, k, space, block, None)
}

/// [`locate_table`] over the clips whose `mask` entry is `true` only (all of
/// them with `None`): the same result as [`oracle`] over those clips (with
/// their ids), bit for bit, from a table built over all of them. A masked
/// clip's chunks never enter the queue, so it cannot take a place of the
/// first k. `mask` has one entry per clip of `clips`.
#[allow(clippy::too_many_arguments)]
pub fn locate_table_masked(
    table: &LocateTable,
    clips: &[(ClipId, &ClipSeq)],
    paths: &PathTable,
    weights: &[f64],
    query: &Query,
    k: usize,
    space: &Space,
    block: usize,
    mask: Option<&[bool]>,
) -> Result<(Vec<Interval>, LocateStats), LocateError> {
    check(query, k, space)?;
    if !table.matches(clips) || mask.is_some_and(|m| m.len() != clips.len()) {
        return Err(LocateError::TableMismatch);
    }
    let searched = |ci: usize| mask.is_none_or(|m| m[ci]);
    let subset = || -> Vec<(ClipId, &ClipSeq)> {
        clips
            .iter()
            .enumerate()
            .filter(|&(ci, _)| searched(ci))
            .map(|(_, &c)| c)
            .collect()
    };
    if query.is_empty() || !query.nonzero {
        return locate_blocks(&subset(), paths, weights, query, k, space, block);
    }
    let b = if block == 0 { default_block(space, clips) } else { block };
    let nq = query.len();
    let nch = *table.first_chunk.last().unwrap_or(&0);
    let mut stats = LocateStats::default();
    // Prefix counts of the query's nodes over chunks, chunk-major.
    let mut pc = vec![0u32; (nch + 1) * nq];
    for (j, &node) in query.nodes.iter().enumerate() {
        let (o0, o1) = (table.node_off[node as usize], table.node_off[node as usize + 1]);
        for x in o0..o1 {
            pc[(table.node_chunk[x] as usize + 1) * nq + j] += table.node_count[x];
        }
    }
    for c in 1..=nch {
        let (prev, cur) = pc.split_at_mut(c * nq);
        let prev = &prev[(c - 1) * nq..];
        for j in 0..nq {
            cur[j] += prev[j];
        }
    }
    let level = ladder_level(space);
    if table.levels & (1u128 << level) == 0 {
        return locate_blocks(&subset(), paths, weights, query, k, space, block);
    }
    let mut chunks: Vec<Pending> = Vec::new();
    let dmin = &table.dmin[level];
    for (ci, &(_, seq)) in clips.iter().enumerate() {
        if !searched(ci) {
            continue;
        }
        let u = seq.units();
        let c0 = table.first_chunk[ci];
        let mut r1 = 0usize;
        for ch in 0..u.div_ceil(table.chunk) {
            let u0 = ch * table.chunk;
            let dm = dmin[c0 + ch] as f64;
            if dm.is_infinite() {
                // No window of min_frames starts here, nor later in the clip.
                break;
            }
            // region_end, with a pointer moving forward.
            let u1 = (u0 + table.chunk).min(u);
            let f = (seq.starts[u1 - 1] as u64 + space.max_frames as u64).min(seq.frames as u64);
            while r1 < u && (seq.starts[r1] as u64) < f {
                r1 += 1;
            }
            let bound = if dm <= 0.0 {
                least_score(query)
            } else {
                let lo = &pc[(c0 + ch) * nq..(c0 + ch + 1) * nq];
                let hi_c = c0 + (r1 - 1) / table.chunk + 1;
                let hi = &pc[hi_c * nq..(hi_c + 1) * nq];
                // m·w·(1/D) rounds differently from m·w/D by an ulp or so:
                // far inside the 1e-9 margin.
                let inv = 1.0 / dm;
                let mut sim = 0.0;
                for j in 0..nq {
                    let x = (hi[j] - lo[j]) as f64 * query.w[j] * inv;
                    sim += if x < query.qhat[j] { x } else { query.qhat[j] };
                }
                score_from_parts(true, true, sim.min(1.0)) - 1e-9
            };
            stats.chunks += 1;
            chunks.push(Pending {
                bound,
                clip: ci as u32,
                at: u0 as u32,
                sa: u32::MAX,
                eb: 0,
            });
        }
    }
    let mut heap = std::collections::BinaryHeap::from(chunks);
    let mut cache = LeafCache::new(paths, weights, query);
    // (region, end of its starts, items of it waiting).
    let mut regions: Vec<(Prepared, usize, u32)> = Vec::new();
    let mut spare: Vec<Vec<u32>> = Vec::new();
    let mut pools: Vec<Vec<Window>> = vec![Vec::new(); clips.len()];
    let mut next_check = 256usize;
    loop {
        let top = heap.pop();
        if let Some(it) = top {
            let ci = it.clip as usize;
            let seq = clips[ci].1;
            if it.sa == u32::MAX {
                // Open a chunk: its region and block pairs.
                stats.chunks_opened += 1;
                let u0 = it.at as usize;
                let u1 = (u0 + table.chunk).min(seq.units());
                let r1 = region_end(seq, space, u1);
                let p = Prepared::region(
                    seq,
                    std::borrow::Cow::Borrowed(&table.pw[ci][..]),
                    u0,
                    r1,
                    query,
                    &mut cache,
                    b,
                );
                let ri = regions.len() as u32;
                let mut waiting = 0u32;
                // last: the last unit a window starting before a1 can reach.
                let mut last = u0;
                // One item per start block: every window starting in it.
                for sa in 0..(u1 - u0).div_ceil(b) {
                    let a0 = p.block_start(sa);
                    let a1 = p.block_start(sa + 1).min(u1);
                    let mut dmin = f64::INFINITY;
                    let mut e = a0;
                    for st in a0..a1 {
                        // e: the last unit with start < starts[st] + min_frames.
                        let f = seq.starts[st] as u64 + space.min_frames as u64;
                        if f > seq.frames as u64 {
                            break;
                        }
                        while e + 1 < seq.units() && (seq.starts[e + 1] as u64) < f {
                            e += 1;
                        }
                        dmin = dmin.min(p.pw[e + 1] - p.pw[st]);
                    }
                    if dmin.is_infinite() {
                        continue;
                    }
                    let reach = (seq.starts[a1 - 1] as u64 + space.max_frames as u64).min(seq.frames as u64);
                    while last + 1 < r1 && (seq.starts[last + 1] as u64) < reach {
                        last += 1;
                    }
                    let bound = if dmin <= 0.0 {
                        least_score(query)
                    } else {
                        let eb = (last - u0) / b;
                        let hi = &p.snap[(eb + 1) * nq..(eb + 2) * nq];
                        let lo = &p.snap[sa * nq..(sa + 1) * nq];
                        score_from_parts(true, true, sum_min(query, hi, lo, dmin).min(1.0)) - 1e-9
                    };
                    stats.blocks += 1;
                    waiting += 1;
                    heap.push(Pending {
                        bound: bound.max(it.bound),
                        clip: it.clip,
                        at: ri,
                        sa: sa as u32,
                        eb: u32::MAX,
                    });
                }
                regions.push((p, u1, waiting));
                continue;
            }
            if it.eb == u32::MAX {
                // Open a start block: its block pairs.
                let (p, u1, waiting) = &mut regions[it.at as usize];
                let (sa, u1) = (it.sa as usize, *u1);
                *waiting -= 1;
                let a0 = p.block_start(sa);
                let a1 = p.block_start(sa + 1).min(u1);
                for eb in sa..p.blocks() {
                    let b0 = p.block_start(eb);
                    let b1 = p.block_start(eb + 1);
                    let (shortest, longest) = seq.window_frames(a0, a1, b0, b1);
                    if shortest > space.max_frames {
                        break;
                    }
                    if longest < space.min_frames {
                        continue;
                    }
                    stats.blocks += 1;
                    *waiting += 1;
                    heap.push(Pending {
                        bound: p.bound(query, sa, eb).max(it.bound),
                        clip: it.clip,
                        at: it.at,
                        sa: sa as u32,
                        eb: eb as u32,
                    });
                }
                if *waiting == 0 {
                    spare.push(std::mem::take(&mut p.pc));
                }
                continue;
            }
            let (p, u1, waiting) = &mut regions[it.at as usize];
            *waiting -= 1;
            let last = *waiting == 0;
            if p.pc.is_empty() {
                stats.filled += 1;
                p.fill_into(&mut cache, spare.pop().unwrap_or_default());
            }
            let (p, u1) = (&mut *p, *u1);
            stats.opened += 1;
            let a0 = p.block_start(it.sa as usize);
            let a1 = p.block_start(it.sa as usize + 1).min(u1);
            let b0 = p.block_start(it.eb as usize);
            let b1 = p.block_start(it.eb as usize + 1);
            for ua in a0..a1 {
                for ub in b0.max(ua)..b1 {
                    if !in_space(seq, space, ua, ub) {
                        continue;
                    }
                    let score = p.score(query, ua, ub);
                    stats.windows += 1;
                    pools[ci].push(Window {
                        key: rank_key(score),
                        score,
                        clip: clips[ci].0,
                        ua: ua as u32,
                        ub: ub as u32,
                    });
                }
            }
            if last {
                // No item of this region waits: its per-unit counts go back.
                spare.push(std::mem::take(&mut p.pc));
            }
            if stats.windows < next_check && !heap.is_empty() {
                continue;
            }
        }
        next_check = stats.windows * 2;
        // Every window scoring below `frontier` has been scored.
        let frontier = heap.peek().map(|x| rank_key(x.bound));
        let mut all = Vec::new();
        for (ci, pool) in pools.iter_mut().enumerate() {
            pool.sort_by(window_order);
            let below: &[Window] = match frontier {
                Some(f) => &pool[..pool.partition_point(|w| w.key < f)],
                None => &pool[..],
            };
            for w in nms_sorted(below, k) {
                all.push((w, to_interval(clips[ci].1, &w)));
            }
        }
        if frontier.is_none() || all.len() >= k {
            return Ok((merge(all, k), stats));
        }
    }
}

/// The ladder level of a space: the greatest l with ladder_len(l) ≤ min_frames.
fn ladder_level(space: &Space) -> usize {
    let m = space.min_frames.max(1) as u64;
    (0..LADDER).rev().find(|&l| ladder_len(l) <= m).unwrap_or(0)
}

/// One past the last unit a window of `space` starting before unit `u1`
/// can reach.
fn region_end(seq: &ClipSeq, space: &Space, u1: usize) -> usize {
    let f = seq.starts[u1 - 1] as u64 + space.max_frames as u64;
    let f = f.min(seq.frames as u64) as u32;
    seq.unit_of_frame(f - 1) + 1
}

/// An in-memory index for locating: the tree, each clip's units and the
/// whole-clip statistics (a [`MemIndex`] of the clips' node counts).
#[derive(Clone, Debug)]
pub struct LocateIndex {
    /// The vocabulary tree.
    pub tree: VocabTree,
    /// Whether units are segments (else frames).
    pub segmented: bool,
    paths: PathTable,
    clips: Vec<ClipSeq>,
    mem: MemIndex,
    weights: Vec<f64>,
    table: LocateTable,
    /// Units per chunk of the [`LocateTable`] (set before
    /// [`LocateIndex::refresh`]; 0: 64).
    pub chunk: usize,
    /// Where w_i comes from (set before [`LocateIndex::refresh`];
    /// [`Statistics::Clips`] after [`LocateIndex::new`]).
    pub statistics: Statistics,
}

impl LocateIndex {
    /// An empty index over `tree`.
    pub fn new(tree: VocabTree, segmented: bool) -> LocateIndex {
        let n = tree.nodes.len();
        LocateIndex {
            paths: PathTable::from_tree(&tree),
            tree,
            segmented,
            clips: Vec::new(),
            mem: MemIndex::new(n),
            weights: Vec::new(),
            table: LocateTable::default(),
            chunk: 0,
            statistics: Statistics::Clips,
        }
    }

    /// Adds a clip; returns its id. Call [`LocateIndex::refresh`] before searching.
    pub fn insert(&mut self, poses: &[Pose]) -> ClipId {
        let seq = ClipSeq::from_poses(&self.tree, poses, self.segmented);
        let units = crate::segment::units(poses, self.segmented);
        let id = self.mem.insert_units(&self.tree, &units);
        self.clips.push(seq);
        id
    }

    /// Recomputes N_i, the clip norms and w_i (from [`LocateIndex::statistics`]).
    pub fn refresh(&mut self) {
        self.mem.refresh();
        let nn = self.tree.nodes.len();
        self.weights = match self.statistics {
            Statistics::Clips => weights(&self.mem, nn),
            Statistics::Units => unit_weights(&self.mem, nn),
            Statistics::Windows { window, stride } => window_weights(&self.all(), &self.paths, window, stride),
        };
        self.table = LocateTable::build(&self.all(), &self.paths, &self.weights, self.chunk);
    }

    /// The query-independent tables of the fast search.
    pub fn table(&self) -> &LocateTable {
        &self.table
    }

    /// The whole-clip statistics.
    pub fn mem(&self) -> &MemIndex {
        &self.mem
    }

    /// w_i per node.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// A clip's units.
    pub fn clip(&self, id: ClipId) -> &ClipSeq {
        &self.clips[id as usize]
    }

    /// Number of clips.
    pub fn len(&self) -> usize {
        self.clips.len()
    }

    /// Whether there are no clips.
    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }

    /// The query side of a pose sequence.
    pub fn query(&self, poses: &[Pose]) -> Result<Query, LocateError> {
        if poses.is_empty() {
            return Err(LocateError::EmptyQuery);
        }
        let units = crate::segment::units(poses, self.segmented);
        Query::new(&node_counts(&self.tree, &units), &self.weights, poses.len())
    }

    fn all(&self) -> Vec<(ClipId, &ClipSeq)> {
        self.clips.iter().enumerate().map(|(i, s)| (i as ClipId, s)).collect()
    }

    /// The fast search.
    pub fn locate(&self, poses: &[Pose], k: usize, space: &Space) -> Result<Vec<Interval>, LocateError> {
        Ok(self.locate_with(poses, k, space, 0)?.0)
    }

    /// The fast search with a given block size, and what it did.
    pub fn locate_with(
        &self,
        poses: &[Pose],
        k: usize,
        space: &Space,
        block: usize,
    ) -> Result<(Vec<Interval>, LocateStats), LocateError> {
        let q = self.query(poses)?;
        locate_table(
            &self.table,
            &self.all(),
            &self.paths,
            &self.weights,
            &q,
            k,
            space,
            block,
        )
    }

    /// The block-pair search without the table ([`locate_blocks`]).
    pub fn locate_blocks_with(
        &self,
        poses: &[Pose],
        k: usize,
        space: &Space,
        block: usize,
    ) -> Result<(Vec<Interval>, LocateStats), LocateError> {
        let q = self.query(poses)?;
        locate_blocks(&self.all(), &self.paths, &self.weights, &q, k, space, block)
    }

    /// [`locate_clips`] (a table built for the call).
    pub fn locate_clips_with(
        &self,
        poses: &[Pose],
        k: usize,
        space: &Space,
        block: usize,
    ) -> Result<(Vec<Interval>, LocateStats), LocateError> {
        let q = self.query(poses)?;
        locate_clips(&self.all(), &self.paths, &self.weights, &q, k, space, block)
    }

    /// The oracle.
    pub fn oracle(&self, poses: &[Pose], k: usize, space: &Space) -> Result<Vec<Interval>, LocateError> {
        let q = self.query(poses)?;
        oracle(&self.all(), &self.paths, &self.weights, &q, k, space)
    }

    /// The scores of many intervals `(clip, start, end)` (frames 1-based
    /// inclusive; valid ones only), each clip prepared once.
    pub fn interval_scores(&self, poses: &[Pose], intervals: &[(ClipId, u32, u32)]) -> Result<Vec<f64>, String> {
        let q = self.query(poses).map_err(|e| e.to_string())?;
        let mut cache = LeafCache::new(&self.paths, &self.weights, &q);
        let mut prepared: Vec<Option<Prepared>> = (0..self.clips.len()).map(|_| None).collect();
        let mut out = Vec::with_capacity(intervals.len());
        for &(c, start, end) in intervals {
            let seq = self.clips.get(c as usize).ok_or_else(|| format!("no clip {c}"))?;
            if start == 0 || start > end || end > seq.frames {
                return Err(format!(
                    "frames {start}..{end} are not within 1..{} of clip {c}",
                    seq.frames
                ));
            }
            let p = prepared[c as usize].get_or_insert_with(|| {
                let mut p = Prepared::new(seq, &q, &mut cache, seq.units().max(1));
                p.fill(&mut cache);
                p
            });
            out.push(p.score(&q, seq.unit_of_frame(start - 1), seq.unit_of_frame(end - 1)));
        }
        Ok(out)
    }

    /// The score of one interval (frames 1-based inclusive) of a clip; in
    /// segmented mode the interval's segments are extended to their ends.
    pub fn interval_score(&self, poses: &[Pose], clip: ClipId, start: u32, end: u32) -> Result<f64, String> {
        let seq = self.clips.get(clip as usize).ok_or_else(|| format!("no clip {clip}"))?;
        if start == 0 || start > end || end > seq.frames {
            return Err(format!(
                "frames {start}..{end} are not within 1..{} of clip {clip}",
                seq.frames
            ));
        }
        let q = self.query(poses).map_err(|e| e.to_string())?;
        let mut cache = LeafCache::new(&self.paths, &self.weights, &q);
        let mut p = Prepared::new(seq, &q, &mut cache, seq.units().max(1));
        p.fill(&mut cache);
        Ok(p.score(&q, seq.unit_of_frame(start - 1), seq.unit_of_frame(end - 1)))
    }
}

/// The interval score from its definition, with dense vectors: the units of
/// `poses[start-1 .. end]` (1-based inclusive) through `vocab`, weighted by
/// `weights`, against the query's units. For tests.
pub fn reference_interval_score<V: Vocabulary + ?Sized>(
    vocab: &V,
    weights: &[f64],
    query: &[(Pose, u32)],
    interval_units: &[(Pose, u32)],
) -> f64 {
    let nn = vocab.num_nodes();
    let mut path = Vec::new();
    let mut dense = |units: &[(Pose, u32)]| {
        let mut v = vec![0f64; nn];
        for &(p, c) in units {
            vocab.nodes_into(p, &mut path);
            for &i in &path {
                v[i as usize] += c as f64 * weights[i as usize];
            }
        }
        let s: f64 = v.iter().sum();
        if s > 0.0 {
            v.iter_mut().for_each(|x| *x /= s);
        }
        v
    };
    let q = dense(query);
    let d = dense(interval_units);
    q.iter().zip(&d).map(|(a, b)| (a - b).abs()).sum()
}
