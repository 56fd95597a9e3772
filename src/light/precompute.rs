//! Precomputing the irradiance grids: one per object that needs one,
//! placed on the object, filled by Monte Carlo on the scene as loaded
//! (the simplified meshes with their normal maps).
//!
//! Input: a [`World`] and its [`Scene`]. Output: per object a [`Grid`]
//! and a [`GridReport`], or the reason it has none. Memory: the grid
//! (`217` bytes a vertex, refused beyond `GridParams::budget_bytes`), one
//! path's state per rayon worker, and while planning a triangle tree over
//! the object alone (for the distance from each vertex to the object's
//! surface). Threads: rayon over the vertices; each vertex's samples are
//! drawn from streams that depend only on the seed, the grid and the
//! vertex, and summed in order: results are bit-identical whatever the
//! thread count.
//!
//! Placement. A quasi-planar object (its thickness along the smallest
//! principal axis of its area under a tenth of its largest extent, or
//! `kind = "2d"`) gets a 2D grid in its mid-plane, axes `u, v` along the
//! other two principal axes and `n` their cross product, inset by 1% of
//! its extent (so that the vertices of a wall's edge do not lie on the
//! walls that meet it); any other object
//! a 3D grid over its bounds in its own axes, padded by 2% of its largest
//! extent on every side. Resolution: the scene's vertex counts or cell
//! size, else a cell of a 32nd of the largest extent (on a scanned statue
//! in a room a 16th left 7% of error at its surface, a 39th 2%:
//! docs/light.md).
//!
//! Which vertices. A vertex farther than one cell (the largest spacing)
//! from its object's surface cannot be sampled by any of its surface
//! points' cells and is skipped; a computed vertex whose rays meet back
//! faces more often than front faces is inside an object (or behind a
//! wall: faces are told apart by their winding, so meshes must be
//! consistently oriented, outwards for objects and inwards for a room's
//! walls, as scans and ivga's assets are) and is marked invalid. Both are then filled from valid
//! neighbours by dilation (mean of the valid or already filled vertices
//! among the 26 around, repeated until nothing changes), so that a
//! renderer without validity still reads sensible values; the validity
//! bits keep them out of the CPU interpolation ([`Grid::irradiance`]).
//!
//! Estimator. Directions uniform on the sphere (`pdf = 1 / 4π`), each
//! sample's radiance `L` (the `grid` quantity, one path) weighted into
//! the three hemispheres that contain its direction:
//! `E_d += 4π L ω` for every `d` with `ω · d > 0`. The vertex's error is
//! the standard error of its six irradiances `e_d = d · E_d` pooled,
//! `sqrt(Σ var(e_d) / N) / Σ mean(e_d)`; `--target-error` stops a vertex
//! once that is reached (checked every 64 samples, up to the sample cap).

// Matrix and axis arithmetic reads clearest indexed.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::geom::bvh::Bvh;
use crate::light::grid::{Frame, Grid, Vectors};
use crate::light::integrator::{grid_radiance, uniform_sphere};
use crate::light::lights::luminance;
use crate::light::sampler::{hash2, Sampler};
use crate::light::scene::{GridKind, RenderSettings, Scene};
use crate::light::world::World;

/// How the grids are computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// Paths per vertex (with `target_error`: the most a vertex may take).
    pub samples: u32,
    /// Stop a vertex once its pooled relative error is this small.
    pub target_error: Option<f64>,
    /// The most memory one grid may take (`217` bytes a vertex).
    pub budget_bytes: u64,
    /// The path tracer's settings (bounces, seed, sampler).
    pub render: RenderSettings,
    /// Fill invalid and skipped vertices from their valid neighbours (the
    /// default); off, they keep what their samples gave (zero where
    /// skipped), which is what measuring naive interpolation needs.
    pub dilate: bool,
}

impl Default for GridParams {
    fn default() -> Self {
        GridParams {
            samples: 1024,
            target_error: None,
            budget_bytes: 256 << 20,
            render: RenderSettings::default(),
            dilate: true,
        }
    }
}

/// Bytes of memory a grid vertex takes.
pub const VERTEX_BYTES: u64 = std::mem::size_of::<Vectors>() as u64 + 1;

