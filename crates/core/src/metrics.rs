//! Retrieval metrics for one query's ranking.
//!
//! A ranking is given as a slice of booleans, `relevant[j]` telling whether
//! the clip at rank `j + 1` has the query's label; `r` is the number of
//! relevant clips in the index (R). Under leave-one-out the query's own clip
//! is removed from both the ranking and R before these are called.
//!
//! * [`rank_score`]: the founding thesis's rank-weighted score. A relevant
//!   clip at rank i ≤ R adds R − i + 1; relevant clips below rank R add
//!   nothing; the sum is divided by its maximum R(R+1)/2. 1 means the R
//!   relevant clips fill the first R ranks. Thesis worked example: R = 7,
//!   hits at ranks 1, 2, 4, 6 give (7 + 6 + 4 + 2) / 28 = 19/28 = 67.9 %.
//! * [`average_precision`]: the mean, over the R relevant clips, of the
//!   precision at each one's rank (relevant clips missing from the ranking
//!   count 0). Its mean over queries is mAP.
//! * [`precision_at`]: relevant clips in the first k ranks, divided by k
//!   (k, not min(k, R): the usual definition).

/// The thesis's rank-weighted score in [0, 1]; `None` if R = 0.
pub fn rank_score(relevant: &[bool], r: usize) -> Option<f64> {
    if r == 0 {
        return None;
    }
    let mut sum = 0usize;
    for (j, &rel) in relevant.iter().take(r).enumerate() {
        if rel {
            sum += r - j; // rank i = j + 1 adds R − i + 1 = R − j
        }
    }
    Some(sum as f64 / (r * (r + 1) / 2) as f64)
}

/// Average precision in [0, 1]; `None` if R = 0.
pub fn average_precision(relevant: &[bool], r: usize) -> Option<f64> {
    if r == 0 {
        return None;
    }
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (j, &rel) in relevant.iter().enumerate() {
        if rel {
            hits += 1;
            sum += hits as f64 / (j + 1) as f64;
        }
    }
    Some(sum / r as f64)
}

/// Precision at `k`: relevant clips among the first k ranks, over k.
pub fn precision_at(relevant: &[bool], k: usize) -> f64 {
    if k == 0 {
        return 0.0;
    }
    relevant.iter().take(k).filter(|&&b| b).count() as f64 / k as f64
}

/// The three metrics of one query.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QueryMetrics {
    pub rank_score: f64,
    pub average_precision: f64,
    pub p_at_10: f64,
}

/// All three metrics; `None` if R = 0.
pub fn query_metrics(relevant: &[bool], r: usize) -> Option<QueryMetrics> {
    Some(QueryMetrics {
        rank_score: rank_score(relevant, r)?,
        average_precision: average_precision(relevant, r)?,
        p_at_10: precision_at(relevant, 10),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ranking(hits: &[usize], len: usize) -> Vec<bool> {
        (1..=len).map(|i| hits.contains(&i)).collect()
    }

    #[test]
    fn thesis_worked_example() {
        // 7 relevant clips, hits at ranks 1, 2, 4, 6 → 19/28 = 67.9 %.
        let rel = ranking(&[1, 2, 4, 6, 9, 12, 20], 30);
        let s = rank_score(&rel, 7).unwrap();
        assert!((s - 19.0 / 28.0).abs() < 1e-12);
        assert_eq!(format!("{:.1}", 100.0 * s), "67.9");
    }

    #[test]
    fn perfect_and_empty() {
        let rel = ranking(&[1, 2, 3], 10);
        assert_eq!(rank_score(&rel, 3), Some(1.0));
        assert_eq!(average_precision(&rel, 3), Some(1.0));
        assert!((precision_at(&rel, 10) - 0.3).abs() < 1e-12);
        assert_eq!(rank_score(&rel, 0), None);
        assert_eq!(rank_score(&ranking(&[], 10), 3), Some(0.0));
    }

    #[test]
    fn average_precision_by_hand() {
        // Hits at 1 and 3 of R = 2: (1/1 + 2/3) / 2.
        let rel = ranking(&[1, 3], 5);
        assert!((average_precision(&rel, 2).unwrap() - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
        // A relevant clip missing from the ranking counts 0.
        assert!((average_precision(&rel, 4).unwrap() - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-12);
    }
}
