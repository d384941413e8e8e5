//! The smoothed velocity `V_w` of `docs/features-spec.md` §2.
//!
//! 1. Forward differences d[t] = x[t+1] − x[t] for t < n, and d[n] = d[n−1]
//!    (a 1-frame clip has d = 0).
//! 2. W = max(1, ceil(w·fs/1000)) frames, h = ceil(W/2).
//! 3. d is mirrored at both ends repeating the edge sample
//!    (d[1−k] = d[k], d[n+k] = d[n+1−k]); a clip shorter than the window is
//!    padded by *repeated* mirroring, i.e. d is extended periodically with
//!    period 2n as …, d[2], d[1] | d[1], …, d[n] | d[n], d[n−1], ….
//! 4. v[t] = fs · (1/W) · Σ d[i] for i = t−h+1 … t−h+W.
//!
//! The box filter is evaluated with prefix sums over the mirrored sequence,
//! so the cost per frame does not depend on W.

use crate::canonical::Vec3;

/// The window of `V_w` in frames, `(W, h)`: W = max(1, ceil(w·fs/1000)) and
/// h = ceil(W/2). A non-finite or non-positive rate gives W = 1.
pub fn window_frames(w_ms: f64, fs: f64) -> (usize, usize) {
    let raw = (w_ms * fs / 1000.0).ceil();
    let w = if raw.is_finite() && raw >= 1.0 {
        // Windows are at most a few hundred frames for any sane rate; cap to
        // keep a corrupt rate from allocating without bound.
        raw.min(1_000_000.0) as usize
    } else {
        1
    };
    (w, w.div_ceil(2))
}

/// Index (1-based, in 1..=n) that position `i` (1-based, any integer) of the
/// repeatedly mirrored sequence reads from.
#[inline]
pub(crate) fn reflect(i: i64, n: usize) -> usize {
    let n = n as i64;
    let m = (i - 1).rem_euclid(2 * n);
    (if m < n { m + 1 } else { 2 * n - m }) as usize
}

#[inline]
fn sub<const K: usize>(a: &[Vec3; K], b: &[Vec3; K]) -> [Vec3; K] {
    let mut out = [[0.0; 3]; K];
    for k in 0..K {
        for c in 0..3 {
            out[k][c] = a[k][c] - b[k][c];
        }
    }
    out
}

/// Reusable buffers for [`smooth_group`].
#[derive(Default, Debug, Clone)]
pub(crate) struct Scratch<const K: usize> {
    d: Vec<[Vec3; K]>,
    prefix: Vec<[Vec3; K]>,
}

impl<const K: usize> Scratch<K> {
    /// Reserves what [`smooth_group`] over `n` frames needs (its `out`
    /// too), or an out-of-memory error.
    pub(crate) fn try_reserve(
        &mut self,
        n: usize,
        fs: f64,
        w_ms: f64,
        out: &mut Vec<[Vec3; K]>,
    ) -> Result<(), crate::formats::MotionError> {
        let (w, _) = window_frames(w_ms, fs);
        let what = "the smoothed trajectories";
        crate::formats::try_reserve(&mut self.d, n, what)?;
        crate::formats::try_reserve(&mut self.prefix, n.saturating_add(w).saturating_add(2), what)?;
        crate::formats::try_reserve(out, n, what)
    }
}

/// `V_w` of K trajectories at once: `traj(t)` gives the K points at frame t
/// (0-based, t < n); the velocities are written to `out[t]` (resized to n).
pub(crate) fn smooth_group<const K: usize>(
    n: usize,
    fs: f64,
    w_ms: f64,
    traj: impl Fn(usize) -> [Vec3; K],
    scratch: &mut Scratch<K>,
    out: &mut Vec<[Vec3; K]>,
) {
    out.clear();
    if n == 0 {
        return;
    }
    let (w, h) = window_frames(w_ms, fs);
    // d, 0-based: d[i-1] is the spec's d[i].
    let d = &mut scratch.d;
    d.clear();
    d.reserve(n);
    if n == 1 {
        d.push([[0.0; 3]; K]);
    } else {
        let mut prev = traj(0);
        for t in 1..n {
            let cur = traj(t);
            d.push(sub(&cur, &prev));
            prev = cur;
        }
        let last = d[n - 2];
        d.push(last);
    }
    let scale = fs / w as f64;
    let (w, h) = (w as i64, h as i64);
    let ni = n as i64;
    // The windows of t = 1..=n cover i in lo..=hi.
    let lo = 2 - h;
    let hi = ni - h + w;
    let prefix = &mut scratch.prefix;
    prefix.clear();
    prefix.reserve((hi - lo + 2) as usize);
    let mut acc = [[0.0; 3]; K];
    prefix.push(acc);
    for i in lo..=hi {
        let di = if (1..=ni).contains(&i) {
            &d[(i - 1) as usize]
        } else {
            &d[reflect(i, n) - 1]
        };
        for k in 0..K {
            for c in 0..3 {
                acc[k][c] += di[k][c];
            }
        }
        prefix.push(acc);
    }
    out.reserve(n);
    for t in 1..=ni {
        let a = (t - h + 1 - lo) as usize; // prefix index before the window
        let b = (t - h + w - lo + 1) as usize; // prefix index at its end
        let (pa, pb) = (&prefix[a], &prefix[b]);
        let mut v = [[0.0; 3]; K];
        for k in 0..K {
            for c in 0..3 {
                v[k][c] = scale * (pb[k][c] - pa[k][c]);
            }
        }
        out.push(v);
    }
}

