//! The tiles being baked: accumulation of splats, hole filling by pull-push
//! diffusion, and the finished OCT16 texels.
//!
//! Input: [`Splat`]s (a triangle, continuous texel coordinates and a value:
//! a normal, or a height above the triangle's plane). Output: per tile,
//! `R x R` unit object-space normals, OCT16-encoded as the format stores
//! them. Memory: [`super::layout::ACCUMULATOR_BYTES`] (16) per texel, plus
//! per filling thread one pull-push pyramid of `16 x 4/3 R^2` bytes.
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
//! the data itself, because a point within 1.5 texels of an edge is
//! splatted into the neighbouring tile as well ([`super::locate`]); the
//! bake measures how well the two sides agree. A tile that received no
//! splat falls back to the triangle's interpolated vertex normals.

use glam::Vec3;

use crate::format::oct;

use super::layout::Layout;
use super::sample::normalize_or;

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
        let n = layout.texels() as usize;
        Tiles {
            layout,
            channel,
            acc: vec![[0.0; 4]; n],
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
    /// splats for shard `s` of `bounds`. One rayon task per shard.
    pub fn apply(&mut self, bounds: &[u32], buckets: &[Vec<Vec<Splat>>]) {
        use rayon::prelude::*;
        let layout = &self.layout;
        let mut rest: &mut [[f32; 4]] = &mut self.acc;
        let mut parts = Vec::with_capacity(bounds.len());
        for w in bounds.windows(2) {
            let len = (layout.offset[w[1] as usize] - layout.offset[w[0] as usize]) as usize;
            let (a, b) = rest.split_at_mut(len.min(rest.len()));
            parts.push((w[0], a));
            rest = b;
        }
        parts
            .par_iter_mut()
            .enumerate()
            .for_each(|(s, (first, texels))| {
                let base = layout.offset[*first as usize];
                for chunk in buckets {
                    let Some(list) = chunk.get(s) else { continue };
                    for sp in list {
                        let t = sp.tri as usize;
                        let r = usize::from(layout.res[t]);
                        let start = (layout.offset[t] - base) as usize;
                        if let Some(tile) = texels.get_mut(start..start + r * r) {
                            splat_into(tile, r, sp);
                        }
                    }
                }
            });
    }

    /// Fills and encodes the tiles of one page, in slot order. `vertex_normal`
    /// gives a triangle's interpolated vertex normal at `(u, v)` (for empty
    /// tiles); `frame` its `(e1, e2, n)` (for heights).
    pub fn finish_page(
        &self,
        triangles: &[u32],
        vertex_normal: &(dyn Fn(u32, f32, f32) -> [f32; 3] + Sync),
        frame: &(dyn Fn(u32) -> [Vec3; 3] + Sync),
    ) -> (Vec<[u16; 2]>, FillStats) {
        use rayon::prelude::*;
        let per_tile: Vec<(Vec<[u16; 2]>, FillStats)> = triangles
            .par_iter()
            .map(|&t| self.finish_tile(t, vertex_normal, frame))
            .collect();
        let mut out = Vec::new();
        let mut stats = FillStats::default();
        for (texels, s) in per_tile {
            out.extend(texels);
            stats.tiles += s.tiles;
            stats.empty_tiles += s.empty_tiles;
            stats.texels += s.texels;
            stats.texels_hit += s.texels_hit;
            stats.texels_triangle += s.texels_triangle;
        }
        (out, stats)
    }

    fn finish_tile(
        &self,
        t: u32,
        vertex_normal: &(dyn Fn(u32, f32, f32) -> [f32; 3] + Sync),
        frame: &(dyn Fn(u32) -> [Vec3; 3] + Sync),
    ) -> (Vec<[u16; 2]>, FillStats) {
        let ti = t as usize;
        let r = usize::from(self.layout.res[ti]);
        let start = self.layout.offset[ti] as usize;
        let acc = self.acc.get(start..start + r * r).unwrap_or(&[]);
        let mut stats = FillStats {
            tiles: 1,
            texels: (r * r) as u64,
            ..Default::default()
        };
        for y in 0..r {
            for x in 0..r {
                if (x + y + 1) as f32 <= r as f32 {
                    stats.texels_triangle += 1;
                    if acc.get(y * r + x).is_some_and(|a| a[3] > 0.0) {
                        stats.texels_hit += 1;
                    }
                }
            }
        }
        let centre = |i: usize| (i as f32 + 0.5) / r as f32;
        let filled = if acc.len() == r * r {
            pull_push(acc, r)
        } else {
            None
        };
        let Some(field) = filled else {
            stats.empty_tiles = 1;
            let texels = (0..r * r)
                .map(|i| {
                    let (u, v) = (centre(i % r), centre(i / r));
                    // Padding texels take the normal of the nearest point of
                    // the diagonal, which continues the field across it.
                    let s = (u + v).max(1.0);
                    oct::encode(vertex_normal(t, u / s, v / s))
                })
                .collect();
            return (texels, stats);
        };
        let texels = match self.channel {
            Channel::Normal => field
                .iter()
                .map(|n| oct::encode(normalize_or(*n, [0.0, 0.0, 1.0])))
                .collect(),
            Channel::Height => {
                let [e1, e2, n] = frame(t);
                let h = |x: usize, y: usize| field[y.min(r - 1) * r + x.min(r - 1)][0];
                let rf = r as f32;
                (0..r * r)
                    .map(|i| {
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
                        oct::encode(normalize_or(du.cross(dv).into(), n.into()))
                    })
                    .collect()
            }
        };
        (texels, stats)
    }
}

