//! Parser and forward-kinematics tests on small synthetic files: positions
//! computed by hand for tiny skeletons in each format, every format quirk
//! the readers must accept, and every kind of malformed input, checking
//! the error's kind, position and message.

mod formats_common;

use formats_common::{cmu_amc, cmu_asf, generic_bvh, AsfStyle, BvhStyle};
use pgmotion_core::canonical::Vec3;
use pgmotion_core::formats::{asf, bvh, load_asf_amc, load_bvh, load_path, Clip, ErrorKind, LoadOptions, MotionError};
use pgmotion_core::skeleton::SkeletonMapping;

fn close(a: Vec3, b: Vec3, what: &str) {
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < 1e-9, "{what}: {a:?} != {b:?}");
    }
}

/// World positions of every point of a parsed BVH, frame `t`.
fn bvh_positions(text: &str, t: usize) -> Vec<Vec3> {
    let f = bvh::parse(text.as_bytes()).unwrap();
    let prog = f.fk_program();
    let all: Vec<usize> = (0..f.nodes.len()).collect();
    let mut out = Vec::new();
    prog.run(&f.values, f.frames, &all, &mut out).unwrap();
    out[t * all.len()..(t + 1) * all.len()].to_vec()
}

fn opts() -> LoadOptions {
    LoadOptions::default()
}

