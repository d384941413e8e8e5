//! Mapping a [`Rig`] onto the 22 canonical joints: the automatic rules,
//! user mappings and the per-frame plan (see the module documentation of
//! [`crate::skeleton`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::rig::{base_name, Rig, RigKind};
use super::{along, body_forward, norm, sub};
use crate::canonical::{CanonicalMotion, Frame, Joint, Vec3, JOINT_COUNT};
use crate::formats::{ErrorKind, MotionError};

/// A user-supplied mapping: canonical joint name (`features.md` §1, e.g.
/// `"lshoulder"`) → rig joint name (as in the file, or without its
/// namespace prefix; BVH End Sites as `"<parent>/End Site"`; ASF: the bone
/// whose end point is meant, or `"root"`).
///
/// JSON form: `{"root": "pelvis", "lshoulder": "L_UpArm", …}`.
///
/// Canonical joints left out are resolved by the automatic rules; those the
/// rules cannot find either are reported in the error. The value
/// `"synthesised"` (or `"synthesized"`) asks for the synthesised point: for
/// headtop and fingers the rule of `features.md` §4; for toes the toe tip
/// 0.3 hl past the automatically found toe base along ankle → toe base.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SkeletonMapping {
    /// Canonical name → rig joint name.
    pub joints: BTreeMap<String, String>,
}

impl SkeletonMapping {
    /// Reads the JSON form from a file (the CLI's `--mapping FILE.json`).
    pub fn from_path(path: &std::path::Path) -> Result<SkeletonMapping, MotionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| MotionError::new(ErrorKind::Io, format!("cannot read mapping {}: {e}", path.display())))?;
        SkeletonMapping::from_json(&text).map_err(|e| e.in_file(path.display().to_string()))
    }

    /// Parses the JSON form.
    pub fn from_json(text: &str) -> Result<SkeletonMapping, MotionError> {
        serde_json::from_str(text).map_err(|e| {
            MotionError::at(
                ErrorKind::Mapping,
                e.line(),
                e.column(),
                format!("skeleton mapping is not a JSON object of strings: {e}"),
            )
        })
    }
}

/// The canonical joint named `name` (its [`Joint::name`], any case).
pub fn joint_by_name(name: &str) -> Option<Joint> {
    Joint::ALL.iter().copied().find(|j| j.name().eq_ignore_ascii_case(name))
}

/// Where a canonical joint's position comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// A rig point.
    Point(usize),
    /// The midpoint of two rig points (belly without a spine joint).
    Midpoint(usize, usize),
    /// neck + 1.0·hl·unit(head − neck).
    HeadTop,
    /// wrist + 0.4·hl·unit(wrist − elbow), same side as the joint.
    Fingers,
    /// base + 0.3·hl·unit(base − ankle), same side as the joint.
    ToeTip(usize),
    /// A toe tip for a rig without toes: ankle + [`FOOT_FACTOR`]·hl·unit(f),
    /// where f is the body's forward direction (left × up, left = lhip −
    /// rhip, up = neck − root) made perpendicular to the shin (knee →
    /// ankle), same side as the joint.
    FootTip,
}

/// A complete decision for all 22 canonical joints.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedMapping {
    /// Which rule set was used: `"bandai"`, `"hdm05-asf"`, `"iclone-cc-base"`,
    /// `"mixamo"`, `"generic-bvh"` or `"user"`.
    pub label: String,
    /// Indexed by [`Joint::index`].
    pub sources: [Source; JOINT_COUNT],
    /// (canonical name, source description) for each joint, in joint order.
    pub mapped: Vec<(String, String)>,
    /// hl = |rshoulder − relbow| on frame 1, as used for synthesis.
    pub hl: f64,
    /// Derivations: canonical joints not taken from a rig joint of the same
    /// meaning (toes from an End Site, a synthesised point, the neck from
    /// the head's parent, chest and belly from the spine chain, a limb
    /// decided by its chain rather than by its names).
    pub notes: Vec<String>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    L,
    R,
}

fn side_of(j: Joint) -> Side {
    match j {
        Joint::RHip
        | Joint::RKnee
        | Joint::RAnkle
        | Joint::RToes
        | Joint::RShoulder
        | Joint::RElbow
        | Joint::RWrist
        | Joint::RFingers => Side::R,
        _ => Side::L,
    }
}

/// Expands `{Side}` → Left/Right, `{side}` → left/right, `{S}` → L/R and
/// `{s}` → l/r in `template`, into `out` (cleared first).
fn expand_into(template: &str, side: Side, out: &mut String) {
    let (long, s) = match side {
        Side::L => ("Left", "L"),
        Side::R => ("Right", "R"),
    };
    let (long_lc, s_lc) = match side {
        Side::L => ("left", "l"),
        Side::R => ("right", "r"),
    };
    out.clear();
    // One pass over the template's bytes ('{' is ASCII, so the cuts are
    // character boundaries).
    let t = template.as_bytes();
    let (mut i, mut copied) = (0, 0);
    while let Some(&c) = t.get(i) {
        if c != b'{' {
            i += 1;
            continue;
        }
        let tail = &t[i..];
        let (sub, skip) = if tail.starts_with(b"{Side}") {
            (long, 6)
        } else if tail.starts_with(b"{side}") {
            (long_lc, 6)
        } else if tail.starts_with(b"{S}") {
            (s, 3)
        } else if tail.starts_with(b"{s}") {
            (s_lc, 3)
        } else {
            ("{", 1)
        };
        out.push_str(template.get(copied..i).unwrap_or(""));
        out.push_str(sub);
        i += skip;
        copied = i;
    }
    out.push_str(template.get(copied..).unwrap_or(""));
}

/// A rig with the [`auto_base`] name of every point worked out once, for
/// the many lookups of the automatic mapping (about a hundred candidate
/// names per rig). Its [`Names::find`] is [`Rig::find`] on those names.
struct Names<'a> {
    rig: &'a Rig,
    bases: Vec<&'a str>,
    /// Their lengths, to pass over most of them quickly.
    lens: Vec<usize>,
}

/// Prefixes of 3ds Max Biped rigs (Truebones and many game exports):
/// `Bip01_L_Thigh` is matched as `L_Thigh`.
const BIPED_PREFIXES: &[&str] = &["Bip01 ", "Bip001 ", "Bip01_", "Bip001_"];

/// The name the automatic rules match: [`base_name`] without a Biped
/// prefix.
fn auto_base(name: &str) -> &str {
    let b = base_name(name);
    for p in BIPED_PREFIXES {
        if b.len() > p.len() && b.get(..p.len()).is_some_and(|h| h.eq_ignore_ascii_case(p)) {
            return b.get(p.len()..).unwrap_or(b);
        }
    }
    b
}

