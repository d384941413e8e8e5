//! The pose: one frame's 39 boolean geometric features, packed in a `u64`.
//!
//! Bit `i - 1` holds feature F_i (the packing of `docs/features-spec.md` and of the
//! reference CSVs); bits 39..63 are always zero. The text form is 39
//! characters of `0`/`1` with F1 **first** (leftmost), the same order as the
//! bits of PostgreSQL's `bit(39)`.

use std::fmt;

/// Number of features in a pose.
pub const FEATURE_COUNT: usize = 39;

/// The bits a pose may use.
pub const POSE_MASK: u64 = (1u64 << FEATURE_COUNT) - 1;

/// Names of F1 … F39, in order (`docs/features-spec.md` §3). In every right/left pair
/// the right side comes first, as in the spec (F20 is the right knee).
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] = [
    "rhand_forward",           // F1
    "lhand_forward",           // F2
    "rhand_above_neck",        // F3
    "lhand_above_neck",        // F4
    "rhand_moving_up",         // F5
    "lhand_moving_up",         // F6
    "relbow_bent",             // F7
    "lelbow_bent",             // F8
    "hands_apart",             // F9
    "hands_approaching",       // F10
    "rhand_away_from_root",    // F11
    "lhand_away_from_root",    // F12
    "rhand_fast",              // F13
    "lhand_fast",              // F14
    "rfoot_behind_lleg",       // F15
    "lfoot_behind_rleg",       // F16
    "rfoot_raised",            // F17
    "lfoot_raised",            // F18
    "feet_apart",              // F19
    "rknee_bent",              // F20
    "lknee_bent",              // F21
    "feet_crossed",            // F22
    "feet_approaching",        // F23
    "feet_moving_apart",       // F24
    "rfoot_fast",              // F25
    "lfoot_fast",              // F26
    "rhumerus_abducted",       // F27
    "lhumerus_abducted",       // F28
    "rfemur_abducted",         // F29
    "lfemur_abducted",         // F30
    "root_behind_feet",        // F31
    "spine_horizontal",        // F32
    "rhand_low",               // F33
    "lhand_low",               // F34
    "shoulders_rotated_right", // F35
    "shoulders_rotated_left",  // F36
    "body_compressed",         // F37
    "wide_coverage",           // F38
    "root_fast",               // F39
];

/// The right/left feature pairs (1-based feature numbers, right first).
/// Mirroring a clip left↔right swaps exactly these.
pub const MIRROR_PAIRS: [(usize, usize); 14] = [
    (1, 2),
    (3, 4),
    (5, 6),
    (7, 8),
    (11, 12),
    (13, 14),
    (15, 16),
    (17, 18),
    (20, 21),
    (25, 26),
    (27, 28),
    (29, 30),
    (33, 34),
    (35, 36),
];

/// Why a text, bit string or number is not a pose.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PoseError {
    /// The text or bit string had the wrong number of bits.
    WrongLength(usize),
    /// A character other than `0` or `1`, at this 1-based position.
    BadChar { ch: char, position: usize },
    /// An integer with bits set above bit 38.
    OutOfRange(u64),
    /// A feature number outside 1..=39.
    NoSuchFeatureNumber(i64),
    /// A feature name not in [`FEATURE_NAMES`].
    UnknownFeature(String),
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoseError::WrongLength(n) => {
                write!(f, "pose needs exactly {FEATURE_COUNT} bits, got {n}")
            }
            PoseError::BadChar { ch, position } => write!(
                f,
                "invalid character {ch:?} at position {position} of a pose: only 0 and 1 are allowed"
            ),
            PoseError::OutOfRange(v) => write!(f, "pose value {v} has bits set above the {FEATURE_COUNT} features"),
            PoseError::NoSuchFeatureNumber(n) => write!(
                f,
                "feature number {n} is out of range: features are numbered 1 to {FEATURE_COUNT}"
            ),
            PoseError::UnknownFeature(name) => write!(f, "unknown pose feature {name:?}"),
        }
    }
}

impl std::error::Error for PoseError {}

/// One frame's 39 features. Bit `i - 1` is F_i.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Pose(u64);

impl Pose {
    /// The pose with no feature set.
    pub const EMPTY: Pose = Pose(0);

    /// From the packed integer (bit i-1 = F_i); bits above 38 are an error.
    pub fn from_bits(bits: u64) -> Result<Pose, PoseError> {
        if bits & !POSE_MASK != 0 {
            Err(PoseError::OutOfRange(bits))
        } else {
            Ok(Pose(bits))
        }
    }

