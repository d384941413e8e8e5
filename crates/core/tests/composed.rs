//! Composed synthetic clips (issue 14): an upper-body action over a lower-body
//! one. The arms do what the upper label says, the legs what the lower label
//! says, read back through the real BVH parser and the 39 features.

use pgmotion_core::features::extract_poses;
use pgmotion_core::formats::{load_bvh, LoadOptions};
use pgmotion_core::pose::Pose;
use pgmotion_synth::{composed_corpus, generate_composed, Action, Lower, UPPER_ACTIONS};

fn poses(bvh: &str) -> Vec<Pose> {
    let clip = load_bvh(bvh.as_bytes(), &LoadOptions::default()).expect("composed BVH parses");
    extract_poses(&clip.motion)
}

/// Fraction of frames with F_n set.
fn rate(p: &[Pose], n: usize) -> f64 {
    p.iter().filter(|x| x.feature(n)).count() as f64 / p.len() as f64
}

#[test]
fn labels_names_and_determinism() {
    let c = composed_corpus(5, 2);
    assert_eq!(c.len(), UPPER_ACTIONS.len() * Lower::ALL.len() * 2);
    assert_eq!(c[0].label(), "upper=wave_right;lower=stand");
    assert_eq!(c[0].file_name, "wave_right__stand_000.bvh");
    let mut names: Vec<&str> = c.iter().map(|x| x.file_name.as_str()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), c.len());
    assert_eq!(
        generate_composed(5, Action::Punch, Lower::Squat, 1),
        c[UPPER_ACTIONS.len() * 6 - 1]
    );
    assert_ne!(
        generate_composed(5, Action::Punch, Lower::Squat, 1).bvh,
        generate_composed(6, Action::Punch, Lower::Squat, 1).bvh
    );
}

#[test]
fn arms_follow_the_upper_label_and_legs_the_lower() {
    let n = 4;
    let mut raised = [[0.0; 3]; 3]; // [upper][lower]: mean rate of F3 (right hand above neck)
    let mut legs = [[0.0; 3]; 3]; // mean rate of the knee bent / root fast features
    for (ui, &u) in UPPER_ACTIONS.iter().enumerate() {
        for (li, &l) in Lower::ALL.iter().enumerate() {
            for i in 0..n {
                let p = poses(&generate_composed(11, u, l, i).bvh);
                raised[ui][li] += rate(&p, 3) / n as f64;
                legs[ui][li] += match l {
                    Lower::Squat => (rate(&p, 20) + rate(&p, 21)) / 2.0,
                    _ => rate(&p, 39),
                } / n as f64;
            }
        }
    }
    // wave_right raises the right hand whatever the legs do; punch and wave_left hardly.
    for li in 0..3 {
        assert!(
            raised[0][li] > 0.25,
            "wave_right over {:?}: F3 {:.2}",
            Lower::ALL[li],
            raised[0][li]
        );
        assert!(raised[2][li] < raised[0][li] / 2.0, "punch raises the hand: {raised:?}");
    }
    // The legs do the lower action whatever the arms do.
    for ui in 0..3 {
        let (stand, walk, squat) = (legs[ui][0], legs[ui][1], legs[ui][2]);
        assert!(
            walk > stand + 0.2,
            "{:?}: root fast walking {walk:.2} standing {stand:.2}",
            UPPER_ACTIONS[ui]
        );
        assert!(squat > 0.2, "{:?}: knees bent squatting {squat:.2}", UPPER_ACTIONS[ui]);
    }
}
