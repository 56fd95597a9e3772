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
//!
//! The files: `accumulate` applies splats to a range of tiles; `fill` is
//! the pull-push diffusion; `stitch` evens out the seams between smooth
//! neighbours, with the mesh adjacency it walks; `encode` turns the filled
//! tiles into OCT16 texels. This file holds the types they share.

mod accumulate;
mod encode;
mod fill;
mod stitch;
#[cfg(test)]
mod tests;

pub use accumulate::TileRange;
pub(crate) use stitch::{adjacency, smooth};

use super::layout::Layout;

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

/// The accumulation buffer of every tile.
pub struct Tiles {
    pub layout: Layout,
    pub channel: Channel,
    acc: Vec<[f32; 4]>,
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
