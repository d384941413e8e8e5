//! Motion augmentation: new clips from a recorded one, for benchmarks at
//! scales no recorded library reaches.
//!
//! An [`Augment`] changes the *motion* (the canonical joint positions),
//! before features are computed, so that an augmented clip's poses differ
//! from its source's the way another take of the same action would:
//!
//! * **yaw**: a rotation about the vertical (Y) axis through the first
//!   frame's root;
//! * **mirror**: left ↔ right (X negated, left and right joints swapped);
//! * **time warp**: resampling at a different speed (`speed` source frames
//!   per output frame) with a smooth, monotonic wobble of the time axis
//!   (`warp`: the wobble's amplitude in frames), by linear interpolation;
//! * **per-joint noise**: each joint displaced by a smooth random offset
//!   (two sinusoids per joint and axis with random phases and periods of
//!   ½–3 s), of amplitude `noise` × the clip's body size (the mean
//!   root–neck distance of the first frame).
//!
//! Everything is deterministic for a seed ([`Augment::random`]).

use crate::canonical::{CanonicalMotion, Frame, Joint, JOINT_COUNT};

/// One augmentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Augment {
    /// Rotation about the vertical axis, radians.
    pub yaw: f64,
    /// Swap left and right.
    pub mirror: bool,
    /// Source frames per output frame (> 0): 1.25 plays 25 % faster.
    pub speed: f64,
    /// Amplitude of the time wobble, in source frames.
    pub warp: f64,
    /// Noise amplitude relative to the body size.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Augment {
    /// The identity: no change at all.
    pub fn identity() -> Augment {
        Augment {
            yaw: 0.0,
            mirror: false,
            speed: 1.0,
            warp: 0.0,
            noise: 0.0,
            seed: 0,
        }
    }

    /// A random augmentation: yaw uniform in [0, 2π), mirrored half the
    /// time, speed in [0.8, 1.25], wobble up to 3 frames, noise 1–3 % of
    /// the body size.
    pub fn random(seed: u64) -> Augment {
        let mut r = Rng(seed ^ 0xA076_1D64_78BD_642F);
        Augment {
            yaw: r.unit() * std::f64::consts::TAU,
            mirror: r.next() & 1 == 1,
            speed: 0.8 * (1.25f64 / 0.8).powf(r.unit()),
            warp: 3.0 * r.unit(),
            noise: 0.01 + 0.02 * r.unit(),
            seed: r.next(),
        }
    }
}

/// A small deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The source time of output frame `j`, and the number of output frames.
fn time_map(n: usize, speed: f64, warp: f64) -> Vec<f64> {
    let speed = if speed.is_finite() && speed > 0.0 { speed } else { 1.0 };
    // Wobble period: 60 output frames; its slope is bounded by half the
    // speed so that time never runs backwards.
    let period = 60.0;
    let max_amp = 0.5 * speed * period / std::f64::consts::TAU;
    let amp = warp.clamp(0.0, max_amp);
    let last = (n - 1) as f64;
    let mut out = Vec::with_capacity((last / speed) as usize + 2);
    let mut j = 0usize;
    loop {
        let t = j as f64 * speed + amp * (std::f64::consts::TAU * j as f64 / period).sin();
        if t > last + 1e-9 {
            break;
        }
        out.push(t.clamp(0.0, last));
        j += 1;
    }
    out
}

/// Applies `a` to `m`, giving a new motion (at least one frame).
pub fn apply(m: &CanonicalMotion, a: &Augment) -> CanonicalMotion {
    if m.frames.is_empty() {
        return m.clone();
    }
    let n = m.frames.len();
    // Time warp.
    let times = if a.speed == 1.0 && a.warp == 0.0 {
        (0..n).map(|t| t as f64).collect()
    } else {
        time_map(n, a.speed, a.warp)
    };
    let mut frames: Vec<Frame> = times
        .iter()
        .map(|&t| {
            let i = t.floor() as usize;
            let f = t - i as f64;
            if f == 0.0 || i + 1 >= n {
                m.frames[i.min(n - 1)]
            } else {
                let (x, y) = (&m.frames[i], &m.frames[i + 1]);
                let mut o = [[0.0; 3]; JOINT_COUNT];
                for k in 0..JOINT_COUNT {
                    for d in 0..3 {
                        o[k][d] = x[k][d] + f * (y[k][d] - x[k][d]);
                    }
                }
                o
            }
        })
        .collect();
    let origin = m.frames[0][Joint::Root.index()];
    // Mirror.
    if a.mirror {
        for fr in frames.iter_mut() {
            let old = *fr;
            for j in Joint::ALL {
                let p = old[j.mirror().index()];
                fr[j.index()] = [2.0 * origin[0] - p[0], p[1], p[2]];
            }
        }
    }
    // Yaw about the vertical through the first root.
    if a.yaw != 0.0 {
        let (s, c) = a.yaw.sin_cos();
        for fr in frames.iter_mut() {
            for p in fr.iter_mut() {
                let (x, z) = (p[0] - origin[0], p[2] - origin[2]);
                p[0] = origin[0] + c * x + s * z;
                p[2] = origin[2] - s * x + c * z;
            }
        }
    }
    // Smooth per-joint noise.
    if a.noise > 0.0 {
        let size = dist(m.frames[0][Joint::Root.index()], m.frames[0][Joint::Neck.index()]).max(1e-9);
        let amp = a.noise * size;
        let rate = if m.frame_rate > 0.0 { m.frame_rate } else { 60.0 };
        let mut r = Rng(a.seed);
        // Per joint and axis: two sinusoids (angular frequency per output frame, phase).
        let mut waves = [[[(0.0f64, 0.0f64); 2]; 3]; JOINT_COUNT];
        for w in waves.iter_mut().flatten().flatten() {
            let period_s = 0.5 + 2.5 * r.unit();
            *w = (
                std::f64::consts::TAU / (period_s * rate),
                r.unit() * std::f64::consts::TAU,
            );
        }
        for (t, fr) in frames.iter_mut().enumerate() {
            for (k, p) in fr.iter_mut().enumerate() {
                for d in 0..3 {
                    let [(w1, p1), (w2, p2)] = waves[k][d];
                    p[d] += amp * 0.5 * ((w1 * t as f64 + p1).sin() + (w2 * t as f64 + p2).sin());
                }
            }
        }
    }
    CanonicalMotion {
        frame_rate: m.frame_rate,
        frames,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_map_is_monotonic_and_covers_the_clip() {
        for &(speed, warp) in &[(1.0, 0.0), (0.8, 3.0), (1.25, 3.0), (2.0, 100.0)] {
            let t = time_map(200, speed, warp);
            assert_eq!(t[0], 0.0);
            assert!(t.windows(2).all(|w| w[1] > w[0]), "speed {speed} warp {warp}");
            assert!(*t.last().unwrap() <= 199.0);
            assert!(*t.last().unwrap() > 199.0 - 2.0 * speed - warp.min(100.0));
        }
    }
}
