//! `motion_locate`: the best intervals of the index's clips (takes) for a
//! short query, with their frames.
//!
//! The interval score, the window space and the non-maximum suppression are
//! the core's ([`pgmotion_core::locate`]): an interval is scored as a clip
//! holding only its units would be. The weights w_i = ln(X / X_i) come from
//! the index's postings, by default with the **unit statistics** (X = U, the
//! units of every clip, X_i = U_i those through node i: `unit_weights`),
//! which `pgmotion eval --locate` found best for located retrieval
//! (docs/locate-report.md); `statistics => 'clips'` takes the whole-clip
//! statistics N, N_i of `motion_similar` and `motion_score` instead
//! (`weights`). So on a whole clip the interval score is the clip score with
//! those weights: with `'clips'` it is that clip's `motion_score`; with the
//! default `'units'` it is the same formula with ln(U / U_i) in place of
//! ln(N / N_i), not `motion_score`. The search is exact: it returns the core
//! oracle's intervals and scores over the clips the query's snapshot sees.
//!
//! # What it reads, and what it keeps
//!
//! The tree and the statistics come from the index ([`super::reader`]). The
//! units of each clip (their leaves under the tree, which the index does not
//! store) come from the clips' rows: every clip of the index is read from the
//! heap by its TID (any row version, as [`super::enhanced`] does: the
//! indexed column is the same in every version a TID reaches), descended
//! through the tree, and the core's [`LocateTable`] built over all of them.
//! The backend keeps that (clips, paths, weights, table) per index and
//! statistics, and reuses it until the index changes (an insert, a VACUUM, a
//! REINDEX: a new [`Contents`] snapshot). A warm search costs the core's
//! `locate_table` plus a heap visit per clip among its results (no pose is
//! read).
//!
//! Exactness under MVCC: only the clips the query may see are searched:
//! rows visible to the query's snapshot (rows rolled back, deleted or not
//! yet visible are out) and, with row-level security on, keys the caller
//! may see. Hidden clips are masked out of the search itself
//! ([`locate_table_masked`]), not filtered out of its results, so a hidden
//! clip never takes a place of the first k; the rows are visited lazily
//! (those of the results, then again; see [`search_visible`]), so a warm
//! search usually visits about k rows, not every clip's.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use pgmotion_core::index::statistics::Counts;
use pgmotion_core::index::ClipRef;
use pgmotion_core::locate::{
    locate_table_masked, unit_weights, weights, ClipSeq, Interval, LocateTable, PathTable, Query, Space,
};
use pgmotion_core::Pose as CorePose;
use pgrx::prelude::*;
use pgrx::{PgMemoryContexts, PgSqlErrorCode};

use super::heap::{datum_poses, open_target, rls_keys, snapshot_any, KeyFetcher, Target};
use super::reader::{read_contents, Contents};
use crate::pose::{raise, Pose};

/// One located interval, as returned: key, 1-based inclusive frames, score.
type Located = (i64, i32, i32, f64);

/// What a backend keeps of an index for locating: every clip of the index
/// with a row, its units, and the core's tables under the weights.
pub struct Locator {
    /// What it was computed from: the index's state, the statistics, and
    /// (for a partition searched as part of its parent) the fingerprint of
    /// the library's weights it was given.
    contents: Rc<Contents>,
    statistics: Counts,
    given: Option<u64>,
    /// The clip of each core clip id (its position here).
    clips: Vec<ClipRef>,
    seqs: Vec<ClipSeq>,
    paths: PathTable,
    weights: Vec<f64>,
    table: LocateTable,
}

impl Locator {
    /// The core's clip list, ids as positions.
    fn clip_list(&self) -> Vec<(u32, &ClipSeq)> {
        self.seqs.iter().enumerate().map(|(i, s)| (i as u32, s)).collect()
    }
}

thread_local! {
    static CACHE: RefCell<HashMap<(u32, Counts), Rc<Locator>>> = RefCell::new(HashMap::new());
}