    /// From the packed integer, dropping any bits above 38.
    #[inline]
    pub const fn from_bits_truncate(bits: u64) -> Pose {
        Pose(bits & POSE_MASK)
    }

    /// The packed integer (bit i-1 = F_i).
    #[inline]
    pub const fn bits(self) -> u64 {
        self.0
    }

    /// Feature F_n, `n` in 1..=39.
    pub fn feature(self, n: usize) -> bool {
        assert!((1..=FEATURE_COUNT).contains(&n), "feature number {n} out of range");
        self.0 >> (n - 1) & 1 == 1
    }

    /// This pose with F_n set to `on`.
    pub fn with_feature(self, n: usize, on: bool) -> Pose {
        assert!((1..=FEATURE_COUNT).contains(&n), "feature number {n} out of range");
        let bit = 1u64 << (n - 1);
        Pose(if on { self.0 | bit } else { self.0 & !bit })
    }

    /// Number of features set.
    #[inline]
    pub const fn count(self) -> u32 {
        self.0.count_ones()
    }

    /// Hamming distance: the number of features in which two poses differ.
    #[inline]
    pub const fn hamming(self, other: Pose) -> u32 {
        (self.0 ^ other.0).count_ones()
    }

    /// Complement within the 39 features.
    #[inline]
    pub const fn complement(self) -> Pose {
        Pose(!self.0 & POSE_MASK)
    }

    /// The key that orders poses as PostgreSQL orders their `bit(39)` form
    /// (F1 most significant).
    #[inline]
    pub const fn bit_string_key(self) -> u64 {
        self.0.reverse_bits() >> (64 - FEATURE_COUNT)
    }

    /// Inverse of [`Pose::bit_string_key`]: from the 39-bit integer whose most
    /// significant bit is F1.
    #[inline]
    pub const fn from_bit_string_key(key: u64) -> Pose {
        Pose((key << (64 - FEATURE_COUNT)).reverse_bits() & POSE_MASK)
    }

    /// Parse the text form: exactly 39 `0`/`1` characters, F1 first.
    pub fn parse(text: &str) -> Result<Pose, PoseError> {
        let n = text.chars().count();
        if n != FEATURE_COUNT {
            return Err(PoseError::WrongLength(n));
        }
        let mut bits = 0u64;
        for (i, ch) in text.chars().enumerate() {
            match ch {
                '0' => {}
                '1' => bits |= 1 << i,
                _ => return Err(PoseError::BadChar { ch, position: i + 1 }),
            }
        }
        Ok(Pose(bits))
    }

    /// Names of the set features, in feature order.
    pub fn feature_names(self) -> Vec<&'static str> {
        (0..FEATURE_COUNT)
            .filter(|i| self.0 >> i & 1 == 1)
            .map(|i| FEATURE_NAMES[i])
            .collect()
    }

    /// The pose with exactly the named features set (the inverse of
    /// [`Pose::feature_names`]); an unknown name is an error.
    pub fn from_feature_names<S: AsRef<str>>(names: &[S]) -> Result<Pose, PoseError> {
        let mut bits = 0u64;
        for name in names {
            let name = name.as_ref();
            let i = feature_index(name).ok_or_else(|| PoseError::UnknownFeature(name.to_string()))?;
            bits |= 1 << i;
        }
        Ok(Pose(bits))
    }

    /// The pose mirrored left↔right: every pair of [`MIRROR_PAIRS`] swapped.
    pub fn mirrored(self) -> Pose {
        let mut out = self.0;
        for &(r, l) in MIRROR_PAIRS.iter() {
            let rb = self.0 >> (r - 1) & 1;
            let lb = self.0 >> (l - 1) & 1;
            out &= !((1 << (r - 1)) | (1 << (l - 1)));
            out |= lb << (r - 1) | rb << (l - 1);
        }
        Pose(out)
    }
}

/// The 0-based index of a feature name.
pub fn feature_index(name: &str) -> Option<usize> {
    FEATURE_NAMES.iter().position(|&n| n == name)
}

impl fmt::Display for Pose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut s = [b'0'; FEATURE_COUNT];
        for (i, c) in s.iter_mut().enumerate() {
            if self.0 >> i & 1 == 1 {
                *c = b'1';
            }
        }
        f.write_str(std::str::from_utf8(&s).expect("ascii"))
    }
}

impl fmt::Debug for Pose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Pose({self})")
    }
}

impl std::str::FromStr for Pose {
    type Err = PoseError;
    fn from_str(s: &str) -> Result<Pose, PoseError> {
        Pose::parse(s)
    }
}

