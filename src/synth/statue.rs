//! The "statue": a closed, star-shaped surface with relief at several scales
//! and an exact analytic normal.
//!
//! Input: a unit direction `u`; output: the surface point, its unit normal
//! and its area element. Pure functions of fixed coefficient tables: no
//! allocation, any thread.
//!
//! # Formulas
//!
//! The surface is the radial graph `p(u) = r(u) u` over the unit sphere,
//! with `r(u) = E(u) (1 + D(u))`:
//!
//! - the body `E(u) = q(u)^(-1/2)`, `q(x) = (x/a)^2 + (y/b)^2 + (z/c)^2`,
//!   is the ellipsoid with semi-axes `a, b, c` = [`SEMI_AXES`] (2 m tall);
//! - the relief `D(u) = W(u) - V(u)`;
//! - the waves `W(u) = sum_k A_k sin(f_k (d_k . u) + phi_k)` are lobes
//!   (`f ~ 3..5`, `A ~ 0.05`), folds (`f ~ 15..25`, `A ~ 0.01`) and fine
//!   bumps (`f ~ 60..120`, `A ~ 0.0015`, wavelength 5 to 10 cm on the body);
//! - the grooves `V(u) = sum_g G_g exp(-(sin(f_g (d_g . u)) / w_g)^2)` are
//!   narrow Gaussian valleys along the zero sets of `sin(f_g d_g . u)`,
//!   about `w_g / f_g` radians wide.
//!
//! The bumps and grooves are far finer than a mesh of a few thousand
//! triangles can hold, which is what the normal maps are for.
//!
//! Every term is a function of the ambient point `x`, evaluated at `x = u`,
//! so its gradient `grad r` is analytic:
//! `grad E = -q^(-3/2) (x/a^2, y/b^2, z/c^2)`,
//! `grad D = sum_k A_k f_k cos(.) d_k + sum_g G_g exp(.) 2 s c f_g / w_g^2 d_g`
//! (`s, c` the sine and cosine of `f_g d_g . u`), and
//! `grad r = (1 + D) grad E + E grad D`.
//!
//! The surface is the zero set of `F(x) = |x| - r(x/|x|)`, whose gradient
//! on the surface is `u - P grad r / r` with `P = I - u u^T` (the chain rule
//! through `x/|x|`, whose Jacobian is `P/|x|`, and `|x| = r`). Hence the
//! outward unit normal
//!
//! `n(u) = normalize(u - P grad r(u) / r(u))`,
//!
//! and, since a patch of solid angle `dOmega` at distance `r` seen at angle
//! `alpha` to its normal has area `r^2 dOmega / cos alpha`, the area element
//! `dA = r^2 / (n . u) dOmega` (`n . u > 0` always: the surface is star-shaped
//! by construction, whatever the slopes).

use glam::DVec3;

use super::trig::sin_cos;

/// Semi-axes of the body ellipsoid, metres (x, y, z).
pub const SEMI_AXES: [f64; 3] = [0.35, 0.3, 1.0];

/// A sine term `A sin(f (d . u) + phi)`.
struct Wave {
    amp: f64,
    freq: f64,
    dir: DVec3,
    phase: f64,
}

/// A groove term `-G exp(-(sin(f (d . u)) / w)^2)`.
struct Groove {
    depth: f64,
    freq: f64,
    dir: DVec3,
    width: f64,
}

