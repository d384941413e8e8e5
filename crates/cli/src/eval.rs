//! `pgmotion eval`: retrieval quality in memory on a labels CSV.
//!
//! ```text
//! pgmotion eval --labels DATA/labels.csv [--poses-csv DATA/poses-reference.csv]
//!               [--method tree|flat|nn] [--build all|first:N|per-label:N|random:N[:SEED]]
//!               [--populate …] [--segmented] [--frame-step 4] [--min-label-clips 5]
//!               [--include-self] [--build-from segments|frames] [--format table|json]
//!               [--scoring thesis|enhanced [--weights A,B,C] [--tf raw|sqrt|log] …]
//!               [--features upper_body|F15-F26,F31|…] [--label-part upper|lower]
//! ```
//!
//! `--features SET` projects every pose onto a feature set
//! (`pgmotion_core::features::sets`) before anything else, as an index created
//! `WITH (features = SET)` does. `--label-part P` reads labels composed per body
//! part, `upper=wave_right;lower=walk` (the synthetic corpus's composed clips),
//! and ranks by part P's label; a label without parts is kept whole.
//!
//! The labels CSV has a header and rows `file,label[,skeleton]`; paths are
//! relative to the CSV's folder unless absolute. Each clip's poses are
//! computed from its file (BVH, or AMC with its ASF skeleton), or, with
//! `--poses-csv`, read from a CSV of rows `file,frame,pose[,…]` (the shared
//! `poses-reference.csv` form: `file` as the labels CSV names it, `frame`
//! from 1, `pose` packed with bit i−1 = F_i). The second path separates
//! feature errors from retrieval errors.

use pgmotion_core::dataset::{read_labels, read_poses_csv, resolve};
use pgmotion_core::eval::{BuildFrom, EvalClip, EvalConfig, EvalReport, Method, Selection};
use pgmotion_core::vocabtree::Sampling;
use pgmotion_core::Pose;
use std::path::{Path, PathBuf};

/// Arguments of `pgmotion eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Labels CSV: `file,label[,skeleton]` with a header row.
    #[arg(long)]
    pub labels: PathBuf,
    /// Take each clip's poses from this CSV (`file,frame,pose,…`) instead of
    /// computing them from the motion files.
    #[arg(long)]
    pub poses_csv: Option<PathBuf>,
    /// Retrieval method: the vocabulary tree, the flat vocabulary, or
    /// frame-level Hamming nearest-neighbour voting.
    #[arg(long, default_value = "tree", value_parser = ["tree", "flat", "nn"])]
    pub method: String,
    /// Clips that build the vocabulary: all, first:N, per-label:N, random:N[:SEED].
    #[arg(long, default_value = "all")]
    pub build: String,
    /// Clips that populate the index (same forms as --build).
    #[arg(long, default_value = "all")]
    pub populate: String,
    /// Adaptive segmentation (runs of identical poses count once) for
    /// database clips and queries.
    #[arg(long)]
    pub segmented: bool,
    /// Keep every N-th frame (frames 1, 1+N, …) before anything else.
    #[arg(long, default_value_t = 1)]
    pub frame_step: usize,
    /// Only labels with at least this many clips query.
    #[arg(long, default_value_t = 5)]
    pub min_label_clips: usize,
    /// Keep the query's own clip in its ranking and in R (the thesis's way).
    #[arg(long)]
    pub include_self: bool,
    /// Fewest / most clusters per tree node.
    #[arg(long, default_value_t = 5)]
    pub min_clusters: usize,
    #[arg(long, default_value_t = 20)]
    pub max_clusters: usize,
    /// Most distinct poses AP clusters at once (more are subsampled).
    #[arg(long, default_value_t = 1000)]
    pub max_points: usize,
    /// Seed of AP's tie-breaking jitter.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A node with fewer build frames is a leaf.
    #[arg(long, default_value_t = 20)]
    pub min_node_frames: u64,
    /// Build sampling: largest stride and frames per clip at least.
    #[arg(long, default_value_t = 10)]
    pub sample_stride: usize,
    #[arg(long, default_value_t = 20)]
    pub sample_min: usize,
    /// What the build sampling runs over: each clip's segments (runs of
    /// identical poses collapsed) or its frames.
    #[arg(long, default_value = "segments", value_parser = ["segments", "frames"])]
    pub build_from: String,
    /// Output: a table or one JSON object.
    #[arg(long, default_value = "table", value_parser = ["table", "json"])]
    pub format: String,
    /// Evaluate locating clips inside takes assembled from them instead
    /// (crates/cli/src/eval_locate.rs).
    #[arg(long)]
    pub locate: bool,
    #[command(flatten)]
    pub locate_opts: crate::eval_locate::Opts,
    /// Keep only these features (a set name such as upper_body, or a list such
    /// as F15-F26,F31): every pose is projected onto them, as an index created
    /// WITH (features = …) does.
    #[arg(long, default_value = "whole_body")]
    pub features: String,
    /// Rank by one body part's label: labels `upper=A;lower=B` become A (upper)
    /// or B (lower); a label without parts is kept as it is.
    #[arg(long)]
    pub label_part: Option<String>,
    /// Scoring mode and the enhanced mode's parameters.
    #[command(flatten)]
    pub scoring: crate::eval_scoring::ScoringArgs,
}

