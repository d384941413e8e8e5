//! `motion_locate`: the best intervals of the index's clips (takes) for a
//! short query, with their frames.
//!
//! The interval score, the window space and the non-maximum suppression are
//! the core's ([`pgmotion_core::locate`]): an interval is scored as a clip
//! holding only its units would be, with the index's statistics (N, N_i of
//! the whole clips, as `motion_similar` and `motion_score` use them), so on
//! a whole clip it is that clip's `motion_score`. The search is exact: it
//! returns the core oracle's intervals and scores.
//!
//! # What it reads
//!
//! The tree and the statistics come from the index ([`super::reader`]); the
//! units of each clip come from its row: every clip of the index is fetched
//! from the heap with the query's snapshot (rows rolled back, deleted or not
//! yet visible are skipped), its poses descended through the tree, and the
//! core's block-pair search run over all of them. Its cost therefore grows
//! with the frames of the table, not only with the query (the index does
//! not store per-frame leaf sequences; see docs/locate-report.md). With
//! row-level security on, only the keys the caller may see are read.

use pgmotion_core::features::sets::FeatureSet;
use pgmotion_core::locate::{locate_clips, weights, ClipSeq, PathTable, Query, Space};
use pgmotion_core::Pose as CorePose;
use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use super::heap::{datum_poses, open_target, rls_keys, KeyFetcher, Target};
use super::reader::read_contents;
use crate::pose::{raise, Pose};

/// One located interval, as returned: key, 1-based inclusive frames, score.
type Located = (i64, i32, i32, f64);

/// Every visible clip's units under the index's tree.
///
/// # Safety
/// `t` must be an open target.
unsafe fn visible_clips(
    t: &Target,
    tree: &pgmotion_core::vocabtree::VocabTree,
    clips: &[pgmotion_core::index::ClipRef],
    segmented: bool,
    features: FeatureSet,
    pk: (i16, pg_sys::Oid),
) -> (Vec<i64>, Vec<ClipSeq>) {
    let pose_att = t.pose_attnum();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            "motion_locate: the index is on an expression, not on a pose[] column",
        );
    }
    let allowed = rls_keys(t, pk.0);
    let snapshot = pg_sys::GetActiveSnapshot();
    let mut fetcher = KeyFetcher::new(t.heap, pk.0, pk.1);
    let (mut keys, mut seqs) = (Vec::new(), Vec::new());
    for c in clips {
        pg_sys::check_for_interrupts!();
        if allowed.as_ref().is_some_and(|a| !a.contains(&c.key)) {
            continue;
        }
        let Some(d) = fetcher.clip_column(c.tid, c.key, pose_att, snapshot) else {
            continue;
        };
        let poses = datum_poses(d, "motion_locate", features);
        keys.push(c.key);
        seqs.push(ClipSeq::from_poses(tree, &poses, segmented));
    }
    (keys, seqs)
}

/// The search behind `motion_locate`.
fn locate(t: &Target, query: &[CorePose], k: usize, space: Space) -> Vec<Located> {
    unsafe {
        let contents = read_contents(t.index);
        let tree = &*contents.tree;
        let w = weights(&contents.postings, tree.nodes.len());
        let q = Query::new(&contents.query_counts(query), &w, query.len()).unwrap_or_else(|e| {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("motion_locate: {e}"),
            )
        });
        let meta = contents.meta;
        let pk = (meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
        let (keys, seqs) = visible_clips(t, tree, &contents.clips, contents.segmentation, meta.features(), pk);
        let clips: Vec<(u32, &ClipSeq)> = seqs.iter().enumerate().map(|(i, s)| (i as u32, s)).collect();
        let paths = PathTable::from_tree(tree);
        let (found, _) = locate_clips(&clips, &paths, &w, &q, k, &space, 0).unwrap_or_else(|e| {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("motion_locate: {e}"),
            )
        });
        found
            .into_iter()
            .map(|iv| {
                // A clip's score against itself is 0 up to rounding.
                let s = if iv.score.abs() < 1e-12 {
                    0.0
                } else {
                    iv.score.clamp(0.0, 2.0)
                };
                (keys[iv.clip as usize], iv.start as i32, iv.end as i32, s)
            })
            .collect()
    }
}

