//! Rigs and their mapping onto the 22 canonical joints (`features.md` §4).
//!
//! * [`rig`]: the format-independent skeleton ([`Rig`]) and its lookups.
//! * [`mapping`]: the automatic and user mappings onto canonical joints
//!   ([`resolve`], [`ResolvedMapping`], [`FramePlan`]).
//! * [`diagnose`]: what the rules find in a rig they cannot map.
//! * [`orientation`]: up axis and handedness ([`UpAxis`], [`UpVotes`],
//!   [`Handedness`]).
//!
//! A [`Rig`] is a format-independent description of a skeleton: its points
//! (BVH joints and End Sites, or the ASF root and bone end points) with
//! parents and rest offsets. [`resolve`] decides, for each canonical
//! [`Joint`], where its position comes from (a [`Source`]), either
//! automatically from the joint names of a known rig family or from a
//! user-supplied [`SkeletonMapping`]; [`ResolvedMapping::build`] then turns
//! per-frame rig positions into a [`CanonicalMotion`].
//!
//! # Automatic mapping
//!
//! Names are compared after stripping any namespace prefix up to the last
//! `:` (`mixamorig:Hips`, `mixamorig1:Hips` → `Hips`) and a 3ds Max Biped
//! prefix (`Bip01 `, `Bip01_`), ignoring ASCII case, with a space and an
//! underscore taken as the same character (`Bip01 L Thigh` is `L_Thigh`).
//!
//! A rig whose joints carry the canonical names themselves (`lhip`, `lknee`,
//! …, all twelve limb joints at least) is the `canonical` family: each
//! canonical joint is the joint of its name when the rig has it, and only
//! the joints it lacks follow the rules below.
//! Each canonical joint has a list of candidate names, tried in order; the
//! lists cover generic/Mixamo BVH (`Hips`, `LeftUpLeg`, `LeftArm`, …), the
//! Bandai Namco rig (`UpperLeg_L`, `UpperArm_L`, …), the iClone
//! `CC_Base_*` rig and CMU/HDM05 ASF bones. The decisions, following
//! `features.md` §4 and the choices of `reference-poses.md`:
//!
//! * **root** is `Hips` (Bandai: *not* `joint_Root`, a constant reference
//!   node), `CC_Base_Hip` (iClone; `RL_BoneRoot` is ignored), `Pelvis`,
//!   MakeHuman's `spine05` (the pelvis joint; the default rig's `root` bone
//!   starts 7 cm behind it), MHX's `root`, or the ASF root.
//! * **hips, knees, ankles** are the thigh, shin and foot joints (`LeftUpLeg`,
//!   `LeftLeg`, `LeftFoot`; `UpperLeg_L`, `LowerLeg_L`, `Foot_L`;
//!   `CC_Base_L_Thigh`, `_Calf`, `_Foot`). ASF: the ends of `lhipjoint`,
//!   `lfemur`, `ltibia`.
//! * **toes**, in order of preference: a tip joint (`LeftToe_End`, or the End
//!   Site under `CC_Base_L_MidToe1`, even though that End Site has zero
//!   length); the End Site of the toe base if it has length; the toe base
//!   itself (Bandai `Toes_L`, the ball of the foot). ASF: end of `ltoes`.
//! * **chest** is the joint named `Chest`, `Spine2` or `CC_Base_Spine02`,
//!   otherwise the parent of the neck, passing over joints that lie on the
//!   neck (cgspeed's CMU conversions put `Neck` on `Spine1`: their chest
//!   is `Spine`). ASF: end of `upperback`.
//! * **belly** is `Spine1` if it lies strictly between root and chest;
//!   otherwise the middle joint of the chain strictly between them (for a
//!   chain of k joints counted from the root, index k/2, i.e. the upper one
//!   of two; joints lying on the root or the chest do not count); otherwise
//!   the midpoint of root and chest. ASF: end of
//!   `lowerback`.
//! * **neck** is `Neck` (iClone `CC_Base_NeckTwist01`), **head** is `Head`.
//!   ASF: ends of `thorax` and `upperneck`.
//! * **headtop**: `HeadTop_End`; else the Head's End Site if it has length;
//!   else synthesised. ASF: end of `head`.
//! * **shoulders** are the upper-arm joints (`LeftArm`, `UpperArm_L`,
//!   `CC_Base_L_Upperarm`; never the clavicle `LeftShoulder`/`Shoulder_L`),
//!   **elbows** the forearm joints, **wrists** the hand joints. ASF: ends of
//!   `lclavicle`, `lhumerus` and `lwrist` (not `lradius`; used only when an
//!   ASF has no `lwrist` bone).
//! * **fingers**: `LeftHandMiddle1` or `CC_Base_L_Mid1`; else the descendant
//!   of the wrist whose distance from the wrist on frame 1 is nearest 0.4 hl
//!   (points coinciding with the wrist, such as zero-length End Sites, do not
//!   count); else synthesised. ASF: end of `lfingers`.
//!
//! # Synthesised points (`features.md` §4), with hl = |rshoulder − relbow| on frame 1
//!
//! * headtop = neck + 1.0·hl·unit(head − neck)
//! * fingers = wrist + 0.4·hl·unit(wrist − elbow)
//! * toe tip (only on request, see [`SkeletonMapping`]) = toe base +
//!   0.3·hl·unit(toe base − ankle)

pub mod diagnose;
pub mod mapping;
pub mod orientation;
pub mod rig;

pub use diagnose::*;
pub use mapping::*;
pub use orientation::*;
pub use rig::*;

use crate::canonical::{Frame, Joint, Vec3};

pub(crate) use crate::geom::{norm, sub};

/// `p + k·unit(d)`; `p` when `d` is zero.
pub(crate) fn along(p: Vec3, d: Vec3, k: f64) -> Vec3 {
    let n = norm(d);
    if n > 0.0 && n.is_finite() {
        let s = k / n;
        [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]]
    } else {
        p
    }
}

/// The body's forward direction in a frame: left × up, with left = lhip −
/// rhip and up = neck − root (not normalised).
pub(crate) fn body_forward(fr: &Frame) -> Vec3 {
    let left = sub(fr[Joint::LHip.index()], fr[Joint::RHip.index()]);
    let up = sub(fr[Joint::Neck.index()], fr[Joint::Root.index()]);
    [
        left[1] * up[2] - left[2] * up[1],
        left[2] * up[0] - left[0] * up[2],
        left[0] * up[1] - left[1] * up[0],
    ]
}