/// Samples between two checks of `target_error`.
const BATCH: u32 = 64;

/// Why an object has no grid.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoGrid {
    /// `grid = { kind = "none" }` in the scene.
    Disabled,
    /// Albedo zero: it reflects nothing, so nothing lights it indirectly.
    Black,
    /// The scene has no light.
    Unlit,
    /// Every computed vector is zero.
    Dark,
}

/// Where an object's grid goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub object: usize,
    pub frame: Frame,
}

/// What computing one grid did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GridReport {
    pub object: String,
    /// "3d" or "2d".
    pub kind: &'static str,
    pub dims: [u32; 3],
    pub vertices: usize,
    pub computed: usize,
    /// Farther than one cell from the object's surface.
    pub skipped: usize,
    /// Computed, but inside an object.
    pub invalid: usize,
    /// Skipped or invalid vertices given values by dilation.
    pub filled: usize,
    pub samples: u64,
    pub rays: u64,
    /// Pooled relative error of the computed valid vertices.
    pub error_median: f64,
    pub error_p95: f64,
    pub error_max: f64,
    /// The compact form's reconstruction error (format-spec 7.4: one
    /// direction and three colours per vector triple) relative to the full
    /// vectors' norm, over every direction of every vertex that receives
    /// light: median, p95, max.
    pub compact_error: [f64; 3],
    pub seconds: f64,
    pub bytes: usize,
}

/// Where each object's grid goes, or why it has none; refuses a grid
/// beyond the memory budget, with its size.
pub fn plan(
    world: &World,
    scene: &Scene,
    params: &GridParams,
) -> Result<Vec<std::result::Result<Plan, NoGrid>>> {
    let lit = !world.lights.is_empty();
    let mut plans = Vec::with_capacity(scene.objects.len());
    for (i, spec) in scene.objects.iter().enumerate() {
        let obj = &world.objects[i];
        if spec.grid.kind == GridKind::None {
            plans.push(Err(NoGrid::Disabled));
            continue;
        }
        if obj.albedo.max_element() <= 0.0 {
            plans.push(Err(NoGrid::Black));
            continue;
        }
        if !lit {
            plans.push(Err(NoGrid::Unlit));
            continue;
        }
        let frame = place(world, scene, i)?;
        let bytes = frame.vertex_count() as u64 * VERTEX_BYTES;
        if bytes > params.budget_bytes {
            return Err(Error::Invalid(format!(
                "object {:?}: a grid of {} x {} x {} vertices takes {:.1} MiB, beyond the budget of {:.1} MiB; \
                 give it a coarser `grid.cell` or `grid.resolution`, or raise --grid-budget",
                spec.name,
                frame.dims[0],
                frame.dims[1],
                frame.dims[2],
                bytes as f64 / f64::from(1 << 20),
                params.budget_bytes as f64 / f64::from(1 << 20)
            )));
        }
        plans.push(Ok(Plan { object: i, frame }));
    }
    Ok(plans)
}

/// The object's vertices in its own rotated frame (scene units, origin
/// at its translation), the area of its surface, and its area-weighted
/// mean and second moment (each triangle's exact moments as a uniform
/// density: `A/12 (a aᵀ + b bᵀ + c cᵀ + s sᵀ)`, `s = a + b + c`).
fn object_samples(
    world: &World,
    scene: &Scene,
    o: usize,
) -> (Vec<DVec3>, f64, DVec3, [[f64; 3]; 3]) {
    let spec = &scene.objects[o];
    let r = spec.transform.rotation();
    let t = DVec3::from(spec.transform.translate);
    let origin = DVec3::from(world.origin);
    let obj = &world.objects[o];
    let to_local = |p: Vec3| r.transpose() * (origin + p.as_dvec3() - t);
    let (positions, _) = world.object_mesh(o);
    let corners: Vec<DVec3> = positions.iter().map(|p| to_local(Vec3::from(*p))).collect();
    let mut area = 0.0;
    let mut first = DVec3::ZERO;
    let mut second = [[0.0f64; 3]; 3];
    for tri in obj.first_triangle..obj.first_triangle + obj.triangles {
        let [a, b, c] = world.triangle_points(tri).map(to_local);
        let ar = 0.5 * (b - a).cross(c - a).length();
        let sum = a + b + c;
        area += ar;
        first += sum * (ar / 3.0);
        for (i, row) in second.iter_mut().enumerate() {
            for (j, m) in row.iter_mut().enumerate() {
                *m += ar / 12.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + sum[i] * sum[j]);
            }
        }
    }
    (corners, area, first, second)
}

