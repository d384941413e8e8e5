//! Small vector helpers and the primitives of `features.md` §2, with the
//! degenerate-geometry guard: a zero-length direction gives `None` (or NaN
//! for angles), and NaN fails every threshold test.

use crate::canonical::Vec3;

#[inline(always)]
pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
pub(crate) fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

#[inline(always)]
pub(crate) fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// v/|v|, or `None` when |v| is 0 (or not finite).
#[inline(always)]
pub(crate) fn unit(v: Vec3) -> Option<Vec3> {
    let n = norm(v);
    if n > 0.0 && n.is_finite() {
        Some([v[0] / n, v[1] / n, v[2] / n])
    } else {
        None
    }
}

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
