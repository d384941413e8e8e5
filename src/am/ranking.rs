//! Ranking the clips of an index against a query: what `motion_similar`
//! ([`super::search`]) and the ordered index scan ([`super::scan`]) share.
//!
//! A [`Ranking`] hands out the clips best first, as many at a time as its
//! caller asks. While it has handed out few, it takes the best by the
//! core's exact pruning (`index::topk`: only the clips the posting lists
//! of the query's most selective nodes reach are scored, until no other
//! clip can enter); when that does not apply (see `topk`) or the caller
//! wants a large share of the index, every clip present is scored by the
//! core's `FastScorer` ([`Candidates`]) and the best are taken in growing
//! batches by a partial selection that sorts only what it takes. Both give
//! the same ranking, bit for bit: the pruned one is a prefix of the full
//! one, so a ranking can switch between them without skipping or
//! repeating a clip.

use std::rc::Rc;

use pgmotion_core::index::topk::{top_k, ClipSource};
use pgmotion_core::index::HeapTid;
use pgmotion_core::scoring::{rank_key, FastScorer, PostingSource};
use pgmotion_core::Pose as CorePose;
use pgrx::pg_sys;

use super::reader::Contents;

/// The poses of the query argument, checked.
pub fn query_poses(query: pgrx::prelude::Array<crate::pose::Pose>, caller: &str) -> Vec<CorePose> {
    let poses = crate::pose::array_poses(query, caller);
    if poses.is_empty() {
        crate::pose::raise(
            pgrx::PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: the query clip has no poses"),
        );
    }
    poses
}

/// One ranked clip: ordered by score on the core's 1e-12 grid, then clip
/// key, then heap TID.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct RankedClip {
    pub grid: i64,
    pub key: i64,
    pub tid: HeapTid,
    pub score_bits: u64,
}

impl RankedClip {
    /// The score as returned: a clip's score against itself is 0 up to
    /// rounding; others lie in [0, 2].
    pub fn score(&self) -> f64 {
        returned_score(f64::from_bits(self.score_bits))
    }
}

/// A score as returned (see [`RankedClip::score`]).
pub fn returned_score(score: f64) -> f64 {
    if score.abs() < 1e-12 {
        0.0
    } else {
        score.clamp(0.0, 2.0)
    }
}

/// Every clip of an index scored against a query, not yet ordered; the
/// clips before `taken` have been handed out, best first.
pub struct Candidates {
    pub clips: Vec<RankedClip>,
    taken: usize,
}

impl Candidates {
    /// Scores every clip of `contents` against the query's (node, n_i).
    pub fn score_counts(contents: &Contents, q: &[(u32, u64)]) -> Candidates {
        let r = FastScorer::new().query(&contents.postings, q);
        let mut touched = r.touched.iter().peekable();
        let mut clips: Vec<RankedClip> = Vec::with_capacity(contents.clips.len());
        for (d, c) in contents.clips.iter().enumerate() {
            if d % 65536 == 0 {
                // SAFETY: called from a backend, outside any critical section.
                pg_sys::check_for_interrupts!();
            }
            let s = match touched.peek() {
                Some(&&(e, s)) if e as usize == d => {
                    touched.next();
                    s
                }
                _ => r.untouched_score(contents.postings.clip_norm(d as u32)),
            };
            clips.push(RankedClip {
                grid: rank_key(s),
                key: c.key,
                tid: c.tid,
                score_bits: s.to_bits(),
            });
        }
        Candidates { clips, taken: 0 }
    }

    /// Every clip of `contents`, unscored (a scan without a query): all
    /// rank equal, handed out by key.
    pub fn unscored(contents: &Contents) -> Candidates {
        let clips = contents
            .clips
            .iter()
            .map(|c| RankedClip {
                grid: 0,
                key: c.key,
                tid: c.tid,
                score_bits: 0,
            })
            .collect();
        Candidates { clips, taken: 0 }
    }

    /// Clips not yet handed out.
    pub fn remaining(&self) -> usize {
        self.clips.len() - self.taken
    }

