//! Motion file formats: BVH and ASF/AMC, read into a [`CanonicalMotion`].
//!
//! [`load_bvh`], [`load_asf_amc`] and [`load_path`] parse a file, run
//! forward kinematics ([`crate::kinematics`]), map the rig onto the 22
//! canonical joints ([`crate::skeleton`]) and bring the result to Y up. The
//! `*_with_rig` variants also return the world positions of every rig point
//! ([`RigMotion`]), for drawing stick figures. The parsers themselves are
//! [`bvh::parse`], [`asf::parse_asf`] and [`asf::parse_amc`].
//!
//! All readers work on bytes (files need not be UTF-8), never panic on any
//! input and report malformed input as a [`MotionError`] that names the
//! line (and column where useful) and what was expected. Sizes are capped
//! ([`MAX_POINTS`], [`MAX_FRAMES`], [`MAX_VALUES`]) so that a hostile file
//! cannot make a backend allocate without bound.
//!
//! Frame rate (`features.md` §0, `reference-poses.md`): the caller's
//! [`LoadOptions::frame_rate`] if given; BVH: 1/`Frame Time`, snapped to the
//! nearest integer when within 0.1 %; AMC: `:SAMPLES-PER-SECOND` if the file
//! says it, else an HDM05-style `_NNN.amc` file-name suffix, else 120 Hz.

pub mod asf;
pub mod bvh;

use std::fmt;
use std::path::Path;

use serde::Serialize;

use crate::canonical::{CanonicalMotion, Vec3};
use crate::kinematics::FkProgram;
use crate::skeleton::{self, Rig, SkeletonMapping, UpAxis};

/// Most rig points (joints, End Sites, bones) a file may declare.
pub const MAX_POINTS: usize = 4096;
/// Most frames a clip may have (over 2 hours at 120 Hz).
pub const MAX_FRAMES: usize = 1_000_000;
/// Most values (frames × channels) a clip may have: 512 MiB of `f64`.
pub const MAX_VALUES: usize = 64 * 1024 * 1024;
/// Deepest nesting of a hierarchy.
pub const MAX_DEPTH: usize = 256;

/// What went wrong, broadly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ErrorKind {
    /// A keyword, brace or token other than the one expected.
    Syntax,
    /// The file ended early (fewer frames or values than declared).
    Truncated,
    /// A frame row with the wrong number of values.
    ChannelCount,
    /// A value that is not a finite number.
    BadNumber,
    /// A joint or bone name that the skeleton does not have, or a duplicate.
    UnknownJoint,
    /// A clip without frames.
    NoFrames,
    /// More joints, channels, frames or nesting than the caps allow.
    TooLarge,
    /// Something the reader does not support (e.g. ASF translation dofs).
    Unsupported,
    /// The rig could not be mapped onto the canonical joints.
    Mapping,
    /// The file could not be read.
    Io,
}

/// A load failure, naming the position in the file and what was expected.
///
/// Display form: `file:line:column: message` (parts omitted when unknown).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MotionError {
    /// The broad category.
    pub kind: ErrorKind,
    /// The file, when known.
    pub file: Option<String>,
    /// 1-based line.
    pub line: Option<usize>,
    /// 1-based byte column.
    pub column: Option<usize>,
    /// What was found and what was expected.
    pub message: String,
}

impl MotionError {
    /// An error without a position.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> MotionError {
        MotionError {
            kind,
            file: None,
            line: None,
            column: None,
            message: message.into(),
        }
    }

    /// An error at a line and column (0 means unknown).
    pub fn at(kind: ErrorKind, line: usize, column: usize, message: impl Into<String>) -> MotionError {
        MotionError {
            kind,
            file: None,
            line: (line > 0).then_some(line),
            column: (column > 0).then_some(column),
            message: message.into(),
        }
    }

    /// The same error, attributed to `file` (unless it already names one).
    pub fn in_file(mut self, file: impl Into<String>) -> MotionError {
        if self.file.is_none() {
            self.file = Some(file.into());
        }
        self
    }
}

impl fmt::Display for MotionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut sep = false;
        if let Some(file) = &self.file {
            write!(f, "{file}")?;
            sep = true;
        }
        if let Some(line) = self.line {
            write!(f, "{}line {line}", if sep { ":" } else { "" })?;
            if let Some(col) = self.column {
                write!(f, ", column {col}")?;
            }
            sep = true;
        }
        if sep {
            write!(f, ": ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for MotionError {}

/// Caller choices for a load.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Frame rate override (frames per second), taking precedence over the file.
    pub frame_rate: Option<f64>,
    /// A user mapping of canonical joints to rig joints.
    pub mapping: Option<SkeletonMapping>,
    /// The file's name, for hints such as HDM05's `_120.amc` and for errors.
    pub file_name: Option<String>,
}

/// What a load found, for reports and the `load` command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClipInfo {
    /// Number of frames.
    pub frames: usize,
    /// Frames per second actually used.
    pub frame_rate: f64,
    /// The rig's joint names (BVH joints, ASF `root` and bones), in file order.
    pub joints_found: Vec<String>,
    /// The rule set used: `"bandai"`, `"hdm05-asf"`, `"iclone-cc-base"`,
    /// `"generic-bvh"`, `"mixamo"` or `"user"`.
    pub mapping: String,
    /// (canonical joint, rig joint or `"synthesised"` or `"midpoint(a, b)"`).
    pub mapped: Vec<(String, String)>,
    /// The file's up axis (`'Y'` or `'Z'`, rarely `'X'`); the motion is
    /// converted to Y up.
    pub up_axis: char,
    /// `"bvh"` or `"asf/amc"`.
    pub format: &'static str,
    /// Length unit of the positions when known (`"cm"`), else `None`.
    pub units: Option<String>,
    /// Anything else worth telling (conversions applied, and so on).
    pub notes: Vec<String>,
}

/// A loaded clip: canonical motion plus what was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    /// Motion on the 22 canonical joints, Y up.
    pub motion: CanonicalMotion,
    /// What the load found and decided.
    pub info: ClipInfo,
}

