//! Ranking the clips of an index against a query: what `motion_similar`
//! ([`super::search`]) and the ordered index scan ([`super::scan`]) share.
//!
//! Every clip present is scored by the core's `FastScorer` (which touches
//! only the clips the query's nodes reach; the others score ‖q̂‖₁ + ‖d̂‖₁),
//! and the best are then taken in growing batches by a partial selection
//! that sorts only what it takes ([`Candidates::take_best`]).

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
    /// Scores every clip of `contents` against the query's poses.
    pub fn score(contents: &Contents, query: &[CorePose]) -> Candidates {
        let q = contents.query_counts(query);
        let r = FastScorer::new().query(&contents.postings, &q);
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
