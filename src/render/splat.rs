//! The point splatter: a full-resolution scan, streamed, -> the mean
//! normal of the front-most surface at every pixel.
//!
//! Input: [`PointBatch`]es (absolute `f64` positions, unit `f32` normals)
//! in any number and any order, twice; a [`Camera`] and the asset's
//! [`Origin`]. Output: a [`NormalImage`] and [`SplatStats`]. Memory:
//! `4 x width x height` bytes in the depth pass, `36 x width x height` in
//! the normal pass (a depth, three `i64` sums and a `u64` count per pixel),
//! whatever the number of points: a 200-million-point scan, larger than
//! RAM, splats in a few MiB. Threads: the splatting runs on the thread that
//! feeds the batches ([`splat_scans`] feeds them from the pipeline's
//! consumer, with parsing on the rayon pool).
//!
//! How it works: a point is a small disc on its tangent plane. The depth
//! pass is a visibility pass (as in Zwicker, Pfister, van Baar and Gross,
//! "Surface Splatting", SIGGRAPH 2001): every point writes, into every
//! pixel whose centre lies within the visibility radius `R` (default 1
//! pixel) of its projection, the depth of its tangent plane along that
//! pixel's ray, and each pixel keeps the smallest (the front surface). The
//! normal pass then sums, over the pixels within the footprint radius `r`
//! (default 0: the pixel containing the projection), the normals of the
//! points whose own depth is within the relative tolerance `tau` of that
//! front depth, `depth <= front x (1 + tau)`; the pixel's normal is their
//! normalised sum.
//!
//! Why the visibility radius: with a few points per pixel, some pixels get
//! no point of the front surface by chance (Poisson: a fraction `e^-k` at
//! `k` points per pixel) but do get one from the surface behind; with
//! `R = 0` such a pixel would show the back of the object, a large and
//! false ΔE. Spread over `R`, the front surface occludes the pixel, which
//! becomes an honest hole (reported, see [`SplatStats`]) when no front
//! point lands in it. A point occludes a neighbouring pixel only where its
//! plane's depth there differs from its own by a slope of at most 2 (63
//! degrees to the view): near a silhouette a convex surface curves away
//! from its tangent plane (on a sphere of radius `rho`, by `z'' D^2 / 2`
//! with `z'' = 5^1.5 / rho` at slope 2, `D` the pixel offset), and a
//! steeper plane would claim an occlusion the surface does not make. At
//! `R = 1` (5 pixels) a pixel keeps no front point with probability
//! `e^-5k`; measured on the 2-million-point statue at 512 x 512 (about 20
//! points per pixel), `R = 1` leaves 0.2% of the mesh's pixels empty and
//! `R = 2` 1.8%, from that curvature, hence the default.
//!
//! Why two passes: a one-pass running front would have to throw away sums
//! when a nearer point arrives late; two passes are exact. The tolerance
//! has to cover the depth spread of one surface inside one pixel,
//! `s x tan(theta)` for a pixel footprint `s = depth x pixel_angle` seen at
//! angle `theta`, plus the scan's noise; the default is 4 pixel footprints
//! ([`SplatOptions::for_camera`]), a surface at 76 degrees to the view, and
//! far less than the gap to a surface behind it on a closed object.
//!
//! The result does not depend on the order of the points, bit for bit: the
//! minimum is exact, and the normals are summed in 2^-20 fixed point in
//! `i64` (exactly associative; 2^43 unit normals per pixel before the sum
//! could overflow). Points without a normal (flag [`NormalSource::None`])
//! are counted and left out of both passes; pixels that no point reaches
//! stay uncovered, so holes in the scan show as holes in the image.

use serde::Serialize;

use super::camera::Camera;
use super::shade::NormalImage;
use crate::error::{Error, Result};
use crate::pipeline::pass::{each_source, Pass};
use crate::pipeline::{self, Config, Progress};
use crate::scan::{Batch, NormalSource, Origin, PointBatch, ScanSource};

/// Scale of the fixed-point normal sums.
const FIXED: f64 = (1u64 << 20) as f64;

/// The largest footprint radius accepted, in pixels.
pub const MAX_RADIUS_PX: u32 = 16;

