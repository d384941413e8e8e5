//! `pgmotion eval --scoring thesis|enhanced`: the scoring mode of the
//! evaluation and the enhanced mode's parameters ([`pgmotion_core::enhanced`]).
//!
//! `thesis` (the default) runs [`pgmotion_core::eval::evaluate`] unchanged.
//! `enhanced` also needs each clip's travel/turning cues, computed from its
//! motion file (also with `--poses-csv`: the poses then come from the CSV,
//! the cues from the file), and runs
//! [`pgmotion_core::enhanced_eval::evaluate_enhanced`].

use pgmotion_core::dataset::{read_labels, resolve};
use pgmotion_core::enhanced::{EnhancedParams, Tf, CHANNELS, CHANNEL_NAMES};
use pgmotion_core::enhanced_eval::{IndexSize, LearnConfig, LearnedFold};
use pgmotion_core::enhanced_learn::WeightGrid;
use pgmotion_core::eval::{EvalClip, EvalConfig, EvalReport};
use pgmotion_core::motion_cues::{frame_cues, CueParams};
use std::path::Path;

/// The scoring options of `pgmotion eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct ScoringArgs {
    /// Scoring: the founding thesis's IDF-L1 over tree nodes, or the
    /// enhanced channels (nodes, n-grams of nodes, travel/turning cues,
    /// phases).
    #[arg(long, default_value = "thesis", value_parser = ["thesis", "enhanced"])]
    pub scoring: String,
    /// Enhanced: channel weights `nodes,ngrams,cues,phases` (0 turns one off).
    #[arg(long)]
    pub weights: Option<String>,
    /// Enhanced: term-frequency transform (raw, sqrt, log).
    #[arg(long)]
    pub tf: Option<String>,
    /// Enhanced: tree depth of the nodes whose sequence makes n-grams.
    #[arg(long)]
    pub ngram_depth: Option<u32>,
    /// Enhanced: nodes per n-gram (2 or 3).
    #[arg(long)]
    pub ngram_order: Option<usize>,
    /// Enhanced: tree depth of the node joined with a frame's cue (0: cue alone).
    #[arg(long)]
    pub cue_depth: Option<u32>,
    /// Enhanced: tree depth of the node joined with a frame's phase.
    #[arg(long)]
    pub phase_depth: Option<u32>,
    /// Enhanced: phases a clip is cut into (1..=8).
    #[arg(long)]
    pub phase_bins: Option<u32>,
    /// Enhanced: weight β of the alignment (DTW) term (0: off).
    #[arg(long)]
    pub dtw_weight: Option<f64>,
    /// Enhanced: poses a clip is resampled to for the alignment.
    #[arg(long)]
    pub dtw_len: Option<usize>,
    /// Enhanced: cue window (seconds).
    #[arg(long)]
    pub cue_window: Option<f64>,
    /// Enhanced: yaw rate (°/s) from which a frame turns.
    #[arg(long)]
    pub cue_turn: Option<f64>,
    /// Enhanced: speed (leg lengths/s) below which a frame is still.
    #[arg(long)]
    pub cue_still: Option<f64>,
    /// Enhanced: speed (leg lengths/s) from which a frame travels fast.
    #[arg(long)]
    pub cue_fast: Option<f64>,
    /// Enhanced: learn the channel weights and β from the labels by K-fold
    /// cross-validation (each fold's queries scored with weights chosen on
    /// the other folds; `--weights` and `--dtw-weight` are then ignored).
    #[arg(long)]
    pub learn_weights: Option<usize>,
    /// Enhanced, with --learn-weights: the channels the learner may turn on
    /// (of nodes,ngrams,cues,phases,dtw; the others stay 0).
    #[arg(long, default_value = "nodes,ngrams,cues,phases,dtw")]
    pub learn_channels: String,
    /// Enhanced, with --learn-weights: 0 deals each label's clips into the
    /// folds in file order, another value in an order shuffled by it.
    #[arg(long, default_value_t = 0)]
    pub learn_seed: u64,
    /// Enhanced, with --learn-weights: keep the grid point with the fewest
    /// channels on among those within this much of the best training mAP
    /// (0: the best).
    #[arg(long, default_value_t = 0.0)]
    pub learn_tolerance: f64,
}

