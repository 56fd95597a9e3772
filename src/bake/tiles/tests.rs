//! The tiles' tests: splats against a clipped reference, pull-push on
//! known fields, stitching plans, block encoding against scalar.

use super::super::layout::Resolution;
use super::accumulate::{footprint, splat_into};
use super::encode::encode_texels;
use super::fill::pull_push;
use super::stitch::{edge_texels, stitch_plan};
use super::*;
use crate::format::oct;
use crate::format::tiles::sample::normalize_or;
use glam::Vec3;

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
    pull_push(&mut a, r, &mut Vec::new()).then(|| a.iter().map(|x| [x[0], x[1], x[2]]).collect())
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
