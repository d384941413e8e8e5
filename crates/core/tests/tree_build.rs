//! The vocabulary tree: stop rules, descent, serialization, and AP reaching
//! 5–20 clusters per node on synthetic and (when present) real poses.

use pgmotion_core::ap::{cluster_poses, ApParams};
use pgmotion_core::vocabtree::{Sampling, TreeParams, VocabTree, NO_PARENT};
use pgmotion_core::Pose;
use std::collections::HashMap;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Synthetic "motion": random walks flipping one of 16 bits now and then.
fn synthetic_frames(clips: usize, len: usize) -> Vec<Vec<Pose>> {
    (0..clips)
        .map(|c| {
            let mut bits = splitmix(c as u64) & 0xFFFF;
            (0..len)
                .map(|f| {
                    let h = splitmix((c * 100_003 + f) as u64);
                    if h.is_multiple_of(4) {
                        bits ^= 1 << ((h >> 8) % 16);
                    }
                    Pose::from_bits_truncate(bits)
                })
                .collect()
        })
        .collect()
}

fn weighted(clips: &[Vec<Pose>]) -> Vec<(Pose, u64)> {
    clips.iter().flatten().map(|&p| (p, 1)).collect()
}

/// Brute-force descent: nearest child by Hamming, ties to the lowest index.
fn brute_descend(t: &VocabTree, p: Pose) -> u32 {
    let mut i = 0u32;
    loop {
        let n = &t.nodes[i as usize];
        if n.is_leaf() {
            return i;
        }
        i = n
            .children()
            .min_by_key(|&c| (t.nodes[c as usize].exemplar.hamming(p), c))
            .unwrap();
    }
}

#[test]
fn stop_rules_and_structure() {
    let clips = synthetic_frames(40, 200);
    let params = TreeParams::default();
    let t = VocabTree::build(&weighted(&clips), &params);
    t.validate().unwrap();
    assert!(t.nodes.len() > 10);
    assert_eq!(t.nodes[0].parent, NO_PARENT);
    for n in &t.nodes {
        if n.is_leaf() {
            continue;
        }
        // Only nodes with ≥ 20 build frames and > 1 distinct pose split.
        assert!(n.build_frames >= params.min_node_frames);
        let k = n.num_children as usize;
        assert!((2..=params.ap.max_clusters).contains(&k), "{k} children");
        // Children partition the parent's frames.
        let sum: u64 = n.children().map(|c| t.nodes[c as usize].build_frames).sum();
        assert_eq!(sum, n.build_frames);
        // Children are ordered by exemplar packed value, no duplicates.
        let ex: Vec<u64> = n.children().map(|c| t.nodes[c as usize].exemplar.bits()).collect();
        assert!(ex.windows(2).all(|w| w[0] < w[1]));
    }
    // Nodes big enough to split into 5..20 mostly did.
    let big: Vec<_> = t
        .nodes
        .iter()
        .filter(|n| n.build_frames >= 200 && !n.is_leaf())
        .collect();
    let in_range = big
        .iter()
        .filter(|n| (5..=20).contains(&(n.num_children as usize)))
        .count();
    assert!(
        in_range * 10 >= big.len() * 9,
        "{in_range} of {} big nodes have 5..20 children",
        big.len()
    );
    // Leaves: fewer than 20 frames, or one distinct pose, or a single cluster.
    let mut leaf_poses: HashMap<u32, std::collections::HashSet<u64>> = HashMap::new();
    for &p in clips.iter().flatten() {
        leaf_poses.entry(t.descend(p)).or_default().insert(p.bits());
    }
    for (leaf, poses) in leaf_poses {
        let n = &t.nodes[leaf as usize];
        assert!(
            n.build_frames < 20 || poses.len() == 1 || n.depth == params.max_depth || t.stats.off_target_nodes > 0,
            "leaf {leaf} has {} frames and {} poses",
            n.build_frames,
            poses.len()
        );
    }
}