/// Computes a clip's poses from its motion file with the project's parsers
/// and features: [`pgmotion_core::formats::load_path`] (an AMC needs its
/// ASF, the labels CSV's `skeleton` column) then
/// [`pgmotion_core::features::extract_poses`].
pub fn compute_poses(file: &Path, skeleton: Option<&Path>) -> Result<Vec<Pose>, String> {
    let clip = pgmotion_core::formats::load_path(file, skeleton, &pgmotion_core::formats::LoadOptions::default())
        .map_err(|e| e.to_string())?;
    Ok(pgmotion_core::features::extract_poses(&clip.motion))
}

/// Loads the clips of a labels CSV, poses from `poses_csv` or computed.
pub fn load_clips(labels: &Path, poses_csv: Option<&Path>) -> Result<Vec<EvalClip>, String> {
    let rows = read_labels(labels)?;
    let base = labels.parent().unwrap_or(Path::new("."));
    let table = match poses_csv {
        Some(p) => Some(read_poses_csv(p)?),
        None => None,
    };
    let mut clips = Vec::with_capacity(rows.len());
    for r in rows {
        let label = r
            .label
            .ok_or_else(|| format!("{}:{}: expected file,label[,skeleton]", labels.display(), r.line))?;
        let poses = match &table {
            Some(t) => t
                .get(&r.file)
                .cloned()
                .ok_or_else(|| format!("{} has no poses in the poses CSV", r.file))?,
            None => {
                let sk = r.skeleton.as_deref().map(|s| resolve(base, s));
                compute_poses(&resolve(base, &r.file), sk.as_deref()).map_err(|e| format!("{}: {e}", r.file))?
            }
        };
        clips.push(EvalClip {
            key: r.file,
            label,
            poses,
        });
    }
    Ok(clips)
}

impl Args {
    /// The evaluation settings these arguments ask for.
    pub fn config(&self) -> Result<EvalConfig, String> {
        let mut cfg = EvalConfig {
            method: match self.method.as_str() {
                "flat" => Method::Flat,
                "nn" => Method::NearestNeighbour,
                _ => Method::Tree,
            },
            build: Selection::parse(&self.build)?,
            populate: Selection::parse(&self.populate)?,
            segmented: self.segmented,
            frame_step: self.frame_step.max(1),
            min_label_clips: self.min_label_clips,
            include_self: self.include_self,
            sampling: Sampling {
                max_stride: self.sample_stride,
                min_per_clip: self.sample_min,
            },
            build_from: if self.build_from == "frames" {
                BuildFrom::Frames
            } else {
                BuildFrom::Segments
            },
            features: pgmotion_core::features::FeatureSet::parse(&self.features)
                .map_err(|e| format!("--features: {e}"))?,
            ..EvalConfig::default()
        };
        cfg.tree.ap.min_clusters = self.min_clusters;
        cfg.tree.ap.max_clusters = self.max_clusters;
        cfg.tree.ap.max_points = self.max_points;
        cfg.tree.ap.seed = self.seed;
        cfg.tree.min_node_frames = self.min_node_frames;
        Ok(cfg)
    }
}

/// The report as a text table.
pub fn table(r: &EvalReport) -> String {
    let mut s = String::new();
    let w = r.labels.keys().map(|k| k.len()).max().unwrap_or(5).max(7);
    s.push_str(&format!(
        "{:<w$}  {:>7}  {:>10}  {:>6}  {:>6}  {:>8}\n",
        "label", "queries", "rank score", "mAP", "P@10", "query ms"
    ));
    let row = |name: &str, x: &pgmotion_core::eval::Summary| {
        format!(
            "{:<w$}  {:>7}  {:>10.3}  {:>6.3}  {:>6.3}  {:>8.3}\n",
            name, x.queries, x.rank_score, x.map, x.p_at_10, x.query_ms
        )
    };
    for (l, x) in &r.labels {
        s.push_str(&row(l, x));
    }
    s.push_str(&row("average", &r.average));
    s.push_str(&row("(queries)", &r.query_average));
    s.push_str(&format!(
        "{} clips, {} build, {} populated ({} units), {} vocabulary nodes, {} skipped queries, build {:.0} ms\n",
        r.clips, r.build_clips, r.populated_clips, r.populated_units, r.vocabulary_nodes, r.skipped_queries, r.build_ms
    ));
    if let Some(t) = &r.tree_stats {
        s.push_str(&format!(
            "tree: {} build frames ({} distinct), {} leaves, depth {}, {} AP runs, {} unconverged, {} subsampled, {} off-target nodes\n",
            t.frames, t.distinct, t.leaves, t.depth, t.ap_runs, t.unconverged_nodes, t.subsampled_nodes, t.off_target_nodes
        ));
    }
    s
}

/// Runs `pgmotion eval`.
pub fn run(args: Args) -> Result<(), String> {
    if args.locate {
        if args.features != "whole_body" || args.label_part.is_some() {
            return Err("--features and --label-part do not apply to --locate".into());
        }
        return crate::eval_locate::run(&args, &args.locate_opts);
    }
    let cfg = args.config()?;
    let mut clips = load_clips(&args.labels, args.poses_csv.as_deref())?;
    for c in &mut clips {
        c.poses = cfg.features.project_all(&c.poses);
        if let Some(part) = &args.label_part {
            c.label = pgmotion_core::eval::label_part(&c.label, part)?.to_string();
        }
    }
    let (report, size) = crate::eval_scoring::evaluate(&args.scoring, &args.labels, &clips, &cfg)?;
    if args.format == "json" {
        println!("{}", crate::eval_scoring::json(&args.scoring, &report, &size)?);
    } else {
        print!("{}{}", table(&report), crate::eval_scoring::table_note(&size));
    }
    Ok(())
}
