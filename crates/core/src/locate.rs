//! Locating a short query inside long clips (takes): the best
//! non-overlapping intervals of every clip, with scores.
//!
//! # The interval score
//!
//! An interval `[a, b]` of a clip is scored exactly as a clip would be
//! ([`crate::scoring`]) if it held only the units of that interval, with
//! the **index's** statistics: N and N_i (hence w_i = ln(N/N_i)) are those
//! of the whole clips in the index, m_i(a, b) counts the interval's units
//! through node i, and
//!
//! ```text
//! d_i(a,b) = m_i(a,b) · w_i,   D(a,b) = ‖d(a,b)‖₁ = Σ_i m_i(a,b) w_i
//! s(q; a,b) = ‖q̂ − d(a,b)/D(a,b)‖₁
//!           = ‖q̂‖₁ + [D > 0] − 2 Σ_{i ∈ Q} min(q̂_i, m_i(a,b) w_i / D(a,b))
//! ```
//!
//! where Q is the set of the query's nodes with n_i > 0 and w_i > 0. When
//! the interval is the whole clip, m_i(a,b) = m_i and the score is the clip
//! score of [`crate::scoring::FastScorer`] (to rounding; the tests check
//! 1e-9).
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
//! query of L frames allows `⌈r_lo·L⌉ ..= ⌊r_hi·L⌋` (0.5 and 2 by default),
//! [`Space::all`] every length. Both searches range over exactly the same
//! windows.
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
//! * [`locate`] gives the same result (same intervals, same scores, bit for
//!   bit: both call one window scorer) without scoring every window. Windows
//!   are grouped in *block pairs* (start in one block of B units, end in
//!   another); for a block pair, m_i ≤ m_i over the union of its windows
//!   and D ≥ D of its shortest window, so
//!   `Σ min(q̂_i, m_i^max w_i / D_min)` bounds the similarity of each of its
//!   windows and `‖q̂‖₁ + 1 − 2·bound` bounds their scores from below. Block
//!   pairs are scored exactly in ascending order of that bound; once the
//!   next bound is above the k-th kept window of the windows already scored
//!   (NMS restricted to windows scoring below that bound keeps the same
//!   windows as on all windows: a window's fate depends only on better
//!   windows), the search stops. Its cost: the per-unit prefix counts of the
//!   query's nodes (units × |Q|), one bound per block pair, and the windows
//!   of the block pairs it opens.
//!
//! # What an index must give it
//!
//! [`locate_clips`] takes, per clip, its unit sequence as leaves
//! ([`ClipSeq`]: the leaf each frame or segment reached, with the unit's
//! first frame), the tree's paths ([`PathTable`], from the parent links),
//! the weights w_i ([`weights`] from N and N_i), and the query's node counts.
//! An access method storing each clip's per-frame (or per-segment) leaf
//! sequence can call it as it is.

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
}

impl std::fmt::Display for LocateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LocateError::EmptyQuery => write!(f, "the query has no frames"),
            LocateError::NoResults => write!(f, "k must be at least 1"),
            LocateError::BadSpace => write!(f, "the interval lengths are empty (min_frames > max_frames or 0)"),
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
    let count = |i: u32| {
        let mut m = 0u64;
        src.for_each_posting(i, |_, x| m += x);
        m
    };
    if num_nodes == 0 {
        return Vec::new();
    }
    let u = count(0);
    (0..num_nodes as u32).map(|i| idf(u, count(i))).collect()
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

/// A clip prepared for one query: per-unit prefix sums of the path weight,
/// the prefix counts through each node of Q at every `block`-th unit (and
/// at the end), and, once asked for, at every unit.
struct Prepared<'a> {
    seq: &'a ClipSeq,
    /// Prefix of count · Σ_{i ∈ path} w_i, length units + 1.
    pw: Vec<f64>,
    /// Prefix counts at units 0, B, 2B, …, and at the end: row-major
    /// `[(blocks + 1) × |Q|]`.
    snap: Vec<u32>,
    block: usize,
    /// Prefix counts at every unit, `[(units + 1) × |Q|]` (empty until
    /// [`Prepared::fill`]).
    pc: Vec<u32>,
    q: usize,
}

