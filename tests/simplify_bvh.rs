//! The triangle tree against brute force: nearest points and ray hits on a
//! random triangle soup (overlapping, intersecting, degenerate triangles).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

mod simplify_support;

use ivga::geom::bvh::{Bvh, Ray};
use simplify_support::Rng;

fn soup(n: usize, seed: u64) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut rng = Rng(seed);
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for i in 0..n {
        let c = [rng.f64(), rng.f64(), rng.f64()].map(|x| (x * 10.0) as f32);
        for _ in 0..3 {
            pos.push([0, 1, 2].map(|a| c[a] + (rng.f64() as f32 - 0.5)));
        }
        let b = 3 * i as u32;
        tris.push([b, b + 1, b + 2]);
    }
    // A zero-area triangle and an exact duplicate.
    pos.extend([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 3.0, 3.0]]);
    let b = pos.len() as u32 - 3;
    tris.push([b, b + 1, b + 2]);
    tris.push(tris[0]);
    (pos, tris)
}

fn closest_brute(pos: &[[f32; 3]], tris: &[[u32; 3]], p: [f32; 3]) -> f32 {
    tris.iter()
        .map(|t| {
            let v = t.map(|i| pos[i as usize]);
            let tri = [v[0], sub(v[1], v[0]), sub(v[2], v[0])];
            let (q, _) = ivga::geom::triangle::closest_on_triangle(p, &tri);
            let d = sub(q, p);
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        })
        .fold(f32::INFINITY, f32::min)
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[test]
fn nearest_matches_brute_force() {
    let (pos, tris) = soup(3000, 11);
    let bvh = Bvh::build(&pos, &tris).unwrap();
    let mut rng = Rng(12);
    for _ in 0..300 {
        let p = [rng.f64(), rng.f64(), rng.f64()].map(|x| (x * 12.0 - 1.0) as f32);
        let want = closest_brute(&pos, &tris, p);
        let hit = bvh.nearest(p, f32::INFINITY).unwrap();
        assert!(
            (hit.dist2 - want).abs() <= 1e-5 * want.max(1.0),
            "{} vs {want}",
            hit.dist2
        );
        // The hit point is the barycentric combination of the triangle.
        let v = tris[hit.tri as usize].map(|i| pos[i as usize]);
        for a in 0..3 {
            let x = hit.bary[0] * v[0][a] + hit.bary[1] * v[1][a] + hit.bary[2] * v[2][a];
            assert!((x - hit.point[a]).abs() < 1e-4);
        }
        // A radius just below the true distance finds nothing.
        if want > 1e-6 {
            assert!(bvh.nearest(p, want.sqrt() * 0.999).is_none());
        }
    }
}

#[test]
fn rays_match_brute_force() {
    let (pos, tris) = soup(3000, 13);
    let bvh = Bvh::build(&pos, &tris).unwrap();
    // Brute force: one single-triangle tree per input triangle.
    let singles: Vec<Bvh> = tris
        .iter()
        .map(|t| Bvh::build(&pos, std::slice::from_ref(t)).unwrap())
        .collect();
    let mut rng = Rng(14);
    let mut hits_seen = 0;
    let mut all = Vec::new();
    let rays: Vec<Ray> = (0..500)
        .map(|_| {
            let o = [rng.f64(), rng.f64(), rng.f64()].map(|x| (x * 10.0) as f32);
            let d = [rng.f64() - 0.5, rng.f64() - 0.5, rng.f64() - 0.5].map(|x| x as f32);
            Ray { origin: o, dir: d }
        })
        .collect();
    let tmax = 30.0;
    // The batch entry points, checked against brute force below.
    let mut many = vec![None; rays.len()];
    bvh.intersect_many(&rays, tmax, &mut many);
    let mut many_occluded = vec![false; rays.len()];
    bvh.occluded_many(&rays, tmax, &mut many_occluded);
    for (k, &ray) in rays.iter().enumerate() {
        bvh.all_hits(&ray, tmax, &mut all);
        let want = all.iter().map(|h| h.t).fold(f32::INFINITY, f32::min);
        let mut brute = Vec::new();
        for (i, one) in singles.iter().enumerate() {
            if let Some(h) = one.intersect(&ray, tmax) {
                brute.push((i, h.t));
            }
        }
        assert_eq!(brute.len(), all.len(), "all_hits misses some");
        let bmin = brute.iter().map(|h| h.1).fold(f32::INFINITY, f32::min);
        assert_eq!(bmin.to_bits(), want.to_bits());
        assert_eq!(
            many[k].map(|h| h.t.to_bits()),
            (!brute.is_empty()).then_some(bmin.to_bits())
        );
        assert_eq!(many_occluded[k], !brute.is_empty());
        match bvh.intersect(&ray, tmax) {
            Some(h) => {
                hits_seen += 1;
                assert_eq!(h.t, bmin);
                assert!(bvh.occluded(&ray, tmax));
                assert!(
                    !bvh.occluded(&ray, h.t * 0.999) || brute.iter().any(|b| b.1 < h.t * 0.999)
                );
            }
            None => {
                assert!(brute.is_empty());
                assert!(!bvh.occluded(&ray, tmax));
            }
        }
    }
    assert!(
        hits_seen > 50,
        "test rays should hit something: {hits_seen}"
    );
}

#[test]
fn bad_indices_and_empty_input() {
    let err = Bvh::build(&[[0.0; 3]], &[[0, 1, 2]])
        .unwrap_err()
        .to_string();
    assert!(err.contains("refers to vertex 1"), "{err}");
    let empty = Bvh::build(&[], &[]).unwrap();
    assert!(empty.nearest([0.0; 3], 1.0).is_none());
    assert!(empty
        .intersect(
            &Ray {
                origin: [0.0; 3],
                dir: [1.0, 0.0, 0.0]
            },
            1.0
        )
        .is_none());
    let err = Bvh::build(&[[f32::NAN, 0.0, 0.0]], &[])
        .unwrap_err()
        .to_string();
    assert!(err.contains("non-finite"), "{err}");
}

/// Triangles in the planes `x = 1.08^i`: the SAH peels a few off the far
/// end at each split, so the tree is far deeper than usual (past the depth
/// cap, where halving by index takes over), and queries take the large
/// stack.
/// Ray and nearest answers must still be those of brute force.
#[test]
fn deep_tree_matches_brute_force() {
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
    assert!(bvh.depth() > 21, "tree not deep: {}", bvh.depth());
    let singles: Vec<Bvh> = tris
        .iter()
        .map(|t| Bvh::build(&pos, std::slice::from_ref(t)).unwrap())
        .collect();
    let mut all = Vec::new();
    for k in 0..n - 1 {
        // From between planes k and k + 1, along +x: the first hit is
        // plane k + 1, and every plane beyond is hit too.
        let ray = Ray {
            origin: [1.08f32.powi(k) * 1.04, 0.1, 0.2],
            dir: [1.0, 0.0, 0.0],
        };
        let hit = bvh.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(hit.tri, k as u32 + 1);
        let want = singles[k as usize + 1]
            .intersect(&ray, f32::INFINITY)
            .unwrap();
        assert_eq!(hit.t.to_bits(), want.t.to_bits());
        bvh.all_hits(&ray, f32::INFINITY, &mut all);
        assert_eq!(all.len(), (n - 1 - k) as usize);
        // The point just behind plane k + 1 is nearest to it, while the
        // squared distances (up to (0.08 x)^2) stay finite in f32.
        let p = [1.08f32.powi(k + 1) * 0.999, 0.0, 0.0];
        if p[0] < 1e17 {
            let near = bvh.nearest(p, f32::INFINITY).unwrap();
            assert_eq!(near.tri, k as u32 + 1, "nearest from {p:?}");
        }
    }
}
