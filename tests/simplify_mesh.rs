//! Mesh inputs (Lindstrom's topology rule) and the representative's
//! robustness (truncated pseudo-inverse, kept in its cell).

mod simplify_support;

use std::collections::HashSet;

use ivga::scan::{FaceBatch, NormalSource, PointBatch};
use ivga::simplify::cluster::{Clusterer, Grid, InputKind};
use ivga::simplify::Mesh;

/// A UV sphere of radius 1: `rings x segments` quads split in two, poles
/// fanned. Counter-clockwise seen from outside.
fn uv_sphere(rings: u32, segs: u32) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v = vec![[0.0, 0.0, 1.0]];
    for r in 1..rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segs {
            let ph = std::f64::consts::TAU * s as f64 / segs as f64;
            v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    v.push([0.0, 0.0, -1.0]);
    let south = v.len() as u32 - 1;
    let idx = |r: u32, s: u32| 1 + (r - 1) * segs + s % segs;
    let mut f = Vec::new();
    for s in 0..segs {
        f.push([0, idx(1, s), idx(1, s + 1)]);
        f.push([south, idx(rings - 1, s + 1), idx(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segs {
            let (a, b, c, d) = (idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    (v, f)
}

fn cluster_mesh(v: &[[f64; 3]], f: &[[u32; 3]], cell: f64) -> ivga::simplify::cluster::Clustering {
    let mut c = Clusterer::new(InputKind::Mesh, cell, None).unwrap();
    // Two vertex batches and two face batches, as the pipeline cuts them.
    let mid = v.len() / 2;
    for (first, part) in [(0, &v[..mid]), (mid, &v[mid..])] {
        let b = PointBatch {
            first_row: first as u64,
            positions: part.to_vec(),
            ..Default::default()
        };
        c.add_points(&b).unwrap();
    }
    let fm = f.len() / 2;
    for part in [&f[..fm], &f[fm..]] {
        c.add_faces(&FaceBatch {
            triangles: part.to_vec(),
            ..Default::default()
        })
        .unwrap();
    }
    c.finish().unwrap()
}

/// A face survives exactly when its three vertices fall in three different
/// cells, once per distinct cell triple (Lindstrom 2000, section 3); checked
/// against an independent recomputation of every vertex's cell.
#[test]
fn faces_survive_when_their_three_cells_differ() {
    let (v, f) = uv_sphere(60, 120);
    let cell = 0.15;
    let cl = cluster_mesh(&v, &f, cell);
    let grid = Grid::new(v[0], cell).unwrap();
    let key = |p: [f64; 3]| Grid::pack(grid.coords(p).unwrap());
    let mut want = HashSet::new();
    for t in &f {
        let k = t.map(|i| key(v[i as usize]));
        if k[0] != k[1] && k[1] != k[2] && k[0] != k[2] {
            let mut s = k;
            s.sort_unstable();
            want.insert(s);
        }
    }
    let got: HashSet<[u64; 3]> = cl
        .faces
        .iter()
        .map(|t| {
            let mut s = t.map(|i| cl.keys[i as usize]);
            s.sort_unstable();
            s
        })
        .collect();
    assert_eq!(got.len(), cl.faces.len(), "duplicate faces kept");
    assert_eq!(got, want);
    assert_eq!(cl.stats.faces_in, f.len() as u64);
    // Orientation is kept: every surviving face still faces outwards.
    let mesh = Mesh::from_mesh_clustering(&cl);
    for t in 0..mesh.triangles.len() {
        let n = mesh.triangle_normal(t);
        let c = mesh.triangles[t].map(|i| mesh.positions[i as usize]);
        let centroid: Vec<f64> = (0..3)
            .map(|a| (c[0][a] + c[1][a] + c[2][a]) as f64 / 3.0 + mesh.origin[a])
            .collect();
        let d: f64 = (0..3).map(|a| n[a] as f64 * centroid[a]).sum();
        assert!(d > 0.0, "triangle {t} faces inwards");
    }
}

/// Representatives of a curved mesh lie within their cells, and close to
/// the sphere: the quadric minimiser of a cell's tangent planes is within
/// the chord error `h^2 / (8 R)`-ish of the surface, far inside a cell.
#[test]
fn mesh_representatives_stay_in_their_cells_and_on_the_surface() {
    let (v, f) = uv_sphere(80, 160);
    let cell = 0.1;
    let cl = cluster_mesh(&v, &f, cell);
    for (p, &k) in cl.positions.iter().zip(&cl.keys) {
        let k = Grid::unpack(k);
        for a in 0..3 {
            let lo = k[a] as f64 * cell;
            let x = p[a] as f64;
            assert!(
                x >= lo - 1e-6 && x <= lo + cell + 1e-6,
                "{p:?} outside cell {k:?}"
            );
        }
        let w: f64 = (0..3)
            .map(|a| (p[a] as f64 + cl.grid.origin[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            (w - 1.0).abs() < 0.1 * cell,
            "representative {w} from the centre"
        );
    }
}

fn one_cell_points(points: &[([f64; 3], [f32; 3])]) -> [f64; 3] {
    let mut c = Clusterer::new(InputKind::Points, 1.0, Some([0.0; 3])).unwrap();
    let b = PointBatch {
        positions: points.iter().map(|p| p.0).collect(),
        normals: points.iter().map(|p| p.1).collect(),
        normal_source: vec![NormalSource::Measured; points.len()],
        ..Default::default()
    };
    c.add_points(&b).unwrap();
    let cl = c.finish().unwrap();
    assert_eq!(cl.positions.len(), 1);
    cl.positions[0].map(|x| x as f64)
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < tol, "{a:?} vs {b:?}");
    }
}

/// Flat cell: rank-one quadric; the representative is the mean moved onto
/// the plane (along the normal only).
#[test]
fn pseudo_inverse_on_a_flat_cell_keeps_the_mean_in_plane() {
    let n = [0.0f32, 0.6, 0.8];
    // Points on the plane 0.6 y + 0.8 z = 0.7, and their mean off-plane
    // because of noise along the normal that cancels in the quadric: use
    // exact points, then check the in-plane coordinates equal the mean's.
    let pts: Vec<([f64; 3], [f32; 3])> = [[0.2, 0.5, 0.5], [0.7, 0.1, 0.8], [0.4, 0.9, 0.2]]
        .iter()
        .map(|&[x, y, _]| ([x, y, (0.7 - 0.6 * y) / 0.8], n))
        .collect();
    let r = one_cell_points(&pts);
    let mean = [0.0, 1.0, 2.0].map(|a: f64| pts.iter().map(|p| p.0[a as usize]).sum::<f64>() / 3.0);
    close(r, mean, 1e-6);
}

/// Line cell (a crease): rank two; the representative is on the crease
/// line, at the mean's position along it.
#[test]
fn pseudo_inverse_on_a_crease_lands_on_the_line() {
    // Planes z = 0.5 (normal z) and x = 0.5 (normal x); crease along y.
    let pts = vec![
        ([0.2, 0.1, 0.5], [0.0, 0.0, 1.0]),
        ([0.3, 0.3, 0.5], [0.0, 0.0, 1.0]),
        ([0.5, 0.6, 0.8], [1.0, 0.0, 0.0]),
        ([0.5, 0.8, 0.9], [1.0, 0.0, 0.0]),
    ];
    let r = one_cell_points(&pts);
    close(r, [0.5, 0.45, 0.5], 1e-6);
}

/// Corner cell: full rank; the representative is the corner even though
/// no point lies on it (the feature-preserving property of quadrics).
#[test]
fn pseudo_inverse_on_a_corner_finds_the_corner() {
    let pts = vec![
        ([0.1, 0.2, 0.7], [1.0, 0.0, 0.0]),
        ([0.2, 0.6, 0.1], [0.0, 1.0, 0.0]),
        ([0.9, 0.3, 0.6], [0.0, 0.0, 1.0]),
    ];
    let r = one_cell_points(&pts);
    close(r, [0.1, 0.6, 0.6], 1e-6);
}

/// A minimiser outside the cell (two nearly parallel planes meeting far
/// away) is clamped into the cell.
#[test]
fn representative_is_clamped_into_its_cell() {
    let a = 0.01f32;
    let pts = vec![
        ([0.5, 0.5, 0.5], [0.0, 0.0, 1.0]),
        ([0.5, 0.5, 0.4], [a.sin(), 0.0, a.cos()]),
        ([0.1, 0.5, 0.5], [0.0, 1.0, 0.0]),
    ];
    let r = one_cell_points(&pts);
    assert!(r.iter().all(|&x| (0.0..=1.0).contains(&x)), "{r:?}");
}
