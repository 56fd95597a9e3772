//! Stitching: [`Tiles::stitch`] walks the mesh adjacency ([`adjacency`])
//! and, along each edge shared by two triangles whose normals agree
//! ([`smooth`]), makes the edge texels of both tiles agree, reading each
//! side's field bilinearly across the edge. Memory: the adjacency, 12
//! bytes a triangle, and the blended values of the edge texels (4 bytes
//! each) until they are written; one rayon task per tile in both phases.

use glam::Vec3;

use crate::format::oct;
use crate::format::tiles::sample::normalize_or;

use super::{split_tiles, Tiles};

impl Tiles {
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
pub(super) fn stitch_plan(
    r: usize,
    adj: &[u32],
    stitch: impl Fn(u32) -> bool,
    plan: &mut Vec<(u32, u32)>,
) {
    plan.clear();
    for (k, &b) in adj.iter().enumerate() {
        if stitch(b) {
            edge_texels(r, k, |s, t| plan.push(((t * r + s) as u32, b)));
        }
    }
    plan.sort_unstable();
}

/// Calls `f(s, t)` for each such texel, row by row.
pub(super) fn edge_texels(r: usize, k: usize, mut f: impl FnMut(usize, usize)) {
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