/// Lobes, folds and fine bumps. Directions need not be unit: they scale the
/// frequency.
const WAVES: [Wave; 18] = [
    Wave {
        amp: 0.06,
        freq: 3.0,
        dir: DVec3::new(0.0, 0.0, 1.0),
        phase: 0.3,
    },
    Wave {
        amp: 0.05,
        freq: 4.0,
        dir: DVec3::new(0.8, 0.6, 0.0),
        phase: 1.1,
    },
    Wave {
        amp: 0.04,
        freq: 5.0,
        dir: DVec3::new(0.0, 0.6, 0.8),
        phase: 2.0,
    },
    Wave {
        amp: 0.03,
        freq: 3.5,
        dir: DVec3::new(0.6, 0.0, -0.8),
        phase: 0.7,
    },
    Wave {
        amp: 0.012,
        freq: 15.0,
        dir: DVec3::new(0.267, 0.535, 0.802),
        phase: 0.4,
    },
    Wave {
        amp: 0.010,
        freq: 18.0,
        dir: DVec3::new(-0.802, 0.267, 0.535),
        phase: 1.9,
    },
    Wave {
        amp: 0.010,
        freq: 21.0,
        dir: DVec3::new(0.535, -0.802, 0.267),
        phase: 2.8,
    },
    Wave {
        amp: 0.008,
        freq: 25.0,
        dir: DVec3::new(0.577, 0.577, -0.577),
        phase: 0.1,
    },
    Wave {
        amp: 0.008,
        freq: 17.0,
        dir: DVec3::new(0.0, 0.707, -0.707),
        phase: 4.1,
    },
    Wave {
        amp: 0.006,
        freq: 23.0,
        dir: DVec3::new(0.707, -0.707, 0.0),
        phase: 5.2,
    },
    Wave {
        amp: 0.0015,
        freq: 60.0,
        dir: DVec3::new(0.36, 0.48, 0.8),
        phase: 0.5,
    },
    Wave {
        amp: 0.0015,
        freq: 72.0,
        dir: DVec3::new(-0.48, 0.8, 0.36),
        phase: 1.5,
    },
    Wave {
        amp: 0.0012,
        freq: 85.0,
        dir: DVec3::new(0.8, -0.36, 0.48),
        phase: 2.5,
    },
    Wave {
        amp: 0.0012,
        freq: 97.0,
        dir: DVec3::new(0.0, 0.0, 1.0),
        phase: 3.5,
    },
    Wave {
        amp: 0.0010,
        freq: 110.0,
        dir: DVec3::new(1.0, 0.0, 0.0),
        phase: 4.5,
    },
    Wave {
        amp: 0.0010,
        freq: 120.0,
        dir: DVec3::new(0.0, 1.0, 0.0),
        phase: 5.5,
    },
    Wave {
        amp: 0.0008,
        freq: 66.0,
        dir: DVec3::new(0.6, 0.0, 0.8),
        phase: 0.9,
    },
    Wave {
        amp: 0.0008,
        freq: 91.0,
        dir: DVec3::new(0.0, -0.8, 0.6),
        phase: 1.7,
    },
];

/// Engraved grooves: rings around the vertical axis (drapery) and two
/// oblique families (inscriptions, chisel marks).
const GROOVES: [Groove; 3] = [
    Groove {
        depth: 0.004,
        freq: 40.0,
        dir: DVec3::new(0.0, 0.0, 1.0),
        width: 0.15,
    },
    Groove {
        depth: 0.003,
        freq: 30.0,
        dir: DVec3::new(0.707, 0.0, 0.707),
        width: 0.2,
    },
    Groove {
        depth: 0.002,
        freq: 55.0,
        dir: DVec3::new(0.0, 0.8, -0.6),
        width: 0.2,
    },
];

/// A point of the exact surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exact {
    pub position: [f64; 3],
    /// Outward unit normal.
    pub normal: [f64; 3],
    /// Area per unit of the parameter measure (solid angle for the statue,
    /// `dx dy` for the bas-relief).
    pub area_element: f64,
}

/// The statue surface (stateless: the coefficients are constants).
#[derive(Debug, Clone, Copy, Default)]
pub struct Statue;

