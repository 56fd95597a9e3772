//! Lights: where light enters the scene, and how a path samples it.
//!
//! Input: the scene's [`LightSpec`]s and its emitting objects' triangles,
//! in the world's frame (`f32`, relative to the world's origin). Output,
//! per shading point: one sample of each light ([`Light::sample`]: a
//! direction, a distance for the shadow ray, the radiance arriving
//! divided by the sampling density) and, for a direction a path found by
//! itself, the density with which light sampling would have chosen it
//! ([`Light::pdf`]), for multiple importance sampling. Memory: a few words
//! a light; an emitting mesh adds 4 bytes a triangle (its area CDF); an
//! environment map `12 w h` bytes of texels and `4 (w + 1) (h + 1)` of
//! CDFs. No threads; everything is `Sync`.
//!
//! Two classes of light, because the renderer will shade only some of
//! them directly (see docs/light.md, "estimands"): point, spot,
//! directional, rectangle, disk and emitting meshes are *direct* lights;
//! the constant sky and the environment map are *environment* light,
//! which reaches a surface straight from the sky only through the
//! irradiance grids.

use std::f32::consts::PI;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::error::{Error, Result};
use crate::light::scene::LightSpec;

/// Which estimand a light's unscattered contribution belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    Direct,
    Environment,
}

/// A light in the world's frame.
#[derive(Debug, Clone)]
pub enum Light {
    Point {
        position: Vec3,
        intensity: Vec3,
    },
    Spot {
        position: Vec3,
        /// Unit direction of the cone's axis.
        axis: Vec3,
        intensity: Vec3,
        cos_inner: f32,
        cos_outer: f32,
    },
    Directional {
        /// Unit direction towards the light (against its travel).
        towards: Vec3,
        irradiance: Vec3,
    },
    /// A one-sided parallelogram `corner + s e1 + t e2`, `s, t` in [0, 1].
    Rect {
        corner: Vec3,
        e1: Vec3,
        e2: Vec3,
        /// Unit normal `e1 x e2`, the side that emits.
        normal: Vec3,
        area: f32,
        radiance: Vec3,
    },
    Disk {
        centre: Vec3,
        normal: Vec3,
        /// Orthonormal tangents spanning the disk.
        t1: Vec3,
        t2: Vec3,
        radius: f32,
        area: f32,
        radiance: Vec3,
    },
    /// An emitting object's triangles (ids into the world's triangle list).
    Mesh {
        object: u32,
        triangles: Vec<u32>,
        /// Cumulative areas, the last being the total.
        cdf: Vec<f32>,
        area: f32,
        radiance: Vec3,
        two_sided: bool,
    },
    Sky {
        radiance: Vec3,
    },
    Environment(Box<EnvMap>),
}

/// One sample of a light, seen from a shading point.
#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Unit direction from the shading point towards the light.
    pub wi: Vec3,
    /// Distance to the sampled point (`f32::INFINITY` for lights at
    /// infinity); the shadow ray must reach it unblocked.
    pub dist: f32,
    /// Radiance arriving along `wi` divided by the solid-angle density of
    /// the sample (for delta lights: the irradiance at normal incidence),
    /// to be multiplied by the cosine at the shading point.
    pub value: Vec3,
    /// Solid-angle density of `wi`, zero for delta lights (no MIS).
    pub pdf: f32,
}

impl Light {
    pub fn class(&self) -> Class {
        match self {
            Light::Sky { .. } | Light::Environment(_) => Class::Environment,
            _ => Class::Direct,
        }
    }

    /// Whether [`Light::sample`] is worth calling: the constant sky is
    /// sampled by the cosine-weighted directions of the paths themselves,
    /// which is the best density for it (exact up to visibility).
    pub fn sampled_directly(&self) -> bool {
        !matches!(self, Light::Sky { .. })
    }

