//! Error quadrics and their robust minimiser (Lindstrom 2000, section 3;
//! Garland and Heckbert 1997 for the plane quadric).
//!
//! Input: planes `n . x = d` added with weights; output: the point that
//! minimises the sum of squared distances to them. A quadric is ten `f64`
//! (80 bytes). Each is kept relative to its cell's centre, so that every
//! coordinate it sees is at most one cell long: `b` and `c` then carry no
//! absolute coordinates whose squares would cancel catastrophically (a map
//! coordinate of 1e6 m squared leaves no digits for a millimetre cell).
//! Single-threaded, no allocation.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

/// `E(x) = x^T A x + 2 b^T x + c`, with `A` symmetric stored as
/// `[a00, a01, a02, a11, a12, a22]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Quadric {
    pub a: [f64; 6],
    pub b: [f64; 3],
    pub c: f64,
}

/// Eigenvalues below `PSEUDO_INVERSE_EPS * largest` are treated as zero.
/// Lindstrom (2000, section 3.2) drops singular values that are small
/// relative to the largest, keeping the mean along those directions. The
/// threshold separates features from noise. A crease (equal point counts on
/// two planes whose normals differ by `theta`) has eigenvalues
/// `1 +- cos theta`, a ratio of `tan^2(theta / 2)`: 0.05 keeps every crease
/// sharper than 25 degrees. A flat cell whose normals scatter by about `s`
/// radians (scan noise) has tangential eigenvalues of order `s^2 / 4` of the
/// largest: 1e-3 already "constrains" the tangent directions at 4 degrees
/// of scatter and throws the representative about the cell (measured: a
/// torus with ~6 degrees of normal noise got 68 boundary loops and 0.15%
/// overlap at 1e-3, none at 0.05; see `tests/simplify_surface.rs`).
pub const PSEUDO_INVERSE_EPS: f64 = 0.05;

/// The threshold for mesh inputs. A mesh's vertices lie on its surface and
/// its faces' normals carry no scan noise, so small eigenvalues are real
/// curvature, not scatter: dropping them leaves the representative at the
/// chord (the mean of the cell's vertices) instead of on the surface.
/// 1e-3 keeps creases down to `2 atan(sqrt(1e-3))` = 3.6 degrees (Lindstrom
/// 2000 uses a relative threshold of this order for meshes).
pub const MESH_PSEUDO_INVERSE_EPS: f64 = 1e-3;

/// The `A` and `b` terms of [`Quadric::add_plane`], for records that keep
/// no constant (the clusterer's cells): the same operations in the same
/// order, so the same bits.
#[inline(always)]
pub(crate) fn add_plane_terms(a: &mut [f64; 6], b: &mut [f64; 3], n: [f64; 3], d: f64, w: f64) {
    let [x, y, z] = n;
    a[0] += w * x * x;
    a[1] += w * x * y;
    a[2] += w * x * z;
    a[3] += w * y * y;
    a[4] += w * y * z;
    a[5] += w * z * z;
    b[0] -= w * d * x;
    b[1] -= w * d * y;
    b[2] -= w * d * z;
}

impl Quadric {
    /// Adds `w * (n . x - d)^2` for a unit normal `n`.
    #[inline]
    pub fn add_plane(&mut self, n: [f64; 3], d: f64, w: f64) {
        add_plane_terms(&mut self.a, &mut self.b, n, d, w);
        self.c += w * d * d;
    }

    pub fn add(&mut self, o: &Quadric) {
        for i in 0..6 {
            self.a[i] += o.a[i];
        }
        for i in 0..3 {
            self.b[i] += o.b[i];
        }
        self.c += o.c;
    }

    /// `E(x)`.
    pub fn eval(&self, x: [f64; 3]) -> f64 {
        let ax = self.mul_a(x);
        dot(x, ax) + 2.0 * dot(self.b, x) + self.c
    }

    fn mul_a(&self, x: [f64; 3]) -> [f64; 3] {
        let a = &self.a;
        [
            a[0] * x[0] + a[1] * x[1] + a[2] * x[2],
            a[1] * x[0] + a[3] * x[1] + a[4] * x[2],
            a[2] * x[0] + a[4] * x[1] + a[5] * x[2],
        ]
    }

