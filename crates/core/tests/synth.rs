//! The motion synthesizer: determinism, parsing through the real BVH path,
//! the features' semantics per action, and in-memory retrieval on the
//! synthetic corpus.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use pgmotion_core::canonical::Joint;
use pgmotion_core::eval::{evaluate, EvalClip, EvalConfig, Method};
use pgmotion_core::features::extract_poses;
use pgmotion_core::formats::{load_bvh, Clip, LoadOptions};
use pgmotion_core::pose::Pose;
use pgmotion_synth::{corpus, generate, Action, SynthConfig};

const SEED: u64 = 20240611;
const PER_ACTION: usize = 8;

struct Loaded {
    action: Action,
    file: String,
    clip: Clip,
    poses: Vec<Pose>,
}

/// The test corpus, parsed and featurised once.
fn loaded() -> &'static Vec<Loaded> {
    static C: OnceLock<Vec<Loaded>> = OnceLock::new();
    C.get_or_init(|| {
        let cfg = SynthConfig {
            seed: SEED,
            per_action: PER_ACTION,
            actions: Action::ALL.to_vec(),
        };
        corpus(&cfg)
            .into_iter()
            .map(|c| {
                let clip = load_bvh(c.bvh.as_bytes(), &LoadOptions::default())
                    .unwrap_or_else(|e| panic!("{}: {e}", c.file_name));
                let poses = extract_poses(&clip.motion);
                Loaded {
                    action: c.action,
                    file: c.file_name,
                    clip,
                    poses,
                }
            })
            .collect()
    })
}

/// Firing rate of feature `f` (1-based) over all frames of `action`.
fn rate(action: Action, f: usize) -> f64 {
    let (mut on, mut n) = (0usize, 0usize);
    for c in loaded().iter().filter(|c| c.action == action) {
        n += c.poses.len();
        on += c.poses.iter().filter(|p| p.feature(f)).count();
    }
    on as f64 / n as f64
}

/// Fraction of `action`'s clips in which feature `f` fires at least once.
fn clips_firing(action: Action, f: usize) -> f64 {
    let cs: Vec<&Loaded> = loaded().iter().filter(|c| c.action == action).collect();
    cs.iter().filter(|c| c.poses.iter().any(|p| p.feature(f))).count() as f64 / cs.len() as f64
}

#[test]
fn deterministic_for_a_seed() {
    let cfg = SynthConfig {
        seed: 99,
        per_action: 2,
        actions: Action::ALL.to_vec(),
    };
    let a = corpus(&cfg);
    let b = corpus(&cfg);
    assert_eq!(a, b);
    // A clip depends on (seed, action, index) only.
    assert_eq!(
        generate(99, Action::Bow, 1),
        a.iter().find(|c| c.file_name == "bow_001.bvh").unwrap().clone()
    );
    let bigger = corpus(&SynthConfig {
        per_action: 3,
        ..cfg.clone()
    });
    assert!(a.iter().all(|c| bigger.contains(c)));
    // Another seed, other clips.
    let other = corpus(&SynthConfig { seed: 100, ..cfg });
    for (x, y) in a.iter().zip(&other) {
        assert_eq!(x.file_name, y.file_name);
        assert_ne!(x.bvh, y.bvh, "{}", x.file_name);
    }
}