/// Bilinear splat of `sp` into an `r x r` tile.
#[inline]
fn splat_into(tile: &mut [[f32; 4]], r: usize, sp: &Splat) {
    let x = sp.u * r as f32 - 0.5;
    let y = sp.v * r as f32 - 0.5;
    if !(x.is_finite() && y.is_finite()) {
        return;
    }
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
        for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
            let (sx, sy) = (x0 + dx, y0 + dy);
            let w = wx * wy;
            if sx < 0 || sy < 0 || sx >= r as i64 || sy >= r as i64 || w <= 0.0 {
                continue;
            }
            if let Some(a) = tile.get_mut(sy as usize * r + sx as usize) {
                a[0] += w * sp.value[0];
                a[1] += w * sp.value[1];
                a[2] += w * sp.value[2];
                a[3] += w;
            }
        }
    }
}

/// Pull-push over one tile's accumulated `(sum, weight)` texels: the mean
/// value of every texel, holes filled (see the module documentation).
/// `None` when no texel has any weight.
fn pull_push(acc: &[[f32; 4]], r: usize) -> Option<Vec<[f32; 3]>> {
    // Level 0: means and confidences.
    let mut levels: Vec<(usize, Vec<([f32; 3], f32)>)> = vec![(
        r,
        acc.iter()
            .map(|a| {
                if a[3] > 0.0 {
                    ([a[0] / a[3], a[1] / a[3], a[2] / a[3]], a[3].min(1.0))
                } else {
                    ([0.0; 3], 0.0)
                }
            })
            .collect(),
    )];
    // Pull.
    while levels.last().is_some_and(|(n, _)| *n > 1) {
        let (n, fine) = levels.last()?;
        let m = n.div_ceil(2);
        let mut coarse = vec![([0.0f32; 3], 0.0f32); m * m];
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
                    if cx < *n && cy < *n {
                        let (v, cw) = fine[cy * n + cx];
                        for k in 0..3 {
                            sum[k] += cw * v[k];
                        }
                        w += cw;
                    }
                }
                if w > 0.0 {
                    coarse[y * m + x] = (sum.map(|s| s / w), w.min(1.0));
                }
            }
        }
        levels.push((m, coarse));
    }
    if levels.last()?.1.first()?.1 <= 0.0 {
        return None;
    }
    // Push.
    for l in (0..levels.len() - 1).rev() {
        let (coarse_n, coarse) = {
            let (n, c) = &levels[l + 1];
            (*n, c.clone())
        };
        let (n, fine) = &mut levels[l];
        let n = *n;
        for y in 0..n {
            for x in 0..n {
                let (v, w) = fine[y * n + x];
                if w >= 1.0 {
                    continue;
                }
                // Fine texel centre in coarse texel units.
                let up = upsample(
                    &coarse,
                    coarse_n,
                    (x as f32 + 0.5) / 2.0 - 0.5,
                    (y as f32 + 0.5) / 2.0 - 0.5,
                );
                let mut out = [0.0f32; 3];
                for k in 0..3 {
                    out[k] = w * v[k] + (1.0 - w) * up[k];
                }
                fine[y * n + x] = (out, 1.0);
            }
        }
    }
    Some(
        levels
            .swap_remove(0)
            .1
            .into_iter()
            .map(|(v, _)| v)
            .collect(),
    )
}

/// Bilinear sample of a filled level at texel coordinates `(x, y)`, clamped.
fn upsample(level: &[([f32; 3], f32)], n: usize, x: f32, y: f32) -> [f32; 3] {
    let last = (n - 1) as f32;
    let (x, y) = (x.clamp(0.0, last), y.clamp(0.0, last));
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as usize, y0 as usize);
    let (x1, y1) = ((x0 + 1).min(n - 1), (y0 + 1).min(n - 1));
    let at = |x: usize, y: usize| level[y * n + x].0;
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
        let (texels, stats) = t.finish_page(&[0, 1], &vn, &fr);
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
        let f = pull_push(&acc, r).unwrap();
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
        assert!(pull_push(&vec![[0.0; 4]; 9], 3).is_none());
        // Odd sizes and 1 x 1.
        let mut acc = vec![[0.0f32; 4]; 25];
        acc[24] = [1.0, 2.0, 3.0, 0.5];
        assert!(pull_push(&acc, 5)
            .unwrap()
            .iter()
            .all(|v| *v == [2.0, 4.0, 6.0]));
        assert_eq!(
            pull_push(&[[1.0, 1.0, 1.0, 4.0]], 1).unwrap(),
            vec![[0.25; 3]]
        );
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
        let (texels, _) = t.finish_page(&[0], &vn, &fr);
        let want = Vec3::new(-0.5, 0.0, 1.0).normalize();
        for n in decode_all(&texels) {
            assert!(Vec3::from(n).dot(want) > 1.0 - 1e-5, "{n:?}");
        }
    }
}
