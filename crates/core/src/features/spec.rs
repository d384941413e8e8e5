//! The threshold pairs of `docs/features-spec.md` §3 (the toolbox's `_robust` values)
//! and the body measures they are relative to.

use crate::canonical::{Frame, Joint};
use crate::pose::FEATURE_COUNT;

use crate::geom::dist;

/// A body measure of `docs/features-spec.md` §0, taken on the clip's first frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// |rshoulder − relbow|, "hl".
    HlR,
    /// |lshoulder − lelbow|, "hlL".
    HlL,
    /// |rshoulder − lshoulder|, shoulder width.
    Sw,
    /// |rhip − lhip|, hip width.
    Hw,
    /// |neck − chest|, the thorax segment.
    Cl,
    /// Body length: ankle–knee–hip (right) + root–belly–chest–neck–head–headtop.
    Bl,
    /// No measure: the value is in degrees.
    Deg,
}

impl Measure {
    /// Short name used in tables ("hl", "hlL", "sw", "hw", "cl", "bl", "°").
    pub const fn symbol(self) -> &'static str {
        match self {
            Measure::HlR => "hl",
            Measure::HlL => "hlL",
            Measure::Sw => "sw",
            Measure::Hw => "hw",
            Measure::Cl => "cl",
            Measure::Bl => "bl",
            Measure::Deg => "°",
        }
    }
}

/// A comparison of a feature's continuous value x with thresholds.
/// NaN (the value of a degenerate frame) fails every test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Test {
    /// x > a
    Gt(f64),
    /// x ≥ a
    Ge(f64),
    /// x < a
    Lt(f64),
    /// x ≤ a
    Le(f64),
    /// a ≤ x ≤ b
    Between(f64, f64),
}

impl Test {
    /// Whether x passes.
    #[inline(always)]
    pub fn eval(self, x: f64) -> bool {
        match self {
            Test::Gt(a) => x > a,
            Test::Ge(a) => x >= a,
            Test::Lt(a) => x < a,
            Test::Le(a) => x <= a,
            Test::Between(a, b) => a <= x && x <= b,
        }
    }

    /// The same test with its thresholds multiplied by `k`.
    pub fn scaled(self, k: f64) -> Test {
        match self {
            Test::Gt(a) => Test::Gt(a * k),
            Test::Ge(a) => Test::Ge(a * k),
            Test::Lt(a) => Test::Lt(a * k),
            Test::Le(a) => Test::Le(a * k),
            Test::Between(a, b) => Test::Between(a * k, b * k),
        }
    }
}

/// One feature's definition in numbers: the strict test that switches it
/// on, the lenient test that holds it, both in units of `measure` (per
/// second for velocity features).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureSpec {
    /// F-number, 1..=39.
    pub number: usize,
    /// Strict ("on") test, thresholds in units of `measure`.
    pub on: Test,
    /// Lenient ("off"/hold) test, thresholds in units of `measure`.
    pub hold: Test,
    /// What the thresholds are relative to.
    pub measure: Measure,
    /// Whether x is a rate (thresholds are `measure` per second).
    pub per_second: bool,
}

const fn f(number: usize, on: Test, hold: Test, measure: Measure, per_second: bool) -> FeatureSpec {
    FeatureSpec {
        number,
        on,
        hold,
        measure,
        per_second,
    }
}

use Measure::*;
use Test::*;