/// World positions of every rig point, per frame, in the same (Y-up)
/// coordinates as the clip's canonical motion.
#[derive(Debug, Clone, PartialEq)]
pub struct RigMotion {
    /// The skeleton (names, parents, End Site flags, rest offsets).
    pub rig: Rig,
    /// Frames per second.
    pub frame_rate: f64,
    /// Number of frames.
    pub frames: usize,
    /// `frames × rig.points.len()` positions, frame-major.
    pub positions: Vec<Vec3>,
}

impl RigMotion {
    /// The positions of all rig points in frame `t` (empty past the end).
    pub fn frame(&self, t: usize) -> &[Vec3] {
        let w = self.rig.points.len();
        self.positions.get(t * w..(t + 1) * w).unwrap_or(&[])
    }
}

/// Reads a BVH file into canonical motion.
pub fn load_bvh(bytes: &[u8], opts: &LoadOptions) -> Result<Clip, MotionError> {
    load_bvh_inner(bytes, opts, false).map(|(c, _)| c)
}

/// [`load_bvh`], also returning the world positions of all rig points.
pub fn load_bvh_with_rig(bytes: &[u8], opts: &LoadOptions) -> Result<(Clip, RigMotion), MotionError> {
    let (c, r) = load_bvh_inner(bytes, opts, true)?;
    match r {
        Some(r) => Ok((c, r)),
        None => Err(internal("rig motion missing")),
    }
}

/// Reads an ASF skeleton and an AMC motion into canonical motion.
pub fn load_asf_amc(asf: &[u8], amc: &[u8], opts: &LoadOptions) -> Result<Clip, MotionError> {
    load_asf_amc_inner(asf, amc, opts, false).map(|(c, _)| c)
}

/// [`load_asf_amc`], also returning the world positions of all rig points.
pub fn load_asf_amc_with_rig(asf: &[u8], amc: &[u8], opts: &LoadOptions) -> Result<(Clip, RigMotion), MotionError> {
    let (c, r) = load_asf_amc_inner(asf, amc, opts, true)?;
    match r {
        Some(r) => Ok((c, r)),
        None => Err(internal("rig motion missing")),
    }
}

/// Reads a `.bvh` or `.amc` file (extension in any case). An AMC needs its
/// ASF `skeleton`. Fills [`LoadOptions::file_name`] from `path` when unset.
pub fn load_path(path: &Path, skeleton: Option<&Path>, opts: &LoadOptions) -> Result<Clip, MotionError> {
    load_path_inner(path, skeleton, opts, false).map(|(c, _)| c)
}

/// [`load_path`], also returning the world positions of all rig points.
pub fn load_path_with_rig(
    path: &Path,
    skeleton: Option<&Path>,
    opts: &LoadOptions,
) -> Result<(Clip, RigMotion), MotionError> {
    let (c, r) = load_path_inner(path, skeleton, opts, true)?;
    match r {
        Some(r) => Ok((c, r)),
        None => Err(internal("rig motion missing")),
    }
}

fn load_path_inner(
    path: &Path,
    skeleton: Option<&Path>,
    opts: &LoadOptions,
    want_rig: bool,
) -> Result<(Clip, Option<RigMotion>), MotionError> {
    let shown = path.display().to_string();
    let read = |p: &Path| {
        std::fs::read(p).map_err(|e| MotionError::new(ErrorKind::Io, format!("cannot read {}: {e}", p.display())))
    };
    let mut opts = opts.clone();
    if opts.file_name.is_none() {
        opts.file_name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "bvh" => {
            let bytes = read(path)?;
            load_bvh_inner(&bytes, &opts, want_rig).map_err(|e| e.in_file(shown))
        }
        "amc" => {
            let skel = skeleton.ok_or_else(|| {
                MotionError::new(ErrorKind::Io, format!("{shown}: an AMC file needs its ASF skeleton"))
            })?;
            let asf_bytes = read(skel)?;
            let amc_bytes = read(path)?;
            let asf_shown = skel.display().to_string();
            let parsed = asf::parse_asf(&asf_bytes).map_err(|e| e.in_file(asf_shown))?;
            load_amc_parsed(parsed, &amc_bytes, &opts, want_rig).map_err(|e| e.in_file(shown))
        }
        _ => Err(MotionError::new(
            ErrorKind::Unsupported,
            format!("{shown}: unknown extension (expected .bvh or .amc)"),
        )),
    }
}

fn internal(what: &str) -> MotionError {
    MotionError::new(ErrorKind::Syntax, format!("internal error: {what}"))
}

/// Checks and returns the caller's frame-rate override.
fn override_rate(opts: &LoadOptions) -> Result<Option<f64>, MotionError> {
    match opts.frame_rate {
        Some(r) if !(r.is_finite() && r > 0.0 && r <= 1.0e6) => Err(MotionError::new(
            ErrorKind::BadNumber,
            format!("frame rate override {r} is not a positive number of frames per second"),
        )),
        other => Ok(other),
    }
}

/// 1/`frame_time`, snapped to the nearest integer when within 0.1 %.
pub fn rate_from_frame_time(frame_time: f64) -> f64 {
    let r = 1.0 / frame_time;
    let n = r.round();
    if n >= 1.0 && (r - n).abs() <= 0.001 * r {
        n
    } else {
        r
    }
}

fn load_bvh_inner(bytes: &[u8], opts: &LoadOptions, want_rig: bool) -> Result<(Clip, Option<RigMotion>), MotionError> {
    let res = (|| {
        let rate_override = override_rate(opts)?;
        let file = bvh::parse(bytes)?;
        let rig = file.rig();
        let program = file.fk_program();
        let rate = rate_override.unwrap_or_else(|| rate_from_frame_time(file.frame_time));
        let units = match skeleton::detect_family(&rig) {
            "bandai" | "iclone-cc-base" => Some("cm".to_string()),
            _ => None,
        };
        finish(
            Prepared {
                joints_found: rig.joint_names(),
                rig,
                program,
                values: &file.values,
                frames: file.frames,
                frame_rate: rate,
                format: "bvh",
                units,
                notes: Vec::new(),
            },
            opts,
            want_rig,
        )
    })();
    res.map_err(|e| match &opts.file_name {
        Some(n) => e.in_file(n.clone()),
        None => e,
    })
}

