//! The tiles being baked: accumulation of splats, hole filling by pull-push
//! diffusion, and the finished OCT16 texels.
//!
//! Input: [`Splat`]s (a triangle, continuous texel coordinates and a value:
//! a normal, or a height above the triangle's plane). Output: per tile,
//! `R x R` unit object-space normals, OCT16-encoded as the format stores
//! them. Memory: 16 bytes per texel (four `f32`), plus per filling thread
//! one scratch of the coarser pull-push levels, `16 x R^2 / 3` bytes (level
//! 0 is the tile itself), and `4 R^2` bytes of heights for that channel.
//! Threads: splats are applied by shards (disjoint triangle ranges, so
//! disjoint texels) on the rayon pool; filling runs tile by tile on the pool.
//!
//! A splat spreads its value over the (up to) four texels around it with
//! bilinear weights (the transpose of the bilinear lookup the renderer
//! makes). Texels outside the tile are dropped, so a point just past an edge
//! still gives the edge texels their share.
//!
//! Diffusion: pull-push (Gortler, Grzeszczuk, Szeliski, Cohen, "The
//! Lumigraph", SIGGRAPH 1996, section 3.3.3). Pull: each coarser level is the
//! weight-averaged 2 x 2 box of the finer one, its confidence the sum of the
//! children's clamped to 1. Push: each finer texel keeps `w` of its own value
//! and takes `1 - w` from the bilinearly upsampled coarser level. It is a
//! direct method: `4/3 R^2` texel visits per tile, no iteration and so no
//! convergence test; every texel of a tile that received any splat gets a
//! value (the coarsest level is the weighted mean of the whole tile). The
//! field it makes is smooth across the holes and continues across the
//! diagonal into the padding half. Seams: tiles meet at shared edges through
//! the data itself, because a point whose footprint reaches a neighbour's
//! texels is splatted into that tile as well ([`super::locate`]); the
//! bake measures how well the two sides agree. A tile that received no
//! splat falls back to the triangle's interpolated vertex normals.

use glam::Vec3;

use crate::format::oct;

use super::layout::Layout;
use crate::format::tiles::sample::normalize_or;

/// What the points splat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// Unit normals (points with a measured or estimated normal).
    Normal,
    /// Heights above the triangle's plane (points without normals); the
    /// normal is the filled height field's.
    Height,
}

/// One contribution to one tile.
#[derive(Debug, Clone, Copy)]
pub struct Splat {
    pub tri: u32,
    /// Tile coordinates `(u, v)` of the point.
    pub u: f32,
    pub v: f32,
    /// A normal, or `[height, 0, 0]`.
    pub value: [f32; 3],
}

const EMPTY_SPLAT: Splat = Splat {
    tri: 0,
    u: 0.0,
    v: 0.0,
    value: [0.0; 3],
};

/// The accumulation buffer of every tile.
pub struct Tiles {
    pub layout: Layout,
    pub channel: Channel,
    acc: Vec<[f32; 4]>,
}

/// The accumulators of the triangles `first..end` (see
/// [`Tiles::ranges_mut`]).
pub struct TileRange<'a> {
    layout: &'a Layout,
    first: u32,
    end: u32,
    /// Texel offset of `texels[0]` in the whole layout.
    base: u64,
    texels: &'a mut [[f32; 4]],
}

impl TileRange<'_> {
    /// Whether triangle `t`'s tile is in this range.
    pub fn owns(&self, t: u32) -> bool {
        (self.first..self.end).contains(&t)
    }

    /// Applies the splats of `splats` that fall in this range's tiles (the
    /// others are skipped), tile by tile: a stable sort by triangle
    /// (`sorted_by_tile`), then each tile's splats, with the texels of the
    /// tiles after it fetched as they go. Each texel sums its splats in the order of `splats`, as
    /// [`TileRange::apply_one`] over `splats` in order would, so the sums
    /// have the same bits. Memory: a copy of `splats` (and 4 bytes a
    /// triangle of the range when they outnumber the triangles).
    pub fn apply_by_tile(&mut self, splats: &[Splat]) {
        let sorted = self.sorted_by_tile(splats);
        // The tiles are applied in the order of their texels (a range's
        // triangles' tiles are contiguous, in triangle order), so the
        // texels ahead are fetched as a stream: a few cache lines each
        // splat, up to `PREFETCH_TEXELS` past the tile being applied.
        let len = self.texels.len();
        let mut fetched = 0usize;
        for run in sorted.chunk_by(|a, b| a.tri == b.tri) {
            let Some((texels, r)) = self.tile(run[0].tri) else {
                continue;
            };
            let end = texels.end.min(len);
            let ahead = end.saturating_add(PREFETCH_TEXELS).min(len);
            fetched = fetched.max(end);
            let (head, rest) = self.texels.split_at_mut(end);
            let Some(tile) = head.get_mut(texels.start..) else {
                continue;
            };
            for sp in run {
                splat_into(tile, r, sp);
                for _ in 0..PREFETCH_LINES {
                    if fetched >= ahead {
                        break;
                    }
                    if let Some(texel) = rest.get(fetched - end) {
                        super::prefetch(texel);
                    }
                    fetched += 4;
                }
            }
        }
    }

    /// Where triangle `tri`'s texels lie in this range's slice, and the
    /// tile's resolution; `None` for a triangle before the range or past
    /// the layout.
    #[inline]
    fn tile(&self, tri: u32) -> Option<(std::ops::Range<usize>, usize)> {
        let r = usize::from(*self.layout.res.get(tri as usize)?);
        let start = self
            .layout
            .offset
            .get(tri as usize)?
            .checked_sub(self.base)? as usize;
        Some((start..start + r * r, r))
    }

    /// The splats of `splats` in this range, stably sorted by triangle: a
    /// counting sort over the range's triangles when there are many splats
    /// a triangle (a bucket's own), a merge sort of the splats when there
    /// are few (the handed-over ones of a shard, which spans thousands of
    /// triangles), so that the cost follows the splats either way.
    fn sorted_by_tile(&self, splats: &[Splat]) -> Vec<Splat> {
        let n = (self.end - self.first) as usize;
        if splats.len() < n {
            let mut sorted: Vec<Splat> = splats
                .iter()
                .filter(|sp| self.owns(sp.tri))
                .copied()
                .collect();
            sorted.sort_by_key(|sp| sp.tri);
            return sorted;
        }
        // `at[t + 1]`: the count of triangle `first + t`'s splats, then
        // the start of its run, then (after the scatter) its end.
        let mut at = vec![0u32; n + 1];
        let slot = |tri: u32| tri.checked_sub(self.first).map(|t| t as usize + 1);
        for sp in splats {
            if let Some(c) = slot(sp.tri).and_then(|t| at.get_mut(t)) {
                *c += 1;
            }
        }
        let mut total = 0;
        for c in at.iter_mut().skip(1) {
            let k = *c;
            *c = total;
            total += k;
        }
        let mut sorted = vec![EMPTY_SPLAT; total as usize];
        for sp in splats {
            if let Some(c) = slot(sp.tri).and_then(|t| at.get_mut(t)) {
                if let Some(s) = sorted.get_mut(*c as usize) {
                    *s = *sp;
                }
                *c += 1;
            }
        }
        sorted
    }

    /// Applies `sp` when its tile is in this range; `false`, and nothing
    /// done, when it is not.
    #[inline]
    pub fn apply_one(&mut self, sp: &Splat) -> bool {
        if !self.owns(sp.tri) {
            return false;
        }
        if let Some((texels, r)) = self.tile(sp.tri) {
            if let Some(tile) = self.texels.get_mut(texels) {
                splat_into(tile, r, sp);
            }
        }
        true
    }
}

