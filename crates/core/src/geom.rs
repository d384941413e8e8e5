//! Vector and rotation math: the one copy of it in the crate.
//!
//! Points and vectors are [`Vec3`] (`[x, y, z]`), matrices [`Mat3`]
//! (row-major, acting on column vectors), rotations right-handed. Every
//! function is written once here and used by the formats, forward
//! kinematics, the features and the synthesizer; the evaluation order of
//! each expression is part of its contract (poses must stay bit-identical
//! to `poses-reference.csv`), so change none of them lightly.

/// A 3-D point or vector.
pub type Vec3 = [f64; 3];

/// `a + b`.
#[inline(always)]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a − b`.
#[inline(always)]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a · b`.
#[inline(always)]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b`.
#[inline(always)]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `|a|`.
#[inline(always)]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// `|a − b|`.
#[inline(always)]
pub fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// v/|v|, or `None` when |v| is 0 (or not finite).
#[inline(always)]
pub fn unit(v: Vec3) -> Option<Vec3> {
    let n = norm(v);
    if n > 0.0 && n.is_finite() {
        Some([v[0] / n, v[1] / n, v[2] / n])
    } else {
        None
    }
}

/// A 3×3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// The axis for `x`, `y` or `z` (any case).
    pub fn from_letter(c: u8) -> Option<Axis> {
        match c.to_ascii_lowercase() {
            b'x' => Some(Axis::X),
            b'y' => Some(Axis::Y),
            b'z' => Some(Axis::Z),
            _ => None,
        }
    }

    /// Index 0, 1 or 2.
    pub const fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// Product `a · b`.
#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
        }
    }
    m
}

/// Product `m · v`.
#[inline]
pub fn mat_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// Transpose (the inverse of a rotation).
#[inline]
pub fn transpose(m: &Mat3) -> Mat3 {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

/// Elementary rotation by `radians` about `axis` (right-handed).
pub fn rotation(axis: Axis, radians: f64) -> Mat3 {
    let mut m = IDENTITY;
    post_rotate(&mut m, axis, radians.sin(), radians.cos());
    m
}

/// `m ← m · E(axis, θ)` given `s = sin θ`, `c = cos θ`. Only two columns
/// change, so this costs 12 multiplications instead of 27.
#[inline(always)]
pub fn post_rotate(m: &mut Mat3, axis: Axis, s: f64, c: f64) {
    // Columns (i, j) mix: col_i' = c·col_i + s·col_j, col_j' = c·col_j − s·col_i,
    // with (i, j) = (y, z) for X, (z, x) for Y, (x, y) for Z. One copy per
    // axis with constant indices, so that the matrix can stay in registers
    // (indices known only at run time put it on the stack, and reading it
    // back in wider pieces than it was written stalls).
    match axis {
        Axis::X => mix_columns::<1, 2>(m, s, c),
        Axis::Y => mix_columns::<2, 0>(m, s, c),
        Axis::Z => mix_columns::<0, 1>(m, s, c),
    }
}

#[inline(always)]
fn mix_columns<const I: usize, const J: usize>(m: &mut Mat3, s: f64, c: f64) {
    for row in m.iter_mut() {
        let a = row[I];
        let b = row[J];
        row[I] = c * a + s * b;
        row[J] = c * b - s * a;
    }
}

/// Rotation by Euler angles (radians) applied in the given order: the
/// matrix `E(axes[0], a[0]) · E(axes[1], a[1]) · …` (leftmost outermost).
pub fn euler(axes: &[Axis], angles: &[f64]) -> Mat3 {
    let mut m = IDENTITY;
    for (ax, a) in axes.iter().zip(angles) {
        post_rotate(&mut m, *ax, a.sin(), a.cos());
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-9)
    }

    #[test]
    fn elementary_rotations_are_right_handed() {
        let h = std::f64::consts::FRAC_PI_2;
        assert!(close(mat_vec(&rotation(Axis::X, h), &[0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
        assert!(close(mat_vec(&rotation(Axis::Y, h), &[0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
        assert!(close(mat_vec(&rotation(Axis::Z, h), &[1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
    }

    #[test]
    fn euler_is_leftmost_outermost() {
        let (a, b) = (0.3, -1.1);
        let m = euler(&[Axis::Z, Axis::X], &[a, b]);
        let expect = mat_mul(&rotation(Axis::Z, a), &rotation(Axis::X, b));
        for r in 0..3 {
            for c in 0..3 {
                assert!((m[r][c] - expect[r][c]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn vector_helpers() {
        let (a, b) = ([1.0, 2.0, 3.0], [-2.0, 0.5, 4.0]);
        assert_eq!(add(a, b), [-1.0, 2.5, 7.0]);
        assert_eq!(sub(a, b), [3.0, 1.5, -1.0]);
        assert_eq!(dot(a, b), 11.0);
        assert_eq!(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        assert_eq!(dot(cross(a, b), a), 0.0);
        assert_eq!(norm([3.0, 4.0, 0.0]), 5.0);
        assert_eq!(dist(a, a), 0.0);
        assert_eq!(unit([0.0, 0.0, 2.0]), Some([0.0, 0.0, 1.0]));
        assert_eq!(unit([0.0; 3]), None);
        assert_eq!(unit([f64::INFINITY, 0.0, 0.0]), None);
        assert_eq!(transpose(&transpose(&rotation(Axis::Y, 0.4))), rotation(Axis::Y, 0.4));
    }
}
