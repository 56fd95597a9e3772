//! The view planner of `ivga appearance`: the asset's bounds, mesh and
//! texel size, and one streamed pass over the scans -> the cameras the
//! appearance check renders: the full view (the whole object framed, as
//! before issue #24) and `K` close-ups at which one tile texel covers about
//! one pixel, on the densest well-separated regions of the scans.
//!
//! Input: the asset's local bounds, its [`Mesh`], a texel size (META's,
//! through [`meta_texel_size`], or the loaded tiles', [`tile_texel_size`]),
//! the scans as [`ScanSource`]s streamed once ([`density`]), and
//! [`PlanOptions`]. Output: a [`Plan`]: the [`PlannedView`]s and a
//! [`PlanReport`] of how they were chosen. Memory: the [`DensityGrid`],
//! `6 x 56` bytes per cell and at most [`MAX_CELLS`] cells (11 MiB), plus
//! the pipeline's window; then one `20 x CHECK_EDGE^2`-byte check image per
//! candidate tried; nothing grows with the number of points. Threads: the
//! density pass bins points on the pipeline's consumer thread (parsing on
//! the rayon pool); the planning runs on the calling thread.
//!
//! How the close-ups are chosen: a close-up image `w x h` at one texel per
//! pixel covers a footprint of `s = min(w, h) x texel` on the surface, and
//! its camera stands `d = texel x focal` from it (`focal` in pixels, so a
//! texel at depth `d` spans `texel x focal / d = 1` pixel). The density
//! pass counts the points with a normal in a voxel grid of edge `s / 2`
//! over the bounds (coarser when that would exceed [`MAX_CELLS`]), and in
//! each voxel apart by the normal's dominant axis (`+x, -x, ... -z`), so a
//! thin part seen from both sides gives two regions with coherent normals
//! rather than one whose normals cancel. More points in a voxel means more
//! scanned surface there: folds and relief, where the scanner saw most,
//! are where users zoom. Candidates are taken densest first; one closer
//! than `s` to a region already chosen is skipped (its close-up would show
//! the same surface), and one the camera would not see is skipped too:
//! the camera looks against the region's mean normal at its centroid, and
//! a `CHECK_EDGE`-pixel rendering of the mesh must show, over the central
//! pixels (within a quarter of the short side, the region's voxel),
//! triangles facing the camera (the mesh's triangles are counter-clockwise
//! seen from outside) within `s / 2` of the region's depth: not the inside
//! of the object, not its back, not an occluding part. The camera is then
//! moved along its axis so that the surface under the centre pixel, not
//! the centroid (inside a curved patch), lies at `d`.

use glam::Vec3;
use serde::Serialize;

use super::camera::{default_up, unit, Camera};
use super::raster::{rasterize, Fragments};
use super::splat::{each_batch, for_each_with_normal};
use crate::error::{Error, Result};
use crate::format::tiles::sample::TileSampler;
use crate::format::{Mesh, Metadata, TileAddress};
use crate::pipeline::pass::Pass;
use crate::pipeline::Config;
use crate::pipeline::Progress;
use crate::scan::{Origin, PointBatch, ScanSource};

/// Close-ups planned unless told otherwise.
pub const DEFAULT_CLOSEUPS: usize = 4;

/// The most cells of the density grid: `6 x 56 x 2^15` bytes = 11 MiB.
pub const MAX_CELLS: usize = 1 << 15;

/// Edge in pixels of the image a candidate close-up is checked on: enough
/// pixels over its centre (about 800) to tell a surface from a gap.
const CHECK_EDGE: u32 = 64;

/// The share of the central check pixels that must see the region.
pub const MIN_SEEN: f64 = 0.75;

/// Candidates tried before the planner settles for fewer close-ups.
const MAX_CANDIDATES: usize = 64;

/// Near plane of a close-up, as a fraction of its distance: whatever is
/// nearer than that (a part of the object right in front of the eye) is
/// clipped from both images alike.
const NEAR_FRACTION: f32 = 0.25;

/// Fixed-point scales of the density sums, so that they are exact and the
/// plan does not depend on the order of the points: normals in 2^-20 (as
/// the splatter's), positions in 2^-20 of a cell within their cell.
const FIXED: f64 = (1u64 << 20) as f64;

/// Which views to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ViewSet {
    /// The full view and the close-ups.
    #[default]
    All,
    /// The full view only (the appearance check before issue #24).
    Full,
    /// The close-ups only.
    Closeups,
}

impl ViewSet {
    pub fn has_full(self) -> bool {
        self != ViewSet::Closeups
    }
    pub fn has_closeups(self) -> bool {
        self != ViewSet::Full
    }
}

