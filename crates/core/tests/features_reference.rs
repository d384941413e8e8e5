//! Our poses against `poses-reference.csv`, the output of an independent
//! implementation of `docs/features-spec.md`, in each of the three data folders.
//! Requirement: every frame identical (all 39 features), per dataset; the
//! message names the features and the clips that differ. Skips with a note
//! when `../shared/data` is absent. Run with `--release` (about 100,000
//! frames are parsed).

mod features_common;

use features_common::{load_dataset, reference};
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::pose::{FEATURE_COUNT, POSE_MASK};

fn check(folder: &str) {
    let (Some(clips), Some(refs)) = (load_dataset(folder), reference(folder)) else {
        return;
    };
    let mut ex = FeatureExtractor::new();
    let (mut frames, mut same) = (0usize, 0usize);
    let mut feat = [0usize; FEATURE_COUNT];
    let mut worst: Vec<(usize, String)> = Vec::new();
    let mut checked = 0;
    for e in &clips {
        let r = refs
            .get(&e.file)
            .unwrap_or_else(|| panic!("{folder}/{}: not in poses-reference.csv", e.file));
        let poses = ex.poses(&e.motion);
        assert_eq!(poses.len(), r.len(), "{folder}/{}: frame count", e.file);
        let mut bad = 0;
        for (p, &q) in poses.iter().zip(r) {
            let x = (p.bits() ^ q) & POSE_MASK;
            frames += 1;
            if x == 0 {
                same += 1;
            } else {
                bad += 1;
            }
            for (i, c) in feat.iter_mut().enumerate() {
                *c += (x >> i & 1) as usize;
            }
        }
        worst.push((bad, e.file.clone()));
        checked += 1;
    }
    assert_eq!(checked, refs.len(), "{folder}: every reference clip is in labels.csv");
    assert!(frames > 0, "{folder}: no frames compared");
    let pct = |k: usize| 100.0 * k as f64 / frames as f64;
    eprintln!("{folder}: {same}/{frames} frames identical ({:.3} %)", pct(same));
    for (i, &d) in feat.iter().enumerate() {
        if d > 0 {
            eprintln!("  F{} differs on {d} frames ({:.3} %)", i + 1, pct(d));
        }
    }
    worst.sort_by(|a, b| b.cmp(a));
    for (bad, f) in worst.iter().take(5).filter(|w| w.0 > 0) {
        eprintln!("  {f}: {bad} frames differ");
    }
    let differing: Vec<String> = feat
        .iter()
        .enumerate()
        .filter(|(_, &d)| d > 0)
        .map(|(i, &d)| format!("F{} on {d} frames", i + 1))
        .collect();
    let clips: Vec<String> = worst
        .iter()
        .filter(|w| w.0 > 0)
        .take(5)
        .map(|(bad, f)| format!("{f} ({bad} frames)"))
        .collect();
    assert_eq!(
        same,
        frames,
        "{folder}: {} of {frames} frames differ from poses-reference.csv ({:.3} % identical); features: {}; \
         clips: {}",
        frames - same,
        pct(same),
        differing.join(", "),
        clips.join(", ")
    );
}

#[test]
fn bandai_namco_matches_reference() {
    check("bandai-namco-1");
}

#[test]
fn hdm05_matches_reference() {
    check("hdm05-train");
}

#[test]
fn cmu_iclone_matches_reference() {
    check("cmu-iclone-subset");
}
