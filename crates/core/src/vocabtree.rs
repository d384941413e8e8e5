//! The vocabulary tree: a hierarchical clustering of poses by affinity
//! propagation ([`crate::ap`]), stored as a flat arena.
//!
//! # Layout
//!
//! [`VocabTree::nodes`] is a `Vec<Node>`; node 0 is the root. The children of
//! a node are the contiguous range `first_child .. first_child +
//! num_children` (a leaf has `num_children == 0`), and every node but the
//! root knows its `parent`. Each non-root node keeps its **exemplar** pose
//! (the root's exemplar is the heaviest build pose, unused by descent).
//! This maps directly onto index pages: a node is a fixed-size record and a
//! child range is a pair of integers.
//!
//! # Build
//!
//! [`VocabTree::build`] takes the build frames as weighted poses
//! (`(pose, multiplicity)`) and processes nodes breadth first: a node whose
//! build frames number fewer than `min_node_frames` (20, counted with
//! multiplicity), or that holds a single distinct pose, or that is at
//! `max_depth`, is a leaf. Otherwise its poses are clustered by weighted AP
//! with the preference search (5 to 20 clusters by default); a single
//! cluster makes it a leaf, and K ≥ 2 clusters become K children, ordered by
//! their exemplars' packed value. Each of the node's poses goes to the child
//! it descends to (below), so build and descent partition identically. Each
//! child holds at least its own exemplar, so every child is a strict subset
//! of its parent and the build terminates.
//!
//! [`sample_build_frames`] picks a clip's build frames (the rule is there);
//! [`sample_build_segments`] applies the same rule to the clip's segment
//! sequence (what the evaluation uses by default).
//!
//! # Descent
//!
//! A pose descends from the root, at each inner node to the child whose
//! exemplar is nearest in Hamming distance; a tie goes to the child with the
//! **lowest index**, i.e. the smallest exemplar packed value. Its **path**
//! is the list of nodes from the root (included) to the leaf it reaches.

use crate::ap::{check_interrupts, cluster_poses, distinct_weighted, ApParams};
use crate::pose::Pose;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Sentinel parent of the root.
pub const NO_PARENT: u32 = u32::MAX;

/// One node of the arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Node {
    /// The exemplar pose descent compares against.
    pub exemplar: Pose,
    /// Parent index ([`NO_PARENT`] for the root).
    pub parent: u32,
    /// Index of the first child (0 for a leaf).
    pub first_child: u32,
    /// Number of children (0 for a leaf).
    pub num_children: u32,
    /// Depth: 0 for the root.
    pub depth: u32,
    /// Build frames (with multiplicity) that reached the node.
    pub build_frames: u64,
}

impl Node {
    /// Whether the node has no children.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.num_children == 0
    }
    /// The index range of the children.
    #[inline]
    pub fn children(&self) -> std::ops::Range<u32> {
        self.first_child..self.first_child + self.num_children
    }
}

/// Parameters of the tree build.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TreeParams {
    /// Affinity propagation and its preference search.
    pub ap: ApParams,
    /// A node with fewer build frames than this is a leaf (default 20).
    pub min_node_frames: u64,
    /// Nodes at this depth are leaves (default 32; a safety cap).
    pub max_depth: u32,
}

impl Default for TreeParams {
    fn default() -> Self {
        TreeParams {
            ap: ApParams::default(),
            min_node_frames: 20,
            max_depth: 32,
        }
    }
}

/// What the build did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildStats {
    /// Build frames (with multiplicity).
    pub frames: u64,
    /// Distinct build poses.
    pub distinct: usize,
    /// AP runs, retries included.
    pub ap_runs: usize,
    /// AP iterations over all runs.
    pub ap_iterations: usize,
    /// Nodes clustered by AP.
    pub clustered_nodes: usize,
    /// Clustered nodes whose kept AP run did not converge.
    pub unconverged_nodes: usize,
    /// Clustered nodes that had to be subsampled.
    pub subsampled_nodes: usize,
    /// Clustered nodes whose cluster count fell outside the target range.
    pub off_target_nodes: usize,
    /// Number of leaves.
    pub leaves: usize,
    /// Greatest depth.
    pub depth: u32,
}

