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

// ---------------------------------------------------------------------------
// Sources

fn load_sources(data: &Path, smoke: bool, threads: usize) -> Result<(Vec<Source>, String), String> {
    let sets: &[&str] = if smoke {
        &["bandai-namco-1"]
    } else {
        &["bandai-namco-1", "hdm05-train", "cmu-iclone-subset"]
    };
    let mut items: Vec<(String, PathBuf, Option<PathBuf>, Option<String>)> = Vec::new();
    let mut used = Vec::new();
    for ds in sets {
        let dir = data.join(ds);
        let Ok(text) = std::fs::read_to_string(dir.join("labels.csv")) else {
            continue;
        };
        let rows = crate::load::parse_csv(&text);
        let mut n = 0;
        for r in rows.iter().skip(1) {
            if r.is_empty() || r[0].is_empty() {
                continue;
            }
            let label = r.get(1).filter(|s| !s.is_empty()).cloned();
            let skel = r.get(2).filter(|s| !s.is_empty()).map(|s| dir.join(s));
            items.push((format!("{ds}/{}", r[0]), dir.join(&r[0]), skel, label));
            n += 1;
        }
        used.push(format!("{ds} ({n} clips)"));
    }
    if items.is_empty() {
        let cfg = SynthConfig {
            seed: 1,
            per_action: 10,
            actions: Action::ALL.to_vec(),
        };
        let mut fx = FeatureExtractor::new();
        let mut out = Vec::new();
        for s in corpus(&cfg) {
            let clip = load_bvh(s.bvh.as_bytes(), &LoadOptions::default()).map_err(|e| e.to_string())?;
            let poses = fx.poses(&clip.motion);
            out.push(Source {
                dataset: "synthetic".into(),
                key: s.file_name.clone(),
                label: Some(s.label().to_string()),
                motion: clip.motion,
                poses,
            });
        }
        let d = format!(
            "the synthetic corpus (`pgmotion synth --seed 1`, {} clips; no {} on this machine)",
            out.len(),
            data.display()
        );
        return Ok((out, d));
    }
    let next = AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut fx = FeatureExtractor::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((key, path, skel, label)) = items.get(i) else {
                        break;
                    };
                    let opts = LoadOptions {
                        file_name: path.file_name().map(|f| f.to_string_lossy().into_owned()),
                        ..Default::default()
                    };
                    match load_path(path, skel.as_deref(), &opts) {
                        Ok(clip) => {
                            let poses = fx.poses(&clip.motion);
                            let ds = key.split('/').next().unwrap_or("").to_string();
                            results.lock().unwrap().push((
                                i,
                                Source {
                                    dataset: ds,
                                    key: key.clone(),
                                    label: label.clone(),
                                    motion: clip.motion,
                                    poses,
                                },
                            ));
                        }
                        Err(e) => eprintln!("skipping {}: {e}", path.display()),
                    }
                }
            });
        }
    });
    let mut v = results.into_inner().unwrap();
    v.sort_by_key(|x| x.0);
    Ok((
        v.into_iter().map(|x| x.1).collect(),
        format!("{} in {}", used.join(", "), data.display()),
    ))
}

// ---------------------------------------------------------------------------
// Scaled corpus

struct GenClip {
    src: usize,
    poses: Vec<Pose>,
}

/// Clips 0.. until their frames reach `target`: originals, then augmentations.
fn generate(sources: &[Source], target: u64, threads: usize) -> Vec<GenClip> {
    let n = sources.len();
    let mut out: Vec<GenClip> = Vec::new();
    let mut frames = 0u64;
    let chunk = 512usize;
    while frames < target {
        let base = out.len();
        let next = AtomicUsize::new(0);
        let res = std::sync::Mutex::new(Vec::with_capacity(chunk));
        std::thread::scope(|s| {
            for _ in 0..threads {
                s.spawn(|| {
                    let mut fx = FeatureExtractor::new();
                    loop {
                        let j = next.fetch_add(1, Ordering::Relaxed);
                        if j >= chunk {
                            break;
                        }
                        let k = base + j;
                        let src = k % n;
                        let poses = if k < n {
                            sources[src].poses.clone()
                        } else {
                            fx.poses(&apply(&sources[src].motion, &Augment::random(k as u64)))
                        };
                        res.lock().unwrap().push((k, GenClip { src, poses }));
                    }
                });
            }
        });
        let mut v = res.into_inner().unwrap();
        v.sort_by_key(|x| x.0);
        for (_, g) in v {
            if frames >= target {
                break;
            }
            frames += g.poses.len() as u64;
            out.push(g);
        }
        if out.len() % (chunk * 20) == 0 {
            log(&format!("generated {} clips, {frames} frames", out.len()));
        }
    }
    out
}