/// How the fill went, for the report.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct FillStats {
    pub tiles: u64,
    /// Tiles no point reached: vertex normals.
    pub empty_tiles: u64,
    pub texels: u64,
    /// Texels of the triangle half (`u + v <= 1`) that received a splat.
    pub texels_hit: u64,
    /// Texels of the triangle half, in all tiles.
    pub texels_triangle: u64,
}

impl Tiles {
    /// Zeroed accumulators for `layout` (the caller has checked the budget).
    pub fn new(layout: Layout, channel: Channel) -> Tiles {
        use rayon::prelude::*;
        let n = layout.texels() as usize;
        let mut acc = vec![[0.0f32; 4]; n];
        // The zeroed allocation is mapped lazily: a splat's read-then-write
        // on an untouched page first maps the shared zero page, then
        // copies it, and the copy flushes the other threads' TLBs by
        // interrupt (measured: 23% of pass 2 in `native_write_msr` and
        // `smp_call_function_many_cond`). Writing every page first, on all
        // threads, gives each page directly.
        acc.par_chunks_mut(1 << 14).for_each(|c| c.fill([0.0; 4]));
        Tiles {
            layout,
            channel,
            acc,
        }
    }

    /// Splits the triangles into about `shards` ranges of similar texel
    /// counts: `bounds[s]..bounds[s + 1]` is shard `s`.
    pub fn shard_bounds(&self, shards: usize) -> Vec<u32> {
        let t = self.layout.res.len();
        let total = self.layout.texels().max(1);
        let per = total.div_ceil(shards.max(1) as u64).max(1);
        let mut bounds = vec![0u32];
        for tri in 0..t {
            let start = self.layout.offset[tri];
            if start >= per * bounds.len() as u64 && tri as u32 > *bounds.last().unwrap_or(&0) {
                bounds.push(tri as u32);
            }
        }
        bounds.push(t as u32);
        bounds
    }

    /// Applies splats sorted into shards: `buckets[c][s]` are chunk `c`'s
    /// splats for shard `s` of `bounds`. One rayon task per shard, which
    /// applies the chunks in order, each tile by tile
    /// ([`TileRange::apply_by_tile`]), so a texel sums its splats in chunk
    /// order whatever the number of shards.
    pub fn apply(&mut self, bounds: &[u32], buckets: &[Vec<Vec<Splat>>]) {
        use rayon::prelude::*;
        let ranges: Vec<(u32, u32)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
        let mut views = self.ranges_mut(&ranges);
        views.par_iter_mut().enumerate().for_each(|(s, view)| {
            for chunk in buckets {
                if let Some(list) = chunk.get(s) {
                    view.apply_by_tile(list);
                }
            }
        });
    }

