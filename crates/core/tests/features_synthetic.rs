//! Synthetic tests of the 39 features: hand-built clips where each feature's
//! value is known, checking its value, its on/off thresholds and its
//! hysteresis, the smoothing windows at 30 and 120 Hz, short and degenerate
//! clips.

use pgmotion_core::canonical::{CanonicalMotion, Frame, Joint, JOINT_COUNT};
use pgmotion_core::features::{
    extract_poses, hysteresis, trace_features, window_frames, BodyMeasures, FeatureTrace, Measure, FEATURE_SPECS,
};
use pgmotion_core::pose::{Pose, FEATURE_COUNT, MIRROR_PAIRS};

use Joint as J;

/// A person standing upright facing +Z, left at +X, Y up, in metres.
/// hl = hlL = 0.30, sw = 0.36, hw = 0.20, cl = 0.20, bl = 1.65.
fn neutral() -> Frame {
    let mut f = [[0.0; 3]; JOINT_COUNT];
    let mut set = |j: Joint, p: [f64; 3]| f[j.index()] = p;
    set(J::Root, [0.0, 1.0, 0.0]);
    set(J::LHip, [0.1, 0.95, 0.0]);
    set(J::RHip, [-0.1, 0.95, 0.0]);
    set(J::LKnee, [0.1, 0.5, 0.0]);
    set(J::RKnee, [-0.1, 0.5, 0.0]);
    set(J::LAnkle, [0.1, 0.08, 0.0]);
    set(J::RAnkle, [-0.1, 0.08, 0.0]);
    set(J::LToes, [0.1, 0.0, 0.18]);
    set(J::RToes, [-0.1, 0.0, 0.18]);
    set(J::Belly, [0.0, 1.12, 0.0]);
    set(J::Chest, [0.0, 1.3, 0.0]);
    set(J::Neck, [0.0, 1.5, 0.0]);
    set(J::Head, [0.0, 1.6, 0.0]);
    set(J::HeadTop, [0.0, 1.78, 0.0]);
    set(J::LShoulder, [0.18, 1.47, 0.0]);
    set(J::RShoulder, [-0.18, 1.47, 0.0]);
    set(J::LElbow, [0.18, 1.17, 0.0]);
    set(J::RElbow, [-0.18, 1.17, 0.0]);
    set(J::LWrist, [0.18, 0.92, 0.0]);
    set(J::RWrist, [-0.18, 0.92, 0.0]);
    set(J::LFingers, [0.18, 0.80, 0.0]);
    set(J::RFingers, [-0.18, 0.80, 0.0]);
    f
}

fn motion(fs: f64, frames: Vec<Frame>) -> CanonicalMotion {
    CanonicalMotion { frame_rate: fs, frames }
}

fn bit(p: Pose, n: usize) -> u8 {
    p.feature(n) as u8
}

#[test]
fn neutral_measures_and_empty_pose() {
    let m = BodyMeasures::from_frame(&neutral());
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(m.hl_r, 0.30) && close(m.hl_l, 0.30));
    assert!(close(m.sw, 0.36) && close(m.hw, 0.20) && close(m.cl, 0.20));
    assert!(close(m.bl, 0.42 + 0.45 + 0.12 + 0.18 + 0.20 + 0.10 + 0.18));
    let poses = extract_poses(&motion(120.0, vec![neutral(); 50]));
    assert_eq!(poses.len(), 50);
    assert!(poses.iter().all(|p| *p == Pose::EMPTY), "{:?}", poses[0]);
}

/// The pattern of values every threshold test walks through:
/// off, between, on, between, off, between → 0, 0, 1, 1, 0, 0.
const EXPECT: [u8; 6] = [0, 0, 1, 1, 0, 0];

/// Static feature: frame 1 neutral, then 3 frames per value of `values`,
/// each built from the neutral frame by `set(frame, value)`. Checks that x
/// equals the value (the geometry means what we think), and the bits.
fn check_static(n: usize, values: [f64; 6], set: impl Fn(&mut Frame, f64)) {
    let mut frames = vec![neutral()];
    for &v in &values {
        for _ in 0..3 {
            let mut f = neutral();
            set(&mut f, v);
            frames.push(f);
        }
    }
    let tr = trace_features(&motion(120.0, frames));
    for (k, &v) in values.iter().enumerate() {
        for r in 0..3 {
            let t = 1 + 3 * k + r;
            let x = tr.values[t][n - 1];
            assert!((x - v).abs() < 1e-9, "F{n}: value {v} gave x = {x}");
            assert_eq!(
                bit(tr.poses[t], n),
                EXPECT[k],
                "F{n}: step {k} (x = {v}), frame {t}: {:?}",
                tr.poses[t]
            );
        }
    }
    assert_eq!(bit(tr.poses[0], n), 0);
}

