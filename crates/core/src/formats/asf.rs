//! ASF (Acclaim skeleton) and AMC (Acclaim motion) reader.
//!
//! ASF sections read: `:units` (`length`, `mass`, `angle deg|rad`),
//! `:root` (`order`, `axis`, `position`, `orientation`), `:bonedata` (per
//! bone `id`, `name`, `direction`, `length`, `axis x y z ORDER`, `dof`,
//! `limits` — skipped, also across continuation lines), `:hierarchy`.
//! Other sections (`:version`, `:name`, `:documentation`, `:skin`, …) are
//! skipped. `#` starts a comment line. Keywords and bone names are matched
//! ignoring ASCII case (the HDM05 toolbox matches AMC bone names in upper
//! case).
//!
//! AMC: header lines (`#` comments, `:FULLY-SPECIFIED`, `:DEGREES`,
//! `:RADIANS`, `:SAMPLES-PER-SECOND n`, others ignored), then frames: a
//! line holding the frame number, then one line per animated bone, in any
//! order, with exactly as many values as the bone has dofs (the root: as
//! many as its `order` lists). The first frame fixes which bones are listed;
//! every later frame must list the same ones, each once. Bones never listed
//! keep zero angles. Frame numbers must count up by one.
//!
//! Kinematics ([`AsfSkeleton::fk_program`]), as the HDM05 toolbox
//! (`convert2quat.m`, `recursive_forwardKinematicsQuat.m`) and the CMU
//! viewer do:
//! * `C` = rotation by the bone's `axis` angles applied in the listed axis
//!   order (`XYZ`: X first, so `C = Rz·Ry·Rx`).
//! * `M` = rotation by the AMC dof angles, X first, then Y, then Z
//!   (`Rz·Ry·Rx`), whatever order the `dof` line lists them in (that order
//!   only gives the order of the values in the AMC line). Missing dofs are 0.
//! * bone local rotation `L = C·M·C⁻¹`; world `R = R_parent·L`; the bone's
//!   end point is the parent's end point plus `R·(unit(direction)·length)`.
//! * root: rotation `C_root·M_root` with `C_root` from `orientation` in the
//!   root's `axis` order; position = `position` + the AMC translation.
//! * Lengths (bone lengths, root position and translation) are converted
//!   to centimetres as the toolbox does (÷ `:units length`, × 2.54) when the
//!   ASF gives a length unit; angles to radians.

use std::collections::HashMap;

use crate::canonical::Vec3;
use crate::kinematics::{euler, transpose, Axis, FkNode, FkProgram, Mat3, OffsetFrame, TranslationMode, IDENTITY};
use crate::skeleton::{Rig, RigKind, RigPoint};

use super::{
    parse_uint, show, Cursor, ErrorKind, MotionError, MAX_FRAMES, MAX_FRAME_RATE, MAX_MAGNITUDE, MAX_POINTS, MAX_VALUES,
};

/// AMC frame rate when neither the caller, the file nor its name says
/// otherwise: 120 Hz, the CMU and HDM05 rate.
pub const DEFAULT_AMC_RATE: f64 = 120.0;

/// One root or bone degree of freedom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    /// Rotation about an axis.
    Rotation(Axis),
    /// Translation along an axis (root only).
    Translation(Axis),
}

impl Dof {
    fn parse(tok: &[u8]) -> Option<Dof> {
        if tok.len() != 2 {
            return None;
        }
        let axis = Axis::from_letter(tok[1])?;
        match tok[0].to_ascii_lowercase() {
            b'r' => Some(Dof::Rotation(axis)),
            b't' => Some(Dof::Translation(axis)),
            _ => None,
        }
    }
}

/// The ASF root.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfRoot {
    /// `order`: the AMC root values, in order.
    pub order: Vec<Dof>,
    /// `axis`: the order of the `orientation` angles.
    pub axis_order: Vec<Axis>,
    /// `position`, in file units.
    pub position: Vec3,
    /// `orientation`, in the ASF angle unit.
    pub orientation: Vec3,
}

/// One ASF bone.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfBone {
    /// `name`.
    pub name: String,
    /// `direction` (any length; normalised for FK).
    pub direction: Vec3,
    /// `length`, in file units.
    pub length: f64,
    /// `axis` angles, in the ASF angle unit.
    pub axis: Vec3,
    /// `axis` order (`XYZ` → X, Y, Z: X applied first).
    pub axis_order: Vec<Axis>,
    /// `dof` (rotations only), in the order AMC lines list the values.
    pub dofs: Vec<Axis>,
    /// Parent bone index, `None` for a child of the root.
    pub parent: Option<usize>,
    /// Line of its `begin`.
    pub line: usize,
}