/// The grid frame of object `o` (see the module documentation).
fn place(world: &World, scene: &Scene, o: usize) -> Result<Frame> {
    let spec = &scene.objects[o];
    let (points, area, first, second) = object_samples(world, scene, o);
    let r = spec.transform.rotation();
    let t = DVec3::from(spec.transform.translate);
    let (lo, hi) = bounds(&points, [DVec3::X, DVec3::Y, DVec3::Z]);
    let extent = (hi - lo).max_element();
    if !(extent > 0.0 && extent.is_finite()) {
        return Err(Error::Invalid(format!(
            "object {:?}: its triangles span no volume",
            spec.name
        )));
    }
    // Principal axes of the surface's area, for the thickness test and
    // 2D grids.
    let total = area.max(f64::MIN_POSITIVE);
    let mean = first / total;
    let mut cov = [[0.0f64; 3]; 3];
    for (i, row) in cov.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            *c = second[i][j] / total - mean[i] * mean[j];
        }
    }
    let axes = principal_axes(cov);
    let (plo, phi) = bounds(&points, axes);
    let thickness = phi.z - plo.z;
    let planar_extent = (phi.x - plo.x).max(phi.y - plo.y);
    let planar = match spec.grid.kind {
        GridKind::Grid2 => true,
        GridKind::Grid3 => false,
        GridKind::Auto | GridKind::None => thickness < 0.1 * planar_extent,
    };
    let (frame_axes, origin_local, size) = if planar {
        // Inset by 1% of the extent: the vertices of a wall's edge would
        // otherwise lie on the walls that meet it, and half their rays
        // would start inside those.
        let inset = 0.01 * planar_extent;
        let mid = 0.5 * (plo.z + phi.z);
        let (u0, v0) = (plo.x + inset, plo.y + inset);
        let o = axes[0] * u0 + axes[1] * v0 + axes[2] * mid;
        let size = DVec3::new(
            (phi.x - inset - u0).max(0.0),
            (phi.y - inset - v0).max(0.0),
            0.0,
        );
        (axes, o, size)
    } else {
        let pad = 0.02 * extent;
        let lo = lo - DVec3::splat(pad);
        (
            [DVec3::X, DVec3::Y, DVec3::Z],
            lo,
            hi + DVec3::splat(pad) - lo,
        )
    };
    let default_cell = extent / 32.0;
    let mut dims = [1u32; 3];
    let mut spacing = [0.0f64; 3];
    let axes_used = if planar { 2 } else { 3 };
    for a in 0..axes_used {
        let n = match (spec.grid.resolution, spec.grid.cell) {
            (Some(res), _) => res[a],
            (None, Some(h)) => (size[a] / h).ceil().clamp(1.0, 1e6) as u32 + 1,
            (None, None) => (size[a] / default_cell).ceil().max(1.0) as u32 + 1,
        };
        dims[a] = n;
        spacing[a] = if n > 1 {
            size[a] / f64::from(n - 1)
        } else {
            0.0
        };
    }
    if dims.contains(&0) {
        return Err(Error::Invalid(format!(
            "object {:?}: a grid needs at least one vertex per axis",
            spec.name
        )));
    }
    let scene_axes = frame_axes.map(|a| r * a);
    Ok(Frame {
        origin: t + r * origin_local,
        axes: scene_axes,
        spacing,
        dims,
    })
}

/// The bounds of `points` along three orthonormal `axes`.
fn bounds(points: &[DVec3], axes: [DVec3; 3]) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in points {
        let l = DVec3::new(p.dot(axes[0]), p.dot(axes[1]), p.dot(axes[2]));
        lo = lo.min(l);
        hi = hi.max(l);
    }
    (lo, hi)
}

