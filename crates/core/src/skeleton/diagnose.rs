//! What the mapping rules find in a BVH file's rig, also when they cannot
//! map it: the joints it has, the canonical joints found and missing, and a
//! partial mapping to complete (`motion_clip_info` on an unmappable file).

use serde_json::{Map, Value};

use super::mapping::{attempt, Source};
use crate::canonical::Joint;
use crate::formats::{self, bvh, LoadOptions, MotionError};

/// The outcome of [`diagnose_bvh`].
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnosis {
    /// Number of frames.
    pub frames: usize,
    /// Frames per second (the caller's override, else the file's).
    pub frame_rate: f64,
    /// The rig's joint names (not End Sites), in file order.
    pub joints_found: Vec<String>,
    /// The family label of the automatic rules, or `"user"`.
    pub label: String,
    /// Canonical joint → rig point (name, `"synthesised"` or
    /// `"midpoint(a, b)"`) for every joint found.
    pub found: Vec<(String, String)>,
    /// Canonical joints not found.
    pub missing: Vec<String>,
    /// Entries of the caller's mapping that could not be used.
    pub problems: Vec<String>,
    /// Derivations made for the joints found.
    pub notes: Vec<String>,
}

impl Diagnosis {
    /// A mapping to start from: the joints found as rig joint names (the
    /// canonical joints found by synthesis or as a midpoint are left out,
    /// the rules find them again), as a JSON object.
    pub fn suggested(&self) -> Value {
        let mut m = Map::new();
        for (c, r) in &self.found {
            if r != "synthesised" && !r.starts_with("midpoint(") {
                m.insert(c.clone(), Value::String(r.clone()));
            }
        }
        Value::Object(m)
    }
}

/// Parses a BVH file and runs the mapping rules (with `opts.mapping`)
/// without requiring them to succeed. Fails only when the file itself is
/// malformed.
pub fn diagnose_bvh(bytes: &[u8], opts: &LoadOptions) -> Result<Diagnosis, MotionError> {
    let file = bvh::parse(bytes)?;
    let rig = file.rig();
    let program = file.fk_program();
    let all: Vec<usize> = (0..rig.points.len()).collect();
    let mut first = Vec::with_capacity(all.len());
    program
        .run(&file.values, 1, &all, &mut first)
        .map_err(|e| MotionError::new(formats::ErrorKind::Syntax, format!("internal error: {}", e.0)))?;
    let a = attempt(&rig, &first, opts.mapping.as_ref());
    let name_of = |i: usize| rig.points.get(i).map(|p| p.name.clone()).unwrap_or_default();
    let found = Joint::ALL
        .iter()
        .filter_map(|j| {
            let desc = match a.partial[j.index()]? {
                Source::Point(i) => name_of(i),
                Source::Midpoint(x, y) => format!("midpoint({}, {})", name_of(x), name_of(y)),
                Source::HeadTop | Source::Fingers | Source::ToeTip(_) | Source::FootTip => "synthesised".to_string(),
            };
            Some((j.name().to_string(), desc))
        })
        .collect();
    let frame_rate = match opts.frame_rate {
        Some(r) => r,
        None => formats::rate_from_frame_time(file.frame_time),
    };
    Ok(Diagnosis {
        frames: file.frames,
        frame_rate,
        joints_found: rig.joint_names(),
        label: a.label.to_string(),
        found,
        missing: a.missing.iter().map(|s| s.to_string()).collect(),
        problems: a.problems,
        notes: a.notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HAND: &str = "HIERARCHY\nROOT lHand\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition \
                        Zrotation Xrotation Yrotation\n JOINT lMid1\n {\n  OFFSET 8 1 3\n  CHANNELS 3 Zrotation \
                        Xrotation Yrotation\n  End Site\n  {\n   OFFSET 3 0 1\n  }\n }\n}\nMOTION\nFrames: 2\n\
                        Frame Time: 0.0333333\n0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0 0\n";

    #[test]
    fn a_hand_is_diagnosed_not_refused() {
        let d = diagnose_bvh(HAND.as_bytes(), &LoadOptions::default()).unwrap();
        assert_eq!(d.frames, 2);
        assert_eq!(d.frame_rate, 30.0);
        assert_eq!(d.joints_found, vec!["lHand", "lMid1"]);
        assert!(d.missing.contains(&"root".to_string()), "{:?}", d.missing);
        assert!(d.missing.contains(&"lhip".to_string()));
        // lHand is a left wrist by its name.
        assert_eq!(d.suggested()["lwrist"], Value::String("lHand".into()));
        assert!(formats::load_bvh(HAND.as_bytes(), &LoadOptions::default()).is_err());
    }

    #[test]
    fn malformed_files_still_fail() {
        assert!(diagnose_bvh(b"HIERARCHY\n", &LoadOptions::default()).is_err());
    }
}
