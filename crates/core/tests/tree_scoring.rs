//! Property tests: the fast scorer equals the exhaustive reference on every
//! score (to 1e-9) and every ranking (ties by clip id), over random trees,
//! clips and queries, with segmentation on and off, and after deletions.

use pgmotion_core::ap::ApParams;
use pgmotion_core::scoring::{
    node_counts, reference_scores, sort_ranking, FastScorer, FlatVocabulary, MemIndex, PostingSource, Vocabulary,
};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree};
use pgmotion_core::Pose;
use proptest::prelude::*;

/// A clip: a random walk over a few "active" bits so that clips share poses.
fn clip_strategy(max_len: usize) -> impl Strategy<Value = Vec<Pose>> {
    (any::<u64>(), prop::collection::vec(0u8..12, 1..max_len)).prop_map(|(start, flips)| {
        let mut bits = start & 0xFFF;
        flips
            .into_iter()
            .map(|f| {
                if f < 8 {
                    bits ^= 1 << f; // flips among the low 8 bits: heavy sharing
                }
                Pose::from_bits_truncate(bits)
            })
            .collect()
    })
}

fn check<V: Vocabulary>(vocab: &V, db: &[Option<Vec<(Pose, u32)>>], idx: &MemIndex, q: &[(Pose, u32)]) {
    let refs = reference_scores(vocab, db, q);
    let live = idx.live_clips();
    let mut fs = FastScorer::new();
    let fast = fs.rank(idx, &node_counts(vocab, q), &live);
    assert_eq!(fast.len(), live.len());
    for &(c, s) in &fast {
        let r = refs[c as usize];
        assert!((s - r).abs() < 1e-9, "clip {c}: fast {s} vs reference {r}");
    }
    let mut rr: Vec<(u32, f64)> = live.iter().map(|&c| (c, refs[c as usize])).collect();
    sort_ranking(&mut rr);
    let a: Vec<u32> = fast.iter().map(|x| x.0).collect();
    let b: Vec<u32> = rr.iter().map(|x| x.0).collect();
    assert_eq!(a, b, "rankings differ");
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    #[test]
    fn fast_equals_reference(
        clips in prop::collection::vec(clip_strategy(60), 1..14),
        query in clip_strategy(40),
        segmented in any::<bool>(),
        delete in prop::collection::vec(any::<prop::sample::Index>(), 0..3),
    ) {
        let seqs: Vec<&[Pose]> = clips.iter().map(|c| c.as_slice()).collect();
        let tree = VocabTree::build_from_clips(seqs.iter().copied(), &Sampling { max_stride: 2, min_per_clip: 5 }, &small_params());
        tree.validate().unwrap();
        let mut db: Vec<Option<Vec<(Pose, u32)>>> = clips.iter().map(|c| Some(units(c, segmented))).collect();
        let mut idx = MemIndex::new(tree.len());
        for c in db.iter().flatten() {
            idx.insert_units(&tree, c);
        }
        for d in &delete {
            let k = d.index(db.len());
            if db[k].is_some() && idx.num_clips() > 1 {
                db[k] = None;
                assert!(idx.remove(k as u32));
            }
        }
        idx.refresh();
        let q = units(&query, segmented);
        check(&tree, &db, &idx, &q);
        // A database clip as the query (its own score must be 0).
        if let Some(first) = db.iter().flatten().next().cloned() {
            check(&tree, &db, &idx, &first);
        }
        // The same for the flat vocabulary.
        let flat = FlatVocabulary::new(db.iter().flatten().flatten().map(|u| u.0));
        let mut fidx = MemIndex::new(flat.num_nodes());
        let mut fdb = Vec::new();
        for c in &db {
            match c {
                Some(u) => { fidx.insert_units(&flat, u); fdb.push(Some(u.clone())); }
                None => { let id = fidx.insert(vec![]); fidx.remove(id); fdb.push(None); }
            }
        }
        fidx.refresh();
        check(&flat, &fdb, &fidx, &q);
    }
}

#[test]
fn own_clip_scores_zero_and_incremental_insert_matches_rebuild() {
    let mk = |seed: u64, len: usize| -> Vec<Pose> {
        let mut b = seed;
        (0..len)
            .map(|i| {
                b ^= 1 << ((seed as usize + i * 5) % 9);
                Pose::from_bits_truncate(b)
            })
            .collect()
    };
    let clips: Vec<Vec<Pose>> = (0..20).map(|s| mk(s * 31, 50 + s as usize)).collect();
    let tree = VocabTree::build_from_clips(
        clips.iter().map(|c| c.as_slice()),
        &Sampling::default(),
        &small_params(),
    );
    // Incremental: insert one by one, refreshing in between; compare with a
    // fresh index holding the same clips.
    let mut inc = MemIndex::new(tree.len());
    for (k, c) in clips.iter().enumerate() {
        inc.insert_units(&tree, &units(c, false));
        inc.refresh();
        let mut fresh = MemIndex::new(tree.len());
        for c in &clips[..=k] {
            fresh.insert_units(&tree, &units(c, false));
        }
        fresh.refresh();
        let q = node_counts(&tree, &units(&clips[0], false));
        let a = FastScorer::new().rank(&inc, &q, &inc.live_clips());
        let b = FastScorer::new().rank(&fresh, &q, &fresh.live_clips());
        assert_eq!(a, b);
        assert!(a.iter().find(|x| x.0 == 0).unwrap().1.abs() < 1e-12);
    }
}
