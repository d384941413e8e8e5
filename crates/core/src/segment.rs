//! Adaptive segmentation: a clip's pose sequence with every run of identical
//! consecutive poses collapsed into one segment.
//!
//! The boolean features change only at a few frames, so a clip is a short
//! sequence of *segments* (a pose and how many frames it was held). With
//! segmentation **on**, every segment counts as **one** unit when a clip or a
//! query populates or queries the vocabulary tree: a pose held for 80 frames
//! counts once, like a pose held for 1 frame, so the scores measure the
//! sequence of poses a motion goes through and not how long it lingers in
//! each. With segmentation **off**, every frame is one unit.
//!
//! Both modes are expressed the same way, as *units*: `(pose, count)` pairs
//! (see [`units`]). A unit's `count` is how many times it is counted in
//! n_i / m_i (the frame counts of the scoring formulas): 1 for each segment
//! when segmented, its run length (= 1 per frame) when not. The run length of a segment is
//! kept in [`Segment::frames`] (for display, timing, and the build-frame
//! sampling), but it is never a weight in scoring.

use crate::pose::Pose;
use serde::{Deserialize, Serialize};

/// A run of identical consecutive poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Segment {
    /// The pose held during the run.
    pub pose: Pose,
    /// 0-based index of the run's first frame in the clip.
    pub start: u32,
    /// Number of frames in the run (≥ 1).
    pub frames: u32,
}

/// Collapses runs of identical consecutive poses. The segments cover the clip
/// exactly: their `frames` add up to `poses.len()`, and no two consecutive
/// segments have the same pose.
pub fn segment(poses: &[Pose]) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for (i, &p) in poses.iter().enumerate() {
        match out.last_mut() {
            Some(s) if s.pose == p => s.frames += 1,
            _ => out.push(Segment {
                pose: p,
                start: i as u32,
                frames: 1,
            }),
        }
    }
    out
}

/// The inverse of [`segment`]: every segment's pose repeated `frames` times.
pub fn expand(segments: &[Segment]) -> Vec<Pose> {
    let mut out = Vec::with_capacity(segments.iter().map(|s| s.frames as usize).sum());
    for s in segments {
        out.extend(std::iter::repeat_n(s.pose, s.frames as usize));
    }
    out
}

/// A clip's scoring units: `(pose, count)` pairs, in clip order.
///
/// * `segmented == false`: one unit per segment with its run length as the
///   count — the same n_i / m_i as one count-1 unit per frame (counts are
///   additive), in fewer units.
/// * `segmented == true`: one unit per segment, count 1 (a segment counts
///   as one frame, whatever its run length).
pub fn units(poses: &[Pose], segmented: bool) -> Vec<(Pose, u32)> {
    if segmented {
        segment(poses).into_iter().map(|s| (s.pose, 1)).collect()
    } else {
        segment(poses).into_iter().map(|s| (s.pose, s.frames)).collect()
    }
}

/// Every `step`-th frame, starting with the first (frames 1, 1+step, …): the
/// toolbox keeps every 4th frame of 120 Hz HDM05 data for its indexes.
/// `step` 0 or 1 keeps all frames.
pub fn downsample(poses: &[Pose], step: usize) -> Vec<Pose> {
    if step <= 1 {
        return poses.to_vec();
    }
    poses.iter().step_by(step).copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(b: u64) -> Pose {
        Pose::from_bits(b).unwrap()
    }

    #[test]
    fn collapses_runs() {
        let poses = [p(1), p(1), p(2), p(2), p(2), p(1), p(3)];
        let s = segment(&poses);
        assert_eq!(
            s,
            vec![
                Segment {
                    pose: p(1),
                    start: 0,
                    frames: 2
                },
                Segment {
                    pose: p(2),
                    start: 2,
                    frames: 3
                },
                Segment {
                    pose: p(1),
                    start: 5,
                    frames: 1
                },
                Segment {
                    pose: p(3),
                    start: 6,
                    frames: 1
                },
            ]
        );
        assert_eq!(expand(&s), poses.to_vec());
        assert!(segment(&[]).is_empty());
    }

    #[test]
    fn units_count_segments_once() {
        let poses = [p(1), p(1), p(1), p(2)];
        assert_eq!(units(&poses, true), vec![(p(1), 1), (p(2), 1)]);
        assert_eq!(units(&poses, false), vec![(p(1), 3), (p(2), 1)]);
    }

    #[test]
    fn downsample_keeps_first_of_each_step() {
        let poses: Vec<Pose> = (0..10).map(p).collect();
        assert_eq!(downsample(&poses, 4), vec![p(0), p(4), p(8)]);
        assert_eq!(downsample(&poses, 1).len(), 10);
    }
}