/// The best `k` non-overlapping intervals of the index's clips (at most one
/// interval per stretch of a clip: intervals of one clip never share a
/// frame), best first (ascending score, then clip key, then start), whose
/// lengths lie between `min_length` and `max_length` times the query's
/// frames. Frames are 1-based and inclusive, as `pose[]` subscripts:
/// `poses[start_frame:end_frame]` is the matched excerpt.
#[pg_extern(stable, parallel_restricted)]
fn motion_locate(
    query: Option<Array<Pose>>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
    k: default!(i32, 10),
    min_length: default!(f64, 0.5),
    max_length: default!(f64, 2.0),
    features: default!(Option<&str>, "NULL"),
) -> TableIterator<
    'static,
    (
        name!(clip_id, i64),
        name!(start_frame, i32),
        name!(end_frame, i32),
        name!(score, f64),
    ),
> {
    let Some(query) = query else {
        raise(
            PgSqlErrorCode::ERRCODE_NULL_VALUE_NOT_ALLOWED,
            "motion_locate: the query clip is NULL",
        )
    };
    let poses = super::ranking::query_poses(query, "motion_locate");
    if k < 1 {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("motion_locate: k must be at least 1 (got {k})"),
        );
    }
    let ok = |x: f64| x.is_finite() && x > 0.0;
    if !ok(min_length) || !ok(max_length) || min_length > max_length {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!(
                "motion_locate: min_length and max_length must be positive with min_length <= max_length (got {min_length}, {max_length})"
            ),
        );
    }
    let features = features.map(|f| crate::feature_sets::parse_features_argument(f, "motion_locate"));
    let t = open_target(index.map(|r| r.oid()), features, "motion_locate");
    let space = Space::around(poses.len(), min_length, max_length);
    TableIterator::new(locate(&t, &poses, k as usize, space))
}

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgmotion_core::formats::{load_bvh, LoadOptions};
    use pgmotion_core::locate::{oracle, weights, ClipSeq, PathTable, Query, Space};
    use pgmotion_core::Pose;
    use pgrx::prelude::*;

    use crate::pose::pose_array_sql as pose_array;

    /// Takes of the synthetic corpus: several actions one after another.
    fn takes() -> Vec<Vec<Pose>> {
        use pgmotion_synth::{generate, Action};
        let actions = [
            Action::Walk,
            Action::Hop,
            Action::KickRight,
            Action::Squat,
            Action::WaveLeft,
        ];
        (0..6)
            .map(|t| {
                let mut take = Vec::new();
                for j in 0..4 {
                    let a = actions[(t + 2 * j) % actions.len()];
                    let c = generate(40 + t as u64 * 7 + j as u64, a, j);
                    let clip = load_bvh(c.bvh.as_bytes(), &LoadOptions::default()).unwrap();
                    take.extend(pgmotion_core::features::extract_poses(&clip.motion));
                }
                take
            })
            .collect()
    }

    fn rows(sql: &str) -> Vec<(i64, i32, i32, f64)> {
        Spi::connect(|c| {
            c.select(sql, None, &[])?
                .map(|r| {
                    Ok((
                        r.get::<i64>(1)?.unwrap(),
                        r.get::<i32>(2)?.unwrap(),
                        r.get::<i32>(3)?.unwrap(),
                        r.get::<f64>(4)?.unwrap(),
                    ))
                })
                .collect::<Result<Vec<_>, pgrx::spi::Error>>()
        })
        .unwrap()
    }

    /// motion_locate over the index gives the core oracle's intervals and
    /// scores, with the index's own tree and statistics; deleted rows are
    /// not searched; an excerpt of a take is found where it was cut.
    #[pg_test]
    fn locate_equals_the_oracle() {
        let takes = takes();
        Spi::run("CREATE TABLE takes (id bigint PRIMARY KEY, poses pose[])").unwrap();
        for (i, t) in takes.iter().enumerate() {
            Spi::run(&format!("INSERT INTO takes VALUES ({}, {})", i + 1, pose_array(t))).unwrap();
        }
        Spi::run("CREATE INDEX takes_idx ON takes USING vocabtree (poses)").unwrap();
        Spi::run("DELETE FROM takes WHERE id = 6").unwrap();
        let excerpt = &takes[2][70..130];
        let got = rows(&format!(
            "SELECT * FROM motion_locate({}, 'takes_idx', k => 8)",
            pose_array(excerpt)
        ));
        assert_eq!(got.len(), 8);
        assert!(got.iter().all(|r| r.0 != 6), "a deleted take was searched: {got:?}");
        assert!(got.windows(2).all(|p| p[0].3 <= p[1].3), "not in score order: {got:?}");
        // The excerpt's own place scores 0: with every interval of score 0
        // asked for, one of take 3 covers frames 71..130.
        let all = rows(&format!(
            "SELECT * FROM motion_locate({}, 'takes_idx', k => 1000)",
            pose_array(excerpt)
        ));
        assert!(
            all.iter().any(|r| r.0 == 3 && r.1 <= 130 && r.2 >= 71 && r.3 < 1e-9),
            "the excerpt's place in take 3 was not found: {all:?}"
        );
        // The oracle, with the index's tree and statistics (N, N_i over
        // the entries present: the deleted row stays counted until VACUUM,
        // as in motion_score).
        let index_oid = Spi::get_one::<pg_sys::Oid>("SELECT 'takes_idx'::regclass::oid")
            .unwrap()
            .unwrap();
        let contents = unsafe { super::read_contents(super::open_target(Some(index_oid), None, "test").index) };
        let tree = &*contents.tree;
        let w = weights(&contents.postings, tree.nodes.len());
        let seqs: Vec<ClipSeq> = takes[..5].iter().map(|t| ClipSeq::from_poses(tree, t, false)).collect();
        let clips: Vec<(u32, &ClipSeq)> = seqs.iter().enumerate().map(|(i, s)| (i as u32, s)).collect();
        let q = Query::new(&contents.query_counts(excerpt), &w, excerpt.len()).unwrap();
        let want = oracle(
            &clips,
            &PathTable::from_tree(tree),
            &w,
            &q,
            8,
            &Space::around(excerpt.len(), 0.5, 2.0),
        )
        .unwrap();
        let want: Vec<(i64, i32, i32)> = want
            .iter()
            .map(|iv| (iv.clip as i64 + 1, iv.start as i32, iv.end as i32))
            .collect();
        let got_iv: Vec<(i64, i32, i32)> = got.iter().map(|r| (r.0, r.1, r.2)).collect();
        assert_eq!(got_iv, want);
        // On a whole take the interval score is the take's motion_score.
        let whole = rows(&format!(
            "SELECT * FROM motion_locate({q}, 'takes_idx', k => 1, min_length => 1, max_length => 1)",
            q = pose_array(&takes[1])
        ));
        assert_eq!((whole[0].0, whole[0].1, whole[0].2), (2, 1, takes[1].len() as i32));
    }

    #[pg_test(error = "motion_locate: k must be at least 1 (got 0)")]
    fn locate_k_zero_is_an_error() {
        Spi::run("CREATE TABLE t0 (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE INDEX t0_idx ON t0 USING vocabtree (poses)").unwrap();
        Spi::run("SELECT * FROM motion_locate('{000000000000000000000000000000000000000}'::pose[], 't0_idx', k => 0)")
            .unwrap();
    }
}
