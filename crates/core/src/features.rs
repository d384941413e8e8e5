//! The 39 relational pose features F1–F39 of `docs/features-spec.md` (the HDM05 MoCap
//! Toolbox's `AK_upper`, `AK_lower` and `AK_mix` features, toolbox
//! thresholds), computed on a [`CanonicalMotion`].
//!
//! * [`extract_poses`]: one [`Pose`] per frame.
//! * [`trace_features`]: the same, plus every feature's continuous value x
//!   per frame, the clip's [`BodyMeasures`] and concrete [`Thresholds`] (for
//!   reports and debugging).
//!
//! How the spec is read where it leaves room (each point is also what the
//! independent reference implementation of `reference-poses.md` does):
//!
//! * **Body measures** (hl, hlL, sw, hw, cl, bl) come from the clip's first
//!   frame only.
//! * **Smoothing** `V_w` uses the clip's `frame_rate` as given (the loaders
//!   snap it); the window is W = max(1, ceil(w·fs/1000)), h = ceil(W/2),
//!   and a clip shorter than the window is padded by *repeated* mirroring
//!   (see [`smoothed_velocity`]). A 1-frame clip has zero velocity.
//! * **Degenerate geometry**: a zero-length direction (unit vector, plane
//!   normal of collinear points, either side of an angle) makes the feature's
//!   value NaN for that frame, and NaN fails both the strict and the lenient
//!   test, so the bit is 0 and the hysteresis state resets. Degenerate body
//!   measures (e.g. hl = 0) are *not* guarded: thresholds become 0, exactly
//!   as the formulas say.
//! * **Hysteresis**: `state(t) = hold(t) ∧ (state(t−1) ∨ on(t))`, state
//!   false before frame 1, for all 39 features.
//! * **Angles** are `acos` of the normalised dot product, clamped to
//!   [−1, 1], in degrees.
//!
//! The cost is linear in the clip length and independent of the smoothing
//! windows (prefix sums); per-clip buffers are reused through
//! [`FeatureExtractor`].

mod primitives;
pub mod sets;
mod smooth;
mod spec;

use crate::canonical::{CanonicalMotion, Frame, Joint, Vec3};
use crate::pose::{Pose, FEATURE_COUNT};

use crate::geom::{norm, sub, unit};
use primitives::{angle_cos, cos_to_deg, plane_normal, proj};
pub use sets::{FeatureSet, FeatureSetError, NAMED_SETS};
use smooth::{smooth_group, Scratch};
pub use smooth::{smoothed_velocity, window_frames};
pub use spec::{BodyMeasures, FeatureSpec, Measure, Test, Thresholds, FEATURE_SPECS};

/// Smoothing window of F1, F2, F5, F6 (ms).
pub const WINDOW_HAND_MS: f64 = 250.0;
/// Smoothing window of F10, F13, F14, F23–F26 (ms).
pub const WINDOW_FAST_MS: f64 = 100.0;

/// Every feature's continuous value x per frame, with what it is compared
/// against. `values[t][i]` is x of F_{i+1} at frame t (NaN on a degenerate
/// frame); `poses[t]` is the result after thresholds and hysteresis.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureTrace {
    /// Frame rate the velocities were computed at.
    pub frame_rate: f64,
    /// Body measures (first frame).
    pub measures: BodyMeasures,
    /// The clip's concrete thresholds.
    pub thresholds: Thresholds,
    /// x per frame per feature.
    pub values: Vec<[f64; FEATURE_COUNT]>,
    /// Strict-test results per frame (bit i−1 = F_i), before hysteresis.
    pub on: Vec<u64>,
    /// Lenient-test results per frame, before hysteresis.
    pub hold: Vec<u64>,
    /// The poses.
    pub poses: Vec<Pose>,
}

/// One pose per frame of `motion` (empty for an empty motion).
pub fn extract_poses(motion: &CanonicalMotion) -> Vec<Pose> {
    FeatureExtractor::default().poses(motion)
}