fn load_asf_amc_inner(
    asf_bytes: &[u8],
    amc: &[u8],
    opts: &LoadOptions,
    want_rig: bool,
) -> Result<(Clip, Option<RigMotion>), MotionError> {
    let parsed = asf::parse_asf(asf_bytes).map_err(|e| e.in_file("ASF"))?;
    load_amc_parsed(parsed, amc, opts, want_rig).map_err(|e| match &opts.file_name {
        Some(n) => e.in_file(n.clone()),
        None => e,
    })
}

fn load_amc_parsed(
    skel: asf::AsfSkeleton,
    amc: &[u8],
    opts: &LoadOptions,
    want_rig: bool,
) -> Result<(Clip, Option<RigMotion>), MotionError> {
    let rate_override = override_rate(opts)?;
    let motion = asf::parse_amc(&skel, amc)?;
    let mut notes = Vec::new();
    let rate = if let Some(r) = rate_override {
        r
    } else if let Some(r) = motion.samples_per_second {
        r
    } else if let Some(r) = opts.file_name.as_deref().and_then(asf::rate_from_file_name) {
        notes.push(format!("frame rate {r} Hz from the file name"));
        r
    } else {
        asf::DEFAULT_AMC_RATE
    };
    let rig = skel.rig();
    let program = skel.fk_program();
    finish(
        Prepared {
            joints_found: rig.joint_names(),
            rig,
            program,
            values: &motion.values,
            frames: motion.frames,
            frame_rate: rate,
            format: "asf/amc",
            units: skel.units_name(),
            notes,
        },
        opts,
        want_rig,
    )
}

struct Prepared<'a> {
    rig: Rig,
    program: FkProgram,
    values: &'a [f64],
    frames: usize,
    frame_rate: f64,
    format: &'static str,
    units: Option<String>,
    joints_found: Vec<String>,
    notes: Vec<String>,
}

/// FK, mapping and up-axis conversion, shared by both formats.
fn finish(p: Prepared<'_>, opts: &LoadOptions, want_rig: bool) -> Result<(Clip, Option<RigMotion>), MotionError> {
    let Prepared {
        rig,
        program,
        values,
        frames,
        frame_rate,
        format,
        units,
        joints_found,
        mut notes,
    } = p;
    if frames == 0 {
        return Err(MotionError::new(ErrorKind::NoFrames, "the clip has no frames"));
    }
    let fk_err = |e: crate::kinematics::FkProgramError| internal(&e.0);
    let all: Vec<usize> = (0..rig.points.len()).collect();
    // Frame 1 of every point, for the distance rules of the mapping.
    let mut first = Vec::with_capacity(all.len());
    program.run(values, 1, &all, &mut first).map_err(fk_err)?;
    let mapping = skeleton::resolve(&rig, &first, opts.mapping.as_ref())?;
    notes.extend(mapping.notes.iter().cloned());
    // The up-axis votes and, for a clip that turns out Y up, the
    // handedness score, as the frames are made.
    let mut votes = skeleton::UpVotes::default();
    let mut hand = skeleton::Handedness::default();
    let (mut motion, positions) = if want_rig {
        let mut pos = Vec::new();
        program.run(values, frames, &all, &mut pos).map_err(fk_err)?;
        let motion = mapping
            .build(&all, &pos, frames, frame_rate)
            .ok_or_else(|| internal("mapping refers to a point FK did not compute"))?;
        for fr in &motion.frames {
            votes.add(fr);
            hand.add(fr);
        }
        (motion, pos)
    } else {
        // Each frame's positions go straight into its canonical frame.
        let req = mapping.required_points();
        let plan = mapping
            .plan(&req)
            .ok_or_else(|| internal("mapping refers to a point FK did not compute"))?;
        let mut out = Vec::with_capacity(frames);
        program
            .run_with(values, frames, &req, |row| {
                // Made in place (no copy of the frame into the vector).
                out.push([[0.0; 3]; crate::canonical::JOINT_COUNT]);
                if let Some(fr) = out.last_mut() {
                    plan.fill(row, fr);
                    votes.add(fr);
                    hand.add(fr);
                }
            })
            .map_err(fk_err)?;
        (
            CanonicalMotion {
                frame_rate,
                frames: out,
            },
            Vec::new(),
        )
    };
    drop(all);
    let up = votes.up();
    let mut positions = positions;
    if up != UpAxis::Y {
        for fr in motion.frames.iter_mut() {
            for p in fr.iter_mut() {
                *p = up.apply(*p);
            }
        }
        if want_rig {
            for p in positions.iter_mut() {
                *p = up.apply(*p);
            }
        }
        notes.push(format!(
            "converted {}{}-up to Y-up",
            if up.sign < 0 { "-" } else { "" },
            up.axis
        ));
    }
    // Of the Y-up frames: recomputed when they were converted.
    let hand = if up == UpAxis::Y {
        hand.score()
    } else {
        skeleton::handedness_score(&motion)
    };
    if hand < -0.5 {
        notes.push(format!(
            "feet point against left × up (mean cosine {hand:.2}): the file may be mirrored (left-handed); left as is"
        ));
    }
    let rig_motion = want_rig.then(|| RigMotion {
        rig,
        frame_rate,
        frames,
        positions,
    });
    let info = ClipInfo {
        frames,
        frame_rate,
        joints_found,
        mapping: mapping.label,
        mapped: mapping.mapped,
        up_axis: up.axis,
        format,
        units,
        notes,
    };
    Ok((Clip { motion, info }, rig_motion))
}

// ---------------------------------------------------------------------------
// Byte-level lexing shared by the readers.

/// A position in a byte buffer with line tracking. Lines end at `\n`, at
/// `\r\n`, or at a lone `\r`.
#[derive(Debug, Clone)]
pub(crate) struct Cursor<'a> {
    pub b: &'a [u8],
    pub pos: usize,
    /// 1-based line of `pos`.
    pub line: usize,
    /// Offset of the first byte of the current line.
    pub line_start: usize,
}

