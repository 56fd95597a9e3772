//! The bake, streamed: scan files + low-resolution mesh -> the mesh in tile
//! order, its tile pages, and a report.
//!
//! Phases: (1) the triangles are put in Morton order of their centroids
//! (pages then cover regions, and the splats of one region touch one stretch
//! of memory) and each triangle's indices are rotated, keeping its
//! orientation, so that its longest edge is the tile's diagonal (the two
//! legs, the tile's axes, are then the shortest: the least stretched
//! texels). (2) The [`Layout`]; the build stops here if the tiles exceed the
//! memory budget. (3) The [`Locator`]. (4) Pass 2: every original point
//! located and splatted (`pass2`, [`Tiles::apply`]). (5) Each page filled and encoded.
//! (6) The seams measured: the angle between the normals the two tiles of
//! every shared edge give at four points along it.
//!
//! Memory: the pipeline's bound (see [`crate::pipeline`]), the tiles
//! ([`super::layout::ACCUMULATOR_BYTES`] = 20 bytes per texel: 16 while
//! accumulating, 4 for the encoded pages kept for the writer), the locator
//! (see [`super::locate`]), the routing buckets ([`super::route`]: 16
//! bytes x 16384 points per 256 triangles or more, 128 to 384 MiB: see
//! `pass2::router_bytes`), the spans being routed (`16` bytes a point, `36`
//! while sorted, within the pipeline's window), and the splats of the
//! buckets in flight (`24` bytes per point and seam target): nothing grows
//! with the number of points. Threads: the locator is built on the
//! caller's thread while the pool writes the tiles' pages; pass 2's
//! threads are those of `pass2` (the pipeline's parse and routing on the
//! rayon pool, the buckets on the caller's thread, the located buckets on
//! the pool); the fill and the stitching run on the pool.

use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::format::{self, TilePage};
use crate::pipeline::pass::Inputs;
use crate::pipeline::Progress;
use crate::scan::{Rejects, ScanSource};
use crate::simplify::Mesh;

use super::layout::{Layout, Resolution};
use super::locate::Locator;
use super::pass2::{self, bucket_triangles, router_bytes, BUCKET_POINTS, PASS2_CHUNK_BYTES};
use super::route::{self, Buckets, Routes};
use super::tiles::{Channel, FillStats, Tiles};

/// Every parameter of a bake; all are recorded in the asset's metadata.
#[derive(Debug, Clone)]
pub struct Params {
    pub resolution: Resolution,
    /// Bytes the tiles may take while baking (see [`Layout::bytes`]).
    pub memory_budget: u64,
    /// A point farther than this from every triangle (in cells of the mesh)
    /// is not splatted.
    pub max_distance_cells: f64,
    /// Texels per page at most (a page holds at least one tile).
    pub page_texels: u64,
    pub pipeline: crate::pipeline::Config,
    /// Splat normals or heights; `None`: normals when every input declares
    /// them.
    pub channel: Option<Channel>,
    /// Average the texels along shared edges with the neighbouring tile
    /// ([`Tiles::stitch`]).
    pub stitch: bool,
}

impl Params {
    pub fn new(resolution: Resolution) -> Params {
        Params {
            resolution,
            memory_budget: 2 << 30,
            max_distance_cells: 1.0,
            page_texels: 1 << 18,
            pipeline: crate::pipeline::Config {
                chunk_bytes: PASS2_CHUNK_BYTES,
                ..crate::pipeline::Config::default()
            },
            channel: None,
            stitch: true,
        }
    }
}

/// What pass 2 saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SplatStats {
    pub points: u64,
    /// Points splatted into their triangle's tile.
    pub splatted: u64,
    /// Extra splats into neighbouring tiles near shared edges.
    pub seam_splats: u64,
    /// Points with no triangle within the maximum distance.
    pub too_far: u64,
    /// Points near triangles none of which faces their way.
    pub facing_away: u64,
    /// Points skipped for lack of a normal while splatting normals.
    pub without_normal: u64,
}

impl SplatStats {
    pub(super) fn add(mut self, o: SplatStats) -> SplatStats {
        self.points += o.points;
        self.splatted += o.splatted;
        self.seam_splats += o.seam_splats;
        self.too_far += o.too_far;
        self.facing_away += o.facing_away;
        self.without_normal += o.without_normal;
        self
    }
}

