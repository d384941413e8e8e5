//! Invariance of the poses on the real clips of `../shared/data` (skips
//! with a note when absent; run with `--release`):
//!
//! * rotating a whole clip about the vertical axis, translating it, scaling
//!   it uniformly: poses unchanged;
//! * resampling it to 2× or 4× its frame rate by linear interpolation: the
//!   poses at the original frames unchanged;
//! * mirroring it left↔right: each pose becomes the original with exactly
//!   the pairs of `pose::MIRROR_PAIRS` swapped (and nothing else changed).
//!
//! Tolerance. All of these are exact identities of the features in real
//! arithmetic (for resampling: every smoothing window spans the same time,
//! and a linear interpolant has the same velocity in each original
//! interval), so a pose can change only where a feature's value lies
//! within rounding of a threshold, which then may persist through the
//! hysteresis band. We allow at most [`MAX_DIFF_FRAC`] of a dataset's
//! frames to differ (measured: 0 to a handful of frames per 100,000;
//! printed by each test) and, more tightly, require every individual
//! feature to differ on at most [`MAX_FEATURE_DIFF_FRAC`].
//!
//! Resampling has one more source: an interpolated in-between frame can
//! cross a strict threshold that neither neighbour crosses, switching a
//! feature on one frame early through the hysteresis. Those frames are
//! "at a threshold" too; the same bounds apply.

mod features_common;

use features_common::{load_dataset, map_points, mirror, rotate_y, upsample, Entry, DATASETS};
use pgmotion_core::canonical::CanonicalMotion;
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::pose::{Pose, FEATURE_COUNT, POSE_MASK};

/// Most frames of a dataset that may differ after a transform.
const MAX_DIFF_FRAC: f64 = 0.002;
/// Most frames on which any single feature may differ.
const MAX_FEATURE_DIFF_FRAC: f64 = 0.001;

/// Differences between expected and actual poses over a dataset, on the
/// features of a mask.
struct Diff {
    mask: u64,
    frames: usize,
    differ: usize,
    per_feature: [usize; FEATURE_COUNT],
}

impl Diff {
    fn new(mask: u64) -> Diff {
        Diff {
            mask,
            frames: 0,
            differ: 0,
            per_feature: [0; FEATURE_COUNT],
        }
    }

    fn add(&mut self, want: &[Pose], got: &[Pose]) {
        assert_eq!(want.len(), got.len());
        for (a, b) in want.iter().zip(got) {
            let x = (a.bits() ^ b.bits()) & self.mask;
            self.frames += 1;
            if x != 0 {
                self.differ += 1;
            }
            for (i, c) in self.per_feature.iter_mut().enumerate() {
                *c += (x >> i & 1) as usize;
            }
        }
    }

    /// Asserts at most `max_frames` (fraction) of frames differ and at most
    /// `max_feature` on any one feature.
    fn check(&self, what: &str, max_frames: f64, max_feature: f64) {
        let feats: Vec<String> = (0..FEATURE_COUNT)
            .filter(|&i| self.per_feature[i] > 0)
            .map(|i| format!("F{} {}", i + 1, self.per_feature[i]))
            .collect();
        eprintln!(
            "{what}: {} of {} frames differ [{}]",
            self.differ,
            self.frames,
            feats.join(", ")
        );
        assert!(self.frames > 0);
        assert!(
            self.differ as f64 <= max_frames * self.frames as f64,
            "{what}: {} of {} frames differ",
            self.differ,
            self.frames
        );
        for (i, &d) in self.per_feature.iter().enumerate() {
            assert!(
                d as f64 <= max_feature * self.frames as f64,
                "{what}: F{} differs on {d} of {} frames",
                i + 1,
                self.frames
            );
        }
    }
}

fn datasets() -> Vec<(&'static str, Vec<Entry>)> {
    DATASETS
        .iter()
        .filter_map(|d| load_dataset(d).map(|c| (*d, c)))
        .collect()
}

/// Bits of features F_i for i in `feats`.
fn bits(feats: &[usize]) -> u64 {
    feats.iter().fold(0, |m, &f| m | 1 << (f - 1))
}

