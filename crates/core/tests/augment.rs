//! Augmentation (`pgmotion_core::augment`) on a synthetic clip: the identity
//! changes nothing, mirroring maps poses through `Pose::mirrored`, yaw keeps
//! the poses, speed changes the length, and a random augmentation gives a
//! different clip whose poses still mostly agree with the source's —
//! deterministically for a seed.

use pgmotion_core::augment::{apply, Augment};
use pgmotion_core::features::extract_poses;
use pgmotion_core::formats::{load_bvh, LoadOptions};
use pgmotion_synth::{generate, Action};

fn clip(i: usize) -> pgmotion_core::canonical::CanonicalMotion {
    let s = generate(3, Action::ALL[i % Action::ALL.len()], i);
    load_bvh(s.bvh.as_bytes(), &LoadOptions::default()).unwrap().motion
}

#[test]
fn identity_and_determinism() {
    let m = clip(0);
    assert_eq!(apply(&m, &Augment::identity()), m);
    let a = Augment::random(42);
    assert_eq!(a, Augment::random(42));
    assert_ne!(a, Augment::random(43));
    assert_eq!(apply(&m, &a), apply(&m, &a));
}

#[test]
fn mirror_and_yaw_act_on_poses_as_expected() {
    for i in 0..4 {
        let m = clip(i);
        let p = extract_poses(&m);
        let mut mir = Augment::identity();
        mir.mirror = true;
        let pm = extract_poses(&apply(&m, &mir));
        let same = p.iter().zip(&pm).filter(|(a, b)| a.mirrored() == **b).count();
        // Synthetic clips are nearly symmetric: a few frames sit on a
        // left/right comparison's threshold.
        assert!(same as f64 >= 0.9 * p.len() as f64, "mirror: {same} of {}", p.len());
        let mut yaw = Augment::identity();
        yaw.yaw = 1.1;
        let py = extract_poses(&apply(&m, &yaw));
        let same = p.iter().zip(&py).filter(|(a, b)| a == b).count();
        assert!(same as f64 >= 0.99 * p.len() as f64, "yaw: {same} of {}", p.len());
    }
}

#[test]
fn speed_changes_length_and_random_changes_poses() {
    let m = clip(1);
    let n = m.len();
    let mut slow = Augment::identity();
    slow.speed = 0.5;
    let s = apply(&m, &slow);
    assert_eq!(s.len(), 2 * (n - 1) + 1);
    let mut fast = Augment::identity();
    fast.speed = 1.25;
    assert!((apply(&m, &fast).len() as f64 - n as f64 / 1.25).abs() <= 2.0);
    let p = extract_poses(&m);
    let mut a = Augment::random(7);
    a.mirror = false;
    a.speed = 1.0;
    let q = extract_poses(&apply(&m, &a));
    // The wobble may end the clip a few frames early or late.
    assert!(q.len().abs_diff(p.len()) <= 3, "{} vs {}", q.len(), p.len());
    let differ = p.iter().zip(&q).filter(|(x, y)| x != y).count();
    assert!(differ > 0, "noise and wobble should change some poses");
    // Time-shifted, so not frame by frame, but mostly the source's poses.
    let set: std::collections::HashSet<_> = p.iter().copied().collect();
    let inset = q.iter().filter(|x| set.contains(x)).count();
    assert!(
        inset as f64 > 0.5 * q.len() as f64,
        "{inset} of {} poses in the source's",
        q.len()
    );
}
