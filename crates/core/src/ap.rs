//! Affinity propagation (Frey & Dueck, *Clustering by passing messages
//! between data points*, Science 2007) on poses, with the similarity
//! s(i, k) = −Hamming(pose_i, pose_k).
//!
//! # The message passing ([`affinity_propagation`])
//!
//! On a dense n × n similarity matrix S whose diagonal holds the
//! preferences, with responsibilities R and availabilities A starting at 0,
//! each iteration does, with damping λ:
//!
//! ```text
//! r(i,k) ← λ·r(i,k) + (1−λ)·[ s(i,k) − max_{k'≠k} (a(i,k') + s(i,k')) ]
//! a(i,k) ← λ·a(i,k) + (1−λ)·min(0, r(k,k) + Σ_{i'∉{i,k}} max(0, r(i',k)))   (i ≠ k)
//! a(k,k) ← λ·a(k,k) + (1−λ)·Σ_{i'≠k} max(0, r(i',k))
//! ```
//!
//! (R is fully updated before A, as in the reference implementation.) The
//! exemplars after an iteration are the points k with r(k,k) + a(k,k) > 0.
//! The run has **converged** when that set is non-empty and has not changed
//! for `conv_iter` consecutive iterations; it stops after `max_iter`
//! iterations otherwise. Ties in the max are broken by the lowest index.
//!
//! Hamming similarities take few distinct values, and AP oscillates on such
//! degenerate inputs at the textbook damping 0.5. We run at λ = 0.9 and, when
//! a run does not converge, run again from scratch at λ = 0.97. To break the
//! exact ties that make the messages oscillate, every entry of S (the
//! diagonal too) is multiplied by `1 + 1e-3·u(i,k)` where `u` ∈ [0, 1) is a
//! fixed hash of (seed, i, k) (splitmix64, no randomness; `seed` is
//! [`ApParams::seed`], 0 by default). That factor is smaller
//! than the relative gap between two different Hamming distances (≥ 1/39),
//! so it never reorders two similarities that differ.
//!
//! # Weighted points ([`cluster_poses`])
//!
//! Frames repeat the same 39-bit pose many times, so we cluster the
//! *distinct* poses, each with its multiplicity w_i. AP maximises
//! Σ_i s(i, c(i)) over exemplar assignments c (with s(k,k) the preference
//! p). If w_i identical copies of pose i all choose the same exemplar, a
//! non-exemplar pose contributes w_i·s(i,k), and an exemplar pose contributes
//! p once plus (w_i − 1)·0 for its other copies (their similarity to it is
//! −Hamming = 0). So the duplicated problem has exactly the objective of AP
//! on the distinct poses with the **asymmetric** similarity
//!
//! ```text
//! S'(i,k) = w_i · s(i,k)   (i ≠ k),        S'(k,k) = p,
//! ```
//!
//! which is the "weighted AP" of Zhang, Furtlehner & Sebag (2008). We run
//! plain AP on S'. Weights are divided by their mean first (AP is invariant
//! to scaling S and p together, and this keeps f32 well-conditioned).
//!
//! # Preference tuning
//!
//! The preference starts at the median of the off-diagonal S'. A run with
//! fewer than `min_clusters` exemplars lowers |p| and one with more than
//! `max_clusters` raises it: by a factor 4 until the target is bracketed,
//! then by geometric bisection of the bracket, for at most
//! `max_tuning_runs` runs.
//!
//! A too large |p| has a degenerate outcome that the search must not read
//! as "too many clusters". In the first iterations every a(i,k) (i ≠ k)
//! drops to about r(k,k) ≈ p, so the self-term a(i,i) + p beats every
//! off-diagonal a(i,k) + s(i,k) and every r(i,k) turns positive: for a
//! while, every point is an exemplar. With λ = 0.9 that transient can hold
//! the exemplar set still for `conv_iter` iterations, so the run "converges"
//! with n exemplars (seen on 1,000 weighted synthetic poses: |p| = 384 gave
//! 1,000 exemplars at `conv_iter` 20, and 4 at 50; for larger |p| the
//! messages oscillate between the two states). The search reads a run as
//! **degenerate**, i.e. |p| too large, when it has no exemplar, or every
//! point is an exemplar with |p| above the median's (and more points than
//! `max_clusters`) even after a rerun that asks for a five times longer
//! stable stretch, or it has too many exemplars although a run at a smaller
//! |p| had too few (the count is non-increasing in |p|); a degenerate run
//! is never kept. If none lands in range, the run whose exemplar
//! count is nearest the range is kept (earliest on a tie). With no more
//! distinct poses than `min_clusters`, every distinct pose is its own
//! cluster and AP is not run.
//!
//! # Subsampling
//!
//! AP needs O(n²) memory and time per iteration, so at most `max_points`
//! distinct poses take part. When there are more, the distinct poses are
//! ordered by multiplicity (descending, then by a fixed hash of the packed
//! value, so that the cut through equal multiplicities is not biased towards
//! any feature), the
//! first `max_points` are kept, and each dropped pose adds its multiplicity
//! to its nearest kept pose (Hamming; ties to the earliest kept pose in that
//! order), so the weighted distribution is kept up to that quantisation.
//! [`PoseClustering::subsampled`] reports it.
//!
//! # Interruption
//!
//! A clustering of `max_points` poses is quadratic in memory and time per
//! iteration. Every long loop (each AP iteration, each row of the
//! similarity matrix, the assignment of subsampled poses, each node of a
//! tree build) calls [`check_interrupts`], which runs the hook the caller
//! set with [`set_interrupt_hook`] on this thread (none by default). A
//! PostgreSQL backend sets one that runs `CHECK_FOR_INTERRUPTS`: a cancel
//! or a statement timeout unwinds out of the computation as an ERROR.

