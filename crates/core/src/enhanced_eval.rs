//! Retrieval evaluation of the `enhanced` scoring ([`crate::enhanced`]),
//! under the same protocol as [`crate::eval::evaluate`]: the same tree
//! build (segments sampled from the build clips), the same queries (every
//! clip of a label with at least `min_label_clips` clips), leave-one-out or
//! include-self, the same metrics and averages.

use crate::enhanced::{clip_words, EnhancedIndex, EnhancedParams, CHANNELS, CHANNEL_NAMES};
use crate::enhanced_learn::{learn_weights_parsimonious, stratified_folds, LearnProblem, WeightGrid};
use crate::eval::{record_query, summarise, BuildFrom, EvalClip, EvalConfig, EvalReport};
use crate::pose::Pose;
use crate::scoring::ClipId;
use crate::segment::{downsample, units};
use crate::vocabtree::VocabTree;
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// Runs the evaluation with the enhanced scoring. `cues[i]` is clip i's
/// per-frame cue codes (or empty: no cue words for it). `cfg.segmented` is
/// not supported (the enhanced words count frames) and `cfg.method` is
/// ignored (the vocabulary is the tree).
pub fn evaluate_enhanced(clips: &[EvalClip], cues: &[Vec<u8>], cfg: &EvalConfig, p: &EnhancedParams) -> EvalReport {
    evaluate_enhanced_with_stats(clips, cues, cfg, p).0
}

/// The size of an enhanced index: per channel, its distinct words and its
/// postings (`(clip, f(m))` entries), and the poses kept for the alignment.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IndexSize {
    pub channels: Vec<String>,
    pub words: Vec<usize>,
    pub postings: Vec<usize>,
    pub sequence_poses: usize,
}

/// What both enhanced evaluations share: the frames, the tree, the
/// population and the queries.
struct Prepared<'a> {
    labels: Vec<&'a str>,
    frames: Vec<Vec<Pose>>,
    cue_frames: Vec<Vec<u8>>,
    build: Vec<usize>,
    populate: Vec<usize>,
    slot_of: Vec<Option<ClipId>>,
    /// Clips that query (their label has at least `min_label_clips` clips).
    queries: Vec<usize>,
    tree: VocabTree,
}

fn prepare<'a>(clips: &'a [EvalClip], cues: &[Vec<u8>], cfg: &EvalConfig) -> Prepared<'a> {
    assert_eq!(clips.len(), cues.len(), "one cue sequence per clip");
    let labels: Vec<&str> = clips.iter().map(|c| c.label.as_str()).collect();
    let frames: Vec<Vec<Pose>> = clips.iter().map(|c| downsample(&c.poses, cfg.frame_step)).collect();
    let cue_frames: Vec<Vec<u8>> = cues
        .iter()
        .map(|c| {
            if cfg.frame_step <= 1 {
                c.clone()
            } else {
                c.iter().step_by(cfg.frame_step).copied().collect()
            }
        })
        .collect();
    let build = cfg.build.select(&labels);
    let populate = cfg.populate.select(&labels);
    let mut label_count: HashMap<&str, usize> = HashMap::new();
    for l in &labels {
        *label_count.entry(l).or_insert(0) += 1;
    }
    let queries = (0..clips.len())
        .filter(|&i| label_count[labels[i]] >= cfg.min_label_clips)
        .collect();
    let mut slot_of: Vec<Option<ClipId>> = vec![None; clips.len()];
    for (k, &c) in populate.iter().enumerate() {
        slot_of[c] = Some(k as ClipId);
    }
    let seq_poses: Vec<Vec<Pose>> = match cfg.build_from {
        BuildFrom::Segments => build
            .iter()
            .map(|&c| units(&frames[c], false).iter().map(|u| u.0).collect())
            .collect(),
        BuildFrom::Frames => build.iter().map(|&c| frames[c].clone()).collect(),
    };
    let tree = VocabTree::build_from_clips(seq_poses.iter().map(|s| s.as_slice()), &cfg.sampling, &cfg.tree);
    Prepared {
        labels,
        frames,
        cue_frames,
        build,
        populate,
        slot_of,
        queries,
        tree,
    }
}

