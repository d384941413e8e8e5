//! `pgmotion bench ingest`: parse + kinematics + features throughput on the
//! Bandai Namco BVH files (`<data>/bandai-namco-1`), one thread.
//!
//! Every file is read into memory first; the timed part starts from the
//! bytes. Three stages are timed separately, each over whole passes of all
//! files (the median of the passes is reported, after one warm-up pass):
//!
//! * **parse**: `formats::bvh::parse` (text → channel values);
//! * **load**: `formats::load_bvh` (parse + forward kinematics + skeleton
//!   mapping + up-axis detection → canonical motion);
//! * **end to end**: `load_bvh` then `FeatureExtractor::poses_into` (one
//!   `pose` per frame), the work of ingesting a clip.
//!
//! Frames per second are per core: the benchmark is single-threaded, and
//! the CPU time of the thread (`CLOCK_THREAD_CPUTIME_ID`) is
//! reported beside the wall time so that a busy machine shows up as
//! wall > CPU rather than as a slower result.

use std::path::{Path, PathBuf};
use std::time::Instant;

use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{bvh, load_bvh, LoadOptions};
use pgmotion_core::Pose;

/// This thread's CPU seconds, when the kernel tells:
/// `clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, which counts the running slice
/// to the nanosecond (`/proc/thread-self/schedstat`, used before, advances
/// only at scheduler ticks on some kernels, 4 ms steps here).
pub(crate) fn cpu_s() -> Option<f64> {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec for the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as f64 + ts.tv_nsec as f64 / 1e9)
}

/// The BVH files of a folder, recursively, sorted.
fn bvh_files(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.is_dir() {
            bvh_files(&p, out)?;
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh")) {
            out.push(p);
        }
    }
    out.sort();
    Ok(())
}

struct Stage {
    name: &'static str,
    frames: usize,
    wall: Vec<f64>,
    cpu: Vec<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Runs `pass` (one pass over all files, returning the frames done) once to
/// warm up and then `passes` times.
fn stage(name: &'static str, passes: usize, mut pass: impl FnMut() -> Result<usize, String>) -> Result<Stage, String> {
    let frames = pass()?;
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    for _ in 0..passes {
        let c0 = cpu_s();
        let t = Instant::now();
        let n = pass()?;
        let w = t.elapsed().as_secs_f64();
        let c = match (c0, cpu_s()) {
            (Some(a), Some(b)) => b - a,
            _ => w,
        };
        if n != frames {
            return Err(format!("{name}: {n} frames, expected {frames}"));
        }
        wall.push(w);
        cpu.push(c);
    }
    Ok(Stage {
        name,
        frames,
        wall,
        cpu,
    })
}

/// Runs the ingestion benchmark with the shared `pgmotion bench` arguments
/// (`data`: the folder holding `bandai-namco-1`; `format`: `table` or `json`).
pub fn run(args: &crate::bench::Args) -> Result<(), String> {
    let dir = args.data.join("bandai-namco-1");
    let mut paths = Vec::new();
    bvh_files(&dir, &mut paths).map_err(|e| format!("{}: {e}", dir.display()))?;
    if paths.is_empty() {
        return Err(format!("no .bvh files under {}", dir.display()));
    }
    let files: Vec<Vec<u8>> = paths
        .iter()
        .map(|p| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display())))
        .collect::<Result<_, _>>()?;
    let bytes: usize = files.iter().map(Vec::len).sum();
    let passes = 5;
    let opts = LoadOptions::default();
    let mut ex = FeatureExtractor::new();
    let mut poses: Vec<Pose> = Vec::new();
    let mut checksum = 0u64;
    let stages = vec![
        stage("parse", passes, || {
            let mut n = 0;
            for f in &files {
                n += bvh::parse(f).map_err(|e| e.to_string())?.frames;
            }
            Ok(n)
        })?,
        stage("load (parse + FK + mapping)", passes, || {
            let mut n = 0;
            for f in &files {
                n += load_bvh(f, &opts).map_err(|e| e.to_string())?.info.frames;
            }
            Ok(n)
        })?,
        stage("end to end (load + features)", passes, || {
            let mut n = 0;
            for f in &files {
                let clip = load_bvh(f, &opts).map_err(|e| e.to_string())?;
                poses.clear();
                ex.poses_into(&clip.motion, &mut poses);
                checksum = poses.iter().fold(checksum, |a, p| a.rotate_left(1) ^ p.bits());
                n += poses.len();
            }
            Ok(n)
        })?,
    ];
    let machine = machine();
    if args.format == "json" {
        let v: Vec<serde_json::Value> = stages
            .iter()
            .map(|s| {
                serde_json::json!({
                    "stage": s.name,
                    "frames": s.frames,
                    "passes": s.wall.len(),
                    "median_wall_s": median(&s.wall),
                    "median_cpu_s": median(&s.cpu),
                    "frames_per_s_wall": s.frames as f64 / median(&s.wall),
                    "frames_per_cpu_s": s.frames as f64 / median(&s.cpu),
                })
            })
            .collect();
        let out = serde_json::json!({
            "benchmark": "ingest",
            "data": dir.display().to_string(),
            "files": files.len(),
            "bytes": bytes,
            "machine": machine,
            "threads": 1,
            "stages": v,
        });
        println!("{}", serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?);
    } else {
        println!(
            "Ingestion, one thread: {} Bandai Namco BVH files ({:.1} MB, {} frames) from memory, {passes} passes after a warm-up, medians.",
            files.len(),
            bytes as f64 / 1e6,
            stages[0].frames
        );
        println!("Machine: {machine}\n");
        println!("| stage | frames/s (wall) | frames per CPU-second | MB/s (CPU) | wall s/pass | CPU s/pass |");
        println!("|---|---:|---:|---:|---:|---:|");
        for s in &stages {
            let (w, c) = (median(&s.wall), median(&s.cpu));
            println!(
                "| {} | {:.0} | {:.0} | {:.0} | {w:.3} | {c:.3} |",
                s.name,
                s.frames as f64 / w,
                s.frames as f64 / c,
                bytes as f64 / 1e6 / c
            );
        }
        println!("\n(pose checksum {checksum:#x})");
    }
    Ok(())
}

/// CPU model and core count, from /proc/cpuinfo.
fn machine() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!(
        "{model}, {cores} logical cores available, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}