/// Angle helpers: a vector of length `len` at `deg` from `axis_a` toward
/// `axis_b` (both unit axes).
fn at_angle(len: f64, deg: f64, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [
        len * (c * a[0] + s * b[0]),
        len * (c * a[1] + s * b[1]),
        len * (c * a[2] + s * b[2]),
    ]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

const UP: [f64; 3] = [0.0, 1.0, 0.0];
const DOWN: [f64; 3] = [0.0, -1.0, 0.0];
const FWD: [f64; 3] = [0.0, 0.0, 1.0];
const BACK: [f64; 3] = [0.0, 0.0, -1.0];

#[test]
fn f3_f4_hand_above_neck() {
    // on x ≥ 0.2 cl = 0.04, hold x ≥ 0.
    let vals = [-0.1, 0.02, 0.05, 0.02, -0.01, 0.02];
    check_static(3, vals, |f, v| f[J::RWrist.index()] = [-0.18, 1.5 + v, 0.1]);
    check_static(4, vals, |f, v| f[J::LWrist.index()] = [0.18, 1.5 + v, -0.1]);
}

#[test]
fn f3_uses_the_chest_neck_direction() {
    // Tilt the thorax: chest→neck along (0, 1, 1)/√2; the wrist straight
    // above the neck by 0.1 is then 0.1/√2 "above".
    let mut f = neutral();
    f[J::Chest.index()] = [0.0, 1.3, -0.2];
    f[J::RWrist.index()] = [0.0, 1.6, 0.0];
    let tr = trace_features(&motion(30.0, vec![neutral(), f]));
    assert!((tr.values[1][2] - 0.1 / 2f64.sqrt()).abs() < 1e-12);
}

#[test]
fn f7_f8_elbow_bent() {
    // Angle at the elbow, upper arm straight up from the elbow: on ≤ 110°, hold ≤ 120°.
    let vals = [130.0, 115.0, 100.0, 115.0, 125.0, 115.0];
    check_static(7, vals, |f, v| {
        f[J::RWrist.index()] = add(f[J::RElbow.index()], at_angle(0.25, v, UP, FWD));
    });
    check_static(8, vals, |f, v| {
        f[J::LWrist.index()] = add(f[J::LElbow.index()], at_angle(0.25, v, UP, FWD));
    });
}

#[test]
fn f9_hands_apart() {
    // on ≥ 2.5 sw = 0.9, hold ≥ 2.0 sw = 0.72.
    check_static(9, [0.5, 0.8, 0.95, 0.8, 0.7, 0.8], |f, v| {
        f[J::RWrist.index()] = [-v / 2.0, 1.3, 0.2];
        f[J::LWrist.index()] = [v / 2.0, 1.2, 0.3];
    });
}

#[test]
fn f15_f16_foot_behind_other_leg() {
    // on ≥ 0.375 hl = 0.1125, hold ≥ 0.
    let vals = [-0.05, 0.05, 0.12, 0.05, -0.01, 0.05];
    check_static(15, vals, |f, v| f[J::RAnkle.index()] = [-0.1, 0.1, -v]);
    check_static(16, vals, |f, v| f[J::LAnkle.index()] = [0.1, 0.1, -v]);
}

#[test]
fn f17_f18_foot_raised() {
    // x = toes.y − ymin, the other toes stay at 0: on ≥ 0.36, hold ≥ 0.30.
    let vals = [0.2, 0.33, 0.37, 0.33, 0.29, 0.33];
    check_static(17, vals, |f, v| f[J::RToes.index()] = [-0.1, v, 0.18]);
    check_static(18, vals, |f, v| f[J::LToes.index()] = [0.1, v, 0.18]);
}

#[test]
fn f17_ground_is_the_lowest_joint() {
    // Both feet raised by the same amount (a hop): nothing is raised above
    // the lowest joint, whatever the height.
    let mut frames = vec![neutral()];
    for k in 0..20 {
        let mut f = neutral();
        for q in f.iter_mut() {
            q[1] += 0.05 * k as f64;
        }
        frames.push(f);
    }
    for p in extract_poses(&motion(30.0, frames)) {
        assert!(!p.feature(17) && !p.feature(18));
    }
    // A wrist below the feet becomes the ground.
    let mut f = neutral();
    f[J::RWrist.index()] = [-0.5, -0.5, 0.3];
    let tr = trace_features(&motion(30.0, vec![neutral(), f]));
    assert!((tr.values[1][16] - 0.5).abs() < 1e-12);
    assert!(tr.poses[1].feature(17) && tr.poses[1].feature(18));
}

#[test]
fn f19_feet_apart() {
    // on ≥ 2.1 hl = 0.63, hold ≥ 1.8 hl = 0.54.
    check_static(19, [0.4, 0.6, 0.65, 0.6, 0.5, 0.6], |f, v| {
        f[J::RAnkle.index()] = [-v / 2.0, 0.1, 0.1];
        f[J::LAnkle.index()] = [v / 2.0, 0.1, -0.1];
    });
}

#[test]
fn f20_f21_knee_bent() {
    // F20 is the right knee. on ≤ 110°, hold ≤ 120°.
    let vals = [130.0, 115.0, 100.0, 115.0, 125.0, 115.0];
    check_static(20, vals, |f, v| {
        f[J::RAnkle.index()] = add(f[J::RKnee.index()], at_angle(0.42, v, UP, BACK));
    });
    check_static(21, vals, |f, v| {
        f[J::LAnkle.index()] = add(f[J::LKnee.index()], at_angle(0.42, v, UP, BACK));
    });
}

#[test]
fn f22_feet_crossed() {
    // x = u·(rankle − lankle), u toward the body's right (−X): on ≤ −0.125 hw = −0.025, hold ≤ 0.
    check_static(22, [0.1, -0.01, -0.03, -0.01, 0.01, -0.01], |f, v| {
        f[J::LAnkle.index()] = [0.05, 0.1, 0.0];
        f[J::RAnkle.index()] = [0.05 - v, 0.1, 0.05];
    });
}

#[test]
fn f27_f28_humerus_abducted() {
    // Angle between spine (up) and elbow − shoulder: about 180° hanging.
    // on < 150°, hold < 155°.
    let vals = [160.0, 152.0, 145.0, 152.0, 157.0, 152.0];
    check_static(27, vals, |f, v| {
        f[J::RElbow.index()] = add(f[J::RShoulder.index()], at_angle(0.3, v, UP, [-1.0, 0.0, 0.0]));
    });
    check_static(28, vals, |f, v| {
        f[J::LElbow.index()] = add(f[J::LShoulder.index()], at_angle(0.3, v, UP, [1.0, 0.0, 0.0]));
    });
}

#[test]
fn f29_f30_femur_abducted() {
    // Angle between spine and hip − knee, 0° standing: on > 50°, hold > 45°.
    let vals = [40.0, 48.0, 55.0, 48.0, 43.0, 48.0];
    check_static(29, vals, |f, v| {
        f[J::RKnee.index()] = add(f[J::RHip.index()], at_angle(0.45, v, DOWN, FWD));
    });
    check_static(30, vals, |f, v| {
        f[J::LKnee.index()] = add(f[J::LHip.index()], at_angle(0.45, v, DOWN, [1.0, 0.0, 0.0]));
    });
}

#[test]
fn f31_root_behind_feet() {
    // x = n·(root − rankle), n forward: on < −0.5 hl = −0.15, hold < −0.35 hl = −0.105.
    check_static(31, [0.0, -0.12, -0.16, -0.12, -0.1, -0.12], |f, v| {
        f[J::Root.index()] = [0.0, 0.9, v];
    });
}

#[test]
fn f32_spine_horizontal() {
    // on 70°..110°, hold 60°..120°, from both sides.
    let vals = [50.0, 65.0, 80.0, 65.0, 55.0, 65.0];
    check_static(32, vals, |f, v| {
        f[J::Neck.index()] = add(f[J::Root.index()], at_angle(0.5, v, UP, FWD));
    });
    let vals = [130.0, 115.0, 100.0, 115.0, 125.0, 115.0];
    check_static(32, vals, |f, v| {
        f[J::Neck.index()] = add(f[J::Root.index()], at_angle(0.5, v, UP, BACK));
    });
}

#[test]
fn f33_f34_hand_low() {
    // x = fingers.y − min y of the other joints (0, the toes): on < 0.36, hold < 0.42.
    let vals = [0.5, 0.4, 0.3, 0.4, 0.45, 0.4];
    check_static(33, vals, |f, v| f[J::RFingers.index()] = [-0.3, v, 0.2]);
    check_static(34, vals, |f, v| f[J::LFingers.index()] = [0.3, v, 0.2]);
    // That side's wrist and fingers do not count toward the minimum, the
    // other hand does.
    let mut f = neutral();
    f[J::RWrist.index()] = [-0.3, -1.0, 0.0];
    f[J::RFingers.index()] = [-0.3, -0.5, 0.0];
    let tr = trace_features(&motion(30.0, vec![neutral(), f]));
    assert!((tr.values[1][32] - -0.5).abs() < 1e-12);
    assert!((tr.values[1][33] - (0.80 + 1.0)).abs() < 1e-12);
}

#[test]
fn f35_f36_shoulders_rotated() {
    // x = n·(lshoulder − rshoulder), n forward: F35 on > 0.4 hlL = 0.12, hold > 0.105.
    check_static(35, [0.05, 0.11, 0.13, 0.11, 0.1, 0.11], |f, v| {
        f[J::LShoulder.index()] = [0.15, 1.47, v / 2.0];
        f[J::RShoulder.index()] = [-0.15, 1.47, -v / 2.0];
    });
    check_static(36, [-0.05, -0.11, -0.13, -0.11, -0.1, -0.11], |f, v| {
        f[J::LShoulder.index()] = [0.15, 1.47, v / 2.0];
        f[J::RShoulder.index()] = [-0.15, 1.47, -v / 2.0];
    });
}

#[test]
fn f37_body_compressed() {
    // ymax − ymin: on ≤ 0.8 bl = 1.32, hold ≤ 0.9 bl = 1.485. Neutral is 1.78.
    check_static(37, [1.6, 1.4, 1.3, 1.4, 1.5, 1.4], |f, v| {
        let k = v / 1.78;
        for q in f.iter_mut() {
            q[1] *= k;
        }
    });
}

#[test]
fn f38_wide_coverage() {
    // XZ diameter of ankles, wrists, headtop, root: on ≥ 3.25 hl = 0.975, hold ≥ 0.9.
    check_static(38, [0.5, 0.95, 1.0, 0.95, 0.85, 0.95], |f, v| {
        f[J::RWrist.index()] = [0.18 - v * 0.6, 1.5, v * 0.8];
        f[J::LWrist.index()] = [0.18, 1.0, 0.0];
    });
    // Y does not count; the fingers are not among the six points.
    let mut f = neutral();
    f[J::RWrist.index()] = [-0.18, 50.0, 0.0];
    f[J::RFingers.index()] = [-5.0, 0.0, 5.0];
    let tr = trace_features(&motion(30.0, vec![neutral(), f]));
    assert!((tr.values[1][37] - 0.36).abs() < 1e-12);
}

// ---------------------------------------------------------------- velocities

/// Positions along a line for piecewise-constant speeds, `seg` frames per
/// speed: p[0] = 0 and p[t+1] = p[t] + speed(t)/fs, so the forward
/// difference at t is speed(t).
fn ramp(speeds: &[f64], seg: usize, fs: f64) -> Vec<f64> {
    let n = speeds.len() * seg;
    let mut p = Vec::with_capacity(n);
    let mut acc = 0.0;
    for t in 0..n {
        p.push(acc);
        acc += speeds[t / seg] / fs;
    }
    p
}

/// Velocity feature: one segment of 1 s per speed; checks x and the bit in
/// the middle of each segment, at 30, 60 and 120 Hz. `set(frame, s)` moves
/// the joints by distance s from where `base` puts them.
fn check_velocity(n: usize, speeds: [f64; 6], base: impl Fn(&mut Frame), set: impl Fn(&mut Frame, f64)) {
    for &fs in &[30.0, 60.0, 120.0] {
        let seg = fs as usize;
        let p = ramp(&speeds, seg, fs);
        let frames: Vec<Frame> = p
            .iter()
            .map(|&s| {
                let mut f = neutral();
                base(&mut f);
                set(&mut f, s);
                f
            })
            .collect();
        let tr = trace_features(&motion(fs, frames));
        for k in 0..6 {
            let t = k * seg + seg / 2;
            let x = tr.values[t][n - 1];
            assert!(
                (x - speeds[k]).abs() < 1e-6,
                "F{n} at {fs} Hz: speed {} gave x = {x}",
                speeds[k]
            );
            assert_eq!(
                bit(tr.poses[t], n),
                EXPECT[k],
                "F{n} at {fs} Hz, segment {k}, frame {t}"
            );
        }
    }
}

fn nothing(_: &mut Frame) {}

#[test]
fn f1_f2_hand_forward() {
    // x = n·V250(wrist − lhip), n forward: on > 1.8 hlL = 0.54/s, hold > 1.3 hlL = 0.39/s.
    let sp = [0.2, 0.45, 0.6, 0.45, 0.3, 0.45];
    check_velocity(1, sp, nothing, |f, s| f[J::RWrist.index()][2] += s);
    check_velocity(2, sp, nothing, |f, s| f[J::LWrist.index()][2] += s);
}

#[test]
fn f1_is_relative_to_the_torso() {
    // The whole body moving forward moves no hand forward relative to it.
    let sp = [2.0; 6];
    let fs = 30.0;
    let p = ramp(&sp, 30, fs);
    let frames: Vec<Frame> = p
        .iter()
        .map(|&s| {
            let mut f = neutral();
            for q in f.iter_mut() {
                q[2] += s;
            }
            f
        })
        .collect();
    for pose in extract_poses(&motion(fs, frames)) {
        assert!(!pose.feature(1) && !pose.feature(2) && !pose.feature(5) && !pose.feature(10));
        assert!(pose.feature(39) && pose.feature(13) && pose.feature(25));
    }
}

#[test]
fn f5_f6_hand_moving_up() {
    // on > 0.54/s, hold > 0.39/s along chest→neck.
    let sp = [0.2, 0.45, 0.6, 0.45, 0.3, 0.45];
    check_velocity(5, sp, nothing, |f, s| f[J::RWrist.index()][1] += s);
    check_velocity(6, sp, nothing, |f, s| f[J::LWrist.index()][1] += s);
}

#[test]
fn f10_hands_approaching() {
    // Right hand moving toward the left one: on ≥ 1.4 hl = 0.42/s, hold ≥ 1.2 hl = 0.36/s.
    check_velocity(
        10,
        [0.2, 0.39, 0.5, 0.39, 0.3, 0.39],
        |f| f[J::RWrist.index()] = [-10.0, 0.92, 0.0],
        |f, s| f[J::RWrist.index()][0] += s,
    );
    // Hands moving apart is negative.
    let p = ramp(&[1.0; 2], 30, 30.0);
    let frames: Vec<Frame> = p
        .iter()
        .map(|&s| {
            let mut f = neutral();
            f[J::LWrist.index()][0] += s;
            f
        })
        .collect();
    let tr = trace_features(&motion(30.0, frames));
    assert!((tr.values[30][9] - -1.0).abs() < 1e-9);
    assert!(tr.poses.iter().all(|p| !p.feature(10)));
}

#[test]
fn f11_f12_hand_away_from_root() {
    // Unsmoothed: on ≥ 1.4 hl = 0.42/s, hold ≥ 0.36/s. The wrist at root
    // height moves outward along X.
    let sp = [0.2, 0.39, 0.5, 0.39, 0.3, 0.39];
    check_velocity(
        11,
        sp,
        |f| f[J::RWrist.index()] = [-0.5, 1.0, 0.0],
        |f, s| f[J::RWrist.index()][0] -= s,
    );
    check_velocity(
        12,
        sp,
        |f| f[J::LWrist.index()] = [0.5, 1.0, 0.0],
        |f, s| f[J::LWrist.index()][0] += s,
    );
}

#[test]
fn f13_f14_hand_fast() {
    // |V100(fingers)|: on ≥ 2.5 hl = 0.75/s, hold ≥ 2.0 hl = 0.6/s, any direction.
    let sp = [0.3, 0.7, 0.8, 0.7, 0.5, 0.7];
    let d = [0.6, -0.48, 0.64]; // unit vector
    check_velocity(13, sp, nothing, |f, s| {
        for c in 0..3 {
            f[J::RFingers.index()][c] += s * d[c];
        }
    });
    check_velocity(14, sp, nothing, |f, s| {
        for c in 0..3 {
            f[J::LFingers.index()][c] += s * d[c];
        }
    });
}

#[test]
fn f23_f24_feet_approaching_and_apart() {
    // on ≥ 1.5 hl = 0.45/s, hold ≥ 1.3 hl = 0.39/s.
    let sp = [0.2, 0.42, 0.5, 0.42, 0.3, 0.42];
    check_velocity(
        23,
        sp,
        |f| f[J::RAnkle.index()] = [-10.0, 0.1, 0.0],
        |f, s| f[J::RAnkle.index()][0] += s,
    );
    check_velocity(24, sp, nothing, |f, s| f[J::RAnkle.index()][0] -= s);
    check_velocity(24, sp, nothing, |f, s| f[J::LAnkle.index()][0] += s);
}

#[test]
fn f25_f26_foot_fast() {
    // min(|V100(toes)|, |V100(ankle)|): on ≥ 0.75/s, hold ≥ 0.6/s.
    let sp = [0.3, 0.7, 0.8, 0.7, 0.5, 0.7];
    check_velocity(25, sp, nothing, |f, s| {
        f[J::RToes.index()][2] += s;
        f[J::RAnkle.index()][2] += s;
    });
    check_velocity(26, sp, nothing, |f, s| {
        f[J::LToes.index()][1] += s;
        f[J::LAnkle.index()][1] += s;
    });
    // Both must be fast: the toes alone give x = |V(ankle)| = 0.
    let p = ramp(&[3.0; 2], 30, 30.0);
    let frames: Vec<Frame> = p
        .iter()
        .map(|&s| {
            let mut f = neutral();
            f[J::RToes.index()][2] += s;
            f
        })
        .collect();
    let tr = trace_features(&motion(30.0, frames));
    assert!(tr.values.iter().all(|x| x[24] == 0.0));
    assert!(tr.poses.iter().all(|p| !p.feature(25)));
}

#[test]
fn f39_root_fast() {
    // |V0(root)|: on ≥ 2.3 hl = 0.69/s, hold ≥ 2.0 hl = 0.6/s.
    check_velocity(39, [0.3, 0.65, 0.75, 0.65, 0.5, 0.65], nothing, |f, s| {
        f[J::Root.index()][0] += 0.6 * s;
        f[J::Root.index()][2] -= 0.8 * s;
    });
}

// ---------------------------------------------------------------- windows

/// Number of frames whose value of F_n is non-zero after one jump of the
/// joints `set` moves, and the largest value.
fn impulse(n: usize, fs: f64, set: impl Fn(&mut Frame, f64)) -> (usize, f64) {
    let len = (fs as usize) * 2;
    let frames: Vec<Frame> = (0..len)
        .map(|t| {
            let mut f = neutral();
            set(&mut f, if t > len / 2 { 0.1 } else { 0.0 });
            f
        })
        .collect();
    let tr = trace_features(&motion(fs, frames));
    let hot: Vec<f64> = tr
        .values
        .iter()
        .map(|x| x[n - 1])
        .filter(|&x| x.abs() > 1e-12)
        .collect();
    (hot.len(), hot.iter().cloned().fold(0.0, f64::max))
}

#[test]
fn smoothing_windows_at_30_and_120_hz() {
    // 100 ms: W = 3 at 30 fps, 12 at 120 Hz; 250 ms: 8 and 30. The value of
    // a jump of 0.1 spread over W frames is 0.1·fs/W.
    for &(fs, w100, w250) in &[(30.0, 3usize, 8usize), (120.0, 12, 30), (60.0, 6, 15)] {
        assert_eq!(window_frames(100.0, fs).0, w100);
        assert_eq!(window_frames(250.0, fs).0, w250);
        let (k, m) = impulse(13, fs, |f, s| f[J::RFingers.index()][0] += s);
        assert_eq!(k, w100, "F13 at {fs} Hz");
        assert!((m - 0.1 * fs / w100 as f64).abs() < 1e-9);
        let (k, m) = impulse(1, fs, |f, s| f[J::RWrist.index()][2] += s);
        assert_eq!(k, w250, "F1 at {fs} Hz");
        assert!((m - 0.1 * fs / w250 as f64).abs() < 1e-9);
        // Unsmoothed: exactly one frame.
        let (k, m) = impulse(39, fs, |f, s| f[J::Root.index()][0] += s);
        assert_eq!(k, 1, "F39 at {fs} Hz");
        assert!((m - 0.1 * fs).abs() < 1e-9);
    }
}

#[test]
fn smoothing_window_is_in_milliseconds() {
    // The same physical motion at 30 and 120 Hz gives the same F13 values
    // away from the edges of the motion (constant speed).
    for &fs in &[30.0, 120.0] {
        let p = ramp(&[0.9; 4], fs as usize, fs);
        let frames: Vec<Frame> = p
            .iter()
            .map(|&s| {
                let mut f = neutral();
                f[J::RFingers.index()][0] += s;
                f
            })
            .collect();
        let poses = extract_poses(&motion(fs, frames));
        assert!(poses.iter().all(|p| p.feature(13)));
    }
}

// ---------------------------------------------------------------- hysteresis

#[test]
fn hysteresis_formula() {
    let t = true;
    let f = false;
    // between at start stays off; on switches; hold keeps; hold failing resets.
    let on = [f, f, t, f, f, f, f, t, f];
    let hold = [t, t, t, t, t, f, t, t, f];
    assert_eq!(hysteresis(&on, &hold), vec![f, f, t, t, t, f, f, t, f]);
}

#[test]
fn hysteresis_equals_edge_detection() {
    // The toolbox's way: rising edges of `on` start a run, which lasts until
    // `hold` falls. Random nested sequences (on ⇒ hold).
    let mut seed = 7u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 33) as u32
    };
    for _ in 0..2000 {
        let n = (rnd() % 40 + 1) as usize;
        let hold: Vec<bool> = (0..n).map(|_| rnd() % 4 != 0).collect();
        let on: Vec<bool> = hold.iter().map(|&h| h && rnd() % 3 == 0).collect();
        let mut edge = vec![false; n];
        let mut t = 0;
        while t < n {
            if on[t] {
                let mut u = t;
                while u < n && hold[u] {
                    edge[u] = true;
                    u += 1;
                }
                t = u.max(t + 1);
            } else {
                t += 1;
            }
        }
        assert_eq!(hysteresis(&on, &hold), edge);
    }
}