/// A parsed ASF skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfSkeleton {
    /// `:units length` (file units per inch, CMU 0.45), if given.
    pub length_unit: Option<f64>,
    /// `:units angle` is `deg` (true) or `rad`.
    pub degrees: bool,
    /// The root.
    pub root: AsfRoot,
    /// The bones in file order.
    pub bones: Vec<AsfBone>,
    /// Bone indices in topological order (parents first), as the rig lists them.
    pub order: Vec<usize>,
}

/// A parsed AMC motion, laid out for [`AsfSkeleton::fk_program`].
#[derive(Debug, Clone, PartialEq)]
pub struct AmcMotion {
    /// Number of frames.
    pub frames: usize,
    /// Values per frame row ([`AsfSkeleton::channel_count`]).
    pub channels: usize,
    /// `frames × channels` values, frame-major: the root's values in its
    /// `order`, then each bone's dofs in rig order. Angles are in radians
    /// and translations in the rig's length unit (already converted).
    pub values: Vec<f64>,
    /// `:SAMPLES-PER-SECOND`, if the file gives it.
    pub samples_per_second: Option<f64>,
}

impl AsfSkeleton {
    /// Number of values per AMC frame row.
    pub fn channel_count(&self) -> usize {
        self.root.order.len() + self.bones.iter().map(|b| b.dofs.len()).sum::<usize>()
    }

    /// Factor from file length units to the rig's unit (cm when the length
    /// unit is known, else 1).
    pub fn length_scale(&self) -> f64 {
        match self.length_unit {
            Some(u) => 2.54 / u,
            None => 1.0,
        }
    }

    /// `Some("cm")` when `:units length` was given.
    pub fn units_name(&self) -> Option<String> {
        self.length_unit.map(|_| "cm".to_string())
    }

    fn angle_scale(&self) -> f64 {
        if self.degrees {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        }
    }

    /// First channel of each bone (indexed like [`Self::bones`]).
    fn bone_first_channels(&self) -> Vec<usize> {
        let mut first = vec![0usize; self.bones.len()];
        let mut next = self.root.order.len();
        for &b in &self.order {
            if let (Some(slot), Some(bone)) = (first.get_mut(b), self.bones.get(b)) {
                *slot = next;
                next += bone.dofs.len();
            }
        }
        first
    }

    /// The skeleton as a [`Rig`]: point 0 is `root`, then the bones in
    /// [`Self::order`]; each bone's point is its end.
    pub fn rig(&self) -> Rig {
        let mut rig_index = vec![0usize; self.bones.len()];
        for (k, &b) in self.order.iter().enumerate() {
            if let Some(s) = rig_index.get_mut(b) {
                *s = k + 1;
            }
        }
        let scale = self.length_scale();
        let mut points = vec![RigPoint {
            name: "root".into(),
            parent: None,
            offset: self.root.position.map(|v| v * scale),
            end_site: false,
        }];
        for &b in &self.order {
            if let Some(bone) = self.bones.get(b) {
                points.push(RigPoint {
                    name: bone.name.clone(),
                    parent: Some(bone.parent.and_then(|p| rig_index.get(p).copied()).unwrap_or(0)),
                    offset: bone_offset(bone, scale),
                    end_site: false,
                });
            }
        }
        Rig {
            kind: RigKind::Asf,
            points,
        }
    }

    /// The forward-kinematics program over [`AmcMotion::values`] rows; node
    /// indices match [`Self::rig`].
    pub fn fk_program(&self) -> FkProgram {
        let scale = self.length_scale();
        let ascale = self.angle_scale();
        let mut rig_index = vec![0usize; self.bones.len()];
        for (k, &b) in self.order.iter().enumerate() {
            if let Some(s) = rig_index.get_mut(b) {
                *s = k + 1;
            }
        }
        let mut root = FkNode::fixed(None, self.root.position.map(|v| v * scale), OffsetFrame::Own);
        root.translation_mode = TranslationMode::Add;
        // AMC values are already converted to radians and rig units.
        root.length_scale = 1.0;
        root.angle_scale = 1.0;
        let mut rot_ch: [Option<u32>; 3] = [None; 3];
        for (k, d) in self.root.order.iter().enumerate() {
            match d {
                Dof::Translation(a) => root.translation[a.index()] = Some(k as u32),
                Dof::Rotation(a) => rot_ch[a.index()] = Some(k as u32),
            }
        }
        root.rotations = xyz_rotations(&rot_ch);
        let c_root = axis_matrix(&self.root.axis_order, &self.root.orientation, ascale);
        if c_root != IDENTITY {
            root.pre = Some(c_root);
        }
        let mut nodes = vec![root];
        let first = self.bone_first_channels();
        for &b in &self.order {
            let Some(bone) = self.bones.get(b) else { continue };
            let parent = bone.parent.and_then(|p| rig_index.get(p).copied()).unwrap_or(0);
            let mut n = FkNode::fixed(Some(parent), bone_offset(bone, scale), OffsetFrame::Own);
            n.angle_scale = 1.0;
            let mut ch: [Option<u32>; 3] = [None; 3];
            let f0 = first.get(b).copied().unwrap_or(0);
            for (k, a) in bone.dofs.iter().enumerate() {
                ch[a.index()] = Some((f0 + k) as u32);
            }
            n.rotations = xyz_rotations(&ch);
            if !n.rotations.is_empty() {
                let c = axis_matrix(&bone.axis_order, &bone.axis, ascale);
                if c != IDENTITY {
                    n.pre = Some(c);
                    n.post = Some(transpose(&c));
                }
            }
            nodes.push(n);
        }
        FkProgram {
            nodes,
            channels: self.channel_count(),
        }
    }
}