    /// The minimiser of `E` nearest to `mean` in the sense of the truncated
    /// pseudo-inverse: `x = m + A^+ (-b - A m)`, where `A^+` keeps only the
    /// eigen-directions whose eigenvalue is at least
    /// [`PSEUDO_INVERSE_EPS`] times the largest. Along the dropped
    /// directions `x` stays at `mean` (Lindstrom 2000, eq. 4). A quadric
    /// with no planes returns `mean`. The result is then clamped to the box
    /// `[-half, half]^3` (the cell, since the quadric is cell-relative).
    pub fn minimise_near(&self, mean: [f64; 3], half: f64) -> [f64; 3] {
        self.minimise_near_eps(mean, half, PSEUDO_INVERSE_EPS)
    }

    /// [`Quadric::minimise_near`] with eigenvalues below `eps` times the
    /// largest dropped.
    pub fn minimise_near_eps(&self, mean: [f64; 3], half: f64, eps: f64) -> [f64; 3] {
        self.minimise_with(sym_eigen(self.a), mean, half, eps)
    }

    /// [`Quadric::minimise_near_eps`] of two quadrics at once, the same
    /// bits as one at a time: their eigen-decompositions run interleaved
    /// ([`sym_eigen_pair`]), two independent chains of dependent square
    /// roots and divisions that the core overlaps.
    pub fn minimise_pair(
        q: [&Quadric; 2],
        mean: [[f64; 3]; 2],
        half: f64,
        eps: f64,
    ) -> [[f64; 3]; 2] {
        let [e0, e1] = sym_eigen_pair([q[0].a, q[1].a]);
        [
            q[0].minimise_with(e0, mean[0], half, eps),
            q[1].minimise_with(e1, mean[1], half, eps),
        ]
    }

    /// The minimiser from the eigen-decomposition of `A`.
    #[inline(always)]
    fn minimise_with(
        &self,
        (vals, vecs): ([f64; 3], [[f64; 3]; 3]),
        mean: [f64; 3],
        half: f64,
        eps: f64,
    ) -> [f64; 3] {
        let largest = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut x = mean;
        if largest > 0.0 && largest.is_finite() {
            let am = self.mul_a(mean);
            let r = [-self.b[0] - am[0], -self.b[1] - am[1], -self.b[2] - am[2]];
            for k in 0..3 {
                if vals[k] >= eps * largest {
                    let v = vecs[k];
                    let s = dot(v, r) / vals[k];
                    for i in 0..3 {
                        x[i] += s * v[i];
                    }
                }
            }
        }
        [
            x[0].clamp(-half, half),
            x[1].clamp(-half, half),
            x[2].clamp(-half, half),
        ]
    }
}

#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Eigen-decomposition of a symmetric 3x3 matrix (packed as in
/// [`Quadric::a`]) by cyclic Jacobi rotations (Golub and Van Loan,
/// section 8.5): unconditionally stable, converges quadratically; eight
/// sweeps reach f64 round-off for any 3x3 input. Returns the eigenvalues and
/// the unit eigenvectors (rows), in no particular order.
pub fn sym_eigen(p: [f64; 6]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut j = Jacobi::new(p);
    for _sweep in 0..8 {
        if j.converged() {
            break;
        }
        for (pi, qi) in PAIRS {
            j.rotate(pi, qi);
        }
    }
    j.result()
}

/// [`sym_eigen`] of two matrices, each through exactly the same operations
/// as alone (a matrix stops rotating at the sweep where it alone would),
/// interleaved rotation by rotation: one matrix's Jacobi is a chain of
/// dependent square roots and divisions, which leaves the core idle
/// between them, and a second, independent chain fills that time.
pub fn sym_eigen_pair(p: [[f64; 6]; 2]) -> [([f64; 3], [[f64; 3]; 3]); 2] {
    let mut j = p.map(Jacobi::new);
    let mut live = [true; 2];
    for _sweep in 0..8 {
        for (j, live) in j.iter().zip(&mut live) {
            *live = *live && !j.converged();
        }
        if live == [false; 2] {
            break;
        }
        for (pi, qi) in PAIRS {
            for (j, &live) in j.iter_mut().zip(&live) {
                if live {
                    j.rotate(pi, qi);
                }
            }
        }
    }
    j.map(|j| j.result())
}

