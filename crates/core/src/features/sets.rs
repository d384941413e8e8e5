//! Feature sets: the subsets of F1–F39 an index can be restricted to, so that
//! "this arm gesture, whatever the legs do" is a question the index can answer.
//!
//! A [`FeatureSet`] is a 39-bit mask; [`FeatureSet::project`] ANDs a pose with it,
//! so the features outside the set read 0 everywhere and have no effect on a tree
//! built, populated and scored over projected poses.
//!
//! # Named sets
//!
//! Each feature goes to the body part whose joints decide it (the joints of
//! `docs/features-spec.md` §3). Where a feature compares a limb with the trunk
//! (a wrist against the neck, a foot against the other leg's plane) it belongs to
//! the limb that moves; where it needs both hands (F9, F10) or both feet (F19,
//! F22–F24) it is in `arms`/`legs` but in neither single side.
//!
//! | set | features | why |
//! |---|---|---|
//! | `whole_body` | F1–F39 | every feature (the default: projection is the identity) |
//! | `upper_body` | F1–F14, F27, F28, F32–F36 | the arms plus the trunk's attitude: spine horizontal (F32, neck vs root), shoulders rotated against the hips (F35, F36) |
//! | `lower_body` | F15–F26, F29–F31, F39 | the legs plus the root's own motion (F39 root fast: locomotion) |
//! | `arms` | F1–F14, F27, F28, F33, F34 | every feature measured on a wrist, elbow, hand or humerus |
//! | `legs` | F15–F26, F29–F31 | every feature measured on an ankle, knee, toe or femur; F31 (root behind the feet) is decided by where the feet are |
//! | `right_arm` | F1, F3, F5, F7, F11, F13, F27, F33 | the right side of every arm pair |
//! | `left_arm` | F2, F4, F6, F8, F12, F14, F28, F34 | the left side of every arm pair |
//! | `right_leg` | F15, F17, F20, F25, F29 | the right side of every leg pair (F15: the right foot behind the left leg) |
//! | `left_leg` | F16, F18, F21, F26, F30 | the left side of every leg pair |
//! | `hands` | F9, F10 | the two-handed features (wrists apart, approaching) |
//! | `feet` | F19, F22, F23, F24, F31 | the two-footed features (apart, crossed, approaching, moving apart; root behind the feet) |
//! | `torso` | F32, F35, F36 | the trunk's attitude: spine horizontal, shoulders rotated |
//! | `body` | F37, F38, F39 | whole-body extent and root speed: body compressed, wide coverage, root fast |
//! | `toolbox_upper` | F1–F14 | the HDM05 toolbox's `AK_upper` |
//! | `toolbox_lower` | F15–F26 | the toolbox's `AK_lower` |
//! | `toolbox_mix` | F27–F39 | the toolbox's `AK_mix` |
//!
//! F37 (body compressed) and F38 (wide coverage) take every joint or the
//! extremities of both halves, so they are in `whole_body` only.
//! `right_arm ∪ left_arm ∪ hands ∪ right_leg ∪ left_leg ∪ feet ∪ torso ∪ body`
//! is a partition of F1–F39: these eight are the groups of the ablation in
//! `docs/body-parts-report.md` ([`ABLATION_GROUPS`]).
//!
//! # Syntax
//!
//! [`FeatureSet::parse`] takes a set name, or a comma-separated list of items,
//! the set being their union: a set name (`arms`), a feature number (`F15`, also
//! `f15` or `15`), a range of numbers (`F15-F26`), or a feature name as
//! `pose_feature_names()` gives it (`rknee_bent`). Case and spaces around items
//! do not matter. Unknown names, numbers outside 1..=39, reversed ranges and an
//! empty list are errors.

use crate::pose::{Pose, FEATURE_COUNT, FEATURE_NAMES, POSE_MASK};
use std::fmt;

/// A subset of F1–F39, as a mask (bit i−1 = F_i).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct FeatureSet(u64);

/// A named set: its name, what it holds (feature numbers) and why.
#[derive(Clone, Copy, Debug)]
pub struct NamedSet {
    /// The name the reloption and `motion_feature_sets()` use.
    pub name: &'static str,
    /// Its features, 1-based, ascending.
    pub features: &'static [usize],
    /// What it means.
    pub description: &'static str,
}

const ALL: [usize; 39] = [
    1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31,
    32, 33, 34, 35, 36, 37, 38, 39,
];