/// The vocabulary tree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VocabTree {
    /// The arena; node 0 is the root.
    pub nodes: Vec<Node>,
    /// The parameters it was built with.
    pub params: TreeParams,
    /// What the build did.
    pub stats: BuildStats,
}

/// The build-frame sampling rule.
///
/// A clip of L frames (or segments, when building from segments) gives its
/// frames 0, k, 2k, … with stride k = clamp(⌊L / `min_per_clip`⌋, 1,
/// `max_stride`): 1 in 10 for clips of at least 200 frames, denser for
/// shorter ones so that every clip gives at least min(L, 20) build frames
/// (a clip of 100 frames gives every 5th, one under 40 frames all of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sampling {
    /// Largest stride (default 10).
    pub max_stride: usize,
    /// Frames a clip should give at least (default 20).
    pub min_per_clip: usize,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            max_stride: 10,
            min_per_clip: 20,
        }
    }
}

impl Sampling {
    /// The stride for a clip of `len` frames.
    pub fn stride(&self, len: usize) -> usize {
        (len / self.min_per_clip.max(1)).clamp(1, self.max_stride.max(1))
    }
}

/// A clip's build frames under `sampling`.
pub fn sample_build_frames(poses: &[Pose], sampling: &Sampling) -> Vec<Pose> {
    poses.iter().step_by(sampling.stride(poses.len())).copied().collect()
}

/// A clip's build poses sampled from its **segments** (runs of identical
/// consecutive poses collapsed, [`crate::segment::segment`]) under
/// `sampling`: the rule over the segment sequence, so a pose held still
/// counts once. This is what `pgmotion eval` builds from by default; on
/// hdm05-train it gives rank-weighted 0.919 / mAP 0.900 against 0.909 /
/// 0.888 for [`sample_build_frames`] (docs/retrieval-report.md).
pub fn sample_build_segments(poses: &[Pose], sampling: &Sampling) -> Vec<Pose> {
    let seg: Vec<Pose> = crate::segment::segment(poses).into_iter().map(|s| s.pose).collect();
    sample_build_frames(&seg, sampling)
}

impl VocabTree {
    /// Builds the tree from weighted build poses (duplicates allowed).
    pub fn build(points: &[(Pose, u64)], params: &TreeParams) -> VocabTree {
        VocabTree::build_observed(points, params, &mut |_, _| {})
    }

    /// [`VocabTree::build`] from packed poses and their weights (any
    /// order), reporting progress as [`VocabTree::build_observed`] does.
    pub fn build_weighted(
        points: impl IntoIterator<Item = (u64, u64)>,
        params: &TreeParams,
        progress: &mut dyn FnMut(u64, u64),
    ) -> VocabTree {
        let mut pts: Vec<(Pose, u64)> = points
            .into_iter()
            .map(|(b, w)| (Pose::from_bits_truncate(b), w))
            .collect();
        pts.sort_unstable_by_key(|p| p.0.bits());
        VocabTree::build_observed(&pts, params, progress)
    }

