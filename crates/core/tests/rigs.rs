//! The rigs corpus (tests/rigs): one BVH file per rig family, each with the
//! mapping the automatic rules must choose, joint by joint, and partial
//! bodies that must be refused with an error naming what is missing and
//! what was found. Runs offline from the committed files.

use std::collections::BTreeSet;
use std::path::PathBuf;

use pgmotion_core::formats::{self, ErrorKind, LoadOptions};
use pgmotion_core::skeleton::SkeletonMapping;
use serde_json::Value;

fn corpus() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/rigs")
}

fn manifest() -> Vec<Value> {
    let text = std::fs::read_to_string(corpus().join("manifest.json")).expect("tests/rigs/manifest.json");
    let v: Value = serde_json::from_str(&text).expect("manifest is JSON");
    v["rigs"].as_array().expect("rigs array").clone()
}

fn load(file: &str, opts: &LoadOptions) -> Result<formats::Clip, formats::MotionError> {
    let bytes = std::fs::read(corpus().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    formats::load_bvh(&bytes, opts)
}

#[test]
fn every_file_is_in_the_manifest() {
    let listed: BTreeSet<String> = manifest()
        .iter()
        .map(|r| r["file"].as_str().unwrap().to_string())
        .collect();
    let on_disk: BTreeSet<String> = std::fs::read_dir(corpus())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".bvh"))
        .collect();
    assert_eq!(listed, on_disk);
}

#[test]
fn at_least_eight_full_body_families() {
    let families: BTreeSet<String> = manifest()
        .iter()
        .filter(|r| r.get("expect").is_some())
        .map(|r| r["family"].as_str().unwrap().to_string())
        .collect();
    assert!(families.len() >= 8, "{families:?}");
}

#[test]
fn full_bodies_map_joint_by_joint() {
    let mut checked = 0;
    for r in manifest() {
        let Some(expect) = r.get("expect").and_then(Value::as_object) else {
            continue;
        };
        let file = r["file"].as_str().unwrap();
        let clip = load(file, &LoadOptions::default()).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(clip.info.mapping, r["family"].as_str().unwrap(), "{file}: family");
        assert_eq!(clip.info.mapped.len(), 22, "{file}");
        for (canon, got) in &clip.info.mapped {
            let want = expect[canon]
                .as_str()
                .unwrap_or_else(|| panic!("{file}: no expectation for {canon}"));
            assert_eq!(got, want, "{file}: {canon} (notes {:?})", clip.info.notes);
        }
        for n in r.get("notes_contain").and_then(Value::as_array).into_iter().flatten() {
            let n = n.as_str().unwrap();
            assert!(
                clip.info.notes.iter().any(|x| x.contains(n)),
                "{file}: no note containing {n:?} in {:?}",
                clip.info.notes
            );
        }
        for n in r.get("notes_exclude").and_then(Value::as_array).into_iter().flatten() {
            let n = n.as_str().unwrap();
            assert!(
                !clip.info.notes.iter().any(|x| x.contains(n)),
                "{file}: a note contains {n:?}: {:?}",
                clip.info.notes
            );
        }
        // The files stand upright in the rest pose: Y up, nothing mirrored,
        // and every canonical point finite on every frame.
        assert_eq!(clip.info.up_axis, 'Y', "{file}");
        assert!(
            !clip.info.notes.iter().any(|n| n.contains("mirrored")),
            "{file}: {:?}",
            clip.info.notes
        );
        assert_eq!(clip.motion.frames.len(), 24, "{file}");
        for fr in &clip.motion.frames {
            assert!(fr.iter().flatten().all(|v| v.is_finite()), "{file}");
        }
        let poses = pgmotion_core::features::extract_poses(&clip.motion);
        assert_eq!(poses.len(), 24, "{file}");
        checked += 1;
    }
    assert!(checked >= 8);
}

/// Synthesised toes point ahead of the foot: forward (left × up) and about
/// FOOT_FACTOR hl from the ankle.
#[test]
fn synthesised_toes_point_forward() {
    // Its feet end in zero-length End Sites and have no toe joint.
    let clip = load("no_neck_no_toes.bvh", &LoadOptions::default()).unwrap();
    let fr = &clip.motion.frames[0];
    let j = |n: &str| {
        let i = pgmotion_core::canonical::Joint::ALL
            .iter()
            .position(|j| j.name() == n)
            .unwrap();
        fr[i]
    };
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let hl = norm(sub(j("rshoulder"), j("relbow")));
    for (a, t) in [("lankle", "ltoes"), ("rankle", "rtoes")] {
        let foot = sub(j(t), j(a));
        assert!((norm(foot) - pgmotion_core::skeleton::FOOT_FACTOR * hl).abs() < 1e-9 * hl);
        // The rest pose faces +Z (left is +X, up is +Y): forward = +Z.
        assert!(foot[2] / norm(foot) > 0.99, "{a}→{t}: {foot:?}");
    }
}

#[test]
fn partial_bodies_are_refused_clearly() {
    let mut checked = 0;
    for r in manifest() {
        let Some(parts) = r.get("error_contains").and_then(Value::as_array) else {
            continue;
        };
        let file = r["file"].as_str().unwrap();
        let e = match load(file, &LoadOptions::default()) {
            Ok(_) => panic!("{file} must not load"),
            Err(e) => e,
        };
        assert_eq!(e.kind, ErrorKind::Mapping, "{file}: {e}");
        for p in parts {
            let p = p.as_str().unwrap();
            assert!(e.message.contains(p), "{file}: {p:?} not in {:?}", e.message);
        }
        checked += 1;
    }
    assert!(checked >= 2);
}

/// A rig the rules do not know loads with its mapping file, joint by joint
/// as the manifest says (the same files the CLI tests and tests/load use).
#[test]
fn mapping_files_load_unusual_rigs() {
    let mut checked = 0;
    for r in manifest() {
        let Some(file) = r.get("mapping").and_then(Value::as_str) else {
            continue;
        };
        let bvh = r["file"].as_str().unwrap();
        let m = SkeletonMapping::from_path(&corpus().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let opts = LoadOptions {
            mapping: Some(m),
            ..LoadOptions::default()
        };
        let clip = load(bvh, &opts).unwrap_or_else(|e| panic!("{bvh} with {file}: {e}"));
        assert_eq!(clip.info.mapping, "user", "{bvh}");
        let expect = r["expect_with_mapping"].as_object().expect("expect_with_mapping");
        assert_eq!(clip.info.mapped.len(), expect.len(), "{bvh}");
        for (canon, got) in &clip.info.mapped {
            assert_eq!(Some(got.as_str()), expect[canon].as_str(), "{bvh}: {canon}");
        }
        assert_eq!(clip.motion.frames.len(), 24, "{bvh}");
        checked += 1;
    }
    assert!(checked >= 1);
}

/// A mapping completes what the rules cannot find: the upper body loads
/// once its legs are given (here, pointed at spine joints: a mapping is the
/// user's word).
#[test]
fn a_mapping_completes_a_partial_rig() {
    let m = SkeletonMapping::from_json(
        r#"{"lhip":"Spine","rhip":"Spine","lknee":"Spine1","rknee":"Spine1","lankle":"Spine2",
            "rankle":"Spine2","ltoes":"Neck","rtoes":"Neck"}"#,
    )
    .unwrap();
    let opts = LoadOptions {
        mapping: Some(m),
        ..LoadOptions::default()
    };
    let clip = load("partial_upper_body.bvh", &opts).unwrap();
    assert_eq!(clip.info.mapping, "user");
}