    /// Disjoint views of the accumulators of the triangle ranges `ranges`
    /// (`first..end` each, sorted, not overlapping), so that each can be
    /// splatted into on its own thread.
    pub fn ranges_mut(&mut self, ranges: &[(u32, u32)]) -> Vec<TileRange<'_>> {
        let Tiles { layout, acc, .. } = self;
        let layout: &Layout = layout;
        let offset = |t: u32| {
            layout
                .offset
                .get(t as usize)
                .or(layout.offset.last())
                .copied()
                .unwrap_or(0)
        };
        let mut rest: &mut [[f32; 4]] = acc;
        let mut consumed = 0u64;
        let mut out = Vec::with_capacity(ranges.len());
        for &(first, end) in ranges {
            let (lo, hi) = (offset(first).max(consumed), offset(end).max(offset(first)));
            let skip = ((lo - consumed) as usize).min(rest.len());
            let (_, tail) = std::mem::take(&mut rest).split_at_mut(skip);
            let (texels, tail) = tail.split_at_mut(((hi - lo) as usize).min(tail.len()));
            rest = tail;
            consumed = lo + texels.len() as u64;
            out.push(TileRange {
                layout,
                first,
                end,
                base: lo,
                texels,
            });
        }
        out
    }

    /// Fills every tile in place: afterwards each texel holds its unit
    /// normal (and weight 1). `vertex_normal` gives a triangle's
    /// interpolated vertex normal at `(u, v)` (for empty tiles); `frame` its
    /// `(e1, e2, n)` (for heights). One rayon task per tile.
    pub fn fill(
        &mut self,
        vertex_normal: &(dyn Fn(u32, f32, f32) -> [f32; 3] + Sync),
        frame: &(dyn Fn(u32) -> [Vec3; 3] + Sync),
    ) -> FillStats {
        use rayon::prelude::*;
        let channel = self.channel;
        let res = &self.layout.res;
        let mut parts = split_tiles(&mut self.acc, res);
        parts
            .par_iter_mut()
            .enumerate()
            .map_init(Scratch::default, |scratch, (t, acc)| {
                let r = usize::from(res[t]);
                fill_tile(acc, r, t as u32, channel, vertex_normal, frame, scratch)
            })
            .reduce(FillStats::default, |a, b| FillStats {
                tiles: a.tiles + b.tiles,
                empty_tiles: a.empty_tiles + b.empty_tiles,
                texels: a.texels + b.texels,
                texels_hit: a.texels_hit + b.texels_hit,
                texels_triangle: a.texels_triangle + b.texels_triangle,
            })
    }

    /// Stitches filled tiles along shared edges: every texel within one
    /// texel of an edge shared with exactly one other triangle is averaged
    /// with the other tile's bilinear value at the same point of the
    /// surface (projected into the other triangle's tile space); a texel
    /// near two such edges (at a corner) with both neighbours' values. Both sides
    /// then read nearly the same normal at the edge. The blended values are
    /// computed from the unstitched field first (kept OCT16-encoded, 4 bytes
    /// per edge texel), then written, so the result does not depend on the
    /// order of the work; both phases run one rayon task per tile.
    /// `frames[t]` = `(e1, e2, n)`; `positions` and `triangles` are the
    /// mesh's. Returns the number of texels changed.
    pub fn stitch(
        &mut self,
        positions: &[[f32; 3]],
        triangles: &[[u32; 3]],
        frames: &[[Vec3; 3]],
    ) -> u64 {
        use rayon::prelude::*;
        let adj = adjacency(triangles);
        let v0 = |t: u32| {
            triangles
                .get(t as usize)
                .and_then(|tri| positions.get(tri[0] as usize))
                .map_or(Vec3::ZERO, |&p| Vec3::from(p))
        };
        let layout = &self.layout;
        let acc = &self.acc;
        let tile_of = |t: u32| {
            let r = usize::from(layout.res[t as usize]);
            let base = layout.offset[t as usize] as usize;
            (r, acc.get(base..base + r * r).unwrap_or(&[]))
        };
        // Phase 1: per tile, the blended value of each edge texel, in the
        // order of `edge_texels` over the tile's shared edges.
        let blended: Vec<Vec<[u16; 2]>> = (0..triangles.len() as u32)
            .into_par_iter()
            .map_init(Vec::new, |plan, a| {
                let mut out = Vec::new();
                let Some(fa) = frames.get(a as usize).filter(|f| f[2] != Vec3::ZERO) else {
                    return out;
                };
                let (ra, tile_a) = tile_of(a);
                let oa = v0(a);
                stitch_plan(
                    ra,
                    &adj[a as usize],
                    |b| frames.get(b as usize).is_some_and(|f| smooth(fa, f)),
                    plan,
                );
                out.reserve_exact(plan.len());
                let mut i = 0;
                while let Some(&(texel, _)) = plan.get(i) {
                    let (s, t) = (texel as usize % ra, texel as usize / ra);
                    let (u, v) = ((s as f32 + 0.5) / ra as f32, (t as f32 + 0.5) / ra as f32);
                    let own = tile_a
                        .get(texel as usize)
                        .map_or([0.0; 3], |x| [x[0], x[1], x[2]]);
                    // The texel's own value plus the other tile's, for
                    // every shared edge it lies along (two at corners).
                    let mut mean = own;
                    while let Some(&(_, b)) = plan.get(i).filter(|e| e.0 == texel) {
                        i += 1;
                        let Some(fb) = frames.get(b as usize) else {
                            continue;
                        };
                        let (rb, tile_b) = tile_of(b);
                        let (ob, dual_b) = (v0(b), dual(fb));
                        let d = oa + u * fa[0] + v * fa[1] - ob;
                        let other = bilinear_field(tile_b, rb, dual_b.0.dot(d), dual_b.1.dot(d));
                        for c in 0..3 {
                            mean[c] += other[c];
                        }
                    }
                    out.push(oct::encode(normalize_or(mean, own)));
                }
                out
            })
            .collect();
        // Phase 2: each tile writes its own texels.
        let res = &self.layout.res;
        let mut parts = split_tiles(&mut self.acc, res);
        parts
            .par_iter_mut()
            .zip(blended)
            .enumerate()
            .map_init(Vec::new, |plan, (a, (tile, values))| {
                let Some(fa) = frames.get(a) else { return 0 };
                if fa[2] == Vec3::ZERO {
                    return 0;
                }
                let ra = usize::from(res[a]);
                stitch_plan(
                    ra,
                    &adj[a],
                    |b| frames.get(b as usize).is_some_and(|f| smooth(fa, f)),
                    plan,
                );
                let mut values = values.into_iter();
                let mut n = 0u64;
                let mut last = None;
                for &(texel, _) in plan.iter() {
                    if last == Some(texel) {
                        continue;
                    }
                    last = Some(texel);
                    let Some(q) = values.next() else { return n };
                    if let Some(x) = tile.get_mut(texel as usize) {
                        let m = oct::decode(q);
                        *x = [m[0], m[1], m[2], 1.0];
                        n += 1;
                    }
                }
                n
            })
            .sum()
    }

    /// The OCT16 texels of one page's tiles (after [`Tiles::fill`]), in
    /// slot order.
    pub fn encode_page(&self, triangles: &[u32]) -> Vec<[u16; 2]> {
        use rayon::prelude::*;
        let layout = &self.layout;
        let tile = |t: u32| -> &[[f32; 4]] {
            let (Some(&r), Some(&start)) =
                (layout.res.get(t as usize), layout.offset.get(t as usize))
            else {
                return &[];
            };
            let (r, start) = (usize::from(r), start as usize);
            self.acc.get(start..start + r * r).unwrap_or(&[])
        };
        // Written in place, tile by tile: no per-tile vectors to concatenate.
        let total = triangles.iter().map(|&t| tile(t).len()).sum();
        let mut texels = vec![[0u16; 2]; total];
        let mut parts = Vec::with_capacity(triangles.len());
        let mut rest: &mut [[u16; 2]] = &mut texels;
        for &t in triangles {
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(tile(t).len());
            parts.push((t, part));
            rest = tail;
        }
        parts
            .into_par_iter()
            .for_each(|(t, out)| encode_texels(tile(t), out));
        texels
    }
}

/// `oct::encode(normalize_or(a, +Z))` of each texel `a` of `src` into
/// `dst`, bit for bit, in blocks of [`LANES`] written without branches
/// (selects instead), which the compiler turns into SIMD: every step is
/// one IEEE operation (multiply, add, divide, square root, compare), so
/// the lanes compute exactly what the scalar code does.
fn encode_texels(src: &[[f32; 4]], dst: &mut [[u16; 2]]) {
    let mut s = src.chunks_exact(LANES);
    let mut d = dst.chunks_exact_mut(LANES);
    for (s, d) in (&mut s).zip(&mut d) {
        encode_block(s, d);
    }
    for (a, q) in s.remainder().iter().zip(d.into_remainder()) {
        *q = oct::encode(normalize_or([a[0], a[1], a[2]], [0.0, 0.0, 1.0]));
    }
}

/// Texels per block of [`encode_texels`].
const LANES: usize = 8;

