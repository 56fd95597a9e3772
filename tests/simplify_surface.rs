//! The point-cloud path on a densely sampled closed analytic surface: the
//! issue's acceptance figures (>= 99% of points within one cell, no
//! overlapping layers) and the topology achieved.

mod simplify_support;

use simplify_support::*;

/// Torus R = 1, r = 0.4, 200k points, cells of 0.05: the tube's radius of
/// curvature is 8 cells, so every umbrella (2 cells) is a height field.
#[test]
fn torus_with_normals_meets_the_acceptance_figures() {
    let pts = torus(200_000, 1.0, 0.4, [0.0; 3], 1);
    let run = run_points(&[pts], 0.05).unwrap();
    let q = &run.quality;
    eprintln!("{q:#?}\n{:#?}", run.stats);
    assert!(
        q.beyond_one_cell <= 0.01,
        "{} of points beyond one cell",
        q.beyond_one_cell
    );
    assert!(q.overlap_fraction <= 1e-3, "overlap {}", q.overlap_fraction);
    assert_eq!(q.topology.non_manifold_edges, 0);
    assert_eq!(q.topology.misoriented_edges, 0);
    // Closed: no boundary, and Euler's formula for genus one (V - E + F = 0
    // with E = 3F/2) gives F = 2V.
    assert_eq!(q.topology.boundary_loops, 0);
    assert_eq!(q.triangles, 2 * q.vertices);
    assert!(q.normal_disagreement <= 1e-3, "{}", q.normal_disagreement);
    // The representatives minimise point-plane quadrics: on a surface whose
    // curvature radius is 8 cells the chord error of a triangle 1-2 cells
    // wide is below 2^2 / (8 * 8) = 0.06 cell; the mean distance stays well
    // inside a quarter cell.
    assert!(q.mean_distance_cells < 0.25, "{}", q.mean_distance_cells);
}