/// The named sets, `whole_body` first.
pub const NAMED_SETS: [NamedSet; 16] = [
    NamedSet {
        name: "whole_body",
        features: &ALL,
        description: "every feature (the default)",
    },
    NamedSet {
        name: "upper_body",
        features: &[
            1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 27, 28, 32, 33, 34, 35, 36,
        ],
        description: "arms and hands plus the trunk's attitude (spine horizontal, shoulders rotated)",
    },
    NamedSet {
        name: "lower_body",
        features: &[15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 29, 30, 31, 39],
        description: "legs and feet plus the root's speed (locomotion)",
    },
    NamedSet {
        name: "arms",
        features: &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 27, 28, 33, 34],
        description: "features measured on the wrists, elbows, hands and upper arms",
    },
    NamedSet {
        name: "legs",
        features: &[15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 29, 30, 31],
        description: "features measured on the ankles, knees, toes and thighs",
    },
    NamedSet {
        name: "right_arm",
        features: &[1, 3, 5, 7, 11, 13, 27, 33],
        description: "the right hand and arm",
    },
    NamedSet {
        name: "left_arm",
        features: &[2, 4, 6, 8, 12, 14, 28, 34],
        description: "the left hand and arm",
    },
    NamedSet {
        name: "right_leg",
        features: &[15, 17, 20, 25, 29],
        description: "the right foot and leg",
    },
    NamedSet {
        name: "left_leg",
        features: &[16, 18, 21, 26, 30],
        description: "the left foot and leg",
    },
    NamedSet {
        name: "hands",
        features: &[9, 10],
        description: "the two-handed features: hands apart, hands approaching",
    },
    NamedSet {
        name: "feet",
        features: &[19, 22, 23, 24, 31],
        description: "the two-footed features: feet apart, crossed, approaching, moving apart; root behind the feet",
    },
    NamedSet {
        name: "torso",
        features: &[32, 35, 36],
        description: "the trunk's attitude: spine horizontal, shoulders rotated",
    },
    NamedSet {
        name: "body",
        features: &[37, 38, 39],
        description: "whole-body extent and speed: body compressed, wide coverage, root fast",
    },
    NamedSet {
        name: "toolbox_upper",
        features: &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14],
        description: "the HDM05 toolbox's AK_upper features",
    },
    NamedSet {
        name: "toolbox_lower",
        features: &[15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26],
        description: "the HDM05 toolbox's AK_lower features",
    },
    NamedSet {
        name: "toolbox_mix",
        features: &[27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39],
        description: "the HDM05 toolbox's AK_mix features",
    },
];

/// The eight groups that partition F1–F39, left out one at a time by the ablation.
pub const ABLATION_GROUPS: [&str; 8] = [
    "right_arm",
    "left_arm",
    "hands",
    "right_leg",
    "left_leg",
    "feet",
    "torso",
    "body",
];

/// Why a text is not a feature set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FeatureSetError {
    /// Nothing (or only commas and spaces) was given.
    Empty,
    /// An item is neither a set name, a feature name nor a number or range.
    UnknownName(String),
    /// A feature number outside 1..=39.
    OutOfRange(String),
    /// A range whose end is below its start.
    Reversed(String),
}

impl fmt::Display for FeatureSetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FeatureSetError::Empty => write!(
                f,
                "empty feature set: give a set name (whole_body, upper_body, …) or features such as F15-F26,F31"
            ),
            FeatureSetError::UnknownName(s) => {
                let names: Vec<&str> = NAMED_SETS.iter().map(|n| n.name).collect();
                write!(
                    f,
                    "unknown feature set or feature {s:?}: expected one of {}, a feature name of pose_feature_names(), Fn or Fn-Fm",
                    names.join(", ")
                )
            }
            FeatureSetError::OutOfRange(s) => {
                write!(f, "feature {s:?} out of range: features are F1 to F{FEATURE_COUNT}")
            }
            FeatureSetError::Reversed(s) => write!(f, "feature range {s:?} is reversed: write the lower feature first"),
        }
    }
}

impl std::error::Error for FeatureSetError {}

impl FeatureSet {
    /// Every feature: projecting is the identity.
    pub const WHOLE_BODY: FeatureSet = FeatureSet(POSE_MASK);

    /// From a mask (bits above 38 are dropped); `None` for an empty mask.
    pub fn from_mask(mask: u64) -> Option<FeatureSet> {
        let m = mask & POSE_MASK;
        (m != 0).then_some(FeatureSet(m))
    }

    /// From 1-based feature numbers; `None` if empty or any is outside 1..=39.
    pub fn from_features(features: &[usize]) -> Option<FeatureSet> {
        let mut m = 0u64;
        for &n in features {
            if !(1..=FEATURE_COUNT).contains(&n) {
                return None;
            }
            m |= 1 << (n - 1);
        }
        FeatureSet::from_mask(m)
    }