#[inline]
pub(crate) fn is_blank(c: u8) -> bool {
    // Space, tab, vertical tab, form feed: one bit test instead of four
    // compares (the readers skip a blank before every value).
    const BLANKS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c);
    c <= b' ' && (BLANKS >> c) & 1 != 0
}

impl<'a> Cursor<'a> {
    pub fn new(b: &'a [u8]) -> Cursor<'a> {
        // Skip a UTF-8 byte-order mark.
        let pos = if b.starts_with(&[0xef, 0xbb, 0xbf]) { 3 } else { 0 };
        Cursor {
            b,
            pos,
            line: 1,
            line_start: 0,
        }
    }

    /// 1-based byte column of `pos`.
    pub fn col(&self) -> usize {
        self.pos.saturating_sub(self.line_start) + 1
    }

    pub fn at_end(&self) -> bool {
        self.pos >= self.b.len()
    }

    pub fn err(&self, kind: ErrorKind, msg: impl Into<String>) -> MotionError {
        MotionError::at(kind, self.line, self.col(), msg)
    }

    pub fn err_line(&self, kind: ErrorKind, msg: impl Into<String>) -> MotionError {
        MotionError::at(kind, self.line, 0, msg)
    }

    /// If a line break starts at `pos`, its length (1 or 2).
    #[inline]
    pub fn newline_len(&self) -> usize {
        match self.b.get(self.pos) {
            Some(b'\n') => 1,
            Some(b'\r') => {
                if self.b.get(self.pos + 1) == Some(&b'\n') {
                    2
                } else {
                    1
                }
            }
            _ => 0,
        }
    }

    /// Consumes a line break at `pos`, if any.
    #[inline]
    pub fn eat_newline(&mut self) -> bool {
        let n = self.newline_len();
        if n == 0 {
            return false;
        }
        self.pos += n;
        self.line += 1;
        self.line_start = self.pos;
        true
    }

    /// Skips spaces and tabs (not line breaks).
    #[inline]
    pub fn skip_blanks(&mut self) {
        while let Some(&c) = self.b.get(self.pos) {
            if is_blank(c) {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    /// Skips all whitespace including line breaks.
    pub fn skip_ws(&mut self) {
        loop {
            self.skip_blanks();
            if !self.eat_newline() {
                break;
            }
        }
    }

    /// True at a line break or the end (after blanks were skipped).
    #[inline]
    pub fn at_eol(&self) -> bool {
        matches!(self.b.get(self.pos), None | Some(b'\n') | Some(b'\r'))
    }

    /// The next whitespace-delimited token on this line (empty at end of line).
    pub fn token(&mut self) -> &'a [u8] {
        self.skip_blanks();
        let start = self.pos;
        while let Some(&c) = self.b.get(self.pos) {
            if is_blank(c) || c == b'\n' || c == b'\r' {
                break;
            }
            self.pos += 1;
        }
        self.b.get(start..self.pos).unwrap_or(&[])
    }

    /// The rest of the current line, without the line break (not consumed).
    pub fn rest_of_line(&mut self) -> &'a [u8] {
        let start = self.pos;
        while let Some(&c) = self.b.get(self.pos) {
            if c == b'\n' || c == b'\r' {
                break;
            }
            self.pos += 1;
        }
        self.b.get(start..self.pos).unwrap_or(&[])
    }

    /// Skips to just past the next line break (or to the end).
    pub fn next_line(&mut self) {
        self.rest_of_line();
        self.eat_newline();
    }

    /// A finite number at `pos` (after blanks), ending at whitespace or the
    /// end. `what` names it in errors.
    #[inline]
    pub fn number(&mut self, what: &str) -> Result<f64, MotionError> {
        self.skip_blanks();
        match parse_f64(self.b, self.pos) {
            Some((v, end)) if end_of_token(self.b, end) => {
                if !v.is_finite() {
                    return Err(self.err(
                        ErrorKind::BadNumber,
                        format!("{what}: value {} is out of range", show(&self.b[self.pos..end])),
                    ));
                }
                self.pos = end;
                Ok(v)
            }
            _ => {
                let save = self.pos;
                let tok = self.clone().token().to_vec();
                let e = if tok.is_empty() {
                    self.err(
                        ErrorKind::Truncated,
                        format!("expected {what}, found the end of the line"),
                    )
                } else {
                    self.err(
                        ErrorKind::BadNumber,
                        format!("expected {what}, found \"{}\"", show(&tok)),
                    )
                };
                self.pos = save;
                Err(e)
            }
        }
    }

    /// A non-negative integer token at `pos` (after blanks).
    pub fn integer(&mut self, what: &str) -> Result<u64, MotionError> {
        self.skip_blanks();
        let save = self.pos;
        let tok = self.token();
        match parse_uint(tok) {
            Some(v) => Ok(v),
            None => {
                self.pos = save;
                if tok.is_empty() {
                    Err(self.err(
                        ErrorKind::Truncated,
                        format!("expected {what}, found the end of the line"),
                    ))
                } else {
                    Err(self.err(ErrorKind::Syntax, format!("expected {what}, found \"{}\"", show(tok))))
                }
            }
        }
    }
}

/// A token for an error message: lossy UTF-8, at most 40 characters.
pub(crate) fn show(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(tok);
    if s.chars().count() > 40 {
        let t: String = s.chars().take(40).collect();
        format!("{t}…")
    } else {
        s.into_owned()
    }
}

#[inline]
pub(crate) fn end_of_token(b: &[u8], i: usize) -> bool {
    // A blank or a line break (one bit test), or the end.
    const ENDS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c) | (1 << b'\n') | (1 << b'\r');
    match b.get(i) {
        None => true,
        Some(&c) => c <= b' ' && (ENDS >> c) & 1 != 0,
    }
}

/// A plain decimal integer (digits only, no sign), at most 18 digits.
pub(crate) fn parse_uint(tok: &[u8]) -> Option<u64> {
    if tok.is_empty() || tok.len() > 18 || !tok.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(tok.iter().fold(0u64, |a, &d| a * 10 + u64::from(d - b'0')))
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// Parses a decimal floating-point number (`-1.5`, `+2`, `.5`, `3.`,
/// `1e-7`, `6.02E23`) starting at `b[start]`. Returns the value and the
/// index just past it, or `None` when there is no number there. Does not
/// accept `inf`/`nan`. Correctly rounded: a number of at most 19 digits
/// whose digits form an integer m ≤ 2⁵³ and whose decimal exponent e
/// (after moving the point behind the last digit) is within ±22 takes
/// Clinger's exact fast path (m and 10^|e| are exact doubles, so one
/// multiplication or division rounds correctly); all others fall back to
/// the standard library's parser.
#[inline(always)]
pub fn parse_f64(b: &[u8], start: usize) -> Option<(f64, usize)> {
    let n = b.len();
    let mut i = start;
    let neg = match b.get(i) {
        Some(b'-') => {
            i += 1;
            true
        }
        Some(b'+') => {
            i += 1;
            false
        }
        _ => false,
    };
    // Digits, accumulated with wrapping arithmetic: only used when there
    // are at most 19 of them (10^19 − 1 < 2^64).
    let mut mant: u64 = 0;
    let int_start = i;
    while let Some(&c) = b.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mant = mant.wrapping_mul(10).wrapping_add(u64::from(d));
        i += 1;
    }
    let mut digits = i - int_start;
    let mut frac = 0usize;
    if i < n && b[i] == b'.' {
        i += 1;
        let frac_start = i;
        while let Some(&c) = b.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mant = mant.wrapping_mul(10).wrapping_add(u64::from(d));
            i += 1;
        }
        frac = i - frac_start;
        digits += frac;
    }
    if digits == 0 {
        return None;
    }
    let mut exp10: i64 = 0;
    if i < n && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let mut e: i64 = 0;
        let mut edig = false;
        while let Some(&c) = b.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            edig = true;
            if e < 1_000_000 {
                e = e * 10 + i64::from(d);
            }
            i += 1;
        }
        if !edig {
            return None;
        }
        exp10 = if eneg { -e } else { e };
    }
    let e = exp10 - frac as i64;
    if digits <= 19 && mant <= (1u64 << 53) && (-22..=22).contains(&e) {
        let m = mant as f64;
        let v = if e >= 0 {
            m * POW10[e as usize]
        } else {
            m / POW10[(-e) as usize]
        };
        return Some((if neg { -v } else { v }, i));
    }
    if digits <= 19 && mant == 0 {
        return Some((if neg { -0.0 } else { 0.0 }, i));
    }
    let s = std::str::from_utf8(b.get(start..i)?).ok()?;
    let v: f64 = s.parse().ok()?;
    Some((v, i))
}

