//! The path tracer: irradiance at surface points, and images of
//! reflected radiance, by unidirectional path tracing with next-event
//! estimation and multiple importance sampling.
//!
//! Input: a [`World`], query points (position and normal) or a camera, a
//! [`Quantity`] and [`RenderSettings`]. Output: per point the irradiance
//! (W/m^2, RGB) with its standard error, or per pixel the reflected
//! radiance (W/(m^2 sr)). Memory: the output and, per rayon worker, one
//! path's state (a few hundred bytes); rays are traced one at a time.
//! Threads: rayon over points or image rows; each estimate is computed
//! by one thread from a sample stream that depends only on the seed and
//! the point's (or pixel's) index, and summed in sample order, so results
//! are bit-identical whatever the thread count.
//!
//! Estimands (docs/light.md). For a point `p` with unit normal `n`, the
//! irradiance `E(p, n) = ∫_{H(n)} L_i(p, ω) (n · ω) dω` splits by where
//! the radiance `L_i` arriving along `ω` comes from:
//! - *direct*: emitted by a direct light (point, spot, directional,
//!   rectangle, disk, emitting mesh) and not scattered on the way: what
//!   the renderer shades itself, with shadows;
//! - *sky*: emitted by the constant sky or the environment map and not
//!   scattered on the way;
//! - *indirect*: light of any emitter that has been reflected at least
//!   once (a path with one or more bounce vertices between the emitter and
//!   `p`); emitters seen straight from `p` are excluded.
//!
//! `total` is their sum and `grid` is `sky + indirect`: what the renderer
//! does not shade directly and the irradiance vector grids must hold.
//! Every class is estimated directly, from the paths' own contributions
//! sorted by the number of bounces they made, never as a difference of
//! two estimates (whose noise would add up).
//!
//! Paths: cosine-weighted directions about the shading normal (baked
//! where the object has tiles); at every vertex one sample of each light
//! (next-event estimation), combined with the directions that hit an
//! emitter by the power heuristic (Veach 1997, ch. 9); Russian roulette
//! after `rr_bounces` bounces with survival `min(0.95, max β)`, `β` the
//! path's albedo product; at most `max_bounces` bounces. Surfaces are
//! Lambertian; a direction below the geometric surface ends the path.

use std::f32::consts::PI;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::light::grid::{Grid, Lookup};
use crate::light::lights::{Class, Light};
use crate::light::sampler::{hash2, Sampler};
use crate::light::scene::{CameraSpec, RenderSettings};
use crate::light::world::{Hit, SurfaceHit, World};

/// What an estimate measures (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    Direct,
    Indirect,
    Sky,
    Total,
    Grid,
}

impl std::str::FromStr for Quantity {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Ok(match s {
            "direct" => Quantity::Direct,
            "indirect" => Quantity::Indirect,
            "sky" => Quantity::Sky,
            "total" => Quantity::Total,
            "grid" => Quantity::Grid,
            _ => {
                return Err(format!(
                    "expected direct, indirect, sky, total or grid, found {s:?}"
                ))
            }
        })
    }
}

/// Which classes a quantity sums.
#[derive(Debug, Clone, Copy)]
struct Want {
    direct: bool,
    sky: bool,
    indirect: bool,
}

impl Quantity {
    fn want(self) -> Want {
        let (direct, sky, indirect) = match self {
            Quantity::Direct => (true, false, false),
            Quantity::Indirect => (false, false, true),
            Quantity::Sky => (false, true, false),
            Quantity::Total => (true, true, true),
            Quantity::Grid => (false, true, true),
        };
        Want {
            direct,
            sky,
            indirect,
        }
    }
}

/// One path's contribution, sorted by class.
#[derive(Debug, Clone, Copy, Default)]
struct Classes {
    direct: Vec3,
    sky: Vec3,
    indirect: Vec3,
}

impl Classes {
    fn sum(&self) -> Vec3 {
        self.direct + self.sky + self.indirect
    }
}

/// A query: a point in scene coordinates and its unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueryPoint {
    pub position: [f64; 3],
    pub normal: [f64; 3],
}

/// The estimate at one point: the mean over the samples and its standard
/// error (the sample standard deviation over `sqrt(N)`; for the Sobol
/// sampler an upper bound in practice, since its samples are negatively
/// correlated, see docs/light.md).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    pub mean: [f64; 3],
    pub stderr: [f64; 3],
}