/// Agreement of the two tiles along shared edges. The baseline is what the
/// same measure gives inside one tile: the angle between the normal at the
/// edge point and the normal one texel inwards. Bilinear lookups clamp to
/// texel centres, so the two sides of an edge read texels about one texel
/// apart; a seam is invisible when its angles are no larger than that.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SeamStats {
    pub edges: u64,
    pub mean_deg: f64,
    pub p95_deg: f64,
    pub max_deg: f64,
    pub baseline_mean_deg: f64,
    pub baseline_p95_deg: f64,
}

/// Seconds of each phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BakeTimings {
    pub layout_s: f64,
    /// The locator's build, with the tiles' accumulators allocated and
    /// first written beside it.
    pub locator_s: f64,
    /// Streaming every point to its tiles (the accumulators are ready).
    pub pass2_s: f64,
    pub pass2_mpoints_per_s: f64,
    /// CPU seconds of the whole process during pass 2 (every thread), when
    /// the platform reports them.
    pub pass2_cpu_s: Option<f64>,
    pub fill_s: f64,
    pub seams_s: f64,
}

/// Everything the bake measured.
#[derive(Debug, Clone, Serialize)]
pub struct BakeReport {
    pub channel: Channel,
    /// The texel size the tiles were sized for (`None` for a fixed R).
    pub texel_size: Option<f64>,
    pub tiles: u64,
    pub pages: u64,
    /// Tile edge lengths: least, most, and texel-weighted mean.
    pub res_min: u16,
    pub res_max: u16,
    pub texels: u64,
    pub tile_bytes: u64,
    pub locator_bytes: u64,
    pub locator_mean_list: f64,
    pub splat: SplatStats,
    /// Rows the readers dropped (not counted in `splat.points`), and the
    /// points whose normal was zero or not finite (kept without one).
    pub rejects: Rejects,
    /// Where the first dropped row is (`FILE: line L` or `FILE: byte B`).
    pub first_reject: Option<String>,
    pub fill: FillStats,
    /// Texels averaged with the neighbouring tile along shared edges.
    pub stitched_texels: u64,
    pub seams: SeamStats,
    pub timings: BakeTimings,
}

/// The output of [`bake`].
#[derive(Debug, Clone)]
pub struct Baked {
    /// The mesh in tile order (triangles reordered and rotated).
    pub mesh: Mesh,
    pub tiles: Vec<format::TileAddress>,
    pub pages: Vec<TilePage>,
    pub report: BakeReport,
}

impl Baked {
    /// The mesh as the container stores it, with its tile addresses.
    pub fn asset_mesh(&self) -> format::Mesh {
        self.mesh.to_asset(self.tiles.clone())
    }
}

