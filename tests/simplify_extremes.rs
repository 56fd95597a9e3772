//! Numerical extremes of the issue: each case either works, with the
//! property checked, or fails with a message that says why.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

mod simplify_support;

use ivga::simplify::cluster::{Clusterer, Grid, InputKind};
use ivga::simplify::triangulate::{triangulate, Params};
use simplify_support::*;

fn square(n: usize, side: f64, seed: u64) -> ivga::scan::PointBatch {
    let mut rng = Rng(seed);
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|_| [rng.f64() * side, rng.f64() * side, 0.0])
        .collect();
    batch(pos, Some(vec![[0.0, 0.0, 1.0]; n]))
}

/// All points on one plane: every representative lies on the plane (the
/// quadric has rank one, the mean fixes the in-plane coordinates), and the
/// triangulation is one disc-like sheet with one boundary loop.
#[test]
fn all_points_on_one_plane() {
    let run = run_points(&[square(50_000, 1.0, 1)], 0.05).unwrap();
    let z0 = run.mesh.origin[2];
    for p in &run.mesh.positions {
        assert!(
            (p[2] as f64 + z0).abs() < 1e-7,
            "off-plane representative {p:?}"
        );
    }
    let q = &run.quality;
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert_eq!(q.topology.non_manifold_edges, 0);
    assert_eq!(q.topology.boundary_loops, 1);
    assert_eq!(q.overlap_fraction, 0.0);
}

/// All points on one line: clustering works (one representative per cell
/// along the line), triangulation reports that there is no surface.
#[test]
fn all_points_on_one_line_fail_clearly() {
    let n = 10_000;
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|i| [i as f64 * 1e-4, 2.0 * i as f64 * 1e-4, 0.5])
        .collect();
    let mut c = Clusterer::new(InputKind::Points, 0.01, None).unwrap();
    c.add_points(&batch(pos, None)).unwrap();
    let cl = c.finish().unwrap();
    assert!(cl.positions.len() > 100);
    let err = triangulate(&cl, &Params::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("span no surface") && err.contains("line"),
        "{err}"
    );
}

/// Every point duplicated 200 times: the same mesh as the distinct points
/// (a quadric scaled by 200 has the same minimiser, the mean is the same);
/// duplicates are a known crash class of Delaunay-based converters.
#[test]
fn every_point_duplicated_many_times() {
    let base = torus(20_000, 1.0, 0.4, [0.0; 3], 5);
    let mut dup = base.clone();
    dup.positions = base
        .positions
        .iter()
        .flat_map(|p| std::iter::repeat_n(*p, 200))
        .collect();
    dup.normals = base
        .normals
        .iter()
        .flat_map(|p| std::iter::repeat_n(*p, 200))
        .collect();
    dup.normal_source = vec![ivga::scan::NormalSource::Measured; dup.positions.len()];
    let a = run_points(std::slice::from_ref(&base), 0.1).unwrap();
    let b = run_points(std::slice::from_ref(&dup), 0.1).unwrap();
    assert_eq!(a.mesh.positions.len(), b.mesh.positions.len());
    for (p, q) in a.mesh.positions.iter().zip(&b.mesh.positions) {
        for k in 0..3 {
            // Sums of 200 equal terms round differently from one term:
            // relative 200 * 2^-52, far below 1e-6 cell.
            assert!((p[k] - q[k]).abs() < 1e-7, "{p:?} vs {q:?}");
        }
    }
    assert!(
        a.mesh.triangles == b.mesh.triangles,
        "duplicates changed the triangles"
    );
}

/// A single point: one cell, one representative at the point; no surface.
#[test]
fn a_single_point() {
    let p = [3.25, -1.5, 7.0];
    let mut c = Clusterer::new(InputKind::Points, 0.1, None).unwrap();
    c.add_points(&batch(vec![p], Some(vec![[0.0, 0.0, 1.0]])))
        .unwrap();
    let cl = c.finish().unwrap();
    assert_eq!(cl.positions.len(), 1);
    for k in 0..3 {
        assert!((cl.positions[0][k] as f64 + cl.grid.origin[k] - p[k]).abs() < 1e-12);
    }
    let err = triangulate(&cl, &Params::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("1 cell(s)") && err.contains("smaller cell"),
        "{err}"
    );
}

/// An empty scan fails at `finish` with a message.
#[test]
fn no_points_at_all() {
    let c = Clusterer::new(InputKind::Points, 0.1, None).unwrap();
    let err = c.finish().unwrap_err().to_string();
    assert!(err.contains("no points"), "{err}");
}

/// A whole scan inside one cell: one representative, inside the cell, no
/// surface (and the error says so).
#[test]
fn one_cell() {
    let pts = torus(10_000, 1.0, 0.4, [0.0; 3], 6);
    let mut c = Clusterer::new(InputKind::Points, 100.0, Some([-50.0; 3])).unwrap();
    c.add_points(&pts).unwrap();
    let cl = c.finish().unwrap();
    assert_eq!(cl.positions.len(), 1);
    let p = cl.positions[0];
    assert!(p.iter().all(|&x| (0.0..=100.0).contains(&x)), "{p:?}");
    assert!(triangulate(&cl, &Params::default()).is_err());
}

