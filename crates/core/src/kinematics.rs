//! Forward kinematics: rig joint rotations and translations per frame to
//! world positions.
//!
//! Both formats compile their skeleton into an [`FkProgram`]: one
//! [`FkNode`] per rig point (BVH joint or End Site, ASF root or bone), with
//! parents before children, each reading its per-frame values from a flat
//! row of channels (one row per frame, the BVH MOTION row or an AMC frame
//! laid out the same way). [`FkProgram::run`] then computes, for every
//! frame, the world position of the requested points only, skipping the
//! rotations that no requested point depends on.
//!
//! Conventions (column vectors, right-handed, angles in the file's unit and
//! scaled by [`FkNode::angle_scale`] to radians):
//! * A node's local rotation is `pre · E₁(θ₁) · E₂(θ₂) · E₃(θ₃) · post`,
//!   where `Eᵢ` are elementary rotations about X, Y or Z in the order of
//!   [`FkNode::rotations`] (leftmost first). BVH lists its channels in
//!   exactly this order (`Zrotation Xrotation Yrotation` is `Rz·Rx·Ry`,
//!   intrinsic); ASF uses `pre = C`, `post = C⁻¹`.
//! * World rotation `R_j = R_parent · L_j` (the root: `R_j = L_j`).
//! * World position, [`OffsetFrame::Parent`] (BVH): `P_j = P_parent +
//!   R_parent · t_j`, the origin of the joint's frame.
//!   [`OffsetFrame::Own`] (ASF): `P_j = P_parent + R_j · t_j`, the bone's
//!   end point. A root (no parent) is at `t_j` in either case.
//! * `t_j` is [`FkNode::offset`], with the components named in
//!   [`FkNode::translation`] replaced by ([`TranslationMode::Replace`],
//!   BVH position channels) or added to ([`TranslationMode::Add`], the ASF
//!   root) the channel values, times [`FkNode::length_scale`].

use crate::canonical::Vec3;

pub use crate::geom::{euler, mat_mul, mat_vec, post_rotate, rotation, transpose, Axis, Mat3, IDENTITY};

/// Where a node's offset is expressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffsetFrame {
    /// BVH: in the parent's frame; the node's position is its joint origin.
    Parent,
    /// ASF: in the node's own (rotated) frame; the position is the bone's end.
    Own,
}

/// How translation channels combine with the offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TranslationMode {
    /// The channel value replaces that offset component (BVH position channels).
    Replace,
    /// The channel value is added to it (ASF root: position + AMC translation).
    Add,
}

/// One rig point in an [`FkProgram`].
#[derive(Debug, Clone, PartialEq)]
pub struct FkNode {
    /// Index of the parent node (always smaller than this node's index).
    pub parent: Option<usize>,
    /// Rest translation (BVH OFFSET, ASF direction·length, ASF root position).
    pub offset: Vec3,
    /// Channel index of the X, Y, Z translation, if animated.
    pub translation: [Option<u32>; 3],
    /// How [`Self::translation`] combines with [`Self::offset`].
    pub translation_mode: TranslationMode,
    /// Factor applied to translation channel values (unit conversion).
    pub length_scale: f64,
    /// Rotation channels, outermost first: (axis, channel index). Up to 3.
    pub rotations: Vec<(Axis, u32)>,
    /// Factor from the file's angle unit to radians.
    pub angle_scale: f64,
    /// Fixed rotation before the channel rotations (ASF `C`).
    pub pre: Option<Mat3>,
    /// Fixed rotation after the channel rotations (ASF `C⁻¹`).
    pub post: Option<Mat3>,
    /// Frame of [`Self::offset`].
    pub offset_frame: OffsetFrame,
}

impl FkNode {
    /// A node with a fixed offset and no channels.
    pub fn fixed(parent: Option<usize>, offset: Vec3, offset_frame: OffsetFrame) -> FkNode {
        FkNode {
            parent,
            offset,
            translation: [None; 3],
            translation_mode: TranslationMode::Replace,
            length_scale: 1.0,
            rotations: Vec::new(),
            angle_scale: 1.0,
            pre: None,
            post: None,
            offset_frame,
        }
    }