/// [`extract_poses`], with every buffer that grows with the clip reserved
/// first: a failed allocation is an [`ErrorKind::OutOfMemory`] error rather
/// than an abort. Checks for interrupts
/// ([`crate::formats::check_interrupts`]) every few thousand frames.
///
/// [`ErrorKind::OutOfMemory`]: crate::formats::ErrorKind::OutOfMemory
pub fn try_extract_poses(motion: &CanonicalMotion) -> Result<Vec<Pose>, crate::formats::MotionError> {
    let n = motion.len();
    let mut ex = FeatureExtractor::default();
    let fs = motion.frame_rate;
    ex.s250.try_reserve(n, fs, WINDOW_HAND_MS, &mut ex.v250)?;
    ex.s100.try_reserve(n, fs, WINDOW_FAST_MS, &mut ex.v100)?;
    let mut out = crate::formats::try_vec(n, "the poses")?;
    ex.poses_into(motion, &mut out);
    Ok(out)
}

/// The poses plus every feature's value per frame.
pub fn trace_features(motion: &CanonicalMotion) -> FeatureTrace {
    FeatureExtractor::default().trace(motion)
}

/// The hysteresis of `docs/features-spec.md` §2 over one feature's strict and lenient
/// test results: `state(t) = hold(t) ∧ (state(t−1) ∨ on(t))`, false before
/// the first frame. Sequences of unequal length are cut to the shorter.
pub fn hysteresis(on: &[bool], hold: &[bool]) -> Vec<bool> {
    let mut state = false;
    on.iter()
        .zip(hold)
        .map(|(&o, &h)| {
            state = h && (state || o);
            state
        })
        .collect()
}

// Indices of the smoothed trajectories.
// 250 ms group: F1, F2, F5, F6.
const S_RW_LHIP: usize = 0;
const S_LW_LHIP: usize = 1;
const S_RW_NECK: usize = 2;
const S_LW_NECK: usize = 3;
const N250: usize = 4;
// 100 ms group: F10, F13, F14, F23/F24, F25, F26.
const S_LW_RW: usize = 0;
const S_RFINGERS: usize = 1;
const S_LFINGERS: usize = 2;
const S_LA_RA: usize = 3;
const S_RTOES: usize = 4;
const S_RANKLE: usize = 5;
const S_LTOES: usize = 6;
const S_LANKLE: usize = 7;
const N100: usize = 8;

/// Feature extraction with reusable buffers: extracting many clips with one
/// extractor allocates only when a clip is longer than any before it.
#[derive(Debug, Default, Clone)]
pub struct FeatureExtractor {
    s250: Scratch<N250>,
    s100: Scratch<N100>,
    v250: Vec<[Vec3; N250]>,
    v100: Vec<[Vec3; N100]>,
}

impl FeatureExtractor {
    /// A new extractor.
    pub fn new() -> FeatureExtractor {
        FeatureExtractor::default()
    }

    /// One pose per frame.
    pub fn poses(&mut self, motion: &CanonicalMotion) -> Vec<Pose> {
        let mut out = Vec::with_capacity(motion.len());
        self.poses_into(motion, &mut out);
        out
    }

    /// One pose per frame, appended to `out`.
    pub fn poses_into(&mut self, motion: &CanonicalMotion, out: &mut Vec<Pose>) {
        let Some(first) = motion.frames.first() else { return };
        let th = Thresholds::new(&BodyMeasures::from_frame(first));
        let mut state = 0u64;
        self.run(motion, |_, x| {
            // Angles are compared as cosines (same results, no acos).
            let (on, hold) = th.eval_angle_cosines(x);
            state = hold & (state | on);
            out.push(Pose::from_bits_truncate(state));
        });
    }