    /// [`VocabTree::build`], calling `progress(done, total)` after each
    /// node: `total` is the build frames (with multiplicity), `done` those
    /// that have reached their leaf (so it ends at `total`). The
    /// computation also calls the thread's interrupt hook
    /// ([`crate::ap::check_interrupts`]) at every node.
    pub fn build_observed(
        points: &[(Pose, u64)],
        params: &TreeParams,
        progress: &mut dyn FnMut(u64, u64),
    ) -> VocabTree {
        let all = distinct_weighted(points);
        let mut stats = BuildStats {
            frames: all.iter().map(|p| p.1).sum(),
            distinct: all.len(),
            ..BuildStats::default()
        };
        let root = Node {
            exemplar: all.first().map_or(Pose::EMPTY, |p| p.0),
            parent: NO_PARENT,
            first_child: 0,
            num_children: 0,
            depth: 0,
            build_frames: stats.frames,
        };
        let mut nodes = vec![root];
        let mut queue: VecDeque<(u32, Vec<(Pose, u64)>)> = VecDeque::new();
        queue.push_back((0, all));
        let total = stats.frames;
        let mut done = 0u64;
        while let Some((id, pts)) = queue.pop_front() {
            check_interrupts();
            let node = nodes[id as usize];
            let frames: u64 = pts.iter().map(|p| p.1).sum();
            if frames < params.min_node_frames || pts.len() <= 1 || node.depth >= params.max_depth {
                done += frames;
                progress(done, total);
                continue;
            }
            let c = cluster_poses(&pts, &params.ap);
            stats.ap_runs += c.runs;
            stats.ap_iterations += c.iterations;
            stats.clustered_nodes += 1;
            stats.unconverged_nodes += usize::from(!c.converged);
            stats.subsampled_nodes += usize::from(c.subsampled);
            let k = c.exemplars.len();
            let lo = params.ap.min_clusters.min(pts.len());
            if k < lo || k > params.ap.max_clusters {
                stats.off_target_nodes += 1;
            }
            if k <= 1 {
                done += frames;
                progress(done, total);
                continue;
            }
            progress(done, total);
            let first = nodes.len() as u32;
            let mut parts: Vec<Vec<(Pose, u64)>> = vec![Vec::new(); k];
            for &(p, w) in &pts {
                parts[nearest_child(&c.exemplars, p)].push((p, w));
            }
            for (j, part) in parts.into_iter().enumerate() {
                let child = nodes.len() as u32;
                nodes.push(Node {
                    exemplar: c.exemplars[j],
                    parent: id,
                    first_child: 0,
                    num_children: 0,
                    depth: node.depth + 1,
                    build_frames: part.iter().map(|p| p.1).sum(),
                });
                queue.push_back((child, part));
            }
            let n = &mut nodes[id as usize];
            n.first_child = first;
            n.num_children = k as u32;
        }
        stats.leaves = nodes.iter().filter(|n| n.is_leaf()).count();
        stats.depth = nodes.iter().map(|n| n.depth).max().unwrap_or(0);
        VocabTree {
            nodes,
            params: params.clone(),
            stats,
        }
    }

    /// Builds from clips' pose sequences, each sampled by `sampling`.
    pub fn build_from_clips<'a, I>(clips: I, sampling: &Sampling, params: &TreeParams) -> VocabTree
    where
        I: IntoIterator<Item = &'a [Pose]>,
    {
        let mut pts: Vec<(Pose, u64)> = Vec::new();
        for c in clips {
            pts.extend(sample_build_frames(c, sampling).into_iter().map(|p| (p, 1)));
        }
        VocabTree::build(&pts, params)
    }

    /// Number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the tree is only a root.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.nodes.len() <= 1
    }

    /// The leaf a pose descends to.
    #[inline]
    pub fn descend(&self, pose: Pose) -> u32 {
        let mut i = 0usize;
        loop {
            let n = &self.nodes[i];
            if n.num_children == 0 {
                return i as u32;
            }
            let first = n.first_child as usize;
            let ch = &self.nodes[first..first + n.num_children as usize];
            let mut best = 0usize;
            let mut bd = u32::MAX;
            for (j, c) in ch.iter().enumerate() {
                let d = c.exemplar.hamming(pose);
                if d < bd {
                    bd = d;
                    best = j;
                }
            }
            i = first + best;
        }
    }

    /// The path of a pose: the nodes from the root (included) to its leaf,
    /// appended to `out` (which is cleared first).
    pub fn path_into(&self, pose: Pose, out: &mut Vec<u32>) {
        out.clear();
        let leaf = self.descend(pose);
        self.leaf_path_into(leaf, out);
    }

    /// The path of a pose, root first.
    pub fn path(&self, pose: Pose) -> Vec<u32> {
        let mut v = Vec::new();
        self.path_into(pose, &mut v);
        v
    }

    /// The nodes from the root to `node` (both included), appended to `out`
    /// (cleared first): what a frame that reached this leaf passes through.
    pub fn leaf_path_into(&self, node: u32, out: &mut Vec<u32>) {
        out.clear();
        out.extend(self.ancestors(node));
        out.reverse();
    }

    /// `node`, its parent, and so on up to the root: the one leaf-to-root
    /// walk.
    pub fn ancestors(&self, node: u32) -> impl Iterator<Item = u32> + '_ {
        std::iter::successors(Some(node), move |&i| {
            let p = self.nodes[i as usize].parent;
            (p != NO_PARENT).then_some(p)
        })
    }

    /// Indices of the leaves, ascending.
    pub fn leaves(&self) -> Vec<u32> {
        (0..self.nodes.len() as u32)
            .filter(|&i| self.nodes[i as usize].is_leaf())
            .collect()
    }

    /// Checks the arena's invariants: root at 0 without parent, children
    /// ranges in bounds and pointing back to their parent, depths
    /// consistent, every node but the root reached exactly once.
    pub fn validate(&self) -> Result<(), String> {
        if self.nodes.is_empty() {
            return Err("tree has no root".into());
        }
        if self.nodes[0].parent != NO_PARENT || self.nodes[0].depth != 0 {
            return Err("node 0 is not a root".into());
        }
        let mut seen = vec![0u8; self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            let end = n.first_child as u64 + n.num_children as u64;
            if end > self.nodes.len() as u64 {
                return Err(format!("node {i}: children out of bounds"));
            }
            for c in n.children() {
                let ch = &self.nodes[c as usize];
                if c as usize <= i || ch.parent != i as u32 || ch.depth != n.depth + 1 {
                    return Err(format!("node {i}: child {c} inconsistent"));
                }
                seen[c as usize] += 1;
            }
        }
        if seen.iter().skip(1).any(|&s| s != 1) {
            return Err("a node is not the child of exactly one node".into());
        }
        Ok(())
    }

    /// The tree as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a tree serializes")
    }

    /// A tree from JSON, validated.
    pub fn from_json(text: &str) -> Result<VocabTree, String> {
        let t: VocabTree = serde_json::from_str(text).map_err(|e| e.to_string())?;
        t.validate()?;
        Ok(t)
    }
}