/// What a view shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ViewKind {
    Full,
    Closeup,
}

/// Where a texel size comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TexelSource {
    /// META `params.bake.report.texel_size`: what the bake sized tiles for.
    Meta,
    /// The median texel of the loaded tiles ([`tile_texel_size`]).
    Tiles,
}

/// The views' shared settings.
#[derive(Debug, Clone)]
pub struct PlanOptions {
    pub width: u32,
    pub height: u32,
    /// Vertical field of view, radians, of every view.
    pub fov_y: f32,
    /// Direction from the camera towards the object of the full view.
    pub view_dir: [f32; 3],
    /// Image up of the full view; `None` picks [`default_up`]. Close-ups
    /// take [`default_up`] of their own direction.
    pub up: Option<[f32; 3]>,
    pub views: ViewSet,
    /// How many close-ups to look for.
    pub closeups: usize,
}

/// The surface a close-up looks at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Region {
    /// Centroid of the region's points, local frame.
    pub centroid: [f32; 3],
    /// Their mean normal, unit: the camera looks against it.
    pub normal: [f32; 3],
    /// `|sum of normals| / points`: 1 when they all agree.
    pub coherence: f64,
    pub points: u64,
    /// The voxel `[i, j, k]` of the density grid.
    pub cell: [u32; 3],
    /// Share of the central check pixels that see the region (at least
    /// [`MIN_SEEN`]).
    pub seen: f64,
}

/// One camera of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedView {
    /// `full`, or `closeup-N` (densest first).
    pub name: String,
    pub kind: ViewKind,
    pub camera: Camera,
    pub region: Option<Region>,
}

/// How the views were chosen.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlanReport {
    pub texel_size: Option<f64>,
    pub texel_source: Option<TexelSource>,
    /// Footprint `s` of a close-up and the camera's distance `d`.
    pub closeup_footprint: Option<f32>,
    pub closeup_distance: Option<f32>,
    /// The density grid: cells per axis and cell edge.
    pub grid_dims: [u32; 3],
    pub grid_cell: f32,
    /// Points binned, points without a normal, points outside the bounds.
    pub points: u64,
    pub without_normals: u64,
    pub outside: u64,
    pub closeups_wanted: usize,
    pub closeups_found: usize,
    /// Candidates looked at, those too close to a chosen region, and
    /// those the camera would not see.
    pub candidates_tried: usize,
    pub too_close: usize,
    pub not_seen: usize,
    /// Why there are fewer close-ups than wanted, when there are.
    pub note: Option<String>,
}

/// The views and how they were chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub views: Vec<PlannedView>,
    pub report: PlanReport,
}

/// The texel size the asset's tiles were sized for, META
/// `params.bake.report.texel_size`; `None` for a fixed tile resolution or
/// an asset without a bake. META params are untyped JSON here; this one
/// function reads them, so that typed params can replace it alone.
pub fn meta_texel_size(meta: &Metadata) -> Option<f64> {
    meta.params
        .pointer("/bake/report/texel_size")
        .and_then(serde_json::Value::as_f64)
        .filter(|t| *t > 0.0 && t.is_finite())
}

/// The world size of a texel of triangle `tri`'s tile: the longer leg
/// over the tile's edge `R` (tile space, format spec section 7.3, puts
/// the legs `p0 p1` and `p0 p2` along the tile's axes, `R` texels each).
pub fn triangle_texel(mesh: &Mesh, sampler: &TileSampler, tri: usize) -> Option<f64> {
    if mesh.tiles.get(tri).is_none_or(|a| *a == TileAddress::NONE) {
        return None;
    }
    let r = sampler.resolution(tri)?;
    let t = mesh.triangles.get(tri)?;
    let p = |k: usize| mesh.positions.get(t[k] as usize).map(|&v| Vec3::from(v));
    let (a, b, c) = (p(0)?, p(1)?, p(2)?);
    let leg = (b - a).length().max((c - a).length());
    (r > 0).then(|| f64::from(leg) / f64::from(r))
}

/// The median texel size over the triangles with a loaded tile.
pub fn tile_texel_size(mesh: &Mesh, sampler: &TileSampler) -> Option<f64> {
    let mut t: Vec<f64> = (0..mesh.triangles.len())
        .filter_map(|i| triangle_texel(mesh, sampler, i))
        .filter(|t| *t > 0.0 && t.is_finite())
        .collect();
    median(&mut t)
}

