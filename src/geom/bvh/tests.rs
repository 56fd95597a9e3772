//! Tests of the triangle tree against brute force, on both kernels.

use super::batch::IN_FLIGHT;
use super::*;

/// splitmix64, uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Small random triangles in a 10-unit cube, overlapping and
/// intersecting; every vertex coordinate is a multiple of 1/64 so that
/// rays can start exactly on box planes.
fn soup(n: usize, seed: u64) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut rng = Rng(seed);
    let snap = |x: f32| (x * 64.0).round() / 64.0;
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for i in 0..n {
        let c = [0, 1, 2].map(|_| rng.f32() * 10.0);
        for _ in 0..3 {
            pos.push([0, 1, 2].map(|a| snap(c[a] + rng.f32() - 0.5)));
        }
        let b = 3 * i as u32;
        tris.push([b, b + 1, b + 2]);
    }
    (pos, tris)
}

/// Copies of `bvh` forced onto the four-lane SSE (or portable) path.
fn portable(bvh: &Bvh) -> Bvh {
    let mut b = bvh.clone();
    b.avx2 = false;
    b
}

/// Rays of every kind the traversal special-cases: general ones,
/// directions with one or two zero components (infinite inverses),
/// negative zeros, and origins lying exactly on vertex coordinates
/// (hence on box planes, where a zero component gives `0 * inf`).
fn rays(pos: &[[f32; 3]], count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|i| {
            let mut o = [0, 1, 2].map(|_| rng.f32() * 10.0);
            let mut d = [0, 1, 2].map(|_| rng.f32() - 0.5);
            match i % 5 {
                1 => d[i % 3] = 0.0,
                2 => {
                    d[i % 3] = -0.0;
                    d[(i + 1) % 3] = 0.0;
                }
                3 => o = pos[(i * 7) % pos.len()],
                4 => {
                    o[i % 3] = pos[(i * 11) % pos.len()][i % 3];
                    d[i % 3] = 0.0;
                }
                _ => {}
            }
            Ray { origin: o, dir: d }
        })
        .collect()
}

fn sorted(hits: &[RayHit]) -> Vec<(u32, u32, u32, u32)> {
    let mut v: Vec<_> = hits
        .iter()
        .map(|h| (h.tri, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()))
        .collect();
    v.sort_unstable();
    v
}

/// The portable path on its own against brute force (one
/// single-triangle tree per triangle, also portable), and, where this
/// CPU has AVX2, the AVX2 path against the portable one bit for bit:
/// the AVX2 kernels must be the same arithmetic in wider registers.
#[test]
fn portable_and_avx2_paths_agree_with_brute_force() {
    let (pos, tris) = soup(1500, 3);
    let bvh = Bvh::build(&pos, &tris).unwrap();
    // Which kernels this run compares (issue 22, item 24): shown with
    // `--nocapture`, and by the test's failure message otherwise.
    eprintln!(
        "kernels compared: ray traversal portable (SSE) against brute force{}",
        if bvh.avx2 {
            ", AVX2 against portable"
        } else {
            "; no AVX2+FMA on this CPU, AVX2 path not run"
        }
    );
    let sse = portable(&bvh);
    let singles: Vec<Bvh> = tris
        .iter()
        .map(|t| portable(&Bvh::build(&pos, std::slice::from_ref(t)).unwrap()))
        .collect();
    let (mut all_sse, mut all_avx) = (Vec::new(), Vec::new());
    let mut hit_rays = 0;
    for ray in rays(&pos, 400, 4) {
        let tmax = 20.0;
        let brute: Vec<RayHit> = singles
            .iter()
            .filter_map(|one| one.intersect(&ray, tmax))
            .collect();
        let bmin = brute.iter().map(|h| h.t).fold(f32::INFINITY, f32::min);
        sse.all_hits(&ray, tmax, &mut all_sse);
        assert_eq!(all_sse.len(), brute.len(), "all_hits {ray:?}");
        match sse.intersect(&ray, tmax) {
            Some(h) => {
                hit_rays += 1;
                assert_eq!(h.t.to_bits(), bmin.to_bits(), "{ray:?}");
                assert!(sse.occluded(&ray, tmax));
            }
            None => {
                assert!(brute.is_empty(), "{ray:?}");
                assert!(!sse.occluded(&ray, tmax));
            }
        }
        if bvh.avx2 {
            assert_eq!(bvh.intersect(&ray, tmax), sse.intersect(&ray, tmax));
            assert_eq!(bvh.occluded(&ray, tmax), sse.occluded(&ray, tmax));
            bvh.all_hits(&ray, tmax, &mut all_avx);
            assert_eq!(sorted(&all_avx), sorted(&all_sse));
        }
    }
    assert!(hit_rays > 50, "test rays should hit: {hit_rays}");
}

