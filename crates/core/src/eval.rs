//! In-memory retrieval evaluation: build a vocabulary from some clips,
//! populate an index with some clips, let every clip of every label with
//! enough clips query it, and report the thesis's rank-weighted score, mAP
//! and precision at 10 per label and on average.
//!
//! # Protocol
//!
//! * **Clips** come with a key (their file), a label and their poses, in a
//!   fixed order (the labels CSV's). Each clip's poses are first
//!   downsampled (`frame_step`, 1 = all frames) and then turned into units
//!   (segmented or not, [`crate::segment::units`]).
//! * **Build frames**: by default ([`BuildFrom::Segments`]) the [`Sampling`]
//!   rule runs over each build clip's *segment* sequence (runs of identical
//!   consecutive poses collapsed), with segmentation on or off: so a clip
//!   of L segments gives every k-th segment, k = clamp(⌊L/20⌋, 1, 10), and
//!   a pose held still counts once. [`BuildFrom::Frames`] samples the frames
//!   instead (held poses count by duration). On hdm05-train and
//!   bandai-namco-1 segments build the better tree (see
//!   docs/retrieval-report.md).
//! * **Build set** and **population** are each a [`Selection`] of the
//!   clips: all, the first N, N per label (the first N of each label), or N
//!   drawn by a seeded shuffle. The tree is built from the build set's
//!   segments or frames (below); the index holds the population.
//! * **Queries**: every clip whose label has at least `min_label_clips`
//!   clips in the whole clip list, whether populated or not. R is the number
//!   of populated clips with the query's label; by default (leave-one-out)
//!   the query's own entry, when populated, is removed from its ranking and
//!   from R. With `include_self` it stays, as in the thesis. A query with
//!   R = 0 is skipped (counted in `skipped_queries`).
//! * **Statistics** N, N_i are those of the whole population (the query's
//!   own clip included when populated): leave-one-out removes the entry from
//!   the ranking, it does not rebuild the index.
//! * **Averages**: per label, the mean over its queries; `average` is the
//!   mean over labels (each label weighs the same), and `query_average` the
//!   mean over all queries.
//! * **Query time**: wall time of one query from its units to its full
//!   ranking (descent, scoring, sorting), in milliseconds.
//!
//! # Methods
//!
//! * [`Method::Tree`]: the vocabulary tree with the IDF-L1 score.
//! * [`Method::Flat`]: the flat vocabulary (every distinct pose of the build
//!   set's units a word; a pose outside it reaches no node), same score.
//! * [`Method::NearestNeighbour`]: exhaustive frame-level Hamming
//!   nearest-neighbour voting. Each query unit finds the populated units at
//!   the smallest Hamming distance (the query's own clip excluded under
//!   leave-one-out) and gives its count as votes, split equally among the
//!   distinct clips holding such a unit. Clips rank by votes, descending,
//!   then by id.

use crate::ap::splitmix64;
use crate::features::FeatureSet;
use crate::metrics::query_metrics;
use crate::pose::Pose;
use crate::scoring::{node_counts, ClipId, FastScorer, FlatVocabulary, MemIndex, Vocabulary};
use crate::segment::{downsample, units};
use crate::vocabtree::{BuildStats, Sampling, TreeParams, VocabTree};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// One clip of the evaluation.
#[derive(Clone, Debug)]
pub struct EvalClip {
    /// Its key (the file as the labels CSV names it).
    pub key: String,
    /// Its label.
    pub label: String,
    /// Every frame's pose.
    pub poses: Vec<Pose>,
}

/// Which clips a role takes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Selection {
    /// Every clip.
    All,
    /// The first N clips, in list order.
    First(usize),
    /// The first N clips of each label (all of a label with fewer).
    PerLabel(usize),
    /// N clips drawn by a shuffle seeded with `seed`, kept in list order.
    Random { n: usize, seed: u64 },
}

