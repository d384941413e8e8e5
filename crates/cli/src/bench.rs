//! `pgmotion bench tree`: vocabulary-tree benchmarks (one thread).
//! (`pgmotion bench ingest` is dispatched to [`crate::bench_ingest`].)
//!
//! * **build**: a tree from ≈100,000 build frames: every frame of the shared
//!   reference poses (hdm05-train, bandai-namco-1, cmu-iclone-subset;
//!   103,412 frames) when `--data` has them, else synthetic random walks.
//! * **descent**: frames per second through `VocabTree::descend` over
//!   ≈1,000,000 frames (no caching of repeated poses).
//! * **query**: an in-memory index of ≈1,000,000 frames (the clips copied
//!   ten times, odd copies mirrored left↔right, each copy rotated in time
//!   by a different offset, so that copies are not identical), queried by
//!   every original clip: time from the query's frames to its full ranking,
//!   and to its best 20 by exact pruning (`index::topk`), which must equal
//!   the full ranking's first 20 (the bench fails otherwise).

use pgmotion_core::scoring::{node_counts, FastScorer, MemIndex};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{TreeParams, VocabTree};
use pgmotion_core::Pose;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `pgmotion bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to benchmark: `tree` (this module) or `ingest` (parsing,
    /// kinematics and features: [`crate::bench_ingest`]).
    #[arg(default_value = "tree", value_parser = ["tree", "ingest"])]
    pub what: String,
    /// Folder holding the shared data sets (each with poses-reference.csv).
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Most distinct poses AP clusters at once.
    #[arg(long)]
    pub max_points: Option<usize>,
    /// Copies of the clips in the query index (10 gives ≈1M frames).
    #[arg(long, default_value_t = 10)]
    pub copies: usize,
    /// Output: a markdown table or JSON.
    #[arg(long, default_value = "table", value_parser = ["table", "json"])]
    pub format: String,
}

/// This thread's CPU time in seconds (from /proc/thread-self/schedstat,
/// nanoseconds on CPU), so that timings hold on a shared machine; `None`
/// where that file does not exist.
fn cpu_s() -> Option<f64> {
    let t = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(t.split_whitespace().next()?.parse::<f64>().ok()? / 1e9)
}

/// Wall and CPU seconds of `f`.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let c0 = cpu_s();
    let t = Instant::now();
    let out = f();
    let wall = t.elapsed().as_secs_f64();
    let cpu = match (c0, cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    (out, wall, cpu)
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn load_clips(data: &Path) -> (Vec<Vec<Pose>>, String) {
    let mut clips = Vec::new();
    let mut used = Vec::new();
    for ds in ["hdm05-train", "bandai-namco-1", "cmu-iclone-subset"] {
        let p = data.join(ds).join("poses-reference.csv");
        if let Ok(t) = pgmotion_core::dataset::read_poses_csv(&p) {
            let mut v: Vec<(String, Vec<Pose>)> = t.into_iter().collect();
            v.sort_by(|a, b| a.0.cmp(&b.0));
            clips.extend(v.into_iter().map(|x| x.1));
            used.push(ds);
        }
    }
    if !clips.is_empty() {
        return (clips, format!("reference poses of {}", used.join(", ")));
    }
    // Synthetic: 500 random walks of 200 frames over 24 bits.
    let clips = (0..500u64)
        .map(|c| {
            let mut bits = splitmix(c) & 0xFF_FFFF;
            (0..200u64)
                .map(|f| {
                    let h = splitmix(c * 1_000_003 + f);
                    if h.is_multiple_of(3) {
                        bits ^= 1 << ((h >> 8) % 24);
                    }
                    Pose::from_bits_truncate(bits)
                })
                .collect()
        })
        .collect();
    (clips, "synthetic random walks (500 × 200 frames)".into())
}

/// Runs `pgmotion bench`: dispatches on [`Args::what`].
pub fn run(args: Args) -> Result<(), String> {
    match args.what.as_str() {
        "ingest" => crate::bench_ingest::run(&args),
        _ => run_tree(&args),
    }
}

/// Runs `pgmotion bench tree`.
fn run_tree(args: &Args) -> Result<(), String> {
    let (clips, source) = load_clips(&args.data);
    let frames: usize = clips.iter().map(|c| c.len()).sum();
    let mut params = TreeParams::default();
    if let Some(m) = args.max_points {
        params.ap.max_points = m;
    }
    // Build from every frame (≈100k).
    let pts: Vec<(Pose, u64)> = clips.iter().flatten().map(|&p| (p, 1)).collect();
    let (tree, build_wall, build_s) = timed(|| VocabTree::build(&pts, &params));

    // The ≈1M-frame database.
    let mut db: Vec<Vec<Pose>> = Vec::new();
    for k in 0..args.copies.max(1) {
        for c in &clips {
            let n = c.len().max(1);
            let off = (k * 7919) % n;
            let v: Vec<Pose> = (0..c.len())
                .map(|i| {
                    let p = c[(i + off) % n];
                    if k % 2 == 1 {
                        p.mirrored()
                    } else {
                        p
                    }
                })
                .collect();
            db.push(v);
        }
    }
    let db_frames: usize = db.iter().map(|c| c.len()).sum();

    // Descent throughput.
    let all: Vec<Pose> = db.iter().flatten().copied().collect();
    let (acc, _, descent_s) = timed(|| {
        let mut acc = 0u64;
        for &p in &all {
            acc = acc.wrapping_add(tree.descend(p) as u64);
        }
        acc
    });
    std::hint::black_box(acc);

    // Index and query.
    let t = Instant::now();
    let mut index = MemIndex::new(tree.len());
    for c in &db {
        index.insert(node_counts(&tree, &units(c, false)));
    }
    index.refresh();
    let index_s = t.elapsed().as_secs_f64();
    let live = index.live_clips();
    let mut scorer = FastScorer::new();
    let mut times = Vec::with_capacity(clips.len());
    let (_, _, query_cpu_s) = timed(|| {
        for c in &clips {
            let t = Instant::now();
            let q = node_counts(&tree, &units(c, false));
            let r = scorer.rank(&index, &q, &live);
            std::hint::black_box(&r);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    });
    let query_cpu_ms = query_cpu_s * 1e3 / clips.len().max(1) as f64;
    // The best 20 by exact pruning (index::topk), checked against the full ranking.
    let mut topk_times = Vec::with_capacity(clips.len());
    let mut evaluated = 0usize;
    let mut declined = 0usize;
    for c in &clips {
        let t = Instant::now();
        let q = node_counts(&tree, &units(c, false));
        let mut src = pgmotion_core::index::topk::MemClips {
            index: &index,
            tree: &tree,
        };
        let r = pgmotion_core::index::topk::top_k(&mut src, &tree, &q, 20, &[], usize::MAX, || {});
        topk_times.push(t.elapsed().as_secs_f64() * 1e3);
        match r {
            Some((found, stats)) => {
                evaluated += stats.evaluated;
                let full = scorer.rank(&index, &q, &live);
                let same = found
                    .iter()
                    .zip(&full)
                    .all(|(f, g)| f.clip == g.0 && f.score_bits == g.1.to_bits());
                if !same {
                    return Err("top-k by pruning differs from the full ranking".into());
                }
            }
            None => declined += 1,
        }
    }
    topk_times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let topk_p50 = topk_times.get(topk_times.len() / 2).copied().unwrap_or(0.0);
    let topk_p95 = topk_times.get(topk_times.len() * 95 / 100).copied().unwrap_or(0.0);
    let evaluated_share = evaluated as f64 / (clips.len().max(1) * db.len().max(1)) as f64;
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mean_ms = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let p50 = times.get(times.len() / 2).copied().unwrap_or(0.0);
    let p95 = times.get(times.len() * 95 / 100).copied().unwrap_or(0.0);
    let max = times.last().copied().unwrap_or(0.0);

    let out = serde_json::json!({
        "source": source,
        "build_frames": frames,
        "build_distinct": tree.stats.distinct,
        "max_points": params.ap.max_points,
        "build_cpu_s": build_s,
        "build_wall_s": build_wall,
        "tree_nodes": tree.len(),
        "tree_leaves": tree.stats.leaves,
        "tree_depth": tree.stats.depth,
        "ap_runs": tree.stats.ap_runs,
        "ap_iterations": tree.stats.ap_iterations,
        "subsampled_nodes": tree.stats.subsampled_nodes,
        "unconverged_nodes": tree.stats.unconverged_nodes,
        "descent_frames": all.len(),
        "descent_frames_per_s": all.len() as f64 / descent_s,
        "index_clips": db.len(),
        "index_frames": db_frames,
        "index_postings": index.total_postings(),
        "index_build_s": index_s,
        "queries": times.len(),
        "query_cpu_ms_mean": query_cpu_ms,
        "query_ms_mean": mean_ms,
        "query_ms_p50": p50,
        "query_ms_p95": p95,
        "query_ms_max": max,
        "ranking": "full ranking of every indexed clip",
        "topk20_ms_p50": topk_p50,
        "topk20_ms_p95": topk_p95,
        "topk20_evaluated_share": evaluated_share,
        "topk20_declined": declined,
    });
    if args.format == "json" {
        println!("{}", serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?);
    } else {
        println!("| measure | value |\n| --- | --- |");
        println!("| data | {source} |");
        println!(
            "| tree build, {frames} frames ({} distinct), max_points {} | {build_s:.2} s CPU, {build_wall:.2} s wall ({} nodes, {} leaves, depth {}, {} AP runs, {} AP iterations, {} subsampled nodes, {} unconverged) |",
            tree.stats.distinct, params.ap.max_points, tree.len(), tree.stats.leaves, tree.stats.depth, tree.stats.ap_runs, tree.stats.ap_iterations, tree.stats.subsampled_nodes, tree.stats.unconverged_nodes
        );
        println!(
            "| descent, {} frames | {:.2} M frames/s (CPU time) |",
            all.len(),
            all.len() as f64 / descent_s / 1e6
        );
        println!(
            "| index {} clips, {db_frames} frames ({} postings) | built in {index_s:.2} s |",
            db.len(),
            index.total_postings()
        );
        println!("| query (full ranking), {} queries | {query_cpu_ms:.3} ms CPU per query; wall: mean {mean_ms:.3} ms, p50 {p50:.3}, p95 {p95:.3}, max {max:.3} |", times.len());
        println!("| best 20 by exact pruning (index::topk, equal to the full ranking) | wall p50 {topk_p50:.3} ms, p95 {topk_p95:.3}; {:.1} % of clips evaluated; {declined} queries declined |", evaluated_share * 100.0);
    }
    Ok(())
}
