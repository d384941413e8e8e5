//! The search functions `motion_similar` and `motion_score`.
//!
//! The query's `(node, n_i)` list is scored against the index as read by
//! [`super::reader`] by the core's `FastScorer`, which touches only the
//! nodes the query reaches. The result is exactly the core's score, with
//! the statistics of the clips present.
//!
//! # Visibility and privileges
//!
//! Results are verified against the heap in rank order, in growing batches,
//! with the query's snapshot (following HOT chains): rows rolled back,
//! deleted, or not yet visible never appear. The caller needs SELECT on the
//! table (or on its key and pose columns); with row-level security on, the
//! keys the caller may see are read through SQL, so policies apply.

use std::collections::HashSet;

use pgmotion_core::index::HeapTid;
use pgmotion_core::scoring::{rank_key, FastScorer, PostingSource};
use pgmotion_core::Pose as CorePose;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{open_target, rls_keys, sql_names, KeyFetcher, Target};
use super::meta::read_meta;
use super::reader::{read_contents, Interlock};
use crate::pose::{raise, Pose};

/// The poses of the query argument, checked.
fn query_poses(query: &Array<Pose>, caller: &str) -> Vec<CorePose> {
    let poses = crate::pose::array_poses(query, caller);
    if poses.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: the query clip has no poses"),
        );
    }
    poses
}

// ---------------------------------------------------------------------------
// motion_similar

/// One ranked clip: ordered by score on the core's 1e-12 grid, then clip
/// key, then heap TID.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct RankedClip {
    grid: i64,
    key: i64,
    tid: HeapTid,
    score_bits: u64,
}

/// Ranked clips, best first, verified against the heap table in batches
/// (PostgreSQL materialises a set-returning function in FROM, so every row
/// is verified; the visibility map makes that cheap, as for index-only
/// scans: a clip on an all-visible heap page is visible to every snapshot).
pub struct Ranked {
    /// The reader interlock while this search holds it (see [`rank`]).
    interlock: Interlock,
    heap_oid: pg_sys::Oid,
    pk_attnum: i16,
    pk_type: pg_sys::Oid,
    order: std::vec::IntoIter<RankedClip>,
    left: usize,
    batch: usize,
    ready: std::collections::VecDeque<(i64, f64)>,
    allowed: Option<HashSet<i64>>,
}

impl Iterator for Ranked {
    type Item = (i64, f64);
    fn next(&mut self) -> Option<(i64, f64)> {
        while self.ready.is_empty() && self.left > 0 {
            let n = self.batch.min(self.left);
            self.left -= n;
            self.batch = (self.batch * 4).min(65536);
            unsafe {
                let heap = pg_sys::relation_open(self.heap_oid, pg_sys::AccessShareLock as i32);
                let snapshot = pg_sys::GetActiveSnapshot();
                let mut vmbuf: pg_sys::Buffer = pg_sys::InvalidBuffer as pg_sys::Buffer;
                {
                    let mut f = KeyFetcher::new(heap, self.pk_attnum, self.pk_type);
                    for _ in 0..n {
                        let Some(c) = self.order.next() else { break };
                        if let Some(a) = &self.allowed {
                            if !a.contains(&c.key) {
                                continue;
                            }
                        }
                        // No shortcut without the interlock (on a standby).
                        let all_visible = self.interlock.held()
                            && pg_sys::visibilitymap_get_status(heap, c.tid.block, &mut vmbuf)
                                & pg_sys::VISIBILITYMAP_ALL_VISIBLE as u8
                                != 0;
                        if all_visible || f.key(c.tid, snapshot) == Some(c.key) {
                            let score = f64::from_bits(c.score_bits);
                            // A clip's score against itself is 0 up to rounding.
                            self.ready.push_back((
                                c.key,
                                if score.abs() < 1e-12 {
                                    0.0
                                } else {
                                    score.clamp(0.0, 2.0)
                                },
                            ));
                        }
                    }
                }
                if vmbuf != pg_sys::InvalidBuffer as pg_sys::Buffer {
                    pg_sys::ReleaseBuffer(vmbuf);
                }
                pg_sys::relation_close(heap, pg_sys::AccessShareLock as i32);
            }
        }
        if self.left == 0 {
            self.interlock.release();
        }
        self.ready.pop_front()
    }
}