    /// The poses and every feature's value per frame.
    pub fn trace(&mut self, motion: &CanonicalMotion) -> FeatureTrace {
        let measures = motion.frames.first().map(BodyMeasures::from_frame).unwrap_or_default();
        let thresholds = Thresholds::new(&measures);
        let n = motion.len();
        let mut tr = FeatureTrace {
            frame_rate: motion.frame_rate,
            measures,
            thresholds,
            values: Vec::with_capacity(n),
            on: Vec::with_capacity(n),
            hold: Vec::with_capacity(n),
            poses: Vec::with_capacity(n),
        };
        let mut state = 0u64;
        self.run(motion, |_, x| {
            cosines_to_degrees(x);
            let (on, hold) = thresholds.eval(x);
            state = hold & (state | on);
            tr.values.push(*x);
            tr.on.push(on);
            tr.hold.push(hold);
            tr.poses.push(Pose::from_bits_truncate(state));
        });
        tr
    }

    /// Computes the 39 values of every frame (angles as cosines, see
    /// [`frame_values`]) and hands them to `sink` in frame order.
    #[allow(clippy::needless_range_loop)] // frame t indexes every joint trajectory and window
    fn run(&mut self, motion: &CanonicalMotion, mut sink: impl FnMut(usize, &mut [f64; FEATURE_COUNT])) {
        let frames = &motion.frames;
        let n = frames.len();
        if n == 0 {
            return;
        }
        let fs = motion.frame_rate;
        use Joint as J;
        let p = |t: usize, j: Joint| frames[t][j.index()];
        smooth_group(
            n,
            fs,
            WINDOW_HAND_MS,
            |t| {
                let f = &frames[t];
                let g = |j: Joint| f[j.index()];
                [
                    sub(g(J::RWrist), g(J::LHip)),
                    sub(g(J::LWrist), g(J::LHip)),
                    sub(g(J::RWrist), g(J::Neck)),
                    sub(g(J::LWrist), g(J::Neck)),
                ]
            },
            &mut self.s250,
            &mut self.v250,
        );
        smooth_group(
            n,
            fs,
            WINDOW_FAST_MS,
            |t| {
                let f = &frames[t];
                let g = |j: Joint| f[j.index()];
                [
                    sub(g(J::LWrist), g(J::RWrist)),
                    g(J::RFingers),
                    g(J::LFingers),
                    sub(g(J::LAnkle), g(J::RAnkle)),
                    g(J::RToes),
                    g(J::RAnkle),
                    g(J::LToes),
                    g(J::LAnkle),
                ]
            },
            &mut self.s100,
            &mut self.v100,
        );
        let mut x = [0.0f64; FEATURE_COUNT];
        for t in 0..n {
            // Unsmoothed forward differences (V_0) for F11, F12, F39.
            let (ta, tb) = if n == 1 {
                (0, 0)
            } else if t + 1 < n {
                (t, t + 1)
            } else {
                (n - 2, n - 1)
            };
            let v0 = |a: Vec3, b: Vec3| -> Vec3 { [fs * (b[0] - a[0]), fs * (b[1] - a[1]), fs * (b[2] - a[2])] };
            let root_rw = |s: usize| sub(p(s, J::Root), p(s, J::RWrist));
            let root_lw = |s: usize| sub(p(s, J::Root), p(s, J::LWrist));
            let v0_root_rw = v0(root_rw(ta), root_rw(tb));
            let v0_root_lw = v0(root_lw(ta), root_lw(tb));
            let v0_root = v0(p(ta, J::Root), p(tb, J::Root));
            frame_values(
                &frames[t],
                &self.v250[t],
                &self.v100[t],
                [v0_root_rw, v0_root_lw, v0_root],
                &mut x,
            );
            sink(t, &mut x);
            if t % crate::formats::INTERRUPT_EVERY == crate::formats::INTERRUPT_EVERY - 1 {
                crate::formats::check_interrupts();
            }
        }
    }
}