    /// The named set `name` (exact, lower case), if there is one.
    pub fn named(name: &str) -> Option<FeatureSet> {
        NAMED_SETS
            .iter()
            .find(|s| s.name == name)
            .and_then(|s| FeatureSet::from_features(s.features))
    }

    /// Parses a set name or a list of items (see the module's "Syntax").
    pub fn parse(text: &str) -> Result<FeatureSet, FeatureSetError> {
        let mut mask = 0u64;
        let mut any = false;
        for raw in text.split(',') {
            let item = raw.trim().to_ascii_lowercase();
            if item.is_empty() {
                continue;
            }
            any = true;
            mask |= parse_item(&item, raw.trim())?;
        }
        if !any {
            return Err(FeatureSetError::Empty);
        }
        FeatureSet::from_mask(mask).ok_or(FeatureSetError::Empty)
    }

    /// The mask (bit i−1 = F_i).
    pub const fn mask(self) -> u64 {
        self.0
    }

    /// Whether F_n (1-based) is in the set.
    pub fn contains(self, n: usize) -> bool {
        (1..=FEATURE_COUNT).contains(&n) && self.0 >> (n - 1) & 1 == 1
    }

    /// The features, 1-based, ascending.
    pub fn features(self) -> Vec<usize> {
        (1..=FEATURE_COUNT).filter(|&n| self.contains(n)).collect()
    }

    /// Number of features.
    pub const fn len(self) -> u32 {
        self.0.count_ones()
    }

    /// Never true (a feature set has at least one feature); for clippy's sake.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether this is every feature.
    pub const fn is_whole_body(self) -> bool {
        self.0 == POSE_MASK
    }

    /// The union.
    pub const fn union(self, other: FeatureSet) -> FeatureSet {
        FeatureSet(self.0 | other.0)
    }

    /// Every feature not in this set, `None` for `whole_body`.
    pub fn complement(self) -> Option<FeatureSet> {
        FeatureSet::from_mask(!self.0)
    }

    /// The pose with every feature outside the set cleared.
    #[inline]
    pub const fn project(self, pose: Pose) -> Pose {
        Pose::from_bits_truncate(pose.bits() & self.0)
    }

    /// Every pose projected.
    pub fn project_all(self, poses: &[Pose]) -> Vec<Pose> {
        poses.iter().map(|&p| self.project(p)).collect()
    }

    /// The name of the named set with exactly this mask, if any.
    pub fn name(self) -> Option<&'static str> {
        NAMED_SETS
            .iter()
            .find(|s| FeatureSet::from_features(s.features) == Some(self))
            .map(|s| s.name)
    }
}

impl Default for FeatureSet {
    fn default() -> Self {
        FeatureSet::WHOLE_BODY
    }
}

/// The canonical text: the set's name if it has one, else its features as
/// ranges (`F15-F26,F31`), which [`FeatureSet::parse`] reads back.
impl fmt::Display for FeatureSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.name() {
            Some(n) => f.write_str(n),
            None => f.write_str(&feature_ranges(&self.features())),
        }
    }
}

/// Serialized as its canonical text (`"upper_body"`, `"F15-F26,F31"`).
impl serde::Serialize for FeatureSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for FeatureSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        FeatureSet::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// Features as ranges: `[15, 16, 17, 31]` → `F15-F17,F31`.
pub fn feature_ranges(features: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < features.len() {
        let mut j = i;
        while j + 1 < features.len() && features[j + 1] == features[j] + 1 {
            j += 1;
        }
        out.push(if j == i {
            format!("F{}", features[i])
        } else {
            format!("F{}-F{}", features[i], features[j])
        });
        i = j + 1;
    }
    out.join(",")
}

fn bit(n: usize) -> u64 {
    1 << (n - 1)
}

/// A feature number (`f15`, `15`): `Ok(None)` when the text is not a number at all.
fn number(item: &str, shown: &str) -> Result<Option<usize>, FeatureSetError> {
    let digits = item.strip_prefix('f').unwrap_or(item).trim();
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Ok(None);
    }
    match digits.parse::<usize>() {
        Ok(n) if (1..=FEATURE_COUNT).contains(&n) => Ok(Some(n)),
        _ => Err(FeatureSetError::OutOfRange(shown.to_string())),
    }
}