/// The child a pose goes to among exemplars sorted by packed value: nearest
/// in Hamming distance, ties to the lowest index.
#[inline]
fn nearest_child(exemplars: &[Pose], p: Pose) -> usize {
    crate::ap::nearest(exemplars, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_ends_at_the_build_frames() {
        let pts: Vec<(u64, u64)> = (0..500u64)
            .map(|i| (crate::ap::splitmix64(i) & ((1 << 39) - 1), 1 + i % 3))
            .collect();
        let total: u64 = pts.iter().map(|p| p.1).sum();
        let mut seen: Vec<(u64, u64)> = Vec::new();
        let t = VocabTree::build_weighted(pts.iter().copied(), &TreeParams::default(), &mut |d, n| {
            seen.push((d, n))
        });
        assert!(seen.len() >= t.stats.clustered_nodes, "a report per node");
        assert!(seen.iter().all(|&(_, n)| n == total));
        assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0), "done never decreases");
        assert!(seen.iter().any(|&(d, _)| d > 0 && d < total), "reports before the end");
        assert_eq!(seen.last().copied(), Some((total, total)));
        // The same tree as the plain build.
        let mut sorted: Vec<(Pose, u64)> = pts.iter().map(|&(b, w)| (Pose::from_bits_truncate(b), w)).collect();
        sorted.sort_unstable_by_key(|p| p.0.bits());
        assert_eq!(t, VocabTree::build(&sorted, &TreeParams::default()));
    }

    #[test]
    fn sampling_rule() {
        let s = Sampling::default();
        assert_eq!(s.stride(1000), 10);
        assert_eq!(s.stride(200), 10);
        assert_eq!(s.stride(100), 5);
        assert_eq!(s.stride(39), 1);
        assert_eq!(s.stride(0), 1);
        let poses: Vec<Pose> = (0..100).map(Pose::from_bits_truncate).collect();
        let b = sample_build_frames(&poses, &s);
        assert_eq!(b.len(), 20);
        assert_eq!(b[1], Pose::from_bits_truncate(5));
        // Segments: 100 frames holding 10 poses for 10 frames each are 10
        // segments, all taken (stride 1), whereas frames give every 5th.
        let held: Vec<Pose> = (0..100).map(|i| Pose::from_bits_truncate(i / 10)).collect();
        let seg = sample_build_segments(&held, &s);
        assert_eq!(seg, (0..10).map(Pose::from_bits_truncate).collect::<Vec<_>>());
        assert_eq!(sample_build_frames(&held, &s).len(), 20);
    }
}