/// COPYs clips `range` into `table` (id = k + 1), in transactions of about
/// 50,000 frames; returns (seconds in COPY, frames).
fn copy_clips(
    c: &mut postgres::Client,
    table: &str,
    sources: &[Source],
    clips: &[GenClip],
    range: std::ops::Range<usize>,
) -> Result<(f64, u64), String> {
    let mut secs = 0.0;
    let mut frames = 0u64;
    let mut k = range.start;
    while k < range.end {
        let mut buf = String::new();
        let mut f = 0u64;
        while k < range.end && f < 50_000 {
            let g = &clips[k];
            let label = sources[g.src].label.as_deref().unwrap_or("\\N");
            let _ = writeln!(
                buf,
                "{}\t{}\t{}\t{}\t{}",
                k + 1,
                g.src,
                label.replace(['\t', '\n', '\\'], " "),
                g.poses.len(),
                pose_text(&g.poses)
            );
            f += g.poses.len() as u64;
            k += 1;
        }
        let t = Instant::now();
        let mut tx = c.transaction().map_err(|e| db_err("BEGIN", e))?;
        {
            let mut w = tx
                .copy_in(&format!("COPY {table} (id, src, label, frame_count, poses) FROM STDIN"))
                .map_err(|e| db_err("COPY", e))?;
            w.write_all(buf.as_bytes()).map_err(|e| format!("COPY: {e}"))?;
            w.finish().map_err(|e| db_err("COPY", e))?;
        }
        tx.commit().map_err(|e| db_err("COMMIT", e))?;
        secs += t.elapsed().as_secs_f64();
        frames += f;
    }
    Ok((secs, frames))
}

fn create_clip_table(c: &mut postgres::Client, table: &str) -> Result<(), String> {
    exec(c, &format!("DROP TABLE IF EXISTS {table} CASCADE; CREATE TABLE {table} (id bigint PRIMARY KEY, src int, label text, frame_count int, poses pose[])"))?;
    Ok(())
}

// ---------------------------------------------------------------------------
// The inverted file (peer c) and Hamming NN (peer b) in plain SQL

/// Builds `{p}_post (pose, clip_id, cnt)` under a btree, `{p}_df` and
/// `{p}_norm` from `table`; returns seconds and bytes.
fn build_inverted(c: &mut postgres::Client, table: &str, p: &str) -> Result<(f64, i64), String> {
    let t = exec(
        c,
        &format!(
            "DROP TABLE IF EXISTS {p}_post, {p}_df, {p}_norm;
             CREATE TABLE {p}_post AS SELECT u::bigint AS pose, id AS clip_id, count(*)::int AS cnt
               FROM {table}, unnest(poses) u GROUP BY 1, 2;
             CREATE INDEX {p}_post_pose ON {p}_post (pose, clip_id, cnt);
             CREATE TABLE {p}_df AS SELECT pose, count(*)::int AS df FROM {p}_post GROUP BY pose;
             ALTER TABLE {p}_df ADD PRIMARY KEY (pose);
             CREATE TABLE {p}_norm AS SELECT s.clip_id, sum(s.cnt * ln((SELECT count(*) FROM {table})::float8 / d.df)) AS norm
               FROM {p}_post s JOIN {p}_df d USING (pose) GROUP BY 1;
             ALTER TABLE {p}_norm ADD PRIMARY KEY (clip_id);"
        ),
    )? + exec(c, &format!("VACUUM ANALYZE {p}_post, {p}_df, {p}_norm"))?;
    let b: i64 = c
        .query_one(&format!("SELECT pg_total_relation_size('{p}_post') + pg_total_relation_size('{p}_df') + pg_total_relation_size('{p}_norm')"), &[])
        .map_err(|e| db_err("size", e))?
        .get(0);
    Ok((t, b))
}

/// The inverted file's query: IDF-L1 over the flat vocabulary, clips that
/// share a pose with the query, best first.
fn inverted_sql(p: &str, limit: Option<usize>) -> String {
    format!(
        "WITH n AS (SELECT count(*)::float8 AS n FROM {p}_norm),
         q AS (SELECT u::bigint AS pose, count(*)::float8 AS m FROM unnest($1::text::pose[]) u GROUP BY 1),
         qw AS (SELECT q.pose, ln(n.n / d.df) AS lw, q.m * ln(n.n / d.df) AS w FROM q JOIN {p}_df d USING (pose), n),
         qn AS (SELECT pose, lw, w / sum(w) OVER () AS qv FROM qw WHERE w > 0)
         SELECT s.clip_id, 2 - 2 * sum(least(qn.qv, s.cnt * qn.lw / nm.norm)) AS score
         FROM qn JOIN {p}_post s USING (pose) JOIN {p}_norm nm USING (clip_id)
         WHERE nm.norm > 0
         GROUP BY s.clip_id ORDER BY score, s.clip_id {}",
        limit.map(|l| format!("LIMIT {l}")).unwrap_or_default()
    )
}