/// The 39 features' thresholds, F1 first (`docs/features-spec.md` §3, toolbox values).
pub const FEATURE_SPECS: [FeatureSpec; FEATURE_COUNT] = [
    f(1, Gt(1.8), Gt(1.3), HlL, true),
    f(2, Gt(1.8), Gt(1.3), HlL, true),
    f(3, Ge(0.2), Ge(0.0), Cl, false),
    f(4, Ge(0.2), Ge(0.0), Cl, false),
    f(5, Gt(1.8), Gt(1.3), HlL, true),
    f(6, Gt(1.8), Gt(1.3), HlL, true),
    f(7, Between(0.0, 110.0), Le(120.0), Deg, false),
    f(8, Between(0.0, 110.0), Le(120.0), Deg, false),
    f(9, Ge(2.5), Ge(2.0), Sw, false),
    f(10, Ge(1.4), Ge(1.2), HlR, true),
    f(11, Ge(1.4), Ge(1.2), HlR, true),
    f(12, Ge(1.4), Ge(1.2), HlR, true),
    f(13, Ge(2.5), Ge(2.0), HlR, true),
    f(14, Ge(2.5), Ge(2.0), HlR, true),
    f(15, Ge(0.375), Ge(0.0), HlR, false),
    f(16, Ge(0.375), Ge(0.0), HlR, false),
    f(17, Ge(1.2), Ge(1.0), HlR, false),
    f(18, Ge(1.2), Ge(1.0), HlR, false),
    f(19, Ge(2.1), Ge(1.8), HlR, false),
    f(20, Le(110.0), Le(120.0), Deg, false),
    f(21, Le(110.0), Le(120.0), Deg, false),
    f(22, Le(-0.125), Le(0.0), Hw, false),
    f(23, Ge(1.5), Ge(1.3), HlR, true),
    f(24, Ge(1.5), Ge(1.3), HlR, true),
    f(25, Ge(2.5), Ge(2.0), HlR, true),
    f(26, Ge(2.5), Ge(2.0), HlR, true),
    f(27, Lt(150.0), Lt(155.0), Deg, false),
    f(28, Lt(150.0), Lt(155.0), Deg, false),
    f(29, Gt(50.0), Gt(45.0), Deg, false),
    f(30, Gt(50.0), Gt(45.0), Deg, false),
    f(31, Lt(-0.5), Lt(-0.35), HlR, false),
    f(32, Between(70.0, 110.0), Between(60.0, 120.0), Deg, false),
    f(33, Lt(1.2), Lt(1.4), HlR, false),
    f(34, Lt(1.2), Lt(1.4), HlR, false),
    f(35, Gt(0.4), Gt(0.35), HlL, false),
    f(36, Lt(-0.4), Lt(-0.35), HlL, false),
    f(37, Le(0.8), Le(0.9), Bl, false),
    f(38, Ge(3.25), Ge(3.0), HlR, false),
    f(39, Ge(2.3), Ge(2.0), HlR, true),
];

/// The body measures of `docs/features-spec.md` §0, on one frame (the toolbox uses
/// the clip's first).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyMeasures {
    /// |rshoulder − relbow|
    pub hl_r: f64,
    /// |lshoulder − lelbow|
    pub hl_l: f64,
    /// |rshoulder − lshoulder|
    pub sw: f64,
    /// |rhip − lhip|
    pub hw: f64,
    /// |neck − chest|
    pub cl: f64,
    /// body length
    pub bl: f64,
}

impl BodyMeasures {
    /// The measures of one frame.
    pub fn from_frame(fr: &Frame) -> BodyMeasures {
        let p = |j: Joint| fr[j.index()];
        let d = |a: Joint, b: Joint| dist(p(a), p(b));
        use Joint as J;
        BodyMeasures {
            hl_r: d(J::RShoulder, J::RElbow),
            hl_l: d(J::LShoulder, J::LElbow),
            sw: d(J::RShoulder, J::LShoulder),
            hw: d(J::RHip, J::LHip),
            cl: d(J::Neck, J::Chest),
            bl: d(J::RAnkle, J::RKnee)
                + d(J::RKnee, J::RHip)
                + d(J::Root, J::Belly)
                + d(J::Belly, J::Chest)
                + d(J::Chest, J::Neck)
                + d(J::Neck, J::Head)
                + d(J::Head, J::HeadTop),
        }
    }

    /// The value of one measure (1 for degrees).
    pub fn get(&self, m: Measure) -> f64 {
        match m {
            Measure::HlR => self.hl_r,
            Measure::HlL => self.hl_l,
            Measure::Sw => self.sw,
            Measure::Hw => self.hw,
            Measure::Cl => self.cl,
            Measure::Bl => self.bl,
            Measure::Deg => 1.0,
        }
    }
}