/// `a` and `b` equal ignoring ASCII case, with `' '` and `'_'` taken as
/// the same byte.
fn same_name(a: &str, b: &str) -> bool {
    let norm = |c: u8| if c == b' ' { b'_' } else { c.to_ascii_lowercase() };
    a.len() == b.len() && a.bytes().zip(b.bytes()).all(|(x, y)| norm(x) == norm(y))
}

impl<'a> Names<'a> {
    fn new(rig: &'a Rig) -> Names<'a> {
        let bases: Vec<&str> = rig.points.iter().map(|p| auto_base(&p.name)).collect();
        let lens = bases.iter().map(|b| b.len()).collect();
        Names { rig, bases, lens }
    }

    /// The first point whose matching name is `name` (any case; a space
    /// and an underscore count as the same character, so 3ds Max's
    /// `Bip01 L Thigh` matches as `L_Thigh`).
    fn find(&self, name: &str) -> Option<usize> {
        let want = base_name(name);
        self.lens
            .iter()
            .zip(&self.bases)
            .position(|(&l, b)| l == want.len() && same_name(b, want))
    }

    /// The first of `names` that the rig has.
    fn first(&self, names: &[&str]) -> Option<usize> {
        names.iter().find_map(|n| self.find(n))
    }

    /// The first of `templates`, expanded for `side`, that the rig has.
    fn first_sided(&self, templates: &[&str], side: Side) -> Option<usize> {
        let mut name = String::new();
        templates.iter().find_map(|t| {
            expand_into(t, side, &mut name);
            self.find(&name)
        })
    }

    /// True when the rig has a point matching `name`.
    fn has(&self, name: &str) -> bool {
        self.find(name).is_some()
    }
}

// Candidate names per canonical joint, in preference order. The first
// entries are those of the data sets the project started with (generic and
// Mixamo BVH, Bandai Namco, iClone CC_Base); the later ones cover the other
// families of the README's table. Adding an entry at the end of a list
// cannot change the mapping of a rig that an earlier entry already matches.
const HIP_NAMES: &[&str] = &[
    "{Side}UpLeg",
    "UpperLeg_{S}",
    "CC_Base_{S}_Thigh",
    "{Side}UpperLeg",
    "{Side}Thigh",
    "{S}_Thigh",
    "{Side}Hip",
    "{s}Thigh",       // CMU Daz-friendly
    "thigh_{s}",      // Unreal
    "{side}_hip",     // SMPL/SMPL-X (smpl2bvh)
    "{S}_Hip",        // SMPL joint names
    "{s}hip",         // lower-case rigs
    "upperleg01.{S}", // MakeHuman default rig
    "thigh.{S}",      // MHX
];
const KNEE_NAMES: &[&str] = &[
    "{Side}Leg",
    "LowerLeg_{S}",
    "CC_Base_{S}_Calf",
    "{Side}LowerLeg",
    "{Side}Shin",
    "{S}_Calf",
    "{Side}Knee",
    "{s}Shin",
    "calf_{s}",
    "{side}_knee",
    "{S}_Knee",
    "{s}knee",
    "lowerleg01.{S}", // MakeHuman default rig
    "shin.{S}",       // MHX
];
const ANKLE_NAMES: &[&str] = &[
    "{Side}Foot",
    "Foot_{S}",
    "CC_Base_{S}_Foot",
    "{Side}Ankle",
    "{S}_Ankle", // before {S}_Foot: SMPL's L_Foot is the toes
    "{S}_Foot",
    "{s}Foot",
    "foot_{s}",
    "{side}_ankle",
    "{s}ankle",
    "foot.{S}", // MakeHuman, MHX
];
const TOE_TIP_NAMES: &[&str] = &[
    "{Side}Toe_End",
    "{Side}ToeBase_End",
    "{Side}Toes_End",
    "{Side}ToeEnd", // Rokoko
    "{Side}ToeTip",
    "{S}_Toe0Nub", // Biped (after its Bip01_ prefix)
];
/// Joints whose End Site is the toe tip: iClone's middle toe, MakeHuman's
/// last phalanx of the middle toe.
const TOE_TIP_PARENTS: &[&str] = &["CC_Base_{S}_MidToe1", "toe3-3.{S}"];
const TOE_BASE_NAMES: &[&str] = &[
    "{Side}ToeBase",
    "Toes_{S}",
    "CC_Base_{S}_ToeBase",
    "{Side}Toe",
    "{Side}Toes",
    "{S}_ToeBase",
    "ball_{s}",    // Unreal
    "{side}_foot", // SMPL: the toes
    "{S}_Foot",    // SMPL joint names (only below the ankle, see toes_source)
    "{S}_Toe0",    // Biped
    "{s}Toe",
    "toe.{S}",    // MHX
    "toe3-1.{S}", // MakeHuman: the middle toe
];
const SHOULDER_NAMES: &[&str] = &[
    "{Side}Arm",
    "UpperArm_{S}",
    "CC_Base_{S}_Upperarm",
    "{Side}UpperArm",
    "{S}_Upperarm",
    "{s}Shldr",
    "upperarm_{s}",
    "upperarm01.{S}", // MakeHuman default rig
    "upper_arm.{S}",  // MHX
];
const ELBOW_NAMES: &[&str] = &[
    "{Side}ForeArm",
    "LowerArm_{S}",
    "CC_Base_{S}_Forearm",
    "{Side}LowerArm",
    "{Side}Elbow",
    "{S}_Forearm",
    "{s}ForeArm",
    "lowerarm_{s}",
    "{side}_elbow",
    "{S}_Elbow",
    "{s}elbow",
    "lowerarm01.{S}", // MakeHuman default rig
    "forearm.{S}",    // MHX
];
const WRIST_NAMES: &[&str] = &[
    "{Side}Hand",
    "Hand_{S}",
    "CC_Base_{S}_Hand",
    "{Side}Wrist",
    "{S}_Hand",
    "{s}Hand",
    "hand_{s}",
    "{side}_wrist",
    "{S}_Wrist",
    "{s}wrist",
    "wrist.{S}", // MakeHuman default rig
    "hand.{S}",  // MHX
];
const FINGER_NAMES: &[&str] = &[
    "{Side}HandMiddle1",
    "CC_Base_{S}_Mid1",
    "{s}Mid1",
    "middle_01_{s}",
    "{side}_middle1",
    "{S}_Finger2",
    "f_middle.01.{S}", // MHX (MakeHuman's finger3-1: found by the distance rule)
];
/// `spine05` is MakeHuman's lowest spine bone: its head is the pelvis joint,
/// where the legs' `pelvis.L`/`pelvis.R` start; the default rig's `root`
/// bone starts some 7 cm behind it.
const ROOT_NAMES: &[&str] = &["Hips", "CC_Base_Hip", "Hip", "Pelvis", "spine05"];
/// MHX's pelvis; tried after [`ROOT_NAMES`] and only when it lies within a
/// hip width of the hips' midpoint (Unreal's and Rigify's `root` lie on the
/// ground).
const ROOT_IF_AT_HIPS: &str = "root";
const NECK_NAMES: &[&str] = &["Neck", "CC_Base_NeckTwist01", "Neck1", "neck_01", "neck01"];
const HEAD_NAMES: &[&str] = &["Head", "CC_Base_Head"];
const CHEST_NAMES: &[&str] = &["Chest", "Spine2", "CC_Base_Spine02"];
const HEADTOP_NAMES: &[&str] = &["HeadTop_End", "Head_End", "HeadEnd", "HeadNub", "head_end"];

/// ASF bone names per canonical joint (end points), in preference order.
fn asf_templates(j: Joint) -> &'static [&'static str] {
    match j {
        Joint::Root => &["root"],
        Joint::LHip | Joint::RHip => &["{s}hipjoint"],
        Joint::LKnee | Joint::RKnee => &["{s}femur"],
        Joint::LAnkle | Joint::RAnkle => &["{s}tibia"],
        Joint::LToes | Joint::RToes => &["{s}toes"],
        Joint::Belly => &["lowerback"],
        Joint::Chest => &["upperback"],
        Joint::Neck => &["thorax"],
        Joint::Head => &["upperneck"],
        Joint::HeadTop => &["head"],
        Joint::LShoulder | Joint::RShoulder => &["{s}clavicle"],
        Joint::LElbow | Joint::RElbow => &["{s}humerus"],
        Joint::LWrist | Joint::RWrist => &["{s}wrist", "{s}radius"],
        Joint::LFingers | Joint::RFingers => &["{s}fingers"],
    }
}