/// Per-frame Hamming nearest neighbours over `{frames}` (clip_id, pose
/// bit(39)): each distinct query pose finds the frames at the smallest
/// distance and gives its count as votes, split among their clips.
fn hamming_sql(frames: &str, limit: usize) -> String {
    format!(
        "WITH q AS (SELECT u::bit(39) AS b, count(*)::float8 AS m FROM unnest($1::text::pose[]) u GROUP BY 1),
         nn AS (SELECT q.m, c.clip_id, count(*) OVER (PARTITION BY q.b) AS k
                FROM q
                CROSS JOIN LATERAL (SELECT min(bit_count(f.pose # q.b)) AS d FROM {frames} f) md
                CROSS JOIN LATERAL (SELECT DISTINCT f.clip_id FROM {frames} f WHERE bit_count(f.pose # q.b) = md.d) c)
         SELECT clip_id, sum(m / k) AS votes FROM nn GROUP BY clip_id ORDER BY votes DESC, clip_id LIMIT {limit}"
    )
}

// ---------------------------------------------------------------------------
// Quality

fn metrics_of(
    rankings: &[(String, Vec<Option<String>>)],
    labels_count: &HashMap<String, usize>,
) -> (usize, f64, f64, f64) {
    let (mut n, mut rs, mut ap, mut p10) = (0usize, 0.0, 0.0, 0.0);
    for (label, ranked) in rankings {
        let r = labels_count[label] - 1;
        let rel: Vec<bool> = ranked.iter().map(|l| l.as_deref() == Some(label.as_str())).collect();
        if let Some(m) = query_metrics(&rel, r) {
            n += 1;
            rs += m.rank_score;
            ap += m.average_precision;
            p10 += m.p_at_10;
        }
    }
    let d = n.max(1) as f64;
    (n, rs / d, ap / d, p10 / d)
}

fn quality(c: &mut postgres::Client, args: &Args, sources: &[Source], rep: &mut Report) -> Result<(), String> {
    // The SQL paths on the first dataset (bandai, or synthetic).
    let ds = sources[0].dataset.clone();
    let set: Vec<usize> = (0..sources.len()).filter(|&i| sources[i].dataset == ds).collect();
    log(&format!("quality: SQL paths on {ds} ({} clips)", set.len()));
    create_clip_table(c, "q_clips")?;
    let gen: Vec<GenClip> = set
        .iter()
        .map(|&i| GenClip {
            src: i,
            poses: sources[i].poses.clone(),
        })
        .collect();
    copy_clips(c, "q_clips", sources, &gen, 0..gen.len())?;
    exec(
        c,
        "CREATE INDEX q_idx ON q_clips USING vocabtree (poses); ANALYZE q_clips",
    )?;
    let mut count: HashMap<String, usize> = HashMap::new();
    for s in &gen {
        if let Some(l) = &sources[s.src].label {
            *count.entry(l.clone()).or_default() += 1;
        }
    }
    let label_of: HashMap<i64, Option<String>> = (0..gen.len())
        .map(|k| (k as i64 + 1, sources[gen[k].src].label.clone()))
        .collect();
    let queries: Vec<usize> = (0..gen.len())
        .filter(|&k| {
            sources[gen[k].src]
                .label
                .as_ref()
                .map(|l| count[l] >= 5)
                .unwrap_or(false)
        })
        .collect();
    // pgmotion: motion_similar by key, leave-one-out.
    let mut rank_pg = Vec::new();
    let t = Instant::now();
    for &k in &queries {
        let id = k as i64 + 1;
        let rows = c
            .query(
                "SELECT clip_id FROM motion_similar($1::bigint, 'q_idx'::regclass)",
                &[&id],
            )
            .map_err(|e| db_err("motion_similar", e))?;
        let ranked: Vec<Option<String>> = rows
            .iter()
            .map(|r| r.get::<_, i64>(0))
            .filter(|&x| x != id)
            .map(|x| label_of[&x].clone())
            .collect();
        rank_pg.push((sources[gen[k].src].label.clone().unwrap(), ranked));
    }
    let ms = 1000.0 * t.elapsed().as_secs_f64() / queries.len().max(1) as f64;
    let (n, rs, ap, p10) = metrics_of(&rank_pg, &count);
    rep.quality.push(Quality {
        method: "pgmotion (vocabtree index, motion_similar)".into(),
        dataset: ds.clone(),
        path: "SQL".into(),
        queries: n,
        rank_score: rs,
        map: ap,
        p_at_10: p10,
        ms_per_query: ms,
    });
    // Exhaustive motion_score: the same scores by construction; check the top 10 of a few.
    let mut same = 0;
    let checks = queries.len().min(5);
    for &k in queries.iter().take(checks) {
        let id = k as i64 + 1;
        let a: Vec<f64> = c
            .query(
                "SELECT score FROM motion_similar($1::bigint, 'q_idx'::regclass) LIMIT 10",
                &[&id],
            )
            .map_err(|e| db_err("motion_similar", e))?
            .iter()
            .map(|r| r.get(0))
            .collect();
        let b: Vec<f64> = c
            .query("SELECT motion_score('q_idx'::regclass, (SELECT poses FROM q_clips WHERE id = $1), poses) s FROM q_clips ORDER BY s, id LIMIT 10", &[&id])
            .map_err(|e| db_err("motion_score", e))?
            .iter()
            .map(|r| r.get(0))
            .collect();
        if a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9) {
            same += 1;
        }
    }
    rep.notes.push(format!("Exhaustive `ORDER BY motion_score(...)` gave the same top-10 scores as `motion_similar` (to 1e-9; clips with equal scores may swap) on {same} of {checks} {ds} queries checked: it is the oracle of the same score, so its quality is pgmotion's."));
    // Inverted file.
    let (bt, _) = build_inverted(c, "q_clips", "q")?;
    let mut rank_inv = Vec::new();
    let t = Instant::now();
    let all_ids: Vec<i64> = (1..=gen.len() as i64).collect();
    for &k in &queries {
        let id = k as i64 + 1;
        let text = pose_text(&gen[k].poses);
        let rows = c
            .query(&inverted_sql("q", None), &[&text])
            .map_err(|e| db_err("inverted file", e))?;
        let mut seen: HashSet<i64> = HashSet::new();
        let mut ranked: Vec<Option<String>> = Vec::new();
        for r in &rows {
            let x: i64 = r.get(0);
            seen.insert(x);
            if x != id {
                ranked.push(label_of[&x].clone());
            }
        }
        for &x in &all_ids {
            if !seen.contains(&x) && x != id {
                ranked.push(label_of[&x].clone());
            }
        }
        rank_inv.push((sources[gen[k].src].label.clone().unwrap(), ranked));
    }
    let ms = 1000.0 * t.elapsed().as_secs_f64() / queries.len().max(1) as f64;
    let (n, rs, ap, p10) = metrics_of(&rank_inv, &count);
    rep.quality.push(Quality {
        method: "exact-pose inverted file (postings + btree)".into(),
        dataset: ds.clone(),
        path: "SQL".into(),
        queries: n,
        rank_score: rs,
        map: ap,
        p_at_10: p10,
        ms_per_query: ms,
    });
    rep.notes
        .push(format!("The SQL inverted file over {ds} built in {bt:.2} s."));
    write_all(args, rep)?;
    // In memory, per labelled dataset.
    let mut dsets: Vec<String> = sources.iter().map(|s| s.dataset.clone()).collect();
    dsets.dedup();
    for d in dsets {
        let clips: Vec<EvalClip> = sources
            .iter()
            .filter(|s| s.dataset == d && s.label.is_some())
            .map(|s| EvalClip {
                key: s.key.clone(),
                label: s.label.clone().unwrap(),
                poses: s.poses.clone(),
            })
            .collect();
        for (m, name) in [
            (Method::Tree, "vocabulary tree (core, in memory)"),
            (Method::Flat, "flat vocabulary (core, in memory)"),
            (Method::NearestNeighbour, "Hamming NN voting (core, in memory)"),
        ] {
            let t = Instant::now();
            let cfg = EvalConfig {
                method: m,
                ..Default::default()
            };
            let r = evaluate(&clips, &cfg);
            let a = &r.query_average;
            log(&format!(
                "eval {d} {name}: {:.1} % rank score in {:.1} s",
                100.0 * a.rank_score,
                t.elapsed().as_secs_f64()
            ));
            rep.quality.push(Quality {
                method: name.into(),
                dataset: d.clone(),
                path: "memory".into(),
                queries: a.queries,
                rank_score: a.rank_score,
                map: a.map,
                p_at_10: a.p_at_10,
                ms_per_query: a.query_ms,
            });
        }
        write_all(args, rep)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Scale

fn scale(
    c: &mut postgres::Client,
    args: &Args,
    sources: &[Source],
    clips: &[GenClip],
    rep: &mut Report,
) -> Result<(), String> {
    create_clip_table(c, "bench_clips")?;
    exec(
        c,
        "DROP TABLE IF EXISTS bench_frames; CREATE TABLE bench_frames (clip_id bigint, pose bit(39))",
    )?;
    // Queries: labelled originals, evenly spaced.
    let labelled: Vec<usize> = (0..sources.len()).filter(|&i| sources[i].label.is_some()).collect();
    let nq = args.queries.min(labelled.len()).max(1);
    let qs: Vec<usize> = (0..nq).map(|j| labelled[j * labelled.len() / nq]).collect();
    let mut cum = Vec::with_capacity(clips.len() + 1);
    cum.push(0u64);
    for g in clips {
        cum.push(cum.last().unwrap() + g.poses.len() as u64);
    }
    let upto = |frames: u64| cum.partition_point(|&x| x < frames).min(clips.len());
    let mut loaded = 0usize;
    let mut framed = 0usize;
    let mut exh_timed_out = false;
    let mut ham_timed_out = false;
    let timeout = args.timeout_s * 1000;
    for &size in &args.sizes {
        let n = upto(size);
        let probe_frames = (size / 100).clamp(20_000, 100_000).min(size / 2);
        let p = upto(size.saturating_sub(probe_frames)).max(loaded);
        let mut r = SizeResult {
            target_frames: size,
            ..Default::default()
        };
        log(&format!("size {size}: COPY clips {loaded}..{p} (no index)"));
        exec(c, "DROP INDEX IF EXISTS bench_idx")?;
        let (s, f) = copy_clips(c, "bench_clips", sources, clips, loaded..p)?;
        r.copy_plain_s = s;
        r.copy_plain_frames = f;
        exec(c, "ANALYZE bench_clips; CHECKPOINT")?;
        log(&format!("size {size}: CREATE INDEX"));
        r.create_index_s = exec(c, "CREATE INDEX bench_idx ON bench_clips USING vocabtree (poses)")?;
        log(&format!(
            "size {size}: CREATE INDEX took {:.1} s; COPY {p}..{n} into the indexed table",
            r.create_index_s
        ));
        let (s, f) = copy_clips(c, "bench_clips", sources, clips, p..n)?;
        r.copy_indexed_s = s;
        r.copy_indexed_frames = f;
        loaded = n;
        r.clips = n;
        r.frames = cum[n];
        // As autovacuum would in production: sets the visibility map, which
        // motion_similar uses to skip heap visits (as index-only scans do).
        exec(c, "VACUUM ANALYZE bench_clips")?;
        r.index_bytes = c
            .query_one("SELECT pg_relation_size('bench_idx')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);
        r.heap_bytes = c
            .query_one("SELECT pg_table_size('bench_clips')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);

        // pgmotion: motion_similar, a fresh session.
        log(&format!("size {size}: motion_similar"));
        let mut s2 = connect(&args.db)?;
        let texts: Vec<String> = qs.iter().map(|&i| pose_text(&sources[i].poses)).collect();
        let sim = "SELECT clip_id FROM motion_similar($1::text::pose[], 'bench_idx'::regclass) LIMIT 11";
        let t = Instant::now();
        s2.query(sim, &[&texts[0]]).map_err(|e| db_err("motion_similar", e))?;
        r.first_query_s = t.elapsed().as_secs_f64();
        for tx in &texts {
            s2.query(sim, &[tx]).map_err(|e| db_err("motion_similar", e))?;
        }
        r.load_before = loadavg();
        let mut lat = Vec::new();
        let mut hits = 0usize;
        let mut tot = 0usize;
        for round in 0..args.rounds.max(1) {
            for (j, tx) in texts.iter().enumerate() {
                let t = Instant::now();
                let rows = s2.query(sim, &[tx]).map_err(|e| db_err("motion_similar", e))?;
                lat.push(t.elapsed().as_secs_f64() * 1000.0);
                if round == 0 {
                    let (h, n) = label_hits(&rows, qs[j], clips, sources);
                    hits += h;
                    tot += n;
                }
            }
        }
        r.load_after = loadavg();
        lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
        r.p50_ms = pct(&lat, 0.50);
        r.p95_ms = pct(&lat, 0.95);
        r.pg_p_at_10 = hits as f64 / tot.max(1) as f64;
        log(&format!(
            "size {size}: p50 {:.2} ms, p95 {:.2} ms, first {:.2} s",
            r.p50_ms, r.p95_ms, r.first_query_s
        ));
        drop(s2);

        // (c) inverted file.
        log(&format!("size {size}: inverted file"));
        let (bt, bb) = build_inverted(c, "bench_clips", "bench")?;
        r.inverted_build_s = bt;
        r.inverted_bytes = bb;
        r.inverted = run_peer(
            &args.db,
            &inverted_sql("bench", Some(11)),
            &qs,
            sources,
            clips,
            timeout,
            1,
        )?;

        // (a) exhaustive motion_score.
        if exh_timed_out {
            r.exhaustive.note = "skipped: timed out at a smaller size".into();
        } else {
            log(&format!("size {size}: exhaustive motion_score"));
            let sql = "SELECT id FROM bench_clips ORDER BY motion_score('bench_idx'::regclass, $1::text::pose[], poses), id LIMIT 11";
            r.exhaustive = run_peer(
                &args.db,
                sql,
                &qs[..args.peer_queries.min(qs.len())],
                sources,
                clips,
                timeout,
                0,
            )?;
            exh_timed_out = r.exhaustive.finished() == 0;
        }
        // (b) Hamming NN.
        log(&format!("size {size}: frames table"));
        r.hamming_fill_s = exec(
            c,
            &format!("INSERT INTO bench_frames SELECT id, unnest(poses)::bit(39) FROM bench_clips WHERE id > {framed}"),
        )? + exec(c, "VACUUM ANALYZE bench_frames")?;
        framed = n;
        r.hamming_bytes = c
            .query_one("SELECT pg_total_relation_size('bench_frames')", &[])
            .map_err(|e| db_err("size", e))?
            .get(0);
        if ham_timed_out {
            r.hamming.note = "skipped: timed out at a smaller size".into();
        } else {
            log(&format!("size {size}: Hamming NN"));
            r.hamming = run_peer(
                &args.db,
                &hamming_sql("bench_frames", 11),
                &qs[..args.peer_queries.min(qs.len())],
                sources,
                clips,
                timeout,
                0,
            )?;
            ham_timed_out = r.hamming.finished() == 0;
        }
        rep.sizes.push(r);
        write_all(args, rep)?;
    }
    Ok(())
}

fn loadavg() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Label agreement in the top 10 of a ranking (query clip id excluded).
fn label_hits(rows: &[postgres::Row], q: usize, clips: &[GenClip], sources: &[Source]) -> (usize, usize) {
    let qid = q as i64 + 1;
    let ql = sources[q].label.as_deref();
    let ids: Vec<i64> = rows
        .iter()
        .map(|r| r.get::<_, i64>(0))
        .filter(|&x| x != qid)
        .take(10)
        .collect();
    let h = ids
        .iter()
        .filter(|&&x| sources[clips[(x - 1) as usize].src].label.as_deref() == ql)
        .count();
    (h, ids.len())
}

/// Runs a peer's query for each of `qs` in a fresh session with a
/// statement_timeout, after `warm` untimed warm-up queries.
fn run_peer(
    url: &str,
    sql: &str,
    qs: &[usize],
    sources: &[Source],
    clips: &[GenClip],
    timeout_ms: u64,
    warm: usize,
) -> Result<PeerRun, String> {
    let mut s = connect(url)?;
    exec(&mut s, &format!("SET statement_timeout = {timeout_ms}"))?;
    let mut out = PeerRun::default();
    for &q in qs.iter().take(warm) {
        let _ = s.query(sql, &[&pose_text(&sources[q].poses)]);
    }
    let (mut hits, mut tot) = (0, 0);
    for &q in qs {
        let text = pose_text(&sources[q].poses);
        let t = Instant::now();
        match s.query(sql, &[&text]) {
            Ok(rows) => {
                out.times_s.push(Some(t.elapsed().as_secs_f64()));
                let (h, n) = label_hits(&rows, q, clips, sources);
                hits += h;
                tot += n;
            }
            Err(e) => {
                out.times_s.push(None);
                out.note = format!(
                    "{} of {} queries stopped: {}",
                    out.times_s.iter().filter(|x| x.is_none()).count(),
                    qs.len(),
                    db_err("", e).trim_start_matches(": ")
                );
            }
        }
    }
    if tot > 0 {
        out.p_at_10 = Some(hits as f64 / tot as f64);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// Report

/// Least-squares slope of log y against log x.
fn slope(pts: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|a| a.0).sum::<f64>() / n;
    let my = p.iter().map(|a| a.1).sum::<f64>() / n;
    let sxy: f64 = p.iter().map(|a| (a.0 - mx) * (a.1 - my)).sum();
    let sxx: f64 = p.iter().map(|a| (a.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

fn fmt_s(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(x) if x < 1.0 => format!("{:.1} ms", 1000.0 * x),
        Some(x) => format!("{x:.2} s"),
    }
}

fn fmt_ratio(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 && a / b >= 10.0 => format!("{:.0}×", a / b),
        (Some(a), Some(b)) if b > 0.0 => format!("{:.2}×", a / b),
        _ => "—".into(),
    }
}

fn peer_cell(p: &PeerRun) -> String {
    if p.times_s.is_empty() {
        return p.note.clone();
    }
    format!("{} ({}/{} finished)", fmt_s(p.median()), p.finished(), p.times_s.len())
}

fn write_all(args: &Args, rep: &Report) -> Result<(), String> {
    let out = &args.out;
    let json = serde_json::to_string_pretty(rep).map_err(|e| e.to_string())?;
    std::fs::write(out.join("results.json"), json).map_err(|e| e.to_string())?;
    let plots = plots(out, rep).err();
    let mut m = String::new();
    let _ = writeln!(m, "# pgmotion benchmarks\n");
    let _ = writeln!(m, "Written by `{}` (`pgmotion bench-sql`, crates/cli/src/bench_sql.rs). Every number below was measured in this one run on this one machine, except the thesis's published figures, which are quoted.{}\n", args.command, if args.smoke { " **Smoke mode: tiny scale, numbers not meaningful.**" } else { "" });
    let _ = writeln!(m, "## Machine and PostgreSQL\n\n| | |\n|---|---|");
    for (k, v) in &rep.machine {
        let _ = writeln!(m, "| {k} | {v} |");
    }
    for (k, v) in &rep.settings {
        let _ = writeln!(m, "| `{k}` | {v} |");
    }
    if let Some(n) = &args.cluster_note {
        let _ = writeln!(m, "\n{n}");
    }
    let _ = writeln!(
        m,
        "\nSource clips: {}. The machine is shared with other work; timings are wall-clock.\n",
        rep.sources
    );

    let _ = writeln!(
        m,
        "## Retrieval quality (leave-one-out, labels with ≥ 5 clips, mean over queries)\n"
    );
    let _ = writeln!(m, "| method | dataset | path | queries | rank-weighted score | mAP | P@10 | ms / query |\n|---|---|---|---:|---:|---:|---:|---:|");
    for q in &rep.quality {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.2} |",
            q.method,
            q.dataset,
            q.path,
            q.queries,
            100.0 * q.rank_score,
            100.0 * q.map,
            100.0 * q.p_at_10,
            q.ms_per_query
        );
    }
    let _ = writeln!(m, "\nSQL rows: every labelled clip queries the index of its dataset through SQL (`motion_similar(id, index)`; the inverted file's query below), its own clip removed from the ranking and from R; clips sharing no pose with the query rank last, by id. Memory rows: `pgmotion_core::eval` with its defaults (the same as `pgmotion eval --format json`, `query_average`), ms / query there is in-process.");
    for n in &rep.notes {
        let _ = writeln!(m, "\n{n}");
    }

    if !rep.sizes.is_empty() {
        let _ = writeln!(m, "\n## Scale\n");
        let _ = writeln!(m, "Data: clip k is source clip k for the first {} clips, then source k mod {} augmented by `Augment::random(k)` (crates/core/src/augment.rs: rotation about the vertical, mirroring half the time, time warp 0.8–1.25× with a smooth wobble, smooth per-joint noise of 1–3 % of body size) before its poses are computed: {} clips generated in {:.1} s. Queries: {} labelled source clips, evenly spaced, sent as pose[] literals. \"P@10 (labels)\" at scale: the share of a query's top 10 (its own clip excluded) whose source has the query's label; at the largest size each source has about {} augmented takes in the table, and a query's own takes fill its top 10, so this measures that augmented takes are found, not discrimination between actions (the quality table above measures that). At each size the clips are COPYed (the last ones into the indexed table), then `VACUUM ANALYZE bench_clips` runs, as autovacuum would, before anything is timed.\n", rep.n_sources, rep.n_sources, rep.generated_clips, rep.generate_s, args.queries, rep.generated_clips / rep.n_sources.max(1));
        let _ = writeln!(m, "### pgmotion\n\n| frames | clips | CREATE INDEX | COPY, no index (frames/s) | COPY into indexed table (frames/s) | index size | bytes / 1,000 frames | heap bytes / 1,000 frames | first query, new session | motion_similar p50 | p95 | load average (1 min) before / after | P@10 (labels) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let _ = writeln!(
                m,
                "| {} | {} | {:.2} s | {:.0} | {:.0} ({} frames) | {:.1} MB | {:.0} | {:.0} | {} | {:.2} ms | {:.2} ms | {:.2} / {:.2} | {:.1} % |",
                r.frames,
                r.clips,
                r.create_index_s,
                r.copy_plain_frames as f64 / r.copy_plain_s.max(1e-9),
                r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9),
                r.copy_indexed_frames,
                r.index_bytes as f64 / 1e6,
                r.index_bytes as f64 / (r.frames as f64 / 1000.0),
                r.heap_bytes as f64 / (r.frames as f64 / 1000.0),
                fmt_s(Some(r.first_query_s)),
                r.p50_ms,
                r.p95_ms,
                r.load_before,
                r.load_after,
                100.0 * r.pg_p_at_10
            );
        }
        let pts = |f: &dyn Fn(&SizeResult) -> f64| -> String {
            slope(&rep.sizes.iter().map(|r| (r.frames as f64, f(r))).collect::<Vec<_>>())
                .map(|s| format!("{s:.2}"))
                .unwrap_or("—".into())
        };
        let _ = writeln!(
            m,
            "\nGrowth (least-squares slope of log y on log frames; 1 = linear): CREATE INDEX {}, index bytes {}, motion_similar p50 {}, p95 {}, first query {}, COPY into indexed table (s per frame) {}.\n",
            pts(&|r| r.create_index_s),
            pts(&|r| r.index_bytes as f64),
            pts(&|r| r.p50_ms),
            pts(&|r| r.p95_ms),
            pts(&|r| r.first_query_s),
            pts(&|r| r.copy_indexed_s / r.copy_indexed_frames.max(1) as f64),
        );
        let _ = writeln!(m, "### Peers, same data, same queries\n\n| frames | pgmotion p50 | (a) exhaustive `ORDER BY motion_score` | (b) Hamming NN, plain SQL | (c) inverted file, plain SQL (p50) | (c) build | (c) bytes / 1,000 frames | (b) frames table bytes / 1,000 frames | P@10 labels: (a) / (b) / (c) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let p = |x: &PeerRun| x.p_at_10.map(|v| format!("{:.0} %", 100.0 * v)).unwrap_or("—".into());
            let _ = writeln!(
                m,
                "| {} | {:.2} ms | {} | {} | {} | {:.1} s | {:.0} | {:.0} | {} / {} / {} |",
                r.frames,
                r.p50_ms,
                peer_cell(&r.exhaustive),
                peer_cell(&r.hamming),
                peer_cell(&r.inverted),
                r.inverted_build_s,
                r.inverted_bytes as f64 / (r.frames as f64 / 1000.0),
                r.hamming_bytes as f64 / (r.frames as f64 / 1000.0),
                p(&r.exhaustive),
                p(&r.hamming),
                p(&r.inverted)
            );
        }
        let _ = writeln!(m, "\nPeer timings are medians over the queries that finished (each under `statement_timeout = {} s`; a peer that finished none at a size is skipped at larger ones). (a) and (b) run the first {} queries, (c) all {} (after one warm-up).", args.timeout_s, args.peer_queries, args.queries);
        for r in &rep.sizes {
            for (name, p) in [("(a)", &r.exhaustive), ("(b)", &r.hamming), ("(c)", &r.inverted)] {
                if !p.note.is_empty() {
                    let _ = writeln!(m, "- {} frames, {name}: {}", r.frames, p.note);
                }
            }
        }
        let _ = writeln!(m, "\n### Ratios (peer ÷ pgmotion, same run)\n\n| frames | (a) exhaustive latency ÷ p50 | (b) Hamming NN ÷ p50 | (c) inverted file ÷ p50 | thesis 5 s ÷ p50 | COPY indexed ÷ thesis 60 frames/s | thesis 8 KB ÷ bytes per 1,000 frames |\n|---:|---:|---:|---:|---:|---:|---:|");
        for r in &rep.sizes {
            let p50 = Some(r.p50_ms / 1000.0);
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {:.0}× | {:.1}× |",
                r.frames,
                fmt_ratio(r.exhaustive.median(), p50),
                fmt_ratio(r.hamming.median(), p50),
                fmt_ratio(r.inverted.median(), p50),
                fmt_ratio(Some(5.0), p50),
                r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9) / 60.0,
                8192.0 / (r.index_bytes as f64 / (r.frames as f64 / 1000.0))
            );
        }
        let _ = writeln!(m, "\n(d) The founding thesis (Rogers, MIT 2007) published 5–12 s per query on 10,000–50,000 frames, 60 frames/s insert and 8 KB of index per 1,000 frames, on its own hardware; those are quoted, not measured here, and the ratios against them are across machines and decades.");
    }
    let _ = writeln!(m, "\n## Plots\n");
    match plots {
        None => {
            for f in ["latency.png", "build.png", "size.png", "insert.png"] {
                let _ = writeln!(m, "![{f}]({f})");
            }
        }
        Some(e) => {
            let _ = writeln!(m, "(plots failed: {e})");
        }
    }
    let _ = writeln!(m, "\n## Reproduce\n\n```sh\n{}\n```\n\n`bench/run.sh` builds the CLI, starts the private cluster `bench` (port 54350, loopback, settings above) and runs `pgmotion bench-sql --db … --sizes …`; `results.json` holds every number of this page.", args.command);
    std::fs::write(out.join("RESULTS.md"), m).map_err(|e| e.to_string())?;
    Ok(())
}

type Series = (String, RGBColor, Vec<(f64, f64)>);

fn plot(path: &Path, title: &str, ylabel: &str, series: &[Series], logy: bool) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.2.iter().copied())
        .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (x0, x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (y0, y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut ch = ChartBuilder::on(&root);
    ch.caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80);
    let xr = ((x0 / 2.0)..(x1 * 2.0)).log_scale();
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc("frames indexed")
                .y_desc(ylabel)
                .draw()
                .map_err(|x| e(&x))?;
            for (name, col, s) in series {
                let s: Vec<(f64, f64)> = s
                    .iter()
                    .copied()
                    .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
                    .collect();
                if s.is_empty() {
                    continue;
                }
                let col = *col;
                chart
                    .draw_series(LineSeries::new(s.clone(), col.stroke_width(2)))
                    .map_err(|x| e(&x))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
                chart
                    .draw_series(s.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(|x| e(&x))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|x| e(&x))?;
        }};
    }
    if logy {
        draw!(ch
            .build_cartesian_2d(xr, ((y0 / 3.0)..(y1 * 3.0)).log_scale())
            .map_err(|x| e(&x))?);
    } else {
        draw!(ch.build_cartesian_2d(xr, 0.0..(y1 * 1.15)).map_err(|x| e(&x))?);
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

fn plots(out: &Path, rep: &Report) -> Result<(), String> {
    if rep.sizes.is_empty() {
        return Ok(());
    }
    plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
        .map_err(|_| "cannot load the built-in font".to_string())?;
    let f = |g: &dyn Fn(&SizeResult) -> Option<f64>| -> Vec<(f64, f64)> {
        rep.sizes
            .iter()
            .filter_map(|r| g(r).map(|y| (r.frames as f64, y)))
            .collect()
    };
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let green = RGBColor(44, 160, 44);
    let red = RGBColor(214, 39, 40);
    let purple = RGBColor(148, 103, 189);
    let grey = RGBColor(127, 127, 127);
    plot(
        &out.join("latency.png"),
        "Query latency (log-log)",
        "ms per query",
        &[
            ("pgmotion motion_similar p50".into(), blue, f(&|r| Some(r.p50_ms))),
            ("pgmotion p95".into(), RGBColor(120, 170, 220), f(&|r| Some(r.p95_ms))),
            (
                "(a) exhaustive motion_score".into(),
                orange,
                f(&|r| r.exhaustive.median().map(|s| s * 1000.0)),
            ),
            (
                "(b) Hamming NN (SQL)".into(),
                green,
                f(&|r| r.hamming.median().map(|s| s * 1000.0)),
            ),
            (
                "(c) inverted file (SQL)".into(),
                red,
                f(&|r| r.inverted.median().map(|s| s * 1000.0)),
            ),
            (
                "(d) thesis, published".into(),
                grey,
                vec![(10_000.0, 5000.0), (50_000.0, 12_000.0)],
            ),
        ],
        true,
    )?;
    plot(
        &out.join("build.png"),
        "Index build time (log-log)",
        "seconds",
        &[
            ("pgmotion CREATE INDEX".into(), blue, f(&|r| Some(r.create_index_s))),
            (
                "(c) inverted file tables + btree".into(),
                red,
                f(&|r| Some(r.inverted_build_s)),
            ),
        ],
        true,
    )?;
    plot(
        &out.join("size.png"),
        "Index bytes per 1,000 frames",
        "bytes / 1,000 frames",
        &[
            (
                "pgmotion vocabtree index".into(),
                blue,
                f(&|r| Some(r.index_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "(c) inverted file (postings, btree, df, norms)".into(),
                red,
                f(&|r| Some(r.inverted_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "(b) frames table, bit(39)".into(),
                green,
                f(&|r| Some(r.hamming_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            (
                "heap (pose[] column)".into(),
                purple,
                f(&|r| Some(r.heap_bytes as f64 / (r.frames as f64 / 1000.0))),
            ),
            ("(d) thesis, 8 KB".into(), grey, f(&|_| Some(8192.0))),
        ],
        true,
    )?;
    plot(
        &out.join("insert.png"),
        "COPY throughput (log-log)",
        "frames per second",
        &[
            (
                "COPY into the vocabtree-indexed table".into(),
                blue,
                f(&|r| Some(r.copy_indexed_frames as f64 / r.copy_indexed_s.max(1e-9))),
            ),
            (
                "COPY, no index".into(),
                purple,
                f(&|r| Some(r.copy_plain_frames as f64 / r.copy_plain_s.max(1e-9))),
            ),
            ("(d) thesis, 60 frames/s".into(), grey, f(&|_| Some(60.0))),
        ],
        true,
    )?;
    Ok(())
}
