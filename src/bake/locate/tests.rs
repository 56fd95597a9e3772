//! The locator's tests: the facing rule, seam targets against the splat
//! footprint, groups against single queries, the kernels against each
//! other and against brute force.

use super::grid::hash;
use super::seam::SEAM_SLACK;
use super::*;
use crate::bake::lcg;

/// Two parallel unit squares (z = 0 facing +z, z = 0.02 facing -z): a
/// thin part. Each triangle pair is CCW seen along its normal.
fn sheets() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let p = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 0.02],
        [1.0, 0.0, 0.02],
        [1.0, 1.0, 0.02],
        [0.0, 1.0, 0.02],
    ];
    let t = vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]];
    (p, t)
}

#[test]
fn facing_rule_picks_the_points_own_sheet() {
    let (p, t) = sheets();
    let l = Locator::new(&p, &t, &[8; 4], 0.25, 0.1).unwrap();
    // Nearer the top sheet, but facing down: belongs to the bottom one.
    let q = [0.7, 0.2, 0.015];
    let own = l.locate(q, Some([0.0, 0.0, 1.0])).unwrap().own;
    assert!(own.tri < 2, "{own:?}");
    assert!((own.height - 0.015).abs() < 1e-6);
    let plain = l.locate(q, None).unwrap().own;
    assert!(
        plain.tri >= 2,
        "without a normal the nearest wins: {plain:?}"
    );
    // Sideways normal: no sheet faces it.
    assert_eq!(
        l.locate(q, Some([1.0, 0.0, 0.0])).unwrap_err(),
        Miss::Facing
    );
    assert_eq!(l.locate([0.5, 0.5, 0.5], None).unwrap_err(), Miss::Far);
    assert_eq!(l.locate([50.0, 0.5, 0.0], None).unwrap_err(), Miss::Far);
}

/// More seam candidates than a group keeps rows for ([`MAX_ROWS`]): a
/// stack of identical triangles, every one a candidate for every
/// point. The nearest is the first in the list, the seam targets the
/// next [`MAX_SEAMS`], for every point of a full group alike and for
/// one point alone; nothing past the kept rows is read.
#[test]
fn more_seam_candidates_than_rows() {
    let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let t = vec![[0, 1, 2]; MAX_ROWS + 16];
    let l = Locator::new(&p, &t, &[8; MAX_ROWS + 16], 0.25, 0.1).unwrap();
    let mut q = l.querier();
    let mut group = PointGroup::default();
    let pts: Vec<[f32; 3]> = (0..PointGroup::CAPACITY)
        .map(|i| [0.1 + 0.002 * i as f32, 0.1, 0.01])
        .collect();
    for &pt in &pts {
        assert!(group.push(pt, Some([0.0, 0.0, 1.0])));
    }
    let key = l.cell_key(pts[0]);
    assert!(pts.iter().all(|&pt| l.cell_key(pt) == key));
    let mut out = [Targets::EMPTY; MAX_LANES];
    let answers = q.locate_group(key, &group, &mut out);
    for (i, (answer, got)) in answers.iter().zip(&out).enumerate() {
        assert_eq!(*answer, Ok(()), "point {i}");
        let alone = l.locate(pts[i], Some([0.0, 0.0, 1.0])).unwrap();
        assert_eq!(got.seam_count, MAX_SEAMS, "point {i}");
        assert_eq!(alone.seam_count, MAX_SEAMS, "point {i}");
        let ids = |t: &Targets| -> Vec<u32> {
            std::iter::once(&t.own)
                .chain(&t.seams[..t.seam_count])
                .map(|l| l.tri)
                .collect()
        };
        assert_eq!(ids(got), ids(&alone), "point {i}");
        let mut sorted = ids(got);
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), MAX_SEAMS + 1, "distinct: {:?}", ids(got));
        assert!((got.own.height - 0.01).abs() < 1e-6);
    }
}