/// The index's [`Locator`] under `statistics`, from the backend's cache when
/// the index did not change.
///
/// # Safety
/// `t` must be an open target.
unsafe fn locator(t: &Target, statistics: Counts, given: Option<&[f64]>) -> Rc<Locator> {
    let contents = read_contents(t.index);
    let key = ((*t.index).rd_id.to_u32(), statistics);
    let fingerprint = given.map(weights_fingerprint);
    let cached = CACHE.with(|c| c.borrow().get(&key).cloned());
    if let Some(l) = cached.filter(|l| Rc::ptr_eq(&l.contents, &contents) && l.given == fingerprint) {
        return l;
    }
    CACHE.with(|c| c.borrow_mut().remove(&key));
    let l = Rc::new(compute(t, contents, statistics, given));
    CACHE.with(|c| c.borrow_mut().insert(key, l.clone()));
    l
}

/// Reads every clip's row (any version) and builds the tables.
///
/// # Safety
/// `t` must be an open target.
unsafe fn compute(t: &Target, contents: Rc<Contents>, statistics: Counts, given: Option<&[f64]>) -> Locator {
    let pose_att = t.pose_attnum();
    if pose_att <= 0 {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            "motion_locate: the index is on an expression, not on a pose[] column",
        );
    }
    let tree = &*contents.tree;
    let meta = contents.meta;
    let features = meta.features();
    let mut fetcher = KeyFetcher::new(t.heap, meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
    // Each row's detoasted poses live only while its units are computed.
    let mut scratch = PgMemoryContexts::new("motion_locate");
    let (mut clips, mut seqs) = (Vec::new(), Vec::new());
    for (n, c) in contents.clips.iter().enumerate() {
        if n % 64 == 0 {
            pg_sys::check_for_interrupts!();
        }
        let seq = scratch.switch_to(|_| {
            let d = fetcher.clip_column(c.tid, c.key, pose_att, snapshot_any())?;
            let poses = datum_poses(d, "motion_locate", features);
            Some(ClipSeq::from_poses(tree, &poses, contents.segmentation))
        });
        scratch.reset();
        if let Some(seq) = seq {
            clips.push(*c);
            seqs.push(seq);
        }
    }
    drop(fetcher);
    let nn = tree.nodes.len();
    let w = match (given, statistics) {
        (Some(w), _) => w.to_vec(),
        (None, Counts::Units) => unit_weights(&contents.postings, nn),
        (None, Counts::Clips) => weights(&contents.postings, nn),
    };
    let paths = PathTable::from_tree(tree);
    let list: Vec<(u32, &ClipSeq)> = seqs.iter().enumerate().map(|(i, s)| (i as u32, s)).collect();
    let table = LocateTable::build(&list, &paths, &w, 0);
    drop(list);
    Locator {
        contents,
        statistics,
        given: given.map(weights_fingerprint),
        clips,
        seqs,
        paths,
        weights: w,
        table,
    }
}

/// How many searches may find hidden clips among their results before
/// every clip is checked up front.
const LAZY_ROUNDS: usize = 3;