/// Bakes the tiles of `mesh` from the points of `inputs` (see the module
/// documentation).
pub fn bake(
    inputs: &Inputs,
    mesh: &Mesh,
    params: &Params,
    progress: &dyn Progress,
) -> Result<Baked> {
    // Once here, so that the passes index the mesh's arrays directly: a
    // broken mesh is an error, never zeros read in its place.
    mesh.check()?;
    let mut timings = BakeTimings::default();
    let t = Instant::now();
    let (mesh, order) = tile_order(mesh);
    let legs = legs(&mesh);
    let rule = match params.resolution {
        Resolution::Auto(points) => {
            let area: f64 = legs_area(&mesh);
            let t = super::layout::auto_texel(&legs, area, points, params.memory_budget)
                .ok_or_else(|| {
                    Error::Invalid(format!(
                        "not even 1 x 1 normal-map tiles for {} triangles fit the memory budget \
                         of {} bytes: use a coarser mesh or raise --memory-budget",
                        mesh.triangles.len(),
                        params.memory_budget
                    ))
                })?;
            Resolution::TexelSize(t)
        }
        r => r,
    };
    let layout = Layout::new(&legs, rule, params.page_texels)?;
    layout.check_budget(&legs, rule, params.memory_budget)?;
    let texel_size = match rule {
        Resolution::TexelSize(t) => Some(t),
        _ => None,
    };
    timings.layout_s = t.elapsed().as_secs_f64();

    let sources = inputs.open()?;
    let channel = params.channel.unwrap_or_else(|| channel_of(&sources));

    // The locator is built on one thread; meanwhile the others write every
    // page of the tiles once (see `Tiles::new`), which on a fresh process
    // costs as much again, then the routing buckets' (`Buckets::touch`).
    let t = Instant::now();
    let cell = mesh.cell as f32;
    let max_dist = (params.max_distance_cells * mesh.cell) as f32;
    let res = layout.res.clone();
    let routes = Routes::new(
        order.lo,
        order.scale,
        &order.keys,
        bucket_triangles(mesh.triangles.len(), router_bytes(layout.bytes())),
    );
    // A quarter more than the points a bucket holds on average, from the
    // declared counts (none when a count is unknown, as for text scans),
    // so that their pages are written beside the locator too: buckets
    // differ, and with less than the mean the pages of the fuller ones
    // were first written while the points were appended, in pass 2's
    // time (docs/bake.md, "Figures behind the constants"). At most the capacity, within the buckets' bound (see
    // `router_bytes`).
    let declared: Option<u64> = sources.iter().map(|s| s.info().declared_points).sum();
    let expect = declared.map_or(0, |n| {
        let per = n.div_ceil(routes.buckets().max(1) as u64);
        usize::try_from(per + per / 4).unwrap_or(usize::MAX)
    });
    let mut buckets = Buckets::reserved(routes.buckets(), BUCKET_POINTS);
    let (locator, tiles) = rayon::join(
        || Locator::new(&mesh.positions, &mesh.triangles, &res, cell, max_dist),
        || {
            let tiles = Tiles::new(layout, channel);
            buckets.touch(expect);
            tiles
        },
    );
    let (locator, mut tiles) = (locator?, tiles);
    drop(res);
    timings.locator_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let cpu = crate::pipeline::memory::process_cpu_seconds();
    let plan = pass2::Plan {
        locator: &locator,
        routes: &routes,
        channel,
        origin: mesh.origin,
        triangles: mesh.triangles.len(),
    };
    let (stats, rejects, first_reject) = pass2::run(
        &plan,
        &sources,
        &params.pipeline,
        progress,
        buckets,
        &mut tiles,
    )?;
    drop(sources);
    // Whatever the buffers left in the heaps, given back before the fill's
    // peak: buffers allocated on the pool threads stay resident in their
    // malloc arenas otherwise (docs/bake.md, "Figures behind the constants").
    crate::pipeline::memory::release_free_heap();
    timings.pass2_s = t.elapsed().as_secs_f64();
    timings.pass2_cpu_s = cpu
        .zip(crate::pipeline::memory::process_cpu_seconds())
        .map(|(a, b)| b - a);
    timings.pass2_mpoints_per_s = stats.points as f64 / 1e6 / timings.pass2_s.max(1e-9);
    if stats.points == 0 {
        return Err(Error::Invalid(format!(
            "{}: no points to bake",
            inputs.names()
        )));
    }
    if stats.splatted == 0 && stats.without_normal == stats.points {
        return Err(Error::Invalid(format!(
            "{}: none of the {} points has a usable normal (the scans declare normals, but \
             each is zero or not finite): bake heights instead with --heights",
            inputs.names(),
            stats.points
        )));
    }
    if stats.splatted == 0 {
        return Err(Error::Invalid(format!(
            "{}: no point lies within the bake's reach of the mesh ({} units, --max-distance \
             {} cells) on a triangle facing its way (of {} points, {} too far, {} facing \
             away, {} without a normal): is the mesh made from these scans, in the same \
             units and coordinates?",
            inputs.names(),
            max_dist,
            params.max_distance_cells,
            stats.points,
            stats.too_far,
            stats.facing_away,
            stats.without_normal
        )));
    }
    let (locator_bytes, locator_mean_list) = (locator.bytes() as u64, locator.mean_list());
    drop(locator);

    let t = Instant::now();
    let frames: Vec<[Vec3; 3]> = (0..mesh.triangles.len()).map(|t| frame(&mesh, t)).collect();
    let vertex_normal = |t: u32, u: f32, v: f32| interpolated_normal(&mesh, t as usize, u, v);
    // `t` is a triangle of this mesh (the tiles' own): one frame each.
    let frame_of = |t: u32| frames[t as usize];
    let fill = tiles.fill(&vertex_normal, &frame_of);
    let stitched = if params.stitch {
        tiles.stitch(&mesh.positions, &mesh.triangles, &frames)
    } else {
        0
    };
    let pages: Vec<TilePage> = tiles
        .layout
        .pages
        .iter()
        .map(|spec| TilePage {
            page: spec.id,
            resolution: spec.resolution,
            texels: tiles.encode_page(&spec.triangles),
        })
        .collect();
    timings.fill_s = t.elapsed().as_secs_f64();
    let layout = &tiles.layout;
    let addresses = layout.addresses.clone();
    let res_min = layout.res.iter().copied().min().unwrap_or(0);
    let res_max = layout.res.iter().copied().max().unwrap_or(0);
    let (texels, tile_bytes, npages) = (layout.texels(), layout.bytes(), layout.pages.len());
    drop(tiles);

    let t = Instant::now();
    let asset_mesh = format::Mesh {
        positions: mesh.positions.clone(),
        normals: mesh.normals.clone(),
        colours: None,
        triangles: mesh.triangles.clone(),
        tiles: addresses.clone(),
    };
    let seams = seam_stats(&asset_mesh, &pages);
    timings.seams_s = t.elapsed().as_secs_f64();

    let report = BakeReport {
        channel,
        texel_size,
        tiles: mesh.triangles.len() as u64,
        pages: npages as u64,
        res_min,
        res_max,
        texels,
        tile_bytes,
        locator_bytes,
        locator_mean_list,
        splat: stats,
        rejects,
        first_reject,
        fill,
        stitched_texels: stitched,
        seams,
        timings,
    };
    Ok(Baked {
        mesh,
        tiles: addresses,
        pages,
        report,
    })
}

