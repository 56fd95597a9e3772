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
//! located and splatted ([`Tiles::apply`]). (5) Each page filled and encoded.
//! (6) The seams measured: the angle between the normals the two tiles of
//! every shared edge give at four points along it.
//!
//! Memory: the pipeline's bound (see [`crate::pipeline`]), the tiles
//! ([`super::layout::ACCUMULATOR_BYTES`] = 20 bytes per texel: 16 while
//! accumulating, 4 for the encoded pages kept for the writer), the locator
//! (see [`super::locate`]), the routing buckets ([`super::route`]: 16
//! bytes x 16384 points per 256 triangles or more, 128 to 384 MiB: see
//! [`router_bytes`]), the spans being routed (`16` bytes a point, `36`
//! while sorted, within the pipeline's window), and the splats of the
//! buckets in flight (`24` bytes per point and seam target): nothing grows
//! with the number of points. Threads: the pipeline parses
//! and routes each span on the rayon pool ([`Routes::route`]); the caller's
//! thread appends the routed spans to the buckets and fans the full ones
//! out to the pool, where each bucket's points are located and splatted
//! straight into that bucket's tiles.

use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::format::{self, TilePage};
use crate::pipeline::pass::{stream_with, Inputs, Pass};
use crate::pipeline::Progress;
use crate::scan::{Batch, Rejects, ScanSource};
use crate::simplify::Mesh;