use crate::pose::Pose;
use serde::{Deserialize, Serialize};
use std::cell::Cell;

thread_local! {
    static INTERRUPT_HOOK: Cell<Option<fn()>> = const { Cell::new(None) };
}

/// Sets (or, with `None`, clears) the function this thread's long
/// computations call between steps; it may panic to abort them (see the
/// module documentation). Returns the previous hook.
pub fn set_interrupt_hook(hook: Option<fn()>) -> Option<fn()> {
    INTERRUPT_HOOK.with(|h| h.replace(hook))
}

/// Runs this thread's interrupt hook, if any.
#[inline]
pub fn check_interrupts() {
    if let Some(f) = INTERRUPT_HOOK.with(|h| h.get()) {
        f();
    }
}

/// Parameters of affinity propagation and of the preference search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ApParams {
    /// Damping λ of the first run (default 0.9).
    pub damping: f64,
    /// Damping of the retry when the first run does not converge (0.97).
    pub retry_damping: f64,
    /// Iteration cap per run (default 1000).
    pub max_iter: usize,
    /// Iterations the exemplar set must stay unchanged (default 20).
    pub conv_iter: usize,
    /// Fewest clusters the preference search aims for (default 5).
    pub min_clusters: usize,
    /// Most clusters the preference search aims for (default 20).
    pub max_clusters: usize,
    /// Most distinct poses given to AP; more are subsampled (default 1000).
    pub max_points: usize,
    /// Most AP runs of the preference search (default 12).
    pub max_tuning_runs: usize,
    /// Seed of the tie-breaking jitter hash (default 0). Different seeds
    /// give equally valid clusterings; the spread they give measures how
    /// much a result owes to tie-breaking.
    #[serde(default)]
    pub seed: u64,
}

impl Default for ApParams {
    fn default() -> Self {
        ApParams {
            damping: 0.9,
            retry_damping: 0.97,
            max_iter: 1000,
            conv_iter: 20,
            min_clusters: 5,
            max_clusters: 20,
            max_points: 1000,
            max_tuning_runs: 12,
            seed: 0,
        }
    }
}

/// The outcome of one AP run.
#[derive(Clone, Debug, PartialEq)]
pub struct ApRun {
    /// Indices of the exemplars, ascending.
    pub exemplars: Vec<usize>,
    /// Whether the exemplar set was stable for `conv_iter` iterations.
    pub converged: bool,
    /// Iterations done.
    pub iterations: usize,
    /// Damping used.
    pub damping: f64,
}