/// unit(direction)·length·scale (zero for a zero direction, as the toolbox).
fn bone_offset(bone: &AsfBone, scale: f64) -> Vec3 {
    let d = bone.direction;
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if n > 0.0 && n.is_finite() {
        let k = bone.length * scale / n;
        [d[0] * k, d[1] * k, d[2] * k]
    } else {
        [0.0; 3]
    }
}

/// `Rz·Ry·Rx` over the present channels (X applied first).
fn xyz_rotations(ch: &[Option<u32>; 3]) -> Vec<(Axis, u32)> {
    [Axis::Z, Axis::Y, Axis::X]
        .iter()
        .filter_map(|&a| ch[a.index()].map(|c| (a, c)))
        .collect()
}

/// Rotation by `angles` (indexed by axis) applied in `order` (first listed
/// applied first): `E(order[2])·E(order[1])·E(order[0])`.
fn axis_matrix(order: &[Axis], angles: &Vec3, scale: f64) -> Mat3 {
    if angles.iter().all(|&a| a == 0.0) {
        return IDENTITY;
    }
    let axes: Vec<Axis> = order.iter().rev().copied().collect();
    let vals: Vec<f64> = axes.iter().map(|a| angles[a.index()] * scale).collect();
    euler(&axes, &vals)
}

/// Parses an axis-order token such as `XYZ` (each axis once).
fn parse_axis_order(tok: &[u8]) -> Option<Vec<Axis>> {
    if tok.len() != 3 {
        return None;
    }
    let v: Vec<Axis> = tok.iter().map(|&c| Axis::from_letter(c)).collect::<Option<_>>()?;
    if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
        return None;
    }
    Some(v)
}

fn three(c: &mut Cursor<'_>, what: &str) -> Result<Vec3, MotionError> {
    Ok([
        c.number(&format!("{what} X"))?,
        c.number(&format!("{what} Y"))?,
        c.number(&format!("{what} Z"))?,
    ])
}

fn end_of_line(c: &mut Cursor<'_>, after: &str) -> Result<(), MotionError> {
    c.skip_blanks();
    if !c.at_eol() {
        let tok = c.clone().token();
        return Err(c.err(ErrorKind::Syntax, format!("unexpected \"{}\" after {after}", show(tok))));
    }
    c.eat_newline();
    Ok(())
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    Other,
    Units,
    Root,
    Bonedata,
    Hierarchy,
}

