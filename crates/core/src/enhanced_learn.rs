//! Learning the enhanced scoring's channel weights from labelled clips (an
//! explicit step, issue 15): α per channel and the alignment's β are chosen
//! from a small grid ([`WeightGrid`]) to maximise the mAP (mean over labels)
//! of the labelled clips querying each other, leave-one-out.
//!
//! The learner sees only the unweighted parts of each (query, clip) pair
//! ([`crate::enhanced::EnhancedIndex::score_parts`]) and the labels of the
//! clips it is given; the score it produces is the ordinary enhanced pair
//! score with the chosen weights ([`crate::enhanced::combine`]), so an index
//! built with those weights reproduces it exactly. In an evaluation the
//! learner is only ever given the clips outside the fold being evaluated
//! ([`crate::enhanced_eval::evaluate_enhanced_cv`]).

use crate::enhanced::{combine, CHANNELS};
use crate::metrics::average_precision;
use crate::scoring::{rank_key, ClipId};
use std::collections::{BTreeMap, HashMap};

/// The values tried per channel weight (nodes, n-grams, cues, phases) and
/// for β (alignment); every combination is tried, in this order (the first
/// of equal mAPs is kept), except all zero.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WeightGrid {
    pub channels: [Vec<f64>; CHANNELS],
    pub dtw: Vec<f64>,
}

impl Default for WeightGrid {
    /// Nodes off or 1 (the scale is free), n-grams 0 / ½ / 1, cues 0 … 8 in
    /// powers of 2, phases 0 / ½ / 1 / 2, β 0 / 5 / 10 / 20 / 40 (a DTW value is
    /// about a tenth of a channel score). Fixed before any learning run.
    fn default() -> Self {
        WeightGrid {
            channels: [
                vec![0.0, 1.0],
                vec![0.0, 0.5, 1.0],
                vec![0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0],
                vec![0.0, 0.5, 1.0, 2.0],
            ],
            dtw: vec![0.0, 5.0, 10.0, 20.0, 40.0],
        }
    }
}

impl WeightGrid {
    /// 1 for every channel some grid point turns on, else 0.
    pub fn channels_on(&self) -> [f64; CHANNELS] {
        let mut w = [0.0; CHANNELS];
        for (c, v) in self.channels.iter().enumerate() {
            if v.iter().any(|&x| x != 0.0) {
                w[c] = 1.0;
            }
        }
        w
    }

    /// Whether some grid point turns the alignment on.
    pub fn dtw_on(&self) -> bool {
        self.dtw.iter().any(|&x| x != 0.0)
    }

    /// Every grid point but the all-zero one, in the grid's order.
    pub fn points(&self) -> Vec<([f64; CHANNELS], f64)> {
        let mut out = vec![([0.0; CHANNELS], 0.0)];
        for c in 0..CHANNELS {
            out = out
                .into_iter()
                .flat_map(|(w, b)| {
                    self.channels[c].iter().map(move |&x| {
                        let mut w = w;
                        w[c] = x;
                        (w, b)
                    })
                })
                .collect();
        }
        out.into_iter()
            .flat_map(|(w, _)| self.dtw.iter().map(move |&b| (w, b)))
            .filter(|(w, b)| *b != 0.0 || w.iter().any(|&x| x != 0.0))
            .collect()
    }
}

/// One labelled query of a [`LearnProblem`]: its label, its own slot and its
/// parts against every slot.
pub type LearnQuery<'a> = (&'a str, Option<ClipId>, &'a [[f64; CHANNELS + 1]]);

/// What the learner is given.
pub struct LearnProblem<'a> {
    /// The labelled queries: label, own slot in the index (left out of its
    /// ranking) and its parts against every slot.
    pub queries: Vec<LearnQuery<'a>>,
    /// Per index slot, its label when it may be ranked (a labelled clip of
    /// the training set), else `None` (left out of every ranking).
    pub slots: Vec<Option<&'a str>>,
}

/// mAP (mean over the labels of the mean AP of their queries) of the
/// problem's queries under the weights; queries without a relevant clip are
/// left out.
pub fn objective(pr: &LearnProblem, w: &[f64; CHANNELS], b: f64) -> f64 {
    let mut per_label: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
    let mut ranked: Vec<(i64, u32)> = Vec::with_capacity(pr.slots.len());
    let mut rel: Vec<bool> = Vec::with_capacity(pr.slots.len());
    for &(label, own, parts) in &pr.queries {
        ranked.clear();
        for (d, l) in pr.slots.iter().enumerate() {
            if l.is_some() && Some(d as ClipId) != own {
                ranked.push((rank_key(combine(w, b, &parts[d])), d as u32));
            }
        }
        ranked.sort_unstable();
        rel.clear();
        rel.extend(ranked.iter().map(|&(_, d)| pr.slots[d as usize] == Some(label)));
        let r = rel.iter().filter(|&&x| x).count();
        if let Some(ap) = average_precision(&rel, r) {
            let e = per_label.entry(label).or_insert((0.0, 0));
            e.0 += ap;
            e.1 += 1;
        }
    }
    if per_label.is_empty() {
        return 0.0;
    }
    per_label.values().map(|&(s, n)| s / n as f64).sum::<f64>() / per_label.len() as f64
}

