//! The tree pages' byte stream, and the counts a clip's units give in a
//! tree.
//!
//! Node after node in arena order, [`NODE_BYTES`] bytes each,
//! little-endian: exemplar pose (u64), parent (u32, `u32::MAX` for the
//! root), first child (u32), number of children (u32), build frames (u32,
//! saturated), N_i — the generation's clips with at least one frame through
//! the node (u32) —, and for a leaf the first block of its posting list
//! (u32, `u32::MAX` for an inner node or an empty leaf).

use std::collections::BTreeMap;

use super::Unit;
use crate::pose::Pose;
use crate::vocabtree::{BuildStats, Node, TreeParams, VocabTree};

/// Bytes per tree node on disk.
pub const NODE_BYTES: usize = 32;

/// What the tree pages store per node besides the tree itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// N_i: clips of the generation with a frame through the node.
    pub clips: u32,
    /// A leaf's first posting block.
    pub posting_block: u32,
}

/// The tree as the bytes of its pages.
pub fn encode_tree(tree: &VocabTree, stats: &[NodeStats]) -> Vec<u8> {
    let mut out = Vec::with_capacity(tree.nodes.len() * NODE_BYTES);
    for (n, s) in tree.nodes.iter().zip(stats) {
        out.extend_from_slice(&n.exemplar.bits().to_le_bytes());
        out.extend_from_slice(&n.parent.to_le_bytes());
        out.extend_from_slice(&n.first_child.to_le_bytes());
        out.extend_from_slice(&n.num_children.to_le_bytes());
        out.extend_from_slice(&(n.build_frames.min(u32::MAX as u64) as u32).to_le_bytes());
        out.extend_from_slice(&s.clips.to_le_bytes());
        out.extend_from_slice(&s.posting_block.to_le_bytes());
    }
    out
}

/// The tree from the bytes of its pages, checked for well-formedness.
pub fn decode_tree(bytes: &[u8]) -> Result<(VocabTree, Vec<NodeStats>), String> {
    if bytes.is_empty() || !bytes.len().is_multiple_of(NODE_BYTES) {
        return Err(format!(
            "tree has {} bytes, not a positive multiple of {NODE_BYTES}",
            bytes.len()
        ));
    }
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let mut nodes: Vec<Node> = Vec::with_capacity(bytes.len() / NODE_BYTES);
    let mut stats = Vec::with_capacity(bytes.len() / NODE_BYTES);
    for (k, b) in bytes.chunks_exact(NODE_BYTES).enumerate() {
        let bits = u64::from_le_bytes(b[0..8].try_into().unwrap());
        let exemplar = Pose::from_bits(bits).map_err(|e| format!("node {k}: {e}"))?;
        let parent = u32_at(b, 8);
        let depth = if parent == u32::MAX {
            0
        } else if (parent as usize) < k {
            nodes[parent as usize].depth + 1
        } else {
            return Err(format!("node {k}: parent {parent} does not precede it"));
        };
        nodes.push(Node {
            exemplar,
            parent,
            first_child: u32_at(b, 12),
            num_children: u32_at(b, 16),
            depth,
            build_frames: u32_at(b, 20) as u64,
        });
        stats.push(NodeStats {
            clips: u32_at(b, 24),
            posting_block: u32_at(b, 28),
        });
    }
    let tree = VocabTree {
        nodes,
        params: TreeParams::default(),
        stats: BuildStats::default(),
    };
    tree.validate()?;
    Ok((tree, stats))
}

/// A clip's leaf counts, from its units: (leaf, frames), ascending.
pub fn leaf_counts(tree: &VocabTree, units: &[Unit]) -> Vec<(u32, u64)> {
    let mut m: BTreeMap<u32, u64> = BTreeMap::new();
    for u in units {
        *m.entry(tree.descend(u.core_pose())).or_insert(0) += u.count as u64;
    }
    m.into_iter().collect()
}