/// A linear RGB image, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

/// Work done by an estimate, for reports and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Work {
    /// Paths traced (one per sample of each point or pixel).
    pub paths: u64,
    /// Rays cast: path segments and shadow rays.
    pub rays: u64,
}

/// Estimates `quantity` at each of `points` with `s.samples` paths each.
/// `tick(k)` is called as `k` more points are done (from any thread).
pub fn irradiance(
    world: &World,
    points: &[QueryPoint],
    quantity: Quantity,
    s: &RenderSettings,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<Estimate>, Work)> {
    for (i, q) in points.iter().enumerate() {
        let n = DVec3::from(q.normal);
        if !(n.is_finite() && n.length() > 0.0 && DVec3::from(q.position).is_finite()) {
            return Err(Error::Invalid(format!(
                "query point {}: position {:?}, normal {:?}; expected finite numbers and a non-zero normal",
                i + 1,
                q.position,
                q.normal
            )));
        }
    }
    let tracer = Tracer {
        world,
        s,
        want: quantity.want(),
        grids: None,
        lookup: Lookup::default(),
    };
    let results: Vec<(Estimate, u64)> = points
        .par_iter()
        .enumerate()
        .map(|(i, q)| {
            let p = world.to_local(q.position);
            let n = DVec3::from(q.normal).normalize().as_vec3();
            let key = hash2(s.seed, i as u32);
            let mut acc = Moments::default();
            let mut rays = 0u64;
            for k in 0..s.samples {
                let mut smp = Sampler::new(s.sampler, key, k);
                let c = irradiance_sample(&tracer, p, n, n, &mut smp, &mut rays);
                acc.add(c.sum());
            }
            tick(1);
            (acc.estimate(), rays)
        })
        .collect();
    let work = Work {
        paths: points.len() as u64 * u64::from(s.samples),
        rays: results.iter().map(|r| r.1).sum(),
    };
    Ok((results.into_iter().map(|r| r.0).collect(), work))
}

/// Renders the reflected radiance of `quantity` (ρ/π times the irradiance
/// of that class at the visible surface; `total` adds the emitters and
/// the sky seen straight through the pixel), `s.samples` paths a pixel.
/// `tick(k)` is called as `k` more rows are done.
pub fn render(
    world: &World,
    camera: &CameraSpec,
    quantity: Quantity,
    s: &RenderSettings,
    tick: &(dyn Fn(u64) + Sync),
) -> (Image, Work) {
    render_with(world, camera, quantity, s, None, Lookup::default(), tick)
}

/// [`render`], with the light the grids hold (`sky + indirect`) taken from
/// each object's grid (`grids[i]` for object `i`, interpolated at the
/// visible point with its shading normal, [`Grid::irradiance`]) instead of
/// traced, when `grids` is given: the shading the renderer will do, with
/// its direct light path-traced. Objects without a grid get no such light.
/// `lookup` says how the grids are read ([`Grid::irradiance_with`]; the
/// GPU's `paper` reconstruction is `PaperCompact` here).
pub fn render_with(
    world: &World,
    camera: &CameraSpec,
    quantity: Quantity,
    s: &RenderSettings,
    grids: Option<&[Option<Grid>]>,
    lookup: Lookup,
    tick: &(dyn Fn(u64) + Sync),
) -> (Image, Work) {
    let tracer = Tracer {
        world,
        s,
        want: quantity.want(),
        grids,
        lookup,
    };
    let eye = world.to_local(camera.position);
    let forward = (DVec3::from(camera.target) - DVec3::from(camera.position)).normalize();
    let right = forward.cross(DVec3::from(camera.up)).normalize();
    let up = right.cross(forward);
    let (forward, right, up) = (forward.as_vec3(), right.as_vec3(), up.as_vec3());
    let tan = (0.5 * camera.fov_deg.to_radians()).tan() as f32;
    let (w, h) = (camera.width, camera.height);
    let aspect = w as f32 / h as f32;
    let mut pixels = vec![[0.0f32; 3]; (w as usize) * (h as usize)];
    let rays: u64 = pixels
        .par_chunks_mut(w as usize)
        .enumerate()
        .map(|(y, row)| {
            let mut rays = 0u64;
            for (x, px) in row.iter_mut().enumerate() {
                let key = hash2(s.seed, (y as u32).wrapping_mul(w).wrapping_add(x as u32));
                let mut sum = DVec3::ZERO;
                for k in 0..s.samples {
                    let mut smp = Sampler::new(s.sampler, key, k);
                    let j = smp.next4();
                    let sx = (2.0 * (x as f32 + j[0]) / w as f32 - 1.0) * tan * aspect;
                    let sy = (1.0 - 2.0 * (y as f32 + j[1]) / h as f32) * tan;
                    let dir = (forward + sx * right + sy * up).normalize();
                    let total = quantity == Quantity::Total;
                    let l = pixel_sample(&tracer, eye, dir, &mut smp, total, &mut rays);
                    sum += l.as_dvec3();
                }
                *px = (sum / f64::from(s.samples)).as_vec3().to_array();
            }
            tick(1);
            rays
        })
        .sum();
    let work = Work {
        paths: u64::from(w) * u64::from(h) * u64::from(s.samples),
        rays,
    };
    (
        Image {
            width: w,
            height: h,
            pixels,
        },
        work,
    )
}

