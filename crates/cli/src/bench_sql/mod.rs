//! `pgmotion bench-sql`: the SQL benchmark suite behind `bench/run.sh`.
//!
//! ```text
//! pgmotion bench-sql --db "host=… dbname=…" [--data ../shared/data]
//!                    [--sizes 100000,1000000,10000000] [--out bench/results] [--smoke]
//! ```
//!
//! 1. **Sources**: the labelled clips of `--data` (bandai-namco-1,
//!    hdm05-train, cmu-iclone-subset; only bandai with `--smoke`), parsed to
//!    canonical motion; the synthetic corpus when there are none.
//! 2. **Quality** on the labelled sets: pgmotion's SQL path (a vocabtree
//!    index over bandai's clips, every query through `motion_similar`,
//!    leave-one-out), the exact-pose inverted file in plain SQL on the same
//!    table, and the core's in-memory evaluation (tree, flat, Hamming NN)
//!    of every labelled dataset.
//! 3. **Scale**: clip k of the scaled corpus is source k (k < sources), else
//!    source k mod sources augmented by `Augment::random(k)`
//!    (`pgmotion_core::augment`: yaw, mirroring, time warp, smooth per-joint
//!    noise) before its poses are computed — on every core. For each size
//!    the table `bench_clips` grows by COPY to the size (index dropped),
//!    `CREATE INDEX … USING vocabtree` is timed, a last 1 % is COPYed into
//!    the indexed table (insert throughput), and the queries run: pgmotion's
//!    `motion_similar` (warm p50/p95) and the peers (exhaustive
//!    `motion_score` scan, per-frame Hamming NN over bit(39), the
//!    (pose, clip, count) postings table under a btree). Peers run few
//!    queries under a statement_timeout; what timed out is reported so.
//! 4. `RESULTS.md`, `results.json` and PNG plots in `--out`, rewritten
//!    after every size, so an interrupted run keeps what finished.

//!
//! The code follows those steps: [`sources`] (1), [`quality`] (2, with
//! the plain-SQL peers in [`peers`]), [`scaled`] (the scaled corpus and its
//! COPY) and [`scale`] (3), [`report`] (4). This file has the arguments,
//! the report's types, [`run`] and the connection helpers; the section
//! modules take its imports and types with `use super::*`.

mod peers;
mod quality;
mod report;
mod scale;
mod scaled;
mod sources;
mod topk;

use peers::*;
use quality::*;
use report::*;
use scale::*;
use scaled::*;
use sources::*;
use topk::*;

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use pgmotion_core::augment::{apply, Augment};
use pgmotion_core::canonical::CanonicalMotion;
use pgmotion_core::eval::{evaluate, EvalClip, EvalConfig, Method};
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{load_bvh, load_path, LoadOptions};
use pgmotion_core::metrics::query_metrics;
use pgmotion_core::Pose;
use pgmotion_synth::{corpus, Action, SynthConfig};
use plotters::prelude::*;
use serde::Serialize;

/// Arguments of `pgmotion bench-sql`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Connection string of the benchmark database (extension created).
    #[arg(long)]
    pub db: String,
    /// Folder holding the shared data sets.
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Sizes in frames, ascending.
    #[arg(long, value_delimiter = ',', default_value = "100000,1000000,10000000")]
    pub sizes: Vec<u64>,
    /// Output folder (RESULTS.md, results.json, *.png).
    #[arg(long, default_value = "bench/results")]
    pub out: PathBuf,
    /// Queries of motion_similar (and of the inverted file) per size.
    #[arg(long, default_value_t = 20)]
    pub queries: usize,
    /// Timed rounds over the queries (after one warm-up round).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Queries of the slow peers (exhaustive scan, Hamming NN) per size.
    #[arg(long, default_value_t = 3)]
    pub peer_queries: usize,
    /// statement_timeout of each peer query, seconds.
    #[arg(long, default_value_t = 120)]
    pub timeout_s: u64,
    /// Threads generating the data (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Tiny scale (bandai or synthetic only, no in-memory eval of other sets).
    #[arg(long)]
    pub smoke: bool,
    /// The command line to print in RESULTS.md.
    #[arg(long, default_value = "bash bench/run.sh")]
    pub command: String,
    /// Extra lines describing the cluster (settings), for RESULTS.md.
    #[arg(long)]
    pub cluster_note: Option<String>,
}

struct Source {
    dataset: String,
    key: String,
    label: Option<String>,
    motion: CanonicalMotion,
    poses: Vec<Pose>,
}

#[derive(Serialize, Clone, Default, Debug)]
struct Quality {
    method: String,
    dataset: String,
    path: String,
    queries: usize,
    rank_score: f64,
    map: f64,
    p_at_10: f64,
    ms_per_query: f64,
}

#[derive(Serialize, Clone, Default, Debug)]
struct PeerRun {
    /// Per query: seconds, or None when it timed out / failed.
    times_s: Vec<Option<f64>>,
    /// Label agreement of the top 10 (query's own clip excluded) over finished queries.
    p_at_10: Option<f64>,
    note: String,
}

impl PeerRun {
    fn median(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.times_s.iter().flatten().copied().collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        Some(v[v.len() / 2])
    }
    fn finished(&self) -> usize {
        self.times_s.iter().flatten().count()
    }
}