/// The projection's tile coordinates satisfy `q = v0 + u e1 + v e2`, and
/// a point on the diagonal shared by two triangles reaches both tiles.
#[test]
fn tile_coordinates_and_seams() {
    let (p, t) = sheets();
    let l = Locator::new(&p, &t, &[8; 4], 0.25, 0.1).unwrap();
    let q = [0.6, 0.3, 0.01];
    let r = l.locate(q, Some([0.0, 0.0, 1.0])).unwrap();
    // Triangle 0 = (0,0,0) (1,0,0) (1,1,0): q = u (1,0) + v (1,1).
    assert_eq!(r.own.tri, 0);
    assert!((r.own.u - 0.3).abs() < 1e-6 && (r.own.v - 0.3).abs() < 1e-6);
    assert_eq!(r.seam_count, 0, "far from any edge");
    let r = l.locate([0.5, 0.505, 0.0], Some([0.0, 0.0, 1.0])).unwrap();
    assert_eq!(r.seam_count, 1);
    let tris = [r.own.tri, r.seams[0].tri];
    assert!(tris.contains(&0) && tris.contains(&1), "{tris:?}");
}

/// Whether a splat at tile coordinates `(u, v)` of an `r x r` tile
/// gives some texel of the tile a weight, and some texel that the
/// renderer reads from inside the triangle (`i + j <= r`): the
/// footprint of `tiles::splat_into`, spelt out.
fn splat_reaches(u: f32, v: f32, r: usize) -> (bool, bool) {
    let (x, y) = (u * r as f32 - 0.5, v * r as f32 - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (mut any, mut read) = (false, false);
    for (sy, wy) in [(y0, 1.0 - fy), (y0 + 1.0, fy)] {
        for (sx, wx) in [(x0, 1.0 - fx), (x0 + 1.0, fx)] {
            let inside = (0.0..r as f32).contains(&sx) && (0.0..r as f32).contains(&sy);
            if inside && wx * wy > 0.0 {
                any = true;
                read |= sx + sy <= r as f32;
            }
        }
    }
    (any, read)
}

/// On a flat mesh, by brute force over every triangle: a point is
/// splatted into each other tile whose texels (those the renderer
/// reads) its footprint reaches, and into no tile that its footprint
/// misses, but for the 1/64-texel rounding margin of the square's
/// sides.
#[test]
fn seam_targets_are_the_tiles_the_footprint_reaches() {
    let n = 8;
    let (p, t) = height_field(n, |_, _| 0.0);
    let r = 8usize;
    let cell = 1.0 / n as f32;
    let l = Locator::new(&p, &t, &vec![r as u16; t.len()], cell, cell).unwrap();
    let slack = l.max_dist2 * SEAM_SLACK * SEAM_SLACK;
    let mut rnd = lcg(4242);
    let (mut seams, mut reached) = (0, 0);
    for _ in 0..20000 {
        let q = Vec3::new(rnd(), rnd(), (rnd() - 0.5) * 0.01);
        let got = l.locate(q.into(), Some([0.0, 0.0, 1.0])).unwrap();
        let listed = &got.seams[..got.seam_count];
        for (id, tri) in l.tris.iter().enumerate() {
            let id = id as u32;
            if id == got.own.tri {
                continue;
            }
            let d = q - tri.v0;
            let (u, v) = (tri.a1.dot(d), tri.a2.dot(d));
            let (any, read) = splat_reaches(u, v, r);
            let near = tri.dist2(q) <= got.own.dist2 + slack;
            let seam = listed.iter().find(|s| s.tri == id);
            if read && near {
                reached += 1;
                assert!(
                    seam.is_some(),
                    "{q:?}: triangle {id} at ({u}, {v}) is reached but not a seam target"
                );
            }
            if let Some(s) = seam {
                seams += 1;
                let side = (0.5 + 1.0 / 64.0) / r as f32;
                let rim = (-side..-0.5 / r as f32).contains(&s.u)
                    || (-side..-0.5 / r as f32).contains(&s.v)
                    || (1.0 + 0.5 / r as f32..1.0 + side).contains(&s.u)
                    || (1.0 + 0.5 / r as f32..1.0 + side).contains(&s.v);
                assert!(
                    any || rim,
                    "{q:?}: seam target {id} at ({}, {}) reaches no texel",
                    s.u,
                    s.v
                );
            }
        }
    }
    // Both rules were exercised (13466 reached pairs and 13669 seam
    // targets when written: the others reach only padding texels
    // across the diagonal, or the rounding margin).
    assert!(
        reached > 10000 && seams >= reached,
        "{reached} reached, {seams} seam targets"
    );
}

/// The height field `z = h(x, y)` over the unit square, `n x n` squares
/// of two triangles each, CCW seen from +z.
fn height_field(n: u32, h: impl Fn(f32, f32) -> f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            p.push([x, y, h(x, y)]);
        }
    }
    let at = |i: u32, j: u32| j * (n + 1) + i;
    let mut t = Vec::new();
    for j in 0..n {
        for i in 0..n {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (p, t)
}

/// Against brute force on a bumpy height field: the located triangle
/// is at the least distance of all triangles (within rounding), and a
/// point is missed only when nothing is in reach.
/// A locator over the `n x n` height field `h` of the unit square,
/// with cells and reach of one grid step (returned), tiles of 8.
fn wavy_locator(n: u32, h: impl Fn(f32, f32) -> f32) -> (Locator, f32) {
    let (p, t) = height_field(n, h);
    let cell = 1.0 / n as f32;
    let l = Locator::new(&p, &t, &vec![8; t.len()], cell, cell).unwrap();
    (l, cell)
}

/// Points walked in `cell_order` through one `Querier` get the same
/// answers as one `locate` each; the order is a permutation that keeps
/// each cell's points together.
#[test]
fn querier_in_cell_order_matches_locate() {
    let h = |x: f32, y: f32| 0.05 * (6.0 * x).sin() * (4.0 * y).cos();
    let (l, cell) = wavy_locator(16, h);
    let mut rnd = lcg(777);
    let pts: Vec<([f32; 3], [f32; 3])> = (0..3000)
        .map(|_| {
            let (x, y) = (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1);
            let q = [x, y, h(x, y) + (rnd() - 0.5) * cell];
            (q, [rnd() - 0.5, rnd() - 0.5, 1.0])
        })
        .collect();
    let order = l.cell_order(pts.iter().map(|x| x.0));
    let mut seen: Vec<u32> = order.iter().map(|o| o.1).collect();
    seen.sort_unstable();
    assert_eq!(seen, (0..pts.len() as u32).collect::<Vec<_>>());
    // A cell's points are together, unless another cell shares the
    // 16 bits of hash the sort is on.
    let bits = |k: u64| hash(k, 48);
    let mut done = std::collections::HashSet::new();
    for w in order.windows(2) {
        if w[0].0 != w[1].0 && !done.insert(w[0].0) {
            assert!(
                order
                    .iter()
                    .any(|o| o.0 != w[0].0 && bits(o.0) == bits(w[0].0)),
                "cell {:x} split without a collision",
                w[0].0
            );
        }
    }
    assert!(done.len() > 100, "the points span many cells");
    // Walked in cell order a group at a time (as pass 2 does; the
    // groups are cut at cell changes and at sixteen points), each point
    // gets exactly its single-point answer, whatever the other lanes.
    let mut q = l.querier();
    let mut group = PointGroup::default();
    let mut out = [Targets::EMPTY; PointGroup::CAPACITY];
    let mut groups = 0;
    for run in order.chunk_by(|a, b| a.0 == b.0) {
        for part in run.chunks(PointGroup::CAPACITY) {
            group.clear();
            for (j, &(key, i)) in part.iter().enumerate() {
                let (pt, nm) = pts[i as usize];
                assert_eq!(key, l.cell_key(pt));
                // Every third point without its normal: lanes with and
                // without the facing test in one group.
                group.push(pt, (j % 3 != 2).then_some(nm));
            }
            groups += 1;
            let answers = q.locate_group(part[0].0, &group, &mut out);
            for (j, &(_, i)) in part.iter().enumerate() {
                let (pt, nm) = pts[i as usize];
                let one = l.locate(pt, (j % 3 != 2).then_some(nm));
                match answers[j] {
                    Ok(()) => {
                        let one = one.expect("both answer");
                        assert_eq!(one.own, out[j].own);
                        assert_eq!(
                            one.seams[..one.seam_count],
                            out[j].seams[..out[j].seam_count]
                        );
                    }
                    Err(m) => assert_eq!(one.err(), Some(m)),
                }
            }
        }
    }
    assert!(
        groups < pts.len() / 2,
        "groups hold several points: {groups}"
    );
}

/// A group refilled with fewer points, or from OCT16 codes, answers
/// for its own points only: the stale lanes of a larger earlier group
/// change nothing, and the codes decode as `oct::decode` does.
#[test]
fn refilled_and_encoded_groups() {
    let h = |x: f32, y: f32| 0.05 * (5.0 * x).sin() * (3.0 * y).cos();
    let (l, cell) = wavy_locator(12, h);
    let base = [0.41f32, 0.43];
    let key = l.cell_key([base[0], base[1], h(base[0], base[1])]);
    let mut rnd = lcg(5);
    let mut pts = Vec::new();
    while pts.len() < PointGroup::CAPACITY {
        let (x, y) = (
            base[0] + (rnd() - 0.5) * cell,
            base[1] + (rnd() - 0.5) * cell,
        );
        let p = [x, y, h(x, y) + (rnd() - 0.5) * 0.5 * cell];
        if l.cell_key(p) == key {
            let n = crate::format::oct::encode([rnd() - 0.5, rnd() - 0.5, 1.0]);
            pts.push((p, n));
        }
    }
    let mut q = l.querier();
    let mut group = PointGroup::default();
    let mut out = [Targets::EMPTY; PointGroup::CAPACITY];
    group.set_encoded(pts.iter().map(|&(p, n)| (p, Some(n))));
    assert!(group.is_full());
    let full = q.locate_group(key, &group, &mut out);
    assert!(full.iter().all(|a| a.is_ok()), "{full:?}");
    for keep in [1, 3, 5] {
        // Point 1 without a normal.
        group.set_encoded(
            pts.iter()
                .take(keep)
                .enumerate()
                .map(|(i, &(p, n))| (p, (i != 1).then_some(n))),
        );
        assert_eq!(group.len(), keep);
        let answers = q.locate_group(key, &group, &mut out);
        for (i, &(p, n)) in pts.iter().enumerate() {
            let normal = (i != 1).then(|| crate::format::oct::decode(n));
            if i >= keep {
                assert_eq!(answers[i], Err(Miss::Far), "lane {i} past {keep}");
                assert_eq!(group.normal(i), None);
                continue;
            }
            assert_eq!(
                group.normal(i).map(|m| m.map(f32::to_bits)),
                normal.map(|m| m.map(f32::to_bits))
            );
            let one = l.locate(p, normal).expect("near the surface");
            assert_eq!(answers[i], Ok(()));
            assert_eq!(one.own, out[i].own);
            assert_eq!(
                one.seams[..one.seam_count],
                out[i].seams[..out[i].seam_count]
            );
        }
    }
}

#[test]
fn matches_brute_force() {
    let n = 24;
    let h = |x: f32, y: f32| 0.05 * (7.0 * x).sin() * (5.0 * y).cos();
    let (p, t) = height_field(n, h);
    let cell = 1.0 / n as f32;
    let reach = 0.5 * cell;
    let l = Locator::new(&p, &t, &vec![8; t.len()], cell, reach).unwrap();
    let mut rnd = lcg(12345);
    for _ in 0..5000 {
        let (x, y) = (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1);
        let q = [x, y, h(x, y) + (rnd() - 0.5) * 2.0 * cell];
        let brute = t
            .iter()
            .map(|tri| {
                let v = tri.map(|i| Vec3::from(p[i as usize]));
                Tri::new(v[0], v[1], v[2], 0.0).dist2(Vec3::from(q))
            })
            .fold(f32::INFINITY, f32::min);
        match l.locate(q, None) {
            Ok(r) => assert!(
                (r.own.dist2 - brute).abs() <= 1e-6 * cell * cell + 1e-5 * brute,
                "{q:?}: {} vs brute {brute}",
                r.own.dist2
            ),
            Err(_) => assert!(
                brute > reach * reach * (1.0 - 1e-4),
                "{q:?}: missed at {brute}"
            ),
        }
    }
}

/// The AVX2 and AVX-512 kernels and the portable one give the same
/// answers, bit for bit, point by point and group by group (each
/// vector kernel is checked where the CPU runs it; on a CPU without
/// AVX2 the test checks only the portable kernel's determinism).
#[test]
fn vector_kernels_and_baseline_agree() {
    let h = |x: f32, y: f32| 0.08 * (9.0 * x).sin() * (6.0 * y).cos();
    let (fast, cell) = wavy_locator(16, h);
    let kernels = match Kernel::detect() {
        Kernel::Avx512 => vec![Kernel::Avx512, Kernel::Avx2],
        Kernel::Avx2 => vec![Kernel::Avx2],
        Kernel::Plain => vec![Kernel::Plain],
    };
    // Every kernel this CPU can run, against the plain one on the same
    // points (issue 22, item 24); `--nocapture` shows the list.
    eprintln!("kernels compared against Plain: {kernels:?}");
    let mut plain = fast.clone();
    plain.kernel = Kernel::Plain;
    for kernel in kernels {
        let mut fast = fast.clone();
        fast.kernel = kernel;
        let (mut qf, mut qp) = (fast.querier(), plain.querier());
        let mut group = PointGroup::default();
        let (mut out_f, mut out_p) = (
            [Targets::EMPTY; PointGroup::CAPACITY],
            [Targets::EMPTY; PointGroup::CAPACITY],
        );
        let mut rnd = lcg(99);
        let mut located = 0;
        for _ in 0..3000 {
            let (x, y) = (rnd() * 1.1 - 0.05, rnd() * 1.1 - 0.05);
            let q = [x, y, h(x, y) + (rnd() - 0.5) * cell];
            let normal = Some([rnd() - 0.5, rnd() - 0.5, 1.0]);
            // Whole groups too: the point and others of its cell,
            // every third without a normal (a full group, or one of
            // a random size).
            let key = fast.cell_key(q);
            group.clear();
            group.push(q, normal);
            let size = if rnd() < 0.5 {
                PointGroup::CAPACITY
            } else {
                1 + (rnd() * PointGroup::CAPACITY as f32) as usize
            };
            for i in 1..size.min(PointGroup::CAPACITY) * 4 {
                if group.len() >= size {
                    break;
                }
                let j = [
                    q[0] + (rnd() - 0.5) * cell,
                    q[1] + (rnd() - 0.5) * cell,
                    q[2],
                ];
                let n = Some([rnd() - 0.5, rnd() - 0.5, 1.0]).filter(|_| i % 3 != 0);
                if fast.cell_key(j) == key {
                    group.push(j, n);
                }
            }
            let ga = qf.locate_group(key, &group, &mut out_f);
            let gb = qp.locate_group(key, &group, &mut out_p);
            assert_eq!(ga, gb, "{kernel:?}");
            for (a, b) in out_f
                .iter()
                .zip(&out_p)
                .zip(&ga)
                .filter(|x| x.1.is_ok())
                .map(|x| x.0)
            {
                assert_eq!(a.own, b.own, "{kernel:?}");
                assert_eq!(a.seams[..a.seam_count], b.seams[..b.seam_count]);
            }
            let (a, b) = (fast.locate(q, normal), plain.locate(q, normal));
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    located += 1;
                    assert_eq!(a.own, b.own, "{kernel:?}");
                    assert_eq!(a.seams[..a.seam_count], b.seams[..b.seam_count]);
                }
                (Err(a), Err(b)) => assert_eq!(a, b),
                (a, b) => panic!("{kernel:?}, {q:?}: {a:?} against {b:?}"),
            }
        }
        assert!(located > 2000, "{located}");
    }
}

#[test]
fn degenerate_and_bad_input() {
    let p = vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    let l = Locator::new(&p, &[[0, 1, 2]], &[4], 0.5, 0.5).unwrap();
    assert_eq!(l.locate([1.0, 0.0, 0.0], None).unwrap_err(), Miss::Far);
    assert!(Locator::new(&p, &[[0, 1, 7]], &[4], 0.5, 0.5).is_err());
    assert!(Locator::new(&p, &[[0, 1, 2]], &[4], 0.0, 0.5).is_err());
    let far = vec![[0.0; 3], [1e9, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert!(Locator::new(&far, &[[0, 1, 2]], &[4], 1e-3, 1e-3).is_err());
}