impl Selection {
    /// Parses `all`, `first:N`, `per-label:N`, `random:N[:SEED]`.
    pub fn parse(s: &str) -> Result<Selection, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let num = |x: &str| {
            x.parse::<u64>()
                .map_err(|_| format!("bad number {x:?} in selection {s:?}"))
        };
        match parts.as_slice() {
            ["all"] => Ok(Selection::All),
            ["first", n] => Ok(Selection::First(num(n)? as usize)),
            ["per-label", n] => Ok(Selection::PerLabel(num(n)? as usize)),
            ["random", n] => Ok(Selection::Random {
                n: num(n)? as usize,
                seed: 0,
            }),
            ["random", n, seed] => Ok(Selection::Random {
                n: num(n)? as usize,
                seed: num(seed)?,
            }),
            _ => Err(format!(
                "selection {s:?}: expected all, first:N, per-label:N or random:N[:SEED]"
            )),
        }
    }

    /// The selected indices into `labels`, ascending.
    pub fn select(&self, labels: &[&str]) -> Vec<usize> {
        let n = labels.len();
        match self {
            Selection::All => (0..n).collect(),
            Selection::First(k) => (0..n.min(*k)).collect(),
            Selection::PerLabel(k) => {
                let mut seen: HashMap<&str, usize> = HashMap::new();
                (0..n)
                    .filter(|&i| {
                        let c = seen.entry(labels[i]).or_insert(0);
                        *c += 1;
                        *c <= *k
                    })
                    .collect()
            }
            Selection::Random { n: k, seed } => {
                let mut idx: Vec<usize> = (0..n).collect();
                let mut state = *seed;
                for i in (1..n).rev() {
                    state = splitmix64(state);
                    let j = (state % (i as u64 + 1)) as usize;
                    idx.swap(i, j);
                }
                let mut v: Vec<usize> = idx.into_iter().take(*k).collect();
                v.sort_unstable();
                v
            }
        }
    }
}

/// The retrieval method evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Vocabulary tree, IDF-L1.
    Tree,
    /// Flat vocabulary, IDF-L1.
    Flat,
    /// Exhaustive frame-level Hamming nearest-neighbour voting.
    NearestNeighbour,
}

/// What sequence of a build clip the [`Sampling`] rule samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BuildFrom {
    /// The clip's segments (runs of identical consecutive poses collapsed,
    /// [`crate::segment::segment`]), whatever `segmented` says: every pose
    /// change contributes, a pose held for 100 frames counts once.
    #[default]
    Segments,
    /// The clip's frames (after `frame_step`): long-held poses weigh more.
    Frames,
}

/// The evaluation's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    pub method: Method,
    pub build: Selection,
    pub populate: Selection,
    /// Adaptive segmentation, for database clips and queries alike.
    pub segmented: bool,
    /// Keep every `frame_step`-th frame (1 = all).
    pub frame_step: usize,
    pub min_label_clips: usize,
    pub include_self: bool,
    pub sampling: Sampling,
    /// Whether build frames are sampled from segments (default) or frames.
    #[serde(default)]
    pub build_from: BuildFrom,
    pub tree: TreeParams,
    /// The features the index keeps: every pose (build, population and
    /// queries) is projected onto them first, as an index created
    /// `WITH (features = …)` does. Default: `whole_body` (no projection).
    #[serde(default)]
    pub features: FeatureSet,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            method: Method::Tree,
            build: Selection::All,
            populate: Selection::All,
            segmented: false,
            frame_step: 1,
            min_label_clips: 5,
            include_self: false,
            sampling: Sampling::default(),
            build_from: BuildFrom::Segments,
            tree: TreeParams::default(),
            features: FeatureSet::WHOLE_BODY,
        }
    }
}

/// Metrics averaged over a set of queries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub queries: usize,
    pub rank_score: f64,
    pub map: f64,
    pub p_at_10: f64,
    pub query_ms: f64,
}