/// Eigenvectors of a symmetric 3 x 3 matrix by Jacobi rotations, sorted by
/// decreasing eigenvalue, made right-handed (the third is the first two's
/// cross product).
fn principal_axes(mut a: [[f64; 3]; 3]) -> [DVec3; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * scale.max(f64::MIN_POSITIVE) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < f64::MIN_POSITIVE {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let col = |i: usize| DVec3::new(v[0][i], v[1][i], v[2][i]).normalize();
    let (x, y) = (col(order[0]), col(order[1]));
    [x, y, x.cross(y).normalize()]
}

/// Computes the grid of `plan` (see the module documentation). `tick(k)`
/// is called as `k` more vertices are done.
pub fn compute(
    world: &World,
    scene: &Scene,
    plan: &Plan,
    params: &GridParams,
    grid_seed: u32,
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(Grid, GridReport)> {
    let start = Instant::now();
    let frame = &plan.frame;
    let n = frame.vertex_count();
    // The object alone, for the distance from each vertex to its surface.
    let (positions, tris) = world.object_mesh(plan.object);
    let tree = Bvh::build(positions, &tris)?;
    let reach = frame.spacing.iter().copied().fold(0.0f64, f64::max);
    let reach = if reach > 0.0 {
        reach
    } else {
        f64::from(world.extent)
    };
    let s = &params.render;
    let key_base = hash2(s.seed, grid_seed);
    let planar_normal = frame.axes[2].as_vec3();
    let results: Vec<Option<VertexResult>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let p_scene = frame.position(frame.coords(i));
            let p = world.to_local(p_scene.to_array());
            let near = tree.nearest(p.to_array(), reach as f32);
            tick(1);
            near?;
            Some(vertex(
                world,
                frame,
                p,
                planar_normal,
                params,
                hash2(key_base, i as u32),
            ))
        })
        .collect();
    let mut grid = Grid {
        object: scene.objects[plan.object].name.clone(),
        frame: frame.clone(),
        valid: vec![false; n],
        vectors: vec![[[Vec3::ZERO; 3]; 6]; n],
    };
    let (mut computed, mut invalid, mut samples, mut rays) = (0usize, 0usize, 0u64, 0u64);
    let mut errors = Vec::new();
    for (i, r) in results.into_iter().enumerate() {
        let Some(VertexResult {
            vectors: v,
            inside,
            error: err,
            samples: k,
            rays: ry,
        }) = r
        else {
            continue;
        };
        computed += 1;
        samples += k;
        rays += ry;
        grid.vectors[i] = v;
        if inside {
            invalid += 1;
        } else {
            grid.valid[i] = true;
            // A vertex that no light reaches has no relative error.
            if err.is_finite() {
                errors.push(err);
            }
        }
    }
    let filled = if params.dilate { dilate(&mut grid) } else { 0 };
    errors.sort_by(f64::total_cmp);
    let pick = |q: f64| -> f64 {
        if errors.is_empty() {
            0.0
        } else {
            errors[((errors.len() - 1) as f64 * q).round() as usize]
        }
    };
    let compact_error = compact_error(&grid);
    let report = GridReport {
        object: grid.object.clone(),
        kind: if frame.is_planar() { "2d" } else { "3d" },
        dims: frame.dims,
        vertices: n,
        computed,
        skipped: n - computed,
        invalid,
        filled,
        samples,
        rays,
        error_median: pick(0.5),
        error_p95: pick(0.95),
        error_max: pick(1.0),
        compact_error,
        seconds: start.elapsed().as_secs_f64(),
        bytes: grid.bytes(),
    };
    Ok((grid, report))
}

/// What one vertex's samples gave.
#[derive(Debug, Clone, PartialEq)]
pub struct VertexResult {
    pub vectors: Vectors,
    /// Most rays that met anything met a back face.
    pub inside: bool,
    /// Pooled relative standard error (NaN where no light arrives).
    pub error: f64,
    pub samples: u64,
    pub rays: u64,
}

