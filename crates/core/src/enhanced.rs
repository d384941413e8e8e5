//! The opt-in `enhanced` scoring (issue 15): the thesis's IDF-weighted L1
//! score over more kinds of words, each kind (a *channel*) scored on its own
//! and the channel scores added with fixed weights.
//!
//! # Words
//!
//! A clip is its frames: a pose and a travel/turning cue code per frame
//! ([`crate::motion_cues`]). With the vocabulary tree fixed, every frame's
//! root-to-leaf path gives three channels of words:
//!
//! * **nodes** — the thesis's words: every node on the frame's path;
//! * **n-grams** — temporal order: the sequence of each frame's node at
//!   depth `ngram_depth` (its leaf if the path is shorter), runs of the same
//!   node collapsed, and every `ngram_order` consecutive entries of it a
//!   word (key: the node ids packed, 21 bits each);
//! * **cues** — the frame's cue code joined with its node at depth
//!   `cue_depth` (depth 0, the root: the cue alone);
//! * **phases** — coarse temporal order: the frame's node at depth
//!   `phase_depth` joined with the part of the clip it falls in, frame t of
//!   T in phase ⌊bins·t/T⌋ (key `node << 3 | phase`).
//!
//! The count m_w of a word in a clip (frames, or n-gram occurrences) goes
//! through a term-frequency transform f ([`Tf`]: raw, √m, ln(1+m)) before
//! weighting; the query's counts n_w likewise.
//!
//! # Score
//!
//! For channel c, over its words w, with N clips in the index and N_w of
//! them holding w:
//!
//! ```text
//! w_w   = ln(N / N_w)
//! q_w   = f(n_w) w_w,   d_w = f(m_w) w_w
//! s_c   = ‖ q/‖q‖₁ − d/‖d‖₁ ‖₁            (0 … 2; a zero vector is left at 0)
//! s     = Σ_c α_c s_c + β·D               (α: the channel weights)
//! ```
//!
//! D is the optional alignment term ([`dtw`] of the clips' poses resampled
//! to at most `dtw_len`, β = `dtw_weight`, 0: off). The weights are fixed
//! parameters of the score; they can be learned from labelled clips in an
//! explicit step ([`crate::enhanced_learn`]) and are then given to the index
//! like any other parameter.
//!
//! Each channel is the thesis's score on its own vocabulary; the nodes
//! channel with α = 1, raw counts and the other channels off **is** the
//! thesis score (the tests check it against [`crate::scoring`]). A clip
//! scores 0 against itself; lower is better; rankings break ties by clip id
//! on the [`rank_key`] grid.
//!
//! # What an index must store for it
//!
//! Everything depends on the clip and the (fixed) tree only, plus the
//! per-word clip counts N, N_w: an insert computes its words and adds its
//! postings, nothing global is retrained. Per channel the index keeps:
//!
//! * a word directory: word key (u32 node id; u64 packed n-gram; u32
//!   `node << 7 | cue`) → posting list of `(clip, f(m_w))` (f64, or the raw
//!   count m_w as an integer and f applied at read: the transform is fixed by
//!   the reloptions), and N_w = the list's live length;
//! * per clip: ‖d‖₁ per channel under the current statistics, or its two
//!   parts F_d = Σ f(m_w) and T_d = Σ f(m_w) ln N_w, ‖d‖₁ = F_d ln N − T_d,
//!   kept up to date along the posting lists exactly as the thesis mode's
//!   [`crate::scoring::ClipNormParts`] (whose formula holds for real f);
//! * per frame at ingestion: the cue code (7 bits; the pose uses 39 of its
//!   64 bits, so it fits in the spare bits or in a second `int2[]` column).
//!
//! A query walks the posting lists of its words in every channel, as the
//! thesis scorer does for nodes ([`EnhancedIndex::scores`]), and
//! `motion_score` is [`EnhancedIndex::pair_score`], the dense definition.

use crate::motion_cues::CUE_CODES;
use crate::pose::Pose;
use crate::scoring::{idf, rank_key, score_from_parts, ClipId};
use crate::vocabtree::VocabTree;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiply-rotate hasher for the integer keys of the word maps (the
/// standard SipHash is several times slower on them; the keys come from
/// the clips, and no map here is exposed to untrusted key choices beyond
/// their size).
#[derive(Default, Clone, Copy)]
struct WordHasher(u64);

impl Hasher for WordHasher {
    #[inline]
    fn finish(&self) -> u64 {
        // the high half (which every input bit reaches) into the low bits
        // the table indexes with
        self.0 ^ (self.0 >> 32)
    }
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    #[inline]
    fn write_u8(&mut self, x: u8) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_u32(&mut self, x: u32) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    #[inline]
    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }
}

type WordMap<K, V> = HashMap<K, V, BuildHasherDefault<WordHasher>>;

/// Number of channels (nodes, n-grams, cues, phases).
pub const CHANNELS: usize = 4;
/// Channel names, in index order.
pub const CHANNEL_NAMES: [&str; CHANNELS] = ["nodes", "ngrams", "cues", "phases"];

/// The term-frequency transform applied to every word count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Tf {
    /// f(m) = m (the thesis).
    Raw,
    /// f(m) = √m.
    Sqrt,
    /// f(m) = ln(1 + m).
    Log,
}

