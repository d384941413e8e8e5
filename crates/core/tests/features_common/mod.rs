//! Shared helpers of the `features_*` tests that use `../shared/data`:
//! finding the data, loading the clips of its labels.csv (read by
//! `pgmotion_core::dataset`, as is poses-reference.csv), and transforming canonical motions.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use pgmotion_core::canonical::{CanonicalMotion, Frame, Joint, JOINT_COUNT};
use pgmotion_core::dataset::Dataset;

/// The three data folders.
#[allow(unused_imports)]
pub use pgmotion_core::dataset::SHARED_DATASETS as DATASETS;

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
    let Some(ds) = Dataset::open(&dir) else {
        eprintln!("note: {} not found; skipping", dir.display());
        return None;
    };
    let mut out = Vec::new();
    for r in ds.labels().expect("labels.csv") {
        let clip = ds.load_clip(&r).unwrap_or_else(|e| panic!("{folder}/{}: {e}", r.file));
        out.push(Entry {
            label: r.label_or_empty().to_string(),
            file: r.file,
            motion: clip.motion,
        });
    }
    Some(out)
}

/// `poses-reference.csv` of a folder: packed poses per file, in frame order.
pub fn reference(folder: &str) -> Option<HashMap<String, Vec<u64>>> {
    let ds = Dataset::open(&data_dir()?.join(folder))?;
    let by_file = ds.reference_poses()?.expect("poses-reference.csv");
    Some(
        by_file
            .into_iter()
            .map(|(f, poses)| (f, poses.iter().map(|p| p.bits()).collect()))
            .collect(),
    )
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