/// Plain affinity propagation on a dense row-major `n × n` similarity matrix
/// whose diagonal holds the preferences (see the module documentation).
/// If no point ever becomes an exemplar, `exemplars` is empty.
pub fn affinity_propagation(s: &[f32], n: usize, damping: f64, max_iter: usize, conv_iter: usize) -> ApRun {
    assert_eq!(s.len(), n * n, "similarity matrix must be n × n");
    let lam = damping as f32;
    let om = 1.0 - lam;
    let mut r = vec![0f32; n * n];
    let mut a = vec![0f32; n * n];
    let mut colsum = vec![0f32; n];
    let mut tmp = vec![0f32; n];
    let mut ex: Vec<usize> = Vec::new();
    let mut prev: Vec<usize> = Vec::new();
    let mut stable = 0usize;
    let mut it = 0usize;
    let mut converged = false;
    while it < max_iter {
        it += 1;
        check_interrupts();
        // Responsibilities (written as plain passes so that they vectorise).
        for i in 0..n {
            let srow = &s[i * n..(i + 1) * n];
            let arow = &a[i * n..(i + 1) * n];
            for k in 0..n {
                tmp[k] = arow[k] + srow[k];
            }
            let m1 = max_of(&tmp);
            let k1 = tmp.iter().position(|&v| v == m1).unwrap_or(0); // lowest index
            tmp[k1] = f32::NEG_INFINITY;
            let m2 = max_of(&tmp);
            let rrow = &mut r[i * n..(i + 1) * n];
            for k in 0..n {
                rrow[k] = lam * rrow[k] + om * (srow[k] - m1);
            }
            rrow[k1] += om * (m1 - m2); // s − m2 instead of s − m1 at the argmax
        }
        // Column sums r(k,k) + Σ_{i≠k} max(0, r(i,k)).
        colsum.iter_mut().for_each(|c| *c = 0.0);
        for i in 0..n {
            let rrow = &r[i * n..(i + 1) * n];
            for k in 0..n {
                colsum[k] += rrow[k].max(0.0);
            }
        }
        for k in 0..n {
            let d = r[k * n + k];
            colsum[k] += d - d.max(0.0);
        }
        // Availabilities.
        for i in 0..n {
            let rrow = &r[i * n..(i + 1) * n];
            let arow = &mut a[i * n..(i + 1) * n];
            let old_diag = arow[i];
            for k in 0..n {
                let new = (colsum[k] - rrow[k].max(0.0)).min(0.0);
                arow[k] = lam * arow[k] + om * new;
            }
            // Diagonal: Σ_{i'≠k} max(0, r(i',k)) = colsum − r(k,k), unclipped.
            arow[i] = lam * old_diag + om * (colsum[i] - rrow[i]);
        }
        ex.clear();
        for k in 0..n {
            if r[k * n + k] + a[k * n + k] > 0.0 {
                ex.push(k);
            }
        }
        if !ex.is_empty() && ex == prev {
            stable += 1;
            if stable >= conv_iter {
                converged = true;
                break;
            }
        } else {
            stable = 0;
            std::mem::swap(&mut prev, &mut ex);
            ex.clear();
            ex.extend_from_slice(&prev);
        }
    }
    ApRun {
        exemplars: ex,
        converged,
        iterations: it,
        damping,
    }
}

/// The maximum of a slice (−∞ when empty), in eight lanes so that it
/// vectorises; NaN never occurs here.
#[inline]
fn max_of(v: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for j in 0..8 {
            lanes[j] = if c[j] > lanes[j] { c[j] } else { lanes[j] };
        }
    }
    let mut m = f32::NEG_INFINITY;
    for &x in chunks.remainder().iter().chain(lanes.iter()) {
        if x > m {
            m = x;
        }
    }
    m
}

/// One clustering of weighted poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseClustering {
    /// The exemplar poses, in ascending packed value.
    pub exemplars: Vec<Pose>,
    /// The preference of the kept run, in units of the mean-normalised
    /// weighted similarity (0 when AP was not run).
    pub preference: f64,
    /// AP runs done (retries included).
    pub runs: usize,
    /// AP iterations done over all runs.
    pub iterations: usize,
    /// Whether the kept run converged (true when AP was not run).
    pub converged: bool,
    /// Distinct poses given to AP.
    pub points: usize,
    /// Distinct poses in the input.
    pub distinct: usize,
    /// Whether `distinct > max_points` forced a subsample.
    pub subsampled: bool,
}

/// Splitmix64 of a 64-bit key: a fixed hash used for the tie-breaking jitter.
#[inline]
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[inline]
fn jitter(seed: u64, i: usize, k: usize) -> f32 {
    let h = splitmix64(splitmix64(seed) ^ ((i as u64) << 32) ^ k as u64);
    1.0 + 1e-3 * ((h >> 40) as f32 / (1u64 << 24) as f32)
}