/// The 0-based indices of the angle features (F7, F8, F20, F21, F27–F30,
/// F32): [`frame_values`] leaves their cosine, [`cosines_to_degrees`] turns
/// it into the angle.
const ANGLE_FEATURES: [usize; 9] = [6, 7, 19, 20, 26, 27, 28, 29, 31];

/// Replaces the cosines of the angle features by their angles in degrees.
#[inline]
fn cosines_to_degrees(x: &mut [f64; FEATURE_COUNT]) {
    for i in ANGLE_FEATURES {
        x[i] = cos_to_deg(x[i]);
    }
}

/// The 39 values x of one frame (`docs/features-spec.md` §3), given the frame's
/// smoothed velocities, except that the angle features ([`ANGLE_FEATURES`])
/// hold the angle's cosine.
#[inline]
fn frame_values(f: &Frame, v250: &[Vec3; N250], v100: &[Vec3; N100], v0: [Vec3; 3], x: &mut [f64; FEATURE_COUNT]) {
    use Joint as J;
    let g = |j: Joint| f[j.index()];
    let (root, lhip, rhip, lknee, rknee) = (g(J::Root), g(J::LHip), g(J::RHip), g(J::LKnee), g(J::RKnee));
    let (lankle, rankle, ltoes, rtoes) = (g(J::LAnkle), g(J::RAnkle), g(J::LToes), g(J::RToes));
    let (chest, neck, headtop) = (g(J::Chest), g(J::Neck), g(J::HeadTop));
    let (lsh, rsh, lelb, relb) = (g(J::LShoulder), g(J::RShoulder), g(J::LElbow), g(J::RElbow));
    let (lwr, rwr, lfi, rfi) = (g(J::LWrist), g(J::RWrist), g(J::LFingers), g(J::RFingers));

    // Lowest and highest joint, and the lowest excluding each hand.
    let mut ymin_body = f64::INFINITY; // all joints except both wrists and fingers
    let mut ymax = f64::NEG_INFINITY;
    for (i, q) in f.iter().enumerate() {
        let y = q[1];
        if y > ymax {
            ymax = y;
        }
        if i != J::LWrist.index()
            && i != J::RWrist.index()
            && i != J::LFingers.index()
            && i != J::RFingers.index()
            && y < ymin_body
        {
            ymin_body = y;
        }
    }
    let (lwy, rwy, lfy, rfy) = (lwr[1], rwr[1], lfi[1], rfi[1]);
    let l_hand_min = lwy.min(lfy);
    let r_hand_min = rwy.min(rfy);
    let ymin = ymin_body.min(l_hand_min).min(r_hand_min);
    // F33 excludes the right fingers and wrist; F34 the left ones.
    let ymin_no_r = ymin_body.min(l_hand_min);
    let ymin_no_l = ymin_body.min(r_hand_min);

    // ---- Upper body ----
    // F1/F2: n = plane(neck, rhip, lhip), forward; x = n · V250(wrist − lhip).
    let n_front = plane_normal(neck, rhip, lhip);
    x[0] = proj(n_front, v250[S_RW_LHIP]);
    x[1] = proj(n_front, v250[S_LW_LHIP]);
    // F3/F4: distance above the neck along chest→neck.
    let up_spine = unit(sub(neck, chest));
    x[2] = proj(up_spine, sub(rwr, neck));
    x[3] = proj(up_spine, sub(lwr, neck));
    // F5/F6: velocity along chest→neck.
    x[4] = proj(up_spine, v250[S_RW_NECK]);
    x[5] = proj(up_spine, v250[S_LW_NECK]);
    // F7/F8: elbow angle.
    x[6] = angle_cos(sub(rsh, relb), sub(rwr, relb));
    x[7] = angle_cos(sub(lsh, lelb), sub(lwr, lelb));
    // F9: wrist separation along the shoulder line.
    x[8] = proj(unit(sub(rsh, lsh)), sub(rwr, lwr)).abs();
    // F10: n = unit(rwrist − lwrist); x = n · V100(lwrist − rwrist).
    x[9] = proj(unit(sub(rwr, lwr)), v100[S_LW_RW]);
    // F11/F12: n = unit(root − wrist); x = n · V0(root − wrist).
    x[10] = proj(unit(sub(root, rwr)), v0[0]);
    x[11] = proj(unit(sub(root, lwr)), v0[1]);
    // F13/F14: finger speed.
    x[12] = norm(v100[S_RFINGERS]);
    x[13] = norm(v100[S_LFINGERS]);

    // ---- Lower body ----
    // F15: n = plane(root, lhip, lankle) (backward); x = n · (rankle − lankle).
    x[14] = proj(plane_normal(root, lhip, lankle), sub(rankle, lankle));
    // F16: n = plane(root, rankle, rhip); x = n · (lankle − rhip).
    x[15] = proj(plane_normal(root, rankle, rhip), sub(lankle, rhip));
    // F17/F18: toes above the lowest joint.
    x[16] = rtoes[1] - ymin;
    x[17] = ltoes[1] - ymin;
    // F19, F22: ankles along the hip line.
    let u_hips = unit(sub(rhip, lhip));
    let ankles = sub(rankle, lankle);
    x[18] = proj(u_hips, ankles).abs();
    // F20/F21: knee angle (F20 right).
    x[19] = angle_cos(sub(rhip, rknee), sub(rankle, rknee));
    x[20] = angle_cos(sub(lhip, lknee), sub(lankle, lknee));
    x[21] = proj(u_hips, ankles);
    // F23: u · V100(lankle − rankle); F24 its negative.
    let f23 = proj(u_hips, v100[S_LA_RA]);
    x[22] = f23;
    x[23] = -f23;
    // F25/F26: both toes and ankle fast.
    x[24] = norm(v100[S_RTOES]).min(norm(v100[S_RANKLE]));
    x[25] = norm(v100[S_LTOES]).min(norm(v100[S_LANKLE]));

    // ---- Whole body ----
    let spine = sub(neck, root);
    // F27/F28: spine vs upper arm.
    x[26] = angle_cos(spine, sub(relb, rsh));
    x[27] = angle_cos(spine, sub(lelb, lsh));
    // F29/F30: spine vs thigh (hip − knee).
    x[28] = angle_cos(spine, sub(rhip, rknee));
    x[29] = angle_cos(spine, sub(lhip, lknee));
    // F31: n = plane(lankle, neck, rankle) (forward); x = n · (root − rankle).
    x[30] = proj(plane_normal(lankle, neck, rankle), sub(root, rankle));
    // F32: angle between the spine and +Y.
    x[31] = angle_cos(spine, [0.0, 1.0, 0.0]);
    // F33/F34: fingers above the lowest other joint.
    x[32] = rfy - ymin_no_r;
    x[33] = lfy - ymin_no_l;
    // F35/F36: n = plane(rhip, lhip, neck) (forward); x = n · (lshoulder − rshoulder).
    let f35 = proj(plane_normal(rhip, lhip, neck), sub(lsh, rsh));
    x[34] = f35;
    x[35] = f35;
    // F37: vertical extent.
    x[36] = ymax - ymin;
    // F38: XZ diameter of lankle, rankle, lwrist, rwrist, headtop, root.
    let pts = [lankle, rankle, lwr, rwr, headtop, root];
    let mut d2max = 0.0f64;
    for a in 0..pts.len() {
        for b in a + 1..pts.len() {
            let dx = pts[a][0] - pts[b][0];
            let dz = pts[a][2] - pts[b][2];
            let d2 = dx * dx + dz * dz;
            if d2 > d2max || d2.is_nan() {
                d2max = d2;
            }
        }
    }
    x[37] = d2max.sqrt();
    // F39: root speed.
    x[38] = norm(v0[2]);
}
