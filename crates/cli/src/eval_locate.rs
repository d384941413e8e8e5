//! `pgmotion eval --locate`: locating short actions inside long takes.
//!
//! ```text
//! pgmotion eval --locate --labels DATA/labels.csv [--poses-csv …] [--frame-step 4] [--segmented]
//!               [--min-clips 8 --max-clips 15 --take-seed 0 --blend 0] [--k 50] [--len-lo 0.75 --len-hi 1.33]
//!               [--stats units|clips|windows] [--parts]
//!               [--oracle-every 1] [--format table|json]
//! ```
//!
//! # Protocol
//!
//! * The clips of the labels CSV (every `--frame-step`-th frame) are
//!   assembled into takes ([`crate::takes::assemble`]); the takes are the
//!   index (N = the number of takes). The vocabulary tree is the one
//!   `pgmotion eval` builds from the same clips (same settings), so that the
//!   whole-clip figures below and the located ones share one tree.
//! * **Queries**: every clip interval of a take whose label has at least
//!   `--min-label-clips` intervals; the query is the take's poses at those
//!   frames. R = the intervals of its label but its own.
//! * **Results**: the k best non-overlapping intervals
//!   ([`pgmotion_core::locate`]) with lengths from `--len-lo` to `--len-hi`
//!   times the query's. A result overlapping the query's own interval with
//!   IoU ≥ 0.5 is dropped from the list (neither hit nor miss). A result is
//!   a **hit** when its IoU with an interval of the query's label not
//!   matched by a better result is ≥ 0.5 (the best such interval is
//!   matched); every other result is a miss.
//! * **Metrics** per query: AP = Σ over hits of the precision at the hit's
//!   rank, over R (intervals never found count 0); P@10; the mean IoU of
//!   the hits. Per label the mean over its queries; the average is the mean
//!   over labels.
//! * **Compared**: the fast search, the oracle (every window, same result by
//!   construction — the figures say whether they agree), whole-take
//!   ranking (the takes by clip score, each returned as its whole length:
//!   what `motion_similar` gives on the takes), and whole-clip retrieval
//!   (`pgmotion eval` on the same clips, leave-one-out: the clip-level mAP
//!   of the same labels).

use crate::eval::Args as EvalArgs;
use crate::takes::{assemble, Part, Take, TakeSpec};
use pgmotion_core::eval::{evaluate, EvalClip};
use pgmotion_core::locate::{iou, Interval, LocateIndex, Space, Statistics};
use pgmotion_core::scoring::{node_counts, FastScorer};
use pgmotion_core::segment::units;
use pgmotion_core::vocabtree::{sample_build_frames, sample_build_segments, VocabTree};
use pgmotion_core::Pose;
use std::collections::{BTreeMap, HashMap};

/// The options of `--locate`.
#[derive(clap::Args, Debug, Clone)]
pub struct Opts {
    #[command(flatten)]
    pub takes: TakeSpec,
    /// Results per query.
    #[arg(long, default_value_t = 50)]
    pub k: usize,
    /// Shortest interval, in query lengths.
    #[arg(long, default_value_t = 0.75)]
    pub len_lo: f64,
    /// Longest interval, in query lengths.
    #[arg(long, default_value_t = 1.33)]
    pub len_hi: f64,
    /// Run the oracle on every N-th query (0: never).
    #[arg(long, default_value_t = 1)]
    pub oracle_every: usize,
    /// Assemble the takes this many times (take seeds take_seed,
    /// take_seed + 1, …) and index them all: a bigger index of the same
    /// clips, for timing (the figures then count every copy as relevant).
    #[arg(long, default_value_t = 1)]
    pub replicate: usize,
    /// Query with at most this many intervals, spread evenly (0: all).
    #[arg(long, default_value_t = 0)]
    pub max_queries: usize,
    /// Where w_i comes from: `units` (U/U_i over the takes' frames or
    /// segments), `clips` (N/N_i over the takes: the whole-take score is
    /// motion_similar's), or `windows` (N/N_i over windows of
    /// `--stats-window` frames every `--stats-stride`).
    #[arg(long, default_value = "units")]
    pub stats: String,
    /// The fast search timed: `table` (the index's tables, built once),
    /// `call` (tables built per query, as `locate_clips`), `blocks` (no
    /// tables: block pairs over every unit).
    #[arg(long, default_value = "table")]
    pub search: String,
    /// Clips whose file contains this string are kept out of the takes and
    /// queried whole (e.g. `HDM_dg_`: another actor's performances); the
    /// hits are the take intervals of their label. Default: queries cut
    /// from the takes.
    #[arg(long)]
    pub query_from: Option<String>,
    /// Units per block of the block pairs (0: the default).
    #[arg(long, default_value_t = 0)]
    pub block: usize,
    /// Units per chunk of the tables (0: 64).
    #[arg(long, default_value_t = 0)]
    pub chunk: usize,
    /// Frames per window of `--stats windows`.
    #[arg(long, default_value_t = 30)]
    pub stats_window: u32,
    /// Stride of those windows (0: half the window).
    #[arg(long, default_value_t = 0)]
    pub stats_stride: u32,
    /// Also rank the ground-truth intervals by interval score (a
    /// diagnostic: located retrieval with perfect boundaries).
    #[arg(long)]
    pub parts: bool,
    /// Also say why the fast search's top-10 results that are not hits
    /// miss (a diagnostic: see [`Misses`]).
    #[arg(long)]
    pub misses: bool,
}