/// Merges duplicate poses and orders them by multiplicity descending, then
/// by a fixed hash of the packed value (splitmix64, ascending; then the
/// value itself), so that a cut through poses of equal multiplicity is an
/// unbiased but deterministic sample.
pub fn distinct_weighted(points: &[(Pose, u64)]) -> Vec<(Pose, u64)> {
    let mut v: Vec<(Pose, u64)> = points.iter().copied().filter(|p| p.1 > 0).collect();
    v.sort_unstable_by_key(|p| p.0.bits());
    let mut out: Vec<(Pose, u64)> = Vec::with_capacity(v.len());
    for (p, w) in v {
        match out.last_mut() {
            Some(last) if last.0 == p => last.1 += w,
            _ => out.push((p, w)),
        }
    }
    out.sort_by(|a, b| {
        b.1.cmp(&a.1)
            .then(splitmix64(a.0.bits()).cmp(&splitmix64(b.0.bits())))
            .then(a.0.bits().cmp(&b.0.bits()))
    });
    out
}

/// The index of the nearest pose of `centres` to `p` (Hamming), ties to the
/// lowest index.
#[inline]
pub fn nearest(centres: &[Pose], p: Pose) -> usize {
    let mut best = 0usize;
    let mut bd = u32::MAX;
    for (j, c) in centres.iter().enumerate() {
        let d = c.hamming(p);
        if d < bd {
            bd = d;
            best = j;
        }
    }
    best
}

/// Bytes [`cluster_poses`] allocates at its peak for `n` points given to
/// AP: five `n × n` f32 matrices (the off-diagonal copy for the median,
/// the jittered base, the working similarities, R and A).
pub fn clustering_bytes(n: usize) -> u64 {
    20 * (n as u64) * (n as u64)
}