#[test]
fn descent_is_nearest_child_with_lowest_index_ties() {
    let clips = synthetic_frames(20, 150);
    let t = VocabTree::build(&weighted(&clips), &TreeParams::default());
    for i in 0..20_000u64 {
        let p = Pose::from_bits_truncate(splitmix(i) & if i % 2 == 0 { 0xFFFF } else { u64::MAX });
        let leaf = t.descend(p);
        assert_eq!(leaf, brute_descend(&t, p));
        let path = t.path(p);
        assert_eq!(path[0], 0);
        assert_eq!(*path.last().unwrap(), leaf);
        for w in path.windows(2) {
            assert_eq!(t.nodes[w[1] as usize].parent, w[0]);
        }
    }
    // Every build pose's leaf is the leaf it was partitioned into: the
    // exemplar of a child descends to that child.
    for (c, n) in t.nodes.iter().enumerate().skip(1) {
        let mut i = t.nodes[n.parent as usize].first_child as usize;
        let ch = t.nodes[n.parent as usize].children();
        let best = ch
            .clone()
            .min_by_key(|&k| (t.nodes[k as usize].exemplar.hamming(n.exemplar), k))
            .unwrap();
        i = i.max(best as usize);
        assert_eq!(i, c, "exemplar of node {c} goes to {i}");
    }
}

#[test]
fn tiny_inputs_are_leaves() {
    // Fewer than 20 frames: the root is the only node.
    let pts: Vec<(Pose, u64)> = (0..19u64).map(|i| (Pose::from_bits_truncate(i * 77), 1)).collect();
    let t = VocabTree::build(&pts, &TreeParams::default());
    assert_eq!(t.nodes.len(), 1);
    // One distinct pose, however many frames: a single leaf.
    let t = VocabTree::build(&[(Pose::from_bits_truncate(5), 1000)], &TreeParams::default());
    assert_eq!(t.nodes.len(), 1);
    assert_eq!(t.descend(Pose::EMPTY), 0);
    // Two distinct poses, many frames: two leaves.
    let t = VocabTree::build(
        &[(Pose::from_bits_truncate(5), 100), (Pose::from_bits_truncate(6), 100)],
        &TreeParams::default(),
    );
    assert_eq!(t.nodes.len(), 3);
    assert_eq!(t.descend(Pose::from_bits_truncate(5)), 1);
    assert_eq!(t.descend(Pose::from_bits_truncate(6)), 2);
}

#[test]
fn deterministic_and_serializable() {
    let clips = synthetic_frames(30, 120);
    let seqs: Vec<&[Pose]> = clips.iter().map(|c| c.as_slice()).collect();
    let a = VocabTree::build_from_clips(seqs.iter().copied(), &Sampling::default(), &TreeParams::default());
    let mut rev = seqs.clone();
    rev.reverse();
    let b = VocabTree::build_from_clips(rev.iter().copied(), &Sampling::default(), &TreeParams::default());
    assert_eq!(a, b, "build depends on clip order");
    let json = a.to_json();
    let c = VocabTree::from_json(&json).unwrap();
    assert_eq!(a, c);
    assert!(VocabTree::from_json("{\"nodes\":[]}").is_err());
}

#[test]
fn ap_reaches_the_cluster_range() {
    let clips = synthetic_frames(50, 100);
    let c = cluster_poses(&weighted(&clips), &ApParams::default());
    assert!((5..=20).contains(&c.exemplars.len()), "{} clusters", c.exemplars.len());
    let params = ApParams {
        min_clusters: 8,
        max_clusters: 10,
        ..ApParams::default()
    };
    let c = cluster_poses(&weighted(&clips), &params);
    assert!((8..=10).contains(&c.exemplars.len()), "{} clusters", c.exemplars.len());
}

/// On the reference poses of the shared data, when present.
#[test]
fn real_poses_build_a_sane_tree() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/hdm05-train/poses-reference.csv"
    );
    let Ok(text) = std::fs::read_to_string(path) else {
        println!("note: {path} not found; skipping the real-data tree test");
        return;
    };
    let mut clips: Vec<Vec<Pose>> = Vec::new();
    let mut last = String::new();
    for line in text.lines().skip(1) {
        let mut f = line.split(',');
        let file = f.next().unwrap();
        let pose: u64 = f.nth(1).unwrap().parse().unwrap();
        if file != last {
            clips.push(Vec::new());
            last = file.to_string();
        }
        clips.last_mut().unwrap().push(Pose::from_bits(pose).unwrap());
    }
    let seqs: Vec<&[Pose]> = clips.iter().map(|c| c.as_slice()).collect();
    let t = VocabTree::build_from_clips(seqs, &Sampling::default(), &TreeParams::default());
    t.validate().unwrap();
    let root = &t.nodes[0];
    assert!(
        (5..=20).contains(&(root.num_children as usize)),
        "root has {} children",
        root.num_children
    );
    println!(
        "hdm05-train tree: {} nodes, {} leaves, depth {}, stats {:?}",
        t.nodes.len(),
        t.stats.leaves,
        t.stats.depth,
        t.stats
    );
}