/// Largest depth slope of a tangent-plane extrapolation, in pixel
/// footprints per pixel (tan 76 degrees).
const MAX_SLOPE: f32 = 2.0;

/// How points cover pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SplatOptions {
    /// Footprint radius in pixels of the normal pass; 0 puts each point's
    /// normal in its own pixel only.
    pub radius_px: u32,
    /// Radius in pixels over which a point occludes in the depth pass.
    pub visibility_radius_px: u32,
    /// Relative depth tolerance `tau` of the front surface.
    pub depth_tolerance: f32,
}

impl SplatOptions {
    /// Normals in their own pixel only, occlusion over 1 pixel, and a
    /// tolerance of 4 pixel footprints (see the module docs).
    pub fn for_camera(camera: &Camera) -> Self {
        SplatOptions {
            radius_px: 0,
            visibility_radius_px: 1,
            depth_tolerance: 4.0 * camera.pixel_angle(),
        }
    }
}

/// What a splat did with the points.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SplatStats {
    /// Points fed to the normal pass.
    pub points: u64,
    /// Points left out because they have no normal.
    pub without_normals: u64,
    /// Points with a normal that fell outside the image or before the
    /// near plane.
    pub outside: u64,
    /// Points that landed in at least one pixel but behind its front
    /// surface (beyond the depth tolerance) everywhere they landed.
    pub hidden: u64,
    /// Pixels with a normal.
    pub covered_pixels: u64,
}

/// Visits `(index, x, y)` of every pixel a point at `(px, py)` covers with
/// footprint radius `r`; `false` when the point is outside the image.
fn footprint(
    px: f32,
    py: f32,
    r: u32,
    w: u32,
    h: u32,
    mut visit: impl FnMut(usize, u32, u32),
) -> bool {
    if !(px >= 0.0 && py >= 0.0 && px < w as f32 && py < h as f32) {
        // The own pixel is outside; with a footprint, neighbours inside
        // the image could still be reached, but a point outside the image
        // is outside the object's framing: leave it.
        return false;
    }
    let (ix, iy) = (px as u32, py as u32);
    if r == 0 {
        visit((iy * w + ix) as usize, ix, iy);
        return true;
    }
    let r2 = (r * r) as f32;
    let (x0, x1) = (ix.saturating_sub(r), (ix + r).min(w - 1));
    let (y0, y1) = (iy.saturating_sub(r), (iy + r).min(h - 1));
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f32 + 0.5 - px, y as f32 + 0.5 - py);
            if (x == ix && y == iy) || dx * dx + dy * dy <= r2 {
                visit((y * w + x) as usize, x, y);
            }
        }
    }
    true
}

/// The first pass: the front depth per pixel.
#[derive(Debug, Clone)]
pub struct DepthPass {
    camera: Camera,
    origin: Origin,
    options: SplatOptions,
    depth: Vec<f32>,
}

impl DepthPass {
    pub fn new(camera: Camera, origin: Origin, options: SplatOptions) -> Result<Self> {
        for (what, r) in [
            ("footprint", options.radius_px),
            ("visibility", options.visibility_radius_px),
        ] {
            if r > MAX_RADIUS_PX {
                return Err(Error::Invalid(format!(
                    "splat {what} radius {r} px; expected at most {MAX_RADIUS_PX}"
                )));
            }
        }
        if !(options.depth_tolerance >= 0.0 && options.depth_tolerance.is_finite()) {
            return Err(Error::Invalid(format!(
                "splat depth tolerance {}; expected a non-negative number",
                options.depth_tolerance
            )));
        }
        let n = camera.width() as usize * camera.height() as usize;
        Ok(DepthPass {
            camera,
            origin,
            options,
            depth: vec![f32::INFINITY; n],
        })
    }