/// Ten million occupied cells: a 3163 x 3163 plane of points, one per cell,
/// in batches as the pipeline delivers them; the table holds them all.
#[test]
fn ten_million_occupied_cells() {
    let side = 3163usize;
    let mut c = Clusterer::new(InputKind::Points, 1.0, Some([0.0; 3])).unwrap();
    let mut b = batch(Vec::with_capacity(side), Some(vec![[0.0, 0.0, 1.0]; side]));
    for y in 0..side {
        b.positions.clear();
        b.positions
            .extend((0..side).map(|x| [x as f64 + 0.5, y as f64 + 0.25, 0.5]));
        c.add_points(&b).unwrap();
    }
    assert_eq!(c.cells(), side * side);
    // The documented memory figure: a 128-byte record, 40 bytes of colour
    // sums (inputs with colours only), its 8-byte key and at most 16 bytes
    // of index per occupied cell.
    assert_eq!(ivga::simplify::cluster::CELL_BYTES, 128);
    assert_eq!(ivga::simplify::cluster::COLOR_BYTES, 40);
    assert_eq!(ivga::simplify::cluster::BYTES_PER_CELL, 192);
    // And the partitioned clusterer's fixed part with the pipeline's
    // defaults on two threads (window 6, 4 MiB spans of 24-byte records:
    // 174,762 records): 6 parts in the window, 13 waiting for the flush of
    // 2^21 records, 1 crossing it, each of 32 x (5,461 + 341 + 256)
    // records; two 80k-record sorting buffers; 32 bytes a record (123 MiB).
    assert_eq!(ivga::simplify::cluster::PENDING_BYTES, 32);
    assert_eq!(ivga::simplify::cluster::stream_parts(6, 174_762), 20);
    assert_eq!(ivga::simplify::cluster::part_records(174_762), 32 * 6_058);
    assert_eq!(
        ivga::simplify::cluster::pending_bytes(6, 174_762, 2),
        (20 * 32 * 6_058 + 2 * 81_920) * 32
    );
    let cl = c.finish().unwrap();
    assert_eq!(cl.stats.cells, (side * side) as u64);
    // Spot-check: each representative sits at its point (one point per
    // cell, flat quadric: in-plane at the mean, on the plane).
    for (i, p) in cl.positions.iter().enumerate().step_by(99_991) {
        let k = Grid::unpack(cl.keys[i]);
        let want = [k[0] as f32 + 0.5, k[1] as f32 + 0.25, 0.5];
        for a in 0..3 {
            assert!((p[a] - want[a]).abs() < 1e-3, "{p:?} vs {want:?}");
        }
    }
}

/// Map coordinates: the torus offset by (1e6, -2e6, 5e5) gives the same
/// mesh as the centred one, up to the offset. Vertex positions are stored
/// relative to the grid origin (the first point), so they agree to the f64
/// rounding of the offset points (1e6 * 2^-53 ~ 1e-10) plus one f32 ulp.
#[test]
fn map_coordinate_offset_gives_the_same_mesh() {
    let offset = [1.0e6, -2.0e6, 5.0e5];
    let a = run_points(&[torus(100_000, 1.0, 0.4, [0.0; 3], 7)], 0.05).unwrap();
    let b = run_points(&[torus(100_000, 1.0, 0.4, offset, 7)], 0.05).unwrap();
    for k in 0..3 {
        let shift = b.mesh.origin[k] - a.mesh.origin[k] - offset[k];
        assert!(
            shift.abs() < 1e-9,
            "origins differ by {shift} beyond the offset"
        );
    }
    assert_eq!(a.mesh.positions.len(), b.mesh.positions.len());
    for (p, q) in a.mesh.positions.iter().zip(&b.mesh.positions) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-6, "{p:?} vs {q:?}");
        }
    }
    let canon = |t: &[[u32; 3]]| {
        let mut v: Vec<[u32; 3]> = t
            .iter()
            .map(|t| {
                // Rotate so the smallest index leads: orientation kept.
                let r = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
                [t[r], t[(r + 1) % 3], t[(r + 2) % 3]]
            })
            .collect();
        v.sort_unstable();
        v
    };
    let (ta, tb) = (canon(&a.mesh.triangles), canon(&b.mesh.triangles));
    let only_a = ta.iter().filter(|t| tb.binary_search(t).is_err()).count();
    let only_b = tb.iter().filter(|t| ta.binary_search(t).is_err()).count();
    eprintln!(
        "{} triangles, {only_a} only centred, {only_b} only offset",
        ta.len()
    );
    assert_eq!((only_a, only_b), (0, 0));
    assert!((a.quality.mean_distance_cells - b.quality.mean_distance_cells).abs() < 1e-3);
}

/// An object 1e-6 units across (at map-like distance 1 from zero): the
/// same figures as the unit-sized torus, in cell units.
#[test]
fn an_object_a_micrometre_across() {
    let s = 1e-6;
    let run = run_points(&[torus(100_000, s, 0.4 * s, [1.0, 2.0, 3.0], 8)], 0.05 * s).unwrap();
    let q = &run.quality;
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert_eq!(q.topology.boundary_loops, 0);
    assert_eq!(q.triangles, 2 * q.vertices);
    assert!(q.mean_distance_cells < 0.25, "{}", q.mean_distance_cells);
}

/// A cell smaller than the coordinates can resolve is refused with the
/// smallest usable size; a point too far from the origin names itself.
#[test]
fn unresolvable_cells_and_far_points_fail_clearly() {
    let mut c = Clusterer::new(InputKind::Points, 1e-12, None).unwrap();
    let err = c
        .add_points(&batch(vec![[1e6, 0.0, 0.0]], None))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("too small") && err.contains("at least"),
        "{err}"
    );
    let mut c = Clusterer::new(InputKind::Points, 1e-3, None).unwrap();
    let err = c
        .add_points(&batch(vec![[0.0; 3], [1e4, 0.0, 0.0]], None))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cells from the grid origin") && err.contains("larger cell"),
        "{err}"
    );
    assert!(Clusterer::new(InputKind::Points, f64::NAN, None).is_err());
    assert!(Clusterer::new(InputKind::Points, -1.0, None).is_err());
}