/// `V_w` of one trajectory sampled at `fs` Hz, window `w_ms` milliseconds
/// (0 for the unsmoothed forward difference). One velocity per frame, in
/// units per second.
pub fn smoothed_velocity(x: &[Vec3], fs: f64, w_ms: f64) -> Vec<Vec3> {
    let mut scratch = Scratch::<1>::default();
    let mut out = Vec::new();
    smooth_group(x.len(), fs, w_ms, |t| [x[t]], &mut scratch, &mut out);
    out.into_iter().map(|v| v[0]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spec's formula, summed term by term.
    fn naive(x: &[Vec3], fs: f64, w_ms: f64) -> Vec<Vec3> {
        let n = x.len();
        let d: Vec<Vec3> = (0..n)
            .map(|i| {
                if n == 1 {
                    [0.0; 3]
                } else if i + 1 < n {
                    [x[i + 1][0] - x[i][0], x[i + 1][1] - x[i][1], x[i + 1][2] - x[i][2]]
                } else {
                    [
                        x[n - 1][0] - x[n - 2][0],
                        x[n - 1][1] - x[n - 2][1],
                        x[n - 1][2] - x[n - 2][2],
                    ]
                }
            })
            .collect();
        let (w, h) = window_frames(w_ms, fs);
        (1..=n as i64)
            .map(|t| {
                let mut s = [0.0; 3];
                for i in t - h as i64 + 1..=t - h as i64 + w as i64 {
                    let di = d[reflect(i, n) - 1];
                    for c in 0..3 {
                        s[c] += di[c];
                    }
                }
                [s[0] * fs / w as f64, s[1] * fs / w as f64, s[2] * fs / w as f64]
            })
            .collect()
    }

    #[test]
    fn windows_of_the_spec() {
        assert_eq!(window_frames(100.0, 120.0), (12, 6));
        assert_eq!(window_frames(250.0, 120.0), (30, 15));
        assert_eq!(window_frames(100.0, 30.0), (3, 2));
        assert_eq!(window_frames(250.0, 30.0), (8, 4));
        assert_eq!(window_frames(100.0, 60.0), (6, 3));
        assert_eq!(window_frames(250.0, 60.0), (15, 8));
        assert_eq!(window_frames(0.0, 120.0), (1, 1));
        assert_eq!(window_frames(100.0, f64::NAN), (1, 1));
    }

    #[test]
    fn reflect_mirrors_with_edge_repeat() {
        let n = 4;
        let got: Vec<usize> = (-9..=14).map(|i| reflect(i, n)).collect();
        let want = vec![
            2, 1, 1, 2, 3, 4, 4, 3, 2, 1, // i = -9..=0
            1, 2, 3, 4, // i = 1..=4
            4, 3, 2, 1, 1, 2, 3, 4, 4, 3, // i = 5..=14
        ];
        assert_eq!(got, want);
        // Explicit checks.
        assert_eq!(reflect(1, n), 1);
        assert_eq!(reflect(4, n), 4);
        assert_eq!(reflect(0, n), 1);
        assert_eq!(reflect(-1, n), 2);
        assert_eq!(reflect(-3, n), 4);
        assert_eq!(reflect(-4, n), 4); // second mirror repeats the edge again
        assert_eq!(reflect(-5, n), 3);
        assert_eq!(reflect(5, n), 4);
        assert_eq!(reflect(6, n), 3);
        assert_eq!(reflect(8, n), 1);
        assert_eq!(reflect(9, n), 1);
        assert_eq!(reflect(10, n), 2);
        assert_eq!(reflect(0, 1), 1);
        assert_eq!(reflect(-7, 1), 1);
    }

    #[test]
    fn prefix_sums_match_the_formula() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for &n in &[1usize, 2, 3, 5, 7, 8, 13, 29, 31, 64, 200] {
            let x: Vec<Vec3> = (0..n).map(|_| [rnd(), rnd(), rnd()]).collect();
            for &(fs, w) in &[
                (120.0, 100.0),
                (120.0, 250.0),
                (30.0, 100.0),
                (30.0, 250.0),
                (60.0, 0.0),
                (29.97, 100.0),
            ] {
                let a = smoothed_velocity(&x, fs, w);
                let b = naive(&x, fs, w);
                assert_eq!(a.len(), n);
                for (p, q) in a.iter().zip(&b) {
                    for c in 0..3 {
                        assert!((p[c] - q[c]).abs() < 1e-9, "n={n} fs={fs} w={w}: {p:?} vs {q:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn constant_velocity_is_exact_everywhere() {
        // x = 0.5 t along X: d is constant, so mirroring changes nothing.
        let x: Vec<Vec3> = (0..50).map(|t| [0.5 * t as f64, 1.0, -2.0]).collect();
        for &(fs, w) in &[
            (120.0, 100.0),
            (120.0, 250.0),
            (30.0, 100.0),
            (30.0, 250.0),
            (30.0, 0.0),
        ] {
            for v in smoothed_velocity(&x, fs, w) {
                assert!((v[0] - 0.5 * fs).abs() < 1e-9);
                assert!(v[1].abs() < 1e-12 && v[2].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn window_placement_30_fps() {
        // A single unit step between frames 10 and 11 (1-based d[10] = 1).
        // At 30 fps, 100 ms: W = 3, h = 2, v[t] sums d[t-1..t+1], so frames
        // 9, 10, 11 see it; at 250 ms W = 8, h = 4: d[t-3..t+4], frames 6..13.
        let x: Vec<Vec3> = (1..=20).map(|t| [if t > 10 { 1.0 } else { 0.0 }, 0.0, 0.0]).collect();
        let v = smoothed_velocity(&x, 30.0, 100.0);
        let hot: Vec<usize> = (0..20).filter(|&i| v[i][0] != 0.0).map(|i| i + 1).collect();
        assert_eq!(hot, vec![9, 10, 11]);
        assert!((v[9][0] - 10.0).abs() < 1e-12); // 30 · 1/3
        let v = smoothed_velocity(&x, 30.0, 250.0);
        let hot: Vec<usize> = (0..20).filter(|&i| v[i][0] != 0.0).map(|i| i + 1).collect();
        assert_eq!(hot, (6..=13).collect::<Vec<_>>());
        assert!((v[9][0] - 30.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn window_placement_120_hz() {
        // 120 Hz, 100 ms: W = 12, h = 6: d[t-5..t+6]; 250 ms: W = 30, h = 15:
        // d[t-14..t+15].
        let x: Vec<Vec3> = (1..=80).map(|t| [if t > 40 { 1.0 } else { 0.0 }, 0.0, 0.0]).collect();
        let v = smoothed_velocity(&x, 120.0, 100.0);
        let hot: Vec<usize> = (0..80).filter(|&i| v[i][0] != 0.0).map(|i| i + 1).collect();
        assert_eq!(hot, (34..=45).collect::<Vec<_>>());
        assert!((v[39][0] - 10.0).abs() < 1e-12);
        let v = smoothed_velocity(&x, 120.0, 250.0);
        let hot: Vec<usize> = (0..80).filter(|&i| v[i][0] != 0.0).map(|i| i + 1).collect();
        assert_eq!(hot, (25..=54).collect::<Vec<_>>());
        assert!((v[39][0] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn unsmoothed_is_forward_difference() {
        let x: Vec<Vec3> = [0.0, 1.0, 3.0, 6.0].iter().map(|&a| [a, 0.0, 0.0]).collect();
        let v = smoothed_velocity(&x, 10.0, 0.0);
        let got: Vec<f64> = v.iter().map(|p| p[0]).collect();
        assert_eq!(got, vec![10.0, 20.0, 30.0, 30.0]);
    }

    #[test]
    fn short_and_single_frame_clips() {
        assert!(smoothed_velocity(&[], 120.0, 100.0).is_empty());
        let v = smoothed_velocity(&[[1.0, 2.0, 3.0]], 120.0, 250.0);
        assert_eq!(v, vec![[0.0; 3]]);
        // Two frames, 30-frame window: every frame sees the same d.
        let v = smoothed_velocity(&[[0.0; 3], [1.0, 0.0, 0.0]], 120.0, 250.0);
        for p in v {
            assert!((p[0] - 120.0).abs() < 1e-9);
        }
    }
}