impl ScoringArgs {
    /// The enhanced parameters: the defaults with the options given.
    pub fn params(&self) -> Result<EnhancedParams, String> {
        let mut p = EnhancedParams::default();
        if let Some(w) = &self.weights {
            let v: Vec<f64> = w
                .split(',')
                .map(|x| x.trim().parse::<f64>().map_err(|_| format!("bad --weights {w:?}")))
                .collect::<Result<_, _>>()?;
            if v.len() != CHANNELS || v.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(format!("--weights needs {CHANNELS} non-negative numbers, got {w:?}"));
            }
            p.weights.copy_from_slice(&v);
        }
        if let Some(t) = &self.tf {
            p.tf = Tf::parse(t)?;
        }
        if let Some(d) = self.ngram_depth {
            p.ngram_depth = d;
        }
        if let Some(o) = self.ngram_order {
            if !(1..=3).contains(&o) {
                return Err("--ngram-order must be 1, 2 or 3".into());
            }
            p.ngram_order = o;
        }
        if let Some(d) = self.cue_depth {
            p.cue_depth = d;
        }
        if let Some(x) = self.dtw_weight {
            if !x.is_finite() || x < 0.0 {
                return Err("--dtw-weight must be a non-negative number".into());
            }
            p.dtw_weight = x;
        }
        if let Some(x) = self.dtw_len {
            p.dtw_len = x.max(1);
        }
        if let Some(d) = self.phase_depth {
            p.phase_depth = d;
        }
        if let Some(b) = self.phase_bins {
            if !(1..=8).contains(&b) {
                return Err("--phase-bins must be 1..=8".into());
            }
            p.phase_bins = b;
        }
        Ok(p)
    }

    /// The learner's grid: the default grid with the channels not in
    /// `--learn-channels` fixed at 0.
    pub fn grid(&self) -> Result<WeightGrid, String> {
        let mut g = WeightGrid::default();
        let on: Vec<&str> = self.learn_channels.split(',').map(|x| x.trim()).collect();
        for x in &on {
            if !CHANNEL_NAMES.contains(x) && *x != "dtw" {
                return Err(format!("--learn-channels: unknown channel {x:?}"));
            }
        }
        for (c, name) in CHANNEL_NAMES.iter().enumerate() {
            if !on.contains(name) {
                g.channels[c] = vec![0.0];
            }
        }
        if !on.contains(&"dtw") {
            g.dtw = vec![0.0];
        }
        Ok(g)
    }

    /// The cue thresholds: the defaults with the options given.
    pub fn cue_params(&self) -> CueParams {
        let mut c = CueParams::default();
        if let Some(x) = self.cue_window {
            c.window_s = x;
        }
        if let Some(x) = self.cue_turn {
            c.turn_deg_per_s = x;
        }
        if let Some(x) = self.cue_still {
            c.still_speed = x;
        }
        if let Some(x) = self.cue_fast {
            c.fast_speed = x;
        }
        c
    }
}

/// Each clip's per-frame cue codes, from its motion file (the labels CSV's
/// rows, in order). A clip whose cue count differs from its pose count is
/// an error.
pub fn load_cues(labels: &Path, clips: &[EvalClip], cp: &CueParams) -> Result<Vec<Vec<u8>>, String> {
    let rows = read_labels(labels)?;
    let base = labels.parent().unwrap_or(Path::new("."));
    rows.iter()
        .zip(clips)
        .map(|(r, c)| {
            let sk = r.skeleton.as_deref().map(|s| resolve(base, s));
            let opts = pgmotion_core::formats::LoadOptions {
                file_name: Some(r.file.clone()),
                ..Default::default()
            };
            let clip = pgmotion_core::formats::load_path(&resolve(base, &r.file), sk.as_deref(), &opts)
                .map_err(|e| format!("{}: {e}", r.file))?;
            let cues = frame_cues(&clip.motion, cp);
            if cues.len() != c.poses.len() {
                return Err(format!(
                    "{}: {} frames of cues for {} poses",
                    r.file,
                    cues.len(),
                    c.poses.len()
                ));
            }
            Ok(cues)
        })
        .collect()
}