#[test]
fn clips_vary() {
    let cfg = SynthConfig {
        seed: 5,
        per_action: 6,
        actions: Action::ALL.to_vec(),
    };
    let cs = corpus(&cfg);
    for a in Action::ALL {
        let p: Vec<_> = cs.iter().filter(|c| c.action == a).map(|c| c.params.clone()).collect();
        let spread = |f: &dyn Fn(&pgmotion_synth::ClipParams) -> f64| {
            let v: Vec<f64> = p.iter().map(f).collect();
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        assert!(spread(&|q| q.height_cm) > 5.0, "{a:?} body size");
        assert!(spread(&|q| q.speed) > 0.1, "{a:?} speed");
        assert!(spread(&|q| q.amplitude) > 0.05, "{a:?} amplitude");
        assert!(spread(&|q| q.facing_deg) > 30.0, "{a:?} facing");
        assert!(spread(&|q| q.frames as f64) > 10.0, "{a:?} length");
        assert!(spread(&|q| q.start) > 0.05, "{a:?} start");
    }
}

#[test]
fn every_clip_parses_and_maps() {
    for c in loaded() {
        let info = &c.clip.info;
        assert_eq!(info.format, "bvh");
        assert_eq!(info.mapping, "generic-bvh", "{}", c.file);
        assert_eq!(info.up_axis, 'Y', "{}", c.file);
        assert!(
            info.frame_rate == 30.0 || info.frame_rate == 60.0,
            "{}: {}",
            c.file,
            info.frame_rate
        );
        // Real joints for everything but nothing synthesised: the rig has
        // End Sites for the head top, finger and toe tips.
        for (canon, rig) in &info.mapped {
            assert!(
                rig != "synthesised" && !rig.starts_with("midpoint"),
                "{}: {canon} -> {rig}",
                c.file
            );
        }
        assert_eq!(c.poses.len(), info.frames);
        assert!(info.frames >= 60, "{}: {} frames", c.file, info.frames);
        // Feet on the floor: the lowest joint is never far below or above 0.
        let m = &c.clip.motion;
        let h = dist(m.at(0, Joint::HeadTop), m.at(0, Joint::LAnkle));
        for t in 0..m.len() {
            let low = m.frames[t].iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
            assert!(
                low > -0.01 * h && low < 0.35 * h,
                "{} frame {t}: lowest joint at {low}",
                c.file
            );
        }
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

// Feature numbers (docs/features-spec.md).
const HAND_ABOVE_NECK_R: usize = 3;
const HAND_ABOVE_NECK_L: usize = 4;
const ELBOW_BENT_R: usize = 7;
const ELBOW_BENT_L: usize = 8;
const HANDS_APART: usize = 9;
const HAND_AWAY_R: usize = 11;
const HAND_AWAY_L: usize = 12;
const HAND_FAST_R: usize = 13;
const HAND_FAST_L: usize = 14;
const FOOT_RAISED_R: usize = 17;
const FOOT_RAISED_L: usize = 18;
const FEET_APART: usize = 19;
const KNEE_BENT_R: usize = 20;
const KNEE_BENT_L: usize = 21;
const FOOT_FAST_R: usize = 25;
const FOOT_FAST_L: usize = 26;
const ARM_RAISED_R: usize = 27;
const ARM_RAISED_L: usize = 28;
const THIGH_UP_R: usize = 29;
const THIGH_UP_L: usize = 30;
const ROOT_BEHIND: usize = 31;
const SPINE_HORIZONTAL: usize = 32;
const SHOULDERS_ROT_R: usize = 35;
const SHOULDERS_ROT_L: usize = 36;
const COMPRESSED: usize = 37;
const ROOT_FAST: usize = 39;

#[test]
fn squat_bends_both_knees() {
    assert!(rate(Action::Squat, COMPRESSED) > 0.1);
    for f in [KNEE_BENT_R, KNEE_BENT_L, THIGH_UP_R, THIGH_UP_L, ROOT_BEHIND] {
        assert!(rate(Action::Squat, f) > 0.2, "F{f}: {}", rate(Action::Squat, f));
        assert!(clips_firing(Action::Squat, f) == 1.0, "F{f}");
        assert!(rate(Action::Squat, f) > 4.0 * rate(Action::Walk, f), "F{f}");
    }
    // Nobody goes anywhere: the root is fast far less often than in a walk.
    assert!(rate(Action::Squat, ROOT_FAST) < 0.5 * rate(Action::Walk, ROOT_FAST));
}

#[test]
fn waving_raises_that_hand_above_the_head() {
    for (a, on, off, fast, fast_off, arm, arm_off) in [
        (
            Action::WaveRight,
            HAND_ABOVE_NECK_R,
            HAND_ABOVE_NECK_L,
            HAND_FAST_R,
            HAND_FAST_L,
            ARM_RAISED_R,
            ARM_RAISED_L,
        ),
        (
            Action::WaveLeft,
            HAND_ABOVE_NECK_L,
            HAND_ABOVE_NECK_R,
            HAND_FAST_L,
            HAND_FAST_R,
            ARM_RAISED_L,
            ARM_RAISED_R,
        ),
    ] {
        assert!(rate(a, on) > 0.3, "{a:?} F{on}: {}", rate(a, on));
        assert_eq!(clips_firing(a, on), 1.0, "{a:?}");
        assert!(rate(a, on) > 10.0 * rate(a, off) + 0.1, "{a:?}");
        assert!(rate(a, fast) > 5.0 * rate(a, fast_off) + 0.1, "{a:?} hand fast");
        assert!(rate(a, arm) > 5.0 * rate(a, arm_off) + 0.1, "{a:?} arm raised");
        assert!(rate(a, ROOT_FAST) < 0.05, "{a:?} stands still");
    }
}

#[test]
fn hop_makes_root_and_feet_fast_but_raises_no_foot() {
    for f in [ROOT_FAST, FOOT_FAST_R, FOOT_FAST_L] {
        assert!(rate(Action::Hop, f) > 0.3, "F{f}: {}", rate(Action::Hop, f));
    }
    // Both feet leave the ground together: neither is raised above the other.
    for f in [FOOT_RAISED_R, FOOT_RAISED_L] {
        assert!(rate(Action::Hop, f) < 0.2 * rate(Action::Hop, ROOT_FAST), "F{f}");
    }
}

#[test]
fn kicks_lift_the_kicking_thigh() {
    for (a, thigh, other, foot, other_foot) in [
        (Action::KickRight, THIGH_UP_R, THIGH_UP_L, FOOT_RAISED_R, FOOT_RAISED_L),
        (Action::KickLeft, THIGH_UP_L, THIGH_UP_R, FOOT_RAISED_L, FOOT_RAISED_R),
    ] {
        assert!(rate(a, thigh) > 0.1, "{a:?}");
        assert_eq!(clips_firing(a, thigh), 1.0, "{a:?}");
        assert!(rate(a, thigh) > 10.0 * rate(a, other) + 0.05, "{a:?} thigh");
        assert!(rate(a, foot) > 5.0 * rate(a, other_foot) + 0.02, "{a:?} foot raised");
    }
}

#[test]
fn walking_and_running_move_the_root() {
    assert!(rate(Action::Walk, ROOT_FAST) > 0.6);
    assert!(rate(Action::Run, ROOT_FAST) > 0.8);
    // Running bends knees and elbows, walking does not bend the knees to 70°.
    for f in [KNEE_BENT_R, KNEE_BENT_L] {
        assert!(rate(Action::Run, f) > 0.15, "F{f}");
        assert!(rate(Action::Walk, f) < 0.05, "F{f}");
    }
    for f in [ELBOW_BENT_R, ELBOW_BENT_L] {
        assert!(rate(Action::Run, f) > 0.8, "F{f}");
    }
    // Both feet take turns being fast.
    for a in [Action::Walk, Action::Run] {
        let (r, l) = (rate(a, FOOT_FAST_R), rate(a, FOOT_FAST_L));
        assert!(r > 0.2 && l > 0.2 && (r - l).abs() < 0.5 * r.max(l), "{a:?}: {r} {l}");
    }
}

#[test]
fn bowing_bends_the_spine_forward() {
    assert!(clips_firing(Action::Bow, SPINE_HORIZONTAL) >= 0.25);
    assert!(rate(Action::Bow, SPINE_HORIZONTAL) > 5.0 * rate(Action::Walk, SPINE_HORIZONTAL));
    assert!(rate(Action::Bow, ROOT_BEHIND) > 0.2);
    assert!(rate(Action::Bow, ROOT_FAST) < 0.05);
}

#[test]
fn jumping_jacks_spread_arms_and_legs() {
    for f in [HANDS_APART, FEET_APART, HAND_ABOVE_NECK_R, HAND_ABOVE_NECK_L, ROOT_FAST] {
        assert!(
            rate(Action::JumpingJack, f) > 0.25,
            "F{f}: {}",
            rate(Action::JumpingJack, f)
        );
        assert!(rate(Action::JumpingJack, f) > 3.0 * rate(Action::Bow, f), "F{f}");
    }
}

#[test]
fn punches_bend_elbows_push_hands_and_turn_shoulders() {
    for f in [ELBOW_BENT_R, ELBOW_BENT_L] {
        assert!(rate(Action::Punch, f) > 0.4, "F{f}");
    }
    for f in [HAND_AWAY_R, HAND_AWAY_L, SHOULDERS_ROT_R, SHOULDERS_ROT_L] {
        assert!(clips_firing(Action::Punch, f) >= 0.75, "F{f}");
    }
    for f in [SHOULDERS_ROT_R, SHOULDERS_ROT_L] {
        assert!(
            rate(Action::Punch, f) > 3.0 * rate(Action::Squat, f).max(rate(Action::Walk, f)),
            "F{f}"
        );
    }
}

#[test]
fn sitting_bends_knees_and_hips() {
    for f in [KNEE_BENT_R, KNEE_BENT_L, THIGH_UP_R, THIGH_UP_L] {
        assert!(rate(Action::Sit, f) > 0.3, "F{f}");
        assert_eq!(clips_firing(Action::Sit, f), 1.0, "F{f}");
    }
    assert!(rate(Action::Sit, ROOT_FAST) < 0.3 * rate(Action::Walk, ROOT_FAST));
}

#[test]
fn no_feature_is_constant_over_the_corpus() {
    let mut on = [0usize; 39];
    let mut n = 0usize;
    for c in loaded() {
        n += c.poses.len();
        for p in &c.poses {
            for (f, k) in on.iter_mut().enumerate() {
                *k += p.feature(f + 1) as usize;
            }
        }
    }
    // F22 (feet crossed) is the one no synthetic action does on purpose.
    for (f, &k) in on.iter().enumerate() {
        if f + 1 == 22 {
            continue;
        }
        assert!(k > 0 && k < n, "F{} fires in {k} of {n} frames", f + 1);
    }
}

/// Retrieval on the corpus is far better than chance, and far better than
/// the same evaluation with the labels shuffled.
#[test]
fn retrieval_on_the_corpus_is_well_above_chance() {
    let clips: Vec<EvalClip> = loaded()
        .iter()
        .map(|c| EvalClip {
            key: c.file.clone(),
            label: c.action.label().to_string(),
            poses: c.poses.clone(),
        })
        .collect();
    // The same clips with the labels shuffled (seeded Fisher–Yates).
    let mut labels: Vec<String> = clips.iter().map(|c| c.label.clone()).collect();
    let n = labels.len();
    let mut rng = pgmotion_synth::Rng::new(3);
    for i in (1..n).rev() {
        labels.swap(i, rng.int(0, i));
    }
    let mut shuffled = clips.clone();
    for (c, l) in shuffled.iter_mut().zip(labels) {
        c.label = l;
    }
    // Chance level of the rank-weighted score: R / (N − 1) with leave-one-out.
    let chance = (PER_ACTION - 1) as f64 / (n - 1) as f64;
    let mut by_method = BTreeMap::new();
    // Every second frame keeps the test quick; the tree as `pgmotion eval` builds it.
    let method = Method::Tree;
    {
        let mut cfg = EvalConfig {
            method,
            frame_step: 2,
            ..EvalConfig::default()
        };
        // Cluster at most 300 distinct poses per node: a debug build stays quick.
        cfg.tree.ap.max_points = 300;
        let real = evaluate(&clips, &cfg);
        let fake = evaluate(&shuffled, &cfg);
        let s = real.average.rank_score;
        let s0 = fake.average.rank_score;
        eprintln!(
            "{method:?}: rank score {s:.3} (shuffled labels {s0:.3}, chance {chance:.3}), mAP {:.3}, P@10 {:.3}",
            real.average.map, real.average.p_at_10
        );
        assert!(s > 4.0 * chance, "{method:?}: {s} vs chance {chance}");
        assert!(s > s0 + 0.3, "{method:?}: {s} vs shuffled {s0}");
        assert!(s0 < 2.0 * chance, "{method:?}: shuffled labels score {s0}");
        by_method.insert(format!("{method:?}"), s);
        // Some labels are hard (that is the point of the variation): not
        // every label scores perfectly.
        assert!(
            real.labels.values().any(|l| l.rank_score < 0.95),
            "{by_method:?}: every label near perfect; too easy"
        );
    }
}