/// Clusters weighted poses (`(pose, multiplicity)`, duplicates allowed) by
/// weighted affinity propagation with the preference search of the module
/// documentation. Deterministic: the same multiset gives the same result,
/// whatever the input order.
pub fn cluster_poses(points: &[(Pose, u64)], params: &ApParams) -> PoseClustering {
    let all = distinct_weighted(points);
    let distinct = all.len();
    if distinct <= params.min_clusters.max(1) {
        let mut exemplars: Vec<Pose> = all.iter().map(|p| p.0).collect();
        exemplars.sort_unstable_by_key(|p| p.bits());
        return PoseClustering {
            exemplars,
            preference: 0.0,
            runs: 0,
            iterations: 0,
            converged: true,
            points: distinct,
            distinct,
            subsampled: false,
        };
    }
    let n = distinct.min(params.max_points.max(2));
    let kept: Vec<Pose> = all[..n].iter().map(|p| p.0).collect();
    let mut w: Vec<f64> = all[..n].iter().map(|p| p.1 as f64).collect();
    for (j, &(p, m)) in all[n..].iter().enumerate() {
        if j % 256 == 0 {
            check_interrupts();
        }
        w[nearest(&kept, p)] += m as f64;
    }
    let mean = w.iter().sum::<f64>() / n as f64;
    let wn: Vec<f32> = w.iter().map(|x| (x / mean) as f32).collect();

    // S'(i,k) = −w_i · Hamming(i,k), before jitter; the median of the
    // off-diagonal entries is the starting preference.
    let mut base = vec![0f32; n * n];
    for i in 0..n {
        check_interrupts();
        for k in 0..n {
            if i != k {
                base[i * n + k] = -wn[i] * kept[i].hamming(kept[k]) as f32;
            }
        }
    }
    let mut off: Vec<f32> = Vec::with_capacity(n * (n - 1));
    for i in 0..n {
        for k in 0..n {
            if i != k {
                off.push(base[i * n + k]);
            }
        }
    }
    let mid = off.len() / 2;
    off.select_nth_unstable_by(mid, |a, b| a.partial_cmp(b).unwrap());
    let median = off[mid] as f64;
    drop(off);
    for i in 0..n {
        check_interrupts();
        for k in 0..n {
            base[i * n + k] *= jitter(params.seed, i, k);
        }
    }

    let lo = params.min_clusters.max(1);
    let hi = params.max_clusters.max(lo);
    let mut s = base.clone();
    let mut runs = 0usize;
    let mut iterations = 0usize;
    let mut run_at = |m: f64, runs: &mut usize, iterations: &mut usize| -> ApRun {
        for i in 0..n {
            s[i * n + i] = (-m as f32) * jitter(params.seed, i, i);
        }
        *runs += 1;
        let mut r = affinity_propagation(&s, n, params.damping, params.max_iter, params.conv_iter);
        *iterations += r.iterations;
        if r.exemplars.len() == n && n > hi && m > -median {
            // Probably the all-exemplar transient (module docs): run again,
            // asking for five times as long a stable stretch.
            *runs += 1;
            r = affinity_propagation(&s, n, params.damping, params.max_iter, params.conv_iter * 5);
            *iterations += r.iterations;
        }
        if !r.converged {
            *runs += 1;
            r = affinity_propagation(&s, n, params.retry_damping, params.max_iter, params.conv_iter);
            *iterations += r.iterations;
        }
        r
    };
    let dist = |k: usize| -> usize {
        if k < lo {
            lo - k
        } else {
            k.saturating_sub(hi)
        }
    };
    let mut m = (-median).max(1e-6);
    let mut too_large: Option<f64> = None; // |p| giving too few clusters
    let mut too_small: Option<f64> = None; // |p| giving too many clusters
    let mut best: Option<(usize, f64, ApRun)> = None;
    let mut history: Vec<(f64, usize)> = Vec::new(); // (|p|, exemplars)
    for _ in 0..params.max_tuning_runs.max(1) {
        let r = run_at(m, &mut runs, &mut iterations);
        let k = r.exemplars.len();
        // The degenerate outcomes of a too large |p| (module docs): none at
        // all, every point its own exemplar above the median's |p|, or too
        // many clusters where a smaller |p| already gave too few. (Small
        // non-monotone wobbles on one side of the target are not flagged:
        // they do not change the search direction.)
        let degenerate = k == 0
            || (k == n && n > hi && m > -median)
            || (k > hi && history.iter().any(|&(m2, k2)| m2 < m && k2 < lo));
        history.push((m, k));
        let better = match &best {
            None => true,
            Some((d, _, _)) => !degenerate && dist(k) < *d,
        };
        if better {
            best = Some((dist(k), m, r));
        }
        if dist(k) == 0 {
            break;
        }
        if k < lo || degenerate {
            too_large = Some(too_large.map_or(m, |t: f64| t.min(m)));
        } else {
            too_small = Some(too_small.map_or(m, |t: f64| t.max(m)));
        }
        m = match (too_small, too_large) {
            (Some(a), Some(b)) => (a * b).sqrt(),
            (None, Some(_)) => m / 4.0,
            (Some(_), None) => m * 4.0,
            (None, None) => unreachable!(),
        };
    }
    let (_, m, r) = best.expect("at least one run");
    let mut exemplars: Vec<Pose> = if r.exemplars.is_empty() {
        vec![kept[0]] // no exemplar at all: the heaviest pose stands for all
    } else {
        r.exemplars.iter().map(|&k| kept[k]).collect()
    };
    exemplars.sort_unstable_by_key(|p| p.bits());
    PoseClustering {
        exemplars,
        preference: -m,
        runs,
        iterations,
        converged: r.converged,
        points: n,
        distinct,
        subsampled: distinct > n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(b: u64) -> Pose {
        Pose::from_bits(b).unwrap()
    }

    #[test]
    fn textbook_line_clusters() {
        // Three groups on a line, similarity −(x−y)²; preference = median.
        let xs = [0.0f32, 1.0, 2.0, 10.0, 11.0, 12.0, 20.0, 21.0, 22.0];
        let n = xs.len();
        let mut s = vec![0f32; n * n];
        let mut off = vec![];
        for i in 0..n {
            for k in 0..n {
                if i != k {
                    s[i * n + k] = -(xs[i] - xs[k]).powi(2) * jitter(0, i, k);
                    off.push(s[i * n + k]);
                }
            }
        }
        off.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let med = off[off.len() / 2];
        for i in 0..n {
            s[i * n + i] = med * jitter(0, i, i);
        }
        let r = affinity_propagation(&s, n, 0.9, 1000, 20);
        assert!(r.converged);
        assert_eq!(r.exemplars, vec![1, 4, 7]);
    }

    /// Poses around three centres, with the centres the heaviest.
    fn three_groups() -> (Vec<(Pose, u64)>, [Pose; 3]) {
        let centres = [p(0), p(0xFF << 10), p(0xFFF << 25)];
        let mut pts = vec![];
        for (g, &c) in centres.iter().enumerate() {
            pts.push((c, 10));
            for b in 0..6u64 {
                let bit = [0u64, 12, 27][g] + b;
                pts.push((p(c.bits() ^ (1 << bit)), 1 + b % 2));
            }
        }
        (pts, centres)
    }

    #[test]
    fn known_exemplars_of_three_groups() {
        let (pts, centres) = three_groups();
        let params = ApParams {
            min_clusters: 3,
            max_clusters: 3,
            ..ApParams::default()
        };
        let c = cluster_poses(&pts, &params);
        let mut want = centres.to_vec();
        want.sort_unstable_by_key(|p| p.bits());
        assert_eq!(c.exemplars, want);
        assert!(c.converged);
        assert!(!c.subsampled);
    }

    #[test]
    fn weight_moves_the_exemplar() {
        // b is between a and c (Hamming 1 to each, a–c is 2): unweighted, b
        // is the medoid; with a weighing 100, a is.
        let (a, b, c) = (p(0b00), p(0b01), p(0b11));
        let far = [p(0xF << 20), p(0xF << 30), p(0xF0F << 8), p(0x3F << 14)];
        let mut pts = vec![(a, 1), (b, 1), (c, 1)];
        // Far-away groups so that the search for 5 clusters keeps {a,b,c} together.
        for f in far {
            pts.push((f, 3));
            pts.push((p(f.bits() ^ 1 << 37), 1));
        }
        let params = ApParams {
            min_clusters: 5,
            max_clusters: 5,
            ..ApParams::default()
        };
        let plain = cluster_poses(&pts, &params);
        assert!(plain.exemplars.contains(&b), "{:?}", plain.exemplars);
        pts[0].1 = 100;
        let heavy = cluster_poses(&pts, &params);
        assert!(heavy.exemplars.contains(&a), "{:?}", heavy.exemplars);
        assert!(!heavy.exemplars.contains(&b));
    }

    #[test]
    fn deterministic_and_order_free() {
        let (mut pts, _) = three_groups();
        let params = ApParams::default();
        let c1 = cluster_poses(&pts, &params);
        pts.reverse();
        let c2 = cluster_poses(&pts, &params);
        assert_eq!(c1, c2);
        // Splitting a multiplicity over duplicates changes nothing.
        let mut split = pts.clone();
        let (p0, w0) = split[0];
        split[0].1 = 1;
        split.push((p0, w0 - 1));
        assert_eq!(cluster_poses(&split, &params), c1);
    }

    #[test]
    fn few_distinct_points_are_each_a_cluster() {
        let pts = vec![(p(1), 5), (p(2), 7), (p(4), 1)];
        let c = cluster_poses(&pts, &ApParams::default());
        assert_eq!(c.exemplars, vec![p(1), p(2), p(4)]);
        assert_eq!(c.runs, 0);
    }

    /// Peak bytes of [`cluster_poses`] on `n` points: the off-diagonal
    /// copy, the jittered base, the working similarities and R and A.
    #[test]
    fn clustering_memory_estimate_covers_the_matrices() {
        assert_eq!(clustering_bytes(1000), 20_000_000);
        assert_eq!(clustering_bytes(0), 0);
    }

    #[test]
    fn an_interrupt_hook_stops_a_clustering() {
        // Runs on a thread of its own: the hook is per thread.
        std::thread::spawn(|| {
            thread_local!(static CALLS: Cell<u32> = const { Cell::new(0) });
            fn hook() {
                CALLS.with(|c| c.set(c.get() + 1));
                if CALLS.with(|c| c.get()) > 50 {
                    panic!("interrupted");
                }
            }
            let pts: Vec<(Pose, u64)> = (0..400u64)
                .map(|i| (Pose::from_bits_truncate(splitmix64(i)), 1))
                .collect();
            assert!(set_interrupt_hook(Some(hook)).is_none());
            let r = std::panic::catch_unwind(|| cluster_poses(&pts, &ApParams::default()));
            assert!(r.is_err(), "the hook's panic ends the clustering");
            assert!(CALLS.with(|c| c.get()) > 50);
            // Without the hook the same clustering runs to the end.
            set_interrupt_hook(None);
            CALLS.with(|c| c.set(0));
            let c = cluster_poses(&pts, &ApParams::default());
            assert!(!c.exemplars.is_empty());
            assert_eq!(CALLS.with(|c| c.get()), 0);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn subsample_is_reported() {
        let pts: Vec<(Pose, u64)> = (0..300u64)
            .map(|i| (Pose::from_bits_truncate(splitmix64(i)), 1 + i % 3))
            .collect();
        let params = ApParams {
            max_points: 100,
            ..ApParams::default()
        };
        let c = cluster_poses(&pts, &params);
        assert!(c.subsampled);
        assert_eq!(c.points, 100);
        assert_eq!(c.distinct, 300);
    }
}