/// What every path of one estimate shares.
struct Tracer<'a> {
    world: &'a World,
    s: &'a RenderSettings,
    want: Want,
    /// Per object its irradiance grid, when images shade the light the
    /// grids hold from them instead of tracing it.
    grids: Option<&'a [Option<Grid>]>,
    /// How the grids are read.
    lookup: Lookup,
}

/// One camera path's reflected radiance.
fn pixel_sample(
    t: &Tracer,
    eye: Vec3,
    dir: Vec3,
    smp: &mut Sampler,
    emitted: bool,
    rays: &mut u64,
) -> Vec3 {
    let world = t.world;
    *rays += 1;
    match world.intersect(eye, dir, f32::INFINITY) {
        Hit::Miss => {
            if emitted {
                world.lights.iter().map(|l| l.background(dir)).sum()
            } else {
                Vec3::ZERO
            }
        }
        Hit::Emitter { light, front, .. } => {
            match (emitted && front, world.lights.get(light as usize)) {
                (true, Some(Light::Rect { radiance, .. } | Light::Disk { radiance, .. })) => {
                    *radiance
                }
                _ => Vec3::ZERO,
            }
        }
        Hit::Surface(h) => {
            let o = &world.objects[h.object as usize];
            let mut l = Vec3::ZERO;
            if emitted && (h.front || o.two_sided) {
                l += o.emission;
            }
            if h.front || o.two_sided {
                match t.grids {
                    None => {
                        let c = irradiance_sample(t, h.point, h.shading, h.geometric, smp, rays);
                        l += o.albedo / PI * c.sum();
                    }
                    Some(grids) => {
                        let mut e = Vec3::ZERO;
                        if t.want.direct {
                            let direct = Tracer {
                                want: Quantity::Direct.want(),
                                ..*t
                            };
                            e += irradiance_sample(
                                &direct,
                                h.point,
                                h.shading,
                                h.geometric,
                                smp,
                                rays,
                            )
                            .sum();
                        }
                        if t.want.sky || t.want.indirect {
                            if let Some(g) = grids.get(h.object as usize).and_then(|g| g.as_ref()) {
                                let p = DVec3::from(world.origin) + h.point.as_dvec3();
                                e += Vec3::from(
                                    g.irradiance_with(p, h.shading.as_dvec3(), t.lookup)
                                        .irradiance,
                                );
                            }
                        }
                        l += o.albedo / PI * e;
                    }
                }
            }
            l
        }
    }
}

