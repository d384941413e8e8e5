//! Ranking the clips of an index against a query: what `motion_similar`
//! ([`super::search`]) and the ordered index scan ([`super::scan`]) share.
//!
//! A [`Ranking`] hands out the clips best first, as many at a time as its
//! caller asks. While it has handed out few (at most 1/8 of the clips), it
//! takes the best by the core's exact pruning (`index::topk`: only the
//! clips the posting lists of the query's most selective leaves reach are
//! scored, until no other clip can enter):
//!
//! * over the index as this backend already holds it, read whole, when it
//!   holds it and nothing changed ([`super::reader::cached_contents`]);
//! * otherwise in place ([`super::view::best`]: posting pages and single
//!   clip records read from shared buffers, nothing decoded into the
//!   backend but the tree), as long as pruning evaluates at most 1/4 of
//!   the clips ([`pruned_budget`]);
//! * otherwise over the index read whole (and then held by the backend,
//!   so that the next searches take the first way).
//!
//! When pruning does not apply (see `topk`) or the caller wants a large
//! share of the index, every clip present is scored by the core's
//! `FastScorer` ([`Candidates`]) and the best are taken in growing batches
//! by a partial selection that sorts only what it takes. All give the
//! same ranking, bit for bit, so a ranking can switch between them; a
//! clip is never handed out twice (by TID), even when the index changed
//! between two switches.

use std::rc::Rc;

use pgmotion_core::index::topk::{top_k, Budget, ClipSource};
use pgmotion_core::index::HeapTid;
use pgmotion_core::scoring::{rank_key, FastScorer, PostingSource};
use pgmotion_core::Pose as CorePose;
use pgrx::pg_sys;

use super::reader::Contents;

/// A query clip: its poses and, when every pose carries one, their motion
/// cues (which only the `enhanced` scoring reads).
#[derive(Clone, Debug, PartialEq)]
pub struct QueryClip {
    pub poses: Vec<CorePose>,
    pub cues: Vec<u8>,
}

/// The query argument, checked (as [`query_poses`]), with its cues.
pub fn query_clip(query: pgrx::prelude::Array<crate::pose::Pose>, caller: &str) -> QueryClip {
    let (poses, cues) = crate::pose::array_poses_and_cues(query, caller);
    if poses.is_empty() {
        no_poses(caller);
    }
    QueryClip { poses, cues }
}

fn no_poses(caller: &str) -> ! {
    crate::pose::raise(
        pgrx::PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
        format!("{caller}: the query clip has no poses"),
    );
}