/// The batch entry points trace several rays at once but take each
/// ray's steps in the same order as the one-ray ones, so they must
/// give the same answers bit for bit, on both paths; the rays are more
/// than [`IN_FLIGHT`] and not a multiple of it, so that lanes are
/// refilled and some run dry first.
#[test]
fn batch_queries_equal_single_ray_queries() {
    let (pos, tris) = soup(1500, 5);
    let bvh = Bvh::build(&pos, &tris).unwrap();
    let rays = rays(&pos, 4 * IN_FLIGHT * 25 + 3, 6);
    let tmax = 20.0;
    for tree in [portable(&bvh), bvh.clone()] {
        let mut hits = vec![None; rays.len()];
        tree.intersect_many(&rays, tmax, &mut hits);
        let mut occ = vec![false; rays.len()];
        tree.occluded_many(&rays, tmax, &mut occ);
        for (i, ray) in rays.iter().enumerate() {
            assert_eq!(hits[i], tree.intersect(ray, tmax), "{ray:?}");
            assert_eq!(occ[i], tree.occluded(ray, tmax), "{ray:?}");
        }
        assert!(hits.iter().filter(|h| h.is_some()).count() > 50);
        // A shorter output slice takes the first answers only.
        let mut few = vec![None; 7];
        tree.intersect_many(&rays, tmax, &mut few);
        assert_eq!(few[..], hits[..7]);
    }
    let empty = Bvh::build(&[], &[]).unwrap();
    let mut hits = vec![
        Some(RayHit {
            tri: 0,
            t: 1.0,
            u: 0.0,
            v: 0.0
        });
        3
    ];
    empty.intersect_many(&rays[..3], tmax, &mut hits);
    assert_eq!(hits, vec![None; 3]);
}

/// The deep-tree stack (see [`stack_fits`]) on the portable path:
/// triangles in the planes `x = 1.08^i` give a tree past the depth
/// cap; from between planes `k` and `k + 1` along +x the first hit is
/// plane `k + 1` and every plane beyond is hit.
#[test]
fn portable_path_deep_tree() {
    let n = 1000;
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for i in 0..n {
        let x = 1.08f32.powi(i);
        let b = pos.len() as u32;
        pos.extend([[x, -1.0, -1.0], [x, 2.0, -1.0], [x, -1.0, 2.0]]);
        tris.push([b, b + 1, b + 2]);
    }
    let bvh = Bvh::build(&pos, &tris).unwrap();
    assert!(!stack_fits(SHALLOW, bvh.depth()), "depth {}", bvh.depth());
    let sse = portable(&bvh);
    let mut all = Vec::new();
    for k in (0..n - 1).step_by(7) {
        let ray = Ray {
            origin: [1.08f32.powi(k) * 1.04, 0.1, 0.2],
            dir: [1.0, 0.0, 0.0],
        };
        let hit = sse.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(hit.tri, k as u32 + 1);
        // The batch entry points fall back to one ray at a time here.
        let mut many = [None];
        sse.intersect_many(&[ray], f32::INFINITY, &mut many);
        assert_eq!(many[0], Some(hit));
        let mut occ = [false];
        bvh.occluded_many(&[ray], f32::INFINITY, &mut occ);
        assert!(occ[0]);
        sse.all_hits(&ray, f32::INFINITY, &mut all);
        assert_eq!(all.len(), (n - 1 - k) as usize);
        if bvh.avx2 {
            assert_eq!(bvh.intersect(&ray, f32::INFINITY), Some(hit));
        }
    }
}
