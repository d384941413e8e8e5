//! Retrieval evaluation of the `enhanced` scoring ([`crate::enhanced`]),
//! under the same protocol as [`crate::eval::evaluate`]: the same tree
//! build (segments sampled from the build clips), the same queries (every
//! clip of a label with at least `min_label_clips` clips), leave-one-out or
//! include-self, the same metrics and averages.

use crate::enhanced::{clip_words, EnhancedIndex, EnhancedParams, CHANNEL_NAMES};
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

/// [`evaluate_enhanced`], with the size of the index it built.
pub fn evaluate_enhanced_with_stats(
    clips: &[EvalClip],
    cues: &[Vec<u8>],
    cfg: &EvalConfig,
    p: &EnhancedParams,
) -> (EvalReport, IndexSize) {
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
    let mut slot_of: Vec<Option<ClipId>> = vec![None; clips.len()];
    for (k, &c) in populate.iter().enumerate() {
        slot_of[c] = Some(k as ClipId);
    }
    let t0 = Instant::now();
    let seq_poses: Vec<Vec<Pose>> = match cfg.build_from {
        BuildFrom::Segments => build
            .iter()
            .map(|&c| units(&frames[c], false).iter().map(|u| u.0).collect())
            .collect(),
        BuildFrom::Frames => build.iter().map(|&c| frames[c].clone()).collect(),
    };
    let tree = VocabTree::build_from_clips(seq_poses.iter().map(|s| s.as_slice()), &cfg.sampling, &cfg.tree);
    let mut index = EnhancedIndex::new(p);
    for &c in &populate {
        index.insert(clip_words(&tree, &frames[c], &cue_frames[c], p));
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
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;

    let mut per_label: BTreeMap<String, Vec<(f64, f64, f64, f64)>> = BTreeMap::new();
    let mut skipped = 0usize;
    for (qi, clip) in clips.iter().enumerate() {
        if label_count[clip.label.as_str()] < cfg.min_label_clips {
            continue;
        }
        let exclude = if cfg.include_self { None } else { slot_of[qi] };
        let t = Instant::now();
        let q = clip_words(&tree, &frames[qi], &cue_frames[qi], p);
        let ranking: Vec<ClipId> = index
            .rank(&q)
            .into_iter()
            .map(|x| x.0)
            .filter(|&c| Some(c) != exclude)
            .collect();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let relevant: Vec<bool> = ranking
            .iter()
            .map(|&c| labels[populate[c as usize]] == clip.label)
            .collect();
        record_query(&mut per_label, &clip.label, &relevant, ms, &mut skipped);
    }
    let (labels_out, average, query_average) = summarise(&per_label);
    let report = EvalReport {
        config: cfg.clone(),
        labels: labels_out,
        average,
        query_average,
        clips: clips.len(),
        build_clips: build.len(),
        populated_clips: populate.len(),
        populated_units: populate.iter().map(|&c| frames[c].len() as u64).sum(),
        skipped_queries: skipped,
        vocabulary_nodes: index.words().iter().sum(),
        tree_stats: Some(tree.stats.clone()),
        build_ms,
    };
    (report, size)
}

#[cfg(test)]
mod tests {
    use super::*;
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
    }
}