impl Prepared<'_> {
    fn index(&self, p: &EnhancedParams) -> (EnhancedIndex, IndexSize) {
        let mut index = EnhancedIndex::new(p);
        for &c in &self.populate {
            index.insert(clip_words(&self.tree, &self.frames[c], &self.cue_frames[c], p));
        }
        index.refresh();
        let size = IndexSize {
            channels: CHANNEL_NAMES.iter().map(|s| s.to_string()).collect(),
            words: index.words().to_vec(),
            postings: index.total_postings().to_vec(),
            sequence_poses: index
                .live_clips()
                .iter()
                .map(|&c| index.clip_words(c).map_or(0, |w| w.sequence.len()))
                .sum(),
        };
        (index, size)
    }

    /// Query `qi` against the index with parameters `p` (the index scoring
    /// with p's weights): its metrics go into `per_label`.
    fn query(
        &self,
        index: &EnhancedIndex,
        p: &EnhancedParams,
        qi: usize,
        include_self: bool,
        per_label: &mut BTreeMap<String, Vec<(f64, f64, f64, f64)>>,
        skipped: &mut usize,
    ) -> f64 {
        let exclude = if include_self { None } else { self.slot_of[qi] };
        let t = Instant::now();
        let q = clip_words(&self.tree, &self.frames[qi], &self.cue_frames[qi], p);
        let ranking: Vec<ClipId> = index
            .rank(&q)
            .into_iter()
            .map(|x| x.0)
            .filter(|&c| Some(c) != exclude)
            .collect();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let label = self.labels[qi];
        let relevant: Vec<bool> = ranking
            .iter()
            .map(|&c| self.labels[self.populate[c as usize]] == label)
            .collect();
        record_query(per_label, label, &relevant, ms, skipped);
        ms
    }

    fn report(
        &self,
        cfg: &EvalConfig,
        index: &EnhancedIndex,
        per_label: &BTreeMap<String, Vec<(f64, f64, f64, f64)>>,
        skipped: usize,
        build_ms: f64,
    ) -> EvalReport {
        let (labels_out, average, query_average) = summarise(per_label);
        EvalReport {
            config: cfg.clone(),
            labels: labels_out,
            average,
            query_average,
            clips: self.labels.len(),
            build_clips: self.build.len(),
            populated_clips: self.populate.len(),
            populated_units: self.populate.iter().map(|&c| self.frames[c].len() as u64).sum(),
            skipped_queries: skipped,
            vocabulary_nodes: index.words().iter().sum(),
            tree_stats: Some(self.tree.stats.clone()),
            build_ms,
        }
    }
}

/// [`evaluate_enhanced`], with the size of the index it built.
pub fn evaluate_enhanced_with_stats(
    clips: &[EvalClip],
    cues: &[Vec<u8>],
    cfg: &EvalConfig,
    p: &EnhancedParams,
) -> (EvalReport, IndexSize) {
    let t0 = Instant::now();
    let prep = prepare(clips, cues, cfg);
    let (index, size) = prep.index(p);
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut per_label = BTreeMap::new();
    let mut skipped = 0usize;
    for &qi in &prep.queries {
        let _ = prep.query(&index, p, qi, cfg.include_self, &mut per_label, &mut skipped);
    }
    (prep.report(cfg, &index, &per_label, skipped, build_ms), size)
}

/// The weights learned for one fold of [`evaluate_enhanced_cv`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnedFold {
    pub fold: usize,
    /// Queries of this fold (scored with the weights below).
    pub queries: usize,
    /// Training queries (the other folds' clips) the weights were chosen on.
    pub train_queries: usize,
    pub weights: [f64; CHANNELS],
    pub dtw_weight: f64,
    /// mAP (mean over labels) of the training queries among the training
    /// clips with these weights.
    pub train_map: f64,
    /// Mean query time of the fold's queries (ms).
    pub query_ms: f64,
}