/// Names the automatic rules give to a rig (the `mapping` label).
pub fn detect_family(rig: &Rig) -> &'static str {
    family(&Names::new(rig))
}

/// The rig families the automatic rules know, by a few telling names. The
/// first four are the labels of the project's original data sets and are
/// tested first, so that their labels do not change.
fn family(names: &Names<'_>) -> &'static str {
    let rig = names.rig;
    if rig.kind == RigKind::Asf {
        return "hdm05-asf";
    }
    let has = |n: &str| names.has(n);
    let raw_prefix = |p: &str| rig.points.iter().any(|q| base_name(&q.name).starts_with(p));
    if raw_prefix("CC_Base_") {
        "iclone-cc-base"
    } else if has("UpperArm_L") && has("LowerLeg_L") && has("Hips") {
        "bandai"
    } else if rig
        .points
        .iter()
        .any(|p| p.name.contains(':') && p.name.to_ascii_lowercase().starts_with("mixamo"))
        || has("HeadTop_End")
        || has("LeftHandMiddle1") && !has("LeftInHandMiddle")
    {
        "mixamo"
    } else if is_canonical(names) {
        "canonical"
    } else if rig.points.iter().any(|p| {
        BIPED_PREFIXES
            .iter()
            .any(|b| p.name.get(..b.len()).is_some_and(|h| h.eq_ignore_ascii_case(b)))
    }) {
        "biped"
    } else if has("lShldr") && has("lThigh") {
        "cmu-daz"
    } else if has("LeftInHandMiddle") || has("LeftInHandIndex") {
        "axis-neuron"
    } else if has("left_hip") && has("left_collar") || has("L_Hip") && has("L_Collar") {
        "smpl"
    } else if has("thigh_l") && has("upperarm_l") {
        "unreal"
    } else if has("LeftUpperLeg") && has("LeftUpperArm") {
        "unity-humanoid"
    } else if has("LeftThigh") && has("LeftShin") && has("Spine4") {
        "rokoko"
    } else if has("LeftCollar") && (has("LeftWrist") || has("LeftUpArm")) {
        "biovision"
    } else if has("metacarpal1.L") || has("upperleg01.L") || has("thigh.L") && has("shin.L") {
        "makehuman"
    } else if has("LHipJoint") && has("LowerBack") {
        "cmu-cgspeed"
    } else if has("LeftShin") && has("LeftLeg") && !has("LeftUpLeg") {
        "text-to-motion"
    } else {
        "generic-bvh"
    }
}

/// The canonical names of the twelve limb joints, L then R: hip, knee,
/// ankle, shoulder, elbow, wrist.
const CANONICAL_LIMBS: [[Joint; 6]; 2] = [
    [
        Joint::LHip,
        Joint::LKnee,
        Joint::LAnkle,
        Joint::LShoulder,
        Joint::LElbow,
        Joint::LWrist,
    ],
    [
        Joint::RHip,
        Joint::RKnee,
        Joint::RAnkle,
        Joint::RShoulder,
        Joint::RElbow,
        Joint::RWrist,
    ],
];

/// A BVH rig whose joints carry the canonical names themselves (`lhip`,
/// `lknee`, …, `features.md` §1), at least all twelve limb joints: each
/// canonical joint is then the joint of its own name, when there is one.
fn is_canonical(names: &Names<'_>) -> bool {
    names.rig.kind == RigKind::Bvh && CANONICAL_LIMBS.iter().flatten().all(|j| names.has(j.name()))
}

/// Frame-1 world positions of all rig points (for the distance rules).
pub type RestPositions = [Vec3];

/// The automatic decisions made for a whole limb or for the rig before the
/// joints are resolved one by one.
struct Plan {
    /// (hip, knee, ankle) per side, L then R.
    legs: [Option<[usize; 3]>; 2],
    /// (shoulder, elbow, wrist) per side.
    arms: [Option<[usize; 3]>; 2],
    /// Points closer than this on frame 1 count as one place.
    eps: f64,
    /// The rig names its joints canonically ([`is_canonical`]).
    canonical: bool,
}

fn side_index(side: Side) -> usize {
    match side {
        Side::L => 0,
        Side::R => 1,
    }
}

/// The nearest proper ancestor of `p` that is not at `p`'s place on frame 1
/// (zero-length links such as CMU's `LHipJoint` or MakeHuman's `__` helper
/// joints are passed over).
fn distinct_parent(rig: &Rig, first: &RestPositions, p: usize, eps: f64) -> Option<usize> {
    let at = first.get(p).copied()?;
    let mut cur = rig.points.get(p)?.parent;
    let mut steps = 0;
    while let Some(c) = cur {
        let q = first.get(c).copied()?;
        if norm(sub(q, at)) > eps {
            return Some(c);
        }
        steps += 1;
        if steps > rig.points.len() {
            return None;
        }
        cur = rig.points.get(c)?.parent;
    }
    None
}

/// One limb: the end joint by name, then the two joints above it. Names are
/// kept when all three are found and form one chain (top above middle
/// above end); otherwise the chain decides: the middle joint is the
/// nearest joint above the end, the top joint the nearest above the
/// middle. So a thigh named `LeftLeg` (text-to-motion output) or an upper
/// arm named `LeftShoulder` (Biovision) is not taken for a knee or a
/// clavicle.
fn limb(
    names: &Names<'_>,
    first: &RestPositions,
    side: Side,
    lists: [&[&str]; 3],
    eps: f64,
    notes: &mut Vec<String>,
    what: [Joint; 3],
) -> Option<[usize; 3]> {
    let rig = names.rig;
    let end = names.first_sided(lists[2], side)?;
    let top = names.first_sided(lists[0], side);
    let mid = names.first_sided(lists[1], side);
    if let (Some(t), Some(m)) = (top, mid) {
        if rig.is_ancestor(t, m) && rig.is_ancestor(m, end) {
            return Some([t, m, end]);
        }
    }
    let m = distinct_parent(rig, first, end, eps)?;
    let t = distinct_parent(rig, first, m, eps)?;
    let name = |i: usize| rig.points.get(i).map(|p| p.name.as_str()).unwrap_or("");
    notes.push(format!(
        "{}, {}: the two joints above {} in the chain ({}, {}), not by their names",
        what[0].name(),
        what[1].name(),
        name(end),
        name(t),
        name(m)
    ));
    Some([t, m, end])
}

impl Plan {
    fn new(names: &Names<'_>, first: &RestPositions, notes: &mut Vec<String>) -> Plan {
        // A scale for "the same place": a millionth of the rig's extent.
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in first {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let ext = norm(sub(hi, lo));
        let eps = if ext.is_finite() && ext > 0.0 { ext * 1e-6 } else { 0.0 };
        let mut legs = [None, None];
        let mut arms = [None, None];
        let canonical = is_canonical(names);
        if canonical {
            // The joints of the canonical names, when each limb is one chain.
            let rig = names.rig;
            let chain = |js: &[Joint]| -> Option<[usize; 3]> {
                let p = [
                    names.find(js[0].name())?,
                    names.find(js[1].name())?,
                    names.find(js[2].name())?,
                ];
                (rig.is_ancestor(p[0], p[1]) && rig.is_ancestor(p[1], p[2])).then_some(p)
            };
            for (k, limbs) in CANONICAL_LIMBS.iter().enumerate() {
                legs[k] = chain(&limbs[..3]);
                arms[k] = chain(&limbs[3..]);
            }
        }
        if names.rig.kind == RigKind::Bvh {
            for side in [Side::L, Side::R] {
                let (h, k, a, s, e, w) = if side == Side::L {
                    use Joint::*;
                    (LHip, LKnee, LAnkle, LShoulder, LElbow, LWrist)
                } else {
                    use Joint::*;
                    (RHip, RKnee, RAnkle, RShoulder, RElbow, RWrist)
                };
                let i = side_index(side);
                if legs[i].is_none() {
                    legs[i] = limb(
                        names,
                        first,
                        side,
                        [HIP_NAMES, KNEE_NAMES, ANKLE_NAMES],
                        eps,
                        notes,
                        [h, k, a],
                    );
                }
                if arms[i].is_none() {
                    arms[i] = limb(
                        names,
                        first,
                        side,
                        [SHOULDER_NAMES, ELBOW_NAMES, WRIST_NAMES],
                        eps,
                        notes,
                        [s, e, w],
                    );
                }
            }
        }
        Plan {
            legs,
            arms,
            eps,
            canonical,
        }
    }
}

/// The automatic choice for one joint (`None` when not found). Derivations
/// (points not taken from a joint of the same meaning) are added to
/// `notes`.
fn auto_source(
    names: &Names<'_>,
    first: &RestPositions,
    plan: &Plan,
    j: Joint,
    partial: &[Option<Source>; JOINT_COUNT],
    notes: &mut Vec<String>,
) -> Option<Source> {
    let rig = names.rig;
    let side = side_of(j);
    let pt = |o: Option<usize>| o.map(Source::Point);
    let name = |i: usize| rig.points.get(i).map(|p| p.name.clone()).unwrap_or_default();
    if rig.kind == RigKind::Asf {
        return match j {
            Joint::LFingers | Joint::RFingers => {
                Some(pt(names.first_sided(asf_templates(j), side)).unwrap_or(Source::Fingers))
            }
            Joint::HeadTop => Some(pt(names.first_sided(asf_templates(j), side)).unwrap_or(Source::HeadTop)),
            _ => pt(names.first_sided(asf_templates(j), side)),
        };
    }
    let has_len = |i: usize| rig.points.get(i).map(|p| norm(p.offset) > 0.0).unwrap_or(false);
    let point_of = |jj: Joint| match partial[jj.index()] {
        Some(Source::Point(p)) => Some(p),
        _ => None,
    };
    let leg = plan.legs[side_index(side)];
    let arm = plan.arms[side_index(side)];
    let is_limb = CANONICAL_LIMBS.iter().flatten().any(|&l| l == j);
    if plan.canonical && !is_limb {
        // A canonically named rig: the joint of the canonical name (limbs
        // come from the plan, which took them by these names).
        if let Some(i) = names.find(j.name()) {
            return Some(Source::Point(i));
        }
    }
    match j {
        Joint::Root => {
            if let Some(r) = names.first(ROOT_NAMES) {
                return Some(Source::Point(r));
            }
            if let Some(r) = names.find(ROOT_IF_AT_HIPS) {
                let at_hips = match (plan.legs[0], plan.legs[1]) {
                    (Some(l), Some(rr)) => match (first.get(l[0]), first.get(rr[0]), first.get(r)) {
                        (Some(&a), Some(&b), Some(&p)) => {
                            let mid = [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5, (a[2] + b[2]) * 0.5];
                            norm(sub(p, mid)) <= norm(sub(a, b))
                        }
                        _ => false,
                    },
                    _ => true,
                };
                if at_hips {
                    return Some(Source::Point(r));
                }
            }
            // The joint both legs hang from.
            let (l, r) = (plan.legs[0]?[0], plan.legs[1]?[0]);
            let mut cur = rig.points.get(l)?.parent;
            while let Some(c) = cur {
                if rig.is_ancestor(c, r) {
                    notes.push(format!("root: {}, the joint both legs hang from", name(c)));
                    return Some(Source::Point(c));
                }
                cur = rig.points.get(c)?.parent;
            }
            None
        }
        Joint::LHip | Joint::RHip => pt(leg.map(|l| l[0]).or_else(|| names.first_sided(HIP_NAMES, side))),
        Joint::LKnee | Joint::RKnee => pt(leg.map(|l| l[1]).or_else(|| names.first_sided(KNEE_NAMES, side))),
        Joint::LAnkle | Joint::RAnkle => pt(leg.map(|l| l[2]).or_else(|| names.first_sided(ANKLE_NAMES, side))),
        Joint::LToes | Joint::RToes => {
            let ankle = leg.map(|l| l[2]);
            // Toe candidates found by name must lie below the ankle.
            let below = |t: usize| ankle.is_none_or(|a| rig.is_ancestor(a, t));
            if let Some(t) = names.first_sided(TOE_TIP_NAMES, side).filter(|&t| below(t)) {
                return Some(Source::Point(t));
            }
            let mut parent = String::new();
            for t in TOE_TIP_PARENTS {
                expand_into(t, side, &mut parent);
                if let Some(p) = names.find(&parent) {
                    if let Some(e) = rig.end_sites_of(p).next() {
                        return Some(Source::Point(e));
                    }
                }
            }
            let mut tmp = String::new();
            let base = TOE_BASE_NAMES.iter().find_map(|t| {
                expand_into(t, side, &mut tmp);
                names.find(&tmp).filter(|&b| below(b))
            });
            if let Some(base) = base {
                if let Some(e) = rig.end_sites_of(base).find(|&e| has_len(e)) {
                    return Some(Source::Point(e));
                }
                return Some(Source::Point(base));
            }
            // No toe joint: the foot's End Site when it has length, else a
            // point synthesised along the foot.
            let a = ankle?;
            if let Some(e) = rig.end_sites_of(a).find(|&e| has_len(e)) {
                notes.push(format!(
                    "{}: the End Site of {} (the rig has no toe joint)",
                    j.name(),
                    name(a)
                ));
                return Some(Source::Point(e));
            }
            notes.push(format!(
                "{}: synthesised {FOOT_FACTOR} hl ahead of {} (the rig has no toe joint and its foot ends in a \
                 zero-length End Site)",
                j.name(),
                name(a)
            ));
            Some(Source::FootTip)
        }
        Joint::Neck => {
            if let Some(n) = names.first(NECK_NAMES) {
                return Some(Source::Point(n));
            }
            let head = names.first(HEAD_NAMES)?;
            let p = distinct_parent(rig, first, head, plan.eps)?;
            notes.push(format!(
                "neck: {}, the parent of {} (the rig has no neck joint)",
                name(p),
                name(head)
            ));
            Some(Source::Point(p))
        }
        Joint::Head => pt(names.first(HEAD_NAMES)),
        Joint::Chest => {
            let neck = point_of(Joint::Neck).or_else(|| names.first(NECK_NAMES));
            let neck_parent = neck.and_then(|n| rig.points.get(n)?.parent);
            if let Some(c) = names.first(CHEST_NAMES) {
                // The name only counts when it is the joint the neck hangs
                // from (features.md §4: chest = the parent of Neck): the
                // Spine2 of a rig with Spine3 or Spine4 above it is not. On
                // a rig without a neck joint the neck is the chest itself.
                if neck_parent.is_none_or(|p| p == c) || neck == Some(c) {
                    return Some(Source::Point(c));
                }
            }
            // The joint the neck hangs from, passing over joints that lie on
            // the neck (cgspeed's CMU conversions put Neck at Spine1 with a
            // zero offset: the chest is then Spine, one segment lower, not a
            // point on the neck, which would make cl = |neck - chest| zero).
            let direct = neck_parent?;
            let p = match neck {
                Some(n) => distinct_parent(rig, first, n, plan.eps).unwrap_or(direct),
                None => direct,
            };
            if Some(p) == point_of(Joint::Root) {
                // The neck (the head's parent) hangs from the root: the
                // chest can only be the neck itself.
                let n = neck?;
                notes.push(format!(
                    "chest: {}, the neck itself (nothing between it and the root)",
                    name(n)
                ));
                return Some(Source::Point(n));
            }
            if p == direct {
                notes.push(format!("chest: {}, the parent of the neck", name(p)));
            } else {
                notes.push(format!(
                    "chest: {}, the nearest joint below the neck not on it ({} lies on the neck)",
                    name(p),
                    name(direct)
                ));
            }
            Some(Source::Point(p))
        }
        Joint::Belly => {
            let root = point_of(Joint::Root)?;
            let chest = point_of(Joint::Chest)?;
            if let Some(s1) = names.find("Spine1") {
                if rig.is_ancestor(root, s1) && rig.is_ancestor(s1, chest) {
                    return Some(Source::Point(s1));
                }
            }
            if rig.is_ancestor(root, chest) {
                // The chain strictly between root and chest, from the root up.
                let mut chain = Vec::new();
                let mut cur = rig.points.get(chest).and_then(|p| p.parent);
                while let Some(c) = cur {
                    if c == root || chain.len() > rig.points.len() {
                        break;
                    }
                    chain.push(c);
                    cur = rig.points.get(c).and_then(|p| p.parent);
                }
                chain.reverse();
                // Joints lying on the root or the chest (zero-length links,
                // such as cgspeed's LowerBack on Hips) are not between them.
                let at = |i: usize| first.get(i).copied();
                let apart = |a: usize, b: usize| match (at(a), at(b)) {
                    (Some(x), Some(y)) => norm(sub(x, y)) > plan.eps,
                    _ => true,
                };
                chain.retain(|&c| apart(c, root) && apart(c, chest));
                if let Some(&m) = chain.get(chain.len() / 2) {
                    notes.push(format!(
                        "belly: {}, the middle of the spine chain between {} and {}",
                        name(m),
                        name(root),
                        name(chest)
                    ));
                    return Some(Source::Point(m));
                }
            }
            notes.push(format!(
                "belly: the midpoint of {} and {} (no spine joint between them)",
                name(root),
                name(chest)
            ));
            Some(Source::Midpoint(root, chest))
        }
        Joint::HeadTop => {
            if let Some(t) = names.first(HEADTOP_NAMES) {
                return Some(Source::Point(t));
            }
            if let Some(h) = point_of(Joint::Head) {
                if let Some(e) = rig.end_sites_of(h).find(|&e| has_len(e)) {
                    return Some(Source::Point(e));
                }
            }
            notes.push("headtop: synthesised 1.0 hl from the neck along neck → head (features.md §4)".to_string());
            Some(Source::HeadTop)
        }
        Joint::LShoulder | Joint::RShoulder => {
            pt(arm.map(|a| a[0]).or_else(|| names.first_sided(SHOULDER_NAMES, side)))
        }
        Joint::LElbow | Joint::RElbow => pt(arm.map(|a| a[1]).or_else(|| names.first_sided(ELBOW_NAMES, side))),
        Joint::LWrist | Joint::RWrist => pt(arm.map(|a| a[2]).or_else(|| names.first_sided(WRIST_NAMES, side))),
        Joint::LFingers | Joint::RFingers => {
            if let Some(f) = names.first_sided(FINGER_NAMES, side) {
                return Some(Source::Point(f));
            }
            let wrist_j = if side == Side::L { Joint::LWrist } else { Joint::RWrist };
            let synth = |notes: &mut Vec<String>| {
                notes.push(format!(
                    "{}: synthesised 0.4 hl past the wrist along elbow → wrist (features.md §4)",
                    j.name()
                ));
                Some(Source::Fingers)
            };
            let Some(wrist) = point_of(wrist_j) else {
                return synth(notes);
            };
            let hl = hl_from(partial, first);
            let wp = first.get(wrist).copied()?;
            let mut best: Option<(f64, usize)> = None;
            for (i, p) in first.iter().enumerate() {
                if !rig.is_ancestor(wrist, i) {
                    continue;
                }
                let d = norm(sub(*p, wp));
                if d.is_nan() || d <= 1e-6 * hl.max(f64::MIN_POSITIVE) || !d.is_finite() {
                    continue;
                }
                let score = (d - 0.4 * hl).abs();
                if best.is_none_or(|(b, _)| score < b) {
                    best = Some((score, i));
                }
            }
            match best {
                Some((_, i)) => {
                    notes.push(format!(
                        "{}: {}, the point below the wrist nearest 0.4 hl from it",
                        j.name(),
                        name(i)
                    ));
                    Some(Source::Point(i))
                }
                None => synth(notes),
            }
        }
    }
}

/// hl = |rshoulder − relbow| from frame-1 positions, when both are points.
fn hl_from(partial: &[Option<Source>; JOINT_COUNT], first: &RestPositions) -> f64 {
    match (partial[Joint::RShoulder.index()], partial[Joint::RElbow.index()]) {
        (Some(Source::Point(s)), Some(Source::Point(e))) => match (first.get(s), first.get(e)) {
            (Some(a), Some(b)) => norm(sub(*a, *b)),
            _ => 0.0,
        },
        _ => 0.0,
    }
}

/// ankle → synthesised toe tip, in hl, for rigs without a toe joint: a
/// foot of about 60 % of the upper arm's length (some 18 cm for a 30 cm
/// upper arm). Our rule, like the factors of `features.md` §4; it only
/// applies when a rig has neither a toe joint nor a foot End Site with
/// length.
pub const FOOT_FACTOR: f64 = 0.6;

/// The order in which joints are resolved: each rule only looks at joints
/// resolved before it.
const RESOLVE_ORDER: [Joint; JOINT_COUNT] = [
    Joint::Root,
    Joint::LHip,
    Joint::RHip,
    Joint::LKnee,
    Joint::RKnee,
    Joint::LAnkle,
    Joint::RAnkle,
    Joint::LToes,
    Joint::RToes,
    Joint::Neck,
    Joint::Head,
    Joint::Chest,
    Joint::Belly,
    Joint::LShoulder,
    Joint::RShoulder,
    Joint::LElbow,
    Joint::RElbow,
    Joint::LWrist,
    Joint::RWrist,
    Joint::HeadTop,
    Joint::LFingers,
    Joint::RFingers,
];

/// What the automatic rules and a user mapping found for a rig, complete or
/// not: the basis of [`resolve`] and of the report on a rig that cannot be
/// mapped ([`diagnose`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// The source of each canonical joint that was found.
    pub partial: [Option<Source>; JOINT_COUNT],
    /// Canonical joints not found.
    pub missing: Vec<&'static str>,
    /// User entries that could not be used (unknown canonical or rig joint).
    pub problems: Vec<String>,
    /// Derivations made.
    pub notes: Vec<String>,
    /// The family label (or `"user"`).
    pub label: &'static str,
}

/// Runs the rules of [`resolve`] without failing.
pub fn attempt(rig: &Rig, first: &RestPositions, user: Option<&SkeletonMapping>) -> Attempt {
    let names = Names::new(rig);
    let mut notes = Vec::new();
    let plan = Plan::new(&names, first, &mut notes);
    let mut partial: [Option<Source>; JOINT_COUNT] = [None; JOINT_COUNT];
    let mut problems: Vec<String> = Vec::new();
    let mut user_joints: [Option<&str>; JOINT_COUNT] = [None; JOINT_COUNT];
    if let Some(m) = user {
        for (canon, rigname) in &m.joints {
            match joint_by_name(canon) {
                Some(j) => user_joints[j.index()] = Some(rigname.as_str()),
                None => problems.push(format!("\"{}\" is not a canonical joint", canon.escape_debug())),
            }
        }
    }
    let mut missing: Vec<&'static str> = Vec::new();
    for j in RESOLVE_ORDER {
        let src = match user_joints[j.index()] {
            Some(name) if name.eq_ignore_ascii_case("synthesised") || name.eq_ignore_ascii_case("synthesized") => {
                match j {
                    Joint::HeadTop => Some(Source::HeadTop),
                    Joint::LFingers | Joint::RFingers => Some(Source::Fingers),
                    Joint::LToes | Joint::RToes => {
                        let side = side_of(j);
                        match names.first_sided(TOE_BASE_NAMES, side) {
                            Some(b) => Some(Source::ToeTip(b)),
                            None => {
                                problems.push(format!(
                                    "{}: no toe base joint to synthesise the toe tip from",
                                    j.name()
                                ));
                                continue;
                            }
                        }
                    }
                    _ => {
                        problems.push(format!("{} cannot be synthesised", j.name()));
                        continue;
                    }
                }
            }
            Some(name) => match rig.find_exact_or_base(name) {
                Some(i) => Some(Source::Point(i)),
                None => {
                    problems.push(format!("{}: rig has no joint \"{}\"", j.name(), name.escape_debug()));
                    continue;
                }
            },
            None => auto_source(&names, first, &plan, j, &partial, &mut notes),
        };
        match src {
            Some(s) => partial[j.index()] = Some(s),
            None => missing.push(j.name()),
        }
    }
    let label = if user.is_some() { "user" } else { family(&names) };
    Attempt {
        partial,
        missing,
        problems,
        notes,
        label,
    }
}

/// Decides the source of every canonical joint.
///
/// `first` holds the frame-1 world positions of all rig points (used by the
/// distance rules). With `user`, its entries take precedence and the label
/// is `"user"`; joints it leaves out follow the automatic rules. Fails with
/// [`ErrorKind::Mapping`] naming every canonical joint that could not be
/// found, what the rig has and what was found (and every user entry that
/// names an unknown canonical joint or rig joint).
pub fn resolve(
    rig: &Rig,
    first: &RestPositions,
    user: Option<&SkeletonMapping>,
) -> Result<ResolvedMapping, MotionError> {
    let Attempt {
        partial,
        missing,
        mut problems,
        notes,
        label,
    } = attempt(rig, first, user);
    let name_of = |i: usize| rig.points.get(i).map(|p| p.name.clone()).unwrap_or_default();
    if !missing.is_empty() {
        let joints = rig.joint_names();
        const SHOWN: usize = 12;
        let mut shown: Vec<String> = joints
            .iter()
            .take(SHOWN)
            .map(|n| n.escape_debug().to_string())
            .collect();
        if joints.len() > SHOWN {
            shown.push(format!("… {} more", joints.len() - SHOWN));
        }
        let found: Vec<String> = Joint::ALL
            .iter()
            .filter_map(|j| match partial[j.index()] {
                Some(Source::Point(i)) => Some(format!("{}={}", j.name(), name_of(i).escape_debug())),
                _ => None,
            })
            .collect();
        problems.push(format!(
            "could not find canonical joint{} {} in the rig ({}; {} joint{}: {}; found: {}){}",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            label,
            joints.len(),
            if joints.len() == 1 { "" } else { "s" },
            shown.join(", "),
            if found.is_empty() {
                "none".to_string()
            } else {
                found.join(", ")
            },
            if missing.len() >= JOINT_COUNT / 2 {
                "; this does not look like a full body (a hand, a head or a test rig?): describe it with a \
                 mapping if it is one"
            } else {
                "; give the missing ones in a mapping"
            }
        ));
    }
    if !problems.is_empty() {
        return Err(MotionError::new(ErrorKind::Mapping, problems.join("; ")));
    }
    let mut sources = [Source::HeadTop; JOINT_COUNT];
    for j in Joint::ALL {
        if let Some(s) = partial[j.index()] {
            sources[j.index()] = s;
        }
    }
    let hl = hl_from(&partial, first);
    let mapped = Joint::ALL
        .iter()
        .map(|j| {
            let desc = match sources[j.index()] {
                Source::Point(i) => name_of(i),
                Source::Midpoint(a, b) => format!("midpoint({}, {})", name_of(a), name_of(b)),
                Source::HeadTop | Source::Fingers | Source::ToeTip(_) | Source::FootTip => "synthesised".to_string(),
            };
            (j.name().to_string(), desc)
        })
        .collect();
    Ok(ResolvedMapping {
        label: label.to_string(),
        sources,
        mapped,
        hl,
        notes,
    })
}

impl ResolvedMapping {
    /// The rig points whose positions [`Self::build`] needs, sorted.
    pub fn required_points(&self) -> Vec<usize> {
        let mut v: Vec<usize> = Vec::new();
        for s in &self.sources {
            match *s {
                Source::Point(i) | Source::ToeTip(i) => v.push(i),
                Source::Midpoint(a, b) => {
                    v.push(a);
                    v.push(b);
                }
                Source::HeadTop | Source::Fingers | Source::FootTip => {}
            }
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Canonical frames from rig positions: `positions` holds `frames` rows
    /// of `points.len()` positions, where `points` is
    /// [`Self::required_points`] (or any superset, in the same order as the
    /// rows). Returns `None` if a needed point is missing from `points` or
    /// `positions` is too short.
    pub fn build(
        &self,
        points: &[usize],
        positions: &[Vec3],
        frames: usize,
        frame_rate: f64,
    ) -> Option<CanonicalMotion> {
        let w = points.len();
        if positions.len() < frames.checked_mul(w)? {
            return None;
        }
        let plan = self.plan(points)?;
        let out = (0..frames)
            .map(|f| plan.frame(&positions[f * w..(f + 1) * w]))
            .collect();
        Some(CanonicalMotion {
            frame_rate,
            frames: out,
        })
    }

    /// How [`Self::build`] makes one canonical frame from one row of
    /// positions of `points` (`None` if a needed point is missing).
    pub fn plan(&self, points: &[usize]) -> Option<FramePlan> {
        let slot = |i: usize| points.iter().position(|&p| p == i);
        let mut steps = Vec::with_capacity(JOINT_COUNT);
        for j in Joint::ALL {
            let s = match self.sources[j.index()] {
                Source::Point(i) => PlanStep::P(slot(i)?),
                Source::Midpoint(a, b) => PlanStep::M(slot(a)?, slot(b)?),
                Source::HeadTop => PlanStep::Top,
                Source::FootTip => {
                    if side_of(j) == Side::L {
                        PlanStep::Foot(Joint::LAnkle, Joint::LKnee)
                    } else {
                        PlanStep::Foot(Joint::RAnkle, Joint::RKnee)
                    }
                }
                Source::Fingers => {
                    if side_of(j) == Side::L {
                        PlanStep::Fing(Joint::LWrist, Joint::LElbow)
                    } else {
                        PlanStep::Fing(Joint::RWrist, Joint::RElbow)
                    }
                }
                Source::ToeTip(b) => PlanStep::Toe(
                    slot(b)?,
                    if side_of(j) == Side::L {
                        Joint::LAnkle
                    } else {
                        Joint::RAnkle
                    },
                ),
            };
            steps.push((j.index(), s));
        }
        Some(FramePlan {
            steps,
            width: points.len(),
            hl: self.hl,
        })
    }
}

/// [`Source::FootTip`] for one frame.
fn foot_tip(fr: &Frame, ankle: Vec3, knee: Vec3, hl: f64) -> Vec3 {
    let fwd = body_forward(fr);
    let shin = sub(knee, ankle);
    let n = norm(shin);
    let f = if n > 0.0 && n.is_finite() {
        let u = [shin[0] / n, shin[1] / n, shin[2] / n];
        let d = fwd[0] * u[0] + fwd[1] * u[1] + fwd[2] * u[2];
        [fwd[0] - d * u[0], fwd[1] - d * u[1], fwd[2] - d * u[2]]
    } else {
        fwd
    };
    along(ankle, f, FOOT_FACTOR * hl)
}

/// One canonical joint's rule in a [`FramePlan`].
#[derive(Debug, Clone, Copy)]
enum PlanStep {
    P(usize),
    M(usize, usize),
    Top,
    Fing(Joint, Joint),
    Toe(usize, Joint),
    Foot(Joint, Joint),
}

/// [`ResolvedMapping::plan`]: the rule of every canonical joint, with the
/// rig points as slots of a row of positions.
#[derive(Debug, Clone)]
pub struct FramePlan {
    steps: Vec<(usize, PlanStep)>,
    width: usize,
    hl: f64,
}

impl FramePlan {
    /// The canonical frame of one row of positions (as many as the
    /// `points` the plan was made for; missing ones read as the origin).
    #[inline]
    pub fn frame(&self, row: &[Vec3]) -> Frame {
        let mut fr: Frame = [[0.0; 3]; JOINT_COUNT];
        self.fill(row, &mut fr);
        fr
    }

    /// [`Self::frame`] into `fr` (every joint is written).
    #[inline]
    pub fn fill(&self, row: &[Vec3], fr: &mut Frame) {
        let at = |k: usize| row.get(k).copied().unwrap_or([0.0; 3]);
        let hl = self.hl;
        for &(ji, s) in &self.steps {
            match s {
                PlanStep::P(k) => fr[ji] = at(k),
                PlanStep::M(a, b) => {
                    let (p, q) = (at(a), at(b));
                    fr[ji] = [(p[0] + q[0]) * 0.5, (p[1] + q[1]) * 0.5, (p[2] + q[2]) * 0.5];
                }
                _ => {}
            }
        }
        for &(ji, s) in &self.steps {
            match s {
                PlanStep::Top => {
                    let neck = fr[Joint::Neck.index()];
                    let head = fr[Joint::Head.index()];
                    fr[ji] = along(neck, sub(head, neck), hl);
                }
                PlanStep::Fing(wj, ej) => {
                    let wr = fr[wj.index()];
                    let el = fr[ej.index()];
                    fr[ji] = along(wr, sub(wr, el), 0.4 * hl);
                }
                PlanStep::Toe(b, aj) => {
                    let base = at(b);
                    let ankle = fr[aj.index()];
                    fr[ji] = along(base, sub(base, ankle), 0.3 * hl);
                }
                PlanStep::Foot(aj, kj) => {
                    let tip = foot_tip(fr, fr[aj.index()], fr[kj.index()], hl);
                    fr[ji] = tip;
                }
                _ => {}
            }
        }
    }

    /// The number of positions per row.
    pub fn width(&self) -> usize {
        self.width
    }
}

#[cfg(test)]
mod tests {
    use super::super::rig::RigPoint;
    use super::*;

    fn pt(name: &str, parent: Option<usize>, offset: Vec3) -> RigPoint {
        RigPoint {
            name: name.into(),
            parent,
            offset,
            end_site: false,
        }
    }

    #[test]
    fn mapping_json_round_trip_and_errors() {
        let m = SkeletonMapping::from_json(r#"{"root":"pelvis","lshoulder":"L_UpArm"}"#).unwrap();
        assert_eq!(m.joints.get("root").map(String::as_str), Some("pelvis"));
        let e = SkeletonMapping::from_json("[1,2]").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Mapping);
    }

    #[test]
    fn belly_takes_the_middle_of_the_spine_chain() {
        // Hips → LowerBack → Spine → Spine1 → Neck (CMU-style: Spine1 is the
        // parent of Neck, so it is the chest and belly is Spine below it).
        let rig = Rig {
            kind: RigKind::Bvh,
            points: vec![
                pt("Hips", None, [0.0; 3]),
                pt("LowerBack", Some(0), [0.0, 1.0, 0.0]),
                pt("Spine", Some(1), [0.0, 1.0, 0.0]),
                pt("Spine1", Some(2), [0.0, 1.0, 0.0]),
                pt("Neck", Some(3), [0.0, 1.0, 0.0]),
            ],
        };
        let first: Vec<Vec3> = (0..5).map(|i| [0.0, i as f64, 0.0]).collect();
        let mut partial = [None; JOINT_COUNT];
        partial[Joint::Root.index()] = Some(Source::Point(0));
        partial[Joint::Neck.index()] = Some(Source::Point(4));
        let names = Names::new(&rig);
        let mut notes = Vec::new();
        let plan = Plan::new(&names, &first, &mut notes);
        let chest = auto_source(&names, &first, &plan, Joint::Chest, &partial, &mut notes);
        assert_eq!(chest, Some(Source::Point(3)));
        partial[Joint::Chest.index()] = chest;
        assert_eq!(
            auto_source(&names, &first, &plan, Joint::Belly, &partial, &mut notes),
            Some(Source::Point(2))
        );
    }

    /// A joint named `root` is the root only at the hips (MHX), not on the
    /// ground (Unreal, Rigify): there the legs' common parent is.
    #[test]
    fn a_root_on_the_ground_is_not_the_pelvis() {
        let rig_with = |root_y: f64| {
            let pts = vec![
                pt("root", None, [0.0, root_y, 0.0]),
                pt("hub", Some(0), [0.0, 95.0 - root_y, 0.0]),
                pt("LeftUpLeg", Some(1), [9.0, -5.0, 0.0]),
                pt("LeftLeg", Some(2), [0.0, -42.0, 0.0]),
                pt("LeftFoot", Some(3), [0.0, -42.0, 0.0]),
                pt("RightUpLeg", Some(1), [-9.0, -5.0, 0.0]),
                pt("RightLeg", Some(5), [0.0, -42.0, 0.0]),
                pt("RightFoot", Some(6), [0.0, -42.0, 0.0]),
            ];
            let rig = Rig {
                kind: RigKind::Bvh,
                points: pts,
            };
            let mut first: Vec<Vec3> = Vec::new();
            for p in &rig.points {
                let base = p.parent.map(|i| first[i]).unwrap_or([0.0; 3]);
                first.push([base[0] + p.offset[0], base[1] + p.offset[1], base[2] + p.offset[2]]);
            }
            attempt(&rig, &first, None).partial[Joint::Root.index()]
        };
        assert_eq!(rig_with(0.0), Some(Source::Point(1)), "ground root");
        assert_eq!(rig_with(92.0), Some(Source::Point(0)), "root at the hips");
    }

    #[test]
    fn missing_joints_are_named() {
        let rig = Rig {
            kind: RigKind::Bvh,
            points: vec![pt("Hips", None, [0.0; 3])],
        };
        let e = resolve(&rig, &[[0.0; 3]], None).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Mapping);
        assert!(e.message.contains("lshoulder"), "{}", e.message);
        assert!(!e.message.contains("root,"), "{}", e.message);
    }
}