thread_local! {
    /// Searches the last `motion_locate` of this backend ran (for tests).
    static ROUNDS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The search over the clips the query may see: a row visible to the active
/// snapshot at the clip's TID, with the clip's key, and (with row-level
/// security on) a key the caller may see.
///
/// The clips the caller's keys exclude are masked out first (no heap
/// visit). The rows are visited lazily: the search runs, the clips of its
/// results are checked, and any hidden one is masked out and the search
/// run again. That is exact: a clip with no interval among the first k
/// does not change them (intervals of different clips never suppress each
/// other), so the last round, whose results are all visible, is the search
/// over the visible clips. After [`LAZY_ROUNDS`] rounds with hidden clips
/// every clip is checked and masked up front.
///
/// # Safety
/// `t` must be an open target, `l` built from its index.
unsafe fn search_visible(t: &Target, l: &Locator, q: &Query, k: usize, space: &Space) -> Vec<Interval> {
    let meta = l.contents.meta;
    let allowed = rls_keys(t, meta.pk_attnum);
    let snapshot = pg_sys::GetActiveSnapshot();
    let mut fetcher = KeyFetcher::new(t.heap, meta.pk_attnum, pg_sys::Oid::from(meta.pk_type));
    let mut mask: Vec<bool> = l
        .clips
        .iter()
        .map(|c| allowed.as_ref().is_none_or(|a| a.contains(&c.key)))
        .collect();
    // Whether each clip's row is visible, once visited.
    let mut seen: Vec<Option<bool>> = vec![None; l.clips.len()];
    let mut visible = |ci: usize| {
        *seen[ci].get_or_insert_with(|| {
            let c = &l.clips[ci];
            fetcher.key(c.tid, snapshot) == Some(c.key)
        })
    };
    let clips = l.clip_list();
    for round in 0.. {
        if round == LAZY_ROUNDS {
            for (ci, m) in mask.iter_mut().enumerate() {
                if ci % 256 == 0 {
                    pg_sys::check_for_interrupts!();
                }
                *m = *m && visible(ci);
            }
        }
        let (found, _) = locate_table_masked(&l.table, &clips, &l.paths, &l.weights, q, k, space, 0, Some(&mask))
            .unwrap_or_else(|e| {
                raise(
                    PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                    format!("motion_locate: {e}"),
                )
            });
        let mut hidden = false;
        for iv in &found {
            if !visible(iv.clip as usize) {
                mask[iv.clip as usize] = false;
                hidden = true;
            }
        }
        if !hidden {
            ROUNDS.with(|r| r.set(round + 1));
            return found;
        }
    }
    unreachable!("the round after LAZY_ROUNDS finds no hidden clip")
}

/// A score as returned: a clip's score against itself is 0 up to rounding.
fn returned_score(s: f64) -> f64 {
    if s.abs() < 1e-12 {
        0.0
    } else {
        s.clamp(0.0, 2.0)
    }
}

/// The search behind `motion_locate`.
fn locate(
    t: &Target,
    query: &[CorePose],
    k: usize,
    space: Space,
    statistics: Counts,
    given: Option<&[f64]>,
) -> Vec<Located> {
    unsafe {
        let l = locator(t, statistics, given);
        debug_assert_eq!(l.statistics, statistics);
        let q = Query::new(&l.contents.query_counts(query), &l.weights, query.len()).unwrap_or_else(|e| {
            raise(
                PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
                format!("motion_locate: {e}"),
            )
        });
        search_visible(t, &l, &q, k, &space)
            .into_iter()
            .map(|iv| {
                let s = returned_score(iv.score);
                (l.clips[iv.clip as usize].key, iv.start as i32, iv.end as i32, s)
            })
            .collect()
    }
}

/// The best `k` non-overlapping intervals of the index's clips (at most one
/// interval per stretch of a clip: intervals of one clip never share a
/// frame), best first (ascending score, then clip, then start), whose
/// lengths lie between `min_length` and `max_length` times the query's
/// frames (by default 0.75 and 1.33, as `pgmotion eval --locate`). Frames
/// are 1-based and inclusive, as `pose[]` subscripts:
/// `poses[start_frame:end_frame]` is the matched excerpt. `statistics`
/// picks the weights: `'units'` (the default, ln(U / U_i) over the index's
/// units) or `'clips'` (ln(N / N_i), `motion_score`'s: the score of a whole
/// clip as an interval is then its `motion_score`). `counts` weighs with
/// counts given instead of the index's own (of that kind, as
/// `motion_index_statistics(…, statistics => 'units' | 'clips')` returns
/// them: a library's sum). On a partitioned parent every partition and
/// shard is searched with the library's counts and the intervals merged.
#[pg_extern(stable, parallel_restricted)]
#[allow(clippy::too_many_arguments)] // SQL arguments, named and defaulted
fn motion_locate(
    query: Option<Array<Pose>>,
    index: default!(Option<pgrx::PgRelation>, "NULL"),
    k: default!(i32, 10),
    min_length: default!(f64, 0.75),
    max_length: default!(f64, 1.33),
    features: default!(Option<&str>, "NULL"),
    statistics: default!(Option<&str>, "'units'"),
    counts: default!(Option<&[u8]>, "NULL"),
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
    let statistics = super::statistics::parse_counts(statistics, "motion_locate");
    let given = counts.map(|b| super::statistics::decode_counts(b, statistics, "motion_locate"));
    let features = features.map(|f| crate::feature_sets::parse_features_argument(f, "motion_locate"));
    let space = Space::around(poses.len(), min_length, max_length);
    if let Some(parent) = index
        .as_ref()
        .map(|r| r.oid())
        .filter(|&o| super::partitions::is_partitioned(o))
    {
        let search = LibrarySearch {
            k: k as usize,
            lengths: (min_length, max_length),
            space,
            statistics,
        };
        return TableIterator::new(locate_library(parent, features, &poses, &search, given));
    }
    let t = open_target(index.map(|r| r.oid()), features, "motion_locate");
    let w = given.map(|s| given_weights(&t, &s));
    TableIterator::new(locate(&t, &poses, k as usize, space, statistics, w.as_deref()))
}

/// The weights w_i = ln(X / X_i) of counts given (checked to count over
/// the index's tree).
fn given_weights(t: &Target, s: &pgmotion_core::index::statistics::Statistics) -> Vec<f64> {
    check_counts_tree(t, s);
    super::ranking::given_weights(s)
}

/// Checks that counts count over the index's tree.
fn check_counts_tree(t: &Target, s: &pgmotion_core::index::statistics::Statistics) {
    // SAFETY: an open target.
    unsafe {
        let st = super::view::IndexStatistics::of(t.index);
        super::statistics::check_tree(t.index, st.tree(), s, "motion_locate");
    }
}

/// What a search of a library asks of every partition and shard.
struct LibrarySearch {
    k: usize,
    lengths: (f64, f64),
    space: Space,
    statistics: Counts,
}

/// FNV-1a 64 of a weight vector's bits: what a cached [`Locator`] was
/// given.
fn weights_fingerprint(w: &[f64]) -> u64 {
    w.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
        x.to_bits()
            .to_le_bytes()
            .iter()
            .fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
    })
}