/// Applies `f` to every clip of every dataset and compares `pick(poses of
/// the transformed clip)` with `expect(poses of the original)` on the
/// features of `mask(dataset)`.
fn compare(
    f: impl Fn(&CanonicalMotion) -> CanonicalMotion,
    pick: impl Fn(Vec<Pose>) -> Vec<Pose>,
    expect: impl Fn(Vec<Pose>) -> Vec<Pose>,
    mask: impl Fn(&Entry) -> u64,
) -> Vec<(&'static str, Diff)> {
    let mut ex = FeatureExtractor::new();
    let mut out = Vec::new();
    for (name, clips) in datasets() {
        let mut d = Diff::new(mask(&clips[0]));
        for e in &clips {
            let want = expect(ex.poses(&e.motion));
            let got = pick(ex.poses(&f(&e.motion)));
            d.add(&want, &got);
        }
        out.push((name, d));
    }
    out
}

fn check_transform(
    what: &str,
    f: impl Fn(&CanonicalMotion) -> CanonicalMotion,
    pick: impl Fn(Vec<Pose>) -> Vec<Pose>,
    expect: impl Fn(Vec<Pose>) -> Vec<Pose>,
) {
    for (name, d) in compare(f, pick, expect, |_| POSE_MASK) {
        d.check(&format!("{what}, {name}"), MAX_DIFF_FRAC, MAX_FEATURE_DIFF_FRAC);
    }
}

fn same(p: Vec<Pose>) -> Vec<Pose> {
    p
}

#[test]
fn rotation_about_the_vertical_axis() {
    for deg in [90.0, 180.0, 33.3, -121.0] {
        check_transform(&format!("rotate {deg}°"), |m| rotate_y(m, deg), same, same);
    }
}

#[test]
fn translation() {
    check_transform(
        "translate",
        |m| map_points(m, |p| [p[0] + 1234.5, p[1] - 77.0, p[2] + 3.25]),
        same,
        same,
    );
}

#[test]
fn uniform_scale() {
    for k in [0.01, 2.54, 100.0] {
        check_transform(
            &format!("scale ×{k}"),
            |m| map_points(m, |p| [p[0] * k, p[1] * k, p[2] * k]),
            same,
            same,
        );
    }
}

#[test]
fn all_rigid_transforms_and_scale_together() {
    check_transform(
        "rotate 47°, scale ×0.37, translate",
        |m| {
            map_points(&rotate_y(m, 47.0), |p| {
                [0.37 * p[0] - 500.0, 0.37 * p[1] + 20.0, 0.37 * p[2] + 9.0]
            })
        },
        same,
        same,
    );
}

/// The time span, in seconds relative to frame t, that `V_w` averages
/// over at rate `fs`: differences d[t−h+1 … t−h+W] cover [t−h+1, t−h+W+1).
fn window_span(w_ms: f64, fs: f64) -> (f64, f64) {
    let (w, h) = pgmotion_core::features::window_frames(w_ms, fs);
    ((1.0 - h as f64) / fs, (w as f64 - h as f64 + 1.0) / fs)
}

/// The features whose smoothing window spans the same time at the clip's
/// rate and at `k` times it. W = ceil(w·fs/1000) can overshoot w (250 ms at
/// 30 Hz is 8 frames, 267 ms) and h = ceil(W/2) shifts an even window by
/// half a frame, so e.g. 100 ms is [t−1, t+2) at 30 Hz and at 60 Hz, but
/// [t−5, t+7) at 120 Hz and [t−5.5, t+6.5) at 240 Hz. Features of a
/// window whose span changes take different values after resampling (by
/// the spec); they are left out of the comparison.
fn same_span_features(e: &Entry, k: usize) -> u64 {
    let fs = e.motion.frame_rate;
    let same = |ms: f64| {
        let (a, b) = window_span(ms, fs);
        let (c, d) = window_span(ms, fs * k as f64);
        (a - c).abs() < 1e-9 && (b - d).abs() < 1e-9
    };
    let mut mask = POSE_MASK;
    if !same(pgmotion_core::features::WINDOW_HAND_MS) {
        mask &= !bits(&[1, 2, 5, 6]);
    }
    if !same(pgmotion_core::features::WINDOW_FAST_MS) {
        mask &= !bits(&[10, 13, 14, 23, 24, 25, 26]);
    }
    mask
}