/// Eight bytes of `b` from `at`, little-endian (zeros past the end).
#[inline(always)]
fn load8(b: &[u8], at: usize) -> u64 {
    match b.get(at..at + 8) {
        Some(c) => {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            u64::from_le_bytes(a)
        }
        None => 0,
    }
}

/// How many of the eight bytes of `x` (first byte lowest) are ASCII
/// digits before the first one that is not (8 when all are).
#[inline(always)]
fn leading_digits(x: u64) -> usize {
    let t = x ^ 0x3030_3030_3030_3030; // digits become 0..=9
                                       // High bit of a byte set when it is above 9 (a carry out of a byte can
                                       // only disturb the bytes after the first such byte).
    let m = (t.wrapping_add(0x7676_7676_7676_7676) | t) & 0x8080_8080_8080_8080;
    (m.trailing_zeros() / 8) as usize
}

/// The bytes of `x` that are not ASCII digits: their high bit set, all
/// other bits clear (exactly, unlike the mask in [`leading_digits`]).
#[inline(always)]
fn non_digits(x: u64) -> u64 {
    let t = x ^ 0x3030_3030_3030_3030; // digits become 0..=9
                                       // (t & 0x7f) + 0x76 reaches 0x80 exactly when t & 0x7f ≥ 10, without a
                                       // carry into the next byte; t ≥ 0x80 has its high bit set anyway.
    (((t & 0x7F7F_7F7F_7F7F_7F7F) + 0x7676_7676_7676_7676) | t) & 0x8080_8080_8080_8080
}

/// The value of the first `n ≤ 8` bytes of `x`, all ASCII digits, with
/// three multiplications.
#[inline(always)]
fn digits_value(x: u64, n: usize) -> u64 {
    let v = x.checked_shl(64 - 8 * n as u32).unwrap_or(0);
    let v = ((v & 0x0F0F_0F0F_0F0F_0F0F).wrapping_mul(2561)) >> 8;
    let v = ((v & 0x00FF_00FF_00FF_00FF).wrapping_mul(6_553_601)) >> 16;
    ((v & 0x0000_FFFF_0000_FFFF).wrapping_mul(42_949_672_960_001)) >> 32
}

/// [`parse_f64`] for the short numbers of motion files: at most 7 integer
/// and 15 fraction digits (19 in all) and an exponent of at most 3 digits,
/// read eight bytes at a time. Returns `None` (the caller then uses
/// [`parse_f64`]) for anything else, including within 32 bytes of the end;
/// when it returns a value, it is [`parse_f64`]'s (the same mantissa and
/// exponent through the same exact step) and so `str::parse`'s, and the
/// same end.
#[inline(always)]
pub(crate) fn parse_short_f64(b: &[u8], i: usize) -> Option<(f64, usize)> {
    let tail = b.get(i..)?;
    short_number(tail, tail.first_chunk::<32>()?, 0).map(|(v, p)| (v, i + p))
}

/// The row reader's [`parse_short_f64`]: the number after at most one
/// space at `b[i]`, which must end at a blank or a line break. Returns the
/// value and the index of that byte, or `None` (the caller then skips the
/// blanks and uses [`parse_f64`], which also finds the errors).
///
/// The end of the token is found first, by a word search for the first
/// byte of at most `b' '`, independently of the digits: the next token's
/// position then does not wait for this one's conversion. The usual
/// numbers (a sign, at most eight digits and a point) are then converted
/// knowing their length; the others go through [`short_number`], which must
/// end at the same place.
#[cfg(test)]
pub(crate) fn parse_short_token(b: &[u8], i: usize) -> Option<(f64, usize)> {
    let tail = b.get(i..)?;
    short_token(tail, tail.first_chunk::<32>()?).map(|(v, e)| (v, i + e))
}