use super::layout::{Layout, Resolution};
use super::locate::{Locator, Miss, PointGroup, Targets};
use super::route::{self, Buckets, Pending, Routed, Routes};
use super::tiles::{Channel, FillStats, Splat, TileRange, Tiles};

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
    fn add(mut self, o: SplatStats) -> SplatStats {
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
    // differ, and with seven eighths of the mean, the pages of the
    // fuller ones, first written while the points were appended, took
    // 3% of pass 2's samples at 20M (`clear_page_erms`). At most the
    // capacity, within the buckets' bound (see `router_bytes`).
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
    let shards = rayon::current_num_threads().max(1) * 8;
    let bounds = tiles.shard_bounds(shards);
    let shard_of = shard_table(&bounds, mesh.triangles.len());
    let mut stats = SplatStats::default();
    // Kept apart from `stats`, which the bucket tasks return: the routing
    // alone sees the readers' rejections.
    let (mut rejects, mut first_reject) = (Rejects::default(), None);
    let mut full = Vec::new();
    let ready_at = READY_PER_THREAD * rayon::current_num_threads().max(1);
    let (o, need_normal) = (mesh.origin, channel == Channel::Normal);
    let pass2 = Pass2 {
        locator: &locator,
        routes: &routes,
        channel,
        bounds: &bounds,
        shard_of: &shard_of,
    };
    stream_with(
        &sources,
        &params.pipeline,
        Pass::Bake,
        progress,
        |source, span| {
            // Binary records by columns when the layout allows, without
            // the parsed batch (as pass 1 does).
            let fixed = source.fixed_points(span)?;
            let routed = fixed.and_then(|f| routes.route_fixed(&f, o, need_normal));
            let mut routed = match routed {
                Some(r) => r,
                None => match source.parse(span)? {
                    Batch::Points(p) => routes.route(&p, o, need_normal),
                    Batch::Faces(_) => Routed::default(),
                },
            };
            if let Some(at) = routed.first_reject.as_mut() {
                *at = source.info().place(span.member, &at);
            }
            Ok(routed)
        },
        |mut routed| {
            stats.points += routed.without_normal;
            stats.without_normal += routed.without_normal;
            rejects.add(&routed.rejects);
            if first_reject.is_none() {
                first_reject = routed.first_reject.take();
            }
            buckets.append(&routed, &mut full);
            // Several tasks a thread at once, so that the last task of a
            // group does not leave the other threads idle for long.
            if full.len() >= ready_at {
                let (s, done) = pass2.locate_and_apply(std::mem::take(&mut full), &mut tiles);
                stats = stats.add(s);
                buckets.recycle(done.into_iter().map(|(_, b)| b));
            }
            Ok(())
        },
    )?;
    // The remainders in groups, so that their splats in flight stay
    // bounded like those of the buckets handed over during the pass.
    let mut rest = full;
    rest.extend(buckets.drain());
    while !rest.is_empty() {
        let group: Vec<_> = rest.drain(..rest.len().min(DRAIN_GROUP)).collect();
        stats = stats.add(pass2.locate_and_apply(group, &mut tiles).0);
    }
    drop(sources);
    // Whatever the buffers left in the heaps, given back before the fill's
    // peak (measured at 20M with every buffer allocated on the pool and
    // written whole: up to 322 MiB more peak RSS without).
    drop(buckets);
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

/// Per triangle, its shard in `bounds`.
fn shard_table(bounds: &[u32], triangles: usize) -> Vec<u16> {
    let mut out = vec![0u16; triangles];
    for (s, w) in bounds.windows(2).enumerate() {
        // `bounds` split `0..triangles` (its last entry is `triangles`).
        for x in &mut out[w[0] as usize..w[1] as usize] {
            *x = s as u16;
        }
    }
    out
}

/// Triangles per routing bucket, at least: a bucket of 16384 points then
/// gives about 64 points per triangle, so that each grid cell's candidates
/// are loaded once for dozens of queries and the splats of one tile come
/// together. Measured on the 20M-point statue (364k triangles), CPU time
/// a point of pass 2: 256-triangle buckets (356 MiB of buckets) 313/291
/// ns against 344/427 with 512 (178 MiB, 32 points a triangle), which
/// took 326/338 against 369/365 with 712 (128 MiB, 23 a triangle);
/// buckets of 8192 points cost 12 to 15% more again.
const BUCKET_TRIANGLES: usize = 256;
/// Points a bucket gathers before it is located (16 bytes each).
const BUCKET_POINTS: usize = 16384;
/// The least the routing buckets may hold at once (within the 256 MiB
/// the bake may take beside its tiles).
const ROUTER_BYTES_MIN: u64 = 128 << 20;
/// The most: more points a triangle each time a bucket is located cost
/// less (see [`BUCKET_TRIANGLES`]).
const ROUTER_BYTES_MAX: u64 = 384 << 20;

/// Bytes the routing buckets may hold for tiles of `tile_bytes` (see
/// [`Layout::bytes`]): the share of the budget that the encoded pages
/// take after pass 2 (4 of every 20 bytes), which nothing holds during
/// it, within [`ROUTER_BYTES_MIN`]..[`ROUTER_BYTES_MAX`]. Peak memory then
/// stays that of the fill, whichever the budget.
fn router_bytes(tile_bytes: u64) -> u64 {
    (tile_bytes / super::layout::ACCUMULATOR_BYTES * 4).clamp(ROUTER_BYTES_MIN, ROUTER_BYTES_MAX)
}

/// Triangles per bucket for a mesh of `triangles`: [`BUCKET_TRIANGLES`],
/// or more where the buckets would hold over `router_bytes`.
fn bucket_triangles(triangles: usize, router_bytes: u64) -> usize {
    let bucket_bytes = (BUCKET_POINTS * std::mem::size_of::<Pending>()) as u64;
    let per = (triangles as u64 * bucket_bytes).div_ceil(router_bytes.max(1));
    BUCKET_TRIANGLES.max(usize::try_from(per).unwrap_or(usize::MAX))
}
/// Pass 2's spans: smaller than the pipeline's 4 MiB (whose sizing is
/// pass 1's), since here each span's routed points (16 bytes for each
/// 24-byte record) are sorted by bucket and then copied into the buckets
/// on the consumer's thread, both while the buffers are still in cache,
/// and the smaller tasks fill the pool's gaps between located groups.
/// Measured on the 200M-point statue, two rounds each (`--chunk-mib`):
/// 15.5-15.8 s with 1 MiB, 16.2-16.7 with 2, 16.1-16.9 with 512 KiB,
/// 17.4 with 4; the pool busy 1.90 cores of 2 against 1.83. At 20M
/// points, all within noise of each other (1.58-1.74 s).
const PASS2_CHUNK_BYTES: usize = 1 << 20;
/// Full buckets gathered per thread before they are located.
const READY_PER_THREAD: usize = 4;
/// Remainder buckets located at a time after the pass: each group ends in
/// a wait for its slowest task and the shards' application, so not too
/// few (at 20M points nearly every bucket is a remainder; with 64 rather
/// than 16, the drain kept 1.86-1.88 cores busy against 1.77-1.79), and
/// not so many that the handed-over splats waiting for the group's end
/// (24 bytes each) grow large.
const DRAIN_GROUP: usize = 64;
/// How many points ahead [`locate_points`] prefetches.
const PREFETCH_AHEAD: usize = 8;

/// What pass 2's tasks share.
struct Pass2<'a> {
    locator: &'a Locator,
    routes: &'a Routes,
    channel: Channel,
    /// Shards of the triangles, for the splats a bucket hands over.
    bounds: &'a [u32],
    shard_of: &'a [u16],
}

