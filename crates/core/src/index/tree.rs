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
    let mut d = TreeDecoder::with_capacity(bytes.len() / NODE_BYTES);
    d.add(bytes)?;
    d.finish()
}

/// The tree decoded page by page, as its pages are read (each page holds
/// whole nodes), so that its bytes are never gathered into one buffer.
pub struct TreeDecoder {
    nodes: Vec<Node>,
    stats: Vec<NodeStats>,
}

impl TreeDecoder {
    /// A decoder expecting about `nodes` nodes.
    pub fn with_capacity(nodes: usize) -> TreeDecoder {
        TreeDecoder {
            nodes: Vec::with_capacity(nodes),
            stats: Vec::with_capacity(nodes),
        }
    }

    /// The next nodes, whole.
    pub fn add(&mut self, bytes: &[u8]) -> Result<(), String> {
        if !bytes.len().is_multiple_of(NODE_BYTES) {
            return Err(format!(
                "tree bytes after node {} are {} bytes, not whole nodes of {NODE_BYTES}",
                self.nodes.len(),
                bytes.len()
            ));
        }
        let u32_at = |b: &[u8], i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
        for b in bytes.chunks_exact(NODE_BYTES) {
            let k = self.nodes.len();
            let bits = u64::from_le_bytes(b[0..8].try_into().unwrap());
            let exemplar = Pose::from_bits(bits).map_err(|e| format!("node {k}: {e}"))?;
            let parent = u32_at(b, 8);
            let depth = if parent == u32::MAX {
                0
            } else if (parent as usize) < k {
                self.nodes[parent as usize].depth + 1
            } else {
                return Err(format!("node {k}: parent {parent} does not precede it"));
            };
            self.nodes.push(Node {
                exemplar,
                parent,
                first_child: u32_at(b, 12),
                num_children: u32_at(b, 16),
                depth,
                build_frames: u32_at(b, 20) as u64,
            });
            self.stats.push(NodeStats {
                clips: u32_at(b, 24),
                posting_block: u32_at(b, 28),
            });
        }
        Ok(())
    }

    /// The tree, checked for well-formedness, with its statistics.
    pub fn finish(self) -> Result<(VocabTree, Vec<NodeStats>), String> {
        if self.nodes.is_empty() {
            return Err(format!("tree has 0 bytes, not a positive multiple of {NODE_BYTES}"));
        }
        let tree = VocabTree {
            nodes: self.nodes,
            params: TreeParams::default(),
            stats: BuildStats::default(),
        };
        tree.validate()?;
        Ok((tree, self.stats))
    }
}

/// A clip's leaf counts, from its units: (leaf, frames), ascending.
pub fn leaf_counts(tree: &VocabTree, units: &[Unit]) -> Vec<(u32, u64)> {
    let mut m: BTreeMap<u32, u64> = BTreeMap::new();
    for u in units {
        *m.entry(tree.descend(u.core_pose())).or_insert(0) += u.count as u64;
    }
    m.into_iter().collect()
}

/// Every node's parent and depth, packed: 8 bytes a node where the tree
/// keeps 32, so that counting many clips' nodes from their leaves (a
/// search evaluating clips one by one) reads a quarter of the memory.
pub struct Links {
    links: Vec<(u32, u32)>,
    breadth_first: bool,
}

impl Links {
    pub fn of(tree: &VocabTree) -> Links {
        let links: Vec<(u32, u32)> = tree.nodes.iter().map(|n| (n.parent, n.depth)).collect();
        // Parents and depths never decrease from one node to the next (the
        // root's parent, u32::MAX, is node 0's alone).
        let breadth_first = links
            .windows(2)
            .enumerate()
            .all(|(k, w)| (k == 0 || w[0].0 <= w[1].0) && w[0].1 <= w[1].1);
        Links { links, breadth_first }
    }

    /// Whether the tree is numbered breadth first: then counting a clip's
    /// nodes needs no scratch array.
    pub fn breadth_first(&self) -> bool {
        self.breadth_first
    }
}

/// A clip's node counts (as the core's `scoring::node_counts`) from its
/// leaf counts: each leaf's frames count at the leaf and every ancestor.
/// `scratch` has one zero per node and is left so (a tree not numbered
/// breadth first needs it; it may be empty otherwise).
pub fn node_counts_of_leaves(tree: &VocabTree, leaves: &[(u32, u64)], scratch: &mut [u64]) -> Vec<(u32, u64)> {
    node_counts_linked(tree, None, leaves, scratch)
}

