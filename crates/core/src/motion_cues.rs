//! Per-frame travel and turning cues of a clip, computed at ingestion from
//! the canonical motion and carried beside the poses.
//!
//! The 39 features are invariant to rotation about the vertical and to
//! translation, so walking forwards, sideways, backwards and walking a curve
//! give the same poses. These cues give that information back, as one small
//! code per frame:
//!
//! * **heading**: the horizontal direction the pelvis and shoulders face,
//!   `forward = left × up` with `left = (lhip − rhip) + (lshoulder − rshoulder)`
//!   projected onto the ground plane (Y up, [`crate::canonical`]); its angle
//!   (yaw) is unwrapped over the clip;
//! * **turning**: the yaw rate over a centred window of `window_s` seconds:
//!   left (counter-clockwise seen from above) above `turn_deg_per_s`, right
//!   below its negative, else none;
//! * **travel**: the root's horizontal displacement over the same window, in
//!   leg lengths per second (leg = mean hip–knee + knee–ankle length of the
//!   clip, so the units of the file do not matter), expressed in the body's
//!   own frame: still below `still_speed`, else its direction relative to
//!   the heading in one of 16 sectors of 22.5° ([`SECTORS`]; sector 0 is
//!   straight ahead ±11.25°, 4 sideways left, 8 backwards, 12 sideways
//!   right) and its speed, slow or fast (from `fast_speed`):
//!   `travel = 0` (still) or `1 + sector + 16·fast`.
//!
//! `code = travel · 3 + turning` ([`CUE_CODES`] = 99 codes, 7 bits). The code depends
//! on the clip alone, so an inserted clip gets its cues at once.

use crate::canonical::{CanonicalMotion, Joint, Vec3};

/// Number of distinct cue codes (5 travel classes × 3 turning classes).
pub const CUE_CODES: u8 = ((1 + 2 * SECTORS) * 3) as u8;

/// Travel direction sectors (22.5° each, sector 0 centred on straight ahead,
/// counted towards the left: sector 4 is sideways left, 8 backwards).
pub const SECTORS: usize = 16;

/// Thresholds of the cues.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CueParams {
    /// Length of the centred window (seconds).
    pub window_s: f64,
    /// Yaw rate (degrees per second) above which a frame turns.
    pub turn_deg_per_s: f64,
    /// Root speed (leg lengths per second) below which a frame is still.
    pub still_speed: f64,
    /// Root speed (leg lengths per second) from which a frame travels fast.
    pub fast_speed: f64,
}

impl Default for CueParams {
    fn default() -> Self {
        CueParams {
            window_s: 0.5,
            turn_deg_per_s: 30.0,
            still_speed: 0.3,
            fast_speed: 2.5,
        }
    }
}