    /// Lowers the front depth of every pixel the batch's points occlude.
    pub fn add(&mut self, batch: &PointBatch) {
        let c = &self.camera;
        let (w, h, r) = (c.width(), c.height(), self.options.visibility_radius_px);
        let (f, cx, cy) = (c.focal(), 0.5 * w as f32, 0.5 * h as f32);
        let depth = &mut self.depth;
        for_each_projected(c, &self.origin, batch, |p, n| {
            let z = p[2];
            let own = (p[0] as u32, p[1] as u32);
            // The tangent plane n . (X - P) = 0 in view space; along the
            // ray t (dx, dy, 1) of a pixel centre it lies at depth
            // t = (n . P) / (n . d).
            let nv = c.direction_to_view(n);
            let pv = [(p[0] - cx) * z / f, -(p[1] - cy) * z / f, z];
            let np = nv[0] * pv[0] + nv[1] * pv[1] + nv[2] * pv[2];
            let slack = MAX_SLOPE * (r as f32 + 1.0) * z / f;
            footprint(p[0], p[1], r, w, h, |i, x, y| {
                let t = if (x, y) == own {
                    z
                } else {
                    let d = [(x as f32 + 0.5 - cx) / f, -(y as f32 + 0.5 - cy) / f, 1.0];
                    let nd = nv[0] * d[0] + nv[1] * d[1] + nv[2] * d[2];
                    let t = np / nd;
                    // Steeper than the bound (or grazing, `nd` near 0):
                    // the plane says nothing reliable about this pixel.
                    if t.is_nan() || (t - z).abs() > slack {
                        return;
                    }
                    t
                };
                if let Some(d) = depth.get_mut(i) {
                    *d = d.min(t);
                }
            });
        });
    }

    /// Ends the depth pass; the batches must now be fed again.
    pub fn into_normal_pass(self) -> NormalPass {
        let n = self.depth.len();
        let tol = 1.0 + self.options.depth_tolerance;
        NormalPass {
            limit: self.depth.iter().map(|&d| d * tol).collect(),
            camera: self.camera,
            origin: self.origin,
            options: self.options,
            sums: vec![[0; 3]; n],
            counts: vec![0; n],
            stats: SplatStats::default(),
        }
    }
}

/// The second pass: normal sums of the points near the front depth.
#[derive(Debug, Clone)]
pub struct NormalPass {
    camera: Camera,
    origin: Origin,
    options: SplatOptions,
    /// `front depth x (1 + tau)` per pixel (infinite where nothing landed).
    limit: Vec<f32>,
    sums: Vec<[i64; 3]>,
    counts: Vec<u64>,
    stats: SplatStats,
}

impl NormalPass {
    /// Adds the normals of the batch's points that lie on a front surface.
    pub fn add(&mut self, batch: &PointBatch) {
        let c = &self.camera;
        let (w, h, r) = (c.width(), c.height(), self.options.radius_px);
        let (limit, sums, counts) = (&self.limit, &mut self.sums, &mut self.counts);
        let stats = &mut self.stats;
        let (fed, without) = for_each_projected(c, &self.origin, batch, |p, n| {
            let q = n.map(|x| (f64::from(x) * FIXED).round() as i64);
            let mut used = false;
            let inside = footprint(p[0], p[1], r, w, h, |i, _, _| {
                if limit.get(i).is_some_and(|&l| p[2] <= l) {
                    if let (Some(s), Some(k)) = (sums.get_mut(i), counts.get_mut(i)) {
                        for a in 0..3 {
                            s[a] += q[a];
                        }
                        *k += 1;
                        used = true;
                    }
                }
            });
            if !inside {
                stats.outside += 1;
            } else if !used {
                stats.hidden += 1;
            }
        });
        stats.points += fed;
        stats.without_normals += without;
    }

    /// The normal image and what happened to the points.
    pub fn finish(self) -> (NormalImage, SplatStats) {
        let mut stats = self.stats;
        let pixels: Vec<Option<[f32; 3]>> = self
            .sums
            .iter()
            .zip(&self.counts)
            .map(|(s, &k)| {
                if k == 0 {
                    return None;
                }
                let v = s.map(|x| x as f64);
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                // Opposed normals that cancel exactly leave no direction;
                // such a pixel is a hole, not a made-up normal.
                (l > 0.0).then(|| v.map(|x| (x / l) as f32))
            })
            .collect();
        stats.covered_pixels = pixels.iter().filter(|p| p.is_some()).count() as u64;
        let image = NormalImage {
            width: self.camera.width(),
            height: self.camera.height(),
            pixels,
        };
        (image, stats)
    }
}