#[test]
fn trace_is_consistent_with_poses() {
    let frames = wavy_clip(120.0, 600);
    let m = motion(120.0, frames);
    let tr: FeatureTrace = trace_features(&m);
    assert_eq!(tr.poses, extract_poses(&m));
    for i in 0..FEATURE_COUNT {
        let on: Vec<bool> = tr.on.iter().map(|b| b >> i & 1 == 1).collect();
        let hold: Vec<bool> = tr.hold.iter().map(|b| b >> i & 1 == 1).collect();
        assert!(
            on.iter().zip(&hold).all(|(&o, &h)| !o || h),
            "F{}: on without hold",
            i + 1
        );
        let st = hysteresis(&on, &hold);
        let got: Vec<bool> = tr.poses.iter().map(|p| p.feature(i + 1)).collect();
        assert_eq!(st, got, "F{}", i + 1);
        // Each test agrees with the spec table.
        let s = &FEATURE_SPECS[i];
        assert_eq!(s.number, i + 1);
        let k = tr.measures.get(s.measure);
        for (t, x) in tr.values.iter().enumerate() {
            assert_eq!(s.on.scaled(k).eval(x[i]), on[t]);
        }
    }
    assert_eq!(FEATURE_SPECS[0].measure, Measure::HlL);
}