    /// True when the node's local rotation can differ from the identity.
    fn rotates(&self) -> bool {
        !self.rotations.is_empty() || self.pre.is_some() || self.post.is_some()
    }
}

/// Why an [`FkProgram`] is inconsistent (a bug in a format reader, never
/// caused by input once the reader validated it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FkProgramError(pub String);

impl std::fmt::Display for FkProgramError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FkProgramError {}

/// A compiled skeleton: nodes in topological order over a channel row of
/// fixed width.
#[derive(Debug, Clone, PartialEq)]
pub struct FkProgram {
    /// The nodes, parents first.
    pub nodes: Vec<FkNode>,
    /// Number of values per frame row.
    pub channels: usize,
}

impl FkProgram {
    /// Checks that parents precede children, channel indices are in range
    /// and there are at most 3 rotations per node.
    pub fn validate(&self) -> Result<(), FkProgramError> {
        for (i, n) in self.nodes.iter().enumerate() {
            if let Some(p) = n.parent {
                if p >= i {
                    return Err(FkProgramError(format!("node {i}: parent {p} does not precede it")));
                }
            }
            if n.rotations.len() > 3 {
                return Err(FkProgramError(format!("node {i}: more than 3 rotations")));
            }
            let chans = n.translation.iter().flatten().chain(n.rotations.iter().map(|(_, c)| c));
            for &c in chans {
                if c as usize >= self.channels {
                    return Err(FkProgramError(format!(
                        "node {i}: channel {c} out of range {}",
                        self.channels
                    )));
                }
            }
        }
        Ok(())
    }

    /// [`Self::validate`], and that the outputs and `values` fit.
    fn check(&self, values: &[f64], frames: usize, outputs: &[usize]) -> Result<(), FkProgramError> {
        self.validate()?;
        let n = self.nodes.len();
        if let Some(&bad) = outputs.iter().find(|&&o| o >= n) {
            return Err(FkProgramError(format!("output {bad} out of range {n}")));
        }
        let need = frames
            .checked_mul(self.channels)
            .ok_or_else(|| FkProgramError("frame data size overflows".into()))?;
        if values.len() < need {
            return Err(FkProgramError(format!(
                "{} values for {frames} frames of {} channels",
                values.len(),
                self.channels
            )));
        }
        Ok(())
    }

    /// World positions of the nodes in `outputs` for every frame of
    /// `values` (`frames` rows of [`Self::channels`] values). Appends
    /// `frames × outputs.len()` positions to `out`, frame-major.
    ///
    /// Fails (without touching `out`) when the program is inconsistent, an
    /// output index is out of range or `values` is too short.
    pub fn run(
        &self,
        values: &[f64],
        frames: usize,
        outputs: &[usize],
        out: &mut Vec<Vec3>,
    ) -> Result<(), FkProgramError> {
        self.check(values, frames, outputs)?;
        out.reserve(frames.saturating_mul(outputs.len()));
        self.run_checked(values, frames, outputs, |pos| out.extend_from_slice(pos));
        Ok(())
    }

    /// [`Self::run`], handing each frame's positions (of the nodes in
    /// `outputs`, in that order) to `sink`, in frame order, instead of
    /// collecting them. Fails (before calling `sink`) as [`Self::run`].
    pub fn run_with(
        &self,
        values: &[f64],
        frames: usize,
        outputs: &[usize],
        sink: impl FnMut(&[Vec3]),
    ) -> Result<(), FkProgramError> {
        self.check(values, frames, outputs)?;
        self.run_checked(values, frames, outputs, sink);
        Ok(())
    }