/// As [`node_counts_of_leaves`], reading parents and depths from the
/// tree's [`Links`] (ignored when they are not as many as its nodes).
pub fn node_counts_of_leaves_linked(
    tree: &VocabTree,
    links: &Links,
    leaves: &[(u32, u64)],
    scratch: &mut [u64],
) -> Vec<(u32, u64)> {
    node_counts_linked(
        tree,
        Some(links).filter(|l| l.links.len() == tree.nodes.len()),
        leaves,
        scratch,
    )
}

fn node_counts_linked(
    tree: &VocabTree,
    links: Option<&Links>,
    leaves: &[(u32, u64)],
    scratch: &mut [u64],
) -> Vec<(u32, u64)> {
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
        return node_counts_linked(tree, links, &merged, scratch);
    }
    let found = match links {
        Some(l) => counts_by_levels(|i| l.links.get(i as usize).copied(), leaves),
        None => counts_by_levels(|i| tree.nodes.get(i as usize).map(|n| (n.parent, n.depth)), leaves),
    };
    if let Some(out) = found {
        return out;
    }
    // Another numbering: each leaf walks to the root, and the ancestors
    // (far fewer than the leaves) are sorted and merged with them.
    let mut own = Vec::new();
    let scratch = if scratch.len() >= tree.nodes.len() {
        scratch
    } else {
        own.resize(tree.nodes.len(), 0);
        &mut own[..]
    };
    let mut inner = Vec::with_capacity(leaves.len());
    for &(leaf, m) in leaves {
        for i in tree.ancestors(leaf).skip(1) {
            if scratch[i as usize] == 0 {
                inner.push(i);
            }
            scratch[i as usize] += m;
        }
    }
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

/// The node counts above ascending leaves for a tree numbered breadth
/// first (as `VocabTree::build` numbers it): there a node's number grows
/// with its depth, and a node's parent never follows the parent of a later
/// node. So the leaves, ascending, come depth after depth; the parents of
/// one depth's ascending list are ascending once equal neighbours merge,
/// and merge with the leaves of the depth above; and the lists, depth 0
/// first, are the answer in order. Each node is visited once, from the
/// deepest up: no walk to the root from every leaf, no sort. `None` when
/// the tree is not so numbered (an imported tree may not be). `leaves`
/// must be ascending with counts > 0.
/// `link(i)`: node i's parent and depth.
fn counts_by_levels(link: impl Fn(u32) -> Option<(u32, u32)>, leaves: &[(u32, u64)]) -> Option<Vec<(u32, u64)>> {
    use crate::vocabtree::NO_PARENT;
    let depth = |i: u32| link(i).map(|l| l.1);
    // The leaves of each depth: `leaves[cut[d]..cut[d + 1]]`.
    let Some(&(last_leaf, _)) = leaves.last() else {
        return Some(Vec::new());
    };
    let deepest = depth(last_leaf)?;
    let mut cut = vec![0usize; deepest as usize + 2];
    let mut last = 0;
    for (k, &(i, _)) in leaves.iter().enumerate() {
        let d = depth(i)?;
        if d < last {
            return None;
        }
        for c in &mut cut[last as usize + 1..=d as usize] {
            *c = k;
        }
        last = d;
    }
    *cut.last_mut()? = leaves.len();
    // Depth by depth from the deepest: `lists` holds them one after the
    // other, `at[j]` where the list of depth `deepest - j` begins.
    let mut lists: Vec<(u32, u64)> = Vec::with_capacity(2 * leaves.len() + deepest as usize);
    let mut at: Vec<usize> = Vec::with_capacity(deepest as usize + 2);
    let mut up: Vec<(u32, u64)> = Vec::with_capacity(leaves.len());
    for d in (0..=deepest as usize).rev() {
        up.clear();
        for &(i, m) in &lists[at.last().copied().unwrap_or(0)..] {
            let p = link(i)?.0;
            if p == NO_PARENT {
                return None;
            }
            match up.last_mut() {
                Some(last) if last.0 == p => last.1 += m,
                Some(last) if last.0 > p => return None,
                _ => up.push((p, m)),
            }
        }
        at.push(lists.len());
        merge_summed(&up, &leaves[cut[d]..cut[d + 1]], &mut lists);
    }
    // Depth 0 first; each list's nodes must precede the next list's.
    let mut out: Vec<(u32, u64)> = Vec::with_capacity(lists.len());
    let mut end = lists.len();
    for &begin in at.iter().rev() {
        let list = &lists[begin..end];
        if let (Some(a), Some(b)) = (out.last(), list.first()) {
            if a.0 >= b.0 {
                return None;
            }
        }
        out.extend_from_slice(list);
        end = begin;
    }
    Some(out)
}