fn parse_item(item: &str, shown: &str) -> Result<u64, FeatureSetError> {
    if let Some(s) = NAMED_SETS.iter().find(|s| s.name == item) {
        return Ok(s.features.iter().fold(0, |m, &n| m | bit(n)));
    }
    if let Some(i) = FEATURE_NAMES.iter().position(|&n| n == item) {
        return Ok(bit(i + 1));
    }
    if let Some((a, b)) = item.split_once('-') {
        let (lo, hi) = match (number(a.trim(), shown)?, number(b.trim(), shown)?) {
            (Some(lo), Some(hi)) => (lo, hi),
            _ => return Err(FeatureSetError::UnknownName(shown.to_string())),
        };
        if hi < lo {
            return Err(FeatureSetError::Reversed(shown.to_string()));
        }
        return Ok((lo..=hi).fold(0, |m, n| m | bit(n)));
    }
    match number(item, shown)? {
        Some(n) => Ok(bit(n)),
        None => Err(FeatureSetError::UnknownName(shown.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn set(s: &str) -> FeatureSet {
        FeatureSet::parse(s).unwrap()
    }

    #[test]
    fn named_sets_are_valid_and_distinct() {
        for (i, a) in NAMED_SETS.iter().enumerate() {
            let fs = FeatureSet::from_features(a.features).unwrap();
            assert_eq!(
                fs.features(),
                a.features.to_vec(),
                "{} not ascending or has repeats",
                a.name
            );
            assert_eq!(set(a.name), fs);
            assert_eq!(fs.name(), Some(a.name));
            for b in &NAMED_SETS[i + 1..] {
                assert_ne!(
                    FeatureSet::from_features(b.features),
                    Some(fs),
                    "{} = {}",
                    a.name,
                    b.name
                );
            }
        }
        assert!(set("whole_body").is_whole_body());
        assert_eq!(FeatureSet::default(), set("whole_body"));
    }

    #[test]
    fn sides_and_halves_fit_together() {
        assert_eq!(set("right_arm,left_arm,hands"), set("arms"));
        assert_eq!(set("right_leg,left_leg,feet"), set("legs"));
        assert_eq!(set("arms,torso"), set("upper_body"));
        assert_eq!(set("legs,F39"), set("lower_body"));
        assert_eq!(set("toolbox_upper,toolbox_lower,toolbox_mix"), FeatureSet::WHOLE_BODY);
        // The ablation groups partition F1–F39.
        let mut m = 0u64;
        for g in ABLATION_GROUPS {
            let g = set(g).mask();
            assert_eq!(m & g, 0, "ablation groups overlap");
            m |= g;
        }
        assert_eq!(m, POSE_MASK);
        // Upper and lower halves do not share a feature; only F37, F38 are in neither.
        assert_eq!(set("upper_body").mask() & set("lower_body").mask(), 0);
        assert_eq!(
            set("upper_body").union(set("lower_body")).complement(),
            Some(set("F37,F38"))
        );
        // Each side holds the mirror of the other.
        for (r, l) in [("right_arm", "left_arm"), ("right_leg", "left_leg")] {
            let mirrored: Vec<usize> = set(r)
                .features()
                .iter()
                .map(|&n| {
                    crate::pose::MIRROR_PAIRS
                        .iter()
                        .find(|p| p.0 == n)
                        .expect("right feature")
                        .1
                })
                .collect();
            assert_eq!(FeatureSet::from_features(&mirrored), Some(set(l)));
        }
    }

    #[test]
    fn lists_ranges_and_names() {
        let legs = set("F15-F26,F31");
        assert_eq!(
            legs.features(),
            vec![15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 31]
        );
        assert_eq!(set(" f15 - f26 , 31 "), legs);
        assert_eq!(set("rknee_bent,lknee_bent"), set("F20,F21"));
        assert_eq!(set("RKNEE_BENT"), set("F20"));
        assert_eq!(set("F1-F39"), FeatureSet::WHOLE_BODY);
        assert_eq!(set("arms,legs").features().len(), 18 + 15);
        assert_eq!(set("F7,F7,F7-F7").features(), vec![7]);
    }

    #[test]
    fn invalid_sets_are_clear_errors() {
        use FeatureSetError::*;
        assert_eq!(FeatureSet::parse(""), Err(Empty));
        assert_eq!(FeatureSet::parse(" , ,"), Err(Empty));
        assert_eq!(FeatureSet::parse("F0"), Err(OutOfRange("F0".into())));
        assert_eq!(FeatureSet::parse("F40"), Err(OutOfRange("F40".into())));
        assert_eq!(FeatureSet::parse("F1-F40"), Err(OutOfRange("F1-F40".into())));
        assert_eq!(FeatureSet::parse("F26-F15"), Err(Reversed("F26-F15".into())));
        assert_eq!(FeatureSet::parse("upper_bod"), Err(UnknownName("upper_bod".into())));
        assert_eq!(FeatureSet::parse("arms,nose"), Err(UnknownName("nose".into())));
        assert_eq!(FeatureSet::parse("F1-knee"), Err(UnknownName("F1-knee".into())));
        assert_eq!(
            FeatureSet::parse("F99999999999999999999"),
            Err(OutOfRange("F99999999999999999999".into()))
        );
        let msg = FeatureSet::parse("upper_bod").unwrap_err().to_string();
        assert!(msg.contains("upper_body") && msg.contains("Fn-Fm"), "{msg}");
        assert!(FeatureSet::parse("F40").unwrap_err().to_string().contains("F1 to F39"));
        assert_eq!(FeatureSet::from_mask(0), None);
        assert_eq!(FeatureSet::from_features(&[0]), None);
        assert_eq!(FeatureSet::from_features(&[40]), None);
        assert_eq!(FeatureSet::WHOLE_BODY.complement(), None);
    }

    #[test]
    fn display_reads_back() {
        assert_eq!(set("arms").to_string(), "arms");
        assert_eq!(set("F15-F26,F31").to_string(), "F15-F26,F31");
        assert_eq!(set("F1,F3,F2").to_string(), "F1-F3");
        assert_eq!(feature_ranges(&[]), "");
    }

    #[test]
    fn projection_clears_exactly_the_other_features() {
        let p = Pose::from_bits((1 << 0) | (1 << 19) | (1 << 38)).unwrap(); // F1, F20, F39
        assert_eq!(set("legs").project(p), Pose::from_bits(1 << 19).unwrap());
        assert_eq!(
            set("lower_body").project(p),
            Pose::from_bits((1 << 19) | (1 << 38)).unwrap()
        );
        assert_eq!(set("right_arm").project(p), Pose::from_bits(1).unwrap());
        assert_eq!(set("torso").project(p), Pose::EMPTY);
    }

    fn any_set() -> impl Strategy<Value = FeatureSet> {
        (1u64..=POSE_MASK).prop_map(|m| FeatureSet::from_mask(m).unwrap())
    }

    proptest! {
        #[test]
        fn projection_is_idempotent(bits in 0u64..=POSE_MASK, s in any_set()) {
            let p = Pose::from_bits(bits).unwrap();
            let once = s.project(p);
            prop_assert_eq!(s.project(once), once);
            prop_assert_eq!(once.bits() & !s.mask(), 0);
            prop_assert_eq!(once.bits(), p.bits() & s.mask());
        }

        #[test]
        fn whole_body_is_identity(bits in 0u64..=POSE_MASK) {
            let p = Pose::from_bits(bits).unwrap();
            prop_assert_eq!(FeatureSet::WHOLE_BODY.project(p), p);
            prop_assert_eq!(set("whole_body").project(p), p);
        }

        #[test]
        fn text_round_trips(s in any_set()) {
            prop_assert_eq!(FeatureSet::parse(&s.to_string()), Ok(s));
            let numbers: Vec<String> = s.features().iter().map(|n| format!("F{n}")).collect();
            prop_assert_eq!(FeatureSet::parse(&numbers.join(",")), Ok(s));
            let names: Vec<&str> = s.features().iter().map(|&n| FEATURE_NAMES[n - 1]).collect();
            prop_assert_eq!(FeatureSet::parse(&names.join(",")), Ok(s));
        }

        #[test]
        fn lists_are_unions(a in any_set(), b in any_set()) {
            prop_assert_eq!(FeatureSet::parse(&format!("{a},{b}")), Ok(a.union(b)));
            let a_then_b = a.project(b.project(Pose::from_bits_truncate(u64::MAX)));
            prop_assert_eq!(a_then_b.bits(), a.mask() & b.mask());
        }

        #[test]
        fn ranges_parse(lo in 1usize..=39, len in 0usize..39) {
            let hi = (lo + len).min(39);
            let s = FeatureSet::parse(&format!("F{lo}-F{hi}")).unwrap();
            prop_assert_eq!(s.features(), (lo..=hi).collect::<Vec<_>>());
            if lo < hi {
                prop_assert_eq!(
                    FeatureSet::parse(&format!("F{hi}-F{lo}")),
                    Err(FeatureSetError::Reversed(format!("F{hi}-F{lo}")))
                );
            }
        }
    }
}