/// Why results among a query's first 10 (after its own interval) are not
/// hits, counted over every query.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Misses {
    /// IoU ≥ 0.5 with an interval of the query's label already matched by
    /// a better result.
    pub duplicate: usize,
    /// Overlapping an interval of the query's label, best IoU at least 0.3
    /// (below 0.5), and below 0.3.
    pub extent_near: usize,
    pub extent_far: usize,
    /// Overlapping only the query's own interval (below IoU 0.5).
    pub own_partial: usize,
    /// Overlapping no interval of the query's label: inside one clip of
    /// another label, at least 3/4 inside one, or across clips.
    pub other_inside: usize,
    pub other_mostly: usize,
    pub other_across: usize,
}

impl Misses {
    /// Files the result `res` (rank ≤ 10, not a hit) of take `t`.
    fn count(
        &mut self,
        res: &Interval,
        t: &Take,
        take: usize,
        own: Option<(usize, usize)>,
        label: &str,
        matched: &HashMap<(usize, usize), bool>,
    ) {
        let overlaps = |p: &Part| p.start <= res.end && res.start <= p.end;
        let mut best = 0.0f64;
        let mut duplicate = false;
        let mut own_hit = false;
        for (pi, p) in t.parts.iter().enumerate() {
            let x = iou((res.start, res.end), (p.start, p.end));
            if Some((take, pi)) == own {
                own_hit |= x > 0.0;
            } else if p.label == label {
                duplicate |= x >= 0.5 && matched.contains_key(&(take, pi));
                best = best.max(x);
            }
        }
        let slot = if duplicate {
            &mut self.duplicate
        } else if best >= 0.3 {
            &mut self.extent_near
        } else if best > 0.0 {
            &mut self.extent_far
        } else if own_hit {
            &mut self.own_partial
        } else {
            let len = (res.end - res.start + 1) as f64;
            let share = t
                .parts
                .iter()
                .filter(|p| overlaps(p))
                .map(|p| (res.end.min(p.end) - res.start.max(p.start) + 1) as f64 / len)
                .fold(0.0, f64::max);
            if share >= 1.0 {
                &mut self.other_inside
            } else if share >= 0.75 {
                &mut self.other_mostly
            } else {
                &mut self.other_across
            }
        };
        *slot += 1;
    }
}

/// Metrics of one method over some queries.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Figures {
    pub queries: usize,
    pub map: f64,
    pub p_at_10: f64,
    /// Mean IoU of the hits (over queries with a hit).
    pub mean_iou: f64,
    /// Median CPU milliseconds per query.
    pub p50_ms: f64,
}

#[derive(Default)]
struct Acc {
    ap: Vec<f64>,
    p10: Vec<f64>,
    iou: Vec<f64>,
    ms: Vec<f64>,
}