/// The median texel size in pixels over the covered pixels of
/// `fragments`: a texel of `texel(tri)` world units at view depth `z` spans
/// `texel x focal / z` pixels on a surface facing the camera (1: one texel
/// per pixel). `None` when no covered pixel has a texel.
pub fn pixels_per_texel(
    fragments: &Fragments,
    camera: &Camera,
    texel: impl Fn(usize) -> Option<f64>,
) -> Option<f64> {
    let f = f64::from(camera.focal());
    let mut v: Vec<f64> = fragments
        .pixels
        .iter()
        .flatten()
        .filter_map(|p| Some(texel(p.tri as usize)? * f / f64::from(p.depth)))
        .filter(|v| v.is_finite())
        .collect();
    median(&mut v)
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = (v.len() - 1) / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// One orientation bin of a cell: exact fixed-point sums.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Bin {
    count: u64,
    /// Positions within the cell, `2^-20` of its edge.
    position: [i64; 3],
    normal: [i64; 3],
}

/// Points with a normal per voxel and dominant normal axis, over the
/// asset's bounds (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct DensityGrid {
    min: [f32; 3],
    cell: f32,
    dims: [u32; 3],
    bins: Vec<Bin>,
    pub points: u64,
    pub without_normals: u64,
    pub outside: u64,
}

impl DensityGrid {
    /// A grid of cells of edge `cell` (grown until at most [`MAX_CELLS`])
    /// over `[min, max]`, local frame.
    pub fn new(min: [f32; 3], max: [f32; 3], cell: f32) -> Result<Self> {
        if (0..3).any(|k| !(min[k].is_finite() && max[k].is_finite() && min[k] <= max[k]))
            || !(cell > 0.0 && cell.is_finite())
        {
            return Err(Error::Invalid(format!(
                "view planner: bounds {min:?} .. {max:?} or cell {cell} are empty or not finite"
            )));
        }
        let mut cell = cell;
        let dims = loop {
            let d = [0, 1, 2].map(|k| (((max[k] - min[k]) / cell).ceil() as u32).max(1));
            let n = d.iter().map(|&x| x as usize).product::<usize>();
            if n <= MAX_CELLS {
                break d;
            }
            cell *= 1.01 * (n as f32 / MAX_CELLS as f32).cbrt();
        };
        let n = dims.iter().map(|&x| x as usize).product::<usize>();
        Ok(DensityGrid {
            min,
            cell,
            dims,
            bins: vec![Bin::default(); 6 * n],
            points: 0,
            without_normals: 0,
            outside: 0,
        })
    }

    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }
    pub fn cell(&self) -> f32 {
        self.cell
    }

    /// Bins the batch's points that have a normal.
    pub fn add(&mut self, batch: &PointBatch, origin: &Origin) {
        let (_, without) = for_each_with_normal(origin, batch, |local, n| self.bin(local, n));
        self.without_normals += without;
    }

    /// Bins one point (origin-local position, unit normal).
    fn bin(&mut self, local: [f32; 3], n: [f32; 3]) {
        let mut cell = [0u32; 3];
        let mut frac = [0f64; 3];
        let mut inside = true;
        for k in 0..3 {
            let q = f64::from(local[k] - self.min[k]) / f64::from(self.cell);
            // A point on the upper bound belongs to the last cell.
            if !(q >= 0.0 && q <= f64::from(self.dims[k])) {
                inside = false;
                break;
            }
            cell[k] = (q as u32).min(self.dims[k] - 1);
            frac[k] = q - f64::from(cell[k]);
        }
        if !inside {
            self.outside += 1;
            return;
        }
        let axis = (0..3)
            .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
            .unwrap_or(0);
        let orientation = 2 * axis + usize::from(n[axis] < 0.0);
        let i = self.index(cell) * 6 + orientation;
        if let Some(bin) = self.bins.get_mut(i) {
            bin.count += 1;
            for k in 0..3 {
                bin.position[k] += (frac[k] * FIXED).round() as i64;
                bin.normal[k] += (f64::from(n[k]) * FIXED).round() as i64;
            }
            self.points += 1;
        }
    }

    fn index(&self, c: [u32; 3]) -> usize {
        let [nx, ny, _] = self.dims.map(|d| d as usize);
        (c[2] as usize * ny + c[1] as usize) * nx + c[0] as usize
    }

    fn cell_of(&self, index: usize) -> [u32; 3] {
        let [nx, ny, _] = self.dims.map(|d| d as usize);
        [index % nx, index / nx % ny, index / (nx * ny)].map(|x| x as u32)
    }

    /// Non-empty bins, densest first (ties by index, so the order is
    /// fixed): `(region without its check, centroid, unit normal)`.
    fn candidates(&self) -> Vec<Region> {
        let mut order: Vec<usize> = (0..self.bins.len())
            .filter(|&i| self.bins[i].count > 0)
            .collect();
        order.sort_by(|&a, &b| self.bins[b].count.cmp(&self.bins[a].count).then(a.cmp(&b)));
        order
            .into_iter()
            .filter_map(|i| {
                let bin = self.bins[i];
                let cell = self.cell_of(i / 6);
                let k = bin.count as f64;
                let centroid = [0, 1, 2].map(|a| {
                    let within = bin.position[a] as f64 / (FIXED * k);
                    (f64::from(self.min[a]) + (f64::from(cell[a]) + within) * f64::from(self.cell))
                        as f32
                });
                let sum = Vec3::from(bin.normal.map(|x| (x as f64 / FIXED) as f32));
                let normal = unit(sum)?;
                Some(Region {
                    centroid,
                    normal: normal.to_array(),
                    coherence: f64::from(sum.length()) / k,
                    points: bin.count,
                    cell,
                    seen: 0.0,
                })
            })
            .collect()
    }
}