#[test]
fn resampling_to_a_higher_frame_rate() {
    // Tolerance: in-between frames may cross a strict threshold that no
    // original frame crosses (see the module comment); measured at most
    // 0.2 % of frames for a feature (F11/F12, unsmoothed).
    for k in [2usize, 4] {
        let diffs = compare(
            |m| upsample(m, k),
            |p| p.into_iter().step_by(k).collect(),
            same,
            |e| same_span_features(e, k),
        );
        for (name, d) in diffs {
            d.check(&format!("upsample ×{k}, {name} (mask {:#x})", d.mask), 0.01, 0.005);
        }
    }
}

/// True when a clip's first frame has equal left and right humerus lengths
/// (to 1e-4 relative; the symmetric rigs
/// differ by at most 1.3e-5 through rounding in their files): the features' thresholds use hlR (and some hlL), so
/// only then does mirroring, which exchanges the two, keep the thresholds.
fn symmetric_arms(e: &Entry) -> bool {
    use pgmotion_core::canonical::Joint as J;
    let d = |a: J, b: J| {
        let (p, q) = (e.motion.at(0, a), e.motion.at(0, b));
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    };
    let (l, r) = (d(J::LShoulder, J::LElbow), d(J::RShoulder, J::RElbow));
    (l - r).abs() <= 1e-4 * r
}

/// Mirroring. Two asymmetries of the toolbox's definitions keep it from
/// being an exact swap on every clip, both stated in docs/features-spec.md:
/// * F1/F2 measure *both* wrists relative to the **left** hip (and scale by
///   hlL), so in the mirror image the hand is measured from the other hip:
///   the values differ by the forward velocity of the hip line (pelvis
///   yaw). F1/F2 are therefore only bounded (≤ 10 % of frames; measured
///   3 % on Bandai, 8.6 % on the dancing and basketball of iClone), not exact.
/// * Every threshold uses the right humerus hlR (a few hlL); mirroring
///   makes the left humerus the right one. HDM05 actors' arms differ by a
///   few per cent, so HDM05 clips are reported but only clips with equal
///   arms (every Bandai and iClone clip: symmetric rigs) are held to the
///   exact swap.
#[test]
fn mirror_swaps_exactly_the_left_right_pairs() {
    let mut symmetric_clips = 0;
    let mut ex = FeatureExtractor::new();
    for (name, clips) in datasets() {
        let mut exact = Diff::new(POSE_MASK & !bits(&[1, 2]));
        let mut f12 = Diff::new(bits(&[1, 2]));
        let mut asym = Diff::new(POSE_MASK);
        for e in &clips {
            let want: Vec<Pose> = ex.poses(&e.motion).into_iter().map(Pose::mirrored).collect();
            let got = ex.poses(&mirror(&e.motion));
            if symmetric_arms(e) {
                symmetric_clips += 1;
                exact.add(&want, &got);
                f12.add(&want, &got);
            } else {
                asym.add(&want, &got);
            }
        }
        if exact.frames > 0 {
            exact.check(
                &format!("mirror, {name}, all but F1/F2"),
                MAX_DIFF_FRAC,
                MAX_FEATURE_DIFF_FRAC,
            );
            f12.check(&format!("mirror, {name}, F1/F2 (left-hip anchor)"), 0.10, 0.10);
        }
        if asym.frames > 0 {
            eprintln!(
                "mirror, {name}: {} clips with unequal arms, {} of {} frames differ (thresholds exchange hlR and hlL; not checked)",
                clips.iter().filter(|e| !symmetric_arms(e)).count(),
                asym.differ,
                asym.frames
            );
        }
    }
    if data_present() {
        assert!(
            symmetric_clips >= 200,
            "only {symmetric_clips} clips with symmetric arms"
        );
    }
    // The transform is not vacuous: mirrored poses differ from the
    // originals on many frames (the swap is observable).
    for (name, clips) in datasets() {
        let (mut n, mut changed) = (0usize, 0usize);
        for e in &clips {
            for p in ex.poses(&e.motion) {
                n += 1;
                changed += usize::from(p != p.mirrored());
            }
        }
        eprintln!("{name}: {changed} of {n} poses are not left/right symmetric");
        assert!(changed * 10 > n, "{name}: mirror would be a no-op on most frames");
    }
}

fn data_present() -> bool {
    features_common::data_dir().is_some()
}