/// The evaluation's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub config: EvalConfig,
    /// Per label, the mean over its queries.
    pub labels: BTreeMap<String, Summary>,
    /// Mean over labels.
    pub average: Summary,
    /// Mean over queries.
    pub query_average: Summary,
    pub clips: usize,
    pub build_clips: usize,
    pub populated_clips: usize,
    /// Units (frames or segments) in the population.
    pub populated_units: u64,
    pub skipped_queries: usize,
    /// Vocabulary size (tree nodes or flat words; 0 for NN voting).
    pub vocabulary_nodes: usize,
    pub tree_stats: Option<BuildStats>,
    pub build_ms: f64,
}

/// Runs the evaluation.
pub fn evaluate(clips: &[EvalClip], cfg: &EvalConfig) -> EvalReport {
    let labels: Vec<&str> = clips.iter().map(|c| c.label.as_str()).collect();
    let seqs: Vec<Vec<(Pose, u32)>> = clips
        .iter()
        .map(|c| {
            units(
                &downsample(&cfg.features.project_all(&c.poses), cfg.frame_step),
                cfg.segmented,
            )
        })
        .collect();
    let build = cfg.build.select(&labels);
    let populate = cfg.populate.select(&labels);
    let mut label_count: HashMap<&str, usize> = HashMap::new();
    for l in &labels {
        *label_count.entry(l).or_insert(0) += 1;
    }
    // Position in the index of each populated clip.
    let mut slot_of: Vec<Option<ClipId>> = vec![None; clips.len()];
    for (k, &c) in populate.iter().enumerate() {
        slot_of[c] = Some(k as ClipId);
    }
    let t0 = Instant::now();
    let mut tree_stats = None;
    let engine = match cfg.method {
        Method::Tree => {
            let seq_poses: Vec<Vec<Pose>> = match cfg.build_from {
                BuildFrom::Segments => build.iter().map(|&c| seqs[c].iter().map(|u| u.0).collect()).collect(),
                BuildFrom::Frames => build
                    .iter()
                    .map(|&c| downsample(&cfg.features.project_all(&clips[c].poses), cfg.frame_step))
                    .collect(),
            };
            let tree = VocabTree::build_from_clips(seq_poses.iter().map(|s| s.as_slice()), &cfg.sampling, &cfg.tree);
            tree_stats = Some(tree.stats.clone());
            Engine::index(Box::new(tree), &populate, &seqs)
        }
        Method::Flat => {
            let vocab = FlatVocabulary::new(build.iter().flat_map(|&c| seqs[c].iter().map(|u| u.0)));
            Engine::index(Box::new(vocab), &populate, &seqs)
        }
        Method::NearestNeighbour => Engine::nn(&populate, &seqs),
    };
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let vocabulary_nodes = match &engine {
        Engine::Index { vocab, .. } => vocab.num_nodes(),
        Engine::Nn { .. } => 0,
    };

    let mut per_label: BTreeMap<String, Vec<(f64, f64, f64, f64)>> = BTreeMap::new();
    let mut skipped = 0usize;
    let mut scorer = FastScorer::new();
    for (qi, clip) in clips.iter().enumerate() {
        if label_count[clip.label.as_str()] < cfg.min_label_clips {
            continue;
        }
        let own = slot_of[qi];
        let exclude = if cfg.include_self { None } else { own };
        let t = Instant::now();
        let ranking = engine.rank(&seqs[qi], exclude, &mut scorer);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let relevant: Vec<bool> = ranking
            .iter()
            .map(|&c| labels[populate[c as usize]] == clip.label)
            .collect();
        record_query(&mut per_label, &clip.label, &relevant, ms, &mut skipped);
    }
    let (labels_out, average, query_average) = summarise(&per_label);
    EvalReport {
        config: cfg.clone(),
        labels: labels_out,
        average,
        query_average,
        clips: clips.len(),
        build_clips: build.len(),
        populated_clips: populate.len(),
        populated_units: populate
            .iter()
            .map(|&c| seqs[c].iter().map(|u| u.1 as u64).sum::<u64>())
            .sum(),
        skipped_queries: skipped,
        vocabulary_nodes,
        tree_stats,
        build_ms,
    }
}