/// Two ascending lists merged onto the end of `out`, the counts of a node
/// in both summed.
fn merge_summed(a: &[(u32, u64)], b: &[(u32, u64)], out: &mut Vec<(u32, u64)>) {
    let (mut x, mut y) = (0, 0);
    while x < a.len() && y < b.len() {
        let (i, j) = (a[x].0, b[y].0);
        if i < j {
            out.push(a[x]);
            x += 1;
        } else if j < i {
            out.push(b[y]);
            y += 1;
        } else {
            out.push((i, a[x].1 + b[y].1));
            x += 1;
            y += 1;
        }
    }
    out.extend_from_slice(&a[x..]);
    out.extend_from_slice(&b[y..]);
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

    /// A tree of the nodes given as (parent, first child, children, depth).
    fn hand_tree(nodes: &[(u32, u32, u32, u32)]) -> VocabTree {
        let nodes = nodes
            .iter()
            .map(|&(parent, first_child, num_children, depth)| Node {
                exemplar: Pose::from_bits_truncate(u64::from(first_child) * 7 + u64::from(parent)),
                parent,
                first_child,
                num_children,
                depth,
                build_frames: 1,
            })
            .collect();
        VocabTree {
            nodes,
            params: TreeParams::default(),
            stats: BuildStats::default(),
        }
    }

    /// A valid tree not numbered breadth first (node 2's children precede
    /// node 1's): the pass by levels declines, the counts are still right.
    #[test]
    fn a_tree_not_breadth_first_counts_by_sorting() {
        use crate::vocabtree::NO_PARENT;
        let tree = hand_tree(&[
            (NO_PARENT, 1, 2, 0),
            (0, 5, 2, 1),
            (0, 3, 2, 1),
            (2, 0, 0, 2),
            (2, 0, 0, 2),
            (1, 0, 0, 2),
            (1, 0, 0, 2),
        ]);
        tree.validate().unwrap();
        let leaves = [(3u32, 2u64), (4, 1), (5, 4), (6, 8)];
        let mut scratch = vec![0; tree.nodes.len()];
        assert_eq!(counts_by_levels(tree_links(&tree), &leaves), None);
        let links = Links::of(&tree);
        assert!(!links.breadth_first());
        // Without a scratch array of its own, the walk takes one.
        assert_eq!(
            node_counts_of_leaves_linked(&tree, &links, &leaves, &mut []),
            vec![(0, 15), (1, 12), (2, 3), (3, 2), (4, 1), (5, 4), (6, 8)]
        );
        assert_eq!(
            node_counts_of_leaves(&tree, &leaves, &mut scratch),
            vec![(0, 15), (1, 12), (2, 3), (3, 2), (4, 1), (5, 4), (6, 8)]
        );
    }

    /// Leaves at two depths in a tree numbered breadth first: the root is
    /// in two levels (above leaf 1, and above leaves 3 and 4 through 2),
    /// and its counts are summed once.
    #[test]
    fn levels_of_leaves_at_different_depths_merge() {
        use crate::vocabtree::NO_PARENT;
        let tree = hand_tree(&[
            (NO_PARENT, 1, 2, 0),
            (0, 0, 0, 1),
            (0, 3, 2, 1),
            (2, 0, 0, 2),
            (2, 0, 0, 2),
        ]);
        tree.validate().unwrap();
        let leaves = [(1u32, 5u64), (3, 2), (4, 1)];
        let want = vec![(0, 8), (1, 5), (2, 3), (3, 2), (4, 1)];
        assert_eq!(counts_by_levels(tree_links(&tree), &leaves), Some(want.clone()));
        let mut scratch = vec![0; tree.nodes.len()];
        assert_eq!(node_counts_of_leaves(&tree, &leaves, &mut scratch), want);
        // One leaf, the root: no level above it.
        assert_eq!(counts_by_levels(tree_links(&tree), &[(0, 4)]), Some(vec![(0, 4)]));
    }

    fn tree_links(tree: &VocabTree) -> impl Fn(u32) -> Option<(u32, u32)> + '_ {
        |i| tree.nodes.get(i as usize).map(|n| (n.parent, n.depth))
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
            let links = Links::of(&tree);
            prop_assert!(links.breadth_first());
            prop_assert_eq!(&node_counts_of_leaves_linked(&tree, &links, &leaves, &mut []), &want);
            // A built tree is numbered breadth first: the pass by levels
            // applies.
            prop_assert_eq!(counts_by_levels(tree_links(&tree), &leaves), Some(want));
            prop_assert!(scratch.iter().all(|&v| v == 0));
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
