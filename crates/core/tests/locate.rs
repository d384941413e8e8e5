//! Locating a query inside clips: the fast search equals the oracle
//! (intervals and scores), the interval score is the clip score on the
//! whole clip and the dense definition elsewhere, NMS keeps no overlapping
//! intervals, a query cut from a clip finds itself at its own frames with
//! score 0, bad arguments are errors.

use pgmotion_core::ap::ApParams;
use pgmotion_core::locate::{
    iou, locate_table_masked, nms, oracle, reference_interval_score, unit_weights, window_weights, ClipSeq, Interval,
    LocateError, LocateIndex, PathTable, Space, Statistics,
};
use pgmotion_core::scoring::{node_counts, FastScorer, PostingSource};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree};
use pgmotion_core::Pose;
use proptest::prelude::*;

/// A clip: a random walk over a few bits so that clips share poses.
fn clip_strategy(min_len: usize, max_len: usize) -> impl Strategy<Value = Vec<Pose>> {
    (any::<u64>(), prop::collection::vec(0u8..14, min_len..max_len)).prop_map(|(start, flips)| walk(start, &flips))
}

fn walk(start: u64, flips: &[u8]) -> Vec<Pose> {
    let mut bits = start & 0xFFF;
    flips
        .iter()
        .map(|&f| {
            if f < 8 {
                bits ^= 1 << f;
            }
            Pose::from_bits_truncate(bits)
        })
        .collect()
}

fn small_params() -> TreeParams {
    TreeParams {
        ap: ApParams {
            min_clusters: 2,
            max_clusters: 6,
            max_points: 60,
            max_tuning_runs: 6,
            ..ApParams::default()
        },
        min_node_frames: 4,
        max_depth: 8,
    }
}

fn index(clips: &[Vec<Pose>], segmented: bool) -> LocateIndex {
    index_with(clips, segmented, Statistics::Clips)
}

fn index_with(clips: &[Vec<Pose>], segmented: bool, statistics: Statistics) -> LocateIndex {
    let seqs: Vec<&[Pose]> = clips.iter().map(|c| c.as_slice()).collect();
    let tree = VocabTree::build_from_clips(
        seqs.iter().copied(),
        &Sampling {
            max_stride: 2,
            min_per_clip: 5,
        },
        &small_params(),
    );
    let mut idx = LocateIndex::new(tree, segmented);
    idx.statistics = statistics;
    for c in clips {
        idx.insert(c);
    }
    idx.refresh();
    idx
}