/// The density pass: every point of `sources` with a normal, binned into
/// a [`DensityGrid`] of cells of edge `cell` over `[min, max]`.
#[allow(clippy::too_many_arguments)]
pub fn density(
    sources: &[&dyn ScanSource],
    min: [f32; 3],
    max: [f32; 3],
    cell: f32,
    origin: Origin,
    cfg: &Config,
    progress: &dyn Progress,
) -> Result<DensityGrid> {
    let mut grid = DensityGrid::new(min, max, cell)?;
    each_batch(sources, cfg, Pass::Density, progress, |b| {
        grid.add(b, &origin)
    })?;
    Ok(grid)
}

/// The footprint `s` and distance `d` of a close-up at one texel per
/// pixel (see the module docs).
pub fn closeup_scale(opts: &PlanOptions, texel: f64) -> (f32, f32) {
    let focal = 0.5 * opts.height as f32 / (0.5 * opts.fov_y).tan();
    let texel = texel as f32;
    (opts.width.min(opts.height) as f32 * texel, texel * focal)
}

/// Plans the views: the full view framing `[min, max]` (local frame) when
/// `opts.views` has it, and up to `opts.closeups` close-ups from `grid`
/// at texel size `texel` when it has those. Without a texel size or a grid
/// the plan has no close-ups, and its report says why.
pub fn plan_views(
    min: [f32; 3],
    max: [f32; 3],
    mesh: &Mesh,
    texel: Option<(f64, TexelSource)>,
    grid: Option<&DensityGrid>,
    opts: &PlanOptions,
) -> Result<Plan> {
    let mut views = Vec::new();
    let mut report = PlanReport {
        texel_size: texel.map(|t| t.0),
        texel_source: texel.map(|t| t.1),
        closeups_wanted: if opts.views.has_closeups() {
            opts.closeups
        } else {
            0
        },
        ..PlanReport::default()
    };
    if opts.views.has_full() {
        let up = opts.up.unwrap_or(default_up(opts.view_dir));
        let camera = Camera::fit_up(
            min,
            max,
            opts.view_dir,
            up,
            opts.fov_y,
            opts.width,
            opts.height,
        )?;
        views.push(PlannedView {
            name: "full".into(),
            kind: ViewKind::Full,
            camera,
            region: None,
        });
    }
    if report.closeups_wanted == 0 {
        return Ok(Plan { views, report });
    }
    let (Some((texel, _)), Some(grid)) = (texel, grid) else {
        report.note = Some(
            "no texel size (META has no bake.report.texel_size and no tile is loaded): \
             no close-up"
                .into(),
        );
        return Ok(Plan { views, report });
    };
    let (footprint, distance) = closeup_scale(opts, texel);
    report.closeup_footprint = Some(footprint);
    report.closeup_distance = Some(distance);
    report.grid_dims = grid.dims;
    report.grid_cell = grid.cell;
    report.points = grid.points;
    report.without_normals = grid.without_normals;
    report.outside = grid.outside;
    let reach = (Vec3::from(max) - Vec3::from(min)).length();
    let mut chosen: Vec<Vec3> = Vec::new();
    for candidate in grid.candidates().into_iter().take(MAX_CANDIDATES) {
        if chosen.len() >= opts.closeups {
            break;
        }
        report.candidates_tried += 1;
        let centroid = Vec3::from(candidate.centroid);
        if chosen.iter().any(|c| c.distance(centroid) < footprint) {
            report.too_close += 1;
            continue;
        }
        let normal = Vec3::from(candidate.normal);
        let Some((camera, seen)) = aim(mesh, centroid, normal, distance, footprint, reach, opts)?
        else {
            report.not_seen += 1;
            continue;
        };
        chosen.push(centroid);
        views.push(PlannedView {
            name: format!("closeup-{}", chosen.len()),
            kind: ViewKind::Closeup,
            camera,
            region: Some(Region { seen, ..candidate }),
        });
    }
    report.closeups_found = chosen.len();
    if chosen.len() < opts.closeups {
        report.note = Some(format!(
            "{} of {} close-ups: {} candidate regions tried, {} too close to a chosen one, {} \
             not seen from outside",
            chosen.len(),
            opts.closeups,
            report.candidates_tried,
            report.too_close,
            report.not_seen
        ));
    }
    Ok(Plan { views, report })
}