impl Tf {
    /// f(m).
    #[inline]
    pub fn apply(self, m: u64) -> f64 {
        match self {
            Tf::Raw => m as f64,
            Tf::Sqrt => (m as f64).sqrt(),
            Tf::Log => (m as f64).ln_1p(),
        }
    }

    /// Parses `raw`, `sqrt` or `log`.
    pub fn parse(s: &str) -> Result<Tf, String> {
        match s {
            "raw" => Ok(Tf::Raw),
            "sqrt" => Ok(Tf::Sqrt),
            "log" => Ok(Tf::Log),
            _ => Err(format!("unknown tf transform {s:?} (raw, sqrt, log)")),
        }
    }
}

/// The enhanced scoring's parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnhancedParams {
    /// α per channel (nodes, n-grams, cues); 0 turns a channel off.
    pub weights: [f64; CHANNELS],
    /// Term-frequency transform.
    pub tf: Tf,
    /// Depth of the node whose sequence makes n-grams.
    pub ngram_depth: u32,
    /// Entries per n-gram (2 or 3).
    pub ngram_order: usize,
    /// Depth of the node a cue is joined with (0: the cue alone).
    pub cue_depth: u32,
    /// Depth of the node joined with a frame's phase (its place in the clip).
    pub phase_depth: u32,
    /// Phases a clip is cut into (1..=8; frame t of T is in ⌊bins·t/T⌋).
    pub phase_bins: u32,
    /// β of the alignment term (0: off).
    #[serde(default)]
    pub dtw_weight: f64,
    /// Poses a clip's sequence is resampled to for the alignment (at most).
    #[serde(default)]
    pub dtw_len: usize,
}

impl EnhancedParams {
    /// The thesis score: nodes only, raw counts.
    pub fn thesis() -> EnhancedParams {
        EnhancedParams {
            weights: [1.0, 0.0, 0.0, 0.0],
            tf: Tf::Raw,
            ..EnhancedParams::default()
        }
    }
}

impl Default for EnhancedParams {
    /// The `enhanced` mode's defaults: nodes, cues and phases at equal
    /// weight, n-grams and the alignment off (what each was measured to do,
    /// and where each value was chosen: docs/retrieval-report.md).
    fn default() -> Self {
        EnhancedParams {
            weights: [1.0, 0.0, 1.0, 1.0],
            tf: Tf::Sqrt,
            ngram_depth: 2,
            ngram_order: 2,
            cue_depth: 1,
            phase_depth: 2,
            phase_bins: 3,
            dtw_weight: 0.0,
            dtw_len: 16,
        }
    }
}

/// A clip's words: per channel, `(word key, f(m_w))` ascending by key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClipWords {
    pub channels: [Vec<(u64, f64)>; CHANNELS],
    /// The clip's poses resampled to at most `dtw_len` (empty when the
    /// alignment term is off).
    pub sequence: Vec<Pose>,
}

/// At most `len` poses taken evenly from `poses` (frame ⌊i·T/len⌋).
pub fn resample(poses: &[Pose], len: usize) -> Vec<Pose> {
    if poses.len() <= len {
        poses.to_vec()
    } else {
        (0..len).map(|i| poses[i * poses.len() / len]).collect()
    }
}

/// Dynamic time warping of two pose sequences with the Hamming distance / 39
/// as the local cost (steps (1,0), (0,1), (1,1)), divided by n + m: 0 for
/// equal sequences, at most 1. Empty against non-empty: 1; both empty: 0.
///
/// The path cost is summed in integers (Hamming distances) and divided
/// once, so the value is exact and the same wherever it is computed.
pub fn dtw(a: &[Pose], b: &[Pose]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return if a.len() == b.len() { 0.0 } else { 1.0 };
    }
    let m = b.len();
    let cost = if m <= DTW_STACK {
        let mut prev = [0u32; DTW_STACK + 1];
        let mut cur = [0u32; DTW_STACK + 1];
        dtw_cost(a, b, &mut prev[..=m], &mut cur[..=m])
    } else {
        dtw_cost(a, b, &mut vec![0; m + 1], &mut vec![0; m + 1])
    };
    cost as f64 / (39.0 * (a.len() + m) as f64)
}

