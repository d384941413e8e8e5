//! Loading: a file's bytes to a [`Clip`] (parse, forward kinematics,
//! mapping onto the canonical joints, Y up), with the caller's
//! [`LoadOptions`] and what the load found ([`ClipInfo`]).

use std::path::Path;

use serde::Serialize;

use crate::canonical::{CanonicalMotion, Vec3};
use crate::kinematics::FkProgram;
use crate::skeleton::{self, Rig, SkeletonMapping, UpAxis};

use super::error::{ErrorKind, MotionError};
use super::{asf, bvh};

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
        Some(r) if !(r.is_finite() && r > 0.0 && r <= super::MAX_FRAME_RATE) => Err(MotionError::new(
            ErrorKind::BadNumber,
            format!(
                "frame rate override {r} is not a positive number of frames per second up to {}",
                super::MAX_FRAME_RATE
            ),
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

/// A joint position whose coordinates are finite and at most
/// [`super::MAX_MAGNITUDE`] in magnitude.
#[inline]
fn sane(p: &Vec3) -> bool {
    p.iter().all(|v| v.abs() <= super::MAX_MAGNITUDE)
}

/// The error for joint `name` of frame `frame` (1-based) out of range.
fn beyond(frame: usize, name: &str) -> MotionError {
    MotionError::new(
        ErrorKind::BadNumber,
        format!(
            "frame {frame}: joint \"{name}\" is beyond {:e} in some coordinate (or not a finite number) \
             after forward kinematics: the file's values are too large",
            super::MAX_MAGNITUDE
        ),
    )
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
    if let Some(k) = first.iter().position(|p| !sane(p)) {
        let name = rig.points.get(k).map(|p| p.name.as_str()).unwrap_or("?");
        return Err(beyond(1, name));
    }
    let mapping = skeleton::resolve(&rig, &first, opts.mapping.as_ref())?;
    notes.extend(mapping.notes.iter().cloned());
    // The up-axis votes and, for a clip that turns out Y up, the
    // handedness score, as the frames are made.
    let mut votes = skeleton::UpVotes::default();
    let mut hand = skeleton::Handedness::default();
    let (mut motion, positions) = if want_rig {
        let mut pos = super::try_vec(frames.saturating_mul(all.len()), "the joint positions")?;
        let mut f = 0usize;
        let mut bad = None;
        program
            .run_with(values, frames, &all, |row| {
                if bad.is_none() {
                    bad = row.iter().position(|p| !sane(p)).map(|k| (f, k));
                }
                pos.extend_from_slice(row);
                f += 1;
                if f.is_multiple_of(super::INTERRUPT_EVERY) {
                    super::check_interrupts();
                }
            })
            .map_err(fk_err)?;
        if let Some((f, k)) = bad {
            return Err(beyond(f + 1, rig.points.get(k).map(|p| p.name.as_str()).unwrap_or("?")));
        }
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
        let mut out = super::try_vec(frames, "the canonical frames")?;
        let mut bad = None;
        program
            .run_with(values, frames, &req, |row| {
                // Made in place (no copy of the frame into the vector).
                out.push([[0.0; 3]; crate::canonical::JOINT_COUNT]);
                if let Some(fr) = out.last_mut() {
                    plan.fill(row, fr);
                    votes.add(fr);
                    hand.add(fr);
                }
                if bad.is_none() {
                    bad = row.iter().position(|p| !sane(p)).map(|k| (out.len(), k));
                }
                if out.len().is_multiple_of(super::INTERRUPT_EVERY) {
                    super::check_interrupts();
                }
            })
            .map_err(fk_err)?;
        if let Some((f, k)) = bad {
            let name = req.get(k).and_then(|&p| rig.points.get(p)).map(|p| p.name.as_str());
            return Err(beyond(f, name.unwrap_or("?")));
        }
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
    let rig_motion = want_rig.then_some(RigMotion {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_time_snapping() {
        assert_eq!(rate_from_frame_time(0.0333333), 30.0);
        assert_eq!(rate_from_frame_time(0.016667), 60.0);
        assert_eq!(rate_from_frame_time(1.0 / 120.0), 120.0);
        let r = rate_from_frame_time(0.034);
        assert!((r - 29.4117647).abs() < 1e-6);
    }
}