impl<'a> Prepared<'a> {
    fn new(seq: &'a ClipSeq, query: &Query, cache: &mut LeafCache, block: usize) -> Prepared<'a> {
        let u = seq.units();
        let nq = query.len();
        let block = block.max(1);
        let nb = u.div_ceil(block);
        let mut pw = Vec::with_capacity(u + 1);
        let mut snap = Vec::with_capacity((nb + 1) * nq);
        let mut run = vec![0u32; nq];
        pw.push(0.0);
        let mut acc = 0.0;
        for k in 0..u {
            if k % block == 0 {
                snap.extend_from_slice(&run);
            }
            let (w, slots) = cache.get(seq.leaves[k]);
            let c = seq.counts[k];
            acc += c as f64 * w;
            pw.push(acc);
            for &j in slots {
                run[j as usize] += c;
            }
        }
        snap.extend_from_slice(&run);
        Prepared {
            seq,
            pw,
            snap,
            block,
            pc: Vec::new(),
            q: nq,
        }
    }

    /// Computes the per-unit prefix counts (once).
    fn fill(&mut self, cache: &mut LeafCache) {
        if !self.pc.is_empty() || self.q == 0 {
            return;
        }
        let u = self.seq.units();
        let nq = self.q;
        let mut pc = vec![0u32; (u + 1) * nq];
        for k in 0..u {
            let (_, slots) = cache.get(self.seq.leaves[k]);
            let c = self.seq.counts[k];
            let (prev, next) = pc.split_at_mut((k + 1) * nq);
            next[..nq].copy_from_slice(&prev[k * nq..]);
            for &j in slots {
                next[j as usize] += c;
            }
        }
        self.pc = pc;
    }

    /// The exact score of units `ua ..= ub`: the one scorer both searches
    /// use (after [`Prepared::fill`]).
    #[inline]
    fn score(&self, query: &Query, ua: usize, ub: usize) -> f64 {
        let d = self.pw[ub + 1] - self.pw[ua];
        let s = if d > 0.0 && self.q > 0 {
            let hi = &self.pc[(ub + 1) * self.q..(ub + 2) * self.q];
            let lo = &self.pc[ua * self.q..(ua + 1) * self.q];
            sum_min(query, hi, lo, d)
        } else {
            0.0
        };
        score_from_parts(query.nonzero, d > 0.0, s)
    }

    /// A lower bound on the score of windows with start in block `sa` and
    /// end in block `eb` (`sa ≤ eb`).
    fn bound(&self, query: &Query, sa: usize, eb: usize) -> f64 {
        let u = self.seq.units();
        let a0 = sa * self.block;
        let a1 = (a0 + self.block).min(u);
        let b0 = eb * self.block;
        // Shortest window: latest start, earliest end.
        let dmin = if a1 - 1 <= b0 {
            self.pw[b0 + 1] - self.pw[a1 - 1]
        } else {
            0.0
        };
        if dmin <= 0.0 {
            // Some window may have D = 0 (score ‖q̂‖₁) or any similarity.
            return score_from_parts(query.nonzero, true, 1.0).min(score_from_parts(query.nonzero, false, 0.0));
        }
        let hi = &self.snap[(eb + 1) * self.q..(eb + 2) * self.q];
        let lo = &self.snap[sa * self.q..(sa + 1) * self.q];
        let s = sum_min(query, hi, lo, dmin);
        // Rounding: the exact scores of these windows are at least this.
        score_from_parts(query.nonzero, true, s.min(1.0)) - 1e-9
    }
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
            let mut path = Vec::new();
            self.paths.for_each_on_path(leaf, |i| path.push(i));
            path.reverse();
            let mut w = 0.0;
            let mut slots = Vec::new();
            for i in path {
                w += self.weights.get(i as usize).copied().unwrap_or(0.0);
                if let Ok(j) = self.query.nodes.binary_search(&i) {
                    slots.push(j as u32);
                }
            }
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

/// The fast search: the same result as [`oracle`] (see the module
/// documentation), with block pairs of `block` units (0: [`default_block`]).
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
                // Longest window: a0 ..= b1 − 1; shortest: (a1 − 1) ..= b0 or one unit.
                let longest = {
                    let (s, e) = seq.span(a0, b1 - 1);
                    e - s
                };
                let shortest = if a1 - 1 <= b0 {
                    let (s, e) = seq.span(a1 - 1, b0);
                    e - s
                } else {
                    1
                };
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
        let q = self.query(poses)?;
        Ok(locate_clips(&self.all(), &self.paths, &self.weights, &q, k, space, 0)?.0)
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