/// One clip's concrete thresholds: [`FEATURE_SPECS`] scaled by its
/// [`BodyMeasures`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Strict tests, F1 first.
    pub on: [Test; FEATURE_COUNT],
    /// Lenient tests, F1 first.
    pub hold: [Test; FEATURE_COUNT],
    /// The same tests as closed intervals `lo ≤ x ≤ hi` (strict bounds moved
    /// to the adjacent float, which is exact), for branch-free evaluation.
    on_lo: [f64; FEATURE_COUNT],
    on_hi: [f64; FEATURE_COUNT],
    hold_lo: [f64; FEATURE_COUNT],
    hold_hi: [f64; FEATURE_COUNT],
    /// For the angle features: the on and hold intervals on the angle's
    /// cosine, and the cosines of their bounds (where the decision needs the
    /// angle itself).
    cos: [AngleCos; 9],
}

/// The tests of one angle feature in the cosine domain.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AngleCos {
    index: usize,
    on: (f64, f64),
    hold: (f64, f64),
}

/// Cosines closer than this to an interval bound are decided on the angle.
/// Thresholds lie between 45° and 155°, where acos is well conditioned, so
/// outside this band the cosine decides exactly as the angle would.
const COS_GUARD: f64 = 1e-9;

/// The interval of cosines whose angle (degrees) lies in [lo, hi].
fn cos_interval((lo, hi): (f64, f64)) -> (f64, f64) {
    let c = |deg: f64| deg.to_radians().cos();
    let clo = if hi >= 180.0 { f64::NEG_INFINITY } else { c(hi) };
    let chi = if lo <= 0.0 { f64::INFINITY } else { c(lo) };
    (clo, chi)
}

#[inline(always)]
fn near(c: f64, (a, b): (f64, f64)) -> bool {
    (c - a).abs() < COS_GUARD || (c - b).abs() < COS_GUARD
}

/// `(lo, hi)` with `t.eval(x) ⇔ lo ≤ x ≤ hi` for every x (NaN fails both).
fn interval(t: Test) -> (f64, f64) {
    match t {
        Test::Gt(a) => (a.next_up(), f64::INFINITY),
        Test::Ge(a) => (a, f64::INFINITY),
        Test::Lt(a) => (f64::NEG_INFINITY, a.next_down()),
        Test::Le(a) => (f64::NEG_INFINITY, a),
        Test::Between(a, b) => (a, b),
    }
}

impl Thresholds {
    /// The thresholds of a clip with these measures.
    pub fn new(m: &BodyMeasures) -> Thresholds {
        let mut th = Thresholds {
            on: [Test::Ge(0.0); FEATURE_COUNT],
            hold: [Test::Ge(0.0); FEATURE_COUNT],
            on_lo: [0.0; FEATURE_COUNT],
            on_hi: [0.0; FEATURE_COUNT],
            hold_lo: [0.0; FEATURE_COUNT],
            hold_hi: [0.0; FEATURE_COUNT],
            cos: [AngleCos {
                index: 0,
                on: (0.0, 0.0),
                hold: (0.0, 0.0),
            }; 9],
        };
        let mut nc = 0;
        for (i, s) in FEATURE_SPECS.iter().enumerate() {
            let k = m.get(s.measure);
            th.on[i] = s.on.scaled(k);
            th.hold[i] = s.hold.scaled(k);
            (th.on_lo[i], th.on_hi[i]) = interval(th.on[i]);
            (th.hold_lo[i], th.hold_hi[i]) = interval(th.hold[i]);
            if s.measure == Measure::Deg && nc < th.cos.len() {
                th.cos[nc] = AngleCos {
                    index: i,
                    on: cos_interval((th.on_lo[i], th.on_hi[i])),
                    hold: cos_interval((th.hold_lo[i], th.hold_hi[i])),
                };
                nc += 1;
            }
        }
        th
    }