/// Parses an ASF skeleton.
pub fn parse_asf(bytes: &[u8]) -> Result<AsfSkeleton, MotionError> {
    let mut c = Cursor::new(bytes);
    let mut section = Section::Other;
    let mut length_unit = None;
    let mut degrees = true;
    let mut root = AsfRoot {
        order: Vec::new(),
        axis_order: vec![Axis::X, Axis::Y, Axis::Z],
        position: [0.0; 3],
        orientation: [0.0; 3],
    };
    let mut seen_root = false;
    let mut bones: Vec<AsfBone> = Vec::new();
    let mut by_name: HashMap<String, usize> = HashMap::new();
    let mut current: Option<(AsfBone, bool, bool)> = None; // (bone, has direction, has length)
    let mut hierarchy_open = false;
    let mut hierarchy_done = false;
    let mut parent_set: Vec<bool> = Vec::new();
    loop {
        c.skip_ws();
        if c.at_end() {
            break;
        }
        let at = c.clone();
        let tok = c.token();
        if tok.first() == Some(&b'#') {
            c.next_line();
            continue;
        }
        if tok.first() == Some(&b':') && current.is_none() {
            if section == Section::Hierarchy && hierarchy_open {
                return Err(at.err(ErrorKind::Syntax, "expected \"end\" closing :hierarchy"));
            }
            let name = tok.get(1..).unwrap_or(&[]).to_ascii_lowercase();
            section = match name.as_slice() {
                b"units" => Section::Units,
                b"root" => {
                    seen_root = true;
                    Section::Root
                }
                b"bonedata" => Section::Bonedata,
                b"hierarchy" => {
                    if bones.is_empty() {
                        return Err(at.err(ErrorKind::Syntax, ":hierarchy before any :bonedata"));
                    }
                    parent_set = vec![false; bones.len()];
                    Section::Hierarchy
                }
                _ => Section::Other,
            };
            c.next_line();
            continue;
        }
        let kw = tok.to_ascii_lowercase();
        match section {
            Section::Other => c.next_line(),
            Section::Units => {
                match kw.as_slice() {
                    b"length" => {
                        let vat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let v = c.number("the length unit")?;
                        if v.is_nan() || v <= 0.0 {
                            return Err(vat.err(ErrorKind::BadNumber, format!("length unit {v} must be positive")));
                        }
                        length_unit = Some(v);
                    }
                    b"angle" => {
                        let vat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let u = c.token().to_ascii_lowercase();
                        degrees = match u.as_slice() {
                            b"deg" | b"degree" | b"degrees" => true,
                            b"rad" | b"radian" | b"radians" => false,
                            _ => {
                                return Err(vat.err(
                                    ErrorKind::Syntax,
                                    format!("expected angle unit deg or rad, found \"{}\"", show(&u)),
                                ))
                            }
                        };
                    }
                    _ => {} // mass and unknown units: ignored
                }
                c.next_line();
            }
            Section::Root => {
                match kw.as_slice() {
                    b"order" => {
                        root.order.clear();
                        loop {
                            let dat = {
                                let mut x = c.clone();
                                x.skip_blanks();
                                x
                            };
                            let t = c.token();
                            if t.is_empty() {
                                break;
                            }
                            let d = Dof::parse(t).ok_or_else(|| {
                                dat.err(
                                    ErrorKind::Syntax,
                                    format!("expected a root channel (TX TY TZ RX RY RZ), found \"{}\"", show(t)),
                                )
                            })?;
                            if root.order.contains(&d) || root.order.len() >= 6 {
                                return Err(
                                    dat.err(ErrorKind::Syntax, format!("root channel {} listed twice", show(t)))
                                );
                            }
                            root.order.push(d);
                        }
                    }
                    b"axis" => {
                        let aat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let t = c.token();
                        root.axis_order = parse_axis_order(t).ok_or_else(|| {
                            aat.err(
                                ErrorKind::Syntax,
                                format!("expected an axis order such as XYZ, found \"{}\"", show(t)),
                            )
                        })?;
                    }
                    b"position" => root.position = three(&mut c, "root position")?,
                    b"orientation" => root.orientation = three(&mut c, "root orientation")?,
                    _ => {
                        return Err(at.err(
                            ErrorKind::Syntax,
                            format!(
                                "expected order, axis, position or orientation in :root, found \"{}\"",
                                show(tok)
                            ),
                        ));
                    }
                }
                end_of_line(&mut c, "the root property")?;
            }
            Section::Bonedata => {
                if current.is_none() {
                    if kw.as_slice() != b"begin" {
                        return Err(at.err(
                            ErrorKind::Syntax,
                            format!("expected \"begin\" in :bonedata, found \"{}\"", show(tok)),
                        ));
                    }
                    if bones.len() >= MAX_POINTS {
                        return Err(at.err(ErrorKind::TooLarge, format!("more than {MAX_POINTS} bones")));
                    }
                    current = Some((
                        AsfBone {
                            name: String::new(),
                            direction: [0.0; 3],
                            length: 0.0,
                            axis: [0.0; 3],
                            axis_order: vec![Axis::X, Axis::Y, Axis::Z],
                            dofs: Vec::new(),
                            parent: None,
                            line: at.line,
                        },
                        false,
                        false,
                    ));
                    c.next_line();
                    continue;
                }
                let Some((bone, has_dir, has_len)) = current.as_mut() else {
                    continue;
                };
                if tok.first() == Some(&b'(') {
                    // Continuation of `limits`.
                    c.next_line();
                    continue;
                }
                match kw.as_slice() {
                    b"end" => {
                        if bone.name.is_empty() {
                            return Err(at.err(
                                ErrorKind::Syntax,
                                format!("bone starting at line {} has no name", bone.line),
                            ));
                        }
                        if !*has_dir || !*has_len {
                            let what = if *has_dir { "length" } else { "direction" };
                            return Err(at.err(ErrorKind::Syntax, format!("bone \"{}\" has no {what}", bone.name)));
                        }
                        if let Some((b, _, _)) = current.take() {
                            by_name.insert(b.name.to_ascii_lowercase(), bones.len());
                            bones.push(b);
                        }
                        c.next_line();
                        continue;
                    }
                    b"id" | b"bodymass" | b"cofmass" | b"limits" => {
                        c.next_line();
                        continue;
                    }
                    b"name" => {
                        let nat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let n = c.token();
                        if n.is_empty() || n.len() > 256 {
                            return Err(nat.err(ErrorKind::Syntax, "expected a bone name of 1 to 256 bytes"));
                        }
                        let name = String::from_utf8_lossy(n).into_owned();
                        let lower = name.to_ascii_lowercase();
                        if lower == "root" || by_name.contains_key(&lower) {
                            return Err(nat.err(ErrorKind::UnknownJoint, format!("duplicate bone name \"{name}\"")));
                        }
                        bone.name = name;
                    }
                    b"direction" => {
                        bone.direction = three(&mut c, "direction")?;
                        *has_dir = true;
                    }
                    b"length" => {
                        let lat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let l = c.number("the bone length")?;
                        if l < 0.0 {
                            return Err(lat.err(ErrorKind::BadNumber, format!("bone length {l} is negative")));
                        }
                        if l > MAX_MAGNITUDE {
                            return Err(lat.err(
                                ErrorKind::BadNumber,
                                format!("bone length {l} is larger than {MAX_MAGNITUDE:e}"),
                            ));
                        }
                        bone.length = l;
                        *has_len = true;
                    }
                    b"axis" => {
                        bone.axis = three(&mut c, "axis")?;
                        let oat = {
                            let mut x = c.clone();
                            x.skip_blanks();
                            x
                        };
                        let t = c.token();
                        if !t.is_empty() {
                            bone.axis_order = parse_axis_order(t).ok_or_else(|| {
                                oat.err(
                                    ErrorKind::Syntax,
                                    format!("expected an axis order such as XYZ, found \"{}\"", show(t)),
                                )
                            })?;
                        }
                    }
                    b"dof" => {
                        bone.dofs.clear();
                        loop {
                            let dat = {
                                let mut x = c.clone();
                                x.skip_blanks();
                                x
                            };
                            let t = c.token();
                            if t.is_empty() {
                                break;
                            }
                            match Dof::parse(t) {
                                Some(Dof::Rotation(a)) => {
                                    if bone.dofs.contains(&a) {
                                        return Err(dat.err(ErrorKind::Syntax, format!("dof {} listed twice", show(t))));
                                    }
                                    bone.dofs.push(a);
                                }
                                Some(Dof::Translation(_)) => {
                                    return Err(dat.err(
                                        ErrorKind::Unsupported,
                                        format!("bone translation dof \"{}\" is not supported", show(t)),
                                    ));
                                }
                                None if t.eq_ignore_ascii_case(b"l") => {
                                    return Err(
                                        dat.err(ErrorKind::Unsupported, "bone length dof \"l\" is not supported")
                                    );
                                }
                                None => {
                                    return Err(dat.err(
                                        ErrorKind::Syntax,
                                        format!("expected a dof (rx ry rz), found \"{}\"", show(t)),
                                    ));
                                }
                            }
                        }
                    }
                    _ => {
                        // Unknown bone properties are skipped, as the toolbox does.
                        c.next_line();
                        continue;
                    }
                }
                end_of_line(&mut c, "the bone property")?;
            }
            Section::Hierarchy => {
                if !hierarchy_open {
                    if hierarchy_done {
                        return Err(at.err(
                            ErrorKind::Syntax,
                            format!("unexpected \"{}\" after the hierarchy's end", show(tok)),
                        ));
                    }
                    if kw.as_slice() != b"begin" {
                        return Err(at.err(
                            ErrorKind::Syntax,
                            format!("expected \"begin\" in :hierarchy, found \"{}\"", show(tok)),
                        ));
                    }
                    hierarchy_open = true;
                    c.next_line();
                    continue;
                }
                if kw.as_slice() == b"end" {
                    hierarchy_open = false;
                    hierarchy_done = true;
                    c.next_line();
                    continue;
                }
                let parent: Option<usize> = if kw.as_slice() == b"root" {
                    None
                } else {
                    Some(*by_name.get(&String::from_utf8_lossy(&kw).into_owned()).ok_or_else(|| {
                        at.err(
                            ErrorKind::UnknownJoint,
                            format!("unknown bone \"{}\" in :hierarchy", show(tok)),
                        )
                    })?)
                };
                loop {
                    let cat = {
                        let mut x = c.clone();
                        x.skip_blanks();
                        x
                    };
                    let t = c.token();
                    if t.is_empty() {
                        break;
                    }
                    let lower = String::from_utf8_lossy(&t.to_ascii_lowercase()).into_owned();
                    let child = *by_name.get(&lower).ok_or_else(|| {
                        cat.err(
                            ErrorKind::UnknownJoint,
                            format!("unknown bone \"{}\" in :hierarchy", show(t)),
                        )
                    })?;
                    if parent_set.get(child).copied().unwrap_or(true) {
                        return Err(cat.err(
                            ErrorKind::Syntax,
                            format!("bone \"{}\" is given a parent twice", show(t)),
                        ));
                    }
                    if let Some(s) = parent_set.get_mut(child) {
                        *s = true;
                    }
                    if let Some(b) = bones.get_mut(child) {
                        b.parent = parent;
                    }
                }
                c.eat_newline();
            }
        }
    }
    if let Some((b, _, _)) = current {
        return Err(MotionError::at(
            ErrorKind::Truncated,
            b.line,
            0,
            format!("bone \"{}\" has no \"end\"", b.name),
        ));
    }
    if hierarchy_open {
        return Err(c.err_line(
            ErrorKind::Truncated,
            "the file ends inside :hierarchy (expected \"end\")",
        ));
    }
    if !seen_root {
        return Err(c.err_line(ErrorKind::Syntax, "no :root section"));
    }
    if bones.is_empty() {
        return Err(c.err_line(ErrorKind::Syntax, "no bones in :bonedata"));
    }
    if !hierarchy_done {
        return Err(c.err_line(ErrorKind::Syntax, "no :hierarchy section"));
    }
    if let Some(b) = bones.iter().zip(&parent_set).find(|(_, &s)| !s).map(|(b, _)| b) {
        return Err(MotionError::at(
            ErrorKind::Syntax,
            b.line,
            0,
            format!("bone \"{}\" is not in :hierarchy", b.name),
        ));
    }
    // Topological order from the root (breadth-first keeps siblings in file order).
    let mut order: Vec<usize> = Vec::with_capacity(bones.len());
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); bones.len()];
    let mut top: Vec<usize> = Vec::new();
    for (i, b) in bones.iter().enumerate() {
        match b.parent {
            None => top.push(i),
            Some(p) => {
                if let Some(v) = children.get_mut(p) {
                    v.push(i);
                }
            }
        }
    }
    let mut queue = std::collections::VecDeque::from(top);
    while let Some(b) = queue.pop_front() {
        order.push(b);
        if let Some(ch) = children.get(b) {
            queue.extend(ch.iter().copied());
        }
    }
    if order.len() != bones.len() {
        let mut reached = vec![false; bones.len()];
        for &o in &order {
            reached[o] = true;
        }
        let b = bones
            .iter()
            .zip(&reached)
            .find(|(_, &r)| !r)
            .map(|(b, _)| b.name.clone())
            .unwrap_or_default();
        return Err(c.err_line(
            ErrorKind::Syntax,
            format!("bone \"{b}\" is not connected to the root (cycle in :hierarchy)"),
        ));
    }
    // A skeleton whose bones all have no extent puts every joint on the
    // root: no feature means anything.
    if let Some(first) = bones.first() {
        if bones.iter().all(|b| b.length == 0.0 || b.direction == [0.0; 3]) {
            return Err(MotionError::at(
                ErrorKind::BadNumber,
                first.line,
                0,
                format!(
                    "every bone ({}) has direction 0 0 0 or length 0: the skeleton has no extent",
                    bones.len()
                ),
            ));
        }
    }
    Ok(AsfSkeleton {
        length_unit,
        degrees,
        root,
        bones,
        order,
    })
}