/// What the enhanced mode adds to the report: the index's size and, with
/// `--learn-weights`, the weights learned per fold.
#[derive(Clone, Debug)]
pub struct EnhancedInfo {
    pub size: IndexSize,
    pub learned: Option<(WeightGrid, Vec<LearnedFold>)>,
}

/// The evaluation in the chosen scoring mode, with the enhanced index's
/// size (`None` for the thesis mode).
pub fn evaluate(
    args: &ScoringArgs,
    labels: &Path,
    clips: &[EvalClip],
    cfg: &EvalConfig,
) -> Result<(EvalReport, Option<EnhancedInfo>), String> {
    if args.scoring == "thesis" {
        return Ok((pgmotion_core::eval::evaluate(clips, cfg), None));
    }
    if cfg.segmented {
        return Err("--scoring enhanced counts frames: it does not take --segmented".into());
    }
    let p = args.params()?;
    if let Some(k) = args.learn_weights {
        if k < 1 {
            return Err("--learn-weights needs at least 1 fold (1: learn on all, in-sample)".into());
        }
        let grid = args.grid()?;
        let cues = load_cues(labels, clips, &args.cue_params())?;
        let lc = LearnConfig {
            folds: k,
            fold_seed: args.learn_seed,
            grid: grid.clone(),
            tolerance: args.learn_tolerance,
        };
        let (r, size, folds) = pgmotion_core::enhanced_eval::evaluate_enhanced_cv(clips, &cues, cfg, &p, &lc);
        return Ok((
            r,
            Some(EnhancedInfo {
                size,
                learned: Some((grid, folds)),
            }),
        ));
    }
    let cues = if p.weights[2] > 0.0 {
        load_cues(labels, clips, &args.cue_params())?
    } else {
        vec![Vec::new(); clips.len()]
    };
    let (r, size) = pgmotion_core::enhanced_eval::evaluate_enhanced_with_stats(clips, &cues, cfg, &p);
    Ok((r, Some(EnhancedInfo { size, learned: None })))
}

/// The report as JSON, with `enhanced` (parameters, index size, learned
/// weights) added in the enhanced mode.
pub fn json(args: &ScoringArgs, r: &EvalReport, info: &Option<EnhancedInfo>) -> Result<String, String> {
    let mut v = serde_json::to_value(r).map_err(|e| e.to_string())?;
    if let (Some(e), serde_json::Value::Object(m)) = (info, &mut v) {
        let mut o = serde_json::json!({"params": args.params()?, "cues": args.cue_params(), "index": e.size});
        if let Some((grid, folds)) = &e.learned {
            o["learned"] = serde_json::json!({"grid": grid, "folds": folds});
        }
        m.insert("enhanced".into(), o);
    }
    serde_json::to_string_pretty(&v).map_err(|e| e.to_string())
}

/// The table's extra lines in the enhanced mode.
pub fn table_note(info: &Option<EnhancedInfo>) -> String {
    match info {
        None => String::new(),
        Some(e) => {
            let s = &e.size;
            let parts: Vec<String> = (0..s.channels.len())
                .map(|c| format!("{} {} words / {} postings", s.channels[c], s.words[c], s.postings[c]))
                .collect();
            let mut out = format!(
                "enhanced index: {}; {} alignment poses\n",
                parts.join(", "),
                s.sequence_poses
            );
            if let Some((_, folds)) = &e.learned {
                for f in folds {
                    out.push_str(&format!(
                        "fold {}: {} queries, weights {:?} dtw {} (learned on {} queries, train mAP {:.3}), query ms {:.3}\n",
                        f.fold, f.queries, f.weights, f.dtw_weight, f.train_queries, f.train_map, f.query_ms
                    ));
                }
            }
            out
        }
    }
}