/// The close-up camera on `centroid` looking against `normal` from
/// `distance`, moved along its axis onto the surface under its centre,
/// and the share of its central pixels that see the region; `None` when
/// too few do (see the module docs).
fn aim(
    mesh: &Mesh,
    centroid: Vec3,
    normal: Vec3,
    distance: f32,
    footprint: f32,
    reach: f32,
    opts: &PlanOptions,
) -> Result<Option<(Camera, f64)>> {
    let look = |target: Vec3, width: u32, height: u32| {
        let eye = target + normal * distance;
        Camera::look_at(
            eye.to_array(),
            target.to_array(),
            default_up((-normal).to_array()),
            opts.fov_y,
            width,
            height,
            NEAR_FRACTION * distance,
            2.0 * (distance + reach),
        )
    };
    let first = look(centroid, CHECK_EDGE, CHECK_EDGE)?;
    let (seen, centre_depth) = seen(mesh, &first, distance, footprint, opts)?;
    let Some(depth) = centre_depth.filter(|_| seen >= MIN_SEEN) else {
        return Ok(None);
    };
    let target = Vec3::from(first.eye()) - normal * depth;
    let check = look(target, CHECK_EDGE, CHECK_EDGE)?;
    let (seen, _) = self::seen(mesh, &check, distance, footprint, opts)?;
    if seen < MIN_SEEN {
        return Ok(None);
    }
    Ok(Some((look(target, opts.width, opts.height)?, seen)))
}

/// Renders `check` (a square [`CHECK_EDGE`] image with the close-up's
/// field of view) and returns the share of the pixels within a quarter of
/// the close-up's short side of the centre whose nearest triangle faces
/// the eye and lies within `footprint / 2` of `distance`, and the depth at
/// the centre when that pixel is such a one.
fn seen(
    mesh: &Mesh,
    check: &Camera,
    distance: f32,
    footprint: f32,
    opts: &PlanOptions,
) -> Result<(f64, Option<f32>)> {
    let fragments = rasterize(mesh, check)?;
    let edge = CHECK_EDGE as f32;
    // The close-up's short side, in check pixels (same vertical field).
    let radius = 0.25 * opts.width.min(opts.height) as f32 * edge / opts.height as f32;
    let eye = Vec3::from(check.eye());
    let centre = (CHECK_EDGE / 2) as usize;
    let (mut total, mut good) = (0u64, 0u64);
    let mut centre_depth = None;
    for y in 0..CHECK_EDGE as usize {
        for x in 0..CHECK_EDGE as usize {
            let (dx, dy) = (x as f32 + 0.5 - 0.5 * edge, y as f32 + 0.5 - 0.5 * edge);
            if dx * dx + dy * dy > radius * radius {
                continue;
            }
            total += 1;
            let Some(f) = fragments
                .pixels
                .get(y * CHECK_EDGE as usize + x)
                .copied()
                .flatten()
            else {
                continue;
            };
            let Some(t) = mesh.triangles.get(f.tri as usize) else {
                continue;
            };
            let p = |k: usize| {
                mesh.positions
                    .get(t[k] as usize)
                    .map_or(Vec3::ZERO, |&v| Vec3::from(v))
            };
            let n = (p(1) - p(0)).cross(p(2) - p(0));
            let at = Vec3::from(check.unproject(x as f32 + 0.5, y as f32 + 0.5, f.depth));
            let facing = n.dot(eye - at) > 0.0;
            if facing && (f.depth - distance).abs() <= 0.5 * footprint {
                good += 1;
                if (x, y) == (centre, centre) {
                    centre_depth = Some(f.depth);
                }
            }
        }
    }
    Ok((good as f64 / total.max(1) as f64, centre_depth))
}

#[cfg(test)]
mod tests;