/// Samples one vertex at `p` (world frame) of a grid with `frame`'s axes
/// (`planar_normal`: a 2D grid's normal, whose side each ray starts on).
pub fn vertex(
    world: &World,
    frame: &Frame,
    p: Vec3,
    planar_normal: Vec3,
    params: &GridParams,
    key: u32,
) -> VertexResult {
    let s = &params.render;
    let axes = frame.axes.map(|a| a.as_vec3());
    let planar = frame.is_planar();
    let offset = world.offset(p);
    let mut sum = [[glam::DVec3::ZERO; 3]; 6];
    // Per direction, the sample irradiance's sum and sum of squares.
    let mut e1 = [0.0f64; 6];
    let mut e2 = [0.0f64; 6];
    let mut back = 0u64;
    let mut hits = 0u64;
    let mut rays = 0u64;
    let mut k = 0u32;
    let cap = params.samples.max(1);
    let error = |k: u32, e1: &[f64; 6], e2: &[f64; 6]| -> f64 {
        let n = f64::from(k);
        let mean: f64 = e1.iter().sum::<f64>() / n;
        if k < 2 {
            return 0.0;
        }
        if mean <= 0.0 {
            return f64::NAN;
        }
        let var: f64 = (0..6)
            .map(|d| ((e2[d] - e1[d] * e1[d] / n) / (n - 1.0)).max(0.0))
            .sum();
        (var / n).sqrt() / mean
    };
    while k < cap {
        let end = match params.target_error {
            Some(_) => (k + BATCH).min(cap),
            None => cap,
        };
        while k < end {
            let mut smp = Sampler::new(s.sampler, key, k);
            let u = smp.next4();
            let w = uniform_sphere(u[0], u[1]);
            // On a 2D grid's plane, a ray leaves from the side it goes to.
            let origin = if planar {
                p + planar_normal * (offset * w.dot(planar_normal).signum())
            } else {
                p
            };
            let seen = grid_radiance(world, s, origin, w, &mut smp, &mut rays);
            if seen.back_face {
                back += 1;
            }
            if seen.hit {
                hits += 1;
            }
            let l = seen.radiance * (4.0 * std::f32::consts::PI);
            let lum = f64::from(luminance(l));
            let wl = Vec3::new(w.dot(axes[0]), w.dot(axes[1]), w.dot(axes[2]));
            for a in 0..3 {
                let d = if wl[a] > 0.0 { 2 * a } else { 2 * a + 1 };
                for c in 0..3 {
                    sum[d][c] += (wl * l[c]).as_dvec3();
                }
                let e = lum * f64::from(wl[a].abs());
                e1[d] += e;
                e2[d] += e * e;
            }
            k += 1;
        }
        if let Some(target) = params.target_error {
            // A dark vertex (NaN) is as good as it gets.
            let e = error(k, &e1, &e2);
            if e.is_nan() || e <= target {
                break;
            }
        }
    }
    let n = f64::from(k.max(1));
    let vectors = sum.map(|d| d.map(|c| (c / n).as_vec3()));
    // Inside an object (or behind a wall): most rays that meet anything
    // meet a back face.
    let inside = back * 2 > hits;
    VertexResult {
        vectors,
        inside,
        error: error(k, &e1, &e2),
        samples: u64::from(k),
        rays,
    }
}

/// Fills every invalid vertex from its valid (or already filled)
/// neighbours among the 26 around it, round after round; returns how many
/// were filled.
fn dilate(grid: &mut Grid) -> usize {
    let n = grid.valid.len();
    let mut known = grid.valid.clone();
    let mut filled = 0;
    loop {
        let mut updates = Vec::new();
        for i in 0..n {
            if known[i] {
                continue;
            }
            let c = grid.frame.coords(i);
            let mut acc = [[Vec3::ZERO; 3]; 6];
            let mut count = 0u32;
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let q = [
                            i64::from(c[0]) + dx,
                            i64::from(c[1]) + dy,
                            i64::from(c[2]) + dz,
                        ];
                        if (0..3).any(|a| q[a] < 0 || q[a] >= i64::from(grid.frame.dims[a])) {
                            continue;
                        }
                        let j = grid.frame.index([q[0] as u32, q[1] as u32, q[2] as u32]);
                        if j != i && known[j] {
                            for (d, row) in acc.iter_mut().enumerate() {
                                for (ch, v) in row.iter_mut().enumerate() {
                                    *v += grid.vectors[j][d][ch];
                                }
                            }
                            count += 1;
                        }
                    }
                }
            }
            if count > 0 {
                updates.push((i, acc.map(|row| row.map(|v| v / count as f32))));
            }
        }
        if updates.is_empty() {
            return filled;
        }
        for (i, v) in updates {
            grid.vectors[i] = v;
            known[i] = true;
            filled += 1;
        }
    }
}