/// One body part's label of a label composed per part, `upper=wave_right;lower=walk`
/// (parts separated by `;`, each `part=label`): `label_part(l, "upper")` is
/// `wave_right`. A label without `=` has no parts and is returned whole; a composed
/// label without the part asked for is an error.
pub fn label_part<'a>(label: &'a str, part: &str) -> Result<&'a str, String> {
    if !label.contains('=') {
        return Ok(label);
    }
    label
        .split(';')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| k.trim() == part)
        .map(|(_, v)| v.trim())
        .ok_or_else(|| format!("label {label:?} has no part {part:?}"))
}

/// Adds one query's metrics `(rank score, AP, P@10, ms)` under its label,
/// from its ranking's relevance flags (a query with no relevant clip: skipped).
pub fn record_query(
    per_label: &mut BTreeMap<String, Vec<(f64, f64, f64, f64)>>,
    label: &str,
    relevant: &[bool],
    ms: f64,
    skipped: &mut usize,
) {
    let r = relevant.iter().filter(|&&b| b).count();
    match query_metrics(relevant, r) {
        Some(m) => {
            per_label
                .entry(label.to_string())
                .or_default()
                .push((m.rank_score, m.average_precision, m.p_at_10, ms))
        }
        None => *skipped += 1,
    }
}

/// Per-query metrics `(rank score, AP, P@10, ms)` grouped by label, summarised:
/// the mean per label, the mean over labels, and the mean over queries.
pub fn summarise(
    per_label: &BTreeMap<String, Vec<(f64, f64, f64, f64)>>,
) -> (BTreeMap<String, Summary>, Summary, Summary) {
    let mean = |v: &[(f64, f64, f64, f64)]| -> Summary {
        let n = v.len().max(1) as f64;
        Summary {
            queries: v.len(),
            rank_score: v.iter().map(|x| x.0).sum::<f64>() / n,
            map: v.iter().map(|x| x.1).sum::<f64>() / n,
            p_at_10: v.iter().map(|x| x.2).sum::<f64>() / n,
            query_ms: v.iter().map(|x| x.3).sum::<f64>() / n,
        }
    };
    let labels_out: BTreeMap<String, Summary> = per_label.iter().map(|(l, v)| (l.clone(), mean(v))).collect();
    let nl = labels_out.len().max(1) as f64;
    let average = Summary {
        queries: labels_out.values().map(|s| s.queries).sum(),
        rank_score: labels_out.values().map(|s| s.rank_score).sum::<f64>() / nl,
        map: labels_out.values().map(|s| s.map).sum::<f64>() / nl,
        p_at_10: labels_out.values().map(|s| s.p_at_10).sum::<f64>() / nl,
        query_ms: labels_out.values().map(|s| s.query_ms).sum::<f64>() / nl,
    };
    let all: Vec<(f64, f64, f64, f64)> = per_label.values().flatten().copied().collect();
    (labels_out, average, mean(&all))
}

enum Engine {
    Index {
        vocab: Box<dyn VocabularyObj>,
        index: MemIndex,
        live: Vec<ClipId>,
    },
    Nn {
        poses: Vec<(u64, Vec<ClipId>)>,
    },
}

/// Object-safe view of a [`Vocabulary`].
trait VocabularyObj {
    fn num_nodes(&self) -> usize;
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>);
}

impl<T: Vocabulary> VocabularyObj for T {
    fn num_nodes(&self) -> usize {
        Vocabulary::num_nodes(self)
    }
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>) {
        Vocabulary::nodes_into(self, pose, out)
    }
}

impl Vocabulary for dyn VocabularyObj {
    fn num_nodes(&self) -> usize {
        VocabularyObj::num_nodes(self)
    }
    fn nodes_into(&self, pose: Pose, out: &mut Vec<u32>) {
        VocabularyObj::nodes_into(self, pose, out)
    }
}

