//! The property an index over a feature subset must keep (issue 14): its ranking
//! is exactly the ranking of a whole-body index built over the poses masked to
//! that subset, and the features outside the subset have no effect at all.
//!
//! `subset_index` does what an index created `WITH (features = SET)` does: it
//! keeps the raw poses and projects them at each step (tree build, population,
//! query). `whole_body_index` is the plain pipeline, fed poses that were masked
//! before it saw them. The in-database oracle test reuses the same comparison.

use pgmotion_core::features::FeatureSet;
use pgmotion_core::pose::POSE_MASK;
use pgmotion_core::scoring::{node_counts, ClipId, FastScorer, MemIndex, Vocabulary};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree};
use pgmotion_core::Pose;
use proptest::prelude::*;

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

type Ranking = Vec<(ClipId, f64)>;

/// Every clip queried against an index over every clip: the full rankings.
/// `project` is applied to each pose as it enters the tree build, the
/// population and the query.
fn rankings(clips: &[Vec<Pose>], queries: &[Vec<Pose>], project: impl Fn(Pose) -> Pose) -> Vec<Ranking> {
    let seqs: Vec<Vec<Pose>> = clips.iter().map(|c| c.iter().map(|&p| project(p)).collect()).collect();
    let mut params = TreeParams::default();
    params.ap.max_points = 150; // small trees: the property does not depend on the size

    let tree = VocabTree::build_from_clips(seqs.iter().map(|s| s.as_slice()), &Sampling::default(), &params);
    let mut index = MemIndex::new(tree.num_nodes());
    for s in &seqs {
        index.insert(node_counts(&tree, &units(s, true)));
    }
    index.refresh();
    let live = index.live_clips();
    let mut scorer = FastScorer::new();
    queries
        .iter()
        .map(|q| {
            let q: Vec<Pose> = q.iter().map(|&p| project(p)).collect();
            scorer.rank(&index, &node_counts(&tree, &units(&q, true)), &live)
        })
        .collect()
}

fn subset_index(clips: &[Vec<Pose>], queries: &[Vec<Pose>], set: FeatureSet) -> Vec<Ranking> {
    rankings(clips, queries, |p| set.project(p))
}

fn whole_body_index(clips: &[Vec<Pose>], queries: &[Vec<Pose>]) -> Vec<Ranking> {
    rankings(clips, queries, |p| FeatureSet::WHOLE_BODY.project(p))
}

fn masked(clips: &[Vec<Pose>], set: FeatureSet) -> Vec<Vec<Pose>> {
    clips.iter().map(|c| set.project_all(c)).collect()
}

/// Clips of random walks over poses: each frame flips a few random bits of the last.
fn random_clips(seed: u64, n: usize) -> Vec<Vec<Pose>> {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        splitmix64(s)
    };
    (0..n)
        .map(|_| {
            let len = 20 + (next() % 60) as usize;
            let mut bits = next() & POSE_MASK;
            (0..len)
                .map(|_| {
                    if next() % 3 == 0 {
                        bits ^= 1 << (next() % 39);
                    }
                    Pose::from_bits(bits).unwrap()
                })
                .collect()
        })
        .collect()
}

/// The clips with every bit outside `set` replaced by noise.
fn scrambled_outside(clips: &[Vec<Pose>], set: FeatureSet, seed: u64) -> Vec<Vec<Pose>> {
    let mut s = seed;
    clips
        .iter()
        .map(|c| {
            c.iter()
                .map(|&p| {
                    s = splitmix64(s);
                    Pose::from_bits_truncate((p.bits() & set.mask()) | (s & !set.mask()))
                })
                .collect()
        })
        .collect()
}

const SETS: [&str; 6] = [
    "upper_body",
    "lower_body",
    "arms",
    "right_leg",
    "F15-F26,F31",
    "F1,F20-F22,F39",
];

#[test]
fn subset_index_ranks_as_a_whole_body_index_over_masked_poses() {
    let clips = random_clips(7, 20);
    for name in SETS {
        let set = FeatureSet::parse(name).unwrap();
        let got = subset_index(&clips, &clips, set);
        let m = masked(&clips, set);
        let want = whole_body_index(&m, &m);
        assert_eq!(got, want, "{name}");
        // Noise outside the set changes nothing, in the clips or in the queries.
        let noisy = scrambled_outside(&clips, set, 99);
        assert_eq!(subset_index(&noisy, &clips, set), want, "{name}: noisy clips");
        assert_eq!(subset_index(&clips, &noisy, set), want, "{name}: noisy queries");
        // And the projection matters: an index over the raw poses ranks differently.
        assert_ne!(whole_body_index(&clips, &clips), want, "{name}: the test cannot tell");
    }
}

#[test]
fn whole_body_set_is_the_plain_index() {
    let clips = random_clips(3, 12);
    assert_eq!(
        subset_index(&clips, &clips, FeatureSet::WHOLE_BODY),
        whole_body_index(&clips, &clips)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]
    #[test]
    fn oracle_holds_for_any_set(seed in any::<u64>(), mask in 1u64..=POSE_MASK) {
        let set = FeatureSet::from_mask(mask).unwrap();
        let clips = random_clips(seed, 10);
        let m = masked(&clips, set);
        prop_assert_eq!(subset_index(&clips, &clips, set), whole_body_index(&m, &m));
        let noisy = scrambled_outside(&clips, set, seed ^ 1);
        prop_assert_eq!(subset_index(&noisy, &noisy, set), whole_body_index(&m, &m));
    }
}