/// A clip's node counts (as the core's `scoring::node_counts`) from its
/// leaf counts: each leaf's frames count at the leaf and every ancestor.
/// `scratch` has one zero per node and is left so.
pub fn node_counts_of_leaves(tree: &VocabTree, leaves: &[(u32, u64)], scratch: &mut [u64]) -> Vec<(u32, u64)> {
    if !leaves.windows(2).all(|w| w[0].0 < w[1].0) || leaves.iter().any(|l| l.1 == 0) {
        let mut sorted: Vec<(u32, u64)> = leaves.iter().copied().filter(|l| l.1 > 0).collect();
        sorted.sort_unstable();
        let mut merged: Vec<(u32, u64)> = Vec::with_capacity(sorted.len());
        for (l, m) in sorted {
            match merged.last_mut() {
                Some(last) if last.0 == l => last.1 += m,
                _ => merged.push((l, m)),
            }
        }
        return node_counts_of_leaves(tree, &merged, scratch);
    }
    // The leaves are ascending already: only their ancestors (far fewer)
    // need sorting, then the two lists merge.
    let mut inner = match inner_by_levels(tree, leaves, scratch) {
        Some(inner) => inner,
        None => {
            let mut inner = Vec::with_capacity(leaves.len());
            for &(leaf, m) in leaves {
                for i in tree.ancestors(leaf).skip(1) {
                    if scratch[i as usize] == 0 {
                        inner.push(i);
                    }
                    scratch[i as usize] += m;
                }
            }
            inner
        }
    };
    inner.sort_unstable();
    let mut out = Vec::with_capacity(leaves.len() + inner.len());
    let (mut a, mut b) = (0, 0);
    while a < leaves.len() || b < inner.len() {
        if b == inner.len() || (a < leaves.len() && leaves[a].0 < inner[b]) {
            out.push(leaves[a]);
            a += 1;
        } else {
            let i = inner[b];
            out.push((i, std::mem::take(&mut scratch[i as usize])));
            b += 1;
        }
    }
    out
}