    /// Builds a light from the scene's description (emitting meshes are
    /// made by the world, which owns their triangles).
    pub fn from_spec(spec: &LightSpec, origin: [f64; 3]) -> Result<Light> {
        let rel = |p: [f64; 3]| {
            Vec3::new(
                (p[0] - origin[0]) as f32,
                (p[1] - origin[1]) as f32,
                (p[2] - origin[2]) as f32,
            )
        };
        let v = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
        let c = |p: [f32; 3]| Vec3::from(p);
        Ok(match spec {
            LightSpec::Point {
                position,
                intensity,
            } => Light::Point {
                position: rel(*position),
                intensity: c(*intensity),
            },
            LightSpec::Spot {
                position,
                direction,
                intensity,
                inner_deg,
                outer_deg,
            } => Light::Spot {
                position: rel(*position),
                axis: v(*direction).normalize(),
                intensity: c(*intensity),
                cos_inner: (inner_deg.to_radians().cos()) as f32,
                cos_outer: (outer_deg.to_radians().cos()) as f32,
            },
            LightSpec::Directional {
                direction,
                irradiance,
            } => Light::Directional {
                towards: -v(*direction).normalize(),
                irradiance: c(*irradiance),
            },
            LightSpec::Rect {
                centre,
                edge1,
                edge2,
                radiance,
            } => {
                let (e1, e2) = (v(*edge1), v(*edge2));
                let cross = e1.cross(e2);
                Light::Rect {
                    corner: rel(*centre) - 0.5 * e1 - 0.5 * e2,
                    e1,
                    e2,
                    normal: cross.normalize(),
                    area: cross.length(),
                    radiance: c(*radiance),
                }
            }
            LightSpec::Disk {
                centre,
                normal,
                radius,
                radiance,
            } => {
                let n = v(*normal).normalize();
                let (t1, t2) = n.any_orthonormal_pair();
                let r = *radius as f32;
                Light::Disk {
                    centre: rel(*centre),
                    normal: n,
                    t1,
                    t2,
                    radius: r,
                    area: PI * r * r,
                    radiance: c(*radiance),
                }
            }
            LightSpec::Sky { radiance } => Light::Sky {
                radiance: c(*radiance),
            },
            LightSpec::Environment {
                path,
                scale,
                up,
                rotate_deg,
            } => Light::Environment(Box::new(EnvMap::load(
                path,
                c(*scale),
                v(*up),
                *rotate_deg as f32,
            )?)),
        })
    }

    /// One sample of the light as seen from `p`, with the 4 uniform
    /// numbers `u`; `None` when the light sends nothing towards `p`.
    /// `tri_points` gives an emitting mesh's triangle corners.
    pub fn sample(
        &self,
        p: Vec3,
        u: [f32; 4],
        tri_points: &dyn Fn(u32) -> [Vec3; 3],
    ) -> Option<LightSample> {
        match self {
            Light::Point {
                position,
                intensity,
            } => {
                let d = *position - p;
                let r2 = d.length_squared();
                (r2 > 0.0).then(|| LightSample {
                    wi: d / r2.sqrt(),
                    dist: r2.sqrt(),
                    value: *intensity / r2,
                    pdf: 0.0,
                })
            }
            Light::Spot {
                position,
                axis,
                intensity,
                cos_inner,
                cos_outer,
            } => {
                let d = *position - p;
                let r2 = d.length_squared();
                if r2 <= 0.0 {
                    return None;
                }
                let wi = d / r2.sqrt();
                let falloff = spot_falloff(-wi.dot(*axis), *cos_inner, *cos_outer);
                (falloff > 0.0).then(|| LightSample {
                    wi,
                    dist: r2.sqrt(),
                    value: *intensity * falloff / r2,
                    pdf: 0.0,
                })
            }
            Light::Directional {
                towards,
                irradiance,
            } => Some(LightSample {
                wi: *towards,
                dist: f32::INFINITY,
                value: *irradiance,
                pdf: 0.0,
            }),
            Light::Rect {
                corner,
                e1,
                e2,
                normal,
                area,
                radiance,
            } => {
                let q = *corner + u[0] * *e1 + u[1] * *e2;
                area_sample(p, q, *normal, *area, *radiance, false)
            }
            Light::Disk {
                centre,
                normal,
                t1,
                t2,
                radius,
                area,
                radiance,
            } => {
                let r = radius * u[0].sqrt();
                let phi = 2.0 * PI * u[1];
                let q = *centre + r * (phi.cos() * *t1 + phi.sin() * *t2);
                area_sample(p, q, *normal, *area, *radiance, false)
            }
            Light::Mesh {
                triangles,
                cdf,
                area,
                radiance,
                two_sided,
                ..
            } => {
                let target = u[2] * area;
                let i = cdf
                    .partition_point(|&c| c <= target)
                    .min(triangles.len().saturating_sub(1));
                let [a, b, c] = tri_points(*triangles.get(i)?);
                let (su, sv) = uniform_triangle(u[0], u[1]);
                let q = a + su * (b - a) + sv * (c - a);
                let n = (b - a).cross(c - a).normalize_or_zero();
                area_sample(p, q, n, *area, *radiance, *two_sided)
            }
            Light::Sky { .. } => None,
            Light::Environment(env) => env.sample(u),
        }
    }

