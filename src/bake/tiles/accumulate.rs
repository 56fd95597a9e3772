//! Accumulation: a [`TileRange`] owns the accumulators of a run of
//! consecutive triangles' tiles (disjoint texels, so ranges are applied on
//! different threads without locks) and adds [`Splat`]s to them with
//! bilinear weights, tile by tile, prefetching the texels ahead. Memory: a
//! sorted copy of the splats being applied; the texels are the caller's.

use super::{Layout, Splat};

const EMPTY_SPLAT: Splat = Splat {
    tri: 0,
    u: 0.0,
    v: 0.0,
    value: [0.0; 3],
};

/// The accumulators of the triangles `first..end` (see
/// [`Tiles::ranges_mut`](super::Tiles::ranges_mut)).
pub struct TileRange<'a> {
    pub(super) layout: &'a Layout,
    pub(super) first: u32,
    pub(super) end: u32,
    /// Texel offset of `texels[0]` in the whole layout.
    pub(super) base: u64,
    pub(super) texels: &'a mut [[f32; 4]],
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
                        crate::bake::prefetch(texel);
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

/// `x.floor()` for finite `x` within the `i32` range, without the libm call
/// `floor` is on the x86-64 baseline, from a single truncation: each `as`
/// from a float saturates, which costs a few instructions, and the float
/// floor converted twice more per axis (fewer instructions a splat by
/// callgrind of `examples/apply_throughput`). Beyond that range the truncation saturates, and a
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
pub(super) fn footprint(r: usize, sp: &Splat) -> Option<(i64, i64, f32, f32)> {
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
/// prefetch); spread over the splats, it costs less, and these two values
/// were the fastest of those tried with `examples/apply_throughput`
/// (docs/bake.md, "Figures behind the constants").
const PREFETCH_TEXELS: usize = 1024;
const PREFETCH_LINES: usize = 2;

/// Bilinear splat of `sp` into an `r x r` tile: the four texels around
/// it, those outside the tile with a zero weight on the nearest inside
/// (no branch on where the splat falls: a clipped path for the footprints
/// that cross the tile's sides took a sizeable share of the application's
/// samples in `examples/apply_throughput`). The sums are those of the four
/// positive weights alone: adding a zero leaves a sum as it was, but a
/// `-0.0` that a positive zero makes `+0.0` (the same normal once encoded).
#[inline(always)]
pub(super) fn splat_into(tile: &mut [[f32; 4]], r: usize, sp: &Splat) {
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