/// The rotation planes of one cyclic Jacobi sweep.
const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// The state of [`sym_eigen`]: the matrix being diagonalised and the
/// accumulated rotations.
#[derive(Clone, Copy)]
struct Jacobi {
    m: [[f64; 3]; 3],
    v: [[f64; 3]; 3],
}

impl Jacobi {
    fn new(p: [f64; 6]) -> Self {
        Jacobi {
            m: [[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]],
            v: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// Off-diagonal mass at round-off: the sweeps stop.
    #[inline(always)]
    fn converged(&self) -> bool {
        let m = &self.m;
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        let diag = m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2];
        off <= 1e-30 * diag || off == 0.0
    }

    /// The rotation that zeroes `m[pi][qi]`.
    #[inline(always)]
    fn rotate(&mut self, pi: usize, qi: usize) {
        let (m, v) = (&mut self.m, &mut self.v);
        let apq = m[pi][qi];
        if apq == 0.0 {
            return;
        }
        let theta = (m[qi][qi] - m[pi][pi]) / (2.0 * apq);
        let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
        let t = if theta == 0.0 { 1.0 } else { t };
        let c = 1.0 / (t * t + 1.0).sqrt();
        let s = t * c;
        for row in m.iter_mut() {
            let (mp, mq) = (row[pi], row[qi]);
            row[pi] = c * mp - s * mq;
            row[qi] = s * mp + c * mq;
        }
        for k in 0..3 {
            let (mp, mq) = (m[pi][k], m[qi][k]);
            m[pi][k] = c * mp - s * mq;
            m[qi][k] = s * mp + c * mq;
        }
        for row in v.iter_mut() {
            let (vp, vq) = (row[pi], row[qi]);
            row[pi] = c * vp - s * vq;
            row[qi] = s * vp + c * vq;
        }
    }

    fn result(&self) -> ([f64; 3], [[f64; 3]; 3]) {
        let (m, v) = (&self.m, &self.v);
        let vals = [m[0][0], m[1][1], m[2][2]];
        // Columns of `v` are the eigenvectors; return them as rows.
        let vecs = [
            [v[0][0], v[1][0], v[2][0]],
            [v[0][1], v[1][1], v[2][1]],
            [v[0][2], v[1][2], v[2][2]],
        ];
        (vals, vecs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_reconstructs_matrix() {
        let p = [4.0, 1.0, -2.0, 3.0, 0.5, 5.0];
        let (vals, vecs) = sym_eigen(p);
        let full = [[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]];
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| vals[k] * vecs[k][i] * vecs[k][j]).sum();
                assert!(
                    (r - full[i][j]).abs() < 1e-12,
                    "{i}{j}: {r} vs {}",
                    full[i][j]
                );
            }
        }
    }

    /// Two matrices decomposed together give each the bits it gets alone,
    /// whichever converges first (a diagonal one at once, a dense one in
    /// several sweeps).
    #[test]
    fn eigen_pair_is_eigen_alone() {
        let ms = [
            [4.0, 1.0, -2.0, 3.0, 0.5, 5.0],
            [2.0, 0.0, 0.0, 1.0, 0.0, 7.0],
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1e-9, 3e-10, -2e-10, 4e-9, 1e-10, 2e-9],
        ];
        let bits = |(vals, vecs): ([f64; 3], [[f64; 3]; 3])| {
            (vals.map(f64::to_bits), vecs.map(|v| v.map(f64::to_bits)))
        };
        for a in ms {
            for b in ms {
                let [ea, eb] = sym_eigen_pair([a, b]);
                assert_eq!(bits(ea), bits(sym_eigen(a)), "{a:?} beside {b:?}");
                assert_eq!(bits(eb), bits(sym_eigen(b)), "{b:?} beside {a:?}");
            }
        }
    }

    #[test]
    fn three_planes_meet_at_their_corner() {
        let mut q = Quadric::default();
        q.add_plane([1.0, 0.0, 0.0], 0.1, 1.0);
        q.add_plane([0.0, 1.0, 0.0], -0.2, 1.0);
        q.add_plane([0.0, 0.0, 1.0], 0.3, 1.0);
        let x = q.minimise_near([0.0; 3], 1.0);
        for (a, b) in x.iter().zip([0.1, -0.2, 0.3]) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(q.eval(x).abs() < 1e-12);
    }
}