impl Pass2<'_> {
    /// Locates the points of `ready` buckets, one rayon task per bucket
    /// buffer. The first buffer of each bucket splats straight into the
    /// bucket's tiles; the others (a scan delivered in order fills one
    /// bucket many times over in one span) and the splats that land in
    /// other buckets' tiles (points near a bucket's border, seams across
    /// it) are applied afterwards, by shards, in the order of `ready`, so
    /// that every texel sums its splats in the same order on every run.
    /// Gives `ready` back, for its buffers.
    fn locate_and_apply(
        &self,
        ready: Vec<(u32, Vec<Pending>)>,
        tiles: &mut Tiles,
    ) -> (SplatStats, Vec<(u32, Vec<Pending>)>) {
        use rayon::prelude::*;
        // Each bucket's first buffer in `ready`, by bucket.
        let mut first: Vec<(u32, usize)> = ready
            .iter()
            .enumerate()
            .map(|(i, (b, _))| (*b, i))
            .collect();
        first.sort_unstable();
        first.dedup_by_key(|f| f.0);
        let ranges: Vec<(u32, u32)> = first.iter().map(|f| self.routes.triangles(f.0)).collect();
        let mut view_of: Vec<Option<TileRange>> = (0..ready.len()).map(|_| None).collect();
        for (view, &(_, i)) in tiles.ranges_mut(&ranges).into_iter().zip(&first) {
            if let Some(v) = view_of.get_mut(i) {
                *v = Some(view);
            }
        }
        let shards = self.bounds.len().saturating_sub(1);
        // Each task hands its splats for other tiles over by shard itself,
        // so that nothing but their application waits for the slowest.
        let out: Vec<(Vec<Vec<Splat>>, SplatStats)> = ready
            .par_iter()
            .zip(view_of.into_par_iter())
            .map(|((_, pts), mut view)| {
                let mut handed = Handed {
                    shard_of: self.shard_of,
                    lists: vec![Vec::new(); shards],
                };
                let s = locate_points(pts, self.locator, self.channel, view.as_mut(), &mut handed);
                (handed.lists, s)
            })
            .collect();
        let mut stats = SplatStats::default();
        let mut handed = Vec::with_capacity(out.len());
        for (lists, s) in out {
            stats = stats.add(s);
            if lists.iter().any(|l| !l.is_empty()) {
                handed.push(lists);
            }
        }
        if !handed.is_empty() {
            tiles.apply(self.bounds, &handed);
        }
        (stats, ready)
    }
}

/// A task's splats for tiles it does not hold, by shard of the triangles.
struct Handed<'a> {
    shard_of: &'a [u16],
    lists: Vec<Vec<Splat>>,
}

impl Handed<'_> {
    fn push(&mut self, sp: Splat) {
        // Every triangle has a shard, and every shard a list
        // (`shard_table`, `Handed`'s construction): plain indexing, which a
        // broken table makes panic in tests instead of dropping splats.
        let shard = self.shard_of[sp.tri as usize];
        self.lists[usize::from(shard)].push(sp);
    }
}

/// The splats of a located group (see [`Querier::locate_group`]), in
/// order: each located point's own triangle, then its seam targets; each
/// handed to `emit`, and counted into `s`.
fn emit_splats(
    answers: &[Result<(), Miss>],
    targets: &[Targets],
    group: &PointGroup,
    channel: Channel,
    s: &mut SplatStats,
    mut emit: impl FnMut(Splat),
) {
    for (i, (answer, t)) in answers.iter().zip(targets).enumerate() {
        s.points += 1;
        match answer {
            Ok(()) => {}
            Err(Miss::Far) => {
                s.too_far += 1;
                continue;
            }
            Err(Miss::Facing) => {
                s.facing_away += 1;
                continue;
            }
        }
        s.splatted += 1;
        s.seam_splats += t.seam_count as u64;
        // Normals are splatted only from points that have one (the
        // routing keeps only those for the normal channel); the height
        // channel does not read it.
        debug_assert!(channel == Channel::Height || group.normal(i).is_some());
        let normal = group.normal(i).unwrap_or_default();
        let seams = &t.seams[..t.seam_count];
        for l in std::iter::once(&t.own).chain(seams) {
            emit(Splat {
                tri: l.tri,
                u: l.u,
                v: l.v,
                value: match channel {
                    Channel::Normal => normal,
                    Channel::Height => [l.height, 0.0, 0.0],
                },
            });
        }
    }
}