// ---------------------------------------------------------------- short and degenerate

/// A clip with every joint swinging: exercises every feature.
fn wavy_clip(fs: f64, n: usize) -> Vec<Frame> {
    (0..n)
        .map(|t| {
            let s = t as f64 / fs;
            let mut f = neutral();
            let walk = [1.2 * (0.8 * s).sin(), 0.0, 1.2 * (0.8 * s).cos()];
            for (j, q) in f.iter_mut().enumerate() {
                let jf = j as f64;
                // Extremities swing further.
                let a = if [5, 6, 7, 8, 18, 19, 20, 21].contains(&j) {
                    1.6
                } else {
                    1.0
                };
                for c in 0..3 {
                    q[c] += walk[c];
                }
                q[0] += a * 0.5 * (s * (2.0 + 0.37 * jf)).sin();
                q[1] += a * 0.4 * (s * (1.7 + 0.23 * jf) + jf).cos();
                q[2] += a * 0.5 * (s * (2.3 + 0.11 * jf) + 2.0 * jf).sin();
            }
            f
        })
        .collect()
}

#[test]
fn every_feature_fires_somewhere_in_a_wavy_clip() {
    let poses = extract_poses(&motion(120.0, wavy_clip(120.0, 6000)));
    let any = poses.iter().fold(0u64, |a, p| a | p.bits());
    let all = poses.iter().fold(u64::MAX, |a, p| a & p.bits());
    let never: Vec<usize> = (1..=39).filter(|&n| any >> (n - 1) & 1 == 0).collect();
    let always: Vec<usize> = (1..=39).filter(|&n| all >> (n - 1) & 1 == 1).collect();
    // The wavy clip is not a body (its frame-1 body length is inflated), so
    // allow a few features to stay constant; real-data tests are stricter.
    assert!(
        never.len() + always.len() <= 3,
        "never on: {never:?}, always on: {always:?}"
    );
}