fn bvh_err(text: &str) -> MotionError {
    match load_bvh(text.as_bytes(), &opts()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

fn assert_msg(e: &MotionError, kind: ErrorKind, line: Option<usize>, parts: &[&str]) {
    let s = e.to_string();
    assert_eq!(e.kind, kind, "{s}");
    if let Some(l) = line {
        assert_eq!(e.line, line, "{s}");
        assert!(s.contains(&format!("line {l}")), "{s}");
    }
    for p in parts {
        assert!(s.contains(p), "\"{s}\" should contain \"{p}\"");
    }
    assert!(!s.contains('\n'), "one line: {s}");
}

// ---------------------------------------------------------------------------
// Forward kinematics, by hand.

const FK_BVH: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 100 100 100
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT A
  {
    OFFSET 0 10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 0 5
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.008333333
1 2 3 90 0 0 90 0 0
1 2 3 0 90 90 0 0 0
0 0 0 0 0 0 0 0 0
";

#[test]
fn bvh_fk_by_hand() {
    // Frame 1: root at its channels (1,2,3), R = Rz(90°). A = root +
    // Rz90·(0,10,0) = (−9,2,3). A's world rotation Rz90·Rx90; the End Site
    // = A + Rz90·Rx90·(0,0,5) = A + Rz90·(0,−5,0) = A + (5,0,0).
    let p = bvh_positions(FK_BVH, 0);
    close(p[0], [1.0, 2.0, 3.0], "root");
    close(p[1], [-9.0, 2.0, 3.0], "A");
    close(p[2], [-4.0, 2.0, 3.0], "End Site");
    // Frame 2: root channels list Z, X, Y: R = Rz(0)·Rx(90)·Ry(90).
    // Ry90·(0,10,0) = (0,10,0); Rx90·(0,10,0) = (0,0,10).
    let p = bvh_positions(FK_BVH, 1);
    close(p[1], [1.0, 2.0, 13.0], "A, frame 2");
    // End: R_A = Rx90·Ry90 (A's own rotation zero); Ry90·(0,0,5) = (5,0,0);
    // Rx90 keeps it.
    close(p[2], [6.0, 2.0, 13.0], "End Site, frame 2");
    // Frame 3: rest pose; position channels replace the root OFFSET.
    let p = bvh_positions(FK_BVH, 2);
    close(p[2], [0.0, 10.0, 5.0], "rest");
    let f = bvh::parse(FK_BVH.as_bytes()).unwrap();
    assert!((pgmotion_core::formats::rate_from_frame_time(f.frame_time) - 120.0).abs() < 1e-12);
}

#[test]
fn bvh_channel_orders_compose_in_listed_order() {
    // Same angles (X 90, Y 90) listed X-then-Y and Y-then-X give Rx·Ry and
    // Ry·Rx: A at Rx90·Ry90·(0,10,0) = (0,0,10) resp. Ry90·Rx90·(0,10,0) =
    // Ry90·(0,0,10) = (10,0,0).
    let make = |ch: &str, vals: &str| {
        format!("HIERARCHY\nROOT R\n{{\nOFFSET 0 0 0\nCHANNELS 2 {ch}\nJOINT A\n{{\nOFFSET 0 10 0\nCHANNELS 1 Xrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n{vals} 0\n")
    };
    let p = bvh_positions(&make("Xrotation Yrotation", "90 90"), 0);
    close(p[1], [0.0, 0.0, 10.0], "X then Y");
    let p = bvh_positions(&make("Yrotation Xrotation", "90 90"), 0);
    close(p[1], [10.0, 0.0, 0.0], "Y then X");
    // Channel names in any case.
    let p = bvh_positions(&make("XROTATION yrotation", "90 90"), 0);
    close(p[1], [0.0, 0.0, 10.0], "case");
}

#[test]
fn bvh_three_and_six_channel_joints() {
    // A 3-channel (rotation-only) root sits at its OFFSET; a 6-channel
    // child (Bandai style) takes its translation from the channels, which
    // replace its OFFSET.
    let text = "HIERARCHY\nROOT R\n{\nOFFSET 5 6 7\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT A\n{\nOFFSET 100 100 100\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 1 0 0\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n90 0 0 2 0 0 0 0 90\n";
    let p = bvh_positions(text, 0);
    close(p[0], [5.0, 6.0, 7.0], "3-channel root");
    // A = R + Rz90·(2,0,0) = (5,8,7); End = A + Rz90·Ry90·(1,0,0) =
    // A + Rz90·(0,0,−1) = (5,8,6).
    close(p[1], [5.0, 8.0, 7.0], "6-channel joint");
    close(p[2], [5.0, 8.0, 6.0], "End Site");
}

const FK_ASF: &str = ":version 1.10
:name tiny
:units
  mass 1.0
  length 2.54
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 0 1 0
     length 10
     axis 0 0 0  XYZ
    dof rx ry rz
    limits (-180.0 180.0)
           (-180.0 180.0)
           (-180.0 180.0)
  end
  begin
     id 2
     name b
     direction 2 0 0
     length 5
     axis 0 0 90  XYZ
    dof rx
  end
:hierarchy
  begin
    root a
    a b
  end
";

fn asf_positions(asf_text: &[u8], amc: &[u8], t: usize) -> Vec<Vec3> {
    let skel = asf::parse_asf(asf_text).unwrap();
    let m = asf::parse_amc(&skel, amc).unwrap();
    let prog = skel.fk_program();
    let n = skel.rig().points.len();
    let all: Vec<usize> = (0..n).collect();
    let mut out = Vec::new();
    prog.run(&m.values, m.frames, &all, &mut out).unwrap();
    out[t * n..(t + 1) * n].to_vec()
}

#[test]
fn asf_fk_by_hand() {
    // length 2.54 → 1 file unit = 1 cm. Root at (1,2,3), no rotation.
    // a: M = Rz(90) → end of a = root + Rz90·(0,10,0) = (−9,2,3).
    // b: C = Rz(90), M = Rx(90), L = C·M·C⁻¹ (a rotation about world Y by
    // 90°): L·(5,0,0) = (0,0,−5); its parent's Rz90 keeps (0,0,−5).
    let amc = b":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\na 0 0 90\nb 90\n2\nroot 0 0 0 0 0 0\na 0 0 0\nb 0\n";
    let p = asf_positions(FK_ASF.as_bytes(), amc, 0);
    close(p[0], [1.0, 2.0, 3.0], "root");
    close(p[1], [-9.0, 2.0, 3.0], "end of a");
    close(p[2], [-9.0, 2.0, -2.0], "end of b");
    let p = asf_positions(FK_ASF.as_bytes(), amc, 1);
    close(p[2], [5.0, 10.0, 0.0], "rest pose: direction normalised, times length");
    let skel = asf::parse_asf(FK_ASF.as_bytes()).unwrap();
    assert_eq!(
        skel.rig().points.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(),
        ["root", "a", "b"]
    );
}

#[test]
fn asf_units_degrees_radians_and_length() {
    let amc_deg = b"1\nroot 1 2 3 0 0 0\na 0 0 90\nb 90\n";
    let want = asf_positions(FK_ASF.as_bytes(), amc_deg, 0);
    // angle rad: axis angles and AMC values in radians.
    let h = std::f64::consts::FRAC_PI_2;
    let asf_rad = FK_ASF
        .replace("angle deg", "angle rad")
        .replace("axis 0 0 90", &format!("axis 0 0 {h}"));
    let amc_rad = format!("1\nroot 1 2 3 0 0 0\na 0 0 {h}\nb {h}\n");
    let got = asf_positions(asf_rad.as_bytes(), amc_rad.as_bytes(), 0);
    for k in 0..3 {
        close(got[k], want[k], "radians");
    }
    // An AMC may say :RADIANS itself, overriding the ASF's deg.
    let got = asf_positions(FK_ASF.as_bytes(), format!(":RADIANS\n{amc_rad}").as_bytes(), 0);
    close(got[2], want[2], ":RADIANS");
    // length 0.45 (CMU): lengths and root translation × 2.54/0.45.
    let asf_cmu = FK_ASF.replace("length 2.54", "length 0.45");
    let got = asf_positions(asf_cmu.as_bytes(), amc_deg, 0);
    let s = 2.54 / 0.45;
    close(got[2], [want[2][0] * s, want[2][1] * s, want[2][2] * s], "length unit");
    // Root axis/orientation: orientation 0 90 0 about Y turns the whole body.
    let asf_or = FK_ASF.replace("orientation 0 0 0", "orientation 0 90 0");
    let got = asf_positions(asf_or.as_bytes(), b"1\nroot 0 0 0 0 0 0\na 0 0 0\nb 0\n", 0);
    close(got[2], [0.0, 10.0, -5.0], "root orientation");
}

// ---------------------------------------------------------------------------
// Quirks accepted, on full bodies that map onto the canonical joints.

fn load_generic(s: &BvhStyle) -> Clip {
    load_bvh(generic_bvh(s).as_bytes(), &opts()).unwrap_or_else(|e| panic!("{e}"))
}

fn same_motion(a: &Clip, b: &Clip, what: &str) {
    assert_eq!(a.motion.len(), b.motion.len(), "{what}");
    assert_eq!(a.motion.frame_rate, b.motion.frame_rate, "{what}");
    for (fa, fb) in a.motion.frames.iter().zip(&b.motion.frames) {
        for (pa, pb) in fa.iter().zip(fb) {
            for k in 0..3 {
                assert!((pa[k] - pb[k]).abs() < 1e-6, "{what}: {pa:?} vs {pb:?}");
            }
        }
    }
}

#[test]
fn generic_bvh_maps() {
    let c = load_generic(&BvhStyle::default());
    assert_eq!(c.info.frames, 40);
    assert_eq!(c.info.frame_rate, 30.0);
    assert_eq!(c.info.mapping, "generic-bvh");
    assert_eq!(c.info.up_axis, 'Y');
    let src = |j: &str| {
        c.info
            .mapped
            .iter()
            .find(|(k, _)| k == j)
            .map(|(_, v)| v.clone())
            .unwrap()
    };
    assert_eq!(src("lshoulder"), "LeftArm");
    assert_eq!(src("chest"), "Spine2");
    assert_eq!(src("belly"), "Spine1");
    assert_eq!(src("headtop"), "Head/End Site");
    assert_eq!(src("ltoes"), "LeftToeBase/End Site");
    assert_eq!(src("lfingers"), "LeftHand/End Site");
    assert!(c.info.joints_found.contains(&"LeftForeArm".to_string()));
}

#[test]
fn bvh_channel_order_does_not_matter_when_values_follow_names() {
    let base = load_generic(&BvhStyle::default());
    for order in [["X", "Y", "Z"], ["Y", "Z", "X"], ["Z", "Y", "X"]] {
        let c = load_generic(&BvhStyle {
            order,
            ..BvhStyle::default()
        });
        same_motion(&base, &c, &format!("{order:?}"));
    }
    let c = load_generic(&BvhStyle {
        positions_first: false,
        ..BvhStyle::default()
    });
    same_motion(&base, &c, "positions after rotations");
}

#[test]
fn bvh_wrapper_root_and_several_roots() {
    let base = load_generic(&BvhStyle::default());
    let c = load_generic(&BvhStyle {
        wrapper: true,
        ..BvhStyle::default()
    });
    same_motion(&base, &c, "RL_BoneRoot wrapper");
    assert_eq!(c.info.joints_found[0], "RL_BoneRoot");
    let c = load_generic(&BvhStyle {
        second_root: true,
        ..BvhStyle::default()
    });
    same_motion(&base, &c, "second ROOT");
    assert!(c.info.joints_found.contains(&"Prop".to_string()));
}

#[test]
fn bvh_crlf_cr_tabs_and_scientific_notation() {
    let base = load_generic(&BvhStyle::default());
    for (eol, indent) in [("\r\n", "  "), ("\r", "\t"), ("\n", "\t"), ("\r\n", "\t")] {
        let c = load_generic(&BvhStyle {
            eol,
            indent,
            ..BvhStyle::default()
        });
        same_motion(&base, &c, &format!("{eol:?} {indent:?}"));
    }
    let c = load_generic(&BvhStyle {
        scientific: true,
        ..BvhStyle::default()
    });
    same_motion(&base, &c, "scientific");
    // Explicit forms: 1E+1, -2.5e-1, 1.e0 parse.
    let text = FK_BVH.replace("1 2 3 90 0 0 90 0 0", "1E0 2.e0 +3 9e1 0 -0.0e-3 90.0E+0 0 0");
    let p = bvh_positions(&text, 0);
    close(p[2], [-4.0, 2.0, 3.0], "number forms");
    // A UTF-8 byte-order mark and a trailing blank line are fine.
    let bom = format!("\u{feff}{FK_BVH}\n\n");
    assert_eq!(bvh::parse(bom.as_bytes()).unwrap().frames, 3);
}

#[test]
fn bvh_latin1_joint_names_and_mixamo_prefix() {
    // Not UTF-8: a Latin-1 byte in a comment-free joint name of the wrapper.
    let mut bytes = generic_bvh(&BvhStyle {
        wrapper: true,
        ..BvhStyle::default()
    })
    .into_bytes();
    let at = bytes.windows(11).position(|w| w == b"RL_BoneRoot").unwrap();
    bytes[at + 2] = 0xe9;
    let c = load_bvh(&bytes, &opts()).unwrap();
    assert!(c.info.joints_found[0].starts_with("RL"));
    // mixamorig: prefixes are stripped.
    let text = generic_bvh(&BvhStyle::default())
        .replace("ROOT Hips", "ROOT mixamorig:Hips")
        .replace("JOINT ", "JOINT mixamorig:");
    let c = load_bvh(text.as_bytes(), &opts()).unwrap();
    assert_eq!(c.info.mapping, "mixamo");
    same_motion(&load_generic(&BvhStyle::default()), &c, "mixamo");
}

#[test]
fn bvh_z_up_is_converted() {
    // The same body with Z up: every OFFSET and root position (x,y,z) →
    // (x,−z,y) (+90° about X). Loading converts back to Y up.
    let mut text = String::new();
    for line in generic_bvh(&BvhStyle::default()).lines() {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix("OFFSET ") {
            let v: Vec<f64> = rest.split(' ').map(|x| x.parse().unwrap()).collect();
            text.push_str(&format!("OFFSET {} {} {}\n", v[0], -v[2], v[1]));
        } else {
            text.push_str(line);
            text.push('\n');
        }
    }
    // A still clip (all rotations zero) with the root 90 up along +Z.
    let still: String = text
        .lines()
        .map(|l| {
            if l.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-')
                && l.contains(' ')
                && !l.starts_with("Frame")
            {
                let n = l.split(' ').count();
                let mut v = vec!["0".to_string(); n];
                v[2] = "90".into();
                v.join(" ")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let c = load_bvh(still.as_bytes(), &opts()).unwrap();
    assert_eq!(c.info.up_axis, 'Z');
    assert!(c.info.notes.iter().any(|n| n.contains("Z-up")), "{:?}", c.info.notes);
    // Converted: neck above root along +Y, left hip at +X.
    let fr = &c.motion.frames[0];
    use pgmotion_core::canonical::Joint;
    assert!(fr[Joint::Neck.index()][1] > fr[Joint::Root.index()][1] + 10.0);
    assert!(fr[Joint::LHip.index()][0] > fr[Joint::RHip.index()][0]);
    assert!(fr[Joint::LToes.index()][2] > fr[Joint::LAnkle.index()][2]);
}

fn load_cmu(s: &AsfStyle) -> Clip {
    load_asf_amc(cmu_asf(s).as_bytes(), &cmu_amc(s), &opts()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn cmu_asf_amc_maps() {
    let c = load_cmu(&AsfStyle::default());
    assert_eq!(c.info.frames, 40);
    assert_eq!(c.info.frame_rate, 120.0);
    assert_eq!(c.info.mapping, "hdm05-asf");
    assert_eq!(c.info.units.as_deref(), Some("cm"));
    assert_eq!(c.info.up_axis, 'Y');
    let src = |j: &str| {
        c.info
            .mapped
            .iter()
            .find(|(k, _)| k == j)
            .map(|(_, v)| v.clone())
            .unwrap()
    };
    assert_eq!(src("lwrist"), "lwrist");
    assert_eq!(src("lshoulder"), "lclavicle");
    assert_eq!(src("headtop"), "head");
}

#[test]
fn amc_bones_in_any_order_upper_case_latin1_crlf() {
    let base = load_cmu(&AsfStyle::default());
    for s in [
        AsfStyle {
            shuffle: true,
            ..AsfStyle::default()
        },
        AsfStyle {
            upper: true,
            ..AsfStyle::default()
        },
        AsfStyle {
            latin1: true,
            ..AsfStyle::default()
        },
        AsfStyle {
            eol: "\r\n",
            ..AsfStyle::default()
        },
        AsfStyle {
            reverse_bones: true,
            ..AsfStyle::default()
        },
        AsfStyle {
            radians: true,
            ..AsfStyle::default()
        },
        AsfStyle {
            shuffle: true,
            upper: true,
            latin1: true,
            eol: "\r\n",
            reverse_bones: true,
            radians: true,
            frames: 40,
        },
    ] {
        let c = load_cmu(&s);
        same_motion(&base, &c, "variant");
    }
    // The Latin-1 AMC really is not UTF-8.
    assert!(std::str::from_utf8(&cmu_amc(&AsfStyle {
        latin1: true,
        ..AsfStyle::default()
    }))
    .is_err());
}

#[test]
fn amc_upper_case_extension_and_rate_from_name() {
    let dir = std::env::temp_dir().join(format!("pgmotion-formats-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = AsfStyle::default();
    let asf_path = dir.join("T.ASF");
    std::fs::write(&asf_path, cmu_asf(&s)).unwrap();
    let amc_path = dir.join("HDM_xx_test_001_60.AMC");
    std::fs::write(&amc_path, cmu_amc(&s)).unwrap();
    let c = load_path(&amc_path, Some(&asf_path), &opts()).unwrap();
    assert_eq!(c.info.frame_rate, 60.0, "rate from an upper-case HDM05 name");
    assert_eq!(c.info.frames, 40);
    // :SAMPLES-PER-SECOND wins over the name; the caller's override over both.
    let mut amc = b":SAMPLES-PER-SECOND 240\n".to_vec();
    amc.extend_from_slice(&cmu_amc(&s));
    std::fs::write(&amc_path, &amc).unwrap();
    assert_eq!(
        load_path(&amc_path, Some(&asf_path), &opts()).unwrap().info.frame_rate,
        240.0
    );
    let o = LoadOptions {
        frame_rate: Some(25.0),
        ..opts()
    };
    assert_eq!(load_path(&amc_path, Some(&asf_path), &o).unwrap().info.frame_rate, 25.0);
    let bvh_path = dir.join("X.BVH");
    std::fs::write(&bvh_path, generic_bvh(&BvhStyle::default())).unwrap();
    assert_eq!(load_path(&bvh_path, None, &opts()).unwrap().info.frames, 40);
    // Errors from files name the file.
    let e = load_path(&dir.join("missing.bvh"), None, &opts()).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Io);
    let e = load_path(&amc_path, None, &opts()).unwrap_err();
    assert!(e.to_string().contains("needs its ASF"), "{e}");
    std::fs::write(&bvh_path, "HIERARCHY\nROOT\n").unwrap();
    let e = load_path(&bvh_path, None, &opts()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("X.BVH:line 2, column 5: expected a joint name"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn user_mapping() {
    // Rename two joints so that their names are unknown: the chain still
    // finds them (the two joints above the hand), and the notes say so;
    // then map them by hand.
    let text = generic_bvh(&BvhStyle::default())
        .replace("LeftArm", "L_UpArm")
        .replace("RightArm", "R_UpArm");
    let auto = load_bvh(text.as_bytes(), &opts()).unwrap();
    assert!(
        auto.info
            .notes
            .iter()
            .any(|n| n.starts_with("lshoulder, lelbow: the two joints above LeftHand")),
        "{:?}",
        auto.info.notes
    );
    same_motion(&load_generic(&BvhStyle::default()), &auto, "chain");
    let m = SkeletonMapping::from_json(r#"{"lshoulder": "L_UpArm", "rshoulder": "R_UpArm"}"#).unwrap();
    let c = load_bvh(
        text.as_bytes(),
        &LoadOptions {
            mapping: Some(m),
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(c.info.mapping, "user");
    same_motion(&load_generic(&BvhStyle::default()), &c, "user mapping");
    let m = SkeletonMapping::from_json(r#"{"lshoulder": "Nope", "elbowz": "X"}"#).unwrap();
    let e = load_bvh(
        text.as_bytes(),
        &LoadOptions {
            mapping: Some(m),
            ..opts()
        },
    )
    .unwrap_err();
    assert_msg(
        &e,
        ErrorKind::Mapping,
        None,
        &["rig has no joint \"Nope\"", "\"elbowz\" is not a canonical joint"],
    );
}

// ---------------------------------------------------------------------------
// Malformed input: kind, position and message.

#[test]
fn bvh_wrong_channel_count_on_a_frame_row() {
    // Row of frame 2 is line 19.
    let short = FK_BVH.replace("1 2 3 0 90 90 0 0 0", "1 2 3 0 90 90 0 0");
    let e = bvh_err(&short);
    assert_msg(
        &e,
        ErrorKind::ChannelCount,
        Some(20),
        &["frame 2 has 8 values, expected 9"],
    );
    let long = FK_BVH.replace("1 2 3 0 90 90 0 0 0", "1 2 3 0 90 90 0 0 0 7");
    let e = bvh_err(&long);
    assert_msg(
        &e,
        ErrorKind::ChannelCount,
        Some(20),
        &["frame 2 has more than 9 values"],
    );
    assert_eq!(e.column, Some(21));
    // Rows beyond Frames:.
    let extra = format!("{FK_BVH}0 0 0 0 0 0 0 0 0\n");
    assert_msg(
        &bvh_err(&extra),
        ErrorKind::ChannelCount,
        Some(22),
        &["expected the end of the file after 3 frames"],
    );
}

#[test]
fn bvh_unknown_or_duplicate_joint_and_syntax() {
    let dup = FK_BVH.replace("JOINT A", "JOINT Hips");
    assert_msg(
        &bvh_err(&dup),
        ErrorKind::UnknownJoint,
        Some(6),
        &["duplicate joint name \"Hips\""],
    );
    let bad_ch = FK_BVH.replace("Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation");
    assert_msg(
        &bvh_err(&bad_ch),
        ErrorKind::Syntax,
        Some(9),
        &["expected a channel name", "Wrotation"],
    );
    let no_offset = FK_BVH.replace("  OFFSET 0 10 0\n", "");
    assert_msg(
        &bvh_err(&no_offset),
        ErrorKind::Syntax,
        Some(9),
        &["expected OFFSET before End"],
    );
    let kw = FK_BVH.replace("HIERARCHY", "HIERARCHIE");
    assert_msg(
        &bvh_err(&kw),
        ErrorKind::Syntax,
        Some(1),
        &["expected HIERARCHY, found \"HIERARCHIE\""],
    );
    let e = bvh_err(&FK_BVH.replace("Frame Time:", "FrameTime:"));
    assert_msg(&e, ErrorKind::Syntax, Some(18), &["expected \"Frame Time:\""]);
    let e = bvh_err(&FK_BVH.replace("Frame Time: 0.008333333", "Frame Time: 0"));
    assert_msg(
        &e,
        ErrorKind::BadNumber,
        Some(18),
        &["frame time 0 is not a positive number"],
    );
    // The user mapping names a joint the rig does not have: see user_mapping.
}

#[test]
fn bvh_truncated_files() {
    // Cut at every byte: never a panic, always an error naming a line
    // (except the complete file, and cuts inside the last row that still
    // leave a whole number of values… which is an error too: too few).
    let full = FK_BVH.trim_end();
    for cut in 0..full.len() - 1 {
        let e = match bvh::parse(&full.as_bytes()[..cut]) {
            Ok(f) => panic!("cut at {cut} parsed: {} frames", f.frames),
            Err(e) => e,
        };
        assert!(e.line.is_some(), "cut {cut}: {e}");
    }
    let e = bvh_err(&FK_BVH.replace("0 0 0 0 0 0 0 0 0\n", ""));
    assert_msg(
        &e,
        ErrorKind::Truncated,
        Some(21),
        &["the file ends after 2 of 3 frames"],
    );
    let e = bvh_err("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n");
    assert_msg(&e, ErrorKind::Truncated, Some(5), &["found the end of the file"]);
    let e = bvh_err(&FK_BVH[..FK_BVH.find("MOTION").unwrap()]);
    assert_msg(
        &e,
        ErrorKind::Truncated,
        None,
        &["expected ROOT or MOTION, found the end of the file"],
    );
}

#[test]
fn bvh_nan_and_infinite_values() {
    for (bad, what) in [
        ("nan", "is not a number"),
        ("inf", "is not a number"),
        ("-inf", "is not a number"),
        ("1e999", "is out of range"),
        ("1.5x", "is not a number"),
    ] {
        let text = FK_BVH.replace("1 2 3 0 90 90", &format!("1 2 {bad} 0 90 90"));
        let e = bvh_err(&text);
        assert_msg(
            &e,
            ErrorKind::BadNumber,
            Some(20),
            &[&format!("frame 2, value 3 of 9: \"{bad}\" {what}")],
        );
        assert_eq!(e.column, Some(5));
    }
    let e = bvh_err(&FK_BVH.replace("OFFSET 0 10 0", "OFFSET 0 NaN 0"));
    assert_msg(
        &e,
        ErrorKind::BadNumber,
        Some(8),
        &["expected OFFSET Y value, found \"NaN\""],
    );
    let e = bvh_err(&FK_BVH.replace("OFFSET 0 10 0", "OFFSET 0 1e400 0"));
    assert_msg(&e, ErrorKind::BadNumber, Some(8), &["out of range"]);
}

#[test]
fn bvh_zero_frames_and_absurd_sizes() {
    let e = bvh_err(&FK_BVH.replace("Frames: 3", "Frames: 0"));
    assert_msg(&e, ErrorKind::NoFrames, Some(17), &["no frames"]);
    let e = bvh_err(&FK_BVH.replace("Frames: 3", "Frames: 99999999999999"));
    assert_msg(&e, ErrorKind::TooLarge, Some(17), &["99999999999999 frames; at most"]);
    let e = bvh_err(&FK_BVH.replace("Frames: 3", "Frames: 999999999999999999999999"));
    assert_msg(&e, ErrorKind::Syntax, Some(17), &["expected the number of frames"]);
    let e = bvh_err(&FK_BVH.replace("Frames: 3", "Frames: -3"));
    assert_msg(
        &e,
        ErrorKind::Syntax,
        Some(17),
        &["expected the number of frames, found \"-3\""],
    );
    let e = bvh_err(&FK_BVH.replace("CHANNELS 3 X", "CHANNELS 7 X"));
    assert_msg(&e, ErrorKind::TooLarge, Some(9), &["7 channels; a joint has at most 6"]);
    // Frames × channels over the cap, with few bytes behind it: no huge
    // allocation, an error.
    // (69 channels × 999,999 frames > 64 Mi values.)
    let e = bvh_err(&generic_bvh(&BvhStyle::default()).replace("Frames: 40", "Frames: 999999"));
    assert_msg(
        &e,
        ErrorKind::TooLarge,
        None,
        &["999999 frames of 69 channels; at most 67108864 values"],
    );
    let e = bvh_err(&FK_BVH.replace("Frames: 3", "Frames: 90000"));
    assert_msg(
        &e,
        ErrorKind::Truncated,
        None,
        &["the file ends after 3 of 90000 frames"],
    );
    // Too deep a hierarchy.
    let mut deep = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
    for k in 0..300 {
        deep.push_str(&format!("JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n"));
    }
    let e = bvh_err(&deep);
    assert_msg(&e, ErrorKind::TooLarge, None, &["nested deeper than 256"]);
    // A long joint name.
    let e = bvh_err(&FK_BVH.replace("JOINT A", &format!("JOINT {}", "A".repeat(300))));
    assert_msg(&e, ErrorKind::TooLarge, Some(6), &["longer than 256"]);
}

fn amc_err(asf_text: &str, amc: &str) -> MotionError {
    let skel = match asf::parse_asf(asf_text.as_bytes()) {
        Ok(s) => s,
        Err(e) => return e,
    };
    match asf::parse_amc(&skel, amc.as_bytes()) {
        Ok(_) => panic!("expected an error for:\n{amc}"),
        Err(e) => e,
    }
}

const AMC_OK: &str =
    ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\na 0 0 90\nb 90\n2\nroot 0 0 0 0 0 0\nb 0\na 0 0 0\n";

#[test]
fn amc_malformed() {
    assert!(asf::parse_amc(&asf::parse_asf(FK_ASF.as_bytes()).unwrap(), AMC_OK.as_bytes()).is_ok());
    // Wrong value count on a bone line (line 5 / 11).
    let e = amc_err(FK_ASF, &AMC_OK.replace("a 0 0 90", "a 0 90"));
    assert_msg(
        &e,
        ErrorKind::ChannelCount,
        Some(5),
        &["bone a has 2 values, expected 3"],
    );
    let e = amc_err(FK_ASF, &AMC_OK.replace("b 90", "b 90 1"));
    assert_msg(&e, ErrorKind::ChannelCount, Some(6), &["bone b has more than 1 values"]);
    // Unknown bone, bone listed twice, bone missing from a frame.
    let e = amc_err(FK_ASF, &AMC_OK.replace("b 90", "c 90"));
    assert_msg(&e, ErrorKind::UnknownJoint, Some(6), &["unknown bone \"c\""]);
    let e = amc_err(FK_ASF, &AMC_OK.replace("b 0\n", "a 0 0 0\n"));
    assert_msg(&e, ErrorKind::UnknownJoint, Some(10), &["listed twice in frame 2"]);
    let e = amc_err(FK_ASF, &format!("{AMC_OK}3\nroot 0 0 0 0 0 0\na 0 0 0\n"));
    assert_msg(&e, ErrorKind::Truncated, Some(11), &["frame 3 does not list bone b"]);
    // NaN / inf / garbage.
    let e = amc_err(FK_ASF, &AMC_OK.replace("a 0 0 90", "a 0 nan 90"));
    assert_msg(
        &e,
        ErrorKind::BadNumber,
        Some(5),
        &["value 2 of 3 for bone a", "\"nan\""],
    );
    let e = amc_err(FK_ASF, &AMC_OK.replace("a 0 0 90", "a 0 1e999 90"));
    assert_msg(&e, ErrorKind::BadNumber, Some(5), &["out of range"]);
    // Frame numbers.
    let e = amc_err(FK_ASF, &AMC_OK.replace("\n2\n", "\n3\n"));
    assert_msg(&e, ErrorKind::Syntax, Some(7), &["frame number 3 follows frame 1"]);
    // Zero frames; truncated.
    let e = amc_err(FK_ASF, ":FULLY-SPECIFIED\n:DEGREES\n");
    assert_msg(&e, ErrorKind::NoFrames, None, &["no frames"]);
    let e = amc_err(FK_ASF, &AMC_OK[..AMC_OK.len() - 8]);
    assert_msg(&e, ErrorKind::Truncated, Some(7), &["frame 2 does not list bone a"]);
    let e = amc_err(FK_ASF, "root 0 0 0 0 0 0\n");
    assert_msg(&e, ErrorKind::Syntax, Some(1), &["expected a frame number"]);
    // Cut anywhere: never a panic.
    let skel = asf::parse_asf(FK_ASF.as_bytes()).unwrap();
    for cut in 0..AMC_OK.len() {
        let _ = asf::parse_amc(&skel, &AMC_OK.as_bytes()[..cut]);
    }
    // And through the loader, a clip with zero frames is an error too.
    let e = load_asf_amc(cmu_asf(&AsfStyle::default()).as_bytes(), b":DEGREES\n", &opts()).unwrap_err();
    assert_eq!(e.kind, ErrorKind::NoFrames, "{e}");
}

#[test]
fn asf_malformed() {
    let asf_err = |t: &str| asf::parse_asf(t.as_bytes()).unwrap_err();
    let e = asf_err(&FK_ASF.replace("    a b\n", "    a c\n"));
    assert_msg(
        &e,
        ErrorKind::UnknownJoint,
        Some(35),
        &["unknown bone \"c\" in :hierarchy"],
    );
    let e = asf_err(&FK_ASF.replace("    a b\n", ""));
    assert_msg(&e, ErrorKind::Syntax, Some(24), &["bone \"b\" is not in :hierarchy"]);
    let e = asf_err(&FK_ASF.replace("angle deg", "angle grad"));
    assert_msg(
        &e,
        ErrorKind::Syntax,
        Some(6),
        &["expected angle unit deg or rad, found \"grad\""],
    );
    let e = asf_err(&FK_ASF.replace("length 10", "length -1"));
    assert_msg(&e, ErrorKind::BadNumber, Some(17), &["bone length -1 is negative"]);
    let e = asf_err(&FK_ASF.replace("direction 0 1 0", "direction 0 inf 0"));
    assert_msg(&e, ErrorKind::BadNumber, Some(16), &["expected direction Y"]);
    let e = asf_err(&FK_ASF.replace("dof rx ry rz", "dof rx rq rz"));
    assert_msg(
        &e,
        ErrorKind::Syntax,
        Some(19),
        &["expected a dof (rx ry rz), found \"rq\""],
    );
    let e = asf_err(&FK_ASF.replace("dof rx ry rz", "dof rx tx"));
    assert_msg(&e, ErrorKind::Unsupported, Some(19), &["translation dof"]);
    let e = asf_err(&FK_ASF.replace("axis 0 0 90  XYZ", "axis 0 0 90 XXZ"));
    assert_msg(&e, ErrorKind::Syntax, Some(29), &["expected an axis order"]);
    let e = asf_err(&FK_ASF.replace("name b", "name a"));
    assert_msg(&e, ErrorKind::UnknownJoint, Some(26), &["duplicate bone name \"a\""]);
    let e = asf_err(&FK_ASF[..FK_ASF.find(":hierarchy").unwrap()]);
    assert_msg(&e, ErrorKind::Syntax, None, &["no :hierarchy section"]);
    let e = asf_err(&FK_ASF[..FK_ASF.find("  end\n  begin\n     id 2").unwrap()]);
    assert_msg(&e, ErrorKind::Truncated, Some(13), &["bone \"a\" has no \"end\""]);
    let e = asf_err(&FK_ASF.replace("    root a\n", "    root a\n    b a\n"));
    assert_msg(&e, ErrorKind::Syntax, Some(35), &["given a parent twice"]);
    // Cut anywhere: never a panic.
    for cut in 0..FK_ASF.len() {
        let _ = asf::parse_asf(&FK_ASF.as_bytes()[..cut]);
    }
}

#[test]
fn frame_rate_override_is_checked() {
    let text = generic_bvh(&BvhStyle::default());
    for bad in [0.0, -30.0, f64::NAN, f64::INFINITY] {
        let e = load_bvh(
            text.as_bytes(),
            &LoadOptions {
                frame_rate: Some(bad),
                ..opts()
            },
        )
        .unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadNumber, "{e}");
    }
    let c = load_bvh(
        text.as_bytes(),
        &LoadOptions {
            frame_rate: Some(60.0),
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(c.info.frame_rate, 60.0);
    assert_eq!(c.motion.frame_rate, 60.0);
}

#[test]
fn error_names_the_file_when_given() {
    let o = LoadOptions {
        file_name: Some("walk.bvh".into()),
        ..opts()
    };
    let e = load_bvh(FK_BVH.replace("Frames: 3", "Frames: 0").as_bytes(), &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "walk.bvh:line 17, column 1: the file has no frames (Frames: 0)"
    );
}

/// Writes the fuzz seed corpora (`fuzz/seeds/`) from the synthetic files
/// above when `PGMOTION_WRITE_FUZZ_SEEDS=1`; otherwise checks that the
/// committed seeds still load (so they exercise FK, mapping and features).
#[test]
fn fuzz_seeds() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds");
    let small = |s: BvhStyle| generic_bvh(&BvhStyle { frames: 3, ..s });
    let bvh_seeds: Vec<(&str, Vec<u8>)> = vec![
        ("fk.bvh", FK_BVH.as_bytes().to_vec()),
        ("generic.bvh", small(BvhStyle::default()).into_bytes()),
        (
            "wrapper_crlf_tabs.bvh",
            small(BvhStyle {
                wrapper: true,
                eol: "\r\n",
                indent: "\t",
                ..BvhStyle::default()
            })
            .into_bytes(),
        ),
        (
            "sci_second_root.bvh",
            small(BvhStyle {
                scientific: true,
                second_root: true,
                order: ["X", "Y", "Z"],
                ..BvhStyle::default()
            })
            .into_bytes(),
        ),
    ];
    let a = AsfStyle {
        frames: 3,
        ..AsfStyle::default()
    };
    let skel = cmu_asf(&a).into_bytes();
    let mut pair = FK_ASF.as_bytes().to_vec();
    pair.push(0);
    pair.extend_from_slice(AMC_OK.as_bytes());
    let mut full = skel.clone();
    full.push(0);
    full.extend_from_slice(&cmu_amc(&AsfStyle {
        shuffle: true,
        upper: true,
        latin1: true,
        eol: "\r\n",
        ..a.clone()
    }));
    let asf_seeds: Vec<(&str, Vec<u8>)> = vec![
        ("skeleton.asf", skel.clone()),
        ("motion.amc", cmu_amc(&a)),
        ("tiny_pair", pair),
        ("full_pair_quirks", full),
    ];
    if std::env::var_os("PGMOTION_WRITE_FUZZ_SEEDS").is_some() {
        for (dir, seeds) in [("bvh", &bvh_seeds), ("asf_amc", &asf_seeds)] {
            std::fs::create_dir_all(root.join(dir)).unwrap();
            for (name, bytes) in seeds.iter() {
                std::fs::write(root.join(dir).join(name), bytes).unwrap();
            }
        }
    }
    if !root.is_dir() {
        eprintln!("note: {} absent; skipping", root.display());
        return;
    }
    for (name, bytes) in &bvh_seeds {
        assert_eq!(
            &std::fs::read(root.join("bvh").join(name)).unwrap(),
            bytes,
            "fuzz/seeds/bvh/{name} is stale: rerun with PGMOTION_WRITE_FUZZ_SEEDS=1"
        );
        if *name != "fk.bvh" {
            load_bvh(bytes, &opts()).unwrap();
        }
    }
    for (name, bytes) in &asf_seeds {
        assert_eq!(
            &std::fs::read(root.join("asf_amc").join(name)).unwrap(),
            bytes,
            "fuzz/seeds/asf_amc/{name} is stale"
        );
    }
    load_asf_amc(&skel, &cmu_amc(&a), &opts()).unwrap();
}

#[test]
fn mapping_errors_stay_on_one_line() {
    // JSON strings may hold line breaks; the message escapes them.
    let m = SkeletonMapping::from_json("{\"lshoulder\": \"a\\nb\", \"x\\ny\": \"Hips\"}").unwrap();
    let e = load_bvh(
        generic_bvh(&BvhStyle::default()).as_bytes(),
        &LoadOptions {
            mapping: Some(m),
            ..opts()
        },
    )
    .unwrap_err();
    assert_msg(
        &e,
        ErrorKind::Mapping,
        None,
        &["rig has no joint \"a\\nb\"", "\"x\\ny\" is not a canonical joint"],
    );
}