fn same(a: &[Interval], b: &[Interval]) {
    assert_eq!(a.len(), b.len(), "{a:?}\nvs\n{b:?}");
    for (x, y) in a.iter().zip(b) {
        assert_eq!((x.clip, x.start, x.end), (y.clip, y.start, y.end), "{a:?}\nvs\n{b:?}");
        assert_eq!(x.score.to_bits(), y.score.to_bits());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    /// The fast searches' intervals and scores are the oracle's, bit for
    /// bit, for every chunk and block size, window space and k.
    #[test]
    fn fast_equals_oracle(
        clips in prop::collection::vec(clip_strategy(5, 70), 1..6),
        query in clip_strategy(1, 25),
        segmented in any::<bool>(),
        k in 1usize..12,
        block in 0usize..7,
        around in any::<bool>(),
        chunk in 0usize..12,
    ) {
        let mut idx = index(&clips, segmented);
        idx.chunk = chunk;
        idx.refresh();
        let space = if around { Space::around(query.len(), 0.5, 2.0) } else { Space::all() };
        let o = idx.oracle(&query, k, &space).unwrap();
        let (f, stats) = idx.locate_with(&query, k, &space, block).unwrap();
        same(&f, &o);
        prop_assert!(stats.windows > 0 || o.is_empty());
        // The table built for the call, and the search without a table.
        same(&idx.locate_clips_with(&query, k, &space, block).unwrap().0, &o);
        same(&idx.locate_blocks_with(&query, k, &space, block).unwrap().0, &o);
        // Every result is in the space, within its clip, and its score is the
        // interval score of its frames.
        for r in &o {
            prop_assert!(r.start >= 1 && r.start <= r.end && r.end as usize <= clips[r.clip as usize].len());
            prop_assert!(r.len() >= space.min_frames && r.len() <= space.max_frames);
            let s = idx.interval_score(&query, r.clip, r.start, r.end).unwrap();
            prop_assert_eq!(s.to_bits(), r.score.to_bits());
        }
    }

    /// The search over a table built for every clip, with some clips masked
    /// out, is the oracle over the others (their ids kept), bit for bit: a
    /// masked clip never takes a place of the first k (what the SQL side
    /// relies on for rows its snapshot does not see).
    #[test]
    fn masked_equals_oracle_of_the_rest(
        clips in prop::collection::vec(clip_strategy(5, 70), 1..7),
        query in clip_strategy(1, 25),
        mask in prop::collection::vec(any::<bool>(), 7),
        segmented in any::<bool>(),
        k in 1usize..12,
        block in 0usize..7,
    ) {
        let idx = index_with(&clips, segmented, Statistics::Units);
        let paths = PathTable::from_tree(&idx.tree);
        let all: Vec<(u32, &ClipSeq)> = (0..idx.len() as u32).map(|i| (i, idx.clip(i))).collect();
        let mask = &mask[..all.len()];
        let rest: Vec<(u32, &ClipSeq)> = all.iter().zip(mask).filter(|x| *x.1).map(|x| *x.0).collect();
        let space = Space::around(query.len(), 0.75, 1.33);
        let q = idx.query(&query).unwrap();
        let (f, _) = locate_table_masked(idx.table(), &all, &paths, idx.weights(), &q, k, &space, block, Some(mask)).unwrap();
        let o = oracle(&rest, &paths, idx.weights(), &q, k, &space).unwrap();
        same(&f, &o);
        prop_assert!(f.iter().all(|r| mask[r.clip as usize]));
        // No mask: every clip.
        let (f, _) = locate_table_masked(idx.table(), &all, &paths, idx.weights(), &q, k, &space, block, None).unwrap();
        same(&f, &oracle(&all, &paths, idx.weights(), &q, k, &space).unwrap());
        // A mask of the wrong length is refused.
        prop_assert!(locate_table_masked(idx.table(), &all, &paths, idx.weights(), &q, k, &space, block, Some(&[true; 8])).is_err());
    }

    /// The interval score is the dense definition with the index's weights,
    /// and the whole clip's interval score is its clip score.
    #[test]
    fn interval_score_is_the_definition(
        clips in prop::collection::vec(clip_strategy(5, 60), 1..6),
        query in clip_strategy(1, 25),
        segmented in any::<bool>(),
        pick in any::<prop::sample::Index>(),
        a in any::<prop::sample::Index>(),
        b in any::<prop::sample::Index>(),
    ) {
        let idx = index(&clips, segmented);
        let c = pick.index(clips.len());
        let len = clips[c].len();
        let (mut s, mut e) = (a.index(len) + 1, b.index(len) + 1);
        if s > e {
            std::mem::swap(&mut s, &mut e);
        }
        // Segmented: the interval extends to whole segments.
        let segs = pgmotion_core::segment::segment(&clips[c]);
        let (mut s2, mut e2) = (s, e);
        if segmented {
            let first = segs.iter().rev().find(|x| (x.start as usize) < s).unwrap();
            let last = segs.iter().rev().find(|x| (x.start as usize) < e).unwrap();
            s2 = first.start as usize + 1;
            e2 = (last.start + last.frames) as usize;
        }
        let got = idx.interval_score(&query, c as u32, s as u32, e as u32).unwrap();
        let want = reference_interval_score(
            &idx.tree,
            idx.weights(),
            &units(&query, segmented),
            &units(&clips[c][s2 - 1..e2], segmented),
        );
        prop_assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        // Whole clip = clip score.
        let whole = idx.interval_score(&query, c as u32, 1, len as u32).unwrap();
        let clip_score = FastScorer::new()
            .rank(idx.mem(), &node_counts(&idx.tree, &units(&query, segmented)), &idx.mem().live_clips())
            .into_iter()
            .find(|x| x.0 == c as u32)
            .unwrap()
            .1;
        prop_assert!((whole - clip_score).abs() < 1e-9, "{whole} vs {clip_score}");
    }
}

fn stats_strategy() -> impl Strategy<Value = Statistics> {
    prop_oneof![
        Just(Statistics::Clips),
        Just(Statistics::Units),
        (1u32..20, 1u32..10).prop_map(|(window, stride)| Statistics::Windows { window, stride }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 30, .. ProptestConfig::default() })]

    /// Under every choice of statistics: the fast search is the oracle, the
    /// interval score is the dense definition with those weights, and the
    /// whole clip's interval score is the clip score with those weights.
    #[test]
    fn statistics_keep_the_definitions(
        clips in prop::collection::vec(clip_strategy(5, 60), 1..5),
        query in clip_strategy(1, 25),
        segmented in any::<bool>(),
        stats in stats_strategy(),
        k in 1usize..8,
        pick in any::<prop::sample::Index>(),
    ) {
        let idx = index_with(&clips, segmented, stats);
        let space = Space::around(query.len(), 0.75, 1.33);
        let o = idx.oracle(&query, k, &space).unwrap();
        let (f, _) = idx.locate_with(&query, k, &space, 0).unwrap();
        same(&f, &o);
        let c = pick.index(clips.len());
        let len = clips[c].len() as u32;
        let whole = idx.interval_score(&query, c as u32, 1, len).unwrap();
        let want = reference_interval_score(&idx.tree, idx.weights(), &units(&query, segmented), &units(&clips[c], segmented));
        prop_assert!((whole - want).abs() < 1e-9, "{whole} vs {want}");
    }

    /// Unit statistics are one-frame windows when unsegmented.
    #[test]
    fn unit_weights_are_one_frame_windows(clips in prop::collection::vec(clip_strategy(1, 40), 1..5)) {
        let idx = index_with(&clips, false, Statistics::Units);
        let seqs: Vec<_> = (0..clips.len() as u32).map(|i| (i, idx.clip(i))).collect();
        let paths = PathTable::from_tree(&idx.tree);
        let w1 = window_weights(&seqs, &paths, 1, 1);
        let wu = unit_weights(idx.mem(), idx.tree.nodes.len());
        prop_assert_eq!(wu.len(), w1.len());
        for (a, b) in wu.iter().zip(&w1) {
            prop_assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        prop_assert_eq!(idx.weights(), &wu[..]);
    }
}

/// Takes made of distinct motions; a query cut from one finds itself at its
/// own frames with score 0, first.
#[test]
fn a_cut_finds_itself_at_its_frames() {
    // Random walks over 12 bits, one flip per frame: a pose seldom recurs,
    // so no other window holds the same poses.
    let mut takes = Vec::new();
    let mut state = 7u64;
    for t in 0..4u64 {
        let mut bits = t * 0x155;
        let take: Vec<Pose> = (0..300)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                bits ^= 1 << ((state >> 33) % 12);
                Pose::from_bits_truncate(bits)
            })
            .collect();
        takes.push(take);
    }
    for stats in [Statistics::Clips, Statistics::Units] {
        let idx = index_with(&takes, false, stats);
        for &(t, s, e) in &[(0usize, 40usize, 79usize), (2, 101, 160), (3, 1, 30), (1, 250, 300)] {
            let q = takes[t][s - 1..e].to_vec();
            let r = idx.locate(&q, 5, &Space::around(q.len(), 0.5, 2.0)).unwrap();
            assert_eq!(
                (r[0].clip as usize, r[0].start as usize, r[0].end as usize),
                (t, s, e),
                "{r:?}"
            );
            assert!(r[0].score.abs() < 1e-9, "{r:?}");
            same(&r, &idx.oracle(&q, 5, &Space::around(q.len(), 0.5, 2.0)).unwrap());
        }
    }
}