/// The power heuristic with exponent 2 for a sample drawn with density
/// `a` against another strategy's `b`.
fn power(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// A unit direction about `n` with density `cos / pi`, from two uniform
/// numbers (Malley's method: a uniform disk point lifted to the
/// hemisphere).
pub fn cosine_direction(n: Vec3, u0: f32, u1: f32) -> Vec3 {
    let r = u0.sqrt();
    let phi = 2.0 * PI * u1;
    let (t1, t2) = n.any_orthonormal_pair();
    let z = (1.0 - u0).max(0.0).sqrt();
    (r * phi.cos() * t1 + r * phi.sin() * t2 + z * n).normalize()
}

/// One sample of each light at a vertex `x` (shading normal `ns`,
/// geometric `ng`), times `factor` (the path's weight times the BRDF, or 1
/// for the irradiance at the query point); adds each unblocked
/// contribution to `out` through `sink`.
fn next_event(
    world: &World,
    (x, ns, ng): (Vec3, Vec3, Vec3),
    factor: Vec3,
    smp: &mut Sampler,
    rays: &mut u64,
    take: impl Fn(Class) -> bool,
    mut sink: impl FnMut(Class, Vec3),
) {
    let origin = x + ng * world.offset(x);
    for light in &world.lights {
        if !light.sampled_directly() || !take(light.class()) {
            continue;
        }
        let u = smp.next4();
        let Some(ls) = light.sample(origin, u, &|t| world.triangle_points(t)) else {
            continue;
        };
        let cos_s = ns.dot(ls.wi);
        if cos_s <= 0.0 || ng.dot(ls.wi) <= 0.0 {
            continue;
        }
        *rays += 1;
        if world.occluded(origin, ls.wi, ls.dist) {
            continue;
        }
        let mis = if ls.pdf > 0.0 {
            power(ls.pdf, cos_s / PI)
        } else {
            1.0
        };
        sink(light.class(), factor * ls.value * (cos_s * mis));
    }
}

/// One path's estimate of the irradiance at `p` about the shading normal
/// `ns` (`ng` the geometric normal, on the same side), by class.
fn irradiance_sample(
    t: &Tracer,
    p: Vec3,
    ns: Vec3,
    ng: Vec3,
    smp: &mut Sampler,
    rays: &mut u64,
) -> Classes {
    let (world, s, want) = (t.world, t.s, t.want);
    let mut out = Classes::default();
    // Vertex 0: light reaching p unscattered, sampled from the lights.
    if want.direct || want.sky {
        let take = |c: Class| match c {
            Class::Direct => want.direct,
            Class::Environment => want.sky,
        };
        next_event(
            world,
            (p, ns, ng),
            Vec3::ONE,
            smp,
            rays,
            take,
            |c, v| match c {
                Class::Direct => out.direct += v,
                Class::Environment => out.sky += v,
            },
        );
    }
    // Irradiance weighs by the cosine, which the sampled density cancels
    // up to pi.
    let mut beta = Vec3::splat(PI);
    let (mut x, mut n_s, mut n_g) = (p, ns, ng);
    let mut bounces = 0u32;
    loop {
        let u = smp.next4();
        let wi = cosine_direction(n_s, u[0], u[1]);
        if n_g.dot(wi) <= 0.0 {
            break;
        }
        let pdf_b = n_s.dot(wi).max(0.0) / PI;
        // Light arriving unscattered at the vertex before this ray counts
        // as direct (or sky) at p itself, as indirect at any later vertex.
        let direct_class = bounces == 0;
        let origin = x + n_g * world.offset(x);
        *rays += 1;
        match world.intersect(origin, wi, f32::INFINITY) {
            Hit::Miss => {
                let wanted = if direct_class {
                    want.sky
                } else {
                    want.indirect
                };
                if wanted {
                    for light in world
                        .lights
                        .iter()
                        .filter(|l| l.class() == Class::Environment)
                    {
                        let mis = if light.sampled_directly() {
                            power(pdf_b, light.pdf(wi, f32::INFINITY, Vec3::ZERO))
                        } else {
                            1.0
                        };
                        let v = beta * light.background(wi) * mis;
                        if direct_class {
                            out.sky += v;
                        } else {
                            out.indirect += v;
                        }
                    }
                }
                break;
            }
            Hit::Emitter {
                light,
                t,
                normal,
                front,
            } => {
                let wanted = if direct_class {
                    want.direct
                } else {
                    want.indirect
                };
                if let (true, true, Some(l)) = (wanted, front, world.lights.get(light as usize)) {
                    let radiance = match l {
                        Light::Rect { radiance, .. } | Light::Disk { radiance, .. } => *radiance,
                        _ => Vec3::ZERO,
                    };
                    let v = beta * radiance * power(pdf_b, l.pdf(wi, t, normal));
                    if direct_class {
                        out.direct += v;
                    } else {
                        out.indirect += v;
                    }
                }
                // Area lights' shapes reflect nothing.
                break;
            }
            Hit::Surface(h) => {
                let o = &world.objects[h.object as usize];
                let lit_side = h.front || o.two_sided;
                let wanted = if direct_class {
                    want.direct
                } else {
                    want.indirect
                };
                if wanted && lit_side {
                    if let Some(l) = o.light.and_then(|i| world.lights.get(i as usize)) {
                        let v = beta * o.emission * power(pdf_b, l.pdf(wi, h.t, h.geometric));
                        if direct_class {
                            out.direct += v;
                        } else {
                            out.indirect += v;
                        }
                    }
                }
                if !lit_side || !want.indirect {
                    break;
                }
                bounces += 1;
                if bounces > s.max_bounces {
                    break;
                }
                if bounces > s.rr_bounces {
                    let q = (beta.max_element() / PI).min(0.95);
                    if u[2] >= q {
                        break;
                    }
                    beta /= q;
                }
                if !continue_at(world, &h, o.albedo, &mut beta, smp, rays, &mut out) {
                    break;
                }
                x = h.point;
                n_s = h.shading;
                n_g = h.geometric;
            }
        }
    }
    out
}

/// Light sampling at a bounce vertex, then the path's weight through the
/// surface; false when the surface absorbs everything.
fn continue_at(
    world: &World,
    h: &SurfaceHit,
    albedo: Vec3,
    beta: &mut Vec3,
    smp: &mut Sampler,
    rays: &mut u64,
    out: &mut Classes,
) -> bool {
    if albedo.max_element() <= 0.0 {
        return false;
    }
    let factor = *beta * albedo / PI;
    next_event(
        world,
        (h.point, h.shading, h.geometric),
        factor,
        smp,
        rays,
        |_| true,
        |_, v| out.indirect += v,
    );
    // Lambertian BRDF times cosine over the cosine density: the albedo.
    *beta *= albedo;
    true
}

/// Running sums of a sample's value and its square, in f64.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: u64,
    sum: DVec3,
    sum2: DVec3,
}

