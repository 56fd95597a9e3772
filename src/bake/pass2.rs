//! Pass 2 of the bake: every original point routed to its bucket, located
//! on the low-resolution mesh and splatted into the tiles.
//!
//! Input: the scan sources, streamed by the pipeline, and a [`Plan`] (the
//! [`Locator`], the [`Routes`], the channel). Output: the splats summed
//! into the [`Tiles`], and the counts ([`SplatStats`]). Memory: the
//! routing buckets ([`BUCKET_POINTS`] points of 16 bytes per bucket, at
//! most [`router_bytes`] in all), the spans being routed within the
//! pipeline's window, and the splats the bucket tasks hand over (24 bytes
//! each, at most [`DRAIN_GROUP`] or `READY_PER_THREAD x threads` buckets'
//! worth). Threads: the pipeline parses and routes each span on the rayon
//! pool ([`Routes::route`]); the caller's thread appends the routed spans
//! to the buckets and fans the full ones out to the pool, where each
//! bucket's points are located and splatted straight into that bucket's
//! tiles; the splats for other buckets' tiles are applied afterwards by
//! shards, in a fixed order, so that every texel's sum has the same bits
//! on every run.

use crate::error::Result;
use crate::pipeline::pass::{stream_with, Pass};
use crate::pipeline::Progress;
use crate::scan::{Batch, Rejects, ScanSource};

use super::build::SplatStats;
use super::locate::{Locator, Miss, PointGroup, Targets};
use super::route::{Buckets, Pending, Routed, Routes};
use super::tiles::{Channel, Splat, TileRange, Tiles};

/// What pass 2 reads besides the points.
pub(super) struct Plan<'a> {
    pub locator: &'a Locator,
    pub routes: &'a Routes,
    pub channel: Channel,
    /// The mesh's origin, which the points are routed relative to.
    pub origin: [f64; 3],
    pub triangles: usize,
}

/// Streams `sources` through pass 2 (see the module documentation) and
/// drops `buckets` once drained. Returns the counts, the readers'
/// rejections and where the first of them is.
pub(super) fn run(
    plan: &Plan,
    sources: &[Box<dyn ScanSource>],
    pipeline: &crate::pipeline::Config,
    progress: &dyn Progress,
    mut buckets: Buckets,
    tiles: &mut Tiles,
) -> Result<(SplatStats, Rejects, Option<String>)> {
    let shards = rayon::current_num_threads().max(1) * 8;
    let bounds = tiles.shard_bounds(shards);
    let shard_of = shard_table(&bounds, plan.triangles);
    let mut stats = SplatStats::default();
    // Kept apart from `stats`, which the bucket tasks return: the routing
    // alone sees the readers' rejections.
    let (mut rejects, mut first_reject) = (Rejects::default(), None);
    let mut full = Vec::new();
    let ready_at = READY_PER_THREAD * rayon::current_num_threads().max(1);
    let (o, need_normal) = (plan.origin, plan.channel == Channel::Normal);
    let routes = plan.routes;
    let pass2 = Pass2 {
        locator: plan.locator,
        routes,
        channel: plan.channel,
        bounds: &bounds,
        shard_of: &shard_of,
    };
    stream_with(
        sources,
        pipeline,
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
                let (s, done) = pass2.locate_and_apply(std::mem::take(&mut full), tiles);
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
        stats = stats.add(pass2.locate_and_apply(group, tiles).0);
    }
    // Dropped here, so that the caller can give what the buffers left in
    // the heaps back before the fill's peak.
    drop(buckets);
    Ok((stats, rejects, first_reject))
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
/// together. Fewer points a triangle (larger buckets in triangles, or
/// smaller ones in points) cost more CPU time a point of pass 2 (the
/// figures: docs/bake.md, "Figures behind the constants").
const BUCKET_TRIANGLES: usize = 256;
/// Points a bucket gathers before it is located (16 bytes each).
pub(super) const BUCKET_POINTS: usize = 16384;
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
pub(super) fn router_bytes(tile_bytes: u64) -> u64 {
    (tile_bytes / super::layout::ACCUMULATOR_BYTES * 4).clamp(ROUTER_BYTES_MIN, ROUTER_BYTES_MAX)
}

/// Triangles per bucket for a mesh of `triangles`: [`BUCKET_TRIANGLES`],
/// or more where the buckets would hold over `router_bytes`.
pub(super) fn bucket_triangles(triangles: usize, router_bytes: u64) -> usize {
    let bucket_bytes = (BUCKET_POINTS * std::mem::size_of::<Pending>()) as u64;
    let per = (triangles as u64 * bucket_bytes).div_ceil(router_bytes.max(1));
    BUCKET_TRIANGLES.max(usize::try_from(per).unwrap_or(usize::MAX))
}
/// Pass 2's spans: smaller than the pipeline's 4 MiB (whose sizing is
/// pass 1's), since here each span's routed points (16 bytes for each
/// 24-byte record) are sorted by bucket and then copied into the buckets
/// on the consumer's thread, both while the buffers are still in cache,
/// and the smaller tasks fill the pool's gaps between located groups.
/// The sweep over span sizes (`--chunk-mib`) is in
/// `docs/bench/bake.md`.
pub(super) const PASS2_CHUNK_BYTES: usize = 1 << 20;
/// Full buckets gathered per thread before they are located.
const READY_PER_THREAD: usize = 4;
/// Remainder buckets located at a time after the pass: each group ends in
/// a wait for its slowest task and the shards' application, so not too
/// few (at 20M points nearly every bucket is a remainder, and groups of
/// 16 left the cores idler: docs/bake.md, "Figures behind the constants"), and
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
