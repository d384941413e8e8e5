//! Every clip of every `../shared/data/*/labels.csv` parses and maps.
//! Skips (with a note) when the shared data is absent.

use std::path::{Path, PathBuf};

use pgmotion_core::canonical::Joint;
use pgmotion_core::dataset::Dataset;
use pgmotion_core::formats::Clip;

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("note: {} not found; skipping the shared-data tests", d.display());
        None
    }
}

fn load_folder(name: &str) -> Option<Vec<(String, Clip)>> {
    let dir = data_dir()?.join(name);
    let Some(d) = Dataset::open(&dir) else {
        eprintln!("note: {} not found; skipping", dir.display());
        return None;
    };
    let mut out = Vec::new();
    for r in d.labels().expect("labels.csv") {
        let clip = d.load_clip(&r).unwrap_or_else(|e| panic!("{}: {e}", r.file));
        out.push((r.file, clip));
    }
    Some(out)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Sanity of a mapped clip on frame 1: Y up, left at +X relative to the
/// facing direction (forward = left × up), plausible proportions.
fn check_clip(file: &str, clip: &Clip, expect_rate: f64, expect_mapping: &str) {
    let m = &clip.motion;
    assert!(!m.is_empty(), "{file}");
    assert_eq!(m.len(), clip.info.frames, "{file}");
    assert_eq!(m.frame_rate, expect_rate, "{file}");
    assert_eq!(clip.info.mapping, expect_mapping, "{file}");
    assert_eq!(clip.info.mapped.len(), 22, "{file}");
    for fr in &m.frames {
        for p in fr {
            assert!(p.iter().all(|v| v.is_finite()), "{file}: non-finite position");
        }
    }
    // Y is up (the file was Y-up; clips may bend over or lie down for most
    // of their length, so only the first frame is checked for uprightness:
    // every clip of the shared data starts upright).
    assert_eq!(clip.info.up_axis, 'Y', "{file}");
    let y = |j: Joint| m.at(0, j)[1];
    assert!(
        y(Joint::HeadTop) > y(Joint::Neck) && y(Joint::Neck) > y(Joint::Root),
        "{file}: not upright on frame 1"
    );
    assert!(
        y(Joint::Root) > y(Joint::LAnkle).min(y(Joint::RAnkle)),
        "{file}: feet above the root on frame 1"
    );
    let hl = dist(m.at(0, Joint::RShoulder), m.at(0, Joint::RElbow));
    assert!(hl > 0.0, "{file}: zero humerus");
    // Bones of a body are between 0.1 and 3 humerus lengths.
    for (a, b) in [
        (Joint::LHip, Joint::LKnee),
        (Joint::LKnee, Joint::LAnkle),
        (Joint::RHip, Joint::RKnee),
        (Joint::LElbow, Joint::LWrist),
        (Joint::LShoulder, Joint::LElbow),
        (Joint::Neck, Joint::Head),
        (Joint::LWrist, Joint::LFingers),
        (Joint::Neck, Joint::HeadTop),
    ] {
        let d = dist(m.at(0, a), m.at(0, b)) / hl;
        assert!((0.1..3.0).contains(&d), "{file}: |{}−{}| = {d} hl", a.name(), b.name());
    }
    assert!(
        !clip.info.notes.iter().any(|n| n.contains("mirrored")),
        "{file}: {:?}",
        clip.info.notes
    );
}

#[test]
fn bandai_clips_load() {
    let Some(clips) = load_folder("bandai-namco-1") else {
        return;
    };
    assert_eq!(clips.len(), 174);
    for (file, clip) in &clips {
        check_clip(file, clip, 30.0, "bandai");
        assert_eq!(clip.info.up_axis, 'Y');
    }
    let (_, c) = &clips[0];
    let src = |j: &str| {
        c.info
            .mapped
            .iter()
            .find(|(k, _)| k == j)
            .map(|(_, v)| v.as_str())
            .unwrap()
    };
    assert_eq!(src("root"), "Hips");
    assert_eq!(src("lshoulder"), "UpperArm_L");
    assert_eq!(src("ltoes"), "Toes_L");
    assert_eq!(src("belly"), "Spine");
    assert_eq!(src("headtop"), "synthesised");
    assert_eq!(src("lfingers"), "synthesised");
}

#[test]
fn hdm05_clips_load() {
    let Some(clips) = load_folder("hdm05-train") else {
        return;
    };
    assert_eq!(clips.len(), 189);
    for (file, clip) in &clips {
        check_clip(file, clip, 120.0, "hdm05-asf");
        assert_eq!(clip.info.units.as_deref(), Some("cm"));
    }
    let (_, c) = &clips[0];
    let src = |j: &str| {
        c.info
            .mapped
            .iter()
            .find(|(k, _)| k == j)
            .map(|(_, v)| v.as_str())
            .unwrap()
    };
    assert_eq!(src("lwrist"), "lwrist");
    assert_eq!(src("headtop"), "head");
    assert_eq!(src("lhip"), "lhipjoint");
}

#[test]
fn iclone_clips_load() {
    let Some(clips) = load_folder("cmu-iclone-subset") else {
        return;
    };
    assert_eq!(clips.len(), 61);
    for (file, clip) in &clips {
        check_clip(file, clip, 60.0, "iclone-cc-base");
        let src = |j: &str| {
            clip.info
                .mapped
                .iter()
                .find(|(k, _)| k == j)
                .map(|(_, v)| v.as_str())
                .unwrap()
        };
        assert_eq!(src("root"), "CC_Base_Hip", "{file}");
        assert_eq!(src("belly"), "CC_Base_Spine01", "{file}");
        assert_eq!(src("chest"), "CC_Base_Spine02", "{file}");
        assert_eq!(src("neck"), "CC_Base_NeckTwist01", "{file}");
        assert_eq!(src("ltoes"), "CC_Base_L_MidToe1/End Site", "{file}");
        assert_eq!(src("lfingers"), "CC_Base_L_Mid1", "{file}");
        assert_eq!(src("headtop"), "synthesised", "{file}");
    }
}