/// `motion_locate` on a partitioned parent: every partition's index (on
/// its server for a shard) searched with the weights of the whole library
/// (the partitions' and shards' N, N_i or U, U_i summed: the weights one
/// index over all their rows would have; or the counts given), and the
/// intervals merged. Intervals of different clips never suppress each
/// other, so the merged best k are that index's (ties by clip key, then
/// start).
fn locate_library(
    parent: pg_sys::Oid,
    features: Option<pgmotion_core::features::sets::FeatureSet>,
    query: &[CorePose],
    search: &LibrarySearch,
    given: Option<pgmotion_core::index::statistics::Statistics>,
) -> Vec<Located> {
    const WHAT: &str = "motion_locate";
    let lib = super::partitions::open(parent, features, WHAT);
    // The library's counts (adding them up checks that its indexes share a
    // tree), or the counts given (checked against each index's tree).
    let counts_given = given.is_some();
    let sum = given.unwrap_or_else(|| lib.counts(search.statistics));
    let w = super::ranking::given_weights(&sum);
    let q = super::partitions::query_sql(&super::ranking::QueryClip {
        poses: query.to_vec(),
        cues: Vec::new(),
    });
    let counts = super::partitions::bytes_sql(&sum.encode_counts(search.statistics));
    let sql: Vec<String> = lib
        .shards
        .iter()
        .map(|shard| {
            format!(
                "SELECT clip_id, start_frame, end_frame, score FROM motion_locate({q}, {}::regclass, k => {}, min_length => {:?}, max_length => {:?}, features => {}, statistics => '{}', counts => {counts})",
                super::shards::literal(&shard.remote),
                search.k,
                search.lengths.0,
                search.lengths.1,
                lib.features_sql(),
                search.statistics.name()
            )
        })
        .collect();
    let mut all: Vec<Located> = Vec::new();
    let answers = super::shards::exchange(
        &lib.shards,
        &lib.name,
        WHAT,
        &sql,
        "clip_id bigint, start_frame integer, end_frame integer, score double precision",
        |r| {
            Ok((
                r.get::<i64>(1)?.unwrap_or(0),
                r.get::<i32>(2)?.unwrap_or(0),
                r.get::<i32>(3)?.unwrap_or(0),
                r.get::<f64>(4)?.unwrap_or(f64::NAN),
            ))
        },
        || {
            for t in &lib.parts {
                if counts_given {
                    check_counts_tree(t, &sum);
                }
                all.extend(locate(t, query, search.k, search.space, search.statistics, Some(&w)));
            }
        },
    );
    all.extend(answers.into_iter().flatten());
    all.sort_by(|a, b| {
        pgmotion_core::scoring::rank_key(a.3)
            .cmp(&pgmotion_core::scoring::rank_key(b.3))
            .then(a.0.cmp(&b.0))
            .then(a.1.cmp(&b.1))
    });
    all.truncate(search.k);
    all
}

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgmotion_core::formats::{load_bvh, LoadOptions};
    use pgmotion_core::locate::{oracle, unit_weights, ClipSeq, PathTable, Query, Space};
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

    /// The index's tree and statistics, and the oracle over `visible` (ids
    /// 1-based keys into `takes`) with the default unit statistics and
    /// lengths: (key, start, end, score bits).
    fn oracle_rows(
        index: &str,
        takes: &[Vec<Pose>],
        visible: &[i64],
        query: &[Pose],
        k: usize,
    ) -> Vec<(i64, i32, i32, u64)> {
        let index_oid = Spi::get_one::<pg_sys::Oid>(&format!("SELECT '{index}'::regclass::oid"))
            .unwrap()
            .unwrap();
        let contents = unsafe { super::read_contents(super::open_target(Some(index_oid), None, "test").index) };
        let tree = &*contents.tree;
        // N, N_i and U, U_i over the entries present: a deleted or rolled
        // back row stays counted until VACUUM, as in motion_score.
        let w = unit_weights(&contents.postings, tree.nodes.len());
        let seqs: Vec<ClipSeq> = visible
            .iter()
            .map(|&key| ClipSeq::from_poses(tree, &takes[key as usize - 1], false))
            .collect();
        let clips: Vec<(u32, &ClipSeq)> = seqs.iter().zip(visible).map(|(s, &key)| (key as u32, s)).collect();
        let q = Query::new(&contents.query_counts(query), &w, query.len()).unwrap();
        oracle(
            &clips,
            &PathTable::from_tree(tree),
            &w,
            &q,
            k,
            &Space::around(query.len(), 0.75, 1.33),
        )
        .unwrap()
        .iter()
        .map(|iv| {
            let s = super::returned_score(iv.score);
            (iv.clip as i64, iv.start as i32, iv.end as i32, s.to_bits())
        })
        .collect()
    }

    fn bits(rows: &[(i64, i32, i32, f64)]) -> Vec<(i64, i32, i32, u64)> {
        rows.iter().map(|r| (r.0, r.1, r.2, r.3.to_bits())).collect()
    }

    fn load_takes(takes: &[Vec<Pose>]) {
        Spi::run("CREATE TABLE takes (id bigint PRIMARY KEY, poses pose[])").unwrap();
        for (i, t) in takes.iter().enumerate() {
            Spi::run(&format!("INSERT INTO takes VALUES ({}, {})", i + 1, pose_array(t))).unwrap();
        }
        Spi::run("CREATE INDEX takes_idx ON takes USING vocabtree (poses)").unwrap();
    }

    /// The backend's locator of takes_idx (unit statistics), if any.
    fn cached() -> Option<std::rc::Rc<super::Locator>> {
        let oid = Spi::get_one::<pg_sys::Oid>("SELECT 'takes_idx'::regclass::oid")
            .unwrap()
            .unwrap();
        super::CACHE.with(|c| c.borrow().get(&(oid.to_u32(), super::Counts::Units)).cloned())
    }

    /// motion_locate over the index gives the core oracle's intervals and
    /// scores (unit statistics, lengths 0.75-1.33 of the query), with the
    /// index's own tree and statistics; deleted rows are not searched; an
    /// excerpt of a take is found where it was cut; with `statistics =>
    /// 'clips'` a whole take scores its motion_score.
    #[pg_test]
    fn locate_equals_the_oracle() {
        let takes = takes();
        load_takes(&takes);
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
        assert_eq!(
            bits(&got),
            oracle_rows("takes_idx", &takes, &[1, 2, 3, 4, 5], excerpt, 8)
        );
        assert_eq!(
            bits(&all),
            oracle_rows("takes_idx", &takes, &[1, 2, 3, 4, 5], excerpt, 1000)
        );
        // On a whole take, with the clips' statistics, the interval score is
        // the take's motion_score (the unit statistics give another score).
        for statistics in ["clips", "units"] {
            let whole = rows(&format!(
                "SELECT * FROM motion_locate({q}, 'takes_idx', k => 1, min_length => 1, max_length => 1, statistics => '{statistics}')",
                q = pose_array(&takes[1][..150])
            ));
            assert_eq!((whole[0].0, whole[0].1, whole[0].2), (2, 1, 150), "{statistics}");
            let other = rows(&format!(
                "SELECT * FROM motion_locate({q}, 'takes_idx', k => 1000, min_length => 1, max_length => 1, statistics => '{statistics}') WHERE clip_id = 4",
                q = pose_array(&takes[1][..150])
            ));
            assert!(!other.is_empty(), "{statistics}: {other:?}");
            let (s, e) = (other[0].1, other[0].2);
            let clip_score = Spi::get_one::<f64>(&format!(
                "SELECT motion_score('takes_idx', {q}, poses[{s}:{e}]) FROM takes WHERE id = 4",
                q = pose_array(&takes[1][..150])
            ))
            .unwrap()
            .unwrap();
            let same = (clip_score - other[0].3).abs() < 1e-9;
            assert_eq!(
                same,
                statistics == "clips",
                "{statistics}: {} vs motion_score {clip_score}",
                other[0].3
            );
        }
    }

    /// With the backend's tables warm, a row deleted in this transaction and
    /// a row whose insert was rolled back are not returned, and the result
    /// is still the oracle's over the visible rows (a hidden clip takes no
    /// place of the first k).
    #[pg_test]
    fn hidden_rows_leave_a_warm_search_exact() {
        let mut takes = takes();
        load_takes(&takes);
        let excerpt = takes[2][70..130].to_vec();
        let q = pose_array(&excerpt);
        let sql = format!("SELECT * FROM motion_locate({q}, 'takes_idx', k => 6)");
        let before = rows(&sql);
        assert_eq!(
            bits(&before),
            oracle_rows("takes_idx", &takes, &[1, 2, 3, 4, 5, 6], &excerpt, 6)
        );
        assert!(before.iter().any(|r| r.0 == 3 && r.3 == 0.0), "{before:?}");
        let warm = cached().expect("the search keeps its tables");
        // Deleted in this transaction: the index is unchanged, the tables
        // stay, take 3 is masked out.
        Spi::run("DELETE FROM takes WHERE id = 3").unwrap();
        let after = rows(&sql);
        assert!(
            std::rc::Rc::ptr_eq(&warm, &cached().unwrap()),
            "the tables were rebuilt"
        );
        assert!(after.iter().all(|r| r.0 != 3), "a deleted row was returned: {after:?}");
        assert_eq!(after.len(), 6);
        assert_eq!(
            bits(&after),
            oracle_rows("takes_idx", &takes, &[1, 2, 4, 5, 6], &excerpt, 6)
        );
        // A copy of take 3 inserted, searched (the tables now hold it) and
        // rolled back with its subtransaction.
        takes.push(takes[2].clone());
        Spi::run(&format!(
            "DO $$ BEGIN
                 INSERT INTO takes VALUES (7, {copy});
                 PERFORM * FROM motion_locate({q}, 'takes_idx', k => 6);
                 RAISE EXCEPTION 'undo';
             EXCEPTION WHEN raise_exception THEN NULL;
             END $$",
            copy = pose_array(&takes[6])
        ))
        .unwrap();
        assert_eq!(
            Spi::get_one::<i64>("SELECT count(*) FROM takes WHERE id = 7").unwrap(),
            Some(0)
        );
        let warm = cached().unwrap();
        assert!(
            warm.clips.iter().any(|c| c.key == 7),
            "the tables do not hold the rolled back row"
        );
        let rolled = rows(&sql);
        assert!(
            std::rc::Rc::ptr_eq(&warm, &cached().unwrap()),
            "the tables were rebuilt"
        );
        assert!(
            rolled.iter().all(|r| r.0 != 7 && r.0 != 3),
            "a rolled back or deleted row was returned: {rolled:?}"
        );
        assert_eq!(
            bits(&rolled),
            oracle_rows("takes_idx", &takes, &[1, 2, 4, 5, 6], &excerpt, 6)
        );
        assert_eq!(
            super::ROUNDS.with(|r| r.get()),
            2,
            "one search masked the hidden rows, one more found none"
        );
        // Hidden clips met one round after another (k => 1, exact copies tie
        // at 0, the lowest clip first): past LAZY_ROUNDS every row is
        // checked up front, and the result is still the oracle's.
        takes.resize(10, Vec::new());
        for id in 11..=15 {
            Spi::run(&format!("INSERT INTO takes SELECT {id}, poses FROM takes WHERE id = 2")).unwrap();
            takes.push(takes[1].clone());
        }
        Spi::run("DELETE FROM takes WHERE id IN (2, 11, 12, 13)").unwrap();
        let excerpt = takes[1][40..100].to_vec();
        let one = rows(&format!(
            "SELECT * FROM motion_locate({}, 'takes_idx', k => 1)",
            pose_array(&excerpt)
        ));
        assert_eq!(super::ROUNDS.with(|r| r.get()), super::LAZY_ROUNDS + 1, "{one:?}");
        assert_eq!(
            bits(&one),
            oracle_rows("takes_idx", &takes, &[1, 4, 5, 6, 14, 15], &excerpt, 1)
        );
        assert_eq!((one[0].0, one[0].3), (14, 0.0));
    }

    /// Row-level security: a role that sees only the odd takes gets the
    /// oracle over those, from the tables another role's search left warm.
    #[pg_test]
    fn row_level_security_masks_keys() {
        let takes = takes();
        load_takes(&takes);
        let excerpt = takes[1][70..130].to_vec();
        let sql = format!(
            "SELECT * FROM motion_locate({}, 'takes_idx', k => 6)",
            pose_array(&excerpt)
        );
        let all = rows(&sql);
        assert!(all.iter().any(|r| r.0 == 2), "{all:?}");
        let warm = cached().unwrap();
        let want = oracle_rows("takes_idx", &takes, &[1, 3, 5], &excerpt, 6);
        Spi::run(
            "CREATE ROLE pgmotion_locate_odd;
             GRANT SELECT ON takes TO pgmotion_locate_odd;
             ALTER TABLE takes ENABLE ROW LEVEL SECURITY;
             CREATE POLICY odd ON takes FOR SELECT USING (id % 2 = 1);
             SET LOCAL ROLE pgmotion_locate_odd",
        )
        .unwrap();
        let odd = rows(&sql);
        Spi::run("RESET ROLE").unwrap();
        assert!(
            std::rc::Rc::ptr_eq(&warm, &cached().unwrap()),
            "the tables were rebuilt"
        );
        assert!(odd.iter().all(|r| r.0 % 2 == 1), "a key the role may not see: {odd:?}");
        assert_eq!(bits(&odd), want);
    }

    #[pg_test(error = "motion_locate: statistics must be 'units' or 'clips' (got 'frames')")]
    fn locate_bad_statistics_is_an_error() {
        Spi::run("CREATE TABLE t1 (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE INDEX t1_idx ON t1 USING vocabtree (poses)").unwrap();
        Spi::run("SELECT * FROM motion_locate('{000000000000000000000000000000000000000}'::pose[], 't1_idx', statistics => 'frames')")
            .unwrap();
    }

    #[pg_test(error = "motion_locate: k must be at least 1 (got 0)")]
    fn locate_k_zero_is_an_error() {
        Spi::run("CREATE TABLE t0 (id bigint PRIMARY KEY, poses pose[])").unwrap();
        Spi::run("CREATE INDEX t0_idx ON t0 USING vocabtree (poses)").unwrap();
        Spi::run("SELECT * FROM motion_locate('{000000000000000000000000000000000000000}'::pose[], 't0_idx', k => 0)")
            .unwrap();
    }
}