impl Acc {
    fn push(&mut self, m: (f64, f64, Option<f64>), ms: f64) {
        self.ap.push(m.0);
        self.p10.push(m.1);
        if let Some(x) = m.2 {
            self.iou.push(x);
        }
        self.ms.push(ms);
    }
    fn figures(&self) -> Figures {
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let mut ms = self.ms.clone();
        ms.sort_by(|a, b| a.partial_cmp(b).unwrap());
        Figures {
            queries: self.ap.len(),
            map: mean(&self.ap),
            p_at_10: mean(&self.p10),
            mean_iou: mean(&self.iou),
            p50_ms: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
        }
    }
}

/// One label's figures.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LabelRow {
    pub fast: Figures,
    pub oracle: Option<Figures>,
    pub whole_take: Figures,
    /// `pgmotion eval` (whole clips, leave-one-out) on the same clips.
    pub whole_clip_map: f64,
    pub whole_clip_p_at_10: f64,
}

/// The report.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Report {
    pub takes: usize,
    /// Queries run.
    pub queries: usize,
    pub take_frames: usize,
    pub clips: usize,
    pub tree_nodes: usize,
    pub labels: BTreeMap<String, LabelRow>,
    /// Means over labels.
    pub average: LabelRow,
    /// Queries where the fast search and the oracle returned the same
    /// intervals and scores, of those the oracle ran on.
    pub oracle_agree: usize,
    pub oracle_runs: usize,
    /// Windows the fast search scored, summed, and block pairs it opened.
    pub fast_windows: u64,
    /// Chunks bounded, chunks opened and block pairs bounded, summed.
    pub fast_chunks: u64,
    pub fast_chunks_opened: u64,
    pub fast_pairs: u64,
    /// Block pairs opened and regions filled, summed.
    pub fast_opened: u64,
    pub fast_filled: u64,
    /// CPU ms of the index's refresh (statistics and tables).
    pub refresh_ms: f64,
    /// Bytes of the fast search's tables.
    pub table_bytes: usize,
    pub oracle_windows_note: String,
    /// With `--misses`: why the fast search's top-10 non-hits miss.
    pub misses: Option<Misses>,
}

/// A query: its poses, label, own interval (take, part) if cut from a take,
/// R and a name for errors.
type QueryCase<'a> = (&'a [Pose], &'a String, Option<(usize, usize)>, usize, String);

/// AP, P@10 and mean IoU of hits for one result list.
fn score_results(
    results: &[Interval],
    takes: &[Take],
    own: Option<(usize, usize)>,
    label: &str,
    r: usize,
    mut misses: Option<&mut Misses>,
) -> (f64, f64, Option<f64>) {
    let own_part = own.map(|o| (o, &takes[o.0].parts[o.1]));
    let mut matched: HashMap<(usize, usize), bool> = HashMap::new();
    let mut hits = 0usize;
    let mut ap = 0.0;
    let mut p10 = 0usize;
    let mut ious = Vec::new();
    let mut rank = 0usize;
    for res in results {
        let t = res.clip as usize;
        if let Some((o, op)) = own_part {
            if t == o.0 && iou((res.start, res.end), (op.start, op.end)) >= 0.5 {
                continue;
            }
        }
        rank += 1;
        let mut best: Option<(usize, f64)> = None;
        for (pi, p) in takes[t].parts.iter().enumerate() {
            if p.label != label || Some((t, pi)) == own || matched.contains_key(&(t, pi)) {
                continue;
            }
            let x = iou((res.start, res.end), (p.start, p.end));
            if x >= 0.5 && best.is_none_or(|b| x > b.1) {
                best = Some((pi, x));
            }
        }
        if let (None, Some(m), true) = (best, misses.as_deref_mut(), rank <= 10) {
            m.count(res, &takes[t], t, own, label, &matched);
        }
        if let Some((pi, x)) = best {
            matched.insert((t, pi), true);
            hits += 1;
            ap += hits as f64 / rank as f64;
            if rank <= 10 {
                p10 += 1;
            }
            ious.push(x);
        }
    }
    let mean_iou = (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64);
    (if r > 0 { ap / r as f64 } else { 0.0 }, p10 as f64 / 10.0, mean_iou)
}

fn same(a: &[Interval], b: &[Interval]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x.clip, x.start, x.end, x.score.to_bits()) == (y.clip, y.start, y.end, y.score.to_bits()))
}

/// This thread's CPU time in milliseconds (the machine is shared: wall
/// time would count other sessions' work).
fn cpu_ms() -> f64 {
    crate::bench_ingest::cpu_s().unwrap_or(0.0) * 1e3
}