    /// The solid-angle density with which [`Light::sample`] picks the
    /// direction `wi` from `p`, the light's surface being reached at
    /// distance `dist` where its unit normal is `n` (ignored for lights at
    /// infinity).
    pub fn pdf(&self, wi: Vec3, dist: f32, n: Vec3) -> f32 {
        match self {
            Light::Rect { area, .. } | Light::Disk { area, .. } | Light::Mesh { area, .. } => {
                let cos = n.dot(wi).abs();
                if cos > 0.0 {
                    dist * dist / (area * cos)
                } else {
                    0.0
                }
            }
            Light::Environment(env) => env.pdf(wi),
            _ => 0.0,
        }
    }

    /// The radiance of an environment light along `wi` (from the sky
    /// towards the scene's points: the direction a path escaped along).
    pub fn background(&self, wi: Vec3) -> Vec3 {
        match self {
            Light::Sky { radiance } => *radiance,
            Light::Environment(env) => env.radiance(wi),
            _ => Vec3::ZERO,
        }
    }
}

/// Spot falloff: 1 inside the inner cone, 0 outside the outer one, a
/// smooth step in the cosine between them.
pub fn spot_falloff(cos: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    if cos >= cos_inner {
        1.0
    } else if cos <= cos_outer {
        0.0
    } else {
        let t = (cos - cos_outer) / (cos_inner - cos_outer);
        t * t * (3.0 - 2.0 * t)
    }
}

/// The sample of point `q` of an area light of unit normal `n` and area
/// `area` seen from `p`, sampled with density `1 / area`.
fn area_sample(
    p: Vec3,
    q: Vec3,
    n: Vec3,
    area: f32,
    radiance: Vec3,
    two_sided: bool,
) -> Option<LightSample> {
    let d = q - p;
    let r2 = d.length_squared();
    if r2 <= 0.0 {
        return None;
    }
    let r = r2.sqrt();
    let wi = d / r;
    let cos_l = -n.dot(wi);
    let cos_l = if two_sided { cos_l.abs() } else { cos_l };
    if cos_l <= 0.0 {
        return None;
    }
    let pdf = r2 / (area * cos_l);
    Some(LightSample {
        wi,
        dist: r,
        value: radiance / pdf,
        pdf,
    })
}

/// Uniform barycentric weights `(u, v)` of a triangle's second and third
/// corners from two uniform numbers (the square-root warp).
pub fn uniform_triangle(a: f32, b: f32) -> (f32, f32) {
    let s = a.sqrt();
    (s * (1.0 - b), s * b)
}

/// The largest environment map accepted, in texels (a 16k x 8k map).
pub const MAX_ENV_TEXELS: u64 = 16384 * 8192;