#[test]
fn short_clips() {
    assert!(extract_poses(&motion(120.0, vec![])).is_empty());
    let tr = trace_features(&motion(120.0, vec![]));
    assert!(tr.poses.is_empty());
    for n in 1..40 {
        for &fs in &[30.0, 120.0] {
            let frames = wavy_clip(fs, n);
            let poses = extract_poses(&motion(fs, frames.clone()));
            assert_eq!(poses.len(), n);
            // A short clip is the start of a longer one, except for velocity
            // smoothing near its end; static features agree exactly.
            let long = extract_poses(&motion(fs, wavy_clip(fs, 200)));
            for t in 0..n {
                for f in [
                    3, 4, 7, 8, 9, 15, 16, 17, 18, 19, 20, 21, 22, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38,
                ] {
                    assert_eq!(poses[t].feature(f), long[t].feature(f), "n={n} t={t} F{f}");
                }
            }
        }
    }
    // One frame: all velocities are 0.
    let tr = trace_features(&motion(30.0, vec![neutral()]));
    for i in [0, 1, 4, 5, 9, 10, 11, 12, 13, 22, 23, 24, 25, 38] {
        assert_eq!(tr.values[0][i].abs(), 0.0, "F{}", i + 1);
    }
}

#[test]
fn degenerate_geometry_never_panics() {
    // Every joint at one point: no direction exists, so direction-based
    // features are NaN and off.
    let zero = [[0.0; 3]; JOINT_COUNT];
    let tr = trace_features(&motion(120.0, vec![zero; 10]));
    assert_eq!(tr.poses.len(), 10);
    for i in [
        0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14, 15, 18, 19, 20, 21, 22, 23, 26, 27, 28, 29, 30, 31, 34, 35,
    ] {
        assert!(tr.values[3][i].is_nan(), "F{}", i + 1);
        assert!(!tr.poses[3].feature(i + 1), "F{}", i + 1);
    }
    // Collinear points (a stick standing on the Y axis) and coincident
    // joints pair by pair.
    let mut stick = [[0.0; 3]; JOINT_COUNT];
    for (j, q) in stick.iter_mut().enumerate() {
        q[1] = j as f64 * 0.1;
    }
    let mut frames = vec![stick; 5];
    frames.push(neutral());
    let mut half = neutral();
    half[J::RElbow.index()] = half[J::RWrist.index()];
    half[J::LHip.index()] = half[J::RHip.index()];
    frames.push(half);
    for fs in [0.0, -5.0, f64::NAN, 1e-9, 1e9] {
        let poses = extract_poses(&motion(fs, frames.clone()));
        assert_eq!(poses.len(), frames.len());
    }
    let poses = extract_poses(&motion(120.0, frames));
    assert!(!poses[6].feature(7) && !poses[6].feature(1) && !poses[6].feature(22));
}