    /// [`Self::run_with`] once [`Self::check`] passed.
    fn run_checked(&self, values: &[f64], frames: usize, outputs: &[usize], mut sink: impl FnMut(&[Vec3])) {
        let n = self.nodes.len();
        // Which positions and rotations are needed (reverse topological pass).
        let mut need_pos = vec![false; n];
        let mut need_rot = vec![false; n];
        for &o in outputs {
            need_pos[o] = true;
        }
        for i in (0..n).rev() {
            let node = &self.nodes[i];
            if node.offset_frame == OffsetFrame::Own && need_pos[i] {
                need_rot[i] = true;
            }
            if let Some(p) = node.parent {
                if need_pos[i] {
                    need_pos[p] = true;
                    if node.offset_frame == OffsetFrame::Parent {
                        need_rot[p] = true;
                    }
                }
                if need_rot[i] {
                    need_rot[p] = true;
                }
            }
        }
        // The work per frame, compiled once: one step per node that is
        // needed, with its inputs resolved.
        let mut steps: Vec<Step> = Vec::new();
        let mut angles: Vec<(Axis, usize, f64)> = Vec::new();
        for i in (0..n).filter(|&i| need_pos[i] || need_rot[i]) {
            let node = &self.nodes[i];
            let mut rots = [(Axis::X, 0usize); 3];
            let mut nrot = 0;
            if need_rot[i] {
                for (slot, &(a, c)) in rots.iter_mut().zip(&node.rotations) {
                    *slot = (a, angles.len());
                    angles.push((a, c as usize, node.angle_scale));
                    nrot += 1;
                }
            }
            steps.push(Step {
                node: i,
                parent: node.parent,
                offset: node.offset,
                translation: node.translation.map(|c| c.map(|c| c as usize)),
                add: node.translation_mode == TranslationMode::Add,
                length_scale: node.length_scale,
                rots,
                nrot,
                pre: node.pre,
                post: node.post,
                rotates: node.rotates(),
                need_rot: need_rot[i],
                need_pos: need_pos[i],
                own_frame: node.offset_frame == OffsetFrame::Own,
            });
        }

        // Programs without fixed rotations, own-frame offsets or added
        // translations (BVH) run a copy of the loop without those tests.
        let simple = steps
            .iter()
            .all(|st| st.pre.is_none() && st.post.is_none() && !st.own_frame && !st.add);
        if simple {
            self.frames::<true>(&steps, &angles, values, frames, outputs, &mut sink);
        } else {
            self.frames::<false>(&steps, &angles, values, frames, outputs, &mut sink);
        }
    }

    /// The frame loop of [`Self::run_checked`]; `SIMPLE` when no step has
    /// `pre`, `post`, `own_frame` or `add`.
    fn frames<const SIMPLE: bool>(
        &self,
        steps: &[Step],
        angles: &[(Axis, usize, f64)],
        values: &[f64],
        frames: usize,
        outputs: &[usize],
        sink: &mut impl FnMut(&[Vec3]),
    ) {
        let n = self.nodes.len();
        // The two frames' outputs.
        let mut frame_out = vec![[0.0; 3]; outputs.len()];
        let mut frame_out2 = vec![[0.0; 3]; outputs.len()];
        // Two frames at a time, each matrix element and coordinate a pair
        // (frame f, frame f + 1), so that the arithmetic is done on pairs:
        // the same products and sums, element by element and in the same
        // order, as [`post_rotate`], [`mat_mul`] and [`mat_vec`]. A last odd
        // frame is paired with itself.
        let mut pos = vec![[[0.0; 2]; 3]; n];
        let mut rot = vec![M2::IDENTITY; n];
        // The sines and cosines of the two frames' angles, all computed
        // before the matrices (so that no call interrupts the products).
        let mut sc = vec![([0.0; 2], [1.0; 2]); angles.len()];
        let mut f = 0;
        while f < frames {
            let g = if f + 1 < frames { f + 1 } else { f };
            let rows = [
                &values[f * self.channels..(f + 1) * self.channels],
                &values[g * self.channels..(g + 1) * self.channels],
            ];
            // (A last frame paired with itself needs its values once.)
            let lanes = if g == f { 1 } else { 2 };
            for (x, &(_, c, scale)) in sc.iter_mut().zip(angles) {
                for (lane, row) in rows.iter().enumerate().take(lanes) {
                    let a = row[c] * scale;
                    // sin(±0) = ±0 and cos(±0) = 1 exactly: no call for the
                    // zero angles of constant channels.
                    let (s, co) = if a == 0.0 { (a, 1.0) } else { a.sin_cos() };
                    x.0[lane] = s;
                    x.1[lane] = co;
                }
                if lanes == 1 {
                    x.0[1] = x.0[0];
                    x.1[1] = x.1[0];
                }
            }
            for st in steps {
                // Translation.
                let mut t = [[st.offset[0]; 2], [st.offset[1]; 2], [st.offset[2]; 2]];
                for (k, ch) in st.translation.iter().enumerate() {
                    if let Some(c) = *ch {
                        for (lane, row) in rows.iter().enumerate() {
                            let v = row[c] * st.length_scale;
                            if !SIMPLE && st.add {
                                t[k][lane] += v;
                            } else {
                                t[k][lane] = v;
                            }
                        }
                    }
                }
                // Parents precede their children: the parent's rotation is
                // read in place (no copy of it).
                let (done, rest) = rot.split_at_mut(st.node);
                let parent_rot: &M2 = match st.parent {
                    Some(p) => &done[p],
                    None => &M2::IDENTITY,
                };
                // Rotation.
                if st.need_rot {
                    let mut r = *parent_rot;
                    if st.rotates {
                        if let (false, Some(pre)) = (SIMPLE, &st.pre) {
                            r = r.mul(pre);
                        }
                        for &(axis, a) in st.rots.iter().take(st.nrot) {
                            if let Some(&(s, co)) = sc.get(a) {
                                r.post_rotate(axis, s, co);
                            }
                        }
                        if let (false, Some(post)) = (SIMPLE, &st.post) {
                            r = r.mul(post);
                        }
                    }
                    rest[0] = r;
                }
                if st.need_pos {
                    pos[st.node] = match st.parent {
                        None => t,
                        Some(p) => {
                            let frame_rot = if !SIMPLE && st.own_frame { &rest[0] } else { parent_rot };
                            let d = frame_rot.apply(&t);
                            let q = pos[p];
                            [add2(q[0], d[0]), add2(q[1], d[1]), add2(q[2], d[2])]
                        }
                    };
                }
            }
            for ((x0, x1), &o) in frame_out.iter_mut().zip(frame_out2.iter_mut()).zip(outputs) {
                let p = pos[o];
                *x0 = [p[0][0], p[1][0], p[2][0]];
                *x1 = [p[0][1], p[1][1], p[2][1]];
            }
            sink(&frame_out);
            if g != f {
                sink(&frame_out2);
            }
            f += 2;
        }
    }
}

