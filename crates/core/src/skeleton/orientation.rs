//! Orientation of a clip: its up axis and its handedness.

use super::{body_forward, norm, sub};
use crate::canonical::{CanonicalMotion, Frame, Joint, Vec3};

/// A proper rotation that brings a clip's up axis to +Y, keeping
/// handedness (so *forward = left × up* still holds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UpAxis {
    /// `'X'`, `'Y'` or `'Z'`.
    pub axis: char,
    /// +1 or −1: the direction of that axis that points up.
    pub sign: i8,
}

impl UpAxis {
    /// Y up: nothing to do.
    pub const Y: UpAxis = UpAxis { axis: 'Y', sign: 1 };

    /// Maps a point of the file's coordinates to Y-up coordinates.
    #[inline]
    pub fn apply(self, p: Vec3) -> Vec3 {
        let [x, y, z] = p;
        match (self.axis, self.sign > 0) {
            ('Y', true) => p,
            ('Y', false) => [x, -y, -z], // 180° about X
            ('Z', true) => [x, z, -y],   // −90° about X
            ('Z', false) => [x, -z, y],  // +90° about X
            ('X', true) => [-y, x, z],   // +90° about Z
            ('X', false) => [y, -x, z],  // −90° about Z
            _ => p,
        }
    }
}

/// Detects the up axis of a clip from the direction root → neck in each
/// frame. A frame votes for a signed axis when that direction is within 45°
/// of it. Y up is the default and wins whenever at least 5 % of the frames
/// have the spine within 45° of +Y (someone stands upright at some point);
/// otherwise ±Z or ±X wins if more than half of the frames vote for it.
/// Averaging directions instead is fragile: HDM05 `depositFloorR` bends
/// forward long enough to average to a horizontal spine, and
/// `lieDownFloor` lies on the floor for most of the clip; both stay Y up
/// here. A Y-up clip spent entirely lying along one horizontal axis would
/// be misread; Y-up data never needs a negative Y (a clip upside down
/// throughout is left alone).
pub fn detect_up(motion: &CanonicalMotion) -> UpAxis {
    let mut votes = UpVotes::default();
    for fr in &motion.frames {
        votes.add(fr);
    }
    votes.up()
}

/// [`detect_up`] frame by frame: [`UpVotes::add`] each frame in order, then
/// [`UpVotes::up`].
#[derive(Debug, Clone, Default)]
pub struct UpVotes {
    /// Votes for +X, −X, +Y, −Y, +Z, −Z.
    votes: [usize; 6],
    /// Frames with a spine direction.
    n: usize,
}

impl UpVotes {
    /// One frame's vote.
    #[inline]
    pub fn add(&mut self, fr: &Frame) {
        let c45 = std::f64::consts::FRAC_1_SQRT_2;
        let d = sub(fr[Joint::Neck.index()], fr[Joint::Root.index()]);
        let l = norm(d);
        if !(l > 0.0 && l.is_finite()) {
            return;
        }
        self.n += 1;
        for (k, &dk) in d.iter().enumerate() {
            let c = dk / l;
            if c > c45 {
                self.votes[2 * k] += 1;
            } else if c < -c45 {
                self.votes[2 * k + 1] += 1;
            }
        }
    }

    /// The up axis the frames so far vote for.
    pub fn up(&self) -> UpAxis {
        let (votes, n) = (&self.votes, self.n);
        if n == 0 || votes[2] * 20 >= n {
            return UpAxis::Y;
        }
        for (slot, axis, sign) in [(4, 'Z', 1), (5, 'Z', -1), (0, 'X', 1), (1, 'X', -1)] {
            if votes[slot] * 2 > n {
                return UpAxis { axis, sign };
            }
        }
        UpAxis::Y
    }
}

/// Checks *forward = left × up* on a Y-up clip: left = lhip − rhip, up =
/// neck − root, and the feet (ankle → toes, both sides) should point along
/// left × up. Returns the mean cosine between the two over all frames
/// (positive for a right-handed clip, negative for a mirrored one, near 0
/// when undecidable).
pub fn handedness_score(motion: &CanonicalMotion) -> f64 {
    let mut h = Handedness::default();
    for fr in &motion.frames {
        h.add(fr);
    }
    h.score()
}

/// [`handedness_score`] frame by frame: [`Handedness::add`] each frame in
/// order, then [`Handedness::score`].
#[derive(Debug, Clone, Default)]
pub struct Handedness {
    acc: f64,
    n: usize,
}

impl Handedness {
    /// One frame's feet.
    #[inline]
    pub fn add(&mut self, fr: &Frame) {
        let fwd = body_forward(fr);
        for (a, t) in [(Joint::LAnkle, Joint::LToes), (Joint::RAnkle, Joint::RToes)] {
            let foot = sub(fr[t.index()], fr[a.index()]);
            let d = norm(fwd) * norm(foot);
            if d > 0.0 && d.is_finite() {
                self.acc += (fwd[0] * foot[0] + fwd[1] * foot[1] + fwd[2] * foot[2]) / d;
                self.n += 1;
            }
        }
    }

    /// The mean cosine of the frames so far (0 without any).
    pub fn score(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.acc / self.n as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_axis_rotations_are_proper() {
        // Each mapping must send its up axis to +Y and keep X × Y = Z.
        for (axis, sign, up) in [
            ('Y', 1, [0.0, 1.0, 0.0]),
            ('Y', -1, [0.0, -1.0, 0.0]),
            ('Z', 1, [0.0, 0.0, 1.0]),
            ('Z', -1, [0.0, 0.0, -1.0]),
            ('X', 1, [1.0, 0.0, 0.0]),
            ('X', -1, [-1.0, 0.0, 0.0]),
        ] {
            let u = UpAxis { axis, sign };
            assert_eq!(u.apply(up), [0.0, 1.0, 0.0], "{axis}{sign}");
            let x = u.apply([1.0, 0.0, 0.0]);
            let y = u.apply([0.0, 1.0, 0.0]);
            let z = u.apply([0.0, 0.0, 1.0]);
            let c = [
                x[1] * y[2] - x[2] * y[1],
                x[2] * y[0] - x[0] * y[2],
                x[0] * y[1] - x[1] * y[0],
            ];
            assert_eq!(c, z, "{axis}{sign} must be a proper rotation");
        }
    }
}