/// The inner nodes above ascending leaves (each once, in no set order)
/// with their counts added into `scratch`, for a tree numbered breadth
/// first (as `VocabTree::build` numbers it: a node's parent never follows
/// the parent of a later node): the parents of an ascending list are
/// ascending once equal neighbours merge, so each level up is one pass
/// over fewer nodes than the one below, instead of a walk to the root from
/// every leaf. `None` (and `scratch` left as it was) when the tree is not
/// so numbered (an imported tree may not be). `leaves` must be ascending
/// with counts > 0.
fn inner_by_levels(tree: &VocabTree, leaves: &[(u32, u64)], scratch: &mut [u64]) -> Option<Vec<u32>> {
    use crate::vocabtree::NO_PARENT;
    let mut below: Vec<(u32, u64)> = leaves.to_vec();
    let mut up: Vec<(u32, u64)> = Vec::with_capacity(below.len());
    let mut levels: Vec<(u32, u64)> = Vec::with_capacity(2 * below.len());
    loop {
        up.clear();
        for &(i, m) in &below {
            let p = tree.nodes.get(i as usize)?.parent;
            if p == NO_PARENT {
                continue;
            }
            match up.last_mut() {
                Some(last) if last.0 == p => last.1 += m,
                Some(last) if last.0 > p => return None,
                _ => up.push((p, m)),
            }
        }
        if up.is_empty() {
            break;
        }
        levels.extend_from_slice(&up);
        std::mem::swap(&mut below, &mut up);
    }
    // A node may lie in several levels (the parent of leaves of different
    // depths): counted once, its counts summed.
    let mut inner = Vec::with_capacity(levels.len());
    for (i, m) in levels {
        if scratch[i as usize] == 0 {
            inner.push(i);
        }
        scratch[i as usize] += m;
    }
    Some(inner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tree() -> (VocabTree, Vec<(Pose, u64)>) {
        let pts: Vec<(Pose, u64)> = (0..400u64)
            .map(|i| {
                (
                    Pose::from_bits_truncate(i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 25),
                    1 + i % 3,
                )
            })
            .collect();
        (VocabTree::build(&pts, &TreeParams::default()), pts)
    }

    #[test]
    fn round_trip_with_statistics() {
        let (tree, pts) = tree();
        let stats: Vec<NodeStats> = (0..tree.nodes.len() as u32)
            .map(|i| NodeStats {
                clips: i * 3,
                posting_block: i + 7,
            })
            .collect();
        let (back, s) = decode_tree(&encode_tree(&tree, &stats)).unwrap();
        assert_eq!(s, stats);
        assert_eq!(back.nodes.len(), tree.nodes.len());
        for (a, b) in back.nodes.iter().zip(&tree.nodes) {
            assert_eq!(
                (a.exemplar, a.parent, a.first_child, a.num_children, a.depth),
                (b.exemplar, b.parent, b.first_child, b.num_children, b.depth)
            );
        }
        // Leaf counts expand to the core's node counts.
        let units: Vec<Unit> = pts
            .iter()
            .take(50)
            .map(|&(p, w)| Unit {
                pose: p.bits(),
                count: w as u32,
                samples: 0,
            })
            .collect();
        let mut scratch = vec![0; tree.nodes.len()];
        let core: Vec<(Pose, u32)> = units.iter().map(|u| (u.core_pose(), u.count)).collect();
        assert_eq!(
            node_counts_of_leaves(&tree, &leaf_counts(&tree, &units), &mut scratch),
            crate::scoring::node_counts(&tree, &core)
        );
        assert!(scratch.iter().all(|&v| v == 0));
        assert!(decode_tree(&[0u8; 31]).is_err());
    }

    /// A valid tree not numbered breadth first (node 2's children precede
    /// node 1's): the pass by levels declines, the counts are still right.
    #[test]
    fn a_tree_not_breadth_first_counts_by_sorting() {
        use crate::vocabtree::NO_PARENT;
        let node = |parent: u32, first_child: u32, num_children: u32, depth: u32| Node {
            exemplar: Pose::from_bits_truncate(u64::from(first_child) * 7 + u64::from(parent)),
            parent,
            first_child,
            num_children,
            depth,
            build_frames: 1,
        };
        let tree = VocabTree {
            nodes: vec![
                node(NO_PARENT, 1, 2, 0),
                node(0, 5, 2, 1),
                node(0, 3, 2, 1),
                node(2, 0, 0, 2),
                node(2, 0, 0, 2),
                node(1, 0, 0, 2),
                node(1, 0, 0, 2),
            ],
            params: TreeParams::default(),
            stats: BuildStats::default(),
        };
        tree.validate().unwrap();
        let leaves = [(3u32, 2u64), (4, 1), (5, 4), (6, 8)];
        let mut scratch = vec![0; tree.nodes.len()];
        assert_eq!(inner_by_levels(&tree, &leaves, &mut scratch), None);
        assert!(scratch.iter().all(|&v| v == 0));
        assert_eq!(
            node_counts_of_leaves(&tree, &leaves, &mut scratch),
            vec![(0, 15), (1, 12), (2, 3), (3, 2), (4, 1), (5, 4), (6, 8)]
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

        #[test]
        fn node_counts_agree(bits in prop::collection::vec((0u64..1 << 39, 1u32..50), 0..200)) {
            let (tree, _) = tree();
            let units: Vec<Unit> = bits.iter().map(|&(pose, count)| Unit { pose, count, samples: 0 }).collect();
            let core: Vec<(Pose, u32)> = units.iter().map(|u| (u.core_pose(), u.count)).collect();
            let mut scratch = vec![0; tree.nodes.len()];
            let leaves = leaf_counts(&tree, &units);
            let want = crate::scoring::node_counts(&tree, &core);
            prop_assert_eq!(&node_counts_of_leaves(&tree, &leaves, &mut scratch), &want);
            // A built tree is numbered breadth first: the pass by levels
            // applies.
            let mut s2 = vec![0; tree.nodes.len()];
            prop_assert!(inner_by_levels(&tree, &leaves, &mut s2).is_some());
        }

        #[test]
        fn arbitrary_bytes_never_panic(b: Vec<u8>) {
            let _ = decode_tree(&b);
        }

        #[test]
        fn damaged_bytes_never_panic(flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
            let (tree, _) = tree();
            let stats = vec![NodeStats::default(); tree.nodes.len()];
            let mut b = encode_tree(&tree, &stats);
            for (i, v) in flips {
                let k = i.index(b.len());
                b[k] = v;
            }
            if let Ok((t, _)) = decode_tree(&b) {
                prop_assert!(t.validate().is_ok());
            }
        }
    }
}
