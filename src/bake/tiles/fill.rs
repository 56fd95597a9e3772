//! Hole filling: [`Tiles::fill`] runs pull-push diffusion (see the module
//! documentation of [`super`]) tile by tile on the rayon pool, turning
//! accumulated sums into a value for every texel of a tile that received
//! any splat. Memory: per filling thread one [`Scratch`] of the coarser
//! levels, `16 x R^2 / 3` bytes, and for heights `4 R^2` bytes more.

use glam::Vec3;

use crate::format::tiles::sample::normalize_or;

use super::{split_tiles, Channel, FillStats, Tiles};

impl Tiles {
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

/// The most pull-push levels of a tile (`R <= 65535`: 17 halvings to 1).
const MAX_LEVELS: usize = 18;

/// Pull-push in place over one tile's accumulated `(sum, weight)` texels:
/// afterwards `acc[i][0..3]` is texel `i`'s mean value, holes filled (see
/// the module documentation). `false`, with `acc` untouched, when no texel
/// has any weight (or `acc` is not `r x r`). `levels` holds the coarser
/// levels, as `(mean, confidence)`; level 0 lives in `acc` itself.
pub(super) fn pull_push(acc: &mut [[f32; 4]], r: usize, levels: &mut Vec<[f32; 4]>) -> bool {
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