/// The grid point with the best [`objective`] (the first of equals):
/// `(α, β, mAP)`.
pub fn learn_weights(pr: &LearnProblem, grid: &WeightGrid) -> ([f64; CHANNELS], f64, f64) {
    learn_weights_parsimonious(pr, grid, 0.0)
}

/// Like [`learn_weights`], but among the grid points within `tolerance`
/// of the best mAP the one with the fewest channels on (the first of
/// those) is kept: a parsimony rule against small training sets' noise.
pub fn learn_weights_parsimonious(pr: &LearnProblem, grid: &WeightGrid, tolerance: f64) -> ([f64; CHANNELS], f64, f64) {
    let scored: Vec<([f64; CHANNELS], f64, f64)> = grid
        .points()
        .into_iter()
        .map(|(w, b)| (w, b, objective(pr, &w, b)))
        .collect();
    let none = ([0.0; CHANNELS], 0.0, f64::NEG_INFINITY);
    // The first of the best (equal to 1e-12).
    let mut best = none;
    for &x in &scored {
        if x.2 > best.2 + 1e-12 {
            best = x;
        }
    }
    if tolerance <= 0.0 {
        return best;
    }
    let on = |x: &([f64; CHANNELS], f64, f64)| x.0.iter().filter(|&&a| a != 0.0).count() + (x.1 != 0.0) as usize;
    let mut pick = best;
    for &x in &scored {
        if x.2 >= best.2 - tolerance - 1e-12 && on(&x) < on(&pick) {
            pick = x;
        }
    }
    pick
}

/// Each clip's fold: the i-th clip of a label (in the given order, or, with
/// a `seed` other than 0, in an order shuffled by it) goes to fold i mod k,
/// so every label is spread evenly over the folds.
pub fn stratified_folds(labels: &[&str], k: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..labels.len()).collect();
    if seed != 0 {
        // Fisher–Yates with splitmix64.
        let mut state = seed;
        for i in (1..order.len()).rev() {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            order.swap(i, (z % (i as u64 + 1)) as usize);
        }
    }
    let mut seen: HashMap<&str, usize> = HashMap::new();
    let mut out = vec![0; labels.len()];
    for i in order {
        let c = seen.entry(labels[i]).or_insert(0);
        out[i] = *c % k.max(1);
        *c += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_and_folds() {
        let g = WeightGrid::default();
        let pts = g.points();
        assert_eq!(pts.len(), 2 * 3 * 7 * 4 * 5 - 1);
        assert!(pts.iter().all(|(w, b)| *b != 0.0 || w.iter().any(|&x| x != 0.0)));
        assert_eq!(g.channels_on(), [1.0; CHANNELS]);
        let labels = ["a", "b", "a", "a", "b", "a", "b", "c"];
        assert_eq!(stratified_folds(&labels, 2, 0), vec![0, 0, 1, 0, 1, 1, 0, 0]);
        for seed in [1, 2, 3] {
            let f = stratified_folds(&labels, 2, seed);
            for l in ["a", "b"] {
                let n0 = (0..8).filter(|&i| labels[i] == l && f[i] == 0).count();
                let n = (0..8).filter(|&i| labels[i] == l).count();
                assert_eq!(n0, n.div_ceil(2), "{l} {f:?}");
            }
        }
        assert_ne!(stratified_folds(&labels, 2, 1), stratified_folds(&labels, 2, 2));
    }

    #[test]
    fn learner_picks_the_informative_channel() {
        // Two labels; channel 2 separates them, channel 0 is noise.
        let labels = ["x", "x", "x", "y", "y", "y"];
        let mut parts = vec![vec![[0.0; CHANNELS + 1]; 6]; 6];
        for (q, row) in parts.iter_mut().enumerate() {
            for (d, p) in row.iter_mut().enumerate() {
                p[0] = ((q * 7 + d * 3) % 5) as f64 / 5.0;
                p[2] = if labels[q] == labels[d] { 0.1 } else { 0.9 };
            }
        }
        let pr = LearnProblem {
            queries: (0..6).map(|q| (labels[q], Some(q as ClipId), &parts[q][..])).collect(),
            slots: labels.iter().map(|&l| Some(l)).collect(),
        };
        let (w, _, m) = learn_weights(&pr, &WeightGrid::default());
        assert!((m - 1.0).abs() < 1e-12, "{m}");
        assert!(w[2] > 0.0);
        assert!(objective(&pr, &[1.0, 0.0, 0.0, 0.0], 0.0) < 1.0);
        // Parsimony: with everything within tolerance, one channel on.
        let (w, b, _) = learn_weights_parsimonious(&pr, &WeightGrid::default(), 10.0);
        assert_eq!(w.iter().filter(|&&x| x != 0.0).count() + (b != 0.0) as usize, 1);
        assert_eq!(
            learn_weights_parsimonious(&pr, &WeightGrid::default(), 0.0).0,
            learn_weights(&pr, &WeightGrid::default()).0
        );
    }
}
