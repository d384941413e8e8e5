//! The primitives of `docs/features-spec.md` §2 on top of [`crate::geom`], with the
//! degenerate-geometry guard: a zero-length direction gives `None` (or NaN
//! for angles), and NaN fails every threshold test.

use crate::geom::{cross, dot, norm, sub, unit, Vec3};

/// Normal of `plane(a, b, c)`: unit((a − c) × (b − c)).
#[inline(always)]
pub(crate) fn plane_normal(a: Vec3, b: Vec3, c: Vec3) -> Option<Vec3> {
    unit(cross(sub(a, c), sub(b, c)))
}

/// `n · v`, or NaN when there is no normal.
#[inline(always)]
pub(crate) fn proj(n: Option<Vec3>, v: Vec3) -> f64 {
    match n {
        Some(n) => dot(n, v),
        None => f64::NAN,
    }
}

/// Cosine of the angle between two vectors, clamped to [−1, 1]; NaN when
/// either is zero.
#[inline(always)]
pub(crate) fn angle_cos(a: Vec3, b: Vec3) -> f64 {
    let den = norm(a) * norm(b);
    if den > 0.0 && den.is_finite() {
        (dot(a, b) / den).clamp(-1.0, 1.0)
    } else {
        f64::NAN
    }
}

/// The angle in degrees, in [0, 180], of a cosine from [`angle_cos`].
#[inline(always)]
pub(crate) fn cos_to_deg(c: f64) -> f64 {
    c.acos().to_degrees()
}

/// Angle between two vectors in degrees, in [0, 180]; NaN when either is
/// zero.
#[inline(always)]
#[allow(dead_code)]
pub(crate) fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    cos_to_deg(angle_cos(a, b))
}
