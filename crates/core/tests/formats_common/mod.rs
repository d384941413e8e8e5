//! Synthetic motion files for the format tests: a generic BVH body and a
//! CMU-style ASF skeleton with its AMC motion, each with switches for the
//! quirks the readers must accept (channel orders, wrapper roots, line ends,
//! number formats, bone order, case, Latin-1 bytes).

#![allow(dead_code)]

use std::fmt::Write as _;

/// Switches of [`generic_bvh`].
#[derive(Clone)]
pub struct BvhStyle {
    /// Rotation channel order of every joint, e.g. `["Z", "X", "Y"]`.
    pub order: [&'static str; 3],
    /// Position channels before (true) or after the rotations of the root.
    pub positions_first: bool,
    /// Wrap the body in an extra root `RL_BoneRoot` (6 channels, all zero).
    pub wrapper: bool,
    /// Add a second ROOT (a prop) after the body.
    pub second_root: bool,
    /// Line end.
    pub eol: &'static str,
    /// Indentation unit.
    pub indent: &'static str,
    /// Write numbers in scientific notation.
    pub scientific: bool,
    /// Frames.
    pub frames: usize,
}

impl Default for BvhStyle {
    fn default() -> BvhStyle {
        BvhStyle {
            order: ["Z", "X", "Y"],
            positions_first: true,
            wrapper: false,
            second_root: false,
            eol: "\n",
            indent: "  ",
            scientific: false,
            frames: 40,
        }
    }
}

/// (name, parent, offset) of the generic body; `None` parent = root. End
/// Sites are named `"End"`.
pub const BODY: &[(&str, Option<&str>, [f64; 3])] = &[
    ("Hips", None, [0.0, 90.0, 0.0]),
    ("Spine", Some("Hips"), [0.0, 10.0, 0.0]),
    ("Spine1", Some("Spine"), [0.0, 10.0, 0.0]),
    ("Spine2", Some("Spine1"), [0.0, 10.0, 0.0]),
    ("Neck", Some("Spine2"), [0.0, 15.0, 0.0]),
    ("Head", Some("Neck"), [0.0, 8.0, 0.0]),
    ("End", Some("Head"), [0.0, 15.0, 0.0]),
    ("LeftShoulder", Some("Spine2"), [5.0, 12.0, 0.0]),
    ("LeftArm", Some("LeftShoulder"), [12.0, 0.0, 0.0]),
    ("LeftForeArm", Some("LeftArm"), [28.0, 0.0, 0.0]),
    ("LeftHand", Some("LeftForeArm"), [25.0, 0.0, 0.0]),
    ("End", Some("LeftHand"), [10.0, 0.0, 0.0]),
    ("RightShoulder", Some("Spine2"), [-5.0, 12.0, 0.0]),
    ("RightArm", Some("RightShoulder"), [-12.0, 0.0, 0.0]),
    ("RightForeArm", Some("RightArm"), [-28.0, 0.0, 0.0]),
    ("RightHand", Some("RightForeArm"), [-25.0, 0.0, 0.0]),
    ("End", Some("RightHand"), [-10.0, 0.0, 0.0]),
    ("LeftUpLeg", Some("Hips"), [10.0, -5.0, 0.0]),
    ("LeftLeg", Some("LeftUpLeg"), [0.0, -42.0, 0.0]),
    ("LeftFoot", Some("LeftLeg"), [0.0, -40.0, 0.0]),
    ("LeftToeBase", Some("LeftFoot"), [0.0, -5.0, 12.0]),
    ("End", Some("LeftToeBase"), [0.0, 0.0, 6.0]),
    ("RightUpLeg", Some("Hips"), [-10.0, -5.0, 0.0]),
    ("RightLeg", Some("RightUpLeg"), [0.0, -42.0, 0.0]),
    ("RightFoot", Some("RightLeg"), [0.0, -40.0, 0.0]),
    ("RightToeBase", Some("RightFoot"), [0.0, -5.0, 12.0]),
    ("End", Some("RightToeBase"), [0.0, 0.0, 6.0]),
];

fn num(v: f64, sci: bool) -> String {
    if sci {
        // The same value as the fixed form, written differently.
        let r: f64 = format!("{v:.6}").parse().unwrap_or(v);
        format!("{r:e}")
    } else {
        format!("{v:.6}")
    }
}

/// The angle of joint `j` (index into [`BODY`]) about `axis` (0..3) at frame
/// `t`: one axis per joint is animated, so any channel order gives the same
/// rotation.
pub fn angle(j: usize, axis: usize, t: usize) -> f64 {
    if axis == j % 3 {
        25.0 * ((t as f64) * 0.15 + j as f64).sin()
    } else {
        0.0
    }
}

/// A generic (Hips/Spine/LeftUpLeg/LeftArm…) BVH body at 30 Hz.
pub fn generic_bvh(s: &BvhStyle) -> String {
    let eol = s.eol;
    let mut out = String::new();
    let _ = write!(out, "HIERARCHY{eol}");
    let rot: Vec<String> = s.order.iter().map(|a| format!("{a}rotation")).collect();
    let rot = rot.join(" ");
    let mut depth = 0usize;
    if s.wrapper {
        let _ = write!(
            out,
            "ROOT RL_BoneRoot{eol}{{{eol}{}OFFSET 0 0 0{eol}{}CHANNELS 6 Xposition Yposition Zposition {rot}{eol}",
            s.indent, s.indent
        );
        depth = 1;
    }
    // Emit the tree recursively in BODY order.
    fn emit(out: &mut String, s: &BvhStyle, rot: &str, idx: usize, depth: usize) {
        let (name, parent, off) = BODY[idx];
        let ind = s.indent.repeat(depth);
        let eol = s.eol;
        let o = format!(
            "{} {} {}",
            num(off[0], s.scientific),
            num(off[1], s.scientific),
            num(off[2], s.scientific)
        );
        if name == "End" {
            let _ = write!(
                out,
                "{ind}End Site{eol}{ind}{{{eol}{ind}{}OFFSET {o}{eol}{ind}}}{eol}",
                s.indent
            );
            return;
        }
        let kw = if parent.is_none() && depth == 0 {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = write!(out, "{ind}{kw} {name}{eol}{ind}{{{eol}{ind}{}OFFSET {o}{eol}", s.indent);
        if parent.is_none() {
            let ch = if s.positions_first {
                format!("Xposition Yposition Zposition {rot}")
            } else {
                format!("{rot} Xposition Yposition Zposition")
            };
            let _ = write!(out, "{ind}{}CHANNELS 6 {ch}{eol}", s.indent);
        } else {
            let _ = write!(out, "{ind}{}CHANNELS 3 {rot}{eol}", s.indent);
        }
        for (k, c) in BODY.iter().enumerate() {
            if c.1 == Some(name) {
                emit(out, s, rot, k, depth + 1);
            }
        }
        let _ = write!(out, "{ind}}}{eol}");
    }
    emit(&mut out, s, &rot, 0, depth);
    if s.wrapper {
        let _ = write!(out, "}}{eol}");
    }
    if s.second_root {
        let _ = write!(
            out,
            "ROOT Prop{eol}{{{eol}{}OFFSET 0 0 0{eol}{}CHANNELS 3 Xposition Yposition Zposition{eol}}}{eol}",
            s.indent, s.indent
        );
    }
    let _ = write!(out, "MOTION{eol}Frames: {}{eol}Frame Time: 0.0333333{eol}", s.frames);
    let joints: Vec<usize> = (0..BODY.len()).filter(|&k| BODY[k].0 != "End").collect();
    for t in 0..s.frames {
        let mut row: Vec<String> = Vec::new();
        if s.wrapper {
            row.extend(std::iter::repeat_n("0".to_string(), 6));
        }
        for &j in &joints {
            let rots: Vec<String> = s
                .order
                .iter()
                .map(|a| {
                    let ax = match *a {
                        "X" => 0,
                        "Y" => 1,
                        _ => 2,
                    };
                    num(angle(j, ax, t), s.scientific)
                })
                .collect();
            if BODY[j].1.is_none() {
                let pos = [3.0 * t as f64, 90.0 + 2.0 * (t as f64 * 0.3).sin(), 1.5 * t as f64];
                let pos: Vec<String> = pos.iter().map(|&v| num(v, s.scientific)).collect();
                if s.positions_first {
                    row.extend(pos);
                    row.extend(rots);
                } else {
                    row.extend(rots);
                    row.extend(pos);
                }
            } else {
                row.extend(rots);
            }
        }
        if s.second_root {
            row.extend(["1", "2", "3"].map(String::from));
        }
        let sep = if s.indent == "\t" { "\t" } else { " " };
        let _ = write!(out, "{}{eol}", row.join(sep));
    }
    out
}

/// A CMU/HDM05-style bone: (name, parent or "root", direction, length, dofs).
pub const BONES: &[(&str, &str, [f64; 3], f64, &str)] = &[
    ("lhipjoint", "root", [1.0, -0.5, 0.2], 3.0, ""),
    ("lfemur", "lhipjoint", [0.0, -1.0, 0.0], 17.0, "rx ry rz"),
    ("ltibia", "lfemur", [0.0, -1.0, 0.0], 16.0, "rx"),
    ("lfoot", "ltibia", [0.0, -0.4, 1.0], 5.0, "rx rz"),
    ("ltoes", "lfoot", [0.0, 0.0, 1.0], 2.0, "rx"),
    ("rhipjoint", "root", [-1.0, -0.5, 0.2], 3.0, ""),
    ("rfemur", "rhipjoint", [0.0, -1.0, 0.0], 17.0, "rx ry rz"),
    ("rtibia", "rfemur", [0.0, -1.0, 0.0], 16.0, "rx"),
    ("rfoot", "rtibia", [0.0, -0.4, 1.0], 5.0, "rx rz"),
    ("rtoes", "rfoot", [0.0, 0.0, 1.0], 2.0, "rx"),
    ("lowerback", "root", [0.0, 1.0, 0.0], 5.0, "rx ry rz"),
    ("upperback", "lowerback", [0.0, 1.0, 0.0], 5.0, "rx ry rz"),
    ("thorax", "upperback", [0.0, 1.0, 0.0], 5.0, "rx ry rz"),
    ("lowerneck", "thorax", [0.0, 1.0, 0.0], 2.0, "rx ry rz"),
    ("upperneck", "lowerneck", [0.0, 1.0, 0.0], 2.0, "rx ry rz"),
    ("head", "upperneck", [0.0, 1.0, 0.0], 3.5, "rx ry rz"),
    ("lclavicle", "thorax", [1.0, 0.3, 0.0], 6.5, "ry rz"),
    ("lhumerus", "lclavicle", [1.0, 0.0, 0.0], 11.0, "rx ry rz"),
    ("lradius", "lhumerus", [1.0, 0.0, 0.0], 7.0, "rx"),
    ("lwrist", "lradius", [1.0, 0.0, 0.0], 3.5, "ry"),
    ("lfingers", "lwrist", [1.0, 0.0, 0.0], 2.5, "rx"),
    ("rclavicle", "thorax", [-1.0, 0.3, 0.0], 6.5, "ry rz"),
    ("rhumerus", "rclavicle", [-1.0, 0.0, 0.0], 11.0, "rx ry rz"),
    ("rradius", "rhumerus", [-1.0, 0.0, 0.0], 7.0, "rx"),
    ("rwrist", "rradius", [-1.0, 0.0, 0.0], 3.5, "ry"),
    ("rfingers", "rwrist", [-1.0, 0.0, 0.0], 2.5, "rx"),
];

/// Switches of [`cmu_asf`] and [`cmu_amc`].
#[derive(Clone)]
pub struct AsfStyle {
    /// `:units angle rad` and AMC values in radians.
    pub radians: bool,
    /// Bones written in reverse order in :bonedata.
    pub reverse_bones: bool,
    /// AMC bone lines rotated by a frame-dependent amount.
    pub shuffle: bool,
    /// AMC bone names in upper case.
    pub upper: bool,
    /// A Latin-1 byte (é = 0xE9) in the AMC's first comment line.
    pub latin1: bool,
    /// Frames.
    pub frames: usize,
    /// Line end.
    pub eol: &'static str,
}

impl Default for AsfStyle {
    fn default() -> AsfStyle {
        AsfStyle {
            radians: false,
            reverse_bones: false,
            shuffle: false,
            upper: false,
            latin1: false,
            frames: 40,
            eol: "\n",
        }
    }
}

/// A CMU-style ASF with the bones of [`BONES`] (axis angles nonzero on some
/// bones so that `C` matters).
pub fn cmu_asf(s: &AsfStyle) -> String {
    let eol = s.eol;
    let ang = |deg: f64| if s.radians { deg.to_radians() } else { deg };
    let mut out = format!(
        ":version 1.10{eol}:name test{eol}:units{eol}  mass 1.0{eol}  length 0.45{eol}  angle {}{eol}:documentation{eol}  synthetic{eol}:root{eol}   order TX TY TZ RX RY RZ{eol}   axis XYZ{eol}   position 0 0 0{eol}   orientation 0 0 0{eol}:bonedata{eol}",
        if s.radians { "rad" } else { "deg" }
    );
    let idx: Vec<usize> = if s.reverse_bones {
        (0..BONES.len()).rev().collect()
    } else {
        (0..BONES.len()).collect()
    };
    for (k, &i) in idx.iter().enumerate() {
        let (name, _, d, len, dof) = BONES[i];
        let axis = if name.ends_with("humerus") {
            [0.0, 0.0, if name.starts_with('l') { -30.0 } else { 30.0 }]
        } else {
            [0.0; 3]
        };
        let _ = write!(
            out,
            "  begin{eol}     id {}{eol}     name {name}{eol}     direction {} {} {}{eol}     length {len}{eol}     axis {} {} {}  XYZ{eol}",
            k + 1,
            d[0],
            d[1],
            d[2],
            ang(axis[0]),
            ang(axis[1]),
            ang(axis[2])
        );
        if !dof.is_empty() {
            let n = dof.split(' ').count();
            let _ = write!(out, "    dof {dof}{eol}    limits");
            for _ in 0..n {
                let _ = write!(out, " (-180.0 180.0){eol}          ");
            }
            out.push_str(eol);
        }
        let _ = write!(out, "  end{eol}");
    }
    let _ = write!(out, ":hierarchy{eol}  begin{eol}");
    let mut parents: Vec<&str> = vec!["root"];
    parents.extend(BONES.iter().map(|b| b.0));
    for p in parents {
        let kids: Vec<&str> = BONES.iter().filter(|b| b.1 == p).map(|b| b.0).collect();
        if !kids.is_empty() {
            let _ = write!(out, "    {p} {}{eol}", kids.join(" "));
        }
    }
    let _ = write!(out, "  end{eol}");
    out
}

/// Degrees of bone `b` (index into [`BONES`]), dof `k`, frame `t`.
pub fn bone_angle(b: usize, k: usize, t: usize) -> f64 {
    20.0 * ((t as f64) * 0.12 + (b * 3 + k) as f64).sin()
}

/// The AMC of [`cmu_asf`], as bytes (it may hold a Latin-1 byte).
pub fn cmu_amc(s: &AsfStyle) -> Vec<u8> {
    let eol = s.eol;
    let mut out: Vec<u8> = Vec::new();
    out.extend_from_slice(b"#!OML:ASF F:\\test\\synth");
    if s.latin1 {
        out.extend_from_slice(b" Ma\xefs caf\xe9");
    }
    out.extend_from_slice(eol.as_bytes());
    out.extend_from_slice(
        format!(
            ":FULLY-SPECIFIED{eol}{}{eol}",
            if s.radians { ":RADIANS" } else { ":DEGREES" }
        )
        .as_bytes(),
    );
    let ang = |deg: f64| if s.radians { deg.to_radians() } else { deg };
    for t in 0..s.frames {
        out.extend_from_slice(format!("{}{eol}", t + 1).as_bytes());
        let mut lines: Vec<String> = Vec::new();
        lines.push(format!(
            "{} {} {} {} {} {} {}",
            if s.upper { "ROOT" } else { "root" },
            0.5 * t as f64,
            40.0 + (t as f64 * 0.2).sin(),
            0.3 * t as f64,
            ang(5.0 * (t as f64 * 0.1).sin()),
            ang(10.0 * (t as f64 * 0.05).cos()),
            ang(3.0)
        ));
        for (b, bone) in BONES.iter().enumerate() {
            if bone.4.is_empty() {
                continue;
            }
            let n = bone.4.split(' ').count();
            let vals: Vec<String> = (0..n).map(|k| format!("{}", ang(bone_angle(b, k, t)))).collect();
            let name = if s.upper {
                bone.0.to_ascii_uppercase()
            } else {
                bone.0.to_string()
            };
            lines.push(format!("{name} {}", vals.join(" ")));
        }
        if s.shuffle {
            let k = (t * 7) % lines.len();
            lines.rotate_left(k);
            if t % 2 == 1 {
                lines.reverse();
            }
        }
        for l in lines {
            out.extend_from_slice(l.as_bytes());
            out.extend_from_slice(eol.as_bytes());
        }
    }
    out
}
