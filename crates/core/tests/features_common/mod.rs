//! Shared helpers of the `features_*` tests that use `../shared/data`:
//! finding the data, reading labels.csv and poses-reference.csv, loading the
//! clips, and transforming canonical motions.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use pgmotion_core::canonical::{CanonicalMotion, Frame, Joint, JOINT_COUNT};
use pgmotion_core::formats::{load_path, LoadOptions};

/// The three data folders.
pub const DATASETS: [&str; 3] = ["bandai-namco-1", "hdm05-train", "cmu-iclone-subset"];

/// `../shared/data` relative to the repository root, when present.
pub fn data_dir() -> Option<PathBuf> {
    let d = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"));
    if d.is_dir() {
        Some(d.to_path_buf())
    } else {
        eprintln!("note: {} not found; skipping the real-data feature tests", d.display());
        None
    }
}

/// A minimal CSV reader (double-quoted fields may hold commas).
pub fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for line in text.lines() {
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        let mut row = Vec::new();
        let mut cur = String::new();
        let mut quoted = false;
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => row.push(std::mem::take(&mut cur)),
                (c, _) => cur.push(c),
            }
        }
        row.push(cur);
        rows.push(row);
    }
    rows
}

/// One clip of a data folder.
pub struct Entry {
    pub file: String,
    pub label: String,
    pub motion: CanonicalMotion,
}

/// Every clip of `folder`'s labels.csv, loaded (panics on a load error: the
/// formats have their own tests, and a clip missing here would hide
/// disagreements).
pub fn load_dataset(folder: &str) -> Option<Vec<Entry>> {
    let dir = data_dir()?.join(folder);
    if !dir.is_dir() {
        eprintln!("note: {} not found; skipping", dir.display());
        return None;
    }
    let text = std::fs::read_to_string(dir.join("labels.csv")).expect("labels.csv");
    let rows = parse_csv(&text);
    let header = &rows[0];
    let col = |n: &str| header.iter().position(|h| h == n);
    let (fi, li, si) = (col("file").expect("file column"), col("label"), col("skeleton"));
    let mut out = Vec::new();
    for r in &rows[1..] {
        let file = r[fi].clone();
        let label = li.and_then(|i| r.get(i)).cloned().unwrap_or_default();
        let skel = si.and_then(|i| r.get(i)).filter(|s| !s.is_empty()).map(|s| dir.join(s));
        let clip = load_path(&dir.join(&file), skel.as_deref(), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{folder}/{file}: {e}"));
        out.push(Entry {
            file,
            label,
            motion: clip.motion,
        });
    }
    Some(out)
}

/// `poses-reference.csv` of a folder: packed poses per file, in frame order.
pub fn reference(folder: &str) -> Option<HashMap<String, Vec<u64>>> {
    let path = data_dir()?.join(folder).join("poses-reference.csv");
    let text = std::fs::read_to_string(&path).ok()?;
    let mut out: HashMap<String, Vec<u64>> = HashMap::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.trim_end_matches('\r').split(',').collect();
        let frame: usize = f[1].parse().expect("frame");
        let v = out.entry(f[0].to_string()).or_default();
        assert_eq!(frame, v.len() + 1, "{}: line {} out of order", path.display(), k + 1);
        v.push(f[2].parse().expect("pose"));
    }
    Some(out)
}

/// Every joint of every frame mapped by `f`.
pub fn map_points(m: &CanonicalMotion, f: impl Fn([f64; 3]) -> [f64; 3]) -> CanonicalMotion {
    CanonicalMotion {
        frame_rate: m.frame_rate,
        frames: m.frames.iter().map(|fr| fr.map(&f)).collect(),
    }
}

/// Rotation by `deg` about the vertical (Y) axis.
pub fn rotate_y(m: &CanonicalMotion, deg: f64) -> CanonicalMotion {
    let (s, c) = deg.to_radians().sin_cos();
    map_points(m, |p| [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]])
}

/// Left↔right mirror: negate X and swap every left joint with its right one.
pub fn mirror(m: &CanonicalMotion) -> CanonicalMotion {
    CanonicalMotion {
        frame_rate: m.frame_rate,
        frames: m
            .frames
            .iter()
            .map(|fr| {
                let mut g: Frame = [[0.0; 3]; JOINT_COUNT];
                for j in Joint::ALL {
                    let q = fr[j.mirror().index()];
                    g[j.index()] = [-q[0], q[1], q[2]];
                }
                g
            })
            .collect(),
    }
}

/// Every `k`-th frame (1, 1+k, 1+2k, …) at `frame_rate / k`.
pub fn downsample(m: &CanonicalMotion, k: usize) -> CanonicalMotion {
    CanonicalMotion {
        frame_rate: m.frame_rate / k as f64,
        frames: m.frames.iter().step_by(k).cloned().collect(),
    }
}

/// `k` times the frame rate by linear interpolation (the original frames
/// are frames 1, 1+k, 1+2k, … of the result).
pub fn upsample(m: &CanonicalMotion, k: usize) -> CanonicalMotion {
    let mut frames = Vec::with_capacity(m.len() * k);
    for t in 0..m.len() {
        let a = &m.frames[t];
        frames.push(*a);
        if let Some(b) = m.frames.get(t + 1) {
            for s in 1..k {
                let w = s as f64 / k as f64;
                let mut f: Frame = [[0.0; 3]; JOINT_COUNT];
                for j in 0..JOINT_COUNT {
                    for c in 0..3 {
                        f[j][c] = (1.0 - w) * a[j][c] + w * b[j][c];
                    }
                }
                frames.push(f);
            }
        }
    }
    CanonicalMotion {
        frame_rate: m.frame_rate * k as f64,
        frames,
    }
}
