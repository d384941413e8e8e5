//! The build and the descent partition identically, and every node obeys
//! the stop rules exactly: re-clustering a node's own build poses gives its
//! children's exemplars (inner nodes) or a reason to stop (leaves).

use pgmotion_core::ap::cluster_poses;
use pgmotion_core::vocabtree::{TreeParams, VocabTree};
use pgmotion_core::Pose;
use std::collections::BTreeMap;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Weighted build poses: random walks over 20 bits with uneven multiplicities.
fn points() -> Vec<(Pose, u64)> {
    let mut out = Vec::new();
    for c in 0..30u64 {
        let mut bits = splitmix(c) & 0xF_FFFF;
        for f in 0..120u64 {
            let h = splitmix(c * 1_000_003 + f);
            if h.is_multiple_of(3) {
                bits ^= 1 << ((h >> 8) % 20);
            }
            out.push((Pose::from_bits_truncate(bits), 1 + (h >> 40) % 3));
        }
    }
    out
}

#[test]
fn build_and_descent_partition_identically_and_stop_rules_hold() {
    let pts = points();
    let params = TreeParams::default();
    let t = VocabTree::build(&pts, &params);
    t.validate().unwrap();
    assert!(t.len() > 20, "{} nodes", t.len());

    // Each node's build poses, by descending every build pose.
    let mut at: Vec<BTreeMap<u64, u64>> = vec![BTreeMap::new(); t.len()];
    let mut path = Vec::new();
    for &(p, w) in &pts {
        t.path_into(p, &mut path);
        for &i in &path {
            *at[i as usize].entry(p.bits()).or_insert(0) += w;
        }
    }
    for (i, n) in t.nodes.iter().enumerate() {
        let frames: u64 = at[i].values().sum();
        assert_eq!(
            frames, n.build_frames,
            "node {i}: descent brings {frames} frames, build counted {}",
            n.build_frames
        );
        let own: Vec<(Pose, u64)> = at[i].iter().map(|(&b, &w)| (Pose::from_bits(b).unwrap(), w)).collect();
        if n.is_leaf() {
            // A leaf: too few frames, one distinct pose, the depth cap, or
            // AP found a single cluster.
            let small = frames < params.min_node_frames || own.len() <= 1 || n.depth >= params.max_depth;
            if !small {
                let c = cluster_poses(&own, &params.ap);
                assert!(
                    c.exemplars.len() <= 1,
                    "leaf {i} ({frames} frames, {} poses) would split into {}",
                    own.len(),
                    c.exemplars.len()
                );
            }
        } else {
            assert!(frames >= params.min_node_frames && own.len() > 1);
            let c = cluster_poses(&own, &params.ap);
            let ex: Vec<Pose> = n.children().map(|k| t.nodes[k as usize].exemplar).collect();
            assert_eq!(
                c.exemplars, ex,
                "node {i}: children are not AP's exemplars of its own poses"
            );
            // Every child holds its own exemplar.
            for k in n.children() {
                let e = t.nodes[k as usize].exemplar;
                assert!(
                    at[k as usize].contains_key(&e.bits()),
                    "child {k} does not hold its exemplar"
                );
            }
        }
    }
}