#[test]
fn nms_keeps_no_overlap() {
    let iv = |clip, start, end, score| Interval {
        clip,
        start,
        end,
        score,
    };
    let all = vec![
        iv(0, 10, 20, 0.1),
        iv(0, 15, 25, 0.05),
        iv(0, 21, 30, 0.2),
        iv(1, 15, 25, 0.3),
        iv(0, 26, 40, 0.15),
        iv(0, 1, 9, 0.9),
    ];
    let kept = nms(&all, 10);
    let got: Vec<(u32, u32, u32)> = kept.iter().map(|x| (x.clip, x.start, x.end)).collect();
    // 0.05 [15,25] suppresses 0.1 [10,20] and 0.2 [21,30]; [26,40] and [1,9] do not overlap it.
    assert_eq!(got, vec![(0, 15, 25), (0, 26, 40), (1, 15, 25), (0, 1, 9)]);
    assert_eq!(nms(&all, 2).len(), 2);
    // The located results never overlap within a clip.
    let takes: Vec<Vec<Pose>> = (0..3u64)
        .map(|t| walk(t, &(0..120u64).map(|i| ((i * 5 + t) % 14) as u8).collect::<Vec<_>>()))
        .collect();
    let idx = index(&takes, false);
    let r = idx.locate(&takes[1][10..40], 30, &Space::all()).unwrap();
    assert_eq!(r.len(), 30);
    for (i, a) in r.iter().enumerate() {
        for b in &r[i + 1..] {
            assert!(a.clip != b.clip || a.end < b.start || b.end < a.start, "{a:?} {b:?}");
        }
        if i > 0 {
            assert!(r[i - 1].score <= a.score + 1e-12);
        }
    }
    assert!((iou((1, 10), (6, 15)) - 5.0 / 15.0).abs() < 1e-12);
    assert_eq!(iou((1, 5), (6, 9)), 0.0);
}