impl std::ops::BitXor for Pose {
    type Output = Pose;
    fn bitxor(self, o: Pose) -> Pose {
        Pose(self.0 ^ o.0)
    }
}

impl std::ops::BitAnd for Pose {
    type Output = Pose;
    fn bitand(self, o: Pose) -> Pose {
        Pose(self.0 & o.0)
    }
}

impl std::ops::BitOr for Pose {
    type Output = Pose;
    fn bitor(self, o: Pose) -> Pose {
        Pose(self.0 | o.0)
    }
}

impl std::ops::Not for Pose {
    type Output = Pose;
    fn not(self) -> Pose {
        self.complement()
    }
}

impl PartialOrd for Pose {
    fn partial_cmp(&self, other: &Pose) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// Poses order as their `bit(39)` text does: F1 is the most significant.
impl Ord for Pose {
    fn cmp(&self, other: &Pose) -> std::cmp::Ordering {
        self.bit_string_key().cmp(&other.bit_string_key())
    }
}

impl serde::Serialize for Pose {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u64(self.0)
    }
}

impl<'de> serde::Deserialize<'de> for Pose {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Pose, D::Error> {
        let v = u64::deserialize(d)?;
        Pose::from_bits(v).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trip_and_f1_leftmost() {
        let p = Pose::parse("100000000000000000000000000000000000001").unwrap();
        assert!(p.feature(1));
        assert!(p.feature(39));
        assert_eq!(p.count(), 2);
        assert_eq!(p.bits(), 1 | 1 << 38);
        assert_eq!(p.to_string(), "100000000000000000000000000000000000001");
    }

    #[test]
    fn reference_packing() {
        // From bandai-namco-1/poses-reference.csv: pose 16787456 has bits
        // 000000000001010000000000100000000000000.
        let p = Pose::from_bits(16787456).unwrap();
        assert_eq!(p.to_string(), "000000000001010000000000100000000000000");
    }

    #[test]
    fn parse_errors() {
        assert_eq!(Pose::parse("101"), Err(PoseError::WrongLength(3)));
        assert_eq!(
            Pose::parse(&format!("{}x", "0".repeat(38))),
            Err(PoseError::BadChar { ch: 'x', position: 39 })
        );
        assert_eq!(
            PoseError::WrongLength(12).to_string(),
            "pose needs exactly 39 bits, got 12"
        );
        assert!(Pose::from_bits(1 << 39).is_err());
    }

    #[test]
    fn operators() {
        let a = Pose::from_bits(0b1011).unwrap();
        let b = Pose::from_bits(0b0110).unwrap();
        assert_eq!(a.hamming(b), 3);
        assert_eq!((a ^ b).bits(), 0b1101);
        assert_eq!((a & b).bits(), 0b0010);
        assert_eq!((a | b).bits(), 0b1111);
        assert_eq!((!Pose::EMPTY).bits(), POSE_MASK);
        assert_eq!((!a).count(), 36);
    }

    #[test]
    fn ordering_matches_bit_string_order() {
        let mut poses: Vec<Pose> = (0..500u64)
            .map(|i| Pose::from_bits_truncate(i.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
            .collect();
        poses.sort();
        let texts: Vec<String> = poses.iter().map(|p| p.to_string()).collect();
        let mut sorted = texts.clone();
        sorted.sort();
        assert_eq!(texts, sorted);
        for p in &poses {
            assert_eq!(Pose::from_bit_string_key(p.bit_string_key()), *p);
        }
    }

    #[test]
    fn feature_names_round_trip() {
        let p = Pose::from_bits(0b101 | 1 << 38).unwrap();
        let names = p.feature_names();
        assert_eq!(names, vec!["rhand_forward", "rhand_above_neck", "root_fast"]);
        assert_eq!(Pose::from_feature_names(&names).unwrap(), p);
        assert_eq!(
            Pose::from_feature_names(&["nope"]),
            Err(PoseError::UnknownFeature("nope".into()))
        );
        let mut all = FEATURE_NAMES.to_vec();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), FEATURE_COUNT);
    }

    #[test]
    fn mirror_swaps_pairs_only() {
        let p = Pose::from_feature_names(&["rhand_forward", "rknee_bent", "feet_apart"]).unwrap();
        let m = p.mirrored();
        assert_eq!(m.feature_names(), vec!["lhand_forward", "feet_apart", "lknee_bent"]);
        assert_eq!(m.mirrored(), p);
    }
}