/// One block of [`encode_texels`] (`LANES` texels each side).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn encode_block(src: &[[f32; 4]], dst: &mut [[u16; 2]]) {
    let (mut x, mut y, mut z) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for (i, a) in src.iter().take(LANES).enumerate() {
        (x[i], y[i], z[i]) = (a[0], a[1], a[2]);
    }
    for i in 0..LANES {
        // `normalize_or`: `l.is_finite()` is `l < inf` once `l > 1e-20`.
        let l = (x[i] * x[i] + y[i] * y[i] + z[i] * z[i]).sqrt();
        let unit = l > 1e-20 && l < f32::INFINITY;
        (x[i], y[i], z[i]) = if unit {
            (x[i] / l, y[i] / l, z[i] / l)
        } else {
            (0.0, 0.0, 1.0)
        };
    }
    for (d, q) in dst.iter_mut().zip(oct::encode_lanes(&x, &y, &z)) {
        *d = q;
    }
}

/// Cosine of the largest angle between two triangles' normals across which
/// tiles are stitched (60 degrees): a sharper crease is a feature of the
/// surface, not a seam, and averaging across it would round it off; two
/// sheets folded back to back (opposite normals) are never averaged.
const STITCH_COS: f32 = 0.5;

/// Whether the edge between triangles of frames `a` and `b` is smooth
/// enough to stitch.
pub(crate) fn smooth(a: &[Vec3; 3], b: &[Vec3; 3]) -> bool {
    a[2] != Vec3::ZERO && b[2] != Vec3::ZERO && a[2].dot(b[2]) > STITCH_COS
}

/// The accumulation buffer cut into one slice per tile (tiles are laid out
/// back to back in triangle order).
fn split_tiles<'a>(acc: &'a mut [[f32; 4]], res: &[u16]) -> Vec<&'a mut [[f32; 4]]> {
    let mut rest = acc;
    let mut parts = Vec::with_capacity(res.len());
    for &r in res {
        let n = (usize::from(r) * usize::from(r)).min(rest.len());
        let (a, b) = std::mem::take(&mut rest).split_at_mut(n);
        parts.push(a);
        rest = b;
    }
    parts
}

/// Per triangle and edge `k` (corners `k` to `k + 1`), the triangle across
/// it when exactly two share that edge, else `u32::MAX` (the iterator in
/// [`Tiles::stitch`] skips those: `frames.get(u32::MAX)` is `None`). Found
/// by sorting the edges: 16 bytes per edge, no hash map, deterministic.
pub(crate) fn adjacency(triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let mut edges: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), t as u32, k as u8));
        }
    }
    edges.sort_unstable();
    let mut adj = vec![[u32::MAX; 3]; triangles.len()];
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        if j - i == 2 {
            let (x, y) = (edges[i], edges[i + 1]);
            adj[x.2 as usize][x.3 as usize] = y.2;
            adj[y.2 as usize][y.3 as usize] = x.2;
        }
        i = j;
    }
    adj
}