#[test]
fn bad_arguments_are_errors() {
    let takes: Vec<Vec<Pose>> = vec![walk(3, &[1, 2, 3, 4, 5, 6, 7, 1, 2, 3, 4, 5])];
    let idx = index(&takes, false);
    assert_eq!(idx.locate(&[], 5, &Space::all()).unwrap_err(), LocateError::EmptyQuery);
    assert_eq!(idx.oracle(&[], 5, &Space::all()).unwrap_err(), LocateError::EmptyQuery);
    assert_eq!(
        idx.locate(&takes[0][..3], 0, &Space::all()).unwrap_err(),
        LocateError::NoResults
    );
    let bad = Space {
        min_frames: 5,
        max_frames: 4,
    };
    assert_eq!(idx.locate(&takes[0][..3], 1, &bad).unwrap_err(), LocateError::BadSpace);
    assert!(idx
        .interval_score(&takes[0][..3], 0, 5, 4)
        .unwrap_err()
        .contains("not within"));
    assert!(idx
        .interval_score(&takes[0][..3], 0, 0, 4)
        .unwrap_err()
        .contains("not within"));
    assert!(idx
        .interval_score(&takes[0][..3], 0, 1, 13)
        .unwrap_err()
        .contains("not within"));
    assert!(idx.interval_score(&takes[0][..3], 7, 1, 2).is_err());
    assert_eq!(idx.mem().num_clips(), 1);
}