/// The rate in an HDM05-style file name `…_<take>_<rate>.amc`
/// (`HDM_bd_depositFloorR_001_120.amc` → 120): the stem must have at least
/// three `_`-separated parts, the last two all digits, the rate without a
/// leading zero and between 1 and 10000. CMU names (`02_01.amc`) do not
/// match.
pub fn rate_from_file_name(name: &str) -> Option<f64> {
    let file = name.rsplit(['/', '\\']).next()?;
    let lower = file.to_ascii_lowercase();
    let stem = lower.strip_suffix(".amc")?;
    let parts: Vec<&str> = stem.split('_').collect();
    if parts.len() < 3 {
        return None;
    }
    let rate = parts[parts.len() - 1];
    let take = parts[parts.len() - 2];
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit());
    if !digits(rate) || !digits(take) || rate.starts_with('0') || rate.len() > 5 {
        return None;
    }
    let r: f64 = rate.parse().ok()?;
    (1.0..=10000.0).contains(&r).then_some(r)
}

/// Parses an AMC motion for `skel`.
pub fn parse_amc(skel: &AsfSkeleton, bytes: &[u8]) -> Result<AmcMotion, MotionError> {
    let channels = skel.channel_count();
    let first = skel.bone_first_channels();
    let len_scale = skel.length_scale();
    // Slot 0 is the root, slot i + 1 bone i.
    let mut slots: Vec<(String, usize, usize)> = Vec::with_capacity(skel.bones.len() + 1);
    slots.push(("root".into(), 0, skel.root.order.len()));
    for (i, b) in skel.bones.iter().enumerate() {
        slots.push((
            b.name.to_ascii_lowercase(),
            first.get(i).copied().unwrap_or(0),
            b.dofs.len(),
        ));
    }
    let by_name: HashMap<&str, usize> = slots.iter().enumerate().map(|(i, s)| (s.0.as_str(), i)).collect();
    // Per-channel conversion: translations to rig units, angles to radians.
    let mut conv = vec![1.0f64; channels];
    let mut c = Cursor::new(bytes);
    let mut degrees = skel.degrees;
    let mut samples_per_second = None;
    // Header.
    loop {
        c.skip_ws();
        let at = c.clone();
        let tok = c.token();
        if tok.first() == Some(&b'#') {
            c.next_line();
            continue;
        }
        if tok.first() == Some(&b':') {
            let kw = tok.to_ascii_uppercase();
            match kw.as_slice() {
                b":DEGREES" => degrees = true,
                b":RADIANS" => degrees = false,
                b":SAMPLES-PER-SECOND" => {
                    let vat = {
                        let mut x = c.clone();
                        x.skip_blanks();
                        x
                    };
                    let v = c.number("the samples per second")?;
                    if !(v > 0.0 && v <= MAX_FRAME_RATE) {
                        return Err(vat.err(
                            ErrorKind::BadNumber,
                            format!("samples per second {v} must be positive and at most {MAX_FRAME_RATE}"),
                        ));
                    }
                    samples_per_second = Some(v);
                }
                _ => {}
            }
            c.next_line();
            continue;
        }
        // Not a header line: rewind to it.
        c = at;
        break;
    }
    let angle = if degrees { std::f64::consts::PI / 180.0 } else { 1.0 };
    for (k, d) in skel.root.order.iter().enumerate() {
        if let Some(s) = conv.get_mut(k) {
            *s = match d {
                Dof::Translation(_) => len_scale,
                Dof::Rotation(_) => angle,
            };
        }
    }
    for s in conv.iter_mut().skip(skel.root.order.len()) {
        *s = angle;
    }
    let remaining = bytes.len().saturating_sub(c.pos);
    let mut values: Vec<f64> = super::try_vec((remaining / 8).min(MAX_VALUES), "the frame values")?;
    let mut frames = 0usize;
    let mut row = vec![0.0f64; channels];
    // Which slots the first frame listed, and the stamp of the last frame
    // each slot was seen in.
    let mut expected: Vec<bool> = vec![false; slots.len()];
    let mut expected_count = 0usize;
    let mut seen_in: Vec<usize> = vec![usize::MAX; slots.len()];
    let mut listed = 0usize;
    let mut frame_number: Option<u64> = None;
    let mut frame_line = 0usize;
    // The order of bone lines in the previous frame, to skip hashing.
    let mut prev_order: Vec<usize> = Vec::new();
    let mut line_in_frame = 0usize;
    let finish_frame = |frames: &mut usize,
                        values: &mut Vec<f64>,
                        row: &[f64],
                        listed: usize,
                        expected: &[bool],
                        expected_count: usize,
                        seen_in: &[usize],
                        frame_line: usize,
                        frame_no: u64|
     -> Result<(), MotionError> {
        if *frames == 0 {
            // The first frame sets which bones every frame lists: all those
            // the ASF gives dofs (a file cut inside its first frame lists
            // fewer).
            let missing: Vec<&str> = slots
                .iter()
                .enumerate()
                .filter(|(i, s)| s.2 > 0 && !expected[*i])
                .map(|(_, s)| s.0.as_str())
                .collect();
            if !missing.is_empty() {
                return Err(MotionError::at(
                    ErrorKind::Truncated,
                    frame_line,
                    0,
                    format!(
                        "frame {frame_no} does not list bone{} {} (the ASF gives {} dofs; is the file cut short?)",
                        if missing.len() == 1 { "" } else { "s" },
                        missing.join(", "),
                        if missing.len() == 1 { "it" } else { "them" },
                    ),
                ));
            }
        }
        if *frames > 0 && listed != expected_count {
            let missing: Vec<&str> = slots
                .iter()
                .enumerate()
                .filter(|(i, _)| expected[*i] && seen_in[*i] != *frames)
                .map(|(_, s)| s.0.as_str())
                .collect();
            return Err(MotionError::at(
                ErrorKind::Truncated,
                frame_line,
                0,
                format!(
                    "frame {frame_no} does not list bone{} {} (the first frame does)",
                    if missing.len() == 1 { "" } else { "s" },
                    missing.join(", ")
                ),
            ));
        }
        if values.len() + row.len() > MAX_VALUES {
            return Err(MotionError::at(
                ErrorKind::TooLarge,
                frame_line,
                0,
                format!("more than {MAX_VALUES} values"),
            ));
        }
        if values.capacity() - values.len() < row.len() {
            // Doubling, capped at MAX_VALUES.
            let more = row.len().max(values.len()).min(MAX_VALUES - values.len());
            super::try_reserve(values, more, "the frame values")?;
        }
        values.extend_from_slice(row);
        *frames += 1;
        if (*frames).is_multiple_of(super::INTERRUPT_EVERY) {
            super::check_interrupts();
        }
        Ok(())
    };
    loop {
        c.skip_ws();
        if c.at_end() {
            break;
        }
        let at = c.clone();
        let tok = c.token();
        if tok.first() == Some(&b'#') {
            c.next_line();
            continue;
        }
        if tok.first().is_some_and(u8::is_ascii_digit) {
            // A frame number.
            let n = parse_uint(tok).ok_or_else(|| {
                at.err(
                    ErrorKind::Syntax,
                    format!("expected a frame number or a bone name, found \"{}\"", show(tok)),
                )
            })?;
            end_of_line(&mut c, "the frame number")?;
            if let Some(prev) = frame_number {
                finish_frame(
                    &mut frames,
                    &mut values,
                    &row,
                    listed,
                    &expected,
                    expected_count,
                    &seen_in,
                    frame_line,
                    prev,
                )?;
                if n != prev + 1 {
                    return Err(at.err(
                        ErrorKind::Syntax,
                        format!("frame number {n} follows frame {prev} (expected {})", prev + 1),
                    ));
                }
            } else if frames == 0 && listed > 0 {
                return Err(at.err(ErrorKind::Syntax, "bone lines before the first frame number"));
            }
            if frames >= MAX_FRAMES {
                return Err(at.err(ErrorKind::TooLarge, format!("more than {MAX_FRAMES} frames")));
            }
            frame_number = Some(n);
            frame_line = at.line;
            listed = 0;
            line_in_frame = 0;
            continue;
        }
        if frame_number.is_none() {
            return Err(at.err(
                ErrorKind::Syntax,
                format!("expected a frame number, found \"{}\"", show(tok)),
            ));
        }
        // A bone line: predict the bone from the previous frame's order.
        let slot = match prev_order.get(line_in_frame) {
            Some(&s) if slots.get(s).is_some_and(|x| x.0.as_bytes().eq_ignore_ascii_case(tok)) => s,
            _ => {
                let lower = String::from_utf8_lossy(&tok.to_ascii_lowercase()).into_owned();
                *by_name.get(lower.as_str()).ok_or_else(|| {
                    at.err(
                        ErrorKind::UnknownJoint,
                        format!("unknown bone \"{}\" (not in the ASF skeleton)", show(tok)),
                    )
                })?
            }
        };
        if line_in_frame < prev_order.len() {
            prev_order[line_in_frame] = slot;
        } else {
            prev_order.push(slot);
        }
        line_in_frame += 1;
        if seen_in[slot] == frames {
            return Err(at.err(
                ErrorKind::UnknownJoint,
                format!(
                    "bone \"{}\" listed twice in frame {}",
                    show(tok),
                    frame_number.unwrap_or(0)
                ),
            ));
        }
        if frames == 0 {
            expected[slot] = true;
            expected_count += 1;
        } else if !expected[slot] {
            return Err(at.err(
                ErrorKind::UnknownJoint,
                format!("bone \"{}\" is not listed in the first frame", show(tok)),
            ));
        }
        seen_in[slot] = frames;
        listed += 1;
        let (_, ch0, ndof) = slots[slot];
        for k in 0..ndof {
            let v = c
                .number(&format!("value {} of {ndof} for bone {}", k + 1, show(tok)))
                .map_err(|mut e| {
                    if e.kind == ErrorKind::Truncated {
                        e.kind = ErrorKind::ChannelCount;
                        e.message = format!("bone {} has {k} values, expected {ndof} (its dofs)", show(tok));
                    }
                    e
                })?;
            if let (Some(r), Some(s)) = (row.get_mut(ch0 + k), conv.get(ch0 + k)) {
                *r = v * s;
            }
        }
        c.skip_blanks();
        if !c.at_eol() {
            return Err(c.err(
                ErrorKind::ChannelCount,
                format!("bone {} has more than {ndof} values (its dofs)", show(tok)),
            ));
        }
        c.eat_newline();
    }
    match frame_number {
        Some(prev) => finish_frame(
            &mut frames,
            &mut values,
            &row,
            listed,
            &expected,
            expected_count,
            &seen_in,
            frame_line,
            prev,
        )?,
        None => return Err(c.err_line(ErrorKind::NoFrames, "the AMC file has no frames")),
    }
    Ok(AmcMotion {
        frames,
        channels,
        values,
        samples_per_second,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_name_rates() {
        assert_eq!(rate_from_file_name("HDM_bd_depositFloorR_001_120.amc"), Some(120.0));
        assert_eq!(
            rate_from_file_name("x/HDM_bk_sneak2StepsLStart_006_120.AMC"),
            Some(120.0)
        );
        assert_eq!(rate_from_file_name("02_01.amc"), None);
        assert_eq!(rate_from_file_name("a_b_01_0120.amc"), None);
        assert_eq!(rate_from_file_name("walk.amc"), None);
        assert_eq!(rate_from_file_name("HDM_bd_x_001_120.bvh"), None);
    }

    #[test]
    fn axis_matrix_applies_first_listed_first() {
        let d = std::f64::consts::PI / 180.0;
        let m = axis_matrix(&[Axis::X, Axis::Y, Axis::Z], &[10.0, 20.0, 30.0], d);
        let e = euler(&[Axis::Z, Axis::Y, Axis::X], &[30.0 * d, 20.0 * d, 10.0 * d]);
        assert_eq!(m, e);
    }
}