    /// [`Thresholds::eval`] for values whose angle features hold the
    /// angle's cosine instead of the angle: the same results, computing the
    /// angle only for a cosine within 1e-9 of a threshold's.
    #[inline]
    #[allow(clippy::needless_range_loop)] // five arrays indexed by feature
    pub(crate) fn eval_angle_cosines(&self, x: &[f64; FEATURE_COUNT]) -> (u64, u64) {
        let mut on = 0u64;
        let mut hold = 0u64;
        for i in 0..FEATURE_COUNT {
            let v = x[i];
            on |= (((self.on_lo[i] <= v) & (v <= self.on_hi[i])) as u64) << i;
            hold |= (((self.hold_lo[i] <= v) & (v <= self.hold_hi[i])) as u64) << i;
        }
        for a in &self.cos {
            let i = a.index;
            let c = x[i];
            let (o, h) = if near(c, a.on) || near(c, a.hold) {
                let d = c.acos().to_degrees();
                (self.on[i].eval(d), self.hold[i].eval(d))
            } else {
                (a.on.0 <= c && c <= a.on.1, a.hold.0 <= c && c <= a.hold.1)
            };
            on = on & !(1 << i) | (o as u64) << i;
            hold = hold & !(1 << i) | (h as u64) << i;
        }
        (on, hold)
    }

    /// The strict and lenient test results of one frame's values, packed
    /// (bit i−1 = F_i).
    #[inline]
    #[allow(clippy::needless_range_loop)] // five arrays indexed by feature
    pub fn eval(&self, x: &[f64; FEATURE_COUNT]) -> (u64, u64) {
        let mut on = 0u64;
        let mut hold = 0u64;
        for i in 0..FEATURE_COUNT {
            let v = x[i];
            on |= (((self.on_lo[i] <= v) & (v <= self.on_hi[i])) as u64) << i;
            hold |= (((self.hold_lo[i] <= v) & (v <= self.hold_hi[i])) as u64) << i;
        }
        (on, hold)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_are_exact() {
        let xs = [
            -1.0,
            -0.5,
            0.0,
            0.3,
            1.0,
            1.0f64.next_up(),
            1.0f64.next_down(),
            2.0,
            f64::NAN,
            f64::INFINITY,
        ];
        for t in [
            Test::Gt(1.0),
            Test::Ge(1.0),
            Test::Lt(1.0),
            Test::Le(1.0),
            Test::Between(0.0, 1.0),
            Test::Lt(-0.5),
            Test::Gt(0.0),
        ] {
            let (lo, hi) = interval(t);
            for &x in &xs {
                assert_eq!(t.eval(x), lo <= x && x <= hi, "{t:?} at {x}");
            }
        }
    }

    #[test]
    fn cosine_evaluation_matches_angles() {
        let th = Thresholds::new(&BodyMeasures {
            hl_r: 1.0,
            hl_l: 1.0,
            sw: 1.0,
            hw: 1.0,
            cl: 1.0,
            bl: 1.0,
        });
        let mut cosines = vec![f64::NAN, -1.0, 1.0, 0.0];
        for k in 0..=200_000 {
            cosines.push(-1.0 + k as f64 * 1e-5);
        }
        // Exactly at and around every threshold.
        for deg in [45.0f64, 50.0, 60.0, 70.0, 110.0, 120.0, 150.0, 155.0] {
            let c = deg.to_radians().cos();
            let mut u = c;
            let mut d = c;
            for _ in 0..50 {
                cosines.push(u);
                cosines.push(d);
                u = u.next_up();
                d = d.next_down();
            }
            cosines.push(c + 2e-9);
            cosines.push(c - 2e-9);
        }
        for &c in &cosines {
            let mut xc = [0.0; FEATURE_COUNT];
            let mut xd = [0.0; FEATURE_COUNT];
            for a in &th.cos {
                xc[a.index] = c;
                xd[a.index] = c.acos().to_degrees();
            }
            assert_eq!(th.eval_angle_cosines(&xc), th.eval(&xd), "cos {c}");
        }
    }

    #[test]
    fn strict_tests_imply_lenient_ones() {
        // on ⇒ hold for all 39 features, for any positive measure.
        for (i, s) in FEATURE_SPECS.iter().enumerate() {
            assert_eq!(s.number, i + 1);
            for k in 0..2000 {
                let x = -400.0 + 0.4 * k as f64;
                if s.on.eval(x) {
                    assert!(s.hold.eval(x), "F{} at {x}", s.number);
                }
            }
        }
    }
}