/// How [`evaluate_enhanced_cv`] learns.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnConfig {
    /// Folds (1: learn on all the clips, in-sample).
    pub folds: usize,
    /// 0: each label's clips dealt into the folds in order; else shuffled.
    pub fold_seed: u64,
    pub grid: WeightGrid,
    /// Parsimony tolerance of the learner (0: the best point).
    pub tolerance: f64,
}

impl Default for LearnConfig {
    /// 5 folds in file order, the default grid, no tolerance.
    fn default() -> Self {
        LearnConfig {
            folds: 5,
            fold_seed: 0,
            grid: WeightGrid::default(),
            tolerance: 0.0,
        }
    }
}

/// The enhanced evaluation with **learned channel weights**, by k-fold
/// cross-validation over the labels ([`crate::enhanced_learn`]): the clips
/// are dealt into `folds` folds per label (in file order, or shuffled by
/// `fold_seed` ≠ 0); for each fold the weights
/// (α per channel and β) are chosen from `grid` on the *other* folds only
/// (their clips query the index restricted to their clips, leave-one-out,
/// mAP averaged over labels), and the fold's own queries are then ranked
/// against the whole index with those weights. No query's ranking is scored
/// with weights chosen on its own label relations.
///
/// Everything else is `p` (tf, depths, phases, dtw_len) and the index is the
/// one [`evaluate_enhanced`] builds (tree and statistics never see labels).
/// With `tolerance` > 0 the learner keeps the grid point with the fewest
/// channels on among those within `tolerance` of the best training mAP
/// ([`crate::enhanced_learn::learn_weights_parsimonious`]).
/// With `folds` = 1 the weights are learned on all the clips and the clips
/// are scored with them: in-sample, for learning weights to use elsewhere.
pub fn evaluate_enhanced_cv(
    clips: &[EvalClip],
    cues: &[Vec<u8>],
    cfg: &EvalConfig,
    p: &EnhancedParams,
    lc: &LearnConfig,
) -> (EvalReport, IndexSize, Vec<LearnedFold>) {
    let (folds, fold_seed, grid, tolerance) = (lc.folds, lc.fold_seed, &lc.grid, lc.tolerance);
    assert!(folds >= 1, "at least one fold");
    // One fold: the weights are learned on every labelled clip and the same
    // clips are then scored with them — in-sample, not an evaluation; it is
    // how weights are learned for use on other data.
    let trains = |fold: usize, f: usize| folds == 1 || fold != f;
    let t0 = Instant::now();
    let prep = prepare(clips, cues, cfg);
    // Every channel the grid can turn on is indexed (weight 1 for now).
    let mut p_all = p.clone();
    p_all.weights = grid.channels_on();
    p_all.dtw_weight = if grid.dtw_on() { 1.0 } else { 0.0 };
    let (index, size) = prep.index(&p_all);
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let fold_of = stratified_folds(&prep.labels, folds, fold_seed);
    // Unweighted parts of every query against every slot.
    let parts: Vec<Vec<[f64; CHANNELS + 1]>> = prep
        .queries
        .iter()
        .map(|&qi| {
            let q = clip_words(&prep.tree, &prep.frames[qi], &prep.cue_frames[qi], &p_all);
            index.score_parts(&q)
        })
        .collect();
    let slot_clip: Vec<usize> = prep.populate.clone();
    let mut per_label = BTreeMap::new();
    let mut skipped = 0usize;
    let mut learned = Vec::new();
    for f in 0..folds {
        let problem = LearnProblem {
            queries: prep
                .queries
                .iter()
                .enumerate()
                .filter(|&(_, &qi)| trains(fold_of[qi], f))
                .map(|(k, &qi)| (prep.labels[qi], prep.slot_of[qi], &parts[k][..]))
                .collect(),
            slots: slot_clip
                .iter()
                .map(|&c| trains(fold_of[c], f).then_some(prep.labels[c]))
                .collect(),
        };
        let (w, beta, train_map) = learn_weights_parsimonious(&problem, grid, tolerance);
        let mut pf = p.clone();
        pf.weights = w;
        pf.dtw_weight = beta;
        // The fold's queries go to an index built with the learned weights,
        // as an index created with them would be (its rankings are those of
        // the reweighted index, to the bit: see the enhanced tests; its
        // query times are those of the deployed index).
        let (index, _) = prep.index(&pf);
        let mut n = 0;
        let mut ms = 0.0;
        for &qi in prep.queries.iter().filter(|&&qi| fold_of[qi] == f) {
            ms += prep.query(&index, &pf, qi, cfg.include_self, &mut per_label, &mut skipped);
            n += 1;
        }
        learned.push(LearnedFold {
            fold: f,
            queries: n,
            train_queries: problem.queries.len(),
            weights: w,
            dtw_weight: beta,
            train_map,
            query_ms: ms / n.max(1) as f64,
        });
    }
    (prep.report(cfg, &index, &per_label, skipped, build_ms), size, learned)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enhanced_learn::WeightGrid;
    use crate::eval::evaluate;

    #[test]
    fn thesis_parameters_give_the_thesis_figures() {
        // Labels that differ only in order: the thesis cannot tell them apart.
        let mut clips = vec![];
        let mut cues = vec![];
        for i in 0..8u64 {
            let a: Vec<u64> = [1u64, 1, 2, 2, 4, 4, 8].repeat(6 + i as usize % 3);
            let mut b = a.clone();
            b.reverse();
            for (lab, bits) in [("fwd", a), ("rev", b)] {
                clips.push(EvalClip {
                    key: format!("{lab}{i}"),
                    label: lab.into(),
                    poses: bits
                        .iter()
                        .map(|&x| Pose::from_bits_truncate(x << 30 | (i % 2)))
                        .collect(),
                });
                cues.push(vec![]);
            }
        }
        let cfg = EvalConfig::default();
        let thesis = evaluate(&clips, &cfg);
        let same = evaluate_enhanced(&clips, &cues, &cfg, &EnhancedParams::thesis());
        assert_eq!(thesis.labels.len(), same.labels.len());
        for (l, s) in &thesis.labels {
            let e = &same.labels[l];
            assert!(
                (s.map - e.map).abs() < 1e-12 && (s.rank_score - e.rank_score).abs() < 1e-12,
                "{l}"
            );
        }
        let p = EnhancedParams {
            weights: [0.0, 1.0, 0.0, 0.0],
            ngram_depth: 30,
            ..EnhancedParams::default()
        };
        let enh = evaluate_enhanced(&clips, &cues, &cfg, &p);
        assert!(
            enh.average.map > thesis.average.map + 0.2,
            "{} vs {}",
            enh.average.map,
            thesis.average.map
        );
        // Learned weights: every query scored once, by the weights of its
        // fold, and the learner finds the order channels.
        let grid = WeightGrid {
            channels: [vec![0.0, 1.0], vec![0.0, 1.0], vec![0.0], vec![0.0, 1.0]],
            dtw: vec![0.0, 10.0],
        };
        let base = EnhancedParams {
            ngram_depth: 30,
            ..EnhancedParams::default()
        };
        let (cv, _, folds) = evaluate_enhanced_cv(
            &clips,
            &cues,
            &cfg,
            &base,
            &LearnConfig {
                folds: 4,
                grid,
                ..LearnConfig::default()
            },
        );
        assert_eq!(folds.len(), 4);
        assert_eq!(folds.iter().map(|f| f.queries).sum::<usize>(), clips.len());
        assert_eq!(cv.query_average.queries, clips.len());
        for f in &folds {
            assert_eq!(f.queries + f.train_queries, clips.len());
            assert!(f.weights[1] > 0.0 || f.weights[3] > 0.0 || f.dtw_weight > 0.0, "{f:?}");
        }
        assert!(cv.average.map > thesis.average.map + 0.2);
    }
}