impl Engine {
    fn index(vocab: Box<dyn VocabularyObj>, populate: &[usize], seqs: &[Vec<(Pose, u32)>]) -> Engine {
        let mut index = MemIndex::new(vocab.num_nodes());
        for &c in populate {
            index.insert(node_counts(vocab.as_ref(), &seqs[c]));
        }
        index.refresh();
        let live = index.live_clips();
        Engine::Index { vocab, index, live }
    }

    fn nn(populate: &[usize], seqs: &[Vec<(Pose, u32)>]) -> Engine {
        let mut m: HashMap<u64, Vec<ClipId>> = HashMap::new();
        for (k, &c) in populate.iter().enumerate() {
            for u in &seqs[c] {
                let v = m.entry(u.0.bits()).or_default();
                if v.last() != Some(&(k as ClipId)) {
                    v.push(k as ClipId);
                }
            }
        }
        let mut poses: Vec<(u64, Vec<ClipId>)> = m.into_iter().collect();
        poses.sort_unstable_by_key(|p| p.0);
        for p in &mut poses {
            p.1.sort_unstable();
            p.1.dedup();
        }
        Engine::Nn { poses }
    }

    /// The ranking (index slots, best first) for a query, without `exclude`.
    fn rank(&self, query: &[(Pose, u32)], exclude: Option<ClipId>, scorer: &mut FastScorer) -> Vec<ClipId> {
        match self {
            Engine::Index { vocab, index, live } => {
                let q = node_counts(vocab.as_ref(), query);
                let r = scorer.rank(index, &q, live);
                r.into_iter().map(|x| x.0).filter(|&c| Some(c) != exclude).collect()
            }
            Engine::Nn { poses } => {
                let n = poses
                    .iter()
                    .flat_map(|p| p.1.iter())
                    .max()
                    .map_or(0, |&m| m as usize + 1);
                let mut votes = vec![0f64; n];
                let mut by_pose: HashMap<u64, u64> = HashMap::new();
                for &(p, c) in query {
                    *by_pose.entry(p.bits()).or_insert(0) += c as u64;
                }
                let mut tied: Vec<ClipId> = Vec::new();
                for (qp, cnt) in by_pose {
                    let mut best = u32::MAX;
                    tied.clear();
                    for (p, cl) in poses {
                        let d = (p ^ qp).count_ones();
                        if d > best {
                            continue;
                        }
                        let usable = cl.iter().any(|&c| Some(c) != exclude);
                        if !usable {
                            continue;
                        }
                        if d < best {
                            best = d;
                            tied.clear();
                        }
                        tied.extend(cl.iter().copied().filter(|&c| Some(c) != exclude));
                    }
                    tied.sort_unstable();
                    tied.dedup();
                    if !tied.is_empty() {
                        let share = cnt as f64 / tied.len() as f64;
                        for &c in &tied {
                            votes[c as usize] += share;
                        }
                    }
                }
                let mut order: Vec<ClipId> = (0..n as ClipId).filter(|&c| Some(c) != exclude).collect();
                order.sort_by(|&a, &b| {
                    votes[b as usize]
                        .partial_cmp(&votes[a as usize])
                        .unwrap()
                        .then(a.cmp(&b))
                });
                order
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(key: &str, label: &str, bits: &[u64]) -> EvalClip {
        EvalClip {
            key: key.into(),
            label: label.into(),
            poses: bits.iter().map(|&b| Pose::from_bits(b).unwrap()).collect(),
        }
    }

    #[test]
    fn selections() {
        let labels = ["a", "a", "b", "a", "b", "c"];
        assert_eq!(Selection::All.select(&labels), vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(Selection::First(2).select(&labels), vec![0, 1]);
        assert_eq!(Selection::PerLabel(1).select(&labels), vec![0, 2, 5]);
        let r = Selection::Random { n: 3, seed: 7 }.select(&labels);
        assert_eq!(r.len(), 3);
        assert_eq!(r, Selection::Random { n: 3, seed: 7 }.select(&labels));
        assert_eq!(Selection::parse("per-label:4").unwrap(), Selection::PerLabel(4));
        assert_eq!(
            Selection::parse("random:5:9").unwrap(),
            Selection::Random { n: 5, seed: 9 }
        );
        assert!(Selection::parse("some").is_err());
    }

    #[test]
    fn separable_labels_score_perfectly() {
        // Two labels whose clips use disjoint poses.
        let mut clips = vec![];
        for i in 0..6u64 {
            clips.push(clip(&format!("a{i}"), "a", &[1, 1, 2, 3 + (i % 2), 1, 2]));
            clips.push(clip(
                &format!("b{i}"),
                "b",
                &[1 << 20, 1 << 21, 1 << 22, (1 << 23) + i % 2],
            ));
        }
        for method in [Method::Tree, Method::Flat, Method::NearestNeighbour] {
            let cfg = EvalConfig {
                method,
                ..EvalConfig::default()
            };
            let r = evaluate(&clips, &cfg);
            assert_eq!(r.average.queries, 12);
            assert!(
                (r.average.rank_score - 1.0).abs() < 1e-12,
                "{method:?}: {:?}",
                r.average
            );
            assert!((r.average.map - 1.0).abs() < 1e-12);
            assert!((r.average.p_at_10 - 0.5).abs() < 1e-12);
        }
        // Labels below min_label_clips do not query.
        let cfg = EvalConfig {
            min_label_clips: 7,
            ..EvalConfig::default()
        };
        assert_eq!(evaluate(&clips, &cfg).average.queries, 0);
    }

    #[test]
    fn label_parts() {
        assert_eq!(label_part("upper=wave_right;lower=walk", "upper"), Ok("wave_right"));
        assert_eq!(label_part("upper=wave_right; lower = walk", "lower"), Ok("walk"));
        assert_eq!(label_part("walk", "upper"), Ok("walk"));
        assert!(label_part("upper=wave_right", "lower")
            .unwrap_err()
            .contains("no part \"lower\""));
    }

    #[test]
    fn features_project_every_pose() {
        // Labels told apart only by F1 (a) vs F2 (b); F21 is noise shared at random.
        let mut clips = vec![];
        for i in 0..6u64 {
            let noise = |k: u64| (i * 7 + k).is_multiple_of(3) as u64 * (1 << 20);
            clips.push(clip(&format!("a{i}"), "a", &[1 | noise(0), 1 | noise(1), 1 << 20]));
            clips.push(clip(&format!("b{i}"), "b", &[2 | noise(2), 2 | noise(3), 1 << 20]));
        }
        let with = |features: &str, clips: &[EvalClip]| {
            let cfg = EvalConfig {
                features: FeatureSet::parse(features).unwrap(),
                ..EvalConfig::default()
            };
            evaluate(clips, &cfg)
        };
        // Only the noise feature kept: the labels cannot be told apart.
        let noise_only = with("F21", &clips);
        assert!(noise_only.average.rank_score < 0.9, "{:?}", noise_only.average);
        // The telling features kept: perfect, as a whole-body run over masked clips.
        let hands = with("F1,F2", &clips);
        assert!((hands.average.rank_score - 1.0).abs() < 1e-12, "{:?}", hands.average);
        let set = FeatureSet::parse("F1,F2").unwrap();
        let masked: Vec<EvalClip> = clips
            .iter()
            .map(|c| EvalClip {
                poses: set.project_all(&c.poses),
                ..c.clone()
            })
            .collect();
        let plain = with("whole_body", &masked);
        let metrics = |r: &EvalReport| -> Vec<(String, f64, f64, f64)> {
            r.labels
                .iter()
                .map(|(k, v)| (k.clone(), v.rank_score, v.map, v.p_at_10))
                .collect()
        };
        assert_eq!(metrics(&plain), metrics(&hands));
    }
}