/// A value of two frames.
type P2 = [f64; 2];

#[inline(always)]
fn add2(a: P2, b: P2) -> P2 {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline(always)]
fn sub2(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline(always)]
fn mul2(a: P2, b: P2) -> P2 {
    [a[0] * b[0], a[1] * b[1]]
}

#[inline(always)]
fn scale2(a: P2, k: f64) -> P2 {
    [a[0] * k, a[1] * k]
}

/// A [`Mat3`] of two frames: `m[row][col]` is a pair.
#[derive(Clone, Copy)]
struct M2([[P2; 3]; 3]);

impl M2 {
    const IDENTITY: M2 = M2([
        [[1.0; 2], [0.0; 2], [0.0; 2]],
        [[0.0; 2], [1.0; 2], [0.0; 2]],
        [[0.0; 2], [0.0; 2], [1.0; 2]],
    ]);

    /// [`post_rotate`].
    #[inline(always)]
    fn post_rotate(&mut self, axis: Axis, s: P2, c: P2) {
        // Constant column indices in each arm, so that the matrix stays in
        // registers (see `post_rotate`).
        match axis {
            Axis::X => self.mix::<1, 2>(s, c),
            Axis::Y => self.mix::<2, 0>(s, c),
            Axis::Z => self.mix::<0, 1>(s, c),
        }
    }

    /// [`mix_columns`] on pairs.
    #[inline(always)]
    fn mix<const I: usize, const J: usize>(&mut self, s: P2, c: P2) {
        for row in self.0.iter_mut() {
            let a = row[I];
            let b = row[J];
            row[I] = add2(mul2(c, a), mul2(s, b));
            row[J] = sub2(mul2(c, b), mul2(s, a));
        }
    }