/// Locates `pts` and splats them: into `view` those whose tiles it holds,
/// the others (all of them without a view) handed over by shard to
/// `handed`. Returns the counts.
///
/// Grouped by grid cell: the points of a cell are located a group at a
/// time, against the cell's candidates read once per group. The splats
/// for `view` are gathered, then applied tile by tile
/// ([`TileRange::apply_by_tile`]): in the order the points are located,
/// they land at random in the megabytes of the bucket's tiles, and the
/// loads of the texels missed the caches (measured on the 20M-point
/// statue: the first load of a texel took a third of applying a splat,
/// with every texel of the bucket prefetched beforehand).
fn locate_points(
    pts: &[Pending],
    locator: &Locator,
    channel: Channel,
    view: Option<&mut TileRange>,
    handed: &mut Handed,
) -> SplatStats {
    let mut s = SplatStats::default();
    // About 1.5 splats a point (own triangle and seams).
    let mut inside: Vec<Splat> =
        Vec::with_capacity(if view.is_some() { pts.len() * 7 / 4 } else { 0 });
    let order = locator.cell_order(pts.iter().map(|pt| pt.p));
    let mut querier = locator.querier();
    let mut group = PointGroup::default();
    let mut targets = [Targets::EMPTY; PointGroup::CAPACITY];
    let mut start = 0;
    // `order` holds each index of `pts` once (`Locator::cell_order`): the
    // slices and indices below are in bounds.
    while let Some(&(key, _)) = order.get(start) {
        let end = start
            + order[start..]
                .iter()
                .take(PointGroup::CAPACITY)
                .take_while(|o| o.0 == key)
                .count();
        let members = &order[start..end];
        group.set_encoded(members.iter().map(|&(_, i)| {
            let pt = &pts[i as usize];
            (pt.p, pt.code())
        }));
        // The points are read in cell order, at random in the bucket, and
        // each new cell starts with a hash probe: both fetched ahead (up
        // to the end: near it, fewer than PREFETCH_AHEAD).
        for &(k, i) in &order[end..(end + PREFETCH_AHEAD).min(order.len())] {
            super::prefetch(&pts[i as usize]);
            if k != key {
                locator.prefetch_cell(k);
            }
        }
        start = end;
        let answers = querier.locate_group(key, &group, &mut targets);
        let n = group.len();
        let (answers, targets) = (&answers[..n], &targets[..n]);
        match view.as_deref() {
            Some(view) => emit_splats(answers, targets, &group, channel, &mut s, |sp| {
                if view.owns(sp.tri) {
                    inside.push(sp);
                } else {
                    handed.push(sp);
                }
            }),
            None => emit_splats(answers, targets, &group, channel, &mut s, |sp| {
                handed.push(sp)
            }),
        }
    }
    if let Some(view) = view {
        view.apply_by_tile(&inside);
    }
    s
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The router takes the encoded pages' share of the budget, within its
    /// bounds, and its buckets never hold more than that at once.
    #[test]
    fn router_memory_follows_the_budget() {
        assert_eq!(router_bytes(0), ROUTER_BYTES_MIN);
        assert_eq!(router_bytes(1 << 30), (1 << 30) / 20 * 4);
        assert_eq!(router_bytes(u64::MAX), ROUTER_BYTES_MAX);
        let point = std::mem::size_of::<Pending>() as u64;
        for (triangles, budget) in [(10usize, 0u64), (364_224, 2 << 30), (5_000_000, 1 << 30)] {
            let bytes = router_bytes(budget);
            let per = bucket_triangles(triangles, bytes);
            assert!(per >= BUCKET_TRIANGLES);
            let buckets = triangles.div_ceil(per) as u64;
            // Rounding up the bucket count adds at most one bucket.
            let bucket = BUCKET_POINTS as u64 * point;
            let held = buckets * bucket;
            assert!(
                held <= bytes + bucket,
                "{triangles} triangles: {held} bytes in {buckets} buckets over {bytes}"
            );
        }
    }
}