/// A lat-long environment map with a luminance-weighted sampling density.
///
/// Direction to texel: with `up` the map's pole and `(t1, t2)` the
/// tangents (see [`EnvMap::frame`]), `theta = acos(d . up)` runs down the
/// rows (row 0 at the pole, `theta` in `[0, pi]`), `phi = atan2(d . t2, d
/// . t1)` runs along the columns from column 0 (`phi` in `[0, 2 pi)`),
/// minus the map's rotation. Texels are sampled with the nearest texel, so
/// that the density is exactly piecewise constant.
#[derive(Debug, Clone)]
pub struct EnvMap {
    pub path: PathBuf,
    width: usize,
    height: usize,
    texels: Vec<Vec3>,
    up: Vec3,
    t1: Vec3,
    t2: Vec3,
    rotate: f32,
    /// Per row, the cumulative luminance times `sin theta` of its texels
    /// (unnormalised, `width + 1` entries starting at 0).
    rows: Vec<f32>,
    /// Cumulative row totals (`height + 1` entries starting at 0).
    marginal: Vec<f32>,
}

impl EnvMap {
    /// Reads an EXR's first RGB layer, multiplied by `scale`.
    pub fn load(path: &Path, scale: Vec3, up: Vec3, rotate_deg: f32) -> Result<EnvMap> {
        let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| {
            Error::Invalid(format!("{}: not a readable EXR file: {e}", path.display()))
        })?;
        let size = meta.headers.first().map(|h| h.layer_size).ok_or_else(|| {
            Error::Invalid(format!("{}: the EXR file has no layer", path.display()))
        })?;
        let texels = size.0 as u64 * size.1 as u64;
        if texels > MAX_ENV_TEXELS || texels == 0 {
            return Err(Error::TooLarge {
                path: path.to_path_buf(),
                at: crate::error::Location::File,
                what: format!("environment map of {} x {} texels", size.0, size.1),
                claimed: texels,
                limit: MAX_ENV_TEXELS,
            });
        }
        let image = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| (res.0, vec![Vec3::ZERO; res.0 * res.1]),
            |px: &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let w = px.0;
                if let Some(t) = px.1.get_mut(pos.1 * w + pos.0) {
                    *t = Vec3::new(r, g, b);
                }
            },
        )
        .map_err(|e| {
            Error::Invalid(format!(
                "{}: cannot read the EXR's RGB channels: {e}",
                path.display()
            ))
        })?;
        let (width, height) = (image.layer_data.size.0, image.layer_data.size.1);
        let mut texels = image.layer_data.channel_data.pixels.1;
        for (i, t) in texels.iter_mut().enumerate() {
            if !(t.is_finite() && t.min_element() >= 0.0) {
                return Err(Error::Invalid(format!(
                    "{}: texel ({}, {}) is {t}; expected finite radiance >= 0",
                    path.display(),
                    i % width,
                    i / width
                )));
            }
            *t *= scale;
        }
        Ok(EnvMap::new(
            path.to_path_buf(),
            width,
            height,
            texels,
            up,
            rotate_deg,
        ))
    }

    /// A map from texels in memory (row-major, row 0 at the pole).
    pub fn new(
        path: PathBuf,
        width: usize,
        height: usize,
        texels: Vec<Vec3>,
        up: Vec3,
        rotate_deg: f32,
    ) -> EnvMap {
        let (up, t1, t2) = EnvMap::frame(up);
        let mut rows = Vec::with_capacity(height * (width + 1));
        let mut marginal = Vec::with_capacity(height + 1);
        marginal.push(0.0f32);
        for y in 0..height {
            let sin = (PI * (y as f32 + 0.5) / height as f32).sin();
            let mut acc = 0.0f32;
            rows.push(0.0);
            for x in 0..width {
                let t = texels[y * width + x];
                acc += luminance(t) * sin;
                rows.push(acc);
            }
            let last = *marginal.last().unwrap_or(&0.0);
            marginal.push(last + acc);
        }
        EnvMap {
            path,
            width,
            height,
            texels,
            up,
            t1,
            t2,
            rotate: rotate_deg.to_radians(),
            rows,
            marginal,
        }
    }

    /// The map's pole and tangents: `t1` is the scene's x axis made
    /// perpendicular to `up` (its y axis when `up` is near x), `t2 = up x t1`.
    pub fn frame(up: Vec3) -> (Vec3, Vec3, Vec3) {
        let up = up.normalize();
        let x = if up.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
        let t1 = (x - x.dot(up) * up).normalize();
        (up, t1, up.cross(t1))
    }

    fn texel_of(&self, d: Vec3) -> (usize, usize) {
        let theta = d.dot(self.up).clamp(-1.0, 1.0).acos();
        let mut phi = d.dot(self.t2).atan2(d.dot(self.t1)) - self.rotate;
        phi = phi.rem_euclid(2.0 * PI);
        let x = ((phi / (2.0 * PI)) * self.width as f32) as usize;
        let y = ((theta / PI) * self.height as f32) as usize;
        (x.min(self.width - 1), y.min(self.height - 1))
    }

    fn direction_of(&self, fx: f32, fy: f32) -> Vec3 {
        let theta = PI * fy / self.height as f32;
        let phi = 2.0 * PI * fx / self.width as f32 + self.rotate;
        let (st, ct) = theta.sin_cos();
        st * phi.cos() * self.t1 + st * phi.sin() * self.t2 + ct * self.up
    }

    pub fn radiance(&self, d: Vec3) -> Vec3 {
        let (x, y) = self.texel_of(d);
        self.texels[y * self.width + x]
    }

    fn total(&self) -> f32 {
        *self.marginal.last().unwrap_or(&0.0)
    }

    fn sample(&self, u: [f32; 4]) -> Option<LightSample> {
        let total = self.total();
        if total <= 0.0 {
            return None;
        }
        let ty = u[1] * total;
        let y = self
            .marginal
            .partition_point(|&c| c <= ty)
            .saturating_sub(1)
            .min(self.height - 1);
        let row = &self.rows[y * (self.width + 1)..(y + 1) * (self.width + 1)];
        let row_total = row[self.width];
        if row_total <= 0.0 {
            return None;
        }
        let tx = u[0] * row_total;
        let x = row
            .partition_point(|&c| c <= tx)
            .saturating_sub(1)
            .min(self.width - 1);
        // Uniform within the texel in (phi, theta); the density is then
        // constant over the texel in those coordinates.
        let fx = x as f32 + u[2];
        let fy = y as f32 + u[3];
        let wi = self.direction_of(fx, fy);
        let pdf = self.pdf(wi);
        if pdf <= 0.0 {
            return None;
        }
        Some(LightSample {
            wi,
            dist: f32::INFINITY,
            value: self.radiance(wi) / pdf,
            pdf,
        })
    }

    fn pdf(&self, wi: Vec3) -> f32 {
        let total = self.total();
        if total <= 0.0 {
            return 0.0;
        }
        let (x, y) = self.texel_of(wi);
        let sin_row = (PI * (y as f32 + 0.5) / self.height as f32).sin();
        let p_texel = luminance(self.texels[y * self.width + x]) * sin_row / total;
        // Within the texel, (phi, theta) is uniform over its 2 pi / w by
        // pi / h, and d(omega) = sin(theta) d(theta) d(phi) at the sampled
        // direction's own theta (the row's central sine only weighs the
        // choice of texel).
        let sin = (wi - wi.dot(self.up) * self.up).length();
        let span = (2.0 * PI / self.width as f32) * (PI / self.height as f32) * sin;
        if span > 0.0 {
            p_texel / span
        } else {
            0.0
        }
    }
}

/// Rec. 709 luminance of linear RGB.
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