/// Runs the evaluation.
pub fn evaluate_locate(args: &EvalArgs, opts: &Opts) -> Result<Report, String> {
    let cfg = args.config()?;
    let all_clips = crate::takes::load(&args.labels, args.poses_csv.as_deref(), cfg.frame_step)?;
    let (clips, held): (Vec<EvalClip>, Vec<EvalClip>) = match &opts.query_from {
        Some(pat) => all_clips.iter().cloned().partition(|c| !c.key.contains(pat.as_str())),
        None => (all_clips.clone(), Vec::new()),
    };
    if opts.query_from.is_some() && (held.is_empty() || clips.is_empty()) {
        return Err("--query-from: no clips on one side".into());
    }
    let mut takes = Vec::new();
    for r in 0..opts.replicate.max(1) {
        let spec = TakeSpec {
            take_seed: opts.takes.take_seed + r as u64,
            ..opts.takes.clone()
        };
        for mut t in assemble(&clips, &spec)? {
            if r > 0 {
                t.name = format!("{}-r{r}", t.name);
            }
            takes.push(t);
        }
    }
    // The tree pgmotion eval builds from the same clips.
    let build: Vec<Vec<Pose>> = clips
        .iter()
        .map(|c| match cfg.build_from {
            pgmotion_core::eval::BuildFrom::Segments => sample_build_segments(&c.poses, &cfg.sampling),
            pgmotion_core::eval::BuildFrom::Frames => sample_build_frames(&c.poses, &cfg.sampling),
        })
        .collect();
    let pts: Vec<(Pose, u64)> = build.iter().flatten().map(|&p| (p, 1)).collect();
    let tree = VocabTree::build(&pts, &cfg.tree);
    let mut idx = LocateIndex::new(tree, cfg.segmented);
    idx.statistics = match opts.stats.as_str() {
        "units" => Statistics::Units,
        "clips" => Statistics::Clips,
        "windows" => Statistics::Windows {
            window: opts.stats_window.max(1),
            stride: if opts.stats_stride > 0 {
                opts.stats_stride
            } else {
                (opts.stats_window / 2).max(1)
            },
        },
        x => return Err(format!("--stats {x}: expected units, clips or windows")),
    };
    idx.chunk = opts.chunk;
    for t in &takes {
        idx.insert(&t.poses);
    }
    let t0 = cpu_ms();
    idx.refresh();
    let refresh_ms = cpu_ms() - t0;
    let table_bytes = idx.table().bytes();
    // Whole clips, the usual way (frames already downsampled here).
    let whole = {
        let mut c = cfg.clone();
        c.frame_step = 1;
        evaluate(&all_clips, &c)
    };
    let mut count: HashMap<&str, usize> = HashMap::new();
    for t in &takes {
        for p in &t.parts {
            *count.entry(p.label.as_str()).or_insert(0) += 1;
        }
    }
    let mut fast: BTreeMap<String, Acc> = BTreeMap::new();
    let mut orac: BTreeMap<String, Acc> = BTreeMap::new();
    let mut wtake: BTreeMap<String, Acc> = BTreeMap::new();
    let mut parts: BTreeMap<String, Acc> = BTreeMap::new();
    let mut report = Report {
        takes: takes.len(),
        take_frames: takes.iter().map(|t| t.poses.len()).sum(),
        clips: clips.len(),
        tree_nodes: idx.tree.nodes.len(),
        refresh_ms,
        table_bytes,
        ..Report::default()
    };
    let mut misses = opts.misses.then(Misses::default);
    let live = idx.mem().live_clips();
    let mut scorer = FastScorer::new();
    let mut qn = 0usize;
    // (take, part) cut from a take, or (usize::MAX, held clip).
    let mut queries: Vec<(usize, usize)> = Vec::new();
    if held.is_empty() {
        for (ti, t) in takes.iter().enumerate() {
            for (pi, p) in t.parts.iter().enumerate() {
                let n = count[p.label.as_str()];
                if n >= args.min_label_clips && n >= 2 {
                    queries.push((ti, pi));
                }
            }
        }
    } else {
        for (hi, c) in held.iter().enumerate() {
            let n = count.get(c.label.as_str()).copied().unwrap_or(0);
            if n >= args.min_label_clips && n >= 1 {
                queries.push((usize::MAX, hi));
            }
        }
    }
    if opts.max_queries > 0 && queries.len() > opts.max_queries {
        let step = queries.len() as f64 / opts.max_queries as f64;
        queries = (0..opts.max_queries)
            .map(|i| queries[(i as f64 * step) as usize])
            .collect();
    }
    report.queries = queries.len();
    {
        for &(ti, pi) in &queries {
            let (q, label, own, r, what): QueryCase = if ti == usize::MAX {
                let c = &held[pi];
                (&c.poses, &c.label, None, count[c.label.as_str()], c.key.clone())
            } else {
                let t = &takes[ti];
                let p = &t.parts[pi];
                let q = &t.poses[p.start as usize - 1..p.end as usize];
                (
                    q,
                    &p.label,
                    Some((ti, pi)),
                    count[p.label.as_str()] - 1,
                    format!("{} in {}", p.source, t.name),
                )
            };
            let space = Space::around(q.len(), opts.len_lo, opts.len_hi);
            // One more than k: the query's own interval is dropped.
            let k = opts.k + 1;
            let t0 = cpu_ms();
            let found = match opts.search.as_str() {
                "table" => idx.locate_with(q, k, &space, opts.block),
                "call" => idx.locate_clips_with(q, k, &space, opts.block),
                "blocks" => idx.locate_blocks_with(q, k, &space, opts.block),
                x => return Err(format!("--search {x}: expected table, call or blocks")),
            };
            let (res, stats) = found.map_err(|e| format!("{what}: {e}"))?;
            let ms = cpu_ms() - t0;
            report.fast_windows += stats.windows as u64;
            report.fast_chunks += stats.chunks as u64;
            report.fast_chunks_opened += stats.chunks_opened as u64;
            report.fast_pairs += stats.blocks as u64;
            report.fast_opened += stats.opened as u64;
            report.fast_filled += stats.filled as u64;
            let m = score_results(&res, &takes, own, label, r, misses.as_mut());
            fast.entry(label.clone()).or_default().push(m, ms);
            if opts.oracle_every > 0 && qn.is_multiple_of(opts.oracle_every) {
                let t0 = cpu_ms();
                let o = idx.oracle(q, k, &space).map_err(|e| e.to_string())?;
                let ms = cpu_ms() - t0;
                report.oracle_runs += 1;
                report.oracle_agree += usize::from(same(&o, &res));
                let m = score_results(&o, &takes, own, label, r, None);
                orac.entry(label.clone()).or_default().push(m, ms);
            }
            // Whole takes ranked by clip score, each returned whole.
            let t0 = cpu_ms();
            let qc = node_counts(&idx.tree, &units(q, cfg.segmented));
            let ranking = scorer.rank(idx.mem(), &qc, &live);
            let ms = cpu_ms() - t0;
            let as_intervals: Vec<Interval> = ranking
                .iter()
                .map(|&(c, s)| Interval {
                    clip: c,
                    start: 1,
                    end: takes[c as usize].poses.len() as u32,
                    score: s,
                })
                .collect();
            let m = score_results(&as_intervals, &takes, own, label, r, None);
            wtake.entry(label.clone()).or_default().push(m, ms);
            if opts.parts {
                // Diagnostic: the ground-truth intervals ranked by interval score.
                let all_parts: Vec<(u32, u32, u32)> = takes
                    .iter()
                    .enumerate()
                    .flat_map(|(c, t)| t.parts.iter().map(move |x| (c as u32, x.start, x.end)))
                    .collect();
                let sc = idx.interval_scores(q, &all_parts)?;
                let mut iv: Vec<Interval> = all_parts
                    .iter()
                    .zip(&sc)
                    .map(|(&(c, s0, e0), &score)| Interval {
                        clip: c,
                        start: s0,
                        end: e0,
                        score,
                    })
                    .collect();
                iv.sort_by(|a, b| a.score.partial_cmp(&b.score).unwrap());
                iv.truncate(k);
                let m = score_results(&iv, &takes, own, label, r, None);
                parts.entry(label.clone()).or_default().push(m, 0.0);
            }
            qn += 1;
        }
    }
    report.oracle_windows_note = "the oracle scores every window of the space".into();
    report.misses = misses;
    if opts.parts {
        let v: Vec<Figures> = parts.values().map(|a| a.figures()).collect();
        let n = v.len().max(1) as f64;
        eprintln!(
            "ground-truth intervals ranked: mAP {:.3} P@10 {:.3}",
            v.iter().map(|x| x.map).sum::<f64>() / n,
            v.iter().map(|x| x.p_at_10).sum::<f64>() / n
        );
        for (l, a) in &parts {
            eprintln!("  parts {l}: mAP {:.3}", a.figures().map);
        }
    }
    for (l, a) in &fast {
        let wc = whole.labels.get(l).cloned().unwrap_or_default();
        report.labels.insert(
            l.clone(),
            LabelRow {
                fast: a.figures(),
                oracle: orac.get(l).map(|o| o.figures()),
                whole_take: wtake.get(l).map(|o| o.figures()).unwrap_or_default(),
                whole_clip_map: wc.map,
                whole_clip_p_at_10: wc.p_at_10,
            },
        );
    }
    let nl = report.labels.len().max(1) as f64;
    let avg = |f: &dyn Fn(&LabelRow) -> Option<Figures>| -> Option<Figures> {
        let v: Vec<Figures> = report.labels.values().filter_map(f).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        Some(Figures {
            queries: v.iter().map(|x| x.queries).sum(),
            map: v.iter().map(|x| x.map).sum::<f64>() / n,
            p_at_10: v.iter().map(|x| x.p_at_10).sum::<f64>() / n,
            mean_iou: v.iter().map(|x| x.mean_iou).sum::<f64>() / n,
            p50_ms: v.iter().map(|x| x.p50_ms).sum::<f64>() / n,
        })
    };
    report.average = LabelRow {
        fast: avg(&|r| Some(r.fast.clone())).unwrap_or_default(),
        oracle: avg(&|r| r.oracle.clone()),
        whole_take: avg(&|r| Some(r.whole_take.clone())).unwrap_or_default(),
        whole_clip_map: report.labels.values().map(|r| r.whole_clip_map).sum::<f64>() / nl,
        whole_clip_p_at_10: report.labels.values().map(|r| r.whole_clip_p_at_10).sum::<f64>() / nl,
    };
    // Median over all queries, not the mean of label medians.
    let all_ms = |m: &BTreeMap<String, Acc>| {
        let mut v: Vec<f64> = m.values().flat_map(|a| a.ms.iter().copied()).collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    report.average.fast.p50_ms = all_ms(&fast);
    if let Some(o) = report.average.oracle.as_mut() {
        o.p50_ms = all_ms(&orac);
    }
    report.average.whole_take.p50_ms = all_ms(&wtake);
    Ok(report)
}

/// The report as a table.
pub fn table(r: &Report) -> String {
    let w = r.labels.keys().map(|k| k.len()).max().unwrap_or(5).max(7);
    let mut s = format!(
        "{:<w$}  {:>4}  {:>20}  {:>20}  {:>11}  {:>11}\n{:<w$}  {:>4}  {:>6} {:>6} {:>6}  {:>6} {:>6} {:>6}  {:>5} {:>5}  {:>5} {:>5}\n",
        "",
        "",
        "located (fast)",
        "oracle",
        "whole take",
        "whole clip",
        "label",
        "n",
        "mAP",
        "P@10",
        "IoU",
        "mAP",
        "P@10",
        "IoU",
        "mAP",
        "P@10",
        "mAP",
        "P@10"
    );
    let row = |name: &str, x: &LabelRow| {
        let o = x.oracle.clone().unwrap_or_default();
        let os = if x.oracle.is_some() {
            format!("{:>6.3} {:>6.3} {:>6.3}", o.map, o.p_at_10, o.mean_iou)
        } else {
            format!("{:>6} {:>6} {:>6}", "-", "-", "-")
        };
        format!(
            "{:<w$}  {:>4}  {:>6.3} {:>6.3} {:>6.3}  {}  {:>5.3} {:>5.3}  {:>5.3} {:>5.3}\n",
            name,
            x.fast.queries,
            x.fast.map,
            x.fast.p_at_10,
            x.fast.mean_iou,
            os,
            x.whole_take.map,
            x.whole_take.p_at_10,
            x.whole_clip_map,
            x.whole_clip_p_at_10
        )
    };
    for (l, x) in &r.labels {
        s.push_str(&row(l, x));
    }
    s.push_str(&row("average", &r.average));
    let a = &r.average;
    s.push_str(&format!(
        "{} takes ({} frames) of {} clips, {} tree nodes; located/whole-clip mAP {:.3}; fast = oracle on {} of {} queries; \
         p50 CPU ms: fast {:.2}, oracle {}, whole take {:.3}; {} windows scored by the fast search; \
         refresh {:.0} CPU ms, tables {} bytes; per query: {:.0} chunks bounded, {:.0} opened, {:.0} block pairs, {:.0} opened, {:.0} regions filled\n",
        r.takes,
        r.take_frames,
        r.clips,
        r.tree_nodes,
        if a.whole_clip_map > 0.0 { a.fast.map / a.whole_clip_map } else { 0.0 },
        r.oracle_agree,
        r.oracle_runs,
        a.fast.p50_ms,
        a.oracle.as_ref().map(|o| format!("{:.2}", o.p50_ms)).unwrap_or_else(|| "-".into()),
        a.whole_take.p50_ms,
        r.fast_windows,
        r.refresh_ms,
        r.table_bytes,
        r.fast_chunks as f64 / r.queries.max(1) as f64,
        r.fast_chunks_opened as f64 / r.queries.max(1) as f64,
        r.fast_pairs as f64 / r.queries.max(1) as f64,
        r.fast_opened as f64 / r.queries.max(1) as f64,
        r.fast_filled as f64 / r.queries.max(1) as f64
    ));
    if let Some(m) = &r.misses {
        s.push_str(&format!(
            "top-10 misses of the fast search: {} of another label's clip (inside one {}, mostly one {}, across clips {}); \
             {} of the query's label with IoU 0.3-0.5, {} below 0.3; {} duplicates of a matched interval; {} on the query's own interval\n",
            m.other_inside + m.other_mostly + m.other_across,
            m.other_inside,
            m.other_mostly,
            m.other_across,
            m.extent_near,
            m.extent_far,
            m.duplicate,
            m.own_partial
        ));
    }
    s
}

/// Runs `pgmotion eval --locate`.
pub fn run(args: &EvalArgs, opts: &Opts) -> Result<(), String> {
    let r = evaluate_locate(args, opts)?;
    if args.format == "json" {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?);
    } else {
        print!("{}", table(&r));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part(label: &str, start: u32, end: u32) -> Part {
        Part {
            label: label.into(),
            source: format!("{label}{start}"),
            clip: 0,
            start,
            end,
        }
    }

    #[test]
    fn misses_say_why() {
        // One take: the query's own interval (a, 1-10), then b, a, a, b, c.
        let take = Take {
            name: "t".into(),
            poses: vec![Pose::from_bits(0).unwrap(); 60],
            parts: vec![
                part("a", 1, 10),
                part("b", 11, 20),
                part("a", 21, 30),
                part("a", 31, 40),
                part("b", 41, 50),
                part("c", 51, 60),
            ],
        };
        let iv = |start, end| Interval {
            clip: 0,
            start,
            end,
            score: 0.0,
        };
        let results = [
            iv(1, 10),  // the query itself: dropped
            iv(21, 30), // hit
            iv(22, 29), // duplicate of 21-30
            iv(33, 36), // IoU 0.4 with 31-40
            iv(12, 19), // inside a b clip
            iv(41, 48), // inside the other b clip
            iv(14, 22), // across b and a: the a part's IoU is 2/17
            iv(7, 14),  // on the query's own interval (IoU 4/14), and b
            iv(11, 24), // mostly b, but the a part's IoU is 4/20
            iv(45, 56), // half b, half c
            iv(48, 60), // 10 of 13 frames in c
        ];
        let mut m = Misses::default();
        let (ap, p10, _) = score_results(&results, &[take], Some((0, 0)), "a", 2, Some(&mut m));
        assert_eq!(p10, 0.1);
        assert!((ap - 0.5).abs() < 1e-12);
        assert_eq!(
            (
                m.duplicate,
                m.extent_near,
                m.extent_far,
                m.own_partial,
                m.other_inside,
                m.other_mostly,
                m.other_across
            ),
            (1, 1, 2, 1, 2, 1, 1)
        );
    }
}
