//! The preference search reaches narrow cluster-count targets on a problem
//! large enough (1,000 weighted distinct poses, subsampled from 1,183) to
//! hit AP's degenerate all-exemplar transient at large |p| — the case that
//! once made the search run |p| upwards forever (13 clusters for 8..=10).

use pgmotion_core::ap::{cluster_poses, ApParams};
use pgmotion_core::Pose;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Random walks over 16 bits: 50 clips of 100 frames (as in tree_build.rs).
fn frames() -> Vec<(Pose, u64)> {
    let mut out = Vec::new();
    for c in 0..50usize {
        let mut bits = splitmix(c as u64) & 0xFFFF;
        for f in 0..100usize {
            let h = splitmix((c * 100_003 + f) as u64);
            if h.is_multiple_of(4) {
                bits ^= 1 << ((h >> 8) % 16);
            }
            out.push((Pose::from_bits_truncate(bits), 1));
        }
    }
    out
}

#[test]
fn narrow_targets_are_reached() {
    let pts = frames();
    for (lo, hi) in [(3, 4), (5, 6), (8, 10), (12, 15), (5, 20)] {
        let params = ApParams {
            min_clusters: lo,
            max_clusters: hi,
            ..ApParams::default()
        };
        let c = cluster_poses(&pts, &params);
        assert!(c.subsampled && c.points == 1000, "{} points", c.points);
        let k = c.exemplars.len();
        assert!(
            (lo..=hi).contains(&k),
            "target {lo}..={hi}: {k} clusters after {} runs",
            c.runs
        );
        assert!(c.converged);
        assert!(c.preference < 0.0);
    }
}

#[test]
fn fewer_clusters_for_a_lower_target_and_seeds_agree_on_range() {
    let pts = frames();
    let few = cluster_poses(
        &pts,
        &ApParams {
            min_clusters: 3,
            max_clusters: 4,
            ..ApParams::default()
        },
    );
    let many = cluster_poses(
        &pts,
        &ApParams {
            min_clusters: 12,
            max_clusters: 15,
            ..ApParams::default()
        },
    );
    // A lower target needs a more negative preference.
    assert!(
        few.preference < many.preference,
        "{} vs {}",
        few.preference,
        many.preference
    );
    for seed in 1..3 {
        let c = cluster_poses(
            &pts,
            &ApParams {
                seed,
                ..ApParams::default()
            },
        );
        assert!(
            (5..=20).contains(&c.exemplars.len()),
            "seed {seed}: {}",
            c.exemplars.len()
        );
        assert_eq!(
            c,
            cluster_poses(
                &pts,
                &ApParams {
                    seed,
                    ..ApParams::default()
                }
            ),
            "not deterministic"
        );
    }
}