    /// The next best `n` clips (fewer at the end), in rank order: a partial
    /// selection among those not handed out yet, then a sort of the `n`
    /// only. Returns their range in `self.clips`.
    pub fn take_best(&mut self, n: usize) -> std::ops::Range<usize> {
        let tail = &mut self.clips[self.taken..];
        let n = n.min(tail.len());
        if n > 0 && n < tail.len() {
            tail.select_nth_unstable(n - 1);
        }
        tail[..n].sort_unstable();
        let r = self.taken..self.taken + n;
        self.taken += n;
        r
    }
}

/// The index's posting source as the pruned search reads it: leaf lists of
/// the generation and the pending clips, each clip's node counts, ties by
/// (key, TID) as [`RankedClip`] orders them.
struct PrunedSource<'a>(&'a Contents);

impl ClipSource for PrunedSource<'_> {
    fn num_clips(&self) -> u64 {
        self.0.postings.num_clips()
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.0.postings.node_clips(node)
    }
    fn clip_slots(&self) -> usize {
        self.0.postings.clip_slots()
    }
    fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
        self.0.postings.for_each_posting(leaf, |c, _| f(c));
    }
    fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
        out.clear();
        out.extend_from_slice(self.0.postings.counts(clip));
        let c = &self.0.clips[clip as usize];
        (c.key, c.tid.number())
    }
}

/// The share of the index beyond which a ranking scores every clip rather
/// than prune: when a caller has asked for more than 1/8 of the clips.
const PRUNED_SHARE: usize = 8;

/// The clips of an index in rank order, handed out on demand (see the
/// module documentation).
pub struct Ranking {
    contents: Rc<Contents>,
    /// The query's (node, n_i); `None` for a ranking without a query.
    query: Option<Vec<(u32, u64)>>,
    /// The best clips by pruning, in rank order, and how many were asked.
    pruned: Vec<RankedClip>,
    /// Every clip, once pruning stopped serving.
    full: Option<Candidates>,
    /// Clips handed out so far.
    handed: usize,
    /// Clips scored in all (for the log).
    pub scored: usize,
}

impl Ranking {
    /// A ranking of the clips of `contents` against the query's poses
    /// (every clip, unscored and in key order, for `None`).
    pub fn new(contents: Rc<Contents>, query: Option<&[CorePose]>) -> Ranking {
        let query = query.map(|q| contents.query_counts(q));
        Ranking {
            contents,
            query,
            pruned: Vec::new(),
            full: None,
            handed: 0,
            scored: 0,
        }
    }

    /// The next best `n` clips (fewer at the end), best first.
    pub fn next(&mut self, n: usize) -> Vec<RankedClip> {
        let want = self.handed.saturating_add(n);
        if self.full.is_none() && want > self.pruned.len() {
            if let Some(q) = self
                .query
                .as_ref()
                .filter(|_| want.saturating_mul(PRUNED_SHARE) <= self.contents.clips.len())
            {
                // Twice what was asked before, so that a scan asking in
                // growing batches prunes a few times, not once per batch.
                let k = want.max(self.pruned.len() * 2);
                let mut src = PrunedSource(&self.contents);
                let found = top_k(&mut src, &self.contents.tree, q, k, &[], || {
                    // SAFETY: called from a backend, outside any critical section.
                    pg_sys::check_for_interrupts!();
                });
                if let Some((found, stats)) = found {
                    self.scored += stats.evaluated;
                    self.pruned = found
                        .iter()
                        .map(|f| {
                            let c = &self.contents.clips[f.clip as usize];
                            RankedClip {
                                grid: f.grid,
                                key: c.key,
                                tid: c.tid,
                                score_bits: f.score_bits,
                            }
                        })
                        .collect();
                }
            }
        }
        if self.full.is_none() && want > self.pruned.len() {
            // Every clip, from where the pruned ranking left off (the same
            // order: its first `handed` are the ones handed out).
            let mut full = match self.query.as_deref() {
                Some(q) => Candidates::score_counts(&self.contents, q),
                None => Candidates::unscored(&self.contents),
            };
            self.scored += full.clips.len();
            full.take_best(self.handed);
            self.full = Some(full);
        }
        let out = match &mut self.full {
            Some(full) => {
                let r = full.take_best(n);
                full.clips[r].to_vec()
            }
            None => self.pruned[self.handed..want].to_vec(),
        };
        self.handed += out.len();
        out
    }

    /// The index as read.
    pub fn contents(&self) -> &Contents {
        &self.contents
    }
}