/// Turning classes (the code's `turning` part).
pub const TURN_NAMES: [&str; 3] = ["none", "left", "right"];

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn len(a: Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The unwrapped yaw (radians) of every frame: the angle of the horizontal
/// forward vector, atan2(fx, fz) (positive from +Z towards +X, i.e. a left
/// turn). A frame whose left vector is vertical keeps the previous yaw.
pub fn yaw(motion: &CanonicalMotion) -> Vec<f64> {
    let mut out = Vec::with_capacity(motion.len());
    let mut prev: Option<f64> = None;
    for t in 0..motion.len() {
        let hips = sub(motion.at(t, Joint::LHip), motion.at(t, Joint::RHip));
        let shoulders = sub(motion.at(t, Joint::LShoulder), motion.at(t, Joint::RShoulder));
        let (lx, lz) = (hips[0] + shoulders[0], hips[2] + shoulders[2]);
        // forward = left × up = (−lz, 0, lx)
        let (fx, fz) = (-lz, lx);
        let a = if fx * fx + fz * fz > 1e-18 {
            fx.atan2(fz)
        } else {
            prev.unwrap_or(0.0)
        };
        let a = match prev {
            Some(p) => {
                // Unwrap: the representative of a nearest to p.
                let tau = std::f64::consts::TAU;
                a + tau * ((p - a) / tau).round()
            }
            None => a,
        };
        prev = Some(a);
        out.push(a);
    }
    out
}

/// The cue code of every frame ([`CUE_CODES`] values).
pub fn frame_cues(motion: &CanonicalMotion, p: &CueParams) -> Vec<u8> {
    let n = motion.len();
    if n == 0 {
        return Vec::new();
    }
    let fps = if motion.frame_rate > 0.0 {
        motion.frame_rate
    } else {
        30.0
    };
    let half = ((p.window_s * fps / 2.0).round() as usize).max(1);
    let yaw = yaw(motion);
    let mut leg = 0.0;
    for t in 0..n {
        for (h, k, a) in [
            (Joint::LHip, Joint::LKnee, Joint::LAnkle),
            (Joint::RHip, Joint::RKnee, Joint::RAnkle),
        ] {
            leg += len(sub(motion.at(t, h), motion.at(t, k))) + len(sub(motion.at(t, k), motion.at(t, a)));
        }
    }
    leg /= 2.0 * n as f64;
    let leg = if leg > 0.0 { leg } else { 1.0 };
    let turn_rate = p.turn_deg_per_s.to_radians();
    (0..n)
        .map(|t| {
            let a = t.saturating_sub(half);
            let b = (t + half).min(n - 1);
            if b == a {
                return 0;
            }
            let dt = (b - a) as f64 / fps;
            let rate = (yaw[b] - yaw[a]) / dt;
            let turning = if rate > turn_rate {
                1
            } else if rate < -turn_rate {
                2
            } else {
                0
            };
            let d = sub(motion.at(b, Joint::Root), motion.at(a, Joint::Root));
            let (vx, vz) = (d[0] / dt / leg, d[2] / dt / leg);
            let h = yaw[t];
            let (fx, fz) = (h.sin(), h.cos());
            // left = (fz, 0, −fx)
            let fwd = vx * fx + vz * fz;
            let left = vx * fz - vz * fx;
            let speed = (vx * vx + vz * vz).sqrt();
            let travel = if speed < p.still_speed {
                0
            } else {
                let a = left.atan2(fwd).to_degrees();
                let sector = (((a + 360.0 + 11.25) % 360.0) / 22.5) as usize % SECTORS;
                1 + sector + if speed >= p.fast_speed { SECTORS } else { 0 }
            };
            (travel * 3 + turning) as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canonical::{Frame, JOINT_COUNT};

    /// A stick body at `pos` facing yaw `h` (0 = +Z), legs of length 2.
    fn body(pos: [f64; 2], h: f64) -> Frame {
        let mut f: Frame = [[0.0; 3]; JOINT_COUNT];
        let (fx, fz) = (h.sin(), h.cos());
        let (lx, lz) = (fz, -fx);
        let at = |side: f64, y: f64| [pos[0] + side * lx * 0.2, y, pos[1] + side * lz * 0.2];
        f[Joint::Root.index()] = [pos[0], 2.0, pos[1]];
        f[Joint::LHip.index()] = at(1.0, 2.0);
        f[Joint::RHip.index()] = at(-1.0, 2.0);
        f[Joint::LKnee.index()] = at(1.0, 1.0);
        f[Joint::RKnee.index()] = at(-1.0, 1.0);
        f[Joint::LAnkle.index()] = at(1.0, 0.0);
        f[Joint::RAnkle.index()] = at(-1.0, 0.0);
        f[Joint::LShoulder.index()] = at(1.5, 3.0);
        f[Joint::RShoulder.index()] = at(-1.5, 3.0);
        f
    }

    fn clip(f: impl Fn(f64) -> Frame) -> CanonicalMotion {
        CanonicalMotion {
            frame_rate: 30.0,
            frames: (0..60).map(|i| f(i as f64 / 30.0)).collect(),
        }
    }

    fn majority(c: &[u8]) -> u8 {
        let mut n = [0; CUE_CODES as usize];
        for &x in c {
            n[x as usize] += 1;
        }
        (0..CUE_CODES).max_by_key(|&x| n[x as usize]).unwrap()
    }

    #[test]
    fn travel_and_turning_classes() {
        let p = CueParams::default();
        // Facing +X (yaw 90°), walking +X at 1 leg (2 units) per second:
        // sector 0, slow, travel 1.
        let h = std::f64::consts::FRAC_PI_2;
        assert_eq!(majority(&frame_cues(&clip(|t| body([2.0 * t, 0.0], h)), &p)), 3);
        // Running at 3 legs per second: fast, travel 17.
        assert_eq!(majority(&frame_cues(&clip(|t| body([6.0 * t, 0.0], h)), &p)), 51);
        // Same facing, walking −X: back (sector 8).
        assert_eq!(majority(&frame_cues(&clip(|t| body([-2.0 * t, 0.0], h)), &p)), 27);
        // Facing +Z, walking +X: +X is the body's left (sector 4), −X its right (12).
        assert_eq!(majority(&frame_cues(&clip(|t| body([2.0 * t, 0.0], 0.0)), &p)), 15);
        assert_eq!(majority(&frame_cues(&clip(|t| body([-2.0 * t, 0.0], 0.0)), &p)), 39);
        // Diagonally forward-left (45°): sector 2.
        assert_eq!(majority(&frame_cues(&clip(|t| body([1.4 * t, 1.4 * t], 0.0)), &p)), 9);
        // Standing, turning left at 90°/s, then right.
        assert_eq!(majority(&frame_cues(&clip(|t| body([0.0, 0.0], t * 1.57)), &p)), 1);
        assert_eq!(majority(&frame_cues(&clip(|t| body([0.0, 0.0], -t * 1.57)), &p)), 2);
        // Standing still.
        assert_eq!(majority(&frame_cues(&clip(|_| body([0.0, 0.0], 0.3)), &p)), 0);
    }

    #[test]
    fn yaw_unwraps_past_pi() {
        let m = clip(|t| body([0.0, 0.0], 3.0 + 2.0 * t));
        let y = yaw(&m);
        assert!((y[59] - y[0] - 2.0 * 59.0 / 30.0).abs() < 1e-9, "{} {}", y[0], y[59]);
    }
}