#[test]
fn mirror_swaps_pairs_on_a_symmetric_synthetic_clip() {
    // With equal arms (hlL = hlR) and a pelvis that does not turn (so the
    // lhip anchor of F1/F2 moves like the rhip one), mirroring swaps exactly
    // the left/right pairs.
    let frames: Vec<Frame> = wavy_clip(120.0, 3000)
        .into_iter()
        .map(|mut f| {
            let n0 = neutral();
            for j in [J::LHip, J::RHip] {
                let r = f[J::Root.index()];
                let o = n0[j.index()];
                f[j.index()] = [r[0] + o[0], r[1] + o[1] - 1.0, r[2] + o[2]];
            }
            f
        })
        .collect();
    let mut frames = frames;
    frames[0] = neutral();
    let m = motion(120.0, frames.clone());
    let mirrored = motion(
        120.0,
        frames
            .iter()
            .map(|f| {
                let mut g = [[0.0; 3]; JOINT_COUNT];
                for j in Joint::ALL {
                    let q = f[j.mirror().index()];
                    g[j.index()] = [-q[0], q[1], q[2]];
                }
                g
            })
            .collect(),
    );
    let a = extract_poses(&m);
    let b = extract_poses(&mirrored);
    let diff: usize = a.iter().zip(&b).filter(|(p, q)| p.mirrored() != **q).count();
    assert_eq!(diff, 0);
    assert!(a
        .iter()
        .any(|p| MIRROR_PAIRS.iter().any(|&(r, l)| p.feature(r) != p.feature(l))));
}