/// Normals when every input (and every member of a set) declares them.
fn channel_of(sources: &[Box<dyn ScanSource>]) -> Channel {
    let all = sources.iter().all(|s| {
        let i = s.info();
        if i.members.is_empty() {
            i.has_normals
        } else {
            i.members.iter().all(|m| m.has_normals)
        }
    });
    if all {
        Channel::Normal
    } else {
        Channel::Height
    }
}

/// The triangles' Morton order: the grid the keys are on and each sorted
/// triangle's key (see [`route::morton_key`]).
#[derive(Debug, Clone)]
pub struct TileOrder {
    pub lo: Vec3,
    pub scale: f32,
    pub keys: Vec<u64>,
}

/// `mesh` with its triangles in Morton order of their centroids, each
/// rotated so that its longest edge runs from its second vertex to its
/// third (the tile's diagonal).
/// `mesh` passed [`Mesh::check`]: its indices are in bounds.
pub fn tile_order(mesh: &Mesh) -> (Mesh, TileOrder) {
    debug_assert!(mesh.check().is_ok());
    let pos = |i: u32| Vec3::from(mesh.positions[i as usize]);
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in &mesh.positions {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    if !lo.is_finite() {
        lo = Vec3::ZERO;
        hi = Vec3::ONE;
    }
    let scale = ((1u32 << 21) - 1) as f32 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let mut keyed: Vec<(u64, [u32; 3])> = mesh
        .triangles
        .iter()
        .map(|&t| {
            let c = (pos(t[0]) + pos(t[1]) + pos(t[2])) / 3.0;
            let key = route::morton_key(c, lo, scale);
            let e = [
                (pos(t[2]) - pos(t[1])).length_squared(),
                (pos(t[0]) - pos(t[2])).length_squared(),
                (pos(t[1]) - pos(t[0])).length_squared(),
            ];
            // Edge k is opposite vertex k; the longest edge's opposite
            // vertex becomes the first.
            let k = (0..3).fold(0, |b, i| if e[i] > e[b] { i } else { b });
            (key, [t[k], t[(k + 1) % 3], t[(k + 2) % 3]])
        })
        .collect();
    keyed.sort_by_key(|&(k, _)| k);
    let order = TileOrder {
        lo,
        scale,
        keys: keyed.iter().map(|&(k, _)| k).collect(),
    };
    let mesh = Mesh {
        triangles: keyed.into_iter().map(|(_, t)| t).collect(),
        ..mesh.clone()
    };
    (mesh, order)
}

/// Per triangle, the lengths of its legs `p1 - p0` and `p2 - p0`.
fn legs(mesh: &Mesh) -> Vec<[f32; 2]> {
    (0..mesh.triangles.len())
        .map(|t| {
            let [e1, e2, _] = frame(mesh, t);
            [e1.length(), e2.length()]
        })
        .collect()
}

/// [`frame`] of an asset's triangle.
fn frame_of_asset(mesh: &format::Mesh, t: usize) -> [Vec3; 3] {
    let Some(tri) = mesh.triangles.get(t) else {
        return [Vec3::ZERO; 3];
    };
    let p = tri.map(|i| Vec3::from(mesh.positions.get(i as usize).copied().unwrap_or_default()));
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    [e1, e2, e1.cross(e2).normalize_or_zero()]
}

/// The mesh's surface area.
fn legs_area(mesh: &Mesh) -> f64 {
    (0..mesh.triangles.len())
        .map(|t| {
            let [e1, e2, _] = frame(mesh, t);
            0.5 * f64::from(e1.cross(e2).length())
        })
        .sum()
}

/// Triangle `t`'s legs and unit normal (zero normal when degenerate).
/// `t` is a triangle of `mesh`, which passed [`Mesh::check`].
fn frame(mesh: &Mesh, t: usize) -> [Vec3; 3] {
    let p = mesh.triangles[t].map(|i| Vec3::from(mesh.positions[i as usize]));
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    [e1, e2, e1.cross(e2).normalize_or_zero()]
}

/// The interpolated vertex normal of triangle `t` at `(u, v)`, or its
/// geometric normal where the vertex normals are missing or cancel.
fn interpolated_normal(mesh: &Mesh, t: usize, u: f32, v: f32) -> [f32; 3] {
    let fallback = frame(mesh, t)[2];
    let w = [1.0 - u - v, u, v];
    let mut n = Vec3::ZERO;
    // Checked mesh: one normal per vertex (zero where unknown).
    for (k, &i) in mesh.triangles[t].iter().enumerate() {
        n += w[k] * Vec3::from(mesh.normals[i as usize]);
    }
    let n = n.normalize_or(fallback);
    if n == Vec3::ZERO {
        [0.0, 0.0, 1.0]
    } else {
        n.into()
    }
}

/// The angle between the two tiles' normals at four points along every
/// edge shared by exactly two triangles.
pub fn seam_stats(mesh: &format::Mesh, pages: &[TilePage]) -> SeamStats {
    use rayon::prelude::*;
    let sampler = crate::format::tiles::sample::TileSampler::new(mesh, pages);
    let adj = super::tiles::adjacency(&mesh.triangles);
    let frames: Vec<[Vec3; 3]> = (0..mesh.triangles.len())
        .map(|t| frame_of_asset(mesh, t))
        .collect();
    // Each smooth shared edge once (from its lower-numbered triangle), as
    // the stitch sees it; creases are features, not seams.
    // (first vertex of the edge, (triangle, corner) on each side).
    type Side = (u32, usize);
    let mut edges: Vec<(u32, Side, Side)> = Vec::new();
    for (t1, n) in adj.iter().enumerate() {
        for (k1, &t2) in n.iter().enumerate() {
            if t2 == u32::MAX || (t2 as usize) < t1 {
                continue;
            }
            let (Some(f1), Some(f2)) = (frames.get(t1), frames.get(t2 as usize)) else {
                continue;
            };
            if !super::tiles::smooth(f1, f2) {
                continue;
            }
            let a = mesh.triangles[t1][k1];
            let Some(k2) = adj[t2 as usize].iter().position(|&x| x == t1 as u32) else {
                continue;
            };
            edges.push((a, (t1 as u32, k1), (t2, k2)));
        }
    }
    // Tile coordinates of a triangle's corners, by index position.
    const CORNER: [[f32; 2]; 3] = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    let angle = |a: [f32; 3], b: [f32; 3]| {
        f64::from(Vec3::from(a).dot(Vec3::from(b)).clamp(-1.0, 1.0).acos()).to_degrees()
    };
    // Per edge, the angle across it and the one-texel baseline at each of
    // its four points, on the rayon pool (each is a pure function of the
    // edge; the statistics below sort them, so they do not depend on the
    // order of the work).
    type Four = [Option<f64>; 4];
    let per_edge: Vec<(Four, Four)> = edges
        .par_iter()
        .map(|&(a, (t1, k1), (t2, k2))| {
            let (mut across, mut beside) = ([None; 4], [None; 4]);
            // The edge runs from corner k to corner k+1 of each triangle; make
            // both parameterisations start at vertex `a`.
            let ends = |t: u32, k: usize| {
                let tri = mesh.triangles[t as usize];
                let (c0, c1) = (CORNER[k], CORNER[(k + 1) % 3]);
                if tri[k] == a {
                    (c0, c1)
                } else {
                    (c1, c0)
                }
            };
            let (e1, e2) = (ends(t1, k1), ends(t2, k2));
            for (i, s) in [0.125f32, 0.375, 0.625, 0.875].into_iter().enumerate() {
                let at = |e: ([f32; 2], [f32; 2])| {
                    [
                        e.0[0] + s * (e.1[0] - e.0[0]),
                        e.0[1] + s * (e.1[1] - e.0[1]),
                    ]
                };
                let (p1, p2) = (at(e1), at(e2));
                let (Some(n1), Some(n2)) = (
                    sampler.normal(t1 as usize, p1[0], p1[1]),
                    sampler.normal(t2 as usize, p2[0], p2[1]),
                ) else {
                    continue;
                };
                across[i] = Some(angle(n1, n2));
                // One texel towards the corner opposite the edge.
                let opposite = CORNER[(k1 + 2) % 3];
                let r = f32::from(sampler.resolution(t1 as usize).unwrap_or(1));
                let dir =
                    Vec3::new(opposite[0] - p1[0], opposite[1] - p1[1], 0.0).normalize_or_zero();
                let q = [p1[0] + dir.x / r, p1[1] + dir.y / r];
                if let Some(m) = sampler.normal(t1 as usize, q[0], q[1]) {
                    beside[i] = Some(angle(n1, m));
                }
            }
            (across, beside)
        })
        .collect();
    let angles_of = |side: fn(&(Four, Four)) -> &Four| -> Vec<f64> {
        let mut v: Vec<f64> = per_edge
            .iter()
            .flat_map(|e| side(e).iter().flatten().copied())
            .collect();
        // `total_cmp` is a total order in which equal means bit-identical:
        // the sorted list, and so every sum over it, is the same whatever
        // the sort.
        v.par_sort_unstable_by(f64::total_cmp);
        v
    };
    let angles = angles_of(|e| &e.0);
    let inner = angles_of(|e| &e.1);
    if angles.is_empty() {
        return SeamStats::default();
    }
    let edges = (angles.len() / 4) as u64;
    let mean = angles.iter().sum::<f64>() / angles.len() as f64;
    let p95 = angles[((angles.len() - 1) as f64 * 0.95).round() as usize];
    let inner_mean = inner.iter().sum::<f64>() / inner.len().max(1) as f64;
    let q95 = |v: &[f64]| {
        v.get(((v.len().max(1) - 1) as f64 * 0.95).round() as usize)
            .copied()
    };
    SeamStats {
        edges,
        mean_deg: mean,
        p95_deg: p95,
        max_deg: angles.last().copied().unwrap_or(0.0),
        baseline_mean_deg: inner_mean,
        baseline_p95_deg: q95(&inner).unwrap_or(0.0),
    }
}

/// A [`Locator`] over an asset's mesh, as the bake built it: cells of
/// `cell`, points within `max_distance_cells` cells; each triangle's seam
/// margin from its tile's resolution in `pages`.
pub fn locator_for(
    mesh: &format::Mesh,
    pages: &[TilePage],
    cell: f64,
    max_distance_cells: f64,
) -> Result<Locator> {
    let res_of: std::collections::HashMap<u32, u16> =
        pages.iter().map(|p| (p.page, p.resolution)).collect();
    let res: Vec<u16> = mesh
        .tiles
        .iter()
        .map(|a| res_of.get(&a.page).copied().unwrap_or(1))
        .collect();
    Locator::new(
        &mesh.positions,
        &mesh.triangles,
        &res,
        cell as f32,
        (cell * max_distance_cells) as f32,
    )
}