/// The excerpt holds the source's frames start..end: the same channel
/// values bit for bit, the same canonical joint positions, hence the poses
/// of those frames taken as a clip. On a synthetic clip, and on the shared
/// data's first Bandai and HDM05 clips when ../shared/data exists.
#[test]
fn excerpt_parses_back_to_its_frames() {
    use pgmotion_core::canonical::CanonicalMotion;
    use pgmotion_core::excerpt::{amc_excerpt, bvh_excerpt};
    use pgmotion_core::formats::{bvh, load_asf_amc, load_bvh, LoadOptions};
    let check_bvh = |bytes: &[u8], s: usize, e: usize| {
        let src = bvh::parse(bytes).unwrap();
        let out = bvh_excerpt(bytes, s as i64, e as i64).unwrap();
        let ex = bvh::parse(&out).unwrap();
        assert_eq!(ex.frames, e - s + 1);
        assert_eq!(ex.nodes, {
            // Same hierarchy (lines shift by nothing: the header is copied).
            src.nodes.clone()
        });
        assert_eq!(ex.frame_time.to_bits(), src.frame_time.to_bits());
        let want = &src.values[(s - 1) * src.channels..e * src.channels];
        assert!(ex.values.iter().zip(want).all(|(a, b)| a.to_bits() == b.to_bits()));
        let opts = LoadOptions::default();
        let a = load_bvh(bytes, &opts).unwrap();
        let b = load_bvh(&out, &opts).unwrap();
        let mut worst = 0.0f64;
        for (x, y) in b.motion.frames.iter().zip(&a.motion.frames[s - 1..e]) {
            for (p, q) in x.iter().zip(y) {
                for c in 0..3 {
                    worst = worst.max((p[c] - q[c]).abs());
                }
            }
        }
        // Forward kinematics may round differently by a few ulps (the
        // frame loop's batches start at another row).
        assert!(worst < 1e-9, "canonical positions differ by {worst}");
        assert_eq!(b.motion.frames.len(), e - s + 1);
        let taken = CanonicalMotion {
            frame_rate: a.motion.frame_rate,
            frames: a.motion.frames[s - 1..e].to_vec(),
        };
        let (pe, pt) = (
            pgmotion_core::features::extract_poses(&b.motion),
            pgmotion_core::features::extract_poses(&taken),
        );
        let differ = pe.iter().zip(&pt).filter(|(x, y)| x != y).count();
        assert_eq!(differ, 0, "{differ} of {} poses differ from the frames' own", pe.len());
        // How many of the excerpt's poses equal the source clip's at those
        // frames (features are clip-relative): printed, not asserted.
        let full = pgmotion_core::features::extract_poses(&a.motion);
        let mine = pgmotion_core::features::extract_poses(&b.motion);
        let agree = mine.iter().zip(&full[s - 1..e]).filter(|(x, y)| x == y).count();
        eprintln!("excerpt {s}..{e}: {agree} of {} poses equal the source's", mine.len());
    };
    let c = pgmotion_synth::generate(2, pgmotion_synth::Action::Walk, 0);
    let n = bvh::parse(c.bvh.as_bytes()).unwrap().frames;
    check_bvh(c.bvh.as_bytes(), 1, n);
    check_bvh(c.bvh.as_bytes(), 10, n / 2);
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let bandai = data.join("bandai-namco-1/bvh/dataset-1_bow_active_001.bvh");
    if let Ok(bytes) = std::fs::read(&bandai) {
        let n = bvh::parse(&bytes).unwrap().frames;
        check_bvh(&bytes, 30, n - 20);
    } else {
        eprintln!("note: {} not found, real-data excerpt skipped", bandai.display());
    }
    let asf = data.join("hdm05-train/asf/HDM_bd.asf");
    let amc = data.join("hdm05-train/amc/HDM_bd_depositFloorR_001_120.amc");
    if let (Ok(asf), Ok(amc)) = (std::fs::read(&asf), std::fs::read(&amc)) {
        let opts = LoadOptions {
            file_name: Some("HDM_bd_depositFloorR_001_120.amc".into()),
            ..LoadOptions::default()
        };
        let a = load_asf_amc(&asf, &amc, &opts).unwrap();
        let out = amc_excerpt(&amc, 100, 300).unwrap();
        let b = load_asf_amc(&asf, &out, &opts).unwrap();
        assert_eq!(b.motion.frames.len(), 201);
        let worst = b
            .motion
            .frames
            .iter()
            .zip(&a.motion.frames[99..300])
            .flat_map(|(x, y)| x.iter().zip(y))
            .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "AMC excerpt positions differ by {worst}");
        assert!(amc_excerpt(&amc, 1, a.motion.len() as i64 + 1).is_err());
    } else {
        eprintln!("note: HDM05 files not found, AMC excerpt skipped");
    }
}