/// The DTW path cost in Hamming units (`prev`, `cur`: b.len() + 1 each),
/// with the CPU's popcount instruction when it has one (the build's baseline
/// target does not assume it); the same integers either way.
fn dtw_cost(a: &[Pose], b: &[Pose], prev: &mut [u32], cur: &mut [u32]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("popcnt") {
        // SAFETY: the CPU has the instruction the function is compiled for.
        return unsafe { dtw_cost_popcnt(a, b, prev, cur) };
    }
    dtw_cost_body(a, b, prev, cur)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn dtw_cost_popcnt(a: &[Pose], b: &[Pose], prev: &mut [u32], cur: &mut [u32]) -> u32 {
    dtw_cost_body(a, b, prev, cur)
}

#[inline(always)]
fn dtw_cost_body(a: &[Pose], b: &[Pose], prev: &mut [u32], cur: &mut [u32]) -> u32 {
    const INF: u32 = u32::MAX / 2;
    let m = b.len();
    let (mut prev, mut cur) = (&mut prev[..=m], &mut cur[..=m]);
    prev.fill(INF);
    prev[0] = 0;
    for &x in a {
        cur[0] = INF;
        let mut left = INF;
        let mut diag = prev[0];
        for ((c, &up), &y) in cur[1..].iter_mut().zip(&prev[1..]).zip(b) {
            let best = diag.min(up).min(left);
            diag = up;
            left = (x.bits() ^ y.bits()).count_ones() + best;
            *c = left;
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m]
}

/// Sequences up to this length are aligned without allocating.
const DTW_STACK: usize = 64;

/// Clips aligned at once by the index (their sequences of equal length).
pub const LANES: usize = 8;

/// [`dtw_cost`] of `a` against [`LANES`] sequences of one length at once
/// (`b[j][l]`: pose j of sequence l, as bits; 1 ≤ b.len() ≤ 64): the same
/// integers, the lanes independent so the CPU runs them side by side.
fn dtw_cost_lanes(a: &[Pose], b: &[[u64; LANES]]) -> [u32; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("popcnt") {
        // SAFETY: the CPU has the instructions the function is compiled for.
        return unsafe { dtw_cost_lanes_avx2(a, b) };
    }
    dtw_cost_lanes_body(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn dtw_cost_lanes_avx2(a: &[Pose], b: &[[u64; LANES]]) -> [u32; LANES] {
    dtw_cost_lanes_body(a, b)
}

#[inline(always)]
fn dtw_cost_lanes_body(a: &[Pose], b: &[[u64; LANES]]) -> [u32; LANES] {
    const INF: u32 = u32::MAX / 2;
    let m = b.len();
    assert!((1..=DTW_STACK).contains(&m));
    let mut rows = [[[INF; LANES]; DTW_STACK + 1]; 2];
    rows[0][0] = [0; LANES];
    let (mut p, mut c) = (0, 1);
    for &x in a {
        let x = x.bits();
        let [r0, r1] = &mut rows;
        let (prev, cur) = if p == 0 { (&*r0, r1) } else { (&*r1, r0) };
        cur[0] = [INF; LANES];
        let mut left = [INF; LANES];
        let mut diag = prev[0];
        for ((cell, up), y) in cur[1..=m].iter_mut().zip(&prev[1..=m]).zip(b) {
            for l in 0..LANES {
                let best = diag[l].min(up[l]).min(left[l]);
                left[l] = (x ^ y[l]).count_ones() + best;
            }
            diag = *up;
            *cell = left;
        }
        std::mem::swap(&mut p, &mut c);
    }
    rows[p][m]
}

/// The node on a path at `depth` (its last node when the path is shorter).
fn at_depth(path: &[u32], depth: u32) -> u32 {
    path[(depth as usize).min(path.len() - 1)]
}

/// A clip's words from its frames' poses and cue codes (`cues` empty: no
/// cue words; else one code per pose).
pub fn clip_words(tree: &VocabTree, poses: &[Pose], cues: &[u8], p: &EnhancedParams) -> ClipWords {
    assert!(cues.is_empty() || cues.len() == poses.len(), "one cue code per frame");
    assert!(tree.nodes.len() < 1 << 21, "n-gram keys pack node ids in 21 bits");
    // Frames grouped by (pose, cue, phase) first: one hash update per frame,
    // then one descent and the channel words per distinct group.
    let bins = p.phase_bins.clamp(1, 8) as usize;
    let mut groups: WordMap<(u64, u8, u8), u64> = WordMap::default();
    for (t, &pose) in poses.iter().enumerate() {
        let c = if cues.is_empty() || p.weights[2] == 0.0 {
            0
        } else {
            cues[t]
        };
        debug_assert!(c < CUE_CODES);
        let bin = if p.weights[3] == 0.0 {
            0
        } else {
            (bins * t / poses.len()) as u8
        };
        *groups.entry((pose.bits(), c, bin)).or_insert(0) += 1;
    }
    let mut paths: WordMap<u64, Vec<u32>> = WordMap::default();
    let mut counts: [WordMap<u64, u64>; CHANNELS] = Default::default();
    for (&(bits, c, bin), &n) in &groups {
        let pose = Pose::from_bits_truncate(bits);
        let path = paths.entry(bits).or_insert_with(|| tree.path(pose));
        if p.weights[0] != 0.0 {
            for &node in path.iter() {
                *counts[0].entry(node as u64).or_insert(0) += n;
            }
        }
        if p.weights[2] != 0.0 && !cues.is_empty() {
            let key = ((at_depth(path, p.cue_depth) as u64) << 7) | c as u64;
            *counts[2].entry(key).or_insert(0) += n;
        }
        if p.weights[3] != 0.0 {
            let key = ((at_depth(path, p.phase_depth) as u64) << 3) | bin as u64;
            *counts[3].entry(key).or_insert(0) += n;
        }
    }
    if p.weights[1] != 0.0 && p.ngram_order >= 1 {
        let mut seq: Vec<u32> = Vec::new();
        for &pose in poses {
            let g = at_depth(&paths[&pose.bits()], p.ngram_depth);
            if seq.last() != Some(&g) {
                seq.push(g);
            }
        }
        if seq.len() >= p.ngram_order {
            for win in seq.windows(p.ngram_order) {
                let key = win.iter().fold(0u64, |k, &n| (k << 21) | n as u64);
                *counts[1].entry(key).or_insert(0) += 1;
            }
        }
    }
    let mut out = ClipWords::default();
    if p.dtw_weight != 0.0 {
        out.sequence = resample(poses, p.dtw_len.max(1));
    }
    for (c, m) in counts.into_iter().enumerate() {
        let mut v: Vec<(u64, f64)> = m.into_iter().map(|(k, n)| (k, p.tf.apply(n))).collect();
        v.sort_unstable_by_key(|x| x.0);
        out.channels[c] = v;
    }
    out
}

#[derive(Clone, Debug, Default)]
struct Channel {
    ids: WordMap<u64, u32>,
    postings: Vec<Vec<(ClipId, f64)>>,
}

impl Channel {
    fn node_clips(&self, key: u64) -> u64 {
        self.ids
            .get(&key)
            .map_or(0, |&i| self.postings[i as usize].len() as u64)
    }
}

/// The score from its parts ([`EnhancedIndex::score_parts`]): Σ_c α_c s_c
/// over the channels with α_c ≠ 0, in channel order, then + β·D when β ≠ 0
/// (the order [`EnhancedIndex::scores`] adds them in).
#[inline]
pub fn combine(weights: &[f64; CHANNELS], dtw_weight: f64, parts: &[f64; CHANNELS + 1]) -> f64 {
    let mut s = 0.0;
    for c in 0..CHANNELS {
        if weights[c] != 0.0 {
            s += weights[c] * parts[c];
        }
    }
    if dtw_weight != 0.0 {
        s += dtw_weight * parts[CHANNELS];
    }
    s
}

/// An in-memory index of the enhanced scoring: per channel a word
/// directory with posting lists, and per clip its norms.
#[derive(Clone, Debug)]
pub struct EnhancedIndex {
    weights: [f64; CHANNELS],
    dtw_weight: f64,
    channels: [Channel; CHANNELS],
    clips: Vec<Option<ClipWords>>,
    norms: Vec<[f64; CHANNELS]>,
    num_clips: u64,
    /// The live clips' alignment sequences in batches of [`LANES`] of equal
    /// length, transposed (built by [`EnhancedIndex::refresh`]).
    batches: Vec<Batch>,
    /// Live clips with a sequence outside the batches.
    unbatched: Vec<ClipId>,
}

/// [`LANES`] clips' alignment sequences of one length, transposed.
#[derive(Clone, Debug)]
struct Batch {
    clips: [ClipId; LANES],
    bits: Vec<[u64; LANES]>,
}

impl EnhancedIndex {
    /// An empty index scoring with the channel weights of `p`.
    pub fn new(p: &EnhancedParams) -> EnhancedIndex {
        EnhancedIndex {
            weights: p.weights,
            dtw_weight: p.dtw_weight,
            channels: Default::default(),
            clips: Vec::new(),
            norms: Vec::new(),
            num_clips: 0,
            batches: Vec::new(),
            unbatched: Vec::new(),
        }
    }

    /// Adds a clip; its postings are searchable at once (norms: call
    /// [`EnhancedIndex::refresh`] before scoring).
    pub fn insert(&mut self, words: ClipWords) -> ClipId {
        let id = self.clips.len() as ClipId;
        for (c, ch) in self.channels.iter_mut().enumerate() {
            for &(k, m) in &words.channels[c] {
                let n = ch.postings.len() as u32;
                let i = *ch.ids.entry(k).or_insert(n);
                if i == n {
                    ch.postings.push(Vec::new());
                }
                ch.postings[i as usize].push((id, m));
            }
        }
        self.clips.push(Some(words));
        self.norms.push([0.0; CHANNELS]);
        self.num_clips += 1;
        id
    }

    /// Removes a clip. Returns whether it was live.
    pub fn remove(&mut self, id: ClipId) -> bool {
        let Some(words) = self.clips.get_mut(id as usize).and_then(|s| s.take()) else {
            return false;
        };
        for (c, ch) in self.channels.iter_mut().enumerate() {
            for &(k, _) in &words.channels[c] {
                let p = &mut ch.postings[ch.ids[&k] as usize];
                if let Ok(j) = p.binary_search_by_key(&id, |x| x.0) {
                    p.remove(j);
                }
            }
        }
        self.num_clips -= 1;
        true
    }

    /// Recomputes every clip's ‖d‖₁ per channel from the current N, N_w.
    pub fn refresh(&mut self) {
        let big_n = self.num_clips;
        for (d, w) in self.clips.iter().enumerate() {
            let mut nrm = [0.0; CHANNELS];
            if let Some(w) = w {
                for ((n, ch), counts) in nrm.iter_mut().zip(&self.channels).zip(&w.channels) {
                    *n = counts.iter().map(|&(k, m)| m * idf(big_n, ch.node_clips(k))).sum();
                }
            }
            self.norms[d] = nrm;
        }
        self.batches.clear();
        self.unbatched.clear();
        let mut by_len: std::collections::BTreeMap<usize, Vec<ClipId>> = Default::default();
        for (d, w) in self.clips.iter().enumerate() {
            if let Some(w) = w {
                by_len.entry(w.sequence.len()).or_default().push(d as ClipId);
            }
        }
        for (len, ids) in by_len {
            let mut chunks = ids.chunks_exact(LANES);
            if (1..=DTW_STACK).contains(&len) {
                for ch in &mut chunks {
                    let clips: [ClipId; LANES] = ch.try_into().unwrap();
                    let bits = (0..len)
                        .map(|j| clips.map(|c| self.clips[c as usize].as_ref().unwrap().sequence[j].bits()))
                        .collect();
                    self.batches.push(Batch { clips, bits });
                }
                self.unbatched.extend_from_slice(chunks.remainder());
            } else {
                self.unbatched.extend_from_slice(&ids);
            }
        }
    }

    /// D(q, d) of every live clip slot (deleted slots: 0), as [`dtw`]
    /// computes it (the same integers, [`LANES`] clips at a time).
    fn alignments(&self, q: &[Pose]) -> Vec<f64> {
        let mut out = vec![0.0; self.clips.len()];
        let seq = |c: ClipId| &self.clips[c as usize].as_ref().unwrap().sequence;
        for &c in &self.unbatched {
            out[c as usize] = dtw(q, seq(c));
        }
        for b in &self.batches {
            if q.is_empty() {
                for &c in &b.clips {
                    out[c as usize] = dtw(q, seq(c));
                }
                continue;
            }
            let cost = dtw_cost_lanes(q, &b.bits);
            for (l, &c) in b.clips.iter().enumerate() {
                out[c as usize] = cost[l] as f64 / (39.0 * (q.len() + b.bits.len()) as f64);
            }
        }
        out
    }

    /// Ids of the live clips, ascending.
    pub fn live_clips(&self) -> Vec<ClipId> {
        (0..self.clips.len() as ClipId)
            .filter(|&c| self.clips[c as usize].is_some())
            .collect()
    }

    /// A live clip's words.
    pub fn clip_words(&self, id: ClipId) -> Option<&ClipWords> {
        self.clips.get(id as usize)?.as_ref()
    }

    /// N.
    pub fn num_clips(&self) -> u64 {
        self.num_clips
    }

    /// Total postings over all channels.
    pub fn total_postings(&self) -> [usize; CHANNELS] {
        let mut t = [0; CHANNELS];
        for (c, ch) in self.channels.iter().enumerate() {
            t[c] = ch.postings.iter().map(|p| p.len()).sum();
        }
        t
    }

    /// Distinct words per channel.
    pub fn words(&self) -> [usize; CHANNELS] {
        let mut t = [0; CHANNELS];
        for (c, ch) in self.channels.iter().enumerate() {
            t[c] = ch.postings.iter().filter(|p| !p.is_empty()).count();
        }
        t
    }

    /// The channel weights α and the alignment's β the index scores with.
    pub fn weights(&self) -> ([f64; CHANNELS], f64) {
        (self.weights, self.dtw_weight)
    }

    /// Scores with other weights from now on. A channel (or the alignment)
    /// can only be turned on if the clips' words were computed with it on:
    /// each channel's score depends on its own words and statistics only, so
    /// an index built with every channel on and reweighted scores exactly as
    /// one built with the new weights.
    pub fn set_weights(&mut self, weights: [f64; CHANNELS], dtw_weight: f64) {
        self.weights = weights;
        self.dtw_weight = dtw_weight;
    }

    /// s_c of channel `c` for every clip slot (deleted slots: their stale
    /// value), over the posting lists of the query's words only:
    /// Σ min(q̂_w, d̂_w) accumulates for the clips sharing a weighted word,
    /// and s_c = ‖q̂‖₁ + ‖d̂‖₁ − 2 Σ min. `out` must be zero on entry.
    fn channel_scores(&self, c: usize, q: &ClipWords, out: &mut [f64]) {
        let big_n = self.num_clips;
        let ch = &self.channels[c];
        let mut qs: Vec<(u32, f64, f64)> = Vec::with_capacity(q.channels[c].len());
        let mut qnorm = 0.0;
        for &(k, n) in &q.channels[c] {
            let Some(&i) = ch.ids.get(&k) else { continue };
            let w = idf(big_n, ch.postings[i as usize].len() as u64);
            if w > 0.0 && n > 0.0 {
                qnorm += n * w;
                qs.push((i, n * w, w));
            }
        }
        if qnorm > 0.0 {
            for &(i, qv, w) in &qs {
                let qh = qv / qnorm;
                for &(d, m) in &ch.postings[i as usize] {
                    let dh = m * w / self.norms[d as usize][c];
                    out[d as usize] += if qh < dh { qh } else { dh };
                }
            }
        }
        for (d, x) in out.iter_mut().enumerate() {
            *x = score_from_parts(qnorm > 0.0, self.norms[d][c] > 0.0, *x);
        }
    }

    /// The score of every clip slot for a query (deleted slots: +∞):
    /// [`combine`] of the channel scores and the alignment.
    pub fn scores(&self, q: &ClipWords) -> Vec<f64> {
        let slots = self.clips.len();
        let mut total = vec![0.0; slots];
        let mut acc = vec![0.0; slots];
        for c in 0..CHANNELS {
            let a = self.weights[c];
            if a == 0.0 {
                continue;
            }
            self.channel_scores(c, q, &mut acc);
            for d in 0..slots {
                total[d] += a * acc[d];
                acc[d] = 0.0;
            }
        }
        let align = if self.dtw_weight != 0.0 {
            self.alignments(&q.sequence)
        } else {
            Vec::new()
        };
        for (d, s) in total.iter_mut().enumerate() {
            match &self.clips[d] {
                None => *s = f64::INFINITY,
                Some(_) if self.dtw_weight != 0.0 => *s += self.dtw_weight * align[d],
                Some(_) => {}
            }
        }
        total
    }

    /// Every clip slot's unweighted parts: s_c of each channel whose weight
    /// is not 0 (else 0) and, last, the alignment D (when β is not 0, else
    /// 0); deleted slots: +∞ everywhere. [`combine`] of a slot's parts with
    /// the index's weights is its entry of [`EnhancedIndex::scores`], to the
    /// bit; with other weights, the score an index with those weights gives.
    pub fn score_parts(&self, q: &ClipWords) -> Vec<[f64; CHANNELS + 1]> {
        let slots = self.clips.len();
        let mut parts = vec![[0.0; CHANNELS + 1]; slots];
        let mut acc = vec![0.0; slots];
        for c in 0..CHANNELS {
            if self.weights[c] == 0.0 {
                continue;
            }
            self.channel_scores(c, q, &mut acc);
            for (x, a) in parts.iter_mut().zip(acc.iter_mut()) {
                x[c] = *a;
                *a = 0.0;
            }
        }
        let align = if self.dtw_weight != 0.0 {
            self.alignments(&q.sequence)
        } else {
            Vec::new()
        };
        for (d, x) in parts.iter_mut().enumerate() {
            match &self.clips[d] {
                None => *x = [f64::INFINITY; CHANNELS + 1],
                Some(_) if self.dtw_weight != 0.0 => x[CHANNELS] = align[d],
                Some(_) => {}
            }
        }
        parts
    }

    /// The ranking of the live clips for a query: `(clip, score)` by score
    /// on the [`rank_key`] grid, ties by clip id.
    pub fn rank(&self, q: &ClipWords) -> Vec<(ClipId, f64)> {
        let s = self.scores(q);
        let mut r: Vec<(ClipId, f64)> = self.live_clips().into_iter().map(|c| (c, s[c as usize])).collect();
        r.sort_by(|a, b| rank_key(a.1).cmp(&rank_key(b.1)).then(a.0.cmp(&b.0)));
        r
    }

    /// The score of one pair from the definition (dense over the union of
    /// the two sides' words, with the index's N and N_w): what
    /// `motion_score` computes.
    pub fn pair_score(&self, q: &ClipWords, d: &ClipWords) -> f64 {
        let big_n = self.num_clips;
        let mut s = 0.0;
        for c in 0..CHANNELS {
            let a = self.weights[c];
            if a == 0.0 {
                continue;
            }
            let ch = &self.channels[c];
            // Both sides' words are ascending by key: one merge over the
            // union, in key order (the sums in the order a dense map over
            // the sorted union gives them).
            let weigh = |v: &[(u64, f64)]| -> (Vec<f64>, f64) {
                let mut norm = 0.0;
                let x: Vec<f64> = v
                    .iter()
                    .map(|&(k, n)| {
                        let x = n * idf(big_n, ch.node_clips(k));
                        norm += x;
                        x
                    })
                    .collect();
                (x, norm)
            };
            let (qk, dk) = (&q.channels[c], &d.channels[c]);
            let (qv, qn) = weigh(qk);
            let (dv, dn) = weigh(dk);
            let part = |v: f64, norm: f64| if norm > 0.0 { v / norm } else { 0.0 };
            let (mut i, mut j) = (0, 0);
            let mut sc = 0.0;
            while i < qk.len() || j < dk.len() {
                let (x, y) = match (qk.get(i), dk.get(j)) {
                    (Some(a), Some(b)) if a.0 == b.0 => {
                        i += 1;
                        j += 1;
                        (part(qv[i - 1], qn), part(dv[j - 1], dn))
                    }
                    (Some(a), b) if b.is_none_or(|b| a.0 < b.0) => {
                        i += 1;
                        (part(qv[i - 1], qn), 0.0)
                    }
                    _ => {
                        j += 1;
                        (0.0, part(dv[j - 1], dn))
                    }
                };
                sc += (x - y).abs();
            }
            s += a * sc;
        }
        if self.dtw_weight != 0.0 {
            s += self.dtw_weight * dtw(&q.sequence, &d.sequence);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scoring::{node_counts, FastScorer, MemIndex};
    use crate::segment::units;
    use crate::vocabtree::{Sampling, TreeParams};

    /// Random-walk clips over a few base poses, with cue codes.
    fn corpus(n: usize, seed: u64) -> Vec<(Vec<Pose>, Vec<u8>)> {
        let mut s = seed;
        let mut next = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            s >> 33
        };
        (0..n)
            .map(|i| {
                let base = [0x3u64, 0xf0, 0xf00, 0x1_0000_0001][i % 4];
                let len = 40 + (next() % 40) as usize;
                let mut bits = base;
                let mut poses = Vec::new();
                let mut cues = Vec::new();
                for _ in 0..len {
                    if next() % 3 == 0 {
                        bits ^= 1 << (next() % 39);
                    }
                    poses.push(Pose::from_bits_truncate(bits));
                    cues.push((next() % 3) as u8);
                }
                (poses, cues)
            })
            .collect()
    }

    fn tree_of(c: &[(Vec<Pose>, Vec<u8>)]) -> VocabTree {
        VocabTree::build_from_clips(
            c.iter().map(|x| x.0.as_slice()),
            &Sampling::default(),
            &TreeParams::default(),
        )
    }

    fn index(tree: &VocabTree, c: &[(Vec<Pose>, Vec<u8>)], p: &EnhancedParams) -> EnhancedIndex {
        let mut ix = EnhancedIndex::new(p);
        for (poses, cues) in c {
            ix.insert(clip_words(tree, poses, cues, p));
        }
        ix.refresh();
        ix
    }

    fn variants() -> Vec<EnhancedParams> {
        let mut v = vec![EnhancedParams::default(), EnhancedParams::thesis()];
        for tf in [Tf::Raw, Tf::Log] {
            v.push(EnhancedParams {
                weights: [0.5, 2.0, 0.7, 1.3],
                tf,
                ngram_depth: 1,
                ngram_order: 3,
                cue_depth: 0,
                phase_depth: 9,
                phase_bins: 5,
                dtw_weight: 0.5,
                dtw_len: 16,
            });
        }
        v.push(EnhancedParams {
            weights: [0.0, 1.0, 0.0, 0.0],
            ngram_depth: 9,
            ..EnhancedParams::default()
        });
        v
    }

    #[test]
    fn a_clip_scores_zero_against_itself() {
        let c = corpus(24, 1);
        let tree = tree_of(&c);
        for p in variants() {
            let ix = index(&tree, &c, &p);
            for d in ix.live_clips() {
                let w = ix.clip_words(d).unwrap();
                let s = ix.scores(w)[d as usize];
                assert!(s.abs() < 1e-9, "{p:?}: clip {d} scores {s} against itself");
                assert!(ix.pair_score(w, w).abs() < 1e-12);
                // and it ranks first (ties by id can put an identical clip first only with a lower id)
                assert_eq!(rank_key(ix.rank(w)[0].1), rank_key(s));
            }
        }
    }

    #[test]
    fn ranked_scores_equal_the_pairwise_definition() {
        let c = corpus(30, 2);
        let tree = tree_of(&c);
        for p in variants() {
            let mut ix = index(&tree, &c, &p);
            // a deletion and a late insert change N and N_w
            assert!(ix.remove(3));
            assert!(!ix.remove(3));
            let extra = corpus(3, 9);
            for (poses, cues) in &extra {
                ix.insert(clip_words(&tree, poses, cues, &p));
            }
            ix.refresh();
            let mut checked = 0;
            for (poses, cues) in c.iter().step_by(4).chain(extra.iter()) {
                let q = clip_words(&tree, poses, cues, &p);
                let ranked = ix.rank(&q);
                assert_eq!(ranked.len(), ix.num_clips() as usize);
                for (d, s) in ranked {
                    let want = ix.pair_score(&q, ix.clip_words(d).unwrap());
                    assert!((s - want).abs() < 1e-9, "{p:?}: clip {d}: ranked {s}, pairwise {want}");
                    checked += 1;
                }
            }
            assert!(checked > 200);
            // scores differ between clips: the test can fail
            let q = ix.clip_words(0).unwrap().clone();
            let s = ix.scores(&q);
            assert!(s.iter().filter(|x| x.is_finite()).any(|&x| x > 0.1));
        }
    }

    /// The old floating-point DTW, as a reference.
    fn dtw_reference(a: &[Pose], b: &[Pose]) -> f64 {
        if a.is_empty() || b.is_empty() {
            return if a.len() == b.len() { 0.0 } else { 1.0 };
        }
        let (n, m) = (a.len(), b.len());
        let mut d = vec![vec![f64::INFINITY; m + 1]; n + 1];
        d[0][0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                let c = a[i - 1].hamming(b[j - 1]) as f64;
                d[i][j] = c + d[i - 1][j - 1].min(d[i - 1][j]).min(d[i][j - 1]);
            }
        }
        d[n][m] / (39.0 * (n + m) as f64)
    }

    #[test]
    fn dtw_is_the_textbook_recursion() {
        let c = corpus(12, 5);
        for x in &c {
            for y in &c {
                for (a, b) in [(&x.0[..], &y.0[..]), (&x.0[..7], &y.0[..]), (&x.0[..], &y.0[..1])] {
                    assert_eq!(dtw(a, b), dtw_reference(a, b));
                }
            }
            assert_eq!(dtw(&x.0, &x.0), 0.0);
        }
        let long: Vec<Pose> = c.iter().flat_map(|x| x.0.clone()).take(100).collect();
        assert_eq!(dtw(&long, &c[0].0), dtw_reference(&long, &c[0].0));
        assert_eq!(dtw(&c[0].0, &long), dtw_reference(&c[0].0, &long));
        assert_eq!(dtw(&[], &[]), 0.0);
        assert_eq!(dtw(&[], &c[0].0), 1.0);
    }

    #[test]
    fn lanes_align_as_the_scalar_dtw() {
        let c = corpus(40, 8);
        for m in [1usize, 5, 16, 40] {
            let seqs: Vec<Vec<Pose>> = c.iter().map(|x| resample(&x.0, m)).collect();
            for group in seqs.chunks_exact(LANES) {
                let bits: Vec<[u64; LANES]> = (0..m).map(|j| std::array::from_fn(|l| group[l][j].bits())).collect();
                for q in c.iter().step_by(7) {
                    for qn in [1usize, 3, 16, 40] {
                        let qs = resample(&q.0, qn);
                        let cost = dtw_cost_lanes(&qs, &bits);
                        for l in 0..LANES {
                            let want = dtw(&qs, &group[l]);
                            assert_eq!(cost[l] as f64 / (39.0 * (qs.len() + m) as f64), want);
                        }
                    }
                }
            }
        }
        // and through the index, with clips of mixed lengths (batched and not)
        let p = EnhancedParams {
            dtw_weight: 1.0,
            dtw_len: 50,
            ..EnhancedParams::default()
        };
        let ix = index(&tree_of(&c), &c, &p);
        assert!(!ix.batches.is_empty() && !ix.unbatched.is_empty());
        for d in ix.live_clips() {
            let q = &ix.clip_words(d).unwrap().sequence;
            let a = ix.alignments(q);
            for e in ix.live_clips() {
                assert_eq!(a[e as usize], dtw(q, &ix.clip_words(e).unwrap().sequence));
            }
        }
    }

    #[test]
    fn reweighted_parts_are_the_scores_of_an_index_with_those_weights() {
        let c = corpus(26, 6);
        let tree = tree_of(&c);
        let all = EnhancedParams {
            weights: [1.0; CHANNELS],
            dtw_weight: 1.0,
            ..EnhancedParams::default()
        };
        let mut ix_all = index(&tree, &c, &all);
        assert!(ix_all.remove(5));
        ix_all.refresh();
        let choices: [([f64; CHANNELS], f64); 5] = [
            ([1.0, 0.0, 0.0, 0.0], 0.0),
            ([1.0, 0.0, 2.0, 0.5], 0.0),
            ([0.0, 0.5, 8.0, 0.0], 20.0),
            ([1.0, 1.0, 1.0, 1.0], 5.0),
            ([0.0, 0.0, 0.0, 0.0], 40.0),
        ];
        for (w, b) in choices {
            let p = EnhancedParams {
                weights: w,
                dtw_weight: b,
                ..EnhancedParams::default()
            };
            let mut ix = index(&tree, &c, &p);
            assert!(ix.remove(5));
            ix.refresh();
            ix_all.set_weights(w, b);
            for (poses, cues) in c.iter().step_by(3) {
                let q_all = clip_words(&tree, poses, cues, &all);
                let q = clip_words(&tree, poses, cues, &p);
                let parts = ix_all.score_parts(&q_all);
                let want = ix.scores(&q);
                let reweighted = ix_all.scores(&q);
                for d in 0..want.len() {
                    let from_parts = combine(&w, b, &parts[d]);
                    if want[d].is_infinite() {
                        assert!(d == 5 && reweighted[d].is_infinite());
                        continue;
                    }
                    // bit for bit: each channel depends on its own words only
                    assert_eq!(from_parts, want[d], "{w:?} {b}: slot {d}");
                    assert_eq!(reweighted[d], want[d], "{w:?} {b}: slot {d}");
                    let pair = ix.pair_score(&q, ix.clip_words(d as ClipId).unwrap());
                    assert!((pair - want[d]).abs() < 1e-9);
                }
                assert_eq!(ix.rank(&q), ix_all.rank(&q));
            }
        }
    }

    #[test]
    fn nodes_channel_alone_is_the_thesis_score() {
        let c = corpus(20, 3);
        let tree = tree_of(&c);
        let p = EnhancedParams::thesis();
        let ix = index(&tree, &c, &p);
        let mut mem = MemIndex::new(tree.nodes.len());
        for (poses, _) in &c {
            mem.insert(node_counts(&tree, &units(poses, false)));
        }
        mem.refresh();
        let live = mem.live_clips();
        let mut fs = FastScorer::new();
        for (poses, cues) in &c {
            let want = fs.rank(&mem, &node_counts(&tree, &units(poses, false)), &live);
            let got = ix.rank(&clip_words(&tree, poses, cues, &p));
            assert_eq!(want.len(), got.len());
            for (a, b) in want.iter().zip(&got) {
                assert_eq!(a.0, b.0);
                assert!((a.1 - b.1).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn cue_and_order_words_separate_clips_the_nodes_cannot() {
        // Same multiset of poses, different order and different cues.
        let a: Vec<u64> = [0x1u64, 0x1, 0x2, 0x2, 0x4, 0x4].repeat(5);
        let b: Vec<u64> = [0x4u64, 0x4, 0x2, 0x2, 0x1, 0x1].repeat(5);
        let pa: Vec<Pose> = a.iter().map(|&x| Pose::from_bits_truncate(x << 20 | 0x3ff)).collect();
        let pb: Vec<Pose> = b.iter().map(|&x| Pose::from_bits_truncate(x << 20 | 0x3ff)).collect();
        let mut c = corpus(12, 4);
        c.push((pa.clone(), vec![3; pa.len()]));
        c.push((pb.clone(), vec![9; pb.len()]));
        let tree = tree_of(&c);
        let thesis = index(&tree, &c, &EnhancedParams::thesis());
        let qa = clip_words(&tree, &pa, &[3; 30], &EnhancedParams::thesis());
        let qb = clip_words(&tree, &pb, &[9; 30], &EnhancedParams::thesis());
        assert!(thesis.pair_score(&qa, &qb).abs() < 1e-12);
        let p = EnhancedParams {
            ngram_depth: 20,
            cue_depth: 0,
            ..EnhancedParams::default()
        };
        let ix = index(&tree, &c, &p);
        let qa = clip_words(&tree, &pa, &[3; 30], &p);
        let qb = clip_words(&tree, &pb, &[9; 30], &p);
        assert!(ix.pair_score(&qa, &qb) > 1.0);
    }
}