/// The same torus without normals: normals come from PCA and MST
/// orientation (Hoppe 1992), the representatives are cell means.
#[test]
fn torus_without_normals_gets_one_oriented_surface() {
    let mut pts = torus(200_000, 1.0, 0.4, [0.0; 3], 2);
    let exact = std::mem::take(&mut pts.normals);
    pts.normal_source.clear();
    let run = run_points(std::slice::from_ref(&pts), 0.05).unwrap();
    let q = &run.quality;
    eprintln!("{q:#?}\n{:#?}", run.stats);
    assert_eq!(
        run.stats.estimated_normals,
        run.clustering.positions.len() as u64
    );
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert!(q.overlap_fraction <= 1e-3, "overlap {}", q.overlap_fraction);
    assert_eq!(q.topology.non_manifold_edges, 0);
    assert_eq!(q.topology.misoriented_edges, 0);
    // Orientation: the estimated normals agree in sign with the exact
    // normal of the nearest sample, everywhere (one consistent orientation,
    // the outward one since the root normal points up at the top).
    let mut flipped = 0;
    for (p, n) in run.mesh.positions.iter().zip(&run.mesh.normals) {
        let w = [
            p[0] as f64 + run.mesh.origin[0],
            p[1] as f64 + run.mesh.origin[1],
            p[2] as f64 + run.mesh.origin[2],
        ];
        let (i, _) = pts
            .positions
            .iter()
            .enumerate()
            .step_by(7)
            .map(|(i, q)| {
                (
                    i,
                    (q[0] - w[0]).powi(2) + (q[1] - w[1]).powi(2) + (q[2] - w[2]).powi(2),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let e = exact[i];
        if n[0] * e[0] + n[1] * e[1] + n[2] * e[2] < 0.0 {
            flipped += 1;
        }
    }
    assert_eq!(
        flipped,
        0,
        "{flipped} of {} normals point inwards",
        run.mesh.positions.len()
    );
}

/// `cell_for_triangles` lands within 20% of the target on the torus: the
/// estimate assumes `2 S k / h^2` triangles with the occupancy factor `k`
/// measured at a finer probe, so the error is the sampling noise of that
/// probe plus the `O(h)` change of `k` between the two sizes.
#[test]
fn triangle_target_lands_near_the_request() {
    let pts = torus(200_000, 1.0, 0.4, [0.0; 3], 3);
    let sample: Vec<[f64; 3]> = pts.positions.iter().step_by(10).copied().collect();
    for target in [5_000u64, 20_000] {
        let h = ivga::simplify::cluster::cell_for_triangles(&sample, target).unwrap();
        let run = run_points(std::slice::from_ref(&pts), h).unwrap();
        let got = run.mesh.triangles.len() as f64;
        eprintln!("target {target}: cell {h}, {got} triangles");
        assert!(
            (got / target as f64 - 1.0).abs() < 0.2,
            "target {target}, got {got}"
        );
    }
}

/// Pass 1 split over shards gives the same cells and representatives as
/// one clusterer (the shards own disjoint cells, so every cell sees the
/// same points in the same order).
#[test]
fn sharded_pass_one_equals_the_sequential_one() {
    use ivga::simplify::cluster::{Clusterer, InputKind, ParallelClusterer};
    let pts = torus(100_000, 1.0, 0.4, [0.0; 3], 9);
    let batches: Vec<_> = pts
        .positions
        .chunks(7_000)
        .zip(pts.normals.chunks(7_000))
        .map(|(p, n)| batch(p.to_vec(), Some(n.to_vec())))
        .collect();
    let mut one = Clusterer::new(InputKind::Points, 0.05, None).unwrap();
    let mut par = ParallelClusterer::new(0.05, None, 3).unwrap();
    for b in &batches {
        one.add_points(b).unwrap();
        par.add_points(b).unwrap();
    }
    let (a, b) = (one.finish().unwrap(), par.finish().unwrap());
    assert_eq!(a.stats.points, b.stats.points);
    assert_eq!(a.positions.len(), b.positions.len());
    let map: std::collections::HashMap<u64, usize> =
        b.keys.iter().enumerate().map(|(i, &k)| (k, i)).collect();
    for (i, k) in a.keys.iter().enumerate() {
        let j = map[k];
        assert_eq!(a.positions[i], b.positions[j]);
        assert_eq!(a.counts[i], b.counts[j]);
    }
}

/// The partitioned pass 1 with enough points that regions flush while
/// batches still arrive (1.2M points over 32 regions: ~37k records per
/// region, past the 32k threshold), batches with and without colours,
/// points without normals: every thread count gives the cells in the same
/// order with bit-identical sums (every cell sees its points in input
/// order), and one sequential clusterer the same cells and values.
#[test]
fn partitioned_pass_one_is_the_same_for_any_thread_count() {
    use ivga::scan::NormalSource;
    use ivga::simplify::cluster::{Clusterer, InputKind, ParallelClusterer};
    let pts = torus(1_200_000, 1.0, 0.4, [0.0; 3], 12);
    let batches: Vec<_> = pts
        .positions
        .chunks(50_000)
        .zip(pts.normals.chunks(50_000))
        .enumerate()
        .map(|(k, (p, n))| {
            let mut b = batch(p.to_vec(), Some(n.to_vec()));
            for (i, s) in b.normal_source.iter_mut().enumerate() {
                if i % 7 == 3 {
                    *s = NormalSource::None;
                }
            }
            if k % 2 == 0 {
                b.colors = (0..p.len())
                    .map(|i| [(i % 251) as u8, (k * 9) as u8, 200, 255])
                    .collect();
            }
            b
        })
        .collect();
    let run = |threads: usize| {
        let mut c = ParallelClusterer::new(0.02, None, threads).unwrap();
        for b in &batches {
            c.add_points(b).unwrap();
        }
        c.finish().unwrap()
    };
    let one = run(1);
    for threads in [2, 3] {
        let other = run(threads);
        assert_eq!(one.keys, other.keys, "{threads} threads: cell order");
        assert_eq!(one.positions, other.positions, "{threads} threads");
        assert_eq!(one.normals, other.normals, "{threads} threads");
        assert_eq!(one.colors, other.colors, "{threads} threads");
        assert_eq!(one.counts, other.counts, "{threads} threads");
        assert_eq!(one.stats, other.stats, "{threads} threads");
    }
    let mut seq = Clusterer::new(InputKind::Points, 0.02, None).unwrap();
    for b in &batches {
        seq.add_points(b).unwrap();
    }
    let seq = seq.finish().unwrap();
    assert_eq!(seq.stats, one.stats);
    let without: usize = batches
        .iter()
        .map(|b| {
            b.normal_source
                .iter()
                .filter(|&&s| s == NormalSource::None)
                .count()
        })
        .sum();
    assert_eq!(one.stats.points_with_normals, (1_200_000 - without) as u64);
    let at: std::collections::HashMap<u64, usize> =
        seq.keys.iter().enumerate().map(|(i, &k)| (k, i)).collect();
    assert_eq!(at.len(), one.keys.len());
    for (j, k) in one.keys.iter().enumerate() {
        let i = at[k];
        assert_eq!(seq.positions[i], one.positions[j]);
        assert_eq!(seq.normals[i], one.normals[j]);
        assert_eq!(seq.colors[i], one.colors[j]);
        assert_eq!(seq.counts[i], one.counts[j]);
    }
}

/// Scanner-like noise: every point moved along its normal by up to +-0.2
/// cell and its normal tilted by up to ~6 degrees. The surface stays one
/// closed layer: noise below a cell averages out in the quadrics, and the
/// umbrellas see the same height fields.
#[test]
fn noisy_torus_stays_one_closed_layer() {
    let mut pts = torus(200_000, 1.0, 0.4, [0.0; 3], 10);
    let mut rng = Rng(11);
    let h = 0.05;
    for (p, n) in pts.positions.iter_mut().zip(pts.normals.iter_mut()) {
        let s = (rng.f64() - 0.5) * 0.4 * h;
        for a in 0..3 {
            p[a] += s * n[a] as f64;
        }
        let tilt = [rng.f64() - 0.5, rng.f64() - 0.5, rng.f64() - 0.5].map(|x| (x * 0.2) as f32);
        let m = [n[0] + tilt[0], n[1] + tilt[1], n[2] + tilt[2]];
        let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        *n = m.map(|x| x / l);
    }
    let run = run_points(std::slice::from_ref(&pts), h).unwrap();
    let q = &run.quality;
    eprintln!("{q:#?}");
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert!(q.overlap_fraction <= 1e-3, "overlap {}", q.overlap_fraction);
    assert_eq!(q.topology.non_manifold_edges, 0);
    assert!(q.normal_disagreement <= 1e-3, "{}", q.normal_disagreement);
    assert_eq!(q.topology.boundary_loops, 0);
    assert_eq!(q.triangles, 2 * q.vertices);
    // The noise is uniform on +-0.2 cell: its mean absolute value is 0.1.
    assert!(q.mean_distance_cells < 0.15, "{}", q.mean_distance_cells);
}