#[derive(Serialize, Clone, Default, Debug)]
struct SizeResult {
    target_frames: u64,
    frames: u64,
    clips: usize,
    copy_plain_frames: u64,
    copy_plain_s: f64,
    create_index_s: f64,
    copy_indexed_frames: u64,
    copy_indexed_s: f64,
    index_bytes: i64,
    heap_bytes: i64,
    first_query_s: f64,
    p50_ms: f64,
    p95_ms: f64,
    pg_p_at_10: f64,
    /// /proc/loadavg (1-minute) before and after the motion_similar rounds.
    load_before: f64,
    load_after: f64,
    exhaustive: PeerRun,
    hamming: PeerRun,
    hamming_fill_s: f64,
    hamming_bytes: i64,
    inverted: PeerRun,
    inverted_build_s: f64,
    inverted_bytes: i64,
    /// The best 20: k => 20, the ordering operator, first search, memory, throughput.
    topk: TopK,
}

#[derive(Serialize, Default)]
struct Report {
    machine: Vec<(String, String)>,
    settings: Vec<(String, String)>,
    sources: String,
    n_sources: usize,
    quality: Vec<Quality>,
    sizes: Vec<SizeResult>,
    generated_clips: usize,
    generate_s: f64,
    notes: Vec<String>,
}

fn db_err(what: &str, e: postgres::Error) -> String {
    match e.as_db_error() {
        Some(d) => format!("{what}: {}", d.message()),
        None => format!("{what}: {e}"),
    }
}

fn connect(url: &str) -> Result<postgres::Client, String> {
    postgres::Client::connect(url, postgres::NoTls).map_err(|e| db_err("connecting", e))
}

fn exec(c: &mut postgres::Client, sql: &str) -> Result<f64, String> {
    let t = Instant::now();
    c.batch_execute(sql)
        .map_err(|e| db_err(&sql.chars().take(80).collect::<String>(), e))?;
    Ok(t.elapsed().as_secs_f64())
}

fn log(msg: &str) {
    eprintln!("[bench-sql {}] {msg}", chrono_now());
}

fn chrono_now() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!("{:02}:{:02}:{:02}", (s / 3600) % 24, (s / 60) % 60, s % 60)
}

fn pose_text(poses: &[Pose]) -> String {
    crate::load::pose_array_text(poses)
}

/// Runs `pgmotion bench-sql`.
pub fn run(args: Args) -> Result<(), String> {
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut rep = Report {
        machine: machine(),
        ..Default::default()
    };
    let mut c = connect(&args.db)?;
    for s in [
        "server_version",
        "shared_buffers",
        "work_mem",
        "maintenance_work_mem",
        "max_wal_size",
        "checkpoint_timeout",
        "synchronous_commit",
        "fsync",
        "wal_level",
        "jit",
        "max_parallel_workers_per_gather",
        "effective_cache_size",
    ] {
        let v: String = c
            .query_one(&format!("SHOW {s}"), &[])
            .map_err(|e| db_err("SHOW", e))?
            .get(0);
        rep.settings.push((s.to_string(), v));
    }

    let so_before = so_stamp();
    rep.machine.push(("pgmotion.so".into(), so_before.clone()));
    // 1. Sources.
    let t = Instant::now();
    let (sources, desc) = load_sources(&args.data, args.smoke, threads)?;
    rep.sources = desc;
    rep.n_sources = sources.len();
    log(&format!(
        "{} source clips ({} frames) in {:.1} s",
        sources.len(),
        sources.iter().map(|s| s.poses.len()).sum::<usize>(),
        t.elapsed().as_secs_f64()
    ));

    // 2. Quality.
    quality(&mut c, &args, &sources, &mut rep)?;
    write_all(&args, &rep)?;

    // 3. Scale.
    let max = *args.sizes.iter().max().ok_or("no --sizes")?;
    let t = Instant::now();
    let clips = generate(&sources, max, threads);
    rep.generate_s = t.elapsed().as_secs_f64();
    rep.generated_clips = clips.len();
    log(&format!(
        "generated {} clips ({} frames) in {:.1} s on {threads} threads",
        clips.len(),
        clips.iter().map(|c| c.poses.len() as u64).sum::<u64>(),
        rep.generate_s
    ));
    scale(&mut c, &args, &sources, &clips, &mut rep)?;
    let so_after = so_stamp();
    if so_after != so_before {
        rep.notes.push(format!("**Warning: the installed extension changed during the run** ({so_before} → {so_after}); numbers after that point may mix versions."));
        write_all(&args, &rep)?;
    }
    log("done");
    Ok(())
}

/// Size and modification time of the installed pgmotion.so.
fn so_stamp() -> String {
    let dir = std::process::Command::new("pg_config")
        .arg("--pkglibdir")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "/usr/lib/postgresql/15/lib".into());
    let p = match std::env::var_os("PGMOTION_SO") {
        Some(p) => PathBuf::from(p),
        None => Path::new(&dir).join("pgmotion.so"),
    };
    match std::fs::metadata(&p) {
        Ok(m) => {
            let t = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map(|d| d.as_secs())
                .unwrap_or(0);
            format!("{} ({} bytes, modified at Unix time {t})", p.display(), m.len())
        }
        Err(e) => format!("{}: {e}", p.display()),
    }
}

fn machine() -> Vec<(String, String)> {
    let cpu = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpu
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("?")
        .trim()
        .to_string();
    let cores = cpu.lines().filter(|l| l.starts_with("processor")).count();
    let mem = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let kb: f64 = mem
        .lines()
        .find(|l| l.starts_with("MemTotal"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .unwrap_or_default()
        .trim()
        .to_string();
    vec![
        ("CPU".into(), model),
        ("logical cores".into(), cores.to_string()),
        ("RAM".into(), format!("{:.1} GiB", kb / 1024.0 / 1024.0)),
        ("kernel".into(), kernel),
    ]
}