impl Statue {
    /// `r(u)` and its ambient gradient at the unit direction `u`.
    ///
    /// The vector arithmetic is glam's, which rounds exactly as the scalar
    /// code it replaced (each component is one product or one sum in the
    /// same order, and lengths divide rather than multiply by a
    /// reciprocal): the generated scans are the same bytes (issue 23).
    pub fn radius_and_gradient(&self, u: DVec3) -> (f64, DVec3) {
        let [a, b, c] = SEMI_AXES;
        let inv = DVec3::new(1.0 / (a * a), 1.0 / (b * b), 1.0 / (c * c));
        let q = (u * u).dot(inv);
        let e = 1.0 / q.sqrt();
        let e3 = e * e * e;
        let grad_e = -e3 * u * inv;

        let mut d = 0.0;
        let mut grad_d = DVec3::ZERO;
        for w in &WAVES {
            let t = w.freq * w.dir.dot(u) + w.phase;
            let (s, co) = sin_cos(t);
            d += w.amp * s;
            grad_d += w.amp * w.freq * co * w.dir;
        }
        for g in &GROOVES {
            let (s, co) = sin_cos(g.freq * g.dir.dot(u));
            let x = s / g.width;
            let ex = (-x * x).exp();
            d -= g.depth * ex;
            grad_d += g.depth * ex * 2.0 * s * co * g.freq / (g.width * g.width) * g.dir;
        }
        let r = e * (1.0 + d);
        (r, (1.0 + d) * grad_e + e * grad_d)
    }

    /// `r(u)`.
    pub fn radius(&self, u: DVec3) -> f64 {
        self.radius_and_gradient(u).0
    }

    /// The surface point, exact normal and area element in direction `u`
    /// (normalised here, so any non-zero vector will do).
    pub fn at_direction(&self, u: [f64; 3]) -> Exact {
        let u = DVec3::from(u);
        let u = u / u.length();
        let (r, g) = self.radius_and_gradient(u);
        // P grad r / r, the tangential part of the gradient.
        let t = (g - g.dot(u) * u) / r;
        let m = u - t;
        // |u - t| = sqrt(1 + |t|^2) since t is orthogonal to u; n . u is its
        // inverse.
        let mlen = m.length();
        Exact {
            position: (r * u).to_array(),
            normal: (m / mlen).to_array(),
            area_element: r * r * mlen,
        }
    }

    /// The area element `E^2 / (n_E . u)` of the body ellipsoid alone (no
    /// relief), by the same formulas with `D = 0`: a cheap, smooth envelope
    /// of [`Exact::area_element`] that the sampler uses as a first
    /// rejection stage.
    pub fn body_area_element(&self, u: [f64; 3]) -> f64 {
        let u = DVec3::from(u);
        let [a, b, c] = SEMI_AXES;
        let inv = DVec3::new(1.0 / (a * a), 1.0 / (b * b), 1.0 / (c * c));
        let e = 1.0 / (u * u).dot(inv).sqrt();
        // grad E / E = -E^2 (x/a^2, y/b^2, z/c^2); its tangential part.
        let g = -e * e * u * inv;
        let t = g - g.dot(u) * u;
        e * e * (1.0 + t.dot(t)).sqrt()
    }

    /// The exact normal of the surface point in direction `u`.
    pub fn exact_normal_at(&self, u: [f64; 3]) -> [f64; 3] {
        self.at_direction(u).normal
    }

    /// `|p| - r(p/|p|)`: positive outside. Exact along the ray through the
    /// origin; `None` at the origin itself.
    pub fn radial_offset(&self, p: [f64; 3]) -> Option<f64> {
        let p = DVec3::from(p);
        let len = p.length();
        (len > 0.0).then(|| len - self.radius(p / len))
    }

    /// First-order signed distance of `p` to the surface: the radial offset
    /// times `n . u`, the cosine between the ray and the normal at the
    /// radial projection. Exact for a plane; off by `O(d^2 kappa)` for a
    /// surface of curvature `kappa` at distance `d`, so for scan noise
    /// (`d` ~ 1 mm, features of 5 cm) better than 2%.
    pub fn signed_distance_estimate(&self, p: [f64; 3]) -> Option<f64> {
        let p = DVec3::from(p);
        let len = p.length();
        if len <= 0.0 {
            return None;
        }
        let u = p / len;
        let e = self.at_direction(u.to_array());
        Some((len - DVec3::from(e.position).dot(u)) * DVec3::from(e.normal).dot(u))
    }
}