/// [`parse_short_token`] at the start of `tail`, given its first 32 bytes
/// `w`; the end is relative to `tail` and below 16.
#[inline(always)]
pub(crate) fn short_token(tail: &[u8], w: &[u8; 32]) -> Option<(f64, usize)> {
    const ENDS: u64 = (1 << b' ') | (1 << b'\t') | (1 << 0x0b) | (1 << 0x0c) | (1 << b'\n') | (1 << b'\r');
    let at = |k: usize| w[k & 31];
    // The first byte of at most b' ' after w[0] (w[0] is the token's first
    // byte or the space before it): at offset 1..=15, else 16.
    let seps = (u128::from(low_bytes(load8(w, 0))) | u128::from(low_bytes(load8(w, 8))) << 64) & !0xFF;
    // (Bytes 0x80 to 0xa0 count too, see `low_bytes`; the test below then
    // turns them away.)
    let e = (seps.trailing_zeros() / 8) as usize;
    // (Bytes 0x80 to 0xa0 are found too: they are not ENDS, which a byte
    // above b' ' must not be shifted by.)
    let t = at(e);
    if e >= 16 || t > b' ' || (ENDS >> t) & 1 == 0 {
        return None;
    }
    let sp = usize::from(at(0) == b' ');
    let neg = at(sp) == b'-';
    let s = sp + usize::from(neg);
    // e ≥ s: w[s − 1] is a space or a sign, not a byte of at most b' '
    // after w[0].
    let n = e - s;
    let x = load8(w, s);
    // The bytes of x that are not digits; d, the first of them.
    let nd = non_digits(x);
    let d = (nd.trailing_zeros() / 8) as usize;
    // The second of them (8 when there is none).
    let d2 = (nd & nd.wrapping_sub(1)).trailing_zeros() as usize / 8;
    if n.wrapping_sub(2) < 7 && d < n && d2 >= n && (x >> (8 * d)) as u8 == b'.' {
        // n in 2..=8, all in x: a point at d and digits at the other n − 1
        // places. Squeeze the point out: the bytes after it move down by one.
        let below = (1u64 << (8 * d)) - 1;
        let z = (x & below) | ((x >> 8) & !below);
        // Below 10^7 and 10^−(n − 1 − d) with n − 1 − d in 0..=6: exact, as
        // in `parse_f64`.
        let v = digits_value(z, n - 1) as f64 / POW10[(n - 1 - d) & 15];
        return Some((with_sign(v, neg), e));
    }
    if n.wrapping_sub(1) < 8 {
        // n in 1..=8: all in x.
        if d >= n {
            // An integer of at most 8 digits.
            return Some((with_sign(digits_value(x, n) as f64, neg), e));
        }
    } else if n == 9 && d < 8 && at(s + d) == b'.' {
        // Eight digits and a point: the same with the ninth byte.
        let t = u128::from(x) | u128::from(load8(w, s + 8)) << 64;
        let below = (1u128 << (8 * d)) - 1;
        let z = ((t & below) | ((t >> 8) & !below)) as u64;
        if leading_digits(z) == 8 {
            let v = digits_value(z, 8) as f64 / POW10[(8 - d) & 15];
            return Some((with_sign(v, neg), e));
        }
    }
    match short_number(tail, w, sp) {
        Some((v, p)) if p == e => Some((v, e)),
        _ => None,
    }
}

/// The bytes of `x` that are at most `b' '` (blanks, line breaks and other
/// control bytes) and those from 0x80 to 0xa0: their high bit set, all
/// other bits clear.
#[inline(always)]
fn low_bytes(x: u64) -> u64 {
    // (b | 0x80) − 0x21 is at least 0x5f (no borrow from the next byte) and
    // below 0x80 exactly when b & 0x7f < 0x21 and b < 0xa1.
    !((x | 0x8080_8080_8080_8080) - 0x2121_2121_2121_2121) & 0x8080_8080_8080_8080
}

/// The number at `w[s]` (`s` ≤ 1; `w` is the first 32 bytes of `tail`) and
/// the offset in `w` of the byte after it, at most 30: `s` + sign (1) + 7
/// integer digits + point + 15 fraction digits + `e` + exponent sign + 3
/// exponent digits (the exponent digits are loaded from `tail`, zeros past
/// its end).
///
/// The usual case, a number of at most eight digits with a point and no
/// exponent (`-48.0172`), squeezes the point out of the two digit runs,
/// converts all digits with one [`digits_value`] and needs no range checks.
#[inline(always)]
fn short_number(tail: &[u8], w: &[u8; 32], s: usize) -> Option<(f64, usize)> {
    let at = |k: usize| w[k & 31];
    let neg = at(s) == b'-';
    let s = s + usize::from(neg);
    let x = load8(w, s);
    let n1 = leading_digits(x);
    if n1 == 8 {
        return None;
    }
    let mut p = s + n1;
    let mant;
    let mut e: i64;
    if at(p) == b'.' {
        let y = load8(w, p + 1);
        let n2 = leading_digits(y);
        if n2 < 8 && n1 + n2 <= 8 {
            if n1 + n2 == 0 {
                return None;
            }
            // The integer digits, then the fraction digits in the bytes
            // where the point and the integer digits' successors were.
            let int = x & !(u64::MAX << (8 * n1 as u32));
            mant = digits_value(int | (y << (8 * n1 as u32)), n1 + n2);
            p += 1 + n2;
            if at(p) | 0x20 != b'e' {
                // Below 10^8 and e = −n2 in −7..=0: exact, as in `parse_f64`.
                let v = mant as f64 / POW10[n2];
                return Some((with_sign(v, neg), p));
            }
            e = -(n2 as i64);
        } else {
            let (frac, nf) = if n2 < 8 {
                (digits_value(y, n2), n2)
            } else {
                let y2 = load8(w, p + 9);
                let n3 = leading_digits(y2);
                if n3 == 8 {
                    return None;
                }
                (digits_value(y, 8) * POW10_U64[n3] + digits_value(y2, n3), 8 + n3)
            };
            if n1 + nf > 19 {
                return None;
            }
            // Below 10^19 < 2^64.
            mant = digits_value(x, n1) * POW10_U64[nf] + frac;
            e = -(nf as i64);
            p += 1 + nf;
        }
    } else {
        if n1 == 0 {
            return None;
        }
        mant = digits_value(x, n1);
        e = 0;
    }
    if at(p) | 0x20 == b'e' {
        let es = at(p + 1);
        let signed = usize::from(es == b'-' || es == b'+');
        let z = load8(tail, p + 1 + signed);
        let n3 = leading_digits(z);
        if n3 == 0 || n3 > 3 {
            return None;
        }
        let ev = digits_value(z, n3) as i64;
        e += if es == b'-' { -ev } else { ev };
        p += 1 + signed + n3;
    }
    if mant > (1u64 << 53) || !(-22..=22).contains(&e) {
        return None;
    }
    let m = mant as f64;
    let v = if e > 0 {
        m * POW10[e as usize]
    } else {
        m / POW10[(-e) as usize]
    };
    Some((with_sign(v, neg), p))
}