/// The dual basis of a triangle's legs: `u = a1 . d`, `v = a2 . d` for `d`
/// in its plane.
fn dual(f: &[Vec3; 3]) -> (Vec3, Vec3) {
    let (e1, e2) = (f[0], f[1]);
    let (e11, e12, e22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let den = e11 * e22 - e12 * e12;
    if den <= f32::MIN_POSITIVE {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    ((e1 * e22 - e2 * e12) / den, (e2 * e11 - e1 * e12) / den)
}

/// Texels of an `r x r` tile whose centres lie within one texel of edge `k`
/// (`0`: corners 0-1, `v = 0`; `1`: corners 1-2, the diagonal; `2`:
/// corners 2-0, `u = 0`).
/// The texels of an `r x r` tile to stitch and, for each, the neighbours
/// across the shared edges it lies along (`adj[k]`, the triangle across
/// edge `k`, when `stitch(adj[k])`): `(texel index, neighbour)` pairs
/// sorted by texel, so that a corner texel, near two edges, appears once
/// per edge and is blended with both neighbours at once.
/// The plan is written into `plan` (cleared first), so that one buffer
/// serves every tile of a thread.
fn stitch_plan(r: usize, adj: &[u32], stitch: impl Fn(u32) -> bool, plan: &mut Vec<(u32, u32)>) {
    plan.clear();
    for (k, &b) in adj.iter().enumerate() {
        if stitch(b) {
            edge_texels(r, k, |s, t| plan.push(((t * r + s) as u32, b)));
        }
    }
    plan.sort_unstable();
}

/// Calls `f(s, t)` for each such texel, row by row.
fn edge_texels(r: usize, k: usize, mut f: impl FnMut(usize, usize)) {
    match k {
        0 => (0..r).for_each(|s| f(s, 0)),
        2 => (0..r).for_each(|t| f(0, t)),
        _ => {
            // Centres with |u + v - 1| < 1 / r: s + t + 1 = r (on the
            // diagonal's near side, distance 0) and s + t = r, s + t + 2 = r;
            // in row t, s = r - 2 - t, r - 1 - t and r - t where in the tile.
            for t in 0..r {
                for d in 0..3 {
                    if let Some(s) = (r + d).checked_sub(t + 2).filter(|&s| s < r) {
                        f(s, t);
                    }
                }
            }
        }
    }
}

/// Bilinear value of a filled tile (normals in `acc[..][0..3]`), clamped to
/// the texel centres, renormalised.
fn bilinear_field(tile: &[[f32; 4]], r: usize, u: f32, v: f32) -> [f32; 3] {
    crate::format::tiles::sample::bilinear_with(r, u, v, |s, t| {
        tile.get(t * r + s).map_or([0.0; 3], |a| [a[0], a[1], a[2]])
    })
}

/// A filling thread's buffers, reused from tile to tile: the pull-push
/// levels coarser than the tile, back to back, and a tile's heights.
#[derive(Default)]
struct Scratch {
    levels: Vec<[f32; 4]>,
    heights: Vec<f32>,
}

/// Fills one tile in place with its unit normals (weight 1) after
/// pull-push, or from the vertex normals when no splat reached it; returns
/// its counts.
fn fill_tile(
    acc: &mut [[f32; 4]],
    r: usize,
    t: u32,
    channel: Channel,
    vertex_normal: &(dyn Fn(u32, f32, f32) -> [f32; 3] + Sync),
    frame: &(dyn Fn(u32) -> [Vec3; 3] + Sync),
    scratch: &mut Scratch,
) -> FillStats {
    let mut stats = FillStats {
        tiles: 1,
        texels: (r * r) as u64,
        ..Default::default()
    };
    for y in 0..r {
        for x in 0..r {
            if x + y < r {
                stats.texels_triangle += 1;
                if acc.get(y * r + x).is_some_and(|a| a[3] > 0.0) {
                    stats.texels_hit += 1;
                }
            }
        }
    }
    let centre = |i: usize| (i as f32 + 0.5) / r as f32;
    if !pull_push(acc, r, &mut scratch.levels) {
        stats.empty_tiles = 1;
        for (i, a) in acc.iter_mut().enumerate() {
            let (u, v) = (centre(i % r), centre(i / r));
            // Padding texels take the normal where the line from p0
            // crosses the diagonal, which continues the field across it.
            let s = (u + v).max(1.0);
            let n = vertex_normal(t, u / s, v / s);
            *a = [n[0], n[1], n[2], 1.0];
        }
        return stats;
    }
    match channel {
        Channel::Normal => {
            for a in acc.iter_mut() {
                let n = normalize_or([a[0], a[1], a[2]], [0.0, 0.0, 1.0]);
                *a = [n[0], n[1], n[2], 1.0];
            }
        }
        Channel::Height => {
            let [e1, e2, n] = frame(t);
            let heights = &mut scratch.heights;
            heights.clear();
            heights.extend(acc.iter().map(|a| a[0]));
            let h = |x: usize, y: usize| heights[y.min(r - 1) * r + x.min(r - 1)];
            let rf = r as f32;
            for (i, a) in acc.iter_mut().enumerate() {
                let (x, y) = (i % r, i / r);
                let (xl, xh) = (x.saturating_sub(1), (x + 1).min(r - 1));
                let (yl, yh) = (y.saturating_sub(1), (y + 1).min(r - 1));
                let hu = if xh > xl {
                    (h(xh, y) - h(xl, y)) * rf / (xh - xl) as f32
                } else {
                    0.0
                };
                let hv = if yh > yl {
                    (h(x, yh) - h(x, yl)) * rf / (yh - yl) as f32
                } else {
                    0.0
                };
                let du = e1 + n * hu;
                let dv = e2 + n * hv;
                let m = normalize_or(du.cross(dv).into(), n.into());
                *a = [m[0], m[1], m[2], 1.0];
            }
        }
    }
    stats
}

/// `x.floor()` for finite `x` within the `i32` range, without the libm call
/// `floor` is on the x86-64 baseline, from a single truncation: each `as`
/// from a float saturates, which costs a few instructions, and the float
/// floor converted twice more per axis (callgrind of
/// `examples/apply_throughput`: 17 instructions a splat fewer; 23.5 ->
/// 22.4 ns a splat). Beyond that range the truncation saturates, and a
/// splat that far out misses every texel anyway.
#[inline(always)]
fn floor(x: f32) -> i64 {
    let t = x as i32;
    i64::from(t) - i64::from(t as f32 > x)
}

/// Where a splat lands in an `r x r` tile: its lower-left texel `(x0, y0)`
/// (possibly outside the tile) and its fractions `(fx, fy)` towards the
/// next; `None` for a position that is not finite.
#[inline(always)]
fn footprint(r: usize, sp: &Splat) -> Option<(i64, i64, f32, f32)> {
    let x = sp.u * r as f32 - 0.5;
    let y = sp.v * r as f32 - 0.5;
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    let (x0, y0) = (floor(x), floor(y));
    Some((x0, y0, x - x0 as f32, y - y0 as f32))
}

/// How far past the tile being splatted [`TileRange::apply_by_tile`]
/// fetches texels ahead (16 KiB, three to four tiles of the default
/// bake), and how many cache lines (of four texels) each splat. Fetching
/// the whole next tile when a tile starts, as before, stalled on the
/// fetches in flight (a quarter of the function's samples on one
/// prefetch); spread over the splats: 25.6-26.3 against 29.5 ns a splat
/// (`examples/apply_throughput`, 2 threads, 2026-12-14). Alternatives
/// measured there through an environment variable (whose lookup cost
/// about 1.5 ns a splat: 25.1 with these two): 1 line a splat 28.0, 3
/// lines 28.8, 2048 texels ahead 26.0, no prefetch 37.7.
const PREFETCH_TEXELS: usize = 1024;
const PREFETCH_LINES: usize = 2;

/// Bilinear splat of `sp` into an `r x r` tile: the four texels around
/// it, those outside the tile with a zero weight on the nearest inside
/// (no branch on where the splat falls: a clipped path for the footprints
/// that cross the tile's sides took 12-18% of the application's samples
/// in `examples/apply_throughput`, which went from 25.6-26.3 to 23.2-23.7
/// ns a splat without it). The sums are those of the four
/// positive weights alone: adding a zero leaves a sum as it was, but a
/// `-0.0` that a positive zero makes `+0.0` (the same normal once encoded).
#[inline(always)]
fn splat_into(tile: &mut [[f32; 4]], r: usize, sp: &Splat) {
    let Some((x0, y0, fx, fy)) = footprint(r, sp) else {
        return;
    };
    let ri = r as i64;
    // Wholly outside: no texel within one texel of the splat.
    if x0 < -1 || y0 < -1 || x0 >= ri || y0 >= ri {
        return;
    }
    // The weight is the fourth component (`w * 1.0` is `w`), so that a
    // texel's update is one vector multiply and one add (glam's `Vec4` is
    // an SSE register; a multiply then an add, not fused, as the scalar
    // sums were).
    let value = glam::Vec4::new(sp.value[0], sp.value[1], sp.value[2], 1.0);
    let keep = |inside: bool, w: f32| if inside { w } else { 0.0 };
    let (wx0, wx1) = (keep(x0 >= 0, 1.0 - fx), keep(x0 + 1 < ri, fx));
    let (wy0, wy1) = (keep(y0 >= 0, 1.0 - fy), keep(y0 + 1 < ri, fy));
    let (cx0, cx1) = (x0.max(0) as usize, (x0 + 1).min(ri - 1) as usize);
    let (cy0, cy1) = (y0.max(0) as usize * r, (y0 + 1).min(ri - 1) as usize * r);
    for (at, w) in [
        (cy0 + cx0, wx0 * wy0),
        (cy0 + cx1, wx1 * wy0),
        (cy1 + cx0, wx0 * wy1),
        (cy1 + cx1, wx1 * wy1),
    ] {
        if let Some(a) = tile.get_mut(at) {
            *a = (glam::Vec4::from_array(*a) + w * value).to_array();
        }
    }
}

/// The most pull-push levels of a tile (`R <= 65535`: 17 halvings to 1).
const MAX_LEVELS: usize = 18;

/// Pull-push in place over one tile's accumulated `(sum, weight)` texels:
/// afterwards `acc[i][0..3]` is texel `i`'s mean value, holes filled (see
/// the module documentation). `false`, with `acc` untouched, when no texel
/// has any weight (or `acc` is not `r x r`). `levels` holds the coarser
/// levels, as `(mean, confidence)`; level 0 lives in `acc` itself.
fn pull_push(acc: &mut [[f32; 4]], r: usize, levels: &mut Vec<[f32; 4]>) -> bool {
    if acc.len() != r * r {
        return false;
    }
    // Every texel fully measured: nothing to fill.
    if acc.iter().all(|a| a[3] >= 1.0) {
        for a in acc.iter_mut() {
            *a = [a[0] / a[3], a[1] / a[3], a[2] / a[3], 1.0];
        }
        return true;
    }
    // The coarsest confidence is positive exactly when some texel's is:
    // the pull sums positive confidences.
    if !acc.iter().any(|a| a[3] > 0.0) {
        return false;
    }
    // Level 0: means and confidences.
    for a in acc.iter_mut() {
        *a = if a[3] > 0.0 {
            [a[0] / a[3], a[1] / a[3], a[2] / a[3], a[3].min(1.0)]
        } else {
            [0.0; 4]
        };
    }
    // (side, start in `levels`) of levels 1.., zeroed.
    let mut dims = [(0usize, 0usize); MAX_LEVELS];
    let (mut count, mut n, mut total) = (0, r, 0);
    while n > 1 && count < MAX_LEVELS {
        n = n.div_ceil(2);
        dims[count] = (n, total);
        total += n * n;
        count += 1;
    }
    let dims = &dims[..count];
    levels.clear();
    levels.resize(total, [0.0; 4]);
    // Pull.
    for (l, &(m, start)) in dims.iter().enumerate() {
        let (head, tail) = levels.split_at_mut(start);
        let coarse = &mut tail[..m * m];
        match l.checked_sub(1).and_then(|p| dims.get(p)) {
            None => pull(acc, r, coarse, m),
            Some(&(n, fine)) => pull(&head[fine..], n, coarse, m),
        }
    }
    // Push.
    for l in (0..dims.len()).rev() {
        let (m, start) = dims[l];
        let (head, tail) = levels.split_at_mut(start);
        let coarse = &tail[..m * m];
        match l.checked_sub(1).and_then(|p| dims.get(p)) {
            None => push(coarse, m, acc, r),
            Some(&(n, fine)) => push(coarse, m, &mut head[fine..fine + n * n], n),
        }
    }
    true
}

/// One pull step: each texel of the `m x m` level `coarse` (zeroed) is the
/// confidence-weighted mean of its (up to) four children in the `n x n`
/// level `fine`, its confidence their sum clamped to 1.
fn pull(fine: &[[f32; 4]], n: usize, coarse: &mut [[f32; 4]], m: usize) {
    for y in 0..m {
        for x in 0..m {
            let mut sum = [0.0f32; 3];
            let mut w = 0.0f32;
            for (cx, cy) in [
                (2 * x, 2 * y),
                (2 * x + 1, 2 * y),
                (2 * x, 2 * y + 1),
                (2 * x + 1, 2 * y + 1),
            ] {
                if cx < n && cy < n {
                    let c = fine[cy * n + cx];
                    let cw = c[3];
                    for k in 0..3 {
                        sum[k] += cw * c[k];
                    }
                    w += cw;
                }
            }
            if w > 0.0 {
                coarse[y * m + x] = [sum[0] / w, sum[1] / w, sum[2] / w, w.min(1.0)];
            }
        }
    }
}

/// One push step: each texel of the `n x n` level `fine` with confidence
/// `w < 1` keeps `w` of its value and takes `1 - w` of the bilinearly
/// upsampled `m x m` level `coarse`; its confidence becomes 1.
fn push(coarse: &[[f32; 4]], m: usize, fine: &mut [[f32; 4]], n: usize) {
    for y in 0..n {
        // Fine texel centre in coarse texel units; the row's taps once.
        let ty = taps(m, (y as f32 + 0.5) / 2.0 - 0.5);
        for x in 0..n {
            let f = fine[y * n + x];
            let w = f[3];
            if w >= 1.0 {
                continue;
            }
            let up = upsample(coarse, m, taps(m, (x as f32 + 0.5) / 2.0 - 0.5), ty);
            let mut out = [0.0f32; 4];
            for k in 0..3 {
                out[k] = w * f[k] + (1.0 - w) * up[k];
            }
            out[3] = 1.0;
            fine[y * n + x] = out;
        }
    }
}

/// The two texels along one axis of an `n`-texel level around texel
/// coordinate `x` (clamped to the level) and the weight of the second.
#[inline]
fn taps(n: usize, x: f32) -> (usize, usize, f32) {
    let last = (n - 1) as f32;
    let x = x.clamp(0.0, last);
    // Clamped to `[+0, n - 1]`: truncation is the floor, without the libm
    // call `floor` is on the x86-64 baseline.
    let x0 = x as u32 as f32;
    let i0 = x0 as usize;
    (i0, (i0 + 1).min(n - 1), x - x0)
}

/// Bilinear sample of a filled `n x n` level at the [`taps`] `(x0, x1,
/// fx)` and `(y0, y1, fy)`.
#[allow(clippy::needless_range_loop)]
#[inline]
fn upsample(
    level: &[[f32; 4]],
    n: usize,
    (x0, x1, fx): (usize, usize, f32),
    (y0, y1, fy): (usize, usize, f32),
) -> [f32; 3] {
    let at = |x: usize, y: usize| level[y * n + x];
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        let a = at(x0, y0)[k] + (at(x1, y0)[k] - at(x0, y0)[k]) * fx;
        let b = at(x0, y1)[k] + (at(x1, y1)[k] - at(x0, y1)[k]) * fx;
        out[k] = a + (b - a) * fy;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::layout::Resolution;
    use super::*;

    fn plan_of(r: usize, adj: &[u32], stitch: impl Fn(u32) -> bool) -> Vec<(u32, u32)> {
        let mut plan = vec![(7, 7)];
        stitch_plan(r, adj, stitch, &mut plan);
        plan
    }

    fn edge_list(r: usize, k: usize) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        edge_texels(r, k, |s, t| out.push((s, t)));
        out
    }

    /// [`pull_push`] on a copy: the filled means, `None` when not filled.
    fn pulled(acc: &[[f32; 4]], r: usize) -> Option<Vec<[f32; 3]>> {
        let mut a = acc.to_vec();
        pull_push(&mut a, r, &mut Vec::new())
            .then(|| a.iter().map(|x| [x[0], x[1], x[2]]).collect())
    }

    /// The block encoder gives the scalar `oct::encode(normalize_or(..))`
    /// bit for bit: on zero, negative zero, NaN, infinite, tiny, huge and
    /// denormal components, on both hemispheres, on the axes and at random.
    #[test]
    fn block_encoding_is_the_scalar_one() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -0.25,
            1e-30,
            -1e-30,
            1e-45,
            3e38,
            -3e38,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
        ];
        let mut texels = Vec::new();
        for &a in &special {
            for &b in &special {
                for &c in &special {
                    texels.push([a, b, c, 1.0]);
                }
            }
        }
        // xorshift: uniform components in [-2, 2), some texels tiny.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..300_000 {
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32 * 4.0 - 2.0
            };
            let scale = if i % 7 == 0 { 1e-12 } else { 1.0 };
            texels.push([next() * scale, next() * scale, next() * scale, 1.0]);
        }
        let mut out = vec![[0u16; 2]; texels.len()];
        encode_texels(&texels, &mut out);
        for (a, q) in texels.iter().zip(&out) {
            let want = oct::encode(normalize_or([a[0], a[1], a[2]], [0.0, 0.0, 1.0]));
            assert_eq!(*q, want, "{a:?}");
        }
    }

    /// The diagonal band is exactly the texels whose centre is within one
    /// texel of `u + v = 1` (`|s + t + 1 - r| <= 1`), row by row, and the
    /// other two edges are the first row and column.
    #[test]
    fn edge_texels_are_the_bands_of_the_definition() {
        for r in 1..12usize {
            let mut band = Vec::new();
            for t in 0..r {
                for s in 0..r {
                    if ((s + t + 1) as i64 - r as i64).abs() <= 1 {
                        band.push((s, t));
                    }
                }
            }
            assert_eq!(edge_list(r, 1), band, "r = {r}");
            assert_eq!(edge_list(r, 0), (0..r).map(|s| (s, 0)).collect::<Vec<_>>());
            assert_eq!(edge_list(r, 2), (0..r).map(|t| (0, t)).collect::<Vec<_>>());
        }
    }

    /// Every texel within a texel of a stitched edge is listed once per
    /// such edge, with that edge's neighbour; corner texels carry both
    /// neighbours, and an edge that is not stitched adds nothing.
    #[test]
    fn stitch_plan_lists_corner_texels_once_per_edge() {
        let r = 6;
        let plan = plan_of(r, &[10, 11, 12], |_| true);
        let with = |texel: usize| -> Vec<u32> {
            plan.iter()
                .filter(|e| e.0 as usize == texel)
                .map(|e| e.1)
                .collect()
        };
        // (0, 0): on edge 0 (v = 0) and edge 2 (u = 0).
        assert_eq!(with(0), vec![10, 12]);
        // (r - 1, 0): on edge 0 and on the diagonal band (edge 1).
        assert_eq!(with(r - 1), vec![10, 11]);
        // (0, r - 1): on edge 2 and the diagonal band.
        assert_eq!(with((r - 1) * r), vec![11, 12]);
        // An inner texel of edge 0 has one neighbour.
        assert_eq!(with(2), vec![10]);
        let total: usize = (0..3).map(|k| edge_list(r, k).len()).sum();
        assert_eq!(plan.len(), total);
        assert!(plan.windows(2).all(|w| w[0] < w[1]), "sorted, no repeats");
        let only_diagonal = plan_of(r, &[10, 11, 12], |b| b == 11);
        assert_eq!(only_diagonal.len(), edge_list(r, 1).len());
        assert!(only_diagonal.iter().all(|e| e.1 == 11));
    }

    fn tiles(r: u16, n: usize, channel: Channel) -> Tiles {
        let legs = vec![[1.0, 1.0]; n];
        Tiles::new(
            Layout::new(&legs, Resolution::Fixed(r), 1 << 20).unwrap(),
            channel,
        )
    }

    fn decode_all(t: &[[u16; 2]]) -> Vec<[f32; 3]> {
        t.iter().map(|&q| oct::decode(q)).collect()
    }

    /// Tile by tile, the sums have the bits of the splats applied one at a
    /// time in their order (so a bake does not depend on how its splats
    /// are grouped); splats of other ranges, and outside every tile, are
    /// skipped.
    #[test]
    fn applying_by_tile_is_applying_in_order() {
        // Many splats a triangle (the counting sort), and few splats over
        // a wide range (the merge sort), crowded on three tiles so that
        // texels sum several each.
        for (n, range, count, crowd) in [(9, (2, 7), 4000, false), (400, (10, 390), 300, true)] {
            let r = 5u16;
            let legs: Vec<[f32; 2]> = (0..n).map(|i| [1.0, 0.5 + (i % 9) as f32 * 0.1]).collect();
            let layout = Layout::new(&legs, Resolution::Fixed(r), 1 << 24).unwrap();
            let (mut by_tile, mut in_order) = (
                Tiles::new(layout.clone(), Channel::Normal),
                Tiles::new(layout, Channel::Normal),
            );
            let mut next = crate::bake::lcg(7);
            // Values whose sums round differently in another order.
            let splats: Vec<Splat> = (0..count)
                .map(|i| {
                    let tri = if crowd && i % 4 != 0 {
                        200 + (next() * 3.0) as u32
                    } else {
                        (next() * (n as f32 + 2.0)) as u32
                    };
                    Splat {
                        tri,
                        u: next() * 1.4 - 0.2,
                        v: next() * 1.4 - 0.2,
                        value: [next() * 1e3, next() * 1e-3, next() - 0.5],
                    }
                })
                .collect();
            let ranges = [range];
            by_tile.ranges_mut(&ranges)[0].apply_by_tile(&splats);
            let mut skipped = 0;
            let mut view = in_order.ranges_mut(&ranges).pop().unwrap();
            for sp in &splats {
                if !view.apply_one(sp) {
                    skipped += 1;
                }
            }
            assert!(skipped > 0, "no splat outside the range");
            let bits = |t: &Tiles| {
                t.acc
                    .iter()
                    .flatten()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&by_tile), bits(&in_order), "{n} triangles");
            assert!(by_tile.acc.iter().any(|a| a[3] > 0.0));
            // Nothing lands outside the range.
            let start = by_tile.layout.offset[range.0 as usize] as usize;
            let end = by_tile.layout.offset[range.1 as usize] as usize;
            assert!(by_tile.acc[..start]
                .iter()
                .chain(&by_tile.acc[end..])
                .all(|a| a[3] == 0.0));
        }
    }

    /// The texels of a footprint that lie in the tile, each with its
    /// positive bilinear weight times `value`, in the order of
    /// [`splat_into`]: the reference its branch-free update is checked
    /// against (what the bake did until 2026-12-14 for footprints that
    /// reach past the tile's sides).
    fn splat_clipped(tile: &mut [[f32; 4]], r: usize, at: (i64, i64, f32, f32), value: glam::Vec4) {
        let (x0, y0, fx, fy) = at;
        let ri = r as i64;
        for (sy, wy) in [(y0, 1.0 - fy), (y0 + 1, fy)] {
            if sy < 0 || sy >= ri {
                continue;
            }
            for (sx, wx) in [(x0, 1.0 - fx), (x0 + 1, fx)] {
                let w = wx * wy;
                if sx < 0 || sx >= ri || w <= 0.0 {
                    continue;
                }
                if let Some(a) = tile.get_mut(sy as usize * r + sx as usize) {
                    *a = (glam::Vec4::from_array(*a) + w * value).to_array();
                }
            }
        }
    }

    /// The branch-free update sums what the clipped reference does, bit
    /// for bit, inside the tile, across its sides and corners, wholly
    /// outside, and at texel centres (zero weights).
    #[test]
    fn splats_sum_as_the_clipped_reference() {
        let mut rnd = crate::bake::lcg(17);
        for r in [1usize, 2, 3, 16, 29] {
            let (mut fast, mut slow) = (vec![[0.0f32; 4]; r * r], vec![[0.0f32; 4]; r * r]);
            for k in 0..4000 {
                let (u, v) = if k % 5 == 0 {
                    // Exactly on texel centres, where weights are zero.
                    let c = |x: f32| ((x * r as f32).floor() + 0.5) / r as f32;
                    (c(rnd()), if k % 2 == 0 { c(rnd()) } else { rnd() })
                } else if k % 5 == 1 {
                    // Across the sides and corners, and wholly outside.
                    (rnd() * 3.0 / r as f32 - 1.5 / r as f32, rnd() * 1.6 - 0.3)
                } else {
                    (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1)
                };
                let sp = Splat {
                    tri: 0,
                    u,
                    v,
                    value: [rnd() - 0.5, rnd() - 0.5, rnd() + 0.1],
                };
                splat_into(&mut fast, r, &sp);
                if let Some(at) = footprint(r, &sp) {
                    let value = glam::Vec4::new(sp.value[0], sp.value[1], sp.value[2], 1.0);
                    splat_clipped(&mut slow, r, at, value);
                }
            }
            let bits = |t: &[[f32; 4]]| t.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&slow), "r = {r}");
        }
    }

    /// A splat at a texel centre lands entirely on that texel; pull-push
    /// then gives every texel the one value there is.
    #[test]
    fn one_splat_fills_the_tile() {
        let mut t = tiles(8, 2, Channel::Normal);
        let n = normalize_or([0.3, -0.2, 0.9], [0.0; 3]);
        let sp = Splat {
            tri: 1,
            u: 2.5 / 8.0,
            v: 4.5 / 8.0,
            value: n,
        };
        let bounds = t.shard_bounds(2);
        let mut buckets = vec![Vec::new(); bounds.len() - 1];
        let shard = bounds
            .windows(2)
            .position(|w| (w[0]..w[1]).contains(&1))
            .unwrap();
        buckets[shard].push(sp);
        t.apply(&bounds, &[buckets]);
        assert_eq!(t.acc[64 + 4 * 8 + 2], [n[0], n[1], n[2], 1.0]);
        let vn = |_: u32, _: f32, _: f32| [0.0, 0.0, 1.0];
        let fr = |_: u32| [Vec3::X, Vec3::Y, Vec3::Z];
        let stats = t.fill(&vn, &fr);
        let texels = t.encode_page(&[0, 1]);
        assert_eq!(stats.tiles, 2);
        assert_eq!(stats.empty_tiles, 1);
        assert_eq!(stats.texels_hit, 1);
        assert_eq!(stats.texels_triangle, 2 * 36);
        let d = decode_all(&texels);
        assert!(
            d[..64].iter().all(|x| (x[2] - 1.0).abs() < 1e-4),
            "empty tile: vertex normals"
        );
        for x in &d[64..] {
            let dot: f32 = (0..3).map(|k| x[k] * n[k]).sum();
            assert!(dot > 1.0 - 1e-6, "{x:?}");
        }
    }

    /// Pull-push keeps measured texels (weight >= 1) exactly and fills a hole
    /// between two values with values between them.
    #[test]
    fn pull_push_keeps_data_and_interpolates_holes() {
        let r = 8;
        let mut acc = vec![[0.0f32; 4]; r * r];
        for y in 0..r {
            acc[y * r] = [0.0, 0.0, 2.0, 2.0];
            acc[y * r + r - 1] = [4.0, 0.0, 0.0, 1.0];
        }
        let f = pulled(&acc, r).unwrap();
        for y in 0..r {
            assert_eq!(f[y * r][2], 1.0);
            assert_eq!(f[y * r + r - 1][0], 4.0);
            for x in 1..r - 1 {
                let v = f[y * r + x];
                assert!(
                    v[0] > 0.0 && v[0] < 4.0 && v[2] > 0.0 && v[2] < 1.0,
                    "{v:?}"
                );
            }
            assert!(
                f[y * r + 1][0] < f[y * r + 6][0],
                "monotone across the hole"
            );
        }
        assert!(pulled(&[[0.0; 4]; 9], 3).is_none());
        // Odd sizes and 1 x 1.
        let mut acc = vec![[0.0f32; 4]; 25];
        acc[24] = [1.0, 2.0, 3.0, 0.5];
        assert!(pulled(&acc, 5)
            .unwrap()
            .iter()
            .all(|v| *v == [2.0, 4.0, 6.0]));
        assert_eq!(pulled(&[[1.0, 1.0, 1.0, 4.0]], 1).unwrap(), vec![[0.25; 3]]);
    }

    /// Heights of a tilted plane `h = 0.5 u` give its normal everywhere.
    #[test]
    fn heights_give_the_gradient_normal() {
        let r = 8u16;
        let mut t = tiles(r, 1, Channel::Height);
        let mut list = Vec::new();
        for y in 0..r {
            for x in 0..r {
                let (u, v) = ((x as f32 + 0.5) / 8.0, (y as f32 + 0.5) / 8.0);
                list.push(Splat {
                    tri: 0,
                    u,
                    v,
                    value: [0.5 * u, 0.0, 0.0],
                });
            }
        }
        let bounds = t.shard_bounds(1);
        t.apply(&bounds, &[vec![list]]);
        let vn = |_: u32, _: f32, _: f32| [0.0, 0.0, 1.0];
        let fr = |_: u32| [Vec3::X, Vec3::Y, Vec3::Z];
        t.fill(&vn, &fr);
        let texels = t.encode_page(&[0]);
        let want = Vec3::new(-0.5, 0.0, 1.0).normalize();
        for n in decode_all(&texels) {
            assert!(Vec3::from(n).dot(want) > 1.0 - 1e-5, "{n:?}");
        }
    }
}