/// Every point of `batch` that has a normal, in the origin's local frame,
/// to `visit(position, normal)`; returns how many had a normal and how
/// many did not (the splatter and the view planner's density pass).
pub(crate) fn for_each_with_normal(
    origin: &Origin,
    batch: &PointBatch,
    mut visit: impl FnMut([f32; 3], [f32; 3]),
) -> (u64, u64) {
    if !batch.has_normals() {
        return (0, batch.len() as u64);
    }
    let (mut fed, mut without) = (0, 0);
    for ((p, n), s) in batch
        .positions
        .iter()
        .zip(&batch.normals)
        .zip(&batch.normal_source)
    {
        if *s == NormalSource::None {
            without += 1;
            continue;
        }
        fed += 1;
        visit(origin.to_local(*p), *n);
    }
    (fed, without)
}

/// Projects every point of `batch` that has a normal; returns how many
/// had one and how many did not. `visit(pixel x, y, depth; normal)` gets
/// points in front of the near plane (others count as outside through
/// `footprint`'s `false`, so they are passed with an off-image position).
fn for_each_projected(
    camera: &Camera,
    origin: &Origin,
    batch: &PointBatch,
    mut visit: impl FnMut([f32; 3], [f32; 3]),
) -> (u64, u64) {
    for_each_with_normal(origin, batch, |local, n| {
        let projected = camera.project(local).unwrap_or([-1.0, -1.0, f32::INFINITY]);
        visit(projected, n);
    })
}

/// Splats every point of `sources`: streams them all through the depth
/// pass, then all again through the normal pass. Face batches (a mesh
/// given as the full-resolution input) are skipped: its vertices are its
/// points.
pub fn splat_scans(
    sources: &[&dyn ScanSource],
    camera: &Camera,
    origin: Origin,
    options: SplatOptions,
    cfg: &Config,
    progress: &dyn Progress,
) -> Result<(NormalImage, SplatStats)> {
    let mut images = splat_scans_many(sources, &[(*camera, options)], origin, cfg, progress)?;
    images
        .pop()
        .ok_or_else(|| Error::Invalid("splat: no image for the camera".into()))
}

/// [`splat_scans`] for several cameras in the same two streaming passes:
/// every batch goes to every camera's pass, the cameras on the rayon pool
/// (each pass is independent and order-free, so each image is the one
/// [`splat_scans`] gives for its camera, bit for bit). Memory: the sum of
/// the cameras' passes, `36 x width x height` bytes each.
pub fn splat_scans_many(
    sources: &[&dyn ScanSource],
    cameras: &[(Camera, SplatOptions)],
    origin: Origin,
    cfg: &Config,
    progress: &dyn Progress,
) -> Result<Vec<(NormalImage, SplatStats)>> {
    use rayon::prelude::*;
    let mut depth = cameras
        .iter()
        .map(|&(c, o)| DepthPass::new(c, origin, o))
        .collect::<Result<Vec<_>>>()?;
    // One camera splats on the feeding thread, as `splat_scans` always
    // has; several share the batch across the pool.
    each_batch(sources, cfg, Pass::Depth, progress, |b| {
        match depth.as_mut_slice() {
            [one] => one.add(b),
            many => many.par_iter_mut().for_each(|d| d.add(b)),
        }
    })?;
    let mut normals: Vec<NormalPass> = depth.into_iter().map(DepthPass::into_normal_pass).collect();
    each_batch(sources, cfg, Pass::Normals, progress, |b| {
        match normals.as_mut_slice() {
            [one] => one.add(b),
            many => many.par_iter_mut().for_each(|n| n.add(b)),
        }
    })?;
    Ok(normals.into_iter().map(NormalPass::finish).collect())
}