/// `v` (not negative), negated when `neg`: the sign is one bit (and "-0"
/// gives −0.0, as `parse_f64`).
#[inline(always)]
fn with_sign(v: f64, neg: bool) -> f64 {
    f64::from_bits(v.to_bits() | u64::from(neg) << 63)
}

const POW10_U64: [u64; 16] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
    10_000_000_000,
    100_000_000_000,
    1_000_000_000_000,
    10_000_000_000_000,
    100_000_000_000_000,
    1_000_000_000_000_000,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_parser_matches_std() {
        let cases = [
            "0",
            "-0",
            "1",
            "-1.5",
            "+2",
            ".5",
            "3.",
            "1e-7",
            "6.02E23",
            "-5.51765e-07",
            "0.000000",
            "105.214226",
            "1.87007e-05",
            "-176.511",
            "123456789012345678901234",
            "0.1234567890123456789",
            "1e308",
            "1e-320",
            "9007199254740993",
            "4.9e-324",
            "0.0333333",
            "00012.50",
            "1E+2",
        ];
        for c in cases {
            let (v, end) = parse_f64(c.as_bytes(), 0).unwrap();
            assert_eq!(end, c.len(), "{c}");
            let want: f64 = c.parse().unwrap();
            assert_eq!(v.to_bits(), want.to_bits(), "{c}");
        }
        for bad in ["", "-", ".", "e5", "1e", "1e+", "nan", "inf", "+"] {
            assert!(parse_f64(bad.as_bytes(), 0).is_none(), "{bad}");
        }
        // Overflow gives infinity, which readers reject.
        assert!(parse_f64(b"1e999", 0).unwrap().0.is_infinite());
        // Stops at the first non-number byte.
        assert_eq!(parse_f64(b"1.5abc", 0), Some((1.5, 3)));
    }

    #[test]
    fn float_parser_random_round_trip() {
        // Deterministic LCG; values printed the ways mocap writers do.
        let mut s: u64 = 0x1234_5678;
        for _ in 0..20000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = f64::from_bits(s >> 2) % 1000.0;
            let x = if x.is_finite() { x } else { 1.0 };
            for t in [
                format!("{x}"),
                format!("{x:.6}"),
                format!("{x:e}"),
                format!("{:.4e}", x * 1e-9),
            ] {
                let (v, _) = parse_f64(t.as_bytes(), 0).unwrap();
                assert_eq!(v.to_bits(), t.parse::<f64>().unwrap().to_bits(), "{t}");
            }
        }
    }

    #[test]
    fn float_parser_same_with_bytes_after() {
        // Each number alone and followed by more text, in several alignments.
        let mut s: u64 = 0x9e37_79b9;
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "1234567890123456789",
            "12345678.87654321",
            "00000000.00000001",
            "99999999",
            "1e-7",
            "123456789012345678901234",
            "7.5e+300",
            "0.1",
        ]
        .iter()
        .map(|c| c.to_string())
        .collect();
        for _ in 0..5000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = f64::from_bits(s >> 2) % 1.0e6;
            let x = if x.is_finite() { x } else { 2.5 };
            cases.push(format!("{x}"));
            cases.push(format!("{x:.6}"));
            cases.push(format!("{x:e}"));
        }
        for c in &cases {
            let alone = parse_f64(c.as_bytes(), 0);
            let want: f64 = c.parse().unwrap();
            assert_eq!(
                alone.map(|(v, e)| (v.to_bits(), e)),
                Some((want.to_bits(), c.len())),
                "{c}"
            );
            for pad in ["", " ", "a", "\t12 34 56 78 90 12"] {
                for pre in ["", " ", "1 "] {
                    let t = format!("{pre}{c}{pad} 0.0000000 1 2 3");
                    let got = parse_f64(t.as_bytes(), pre.len());
                    assert_eq!(
                        got.map(|(v, e)| (v.to_bits(), e)),
                        Some((want.to_bits(), pre.len() + c.len())),
                        "{t:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn short_parser_agrees_with_the_general_one() {
        // Whenever the eight-bytes-at-a-time parser answers, it gives the
        // general parser's value and end; it answers for the usual forms.
        let mut s: u64 = 0x5151_7e3a;
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "1",
            "-1.5",
            "+2",
            ".5",
            "3.",
            "1e-7",
            "6.02E23",
            "-5.51765e-07",
            "0.000000",
            "105.214226",
            "1.87007e-05",
            "-176.511",
            "1234567",
            "12345678",
            "0.1234567",
            "0.12345678",
            "1e",
            "1e+",
            "1e1234",
            "-",
            ".",
            "e5",
            "1.5.3",
            "1.5x",
            "9.5e-22",
            "9.5e-23",
            "4e22",
            "0.000322201",
            "-0.00012345678",
            "0.123456789012345",
            "1234567.12345678",
            "1.234567890123456",
            "9999999.999999999999",
            "12345678.5",
            "0.1234567890123456",
            "-0.000322201e-3",
            ".12345678",
            ".123456789",
            "-.5",
            "5.",
            "-0.",
            "0.00000000",
            "1234567.1",
            "12.123456e5",
            "12345678",
            "-12345678",
            "1234567.8",
            "-1234567.8",
            "123.45678",
            "-.12345678",
            "12345678.",
            "1.2e",
            "-1.2e+",
            "1-2",
            "1.-2",
            "00000000.0",
            "-0.0000000",
            "9.9999999",
            "99999999",
        ]
        .iter()
        .map(|c| c.to_string())
        .collect();
        for _ in 0..20000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = (f64::from_bits(s >> 2) % 1000.0) * if s & 1 == 0 { 1.0 } else { -1.0 };
            let x = if x.is_finite() { x } else { 1.0 };
            cases.push(format!("{x}"));
            cases.push(format!("{x:.6}"));
            cases.push(format!("{x:.4e}"));
            cases.push(format!("{:.5e}", x * 1e-9));
            cases.push(format!("{}", (x * 1e4).round() / 1e4));
            cases.push(format!("{:.9}", x * 1e-3));
            cases.push(format!("{:.12}", x));
        }
        let mut answered = 0usize;
        for c in &cases {
            for pad in [" ", "\n", "x 1", "e", "."] {
                let t = format!("{c}{pad}{}", " 0".repeat(20));
                if let Some((v, end)) = parse_short_f64(t.as_bytes(), 0) {
                    let want = parse_f64(t.as_bytes(), 0).map(|(w, e)| (w.to_bits(), e));
                    assert_eq!(Some((v.to_bits(), end)), want, "{t:?}");
                    answered += 1;
                }
            }
            let t = format!("{c} {}", " 0".repeat(20));
            let mantissa = c.trim_start_matches('-').split('e').next().unwrap_or("");
            let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
            let exp_ok = c
                .split_once('e')
                .map_or(Some(0), |(_, x)| {
                    if x.trim_start_matches('-').len() <= 3 {
                        x.parse::<i64>().ok()
                    } else {
                        None
                    }
                })
                .is_some_and(|x| (-22..=22).contains(&(x - frac.len() as i64)));
            if c.parse::<f64>().is_ok()
                && int.len() <= 7
                && frac.len() <= 15
                && int.len() + frac.len() <= 15
                && exp_ok
                && !c.starts_with('+')
                && !c.contains('E')
            {
                assert!(parse_short_f64(t.as_bytes(), 0).is_some(), "{c}");
            }
        }
        assert!(answered > 100_000, "{answered}");
        // The row reader's form: after at most one space, ending at a blank
        // or a line break, otherwise nothing.
        for c in &cases {
            for pre in ["", " ", "  ", "\t"] {
                for pad in [" ", "\n", "\r", "\t", "x", "e", ".", "-"] {
                    let t = format!("{pre}{c}{pad}{}", " 0".repeat(20));
                    let short = parse_short_f64(t.as_bytes(), pre.len()).map(|(w, e)| (w.to_bits(), e));
                    let ends = |e: usize| end_of_token(t.as_bytes(), e);
                    match parse_short_token(t.as_bytes(), 0) {
                        Some((v, end)) => {
                            assert!(pre == "" || pre == " ", "{t:?}");
                            assert!(ends(end), "{t:?}");
                            let want = parse_f64(t.as_bytes(), pre.len()).map(|(w, e)| (w.to_bits(), e));
                            assert_eq!(Some((v.to_bits(), end)), want, "{t:?}");
                            if short.is_some() {
                                assert_eq!(short, want, "{t:?}");
                            }
                        }
                        // It answers whenever the eight-bytes-at-a-time
                        // parser does, short of the 16 bytes it looks at.
                        None => assert!(
                            !(pre == "" || pre == " ") || !short.is_some_and(|(_, e)| ends(e) && e < 16),
                            "{t:?}"
                        ),
                    }
                }
            }
        }
        // Every byte after a number: only blanks and line breaks end it.
        for c in ["1.5", "-48.0172", "7", "-5.51765e-07", "0.000322201", " 2.25"] {
            for byte in 0..=255u8 {
                let mut t = c.as_bytes().to_vec();
                t.push(byte);
                t.extend_from_slice(" 0".repeat(20).as_bytes());
                let got = parse_short_token(&t, 0).map(|(v, e)| (v.to_bits(), e));
                let start = usize::from(t[0] == b' ');
                let want = parse_f64(&t, start)
                    .filter(|&(_, e)| end_of_token(&t, e))
                    .map(|(v, e)| (v.to_bits(), e));
                if got.is_some() || end_of_token(&[byte], 0) {
                    assert_eq!(got, want, "{c:?} then byte {byte:#x}");
                }
                if !end_of_token(&[byte], 0) && !byte.is_ascii_alphanumeric() && !b".+-".contains(&byte) {
                    assert_eq!(got, None, "{c:?} then byte {byte:#x}");
                }
            }
        }
        // Not within 32 bytes of the end.
        assert_eq!(parse_short_f64(b"1.5 ", 0), None);
    }

    #[test]
    fn frame_time_snapping() {
        assert_eq!(rate_from_frame_time(0.0333333), 30.0);
        assert_eq!(rate_from_frame_time(0.016667), 60.0);
        assert_eq!(rate_from_frame_time(1.0 / 120.0), 120.0);
        let r = rate_from_frame_time(0.034);
        assert!((r - 29.4117647).abs() < 1e-6);
    }

    #[test]
    fn error_display_names_the_position() {
        let e = MotionError::at(ErrorKind::Syntax, 3, 7, "expected OFFSET").in_file("a.bvh");
        assert_eq!(e.to_string(), "a.bvh:line 3, column 7: expected OFFSET");
        assert_eq!(
            MotionError::new(ErrorKind::NoFrames, "no frames").to_string(),
            "no frames"
        );
    }
}
