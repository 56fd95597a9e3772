//! The "bas-relief": a quasi-planar carved slab, the height field
//! `z = h(x, y)` over a rectangle, with an exact analytic normal.
//!
//! Input: a point `(x, y)` of the rectangle; output: the surface point, its
//! unit normal and its area element. Pure functions of constant tables: no
//! allocation, any thread. Only the carved face is modelled (a bas-relief
//! is scanned from the front).
//!
//! # Formulas
//!
//! Over `[-W/2, W/2] x [-H/2, H/2]` with `W, H` = [`SIZE`] (1.0 m x 0.7 m):
//!
//! `h(x, y) = sum_k B_k exp(-(((x - x_k) / s_k)^2 + ((y - y_k) / t_k)^2))
//!          + sum_j A_j sin(f_j (d_j . (x, y)) + phi_j)
//!          - sum_g G_g exp(-(sin(f_g (d_g . (x, y))) / w_g)^2)`
//!
//! The Gaussian mounds (`B` 1 to 4 cm, widths 5 to 20 cm) are the carved
//! figures; the sines (`A` 0.1 to 0.2 mm, wavelengths 2 to 6 mm) are chisel
//! texture; the grooves (`G` ~ 1 mm, spacing ~ 1 cm) are incised lines.
//! The gradient `(h_x, h_y)` is the analytic derivative of each term
//! (`d/dx exp(-Q) = -exp(-Q) 2 (x - x_k) / s_k^2`, and for the grooves as in
//! [`super::statue`]), the outward normal is
//! `n = (-h_x, -h_y, 1) / sqrt(1 + h_x^2 + h_y^2)` and the area element
//! `dA = sqrt(1 + h_x^2 + h_y^2) dx dy`.

use super::statue::Exact;
use super::trig::sin_cos;

/// Width and height of the slab, metres.
pub const SIZE: [f64; 2] = [1.0, 0.7];

/// `(B, x0, y0, s, t)`: height, centre and widths of a mound.
const MOUNDS: [(f64, f64, f64, f64, f64); 6] = [
    (0.04, -0.25, 0.05, 0.08, 0.2),
    (0.035, 0.0, 0.0, 0.1, 0.22),
    (0.03, 0.25, -0.02, 0.07, 0.18),
    (0.02, -0.1, 0.2, 0.05, 0.05),
    (0.02, 0.12, 0.21, 0.05, 0.05),
    (0.01, 0.38, 0.25, 0.12, 0.06),
];

/// `(A, f, dx, dy, phi)`: chisel texture.
const WAVES: [(f64, f64, f64, f64, f64); 4] = [
    (0.0002, 1000.0, 0.8, 0.6, 0.3),
    (0.00015, 1300.0, -0.6, 0.8, 1.2),
    (0.0001, 2100.0, 1.0, 0.0, 2.2),
    (0.00008, 3000.0, 0.0, 1.0, 0.4),
];

/// `(G, f, dx, dy, w)`: incised lines.
const GROOVES: [(f64, f64, f64, f64, f64); 2] = [
    (0.001, 300.0, 0.0, 1.0, 0.2),
    (0.0008, 250.0, 0.707, 0.707, 0.25),
];

/// The bas-relief surface (stateless).
#[derive(Debug, Clone, Copy, Default)]
pub struct BasRelief;

impl BasRelief {
    /// `h(x, y)` and `(h_x, h_y)`.
    pub fn height_and_gradient(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let mut h = 0.0;
        let mut g = [0.0; 2];
        for &(b, x0, y0, s, t) in &MOUNDS {
            let (dx, dy) = (x - x0, y - y0);
            let e = b * (-((dx / s).powi(2) + (dy / t).powi(2))).exp();
            h += e;
            g[0] -= e * 2.0 * dx / (s * s);
            g[1] -= e * 2.0 * dy / (t * t);
        }
        for &(a, f, dx, dy, phi) in &WAVES {
            let (s, c) = sin_cos(f * (dx * x + dy * y) + phi);
            h += a * s;
            g[0] += a * f * c * dx;
            g[1] += a * f * c * dy;
        }
        for &(depth, f, dx, dy, w) in &GROOVES {
            let (s, c) = sin_cos(f * (dx * x + dy * y));
            let q = s / w;
            let e = (-q * q).exp();
            h -= depth * e;
            let k = depth * e * 2.0 * s * c * f / (w * w);
            g[0] += k * dx;
            g[1] += k * dy;
        }
        (h, g)
    }

    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.height_and_gradient(x, y).0
    }

    /// The surface point above `(x, y)`, its exact normal and area element.
    pub fn at(&self, x: f64, y: f64) -> Exact {
        let (h, [hx, hy]) = self.height_and_gradient(x, y);
        let m = (1.0 + hx * hx + hy * hy).sqrt();
        Exact {
            position: [x, y, h],
            normal: [-hx / m, -hy / m, 1.0 / m],
            area_element: m,
        }
    }

    pub fn exact_normal_at(&self, x: f64, y: f64) -> [f64; 3] {
        self.at(x, y).normal
    }

    /// First-order signed distance (positive in front): the vertical offset
    /// `z - h(x, y)` times `n_z`. Exact for a plane; off by `O(d^2 kappa)`.
    pub fn signed_distance_estimate(&self, p: [f64; 3]) -> f64 {
        let e = self.at(p[0], p[1]);
        (p[2] - e.position[2]) * e.normal[2]
    }
}