/// Ranks every clip of the index against the query.
///
/// Reader interlock: a search trusts the visibility map for clips it read
/// from the index, so VACUUM must not mark a heap page all-visible (after
/// removing dead tuples whose entries it deleted) while a search that read
/// those entries is still verifying. Searches hold a share lock on the
/// metapage's page lock from before reading the index until the last clip is
/// verified; `ambulkdelete`, when it removed entries, waits for them with a
/// momentary exclusive lock before the heap's second pass can run.
///
/// On a standby there is no such interlock (replay takes no heavyweight
/// locks, and may replay a VACUUM and a later insert that reuses a TID while
/// a search verifies), so there every clip is fetched from the heap and its
/// key compared, and the visibility map is not used.
pub fn rank(t: &Target, query: &[CorePose]) -> Ranked {
    unsafe {
        let interlock = Interlock::take(t.index);
        let t0 = std::time::Instant::now();
        let contents = read_contents(t.index);
        let t1 = t0.elapsed();
        let q = contents.query_counts(query);
        // The fast scorer gives the clips the query's nodes reach; every other
        // clip scores ‖q̂‖₁ + ‖d̂‖₁ (2, or 1 for a zero vector on one side).
        let r = FastScorer::new().query(&contents.postings, &q);
        let mut scores: Vec<f64> = (0..contents.clips.len() as u32)
            .map(|d| r.untouched_score(contents.postings.clip_norm(d)))
            .collect();
        for &(d, s) in &r.touched {
            scores[d as usize] = s;
        }
        let t2 = t0.elapsed();
        let mut order: Vec<RankedClip> = contents
            .clips
            .iter()
            .zip(&scores)
            .map(|(c, &s)| RankedClip {
                grid: rank_key(s),
                key: c.key,
                tid: c.tid,
                score_bits: s.to_bits(),
            })
            .collect();
        order.sort_unstable();
        let meta = contents.meta;
        pgrx::debug1!(
            "motion_similar: index read in {:.3} ms, {} clips scored in {:.3} ms, ordered in {:.3} ms",
            t1.as_secs_f64() * 1e3,
            order.len(),
            (t2 - t1).as_secs_f64() * 1e3,
            (t0.elapsed() - t2).as_secs_f64() * 1e3
        );
        Ranked {
            interlock,
            heap_oid: (*t.heap).rd_id,
            pk_attnum: meta.pk_attnum,
            pk_type: pg_sys::Oid::from(meta.pk_type),
            left: order.len(),
            order: order.into_iter(),
            batch: 64,
            ready: Default::default(),
            allowed: rls_keys(t, meta.pk_attnum),
        }
    }
}

/// Clips ranked by similarity to the query clip's poses, best first
/// (ascending score, ties by clip id), from the given vocabtree index or
/// the database's only one.
#[pg_extern(stable, parallel_restricted, name = "motion_similar")]
fn motion_similar_poses(
    query: Option<Array<Pose>>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(query) = query else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the query clip is NULL",
        )
    };
    let poses = query_poses(&query, "motion_similar");
    let t = open_target(index.map(|r| r.oid()), "motion_similar");
    TableIterator::new(rank(&t, &poses))
}

/// The same, for the clip with this key in the index's table.
#[pg_extern(stable, parallel_restricted, name = "motion_similar")]
fn motion_similar_key(
    clip_key: Option<i64>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
) -> TableIterator<'static, (name!(clip_id, i64), name!(score, f64))> {
    let Some(key) = clip_key else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_similar: the clip key is NULL",
        )
    };
    let t = open_target(index.map(|r| r.oid()), "motion_similar");
    let poses = unsafe { clip_poses_by_key(&t, key, "motion_similar") };
    TableIterator::new(rank(&t, &poses))
}

/// The poses of the row with this key (read through SQL, so privileges and
/// row-level security apply).
unsafe fn clip_poses_by_key(t: &Target, key: i64, caller: &str) -> Vec<CorePose> {
    let meta = read_meta(t.index);
    let pose_att = t.pose_attnum();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!("{caller}: the index is on an expression; pass the query poses"),
        );
    }
    let (table, pk) = sql_names(t.heap, meta.pk_attnum);
    let (_, col) = sql_names(t.heap, pose_att);
    let poses: Option<Vec<Option<Pose>>> = Spi::connect(|c| {
        let mut r = c.select(
            &format!("SELECT {col} FROM {table} WHERE {pk} OPERATOR(pg_catalog.=) $1"),
            Some(1),
            &[key.into()],
        )?;
        match r.next() {
            Some(row) => Ok::<_, pgrx::spi::Error>(row.get::<Vec<Option<Pose>>>(1)?.or(Some(vec![]))),
            None => Ok(None),
        }
    })
    .unwrap_or_else(|e| raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, e.to_string()));
    let Some(poses) = poses else {
        raise(
            PgSqlErrorCode::ERRCODE_NO_DATA_FOUND,
            format!("{caller}: no clip with key {key} in table {table}"),
        )
    };
    let poses: Vec<CorePose> = poses
        .into_iter()
        .map(|p| {
            p.map(|p| p.0).unwrap_or_else(|| {
                raise(
                    PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
                    format!("{caller}: clip {key} has a NULL pose"),
                )
            })
        })
        .collect();
    if poses.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("{caller}: clip {key} has no poses"),
        );
    }
    poses
}

/// The score of one clip against a query, computed from scratch with the
/// index's tree and current statistics (N, N_i of the entries present): the
/// oracle `motion_similar` must agree with.
#[pg_extern(stable, parallel_restricted)]
fn motion_score(index: Option<pgrx::PgRelation>, query: Option<Array<Pose>>, clip: Option<Array<Pose>>) -> Option<f64> {
    let index = index?;
    let (query, clip) = (query?, clip?);
    let q = crate::pose::array_poses(&query, "motion_score");
    let d = crate::pose::array_poses(&clip, "motion_score");
    if q.is_empty() || d.is_empty() {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "motion_score: the {} has no poses",
                if q.is_empty() { "query" } else { "clip" }
            ),
        );
    }
    let t = open_target(Some(index.oid()), "motion_score");
    let c = unsafe { read_contents(t.index) };
    Some(pgmotion_core::scoring::pair_score(
        c.postings.num_clips(),
        |i| c.postings.node_clips(i),
        &c.query_counts(&q),
        &c.query_counts(&d),
    ))
}