    /// [`mat_mul`]`(self, m)`.
    #[inline(always)]
    fn mul(&self, m: &Mat3) -> M2 {
        let mut out = [[[0.0; 2]; 3]; 3];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                let a = &self.0[r];
                *v = add2(
                    add2(scale2(a[0], m[0][c]), scale2(a[1], m[1][c])),
                    scale2(a[2], m[2][c]),
                );
            }
        }
        M2(out)
    }

    /// [`mat_vec`]`(self, v)`.
    #[inline(always)]
    fn apply(&self, v: &[P2; 3]) -> [P2; 3] {
        let row = |r: usize| {
            let a = &self.0[r];
            add2(add2(mul2(a[0], v[0]), mul2(a[1], v[1])), mul2(a[2], v[2]))
        };
        [row(0), row(1), row(2)]
    }
}

/// One needed node of [`FkProgram::run`], its inputs resolved.
struct Step {
    node: usize,
    parent: Option<usize>,
    offset: Vec3,
    translation: [Option<usize>; 3],
    add: bool,
    length_scale: f64,
    /// Its rotations: the axis and the angle's place in the frame's list
    /// of angles (none when its rotation is not needed).
    rots: [(Axis, usize); 3],
    nrot: usize,
    pre: Option<Mat3>,
    post: Option<Mat3>,
    rotates: bool,
    need_rot: bool,
    need_pos: bool,
    own_frame: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-9)
    }

    #[test]
    fn two_bone_chain_parent_frame() {
        // Root at channel position, rotating 90° about Z; child offset (1,0,0)
        // lands at root + (0,1,0); grandchild offset (0,2,0) in the child's
        // frame, which is rotated by 90° + 90° about Z in total → (0,−2,0).
        let deg = std::f64::consts::PI / 180.0;
        let mut root = FkNode::fixed(None, [0.0; 3], OffsetFrame::Parent);
        root.translation = [Some(0), Some(1), Some(2)];
        root.rotations = vec![(Axis::Z, 3)];
        root.angle_scale = deg;
        let mut child = FkNode::fixed(Some(0), [1.0, 0.0, 0.0], OffsetFrame::Parent);
        child.rotations = vec![(Axis::Z, 4)];
        child.angle_scale = deg;
        let tip = FkNode::fixed(Some(1), [0.0, 2.0, 0.0], OffsetFrame::Parent);
        let prog = FkProgram {
            nodes: vec![root, child, tip],
            channels: 5,
        };
        let mut out = Vec::new();
        prog.run(&[10.0, 20.0, 30.0, 90.0, 90.0], 1, &[0, 1, 2], &mut out)
            .unwrap();
        assert!(close(out[0], [10.0, 20.0, 30.0]));
        assert!(close(out[1], [10.0, 21.0, 30.0]));
        assert!(close(out[2], [10.0, 19.0, 30.0]));
    }

    #[test]
    fn own_frame_offsets_use_the_node_rotation() {
        // ASF style: a bone rotated 90° about Y carries its own direction.
        let mut root = FkNode::fixed(None, [1.0, 0.0, 0.0], OffsetFrame::Own);
        root.translation = [Some(0), None, None];
        root.translation_mode = TranslationMode::Add;
        let mut bone = FkNode::fixed(Some(0), [0.0, 0.0, 3.0], OffsetFrame::Own);
        bone.rotations = vec![(Axis::Y, 1)];
        let prog = FkProgram {
            nodes: vec![root, bone],
            channels: 2,
        };
        let mut out = Vec::new();
        prog.run(&[2.0, std::f64::consts::FRAC_PI_2], 1, &[0, 1], &mut out)
            .unwrap();
        assert!(close(out[0], [3.0, 0.0, 0.0]));
        assert!(close(out[1], [6.0, 0.0, 0.0]));
    }

    #[test]
    fn rejects_inconsistent_programs() {
        let bad = FkProgram {
            nodes: vec![FkNode::fixed(Some(0), [0.0; 3], OffsetFrame::Parent)],
            channels: 0,
        };
        assert!(bad.validate().is_err());
        let ok = FkProgram {
            nodes: vec![FkNode::fixed(None, [0.0; 3], OffsetFrame::Parent)],
            channels: 1,
        };
        let mut out = Vec::new();
        assert!(ok.run(&[], 1, &[0], &mut out).is_err());
        assert!(ok.run(&[0.0], 1, &[1], &mut out).is_err());
        assert!(out.is_empty());
    }
}