/// The compact form's relative reconstruction error (see
/// [`GridReport::compact_error`]): median, p95, max.
fn compact_error(grid: &Grid) -> [f64; 3] {
    let mut errs = Vec::new();
    for v in &grid.vectors {
        for d in v {
            let norm2: f32 = d.iter().map(|c| c.length_squared()).sum();
            if norm2 <= 0.0 {
                continue;
            }
            let c = crate::format::CompactVector::from_rgb_vectors(d.map(|c| c.to_array()));
            let back = c.to_rgb_vectors();
            let diff2: f32 = d
                .iter()
                .zip(back.iter())
                .map(|(a, b)| (*a - Vec3::from(*b)).length_squared())
                .sum();
            errs.push(f64::from((diff2 / norm2).sqrt()));
        }
    }
    if errs.is_empty() {
        return [0.0; 3];
    }
    errs.sort_by(f64::total_cmp);
    let at = |q: f64| errs[((errs.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.95), at(1.0)]
}

/// Whether every vector of the grid is zero (nothing lights it).
pub fn is_dark(grid: &Grid) -> bool {
    grid.vectors
        .iter()
        .all(|v| v.iter().all(|d| d.iter().all(|c| *c == Vec3::ZERO)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_with(vectors: Vec<Vectors>) -> Grid {
        let n = vectors.len() as u32;
        Grid {
            object: "o".into(),
            frame: Frame {
                origin: DVec3::ZERO,
                axes: [DVec3::X, DVec3::Y, DVec3::Z],
                spacing: [1.0; 3],
                dims: [n, 1, 1],
            },
            valid: vec![true; n as usize],
            vectors,
        }
    }

    /// The compact form (one direction shared by the three channels, f16
    /// colours, OCT16 direction) round-trips parallel channel vectors
    /// within f16's and OCT16's rounding, and reports the loss where the
    /// channels' light comes from different sides (a red wall left, a
    /// green one right).
    #[test]
    fn compact_form_round_trips_parallel_vectors_and_reports_the_rest() {
        let d = Vec3::new(0.3, -0.5, 0.8).normalize();
        let parallel: Vectors = std::array::from_fn(|_| [d * 1.0, d * 2.5, d * 0.7]);
        let e = compact_error(&grid_with(vec![parallel; 4]));
        assert!(e[2] < 2e-3, "parallel: {e:?}");
        let apart: Vectors = std::array::from_fn(|_| [Vec3::X, Vec3::Y, Vec3::Z]);
        let e = compact_error(&grid_with(vec![apart; 4]));
        assert!(e[1] > 0.5, "channels from three sides: {e:?}");
    }

    #[test]
    fn principal_axes_of_a_flat_cloud_put_its_normal_last() {
        // Variance 4 along (1, 1, 0)/sqrt 2, 1 along z, 0.01 along (1, -1, 0)/sqrt 2.
        let u = DVec3::new(1.0, 1.0, 0.0).normalize();
        let w = DVec3::new(1.0, -1.0, 0.0).normalize();
        let mut cov = [[0.0; 3]; 3];
        for (axis, var) in [(u, 4.0), (DVec3::Z, 1.0), (w, 0.01)] {
            for i in 0..3 {
                for j in 0..3 {
                    cov[i][j] += var * axis[i] * axis[j];
                }
            }
        }
        let a = principal_axes(cov);
        assert!(a[0].dot(u).abs() > 0.999999, "{a:?}");
        assert!(a[1].dot(DVec3::Z).abs() > 0.999999, "{a:?}");
        assert!(a[2].dot(w).abs() > 0.999999, "{a:?}");
        assert!((a[0].cross(a[1]) - a[2]).length() < 1e-9);
    }
}