impl Moments {
    fn add(&mut self, v: Vec3) {
        let v = v.as_dvec3();
        self.n += 1;
        self.sum += v;
        self.sum2 += v * v;
    }

    fn estimate(&self) -> Estimate {
        if self.n == 0 {
            return Estimate::default();
        }
        let n = self.n as f64;
        let mean = self.sum / n;
        let stderr = if self.n > 1 {
            let var = ((self.sum2 - self.sum * mean) / (n - 1.0)).max(DVec3::ZERO);
            (var / n).map(f64::sqrt)
        } else {
            DVec3::ZERO
        };
        Estimate {
            mean: mean.to_array(),
            stderr: stderr.to_array(),
        }
    }
}

/// What a grid vertex sees along one direction.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Seen {
    /// The radiance arriving along the ray (towards its origin) that the
    /// grids hold: the sky or environment where the ray escapes, light
    /// reflected by the first surface it meets (of every class there:
    /// direct, sky and indirect at that surface), and none of a direct
    /// emitter seen straight.
    pub radiance: Vec3,
    /// Whether the ray met the back (clockwise) face of a triangle first:
    /// the vertex is then likely inside an object.
    pub back_face: bool,
    /// Whether it met anything.
    pub hit: bool,
}

/// One sample of the radiance arriving at `origin` from direction `dir`
/// (the `grid` quantity's radiance: see [`Seen`]).
pub(crate) fn grid_radiance(
    world: &World,
    s: &RenderSettings,
    origin: Vec3,
    dir: Vec3,
    smp: &mut Sampler,
    rays: &mut u64,
) -> Seen {
    let tracer = Tracer {
        world,
        s,
        want: Quantity::Total.want(),
        grids: None,
        lookup: Lookup::default(),
    };
    *rays += 1;
    match world.intersect(origin, dir, f32::INFINITY) {
        Hit::Miss => Seen {
            radiance: world.lights.iter().map(|l| l.background(dir)).sum(),
            back_face: false,
            hit: false,
        },
        // An area light is a thin one-sided panel, not a closed object:
        // its back says nothing of being inside anything.
        Hit::Emitter { .. } => Seen {
            radiance: Vec3::ZERO,
            back_face: false,
            hit: true,
        },
        Hit::Surface(h) => {
            let o = &world.objects[h.object as usize];
            let radiance = if h.front || o.two_sided {
                let c = irradiance_sample(&tracer, h.point, h.shading, h.geometric, smp, rays);
                o.albedo / PI * c.sum()
            } else {
                Vec3::ZERO
            };
            Seen {
                radiance,
                back_face: !h.front,
                hit: true,
            }
        }
    }
}

/// A unit direction uniform on the sphere from two uniform numbers.
pub fn uniform_sphere(u0: f32, u1: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u1;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}
