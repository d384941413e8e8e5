//! Mapping a [`Rig`] onto the 22 canonical joints: the automatic rules,
//! user mappings and the per-frame plan (see the module documentation of
//! [`crate::skeleton`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::rig::{base_name, Rig, RigKind};
use super::{along, norm, sub};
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

/// A rig with the [`base_name`] of every point worked out once, for the
/// many lookups of the automatic mapping (about a hundred candidate names
/// per rig). Its [`Names::find`] is [`Rig::find`].
struct Names<'a> {
    rig: &'a Rig,
    bases: Vec<&'a str>,
    /// Their lengths, to pass over most of them quickly.
    lens: Vec<usize>,
}

impl<'a> Names<'a> {
    fn new(rig: &'a Rig) -> Names<'a> {
        let bases: Vec<&str> = rig.points.iter().map(|p| base_name(&p.name)).collect();
        let lens = bases.iter().map(|b| b.len()).collect();
        Names { rig, bases, lens }
    }

    /// [`Rig::find`].
    fn find(&self, name: &str) -> Option<usize> {
        let want = base_name(name);
        self.lens
            .iter()
            .zip(&self.bases)
            .position(|(&l, b)| l == want.len() && b.eq_ignore_ascii_case(want))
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
}

const HIP_NAMES: &[&str] = &[
    "{Side}UpLeg",
    "UpperLeg_{S}",
    "CC_Base_{S}_Thigh",
    "{Side}UpperLeg",
    "{Side}Thigh",
    "{S}_Thigh",
    "{Side}Hip",
];
const KNEE_NAMES: &[&str] = &[
    "{Side}Leg",
    "LowerLeg_{S}",
    "CC_Base_{S}_Calf",
    "{Side}LowerLeg",
    "{Side}Shin",
    "{S}_Calf",
    "{Side}Knee",
];
const ANKLE_NAMES: &[&str] = &["{Side}Foot", "Foot_{S}", "CC_Base_{S}_Foot", "{Side}Ankle", "{S}_Foot"];
const TOE_TIP_NAMES: &[&str] = &["{Side}Toe_End", "{Side}ToeBase_End", "{Side}Toes_End"];
const TOE_TIP_PARENTS: &[&str] = &["CC_Base_{S}_MidToe1"];
const TOE_BASE_NAMES: &[&str] = &[
    "{Side}ToeBase",
    "Toes_{S}",
    "CC_Base_{S}_ToeBase",
    "{Side}Toe",
    "{Side}Toes",
    "{S}_ToeBase",
];
const SHOULDER_NAMES: &[&str] = &[
    "{Side}Arm",
    "UpperArm_{S}",
    "CC_Base_{S}_Upperarm",
    "{Side}UpperArm",
    "{S}_Upperarm",
];
const ELBOW_NAMES: &[&str] = &[
    "{Side}ForeArm",
    "LowerArm_{S}",
    "CC_Base_{S}_Forearm",
    "{Side}LowerArm",
    "{Side}Elbow",
    "{S}_Forearm",
];
const WRIST_NAMES: &[&str] = &["{Side}Hand", "Hand_{S}", "CC_Base_{S}_Hand", "{Side}Wrist", "{S}_Hand"];
const FINGER_NAMES: &[&str] = &["{Side}HandMiddle1", "CC_Base_{S}_Mid1"];
const ROOT_NAMES: &[&str] = &["Hips", "CC_Base_Hip", "Hip", "Pelvis"];
const NECK_NAMES: &[&str] = &["Neck", "CC_Base_NeckTwist01", "Neck1"];
const HEAD_NAMES: &[&str] = &["Head", "CC_Base_Head"];
const CHEST_NAMES: &[&str] = &["Chest", "Spine2", "CC_Base_Spine02"];
const HEADTOP_NAMES: &[&str] = &["HeadTop_End", "Head_End", "HeadEnd"];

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

fn family(names: &Names<'_>) -> &'static str {
    let rig = names.rig;
    if rig.kind == RigKind::Asf {
        return "hdm05-asf";
    }
    let has = |n: &str| names.find(n).is_some();
    if rig.points.iter().any(|p| base_name(&p.name).starts_with("CC_Base_")) {
        "iclone-cc-base"
    } else if has("UpperArm_L") && has("LowerLeg_L") && has("Hips") {
        "bandai"
    } else if rig
        .points
        .iter()
        .any(|p| p.name.contains(':') && p.name.to_ascii_lowercase().starts_with("mixamo"))
        || has("HeadTop_End")
        || has("LeftHandMiddle1")
    {
        "mixamo"
    } else {
        "generic-bvh"
    }
}

/// Frame-1 world positions of all rig points (for the distance rules).
pub type RestPositions = [Vec3];

/// The automatic choice for one joint (`None` when not found).
fn auto_source(
    names: &Names<'_>,
    first: &RestPositions,
    j: Joint,
    partial: &[Option<Source>; JOINT_COUNT],
) -> Option<Source> {
    let rig = names.rig;
    let side = side_of(j);
    let pt = |o: Option<usize>| o.map(Source::Point);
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
    match j {
        Joint::Root => pt(names.first(ROOT_NAMES)),
        Joint::LHip | Joint::RHip => pt(names.first_sided(HIP_NAMES, side)),
        Joint::LKnee | Joint::RKnee => pt(names.first_sided(KNEE_NAMES, side)),
        Joint::LAnkle | Joint::RAnkle => pt(names.first_sided(ANKLE_NAMES, side)),
        Joint::LToes | Joint::RToes => {
            if let Some(t) = names.first_sided(TOE_TIP_NAMES, side) {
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
            let base = names.first_sided(TOE_BASE_NAMES, side)?;
            if let Some(e) = rig.end_sites_of(base).find(|&e| has_len(e)) {
                return Some(Source::Point(e));
            }
            Some(Source::Point(base))
        }
        Joint::Neck => pt(names.first(NECK_NAMES)),
        Joint::Head => pt(names.first(HEAD_NAMES)),
        Joint::Chest => {
            if let Some(c) = names.first(CHEST_NAMES) {
                return Some(Source::Point(c));
            }
            let neck = match partial[Joint::Neck.index()] {
                Some(Source::Point(n)) => n,
                _ => names.first(NECK_NAMES)?,
            };
            rig.points.get(neck)?.parent.map(Source::Point)
        }
        Joint::Belly => {
            let root = match partial[Joint::Root.index()] {
                Some(Source::Point(r)) => r,
                _ => return None,
            };
            let chest = match partial[Joint::Chest.index()] {
                Some(Source::Point(c)) => c,
                _ => return None,
            };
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
                if let Some(&m) = chain.get(chain.len() / 2) {
                    return Some(Source::Point(m));
                }
            }
            Some(Source::Midpoint(root, chest))
        }
        Joint::HeadTop => {
            if let Some(t) = names.first(HEADTOP_NAMES) {
                return Some(Source::Point(t));
            }
            if let Some(Some(Source::Point(h))) = partial.get(Joint::Head.index()) {
                if let Some(e) = rig.end_sites_of(*h).find(|&e| has_len(e)) {
                    return Some(Source::Point(e));
                }
            }
            Some(Source::HeadTop)
        }
        Joint::LShoulder | Joint::RShoulder => pt(names.first_sided(SHOULDER_NAMES, side)),
        Joint::LElbow | Joint::RElbow => pt(names.first_sided(ELBOW_NAMES, side)),
        Joint::LWrist | Joint::RWrist => pt(names.first_sided(WRIST_NAMES, side)),
        Joint::LFingers | Joint::RFingers => {
            if let Some(f) = names.first_sided(FINGER_NAMES, side) {
                return Some(Source::Point(f));
            }
            let wrist_j = if side == Side::L { Joint::LWrist } else { Joint::RWrist };
            let wrist = match partial[wrist_j.index()] {
                Some(Source::Point(w)) => w,
                _ => return Some(Source::Fingers),
            };
            let hl = hl_from(partial, first);
            let wp = first.get(wrist).copied()?;
            let mut best: Option<(f64, usize)> = None;
            for (i, p) in first.iter().enumerate() {
                if !rig.is_ancestor(wrist, i) {
                    continue;
                }
                let d = norm(sub(*p, wp));
                if !(d > 1e-6 * hl.max(f64::MIN_POSITIVE)) || !d.is_finite() {
                    continue;
                }
                let score = (d - 0.4 * hl).abs();
                if best.map_or(true, |(b, _)| score < b) {
                    best = Some((score, i));
                }
            }
            Some(best.map(|(_, i)| Source::Point(i)).unwrap_or(Source::Fingers))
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

/// Decides the source of every canonical joint.
///
/// `first` holds the frame-1 world positions of all rig points (used by the
/// fingers distance rule). With `user`, its entries take precedence and the
/// label is `"user"`; joints it leaves out follow the automatic rules.
/// Fails with [`ErrorKind::Mapping`] naming every canonical joint that could
/// not be found (and every user entry that names an unknown canonical joint
/// or rig joint).
pub fn resolve(
    rig: &Rig,
    first: &RestPositions,
    user: Option<&SkeletonMapping>,
) -> Result<ResolvedMapping, MotionError> {
    let names = Names::new(rig);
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
            None => auto_source(&names, first, j, &partial),
        };
        match src {
            Some(s) => partial[j.index()] = Some(s),
            None => missing.push(j.name()),
        }
    }
    if !missing.is_empty() {
        problems.push(format!(
            "could not find canonical joint{} {} in the rig ({})",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            family(&names)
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
    let name_of = |i: usize| rig.points.get(i).map(|p| p.name.clone()).unwrap_or_default();
    let mapped = Joint::ALL
        .iter()
        .map(|j| {
            let desc = match sources[j.index()] {
                Source::Point(i) => name_of(i),
                Source::Midpoint(a, b) => format!("midpoint({}, {})", name_of(a), name_of(b)),
                Source::HeadTop | Source::Fingers | Source::ToeTip(_) => "synthesised".to_string(),
            };
            (j.name().to_string(), desc)
        })
        .collect();
    let label = if user.is_some() {
        "user".to_string()
    } else {
        family(&names).to_string()
    };
    Ok(ResolvedMapping {
        label,
        sources,
        mapped,
        hl,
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
                Source::HeadTop | Source::Fingers => {}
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

/// One canonical joint's rule in a [`FramePlan`].
#[derive(Debug, Clone, Copy)]
enum PlanStep {
    P(usize),
    M(usize, usize),
    Top,
    Fing(Joint, Joint),
    Toe(usize, Joint),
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
        let chest = auto_source(&Names::new(&rig), &first, Joint::Chest, &partial);
        assert_eq!(chest, Some(Source::Point(3)));
        partial[Joint::Chest.index()] = chest;
        assert_eq!(
            auto_source(&Names::new(&rig), &first, Joint::Belly, &partial),
            Some(Source::Point(2))
        );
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