/// The poses of the query argument, checked.
pub fn query_poses(query: pgrx::prelude::Array<crate::pose::Pose>, caller: &str) -> Vec<CorePose> {
    let poses = crate::pose::array_poses(query, caller);
    if poses.is_empty() {
        no_poses(caller);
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

/// An `enhanced` score as returned: 0 up to rounding for a clip against
/// itself, never negative; its upper bound is 2 Σ α + β, not 2.
pub fn returned_enhanced_score(score: f64) -> f64 {
    if score.abs() < 1e-12 {
        0.0
    } else {
        score.max(0.0)
    }
}

/// Every clip of an index scored against a query, not yet ordered; the
/// clips before `taken` have been handed out, best first.
pub struct Candidates {
    pub clips: Vec<RankedClip>,
    taken: usize,
}

impl Candidates {
    /// Clips already scored, in any order.
    pub fn new(clips: Vec<RankedClip>) -> Candidates {
        Candidates { clips, taken: 0 }
    }

    /// Scores every clip of `contents` against the query's (node, n_i).
    pub fn score_counts(contents: &Contents, q: &[(u32, u64)]) -> Candidates {
        Candidates::score_source(contents, &contents.postings, q)
    }

    /// Every clip of `contents` scored against the query's node counts
    /// over a source of its postings (its own, or them under other
    /// statistics).
    pub fn score_source<S: pgmotion_core::scoring::PostingSource>(
        contents: &Contents,
        src: &S,
        q: &[(u32, u64)],
    ) -> Candidates {
        let r = FastScorer::new().query(src, q);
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
                _ => r.untouched_score(src.clip_norm(d as u32)),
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
    fn leaf_of_every_clip(&self, tree: &pgmotion_core::vocabtree::VocabTree) -> Option<bool> {
        std::ptr::eq(tree, &*self.0.tree).then(|| {
            *self
                .0
                .every_clip_leaf
                .get_or_init(|| pgmotion_core::index::topk::leaf_of_every_clip(self, tree))
        })
    }
    fn weights(&self) -> Option<Rc<Vec<f64>>> {
        let nodes = self.0.tree.nodes.len();
        Some(
            self.0
                .weights
                .get_or_init(|| Rc::new(pgmotion_core::index::topk::node_weights(self, nodes)))
                .clone(),
        )
    }
}

/// The index read whole, as [`PrunedSource`], but under statistics given:
/// N and N_i (and so the weights and every clip's norm) are theirs.
struct StatisticsSource<'a> {
    contents: &'a Contents,
    statistics: &'a pgmotion_core::index::statistics::Statistics,
    weights: Rc<Vec<f64>>,
}

impl ClipSource for StatisticsSource<'_> {
    fn num_clips(&self) -> u64 {
        self.statistics.clips
    }
    fn node_clips(&self, node: u32) -> u64 {
        self.statistics.node_clips[node as usize]
    }
    fn clip_slots(&self) -> usize {
        self.contents.postings.clip_slots()
    }
    fn for_each_leaf_clip(&mut self, leaf: u32, f: &mut dyn FnMut(u32)) {
        PrunedSource(self.contents).for_each_leaf_clip(leaf, f)
    }
    fn clip(&mut self, clip: u32, out: &mut Vec<(u32, u64)>) -> (i64, u64) {
        PrunedSource(self.contents).clip(clip, out)
    }
    fn weights(&self) -> Option<Rc<Vec<f64>>> {
        Some(self.weights.clone())
    }
}

/// Whether statistics count at least an index's own clips (`clips`, and
/// `own(i)` at node i), everywhere (as a sum over indexes including it
/// does): then every clip of the index has a positive norm under them
/// where it has under its own, which the pruning bound needs. Other
/// statistics score every clip.
pub fn covers(s: &pgmotion_core::index::statistics::Statistics, clips: u64, own: impl Fn(u32) -> u64) -> bool {
    s.clips >= clips && (0..s.node_clips.len() as u32).all(|i| (own(i)..=s.clips).contains(&s.node_clips[i as usize]))
}

/// w_i = ln(N/N_i) under statistics (ln(U/U_i) under unit counts).
pub fn given_weights(s: &pgmotion_core::index::statistics::Statistics) -> Vec<f64> {
    pgmotion_core::scoring::idf_weights(s.clips, s.node_clips.len(), |i| s.node_clips[i as usize])
}

/// A ranking prunes only while its caller has asked for at most 1/8 of
/// the clips.
pub const PRUNED_SHARE: usize = 8;

/// Over the index held in memory, a pruned search gives up once it has
/// scored node counts as many as this share of what scoring every clip
/// reads (the postings of the query's weighted nodes, plus one per clip).
/// Measured on the bench's data at 1 M and 10 M frames (bench/results/
/// PROFILE.md), a count costs 6-10 ns (up to 23 with few counts) and a
/// posting 4-10 ns, so a search that gives up has cost about a tenth of
/// scoring every clip; and pruning beats scoring every clip only below
/// about 0.6 counts a posting, which at 1 M frames no query of the bench
/// reached (each gave up only after 64 clips, as much again as scoring
/// every clip took).
pub const IN_MEMORY_SHARE: f64 = 1.0 / 16.0;

/// What a pruned search of an index of `n` clips may do before it gives
/// up: in place evaluate 1/4 of the clips (an evaluation in place costs
/// about 17 µs, reading the index whole about 27 µs a clip at 10 M
/// frames, so even a search that gives up at 1/4 costs less than reading
/// whole would have); over the index held in memory 1/64 of them (where
/// scoring every clip by its postings costs about what evaluating 1/10 of
/// them one by one does), and score no more node counts than
/// [`IN_MEMORY_SHARE`] of the postings scoring every clip reads; at least
/// 32 clips.
pub fn pruned_budget(n: u64, in_place: bool) -> Budget {
    let evaluations = ((n / if in_place { 4 } else { 64 }) as usize).max(32);
    Budget {
        evaluations,
        share_of_postings: (!in_place).then_some(IN_MEMORY_SHARE),
    }
}

/// A query's (node, count) list under a tree, shared.
type QueryCounts = Rc<Vec<(u32, u64)>>;

/// The clips of an index in rank order, handed out on demand (see the
/// module documentation).
pub struct Ranking {
    index: pg_sys::Relation,
    /// The query; `None` for a ranking without a query.
    query: Option<QueryClip>,
    /// The index's `enhanced` scoring parameters (`None`: the thesis's).
    enhanced: Option<pgmotion_core::enhanced::EnhancedParams>,
    /// Statistics to score with instead of the index's own
    /// ([`super::statistics`]).
    statistics: Option<pgmotion_core::index::statistics::Statistics>,
    /// The index read whole, once a ranking needs it.
    contents: Option<Rc<Contents>>,
    /// The query's node counts under the tree of the index read whole
    /// (what pruning over it and scoring every clip both descend).
    counts: Option<(Rc<Contents>, QueryCounts)>,
    /// The best clips by pruning, in rank order, and the next to hand out.
    pruned: Vec<RankedClip>,
    pruned_next: usize,
    /// Every clip, once pruning stopped serving.
    full: Option<Candidates>,
    /// The clips handed out, by TID: a ranking that switches sources (to
    /// more pruned clips, or to every clip) after the index changed never
    /// hands a clip out twice.
    handed: std::collections::HashSet<HeapTid>,
    /// Clips scored in all, and by which path (for the log).
    pub scored: usize,
    pub path: &'static str,
}

impl Ranking {
    /// A ranking of the clips of the index against the query's poses
    /// (every clip, unscored and in key order, for `None`).
    ///
    /// # Safety
    /// `index` must be an open vocabtree index relation, open as long as
    /// the ranking is used.
    pub unsafe fn new(index: pg_sys::Relation, query: Option<&QueryClip>) -> Ranking {
        Ranking {
            index,
            query: query.cloned(),
            enhanced: super::options::enhanced(index),
            statistics: None,
            contents: None,
            counts: None,
            pruned: Vec::new(),
            pruned_next: 0,
            full: None,
            handed: std::collections::HashSet::new(),
            scored: 0,
            path: "none",
        }
    }

    /// Scores with these statistics (checked against the index's tree)
    /// instead of the index's own; the thesis's score only.
    ///
    /// # Safety
    /// As [`Ranking::new`].
    pub unsafe fn with_statistics(mut self, s: pgmotion_core::index::statistics::Statistics, what: &str) -> Ranking {
        if self.enhanced.is_some() {
            crate::pose::raise(
                pgrx::PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
                format!("{what}: statistics => applies to the thesis's scoring, not to an index WITH (scoring = 'enhanced')"),
            );
        }
        // The tree as the in-place view reads it (the index is not read
        // whole for this: a search with statistics may prune in place).
        let st = super::view::IndexStatistics::of(self.index);
        super::statistics::check_tree(self.index, st.tree(), &s, what);
        self.statistics = Some(s);
        self
    }

    /// The index read whole (from the backend's cache when unchanged).
    pub fn contents(&mut self) -> Rc<Contents> {
        // SAFETY: the index is open (see `new`).
        self.contents
            .get_or_insert_with(|| unsafe { super::reader::read_contents(self.index) })
            .clone()
    }

    /// The query's node counts under the tree of `contents`, descended
    /// once per ranking and index state (`cache` is the ranking's
    /// `counts`).
    fn query_counts(
        cache: &mut Option<(Rc<Contents>, QueryCounts)>,
        contents: &Rc<Contents>,
        query: &[CorePose],
    ) -> QueryCounts {
        match cache {
            Some((c, q)) if Rc::ptr_eq(c, contents) => q.clone(),
            _ => {
                let q = Rc::new(contents.query_counts(query));
                *cache = Some((contents.clone(), q.clone()));
                q
            }
        }
    }

    /// The best `k` by pruning: in place first ([`super::view::best`]),
    /// else over the index read whole.
    fn prune(&mut self, k: usize) -> Option<Vec<RankedClip>> {
        if self.enhanced.is_some() {
            return None;
        }
        let query = self.query.take()?;
        // Statistics given: N and N_i (so the weights and the norms) are
        // theirs, in place as over the index read whole.
        let given = self.statistics.take();
        let found = self.prune_with(k, &query.poses, given.as_ref());
        self.statistics = given;
        self.query = Some(query);
        found
    }

    fn prune_with(
        &mut self,
        k: usize,
        query: &[CorePose],
        given: Option<&pgmotion_core::index::statistics::Statistics>,
    ) -> Option<Vec<RankedClip>> {
        if self.contents.is_none() {
            // SAFETY: the index is open (see `new`).
            self.contents = unsafe { super::reader::cached_contents(self.index) };
        }
        if self.contents.is_none() {
            // SAFETY: the index is open (see `new`).
            if let Some((found, stats)) = unsafe { super::view::best(self.index, query, k, PRUNED_SHARE, given) } {
                self.scored += stats.evaluated;
                self.path = if given.is_some() {
                    "pruned, in place, statistics given"
                } else {
                    "pruned, in place"
                };
                return Some(found);
            }
        }
        let contents = self.contents();
        if k.saturating_mul(PRUNED_SHARE) > contents.clips.len() {
            return None;
        }
        let found = match given {
            None => {
                let q = Self::query_counts(&mut self.counts, &contents, query);
                self.prune_over(&mut PrunedSource(&contents), &contents, &q, k)
            }
            Some(s) => {
                let p = &contents.postings;
                if !covers(s, p.num_clips(), |i| p.node_clips(i)) {
                    return None;
                }
                let q = Self::query_counts(&mut self.counts, &contents, query);
                let mut src = StatisticsSource {
                    contents: &contents,
                    statistics: s,
                    weights: Rc::new(given_weights(s)),
                };
                self.prune_over(&mut src, &contents, &q, k)
            }
        };
        if found.is_some() {
            self.path = if given.is_some() {
                "pruned, index read whole, statistics given"
            } else {
                "pruned, index read whole"
            };
        }
        found
    }

    /// The best `k` by pruning over `src`, a source of `contents`, for
    /// the query's node counts `q` under its tree.
    fn prune_over<S: ClipSource>(
        &mut self,
        src: &mut S,
        contents: &Contents,
        q: &[(u32, u64)],
        k: usize,
    ) -> Option<Vec<RankedClip>> {
        let budget = pruned_budget(contents.clips.len() as u64, false);
        let (found, stats) = top_k(src, &contents.tree, q, k, &[], budget, || {
            // SAFETY: called from a backend, outside any critical section.
            pg_sys::check_for_interrupts!();
        })?;
        self.scored += stats.evaluated;
        Some(
            found
                .iter()
                .map(|f| {
                    let c = &contents.clips[f.clip as usize];
                    RankedClip {
                        grid: f.grid,
                        key: c.key,
                        tid: c.tid,
                        score_bits: f.score_bits,
                    }
                })
                .collect(),
        )
    }

    /// A handed-out clip's score as returned.
    pub fn score_of(&self, c: &RankedClip) -> f64 {
        if self.enhanced.is_some() {
            returned_enhanced_score(f64::from_bits(c.score_bits))
        } else {
            c.score()
        }
    }

    /// The next best `n` clips (fewer at the end), best first.
    pub fn next(&mut self, n: usize) -> Vec<RankedClip> {
        let mut out = Vec::new();
        while out.len() < n {
            if self.full.is_none() && self.pruned_next == self.pruned.len() {
                // More clips than pruned so far: at least twice as many, so
                // that a scan asking in growing batches prunes a few times.
                let want = (self.handed.len() + (n - out.len())).max(self.pruned.len() * 2);
                match self.prune(want).filter(|f| f.len() > self.handed.len()) {
                    Some(found) => {
                        self.pruned = found;
                        self.pruned_next = 0;
                    }
                    None => {
                        let contents = self.contents();
                        // The thesis's scoring: the counts pruning descended.
                        let counts = match (&self.query, &self.enhanced) {
                            (Some(q), None) => Some(Self::query_counts(&mut self.counts, &contents, &q.poses)),
                            _ => None,
                        };
                        let full = match (&self.query, &self.enhanced, &counts) {
                            (Some(_), None, Some(counts)) if self.statistics.is_some() => {
                                super::statistics::candidates(&contents, self.statistics.as_ref().unwrap(), counts)
                            }
                            (Some(q), Some(params), _) => {
                                // SAFETY: the index is open (see `new`).
                                let words = unsafe { super::enhanced::words(self.index, params) };
                                let frames = super::enhanced::project(q.poses.clone(), q.cues.clone(), &contents);
                                words.candidates(&words.query(&frames))
                            }
                            (Some(_), None, Some(counts)) => Candidates::score_counts(&contents, counts),
                            _ => Candidates::unscored(&contents),
                        };
                        self.scored += full.clips.len();
                        self.path = if self.query.is_some() && self.enhanced.is_some() {
                            "every clip scored (enhanced)"
                        } else if self.query.is_some() {
                            "every clip scored"
                        } else {
                            "unscored"
                        };
                        self.full = Some(full);
                    }
                }
            }
            match &mut self.full {
                Some(full) => {
                    let r = full.take_best(n - out.len());
                    if r.is_empty() {
                        break;
                    }
                    for c in &full.clips[r] {
                        if self.handed.insert(c.tid) {
                            out.push(*c);
                        }
                    }
                }
                None => {
                    while out.len() < n && self.pruned_next < self.pruned.len() {
                        let c = self.pruned[self.pruned_next];
                        self.pruned_next += 1;
                        if self.handed.insert(c.tid) {
                            out.push(c);
                        }
                    }
                }
            }
        }
        out
    }
}