/// One streaming pass over every source, handing each point batch to `f`.
pub(crate) fn each_batch(
    sources: &[&dyn ScanSource],
    cfg: &Config,
    pass: Pass,
    progress: &dyn Progress,
    mut f: impl FnMut(&PointBatch),
) -> Result<()> {
    each_source(sources.iter().copied(), pass, progress, |source, p| {
        pipeline::run(source, cfg, p, |_, batch| {
            if let Batch::Points(b) = batch {
                f(&b);
            }
            Ok(())
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera::look_at(
            [0.0, -4.0, 0.0],
            [0.0; 3],
            [0.0, 0.0, 1.0],
            0.6,
            40,
            30,
            0.1,
            100.0,
        )
        .unwrap()
    }

    fn batch(points: &[([f64; 3], [f32; 3])]) -> PointBatch {
        PointBatch {
            positions: points.iter().map(|p| p.0).collect(),
            normals: points.iter().map(|p| p.1).collect(),
            normal_source: vec![NormalSource::Measured; points.len()],
            ..PointBatch::default()
        }
    }

    fn splat(c: &Camera, o: SplatOptions, batches: &[PointBatch]) -> (NormalImage, SplatStats) {
        let mut d = DepthPass::new(*c, Origin::default(), o).unwrap();
        for b in batches {
            d.add(b);
        }
        let mut n = d.into_normal_pass();
        for b in batches {
            n.add(b);
        }
        n.finish()
    }

    /// Two points in one pixel, one in front: only the front one's normal
    /// shows; a third point within the tolerance averages in.
    #[test]
    fn front_surface_wins_and_near_points_average() {
        let c = camera();
        let o = SplatOptions {
            radius_px: 0,
            visibility_radius_px: 0,
            depth_tolerance: 0.01,
        };
        let front = ([0.0, 0.0, 0.0], [0.0, -1.0, 0.0]);
        let back = ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]);
        let close = ([0.0, 0.02, 0.0], [1.0, 0.0, 0.0]);
        let (img, stats) = splat(&c, o, &[batch(&[back, front])]);
        let centre = (15 * 40 + 20) as usize;
        assert_eq!(img.pixels[centre], Some([0.0, -1.0, 0.0]));
        assert_eq!(stats.hidden, 1);
        assert_eq!(img.covered(), 1);
        let (img, _) = splat(&c, o, &[batch(&[back, front, close])]);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let n = img.pixels[centre].unwrap();
        assert!((n[0] - h).abs() < 1e-6 && (n[1] + h).abs() < 1e-6);
    }

    /// Shuffling the points, and cutting them into batches differently,
    /// gives the same image bit for bit.
    #[test]
    fn splat_is_order_independent() {
        let c = camera();
        let o = SplatOptions {
            radius_px: 1,
            visibility_radius_px: 2,
            depth_tolerance: 0.02,
        };
        let mut rng = crate::synth::SplitMix64::new(7);
        let mut pts: Vec<([f64; 3], [f32; 3])> = (0..5000)
            .map(|_| {
                let p = [
                    rng.uniform() * 2.0 - 1.0,
                    rng.uniform() * 0.3,
                    rng.uniform() * 1.5 - 0.75,
                ];
                let n = [rng.uniform() - 0.5, -1.0, rng.uniform() - 0.5];
                let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                (p, n.map(|x| (x / l) as f32))
            })
            .collect();
        let (a, sa) = splat(&c, o, &[batch(&pts)]);
        // Fisher-Yates with the same generator.
        for i in (1..pts.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            pts.swap(i, j);
        }
        let parts: Vec<PointBatch> = pts.chunks(333).map(batch).collect();
        let (b, sb) = splat(&c, o, &parts);
        assert_eq!(a, b);
        assert_eq!(sa, sb);
        assert!(a.covered() > 200, "{}", a.covered());
    }

    /// Several cameras splatted in the same passes get, each, the image
    /// and statistics that camera gets alone, bit for bit.
    #[test]
    fn many_cameras_splat_as_each_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plane.xyz");
        let mut rng = crate::synth::SplitMix64::new(9);
        let mut text = String::new();
        for _ in 0..4000 {
            let (x, z) = (2.0 * rng.uniform() - 1.0, 1.5 * rng.uniform() - 0.75);
            text.push_str(&format!("{x:.6} {:.6} {z:.6} 0 -1 0\n", 0.1 * x * z));
        }
        std::fs::write(&path, text).unwrap();
        let source = crate::scan::open(&path, &crate::scan::OpenOptions::default()).unwrap();
        let sources = [source.as_ref()];
        let a = camera();
        let b = Camera::look_at(
            [0.5, -3.0, 0.3],
            [0.1, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            0.4,
            50,
            40,
            0.1,
            100.0,
        )
        .unwrap();
        let wide = SplatOptions {
            radius_px: 2,
            visibility_radius_px: 3,
            ..SplatOptions::for_camera(&b)
        };
        let cfg = Config::default();
        let origin = Origin::default();
        let alone = [
            splat_scans(
                &sources,
                &a,
                origin,
                SplatOptions::for_camera(&a),
                &cfg,
                &crate::pipeline::NoProgress,
            )
            .unwrap(),
            splat_scans(
                &sources,
                &b,
                origin,
                wide,
                &cfg,
                &crate::pipeline::NoProgress,
            )
            .unwrap(),
        ];
        let cameras = [(a, SplatOptions::for_camera(&a)), (b, wide)];
        let together = splat_scans_many(
            &sources,
            &cameras,
            origin,
            &cfg,
            &crate::pipeline::NoProgress,
        )
        .unwrap();
        assert_eq!(together, alone);
        assert!(alone.iter().all(|(img, _)| img.covered() > 100));
    }

    /// Points without normals and points outside the view are counted,
    /// not drawn.
    #[test]
    fn counts_points_it_cannot_use() {
        let c = camera();
        let mut b = batch(&[
            ([0.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
            ([50.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
            ([0.0, -5.0, 0.0], [0.0, -1.0, 0.0]),
            ([0.1, 0.0, 0.0], [0.0; 3]),
        ]);
        b.normal_source[3] = NormalSource::None;
        let no_normals = PointBatch {
            positions: vec![[0.0; 3]; 2],
            ..PointBatch::default()
        };
        let (img, s) = splat(&c, SplatOptions::for_camera(&c), &[b, no_normals]);
        assert_eq!(
            s,
            SplatStats {
                points: 3,
                without_normals: 3,
                outside: 2,
                hidden: 0,
                covered_pixels: 1,
            }
        );
        assert_eq!(img.covered(), 1);
    }

    /// A footprint of radius r covers the pixels whose centres lie within
    /// r of the point: 13 pixels (integer offsets with dx^2 + dy^2 <= 4) for
    /// r = 2 at a pixel centre.
    #[test]
    fn footprint_is_a_disc() {
        let mut n = 0;
        assert!(footprint(10.5, 10.5, 2, 40, 30, |_, _, _| n += 1));
        assert_eq!(n, 13);
        let mut m = 0;
        footprint(10.5, 10.5, 0, 40, 30, |_, _, _| m += 1);
        assert_eq!(m, 1);
        assert!(!footprint(-0.1, 3.0, 2, 40, 30, |_, _, _| {}));
    }
}
#[cfg(test)]
mod plane_tests {
    use super::*;

    /// Points of a plane tilted 60 degrees away from the view (slope
    /// tan 60 = 1.73, under the bound of 2), dozens per pixel: the
    /// visibility pass's tangent planes agree with the points,
    /// so no point of the (only) surface is hidden and every pixel the
    /// plane covers gets its normal.
    #[test]
    fn a_tilted_plane_hides_none_of_its_points() {
        let c = Camera::look_at(
            [0.0, -4.0, 0.0],
            [0.0; 3],
            [0.0, 0.0, 1.0],
            0.6,
            40,
            30,
            0.1,
            100.0,
        )
        .unwrap();
        let (s, co) = (60f64.to_radians().sin(), 60f64.to_radians().cos());
        let normal = [0.0, -co as f32, s as f32];
        let mut rng = crate::synth::SplitMix64::new(3);
        let n = 20000;
        let mut b = PointBatch::default();
        for _ in 0..n {
            let (a, t) = (2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0);
            b.positions.push([a, t * s, t * co]);
            b.normals.push(normal);
            b.normal_source.push(NormalSource::Measured);
        }
        let o = SplatOptions::for_camera(&c);
        let mut d = DepthPass::new(c, Origin::default(), o).unwrap();
        d.add(&b);
        let mut p = d.into_normal_pass();
        p.add(&b);
        let (img, stats) = p.finish();
        assert_eq!(stats.hidden, 0, "{stats:?}");
        assert!(img.covered() > 100);
    }
}
