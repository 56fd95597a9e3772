//! Real scans, read in place from `../shared/data`: Lindstrom clustering of
//! the Stanford bunny and the VTK Lucy meshes, and the point-cloud path
//! (PCA normals, umbrella triangulation) on the bunny's vertices.

mod simplify_support;

use std::path::Path;

use ivga::geom::bvh::Bvh;
use ivga::scan::{Batch, PointBatch};
use ivga::simplify::cluster::{Clusterer, InputKind};
use ivga::simplify::quality::{QualityAccumulator, QualityReport};
use ivga::simplify::Mesh;

const BUNNY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/scans/meshes/bun_zipper.ply"
);
const LUCY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/scans/meshes/lucy_vtk.ply"
);

/// Every batch of the file, in file order, read sequentially.
fn batches(path: &str) -> Vec<Batch> {
    assert!(Path::new(path).exists(), "test data missing: {path}");
    let src = ivga::scan::open(Path::new(path), &Default::default()).unwrap();
    let spans: Vec<_> = src.chunks(1 << 18).collect::<ivga::Result<_>>().unwrap();
    spans.iter().map(|s| src.parse(s).unwrap()).collect()
}

fn points(b: &[Batch]) -> Vec<&PointBatch> {
    b.iter()
        .filter_map(|b| match b {
            Batch::Points(p) => Some(p),
            Batch::Faces(_) => None,
        })
        .collect()
}

fn measure(mesh: &Mesh, pts: &[&PointBatch]) -> QualityReport {
    let bvh = Bvh::build(&mesh.positions, &mesh.triangles).unwrap();
    let mut q = QualityAccumulator::new(mesh, &bvh);
    for p in pts {
        q.add(p);
    }
    q.finish()
}

fn mesh_run(path: &str, cell: f64, vertices: u64, faces: u64) -> QualityReport {
    let b = batches(path);
    let mut c = Clusterer::new(InputKind::Mesh, cell, None).unwrap();
    for batch in &b {
        match batch {
            Batch::Points(p) => c.add_points(p).unwrap(),
            Batch::Faces(f) => c.add_faces(f).unwrap(),
        }
    }
    let cl = c.finish().unwrap();
    assert_eq!(cl.stats.points, vertices);
    assert_eq!(cl.stats.faces_in, faces);
    assert_eq!(cl.stats.faces_rejected, 0);
    let mesh = Mesh::from_mesh_clustering(&cl);
    let q = measure(&mesh, &points(&b));
    eprintln!("{path}: cell {cell}: {q:#?}");
    q
}

/// Bunny (35,947 vertices, 69,451 faces, ~0.155 m tall) at 2 mm cells.
/// Lindstrom's representatives minimise the face quadrics of their cell, so
/// every original vertex lies within a cell of the mesh, except where the
/// face rule drops a sliver region (a surface thinner than a cell).
#[test]
fn stanford_bunny_mesh_clusters_within_a_cell() {
    let q = mesh_run(BUNNY, 0.002, 35_947, 69_451);
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert!(q.mean_distance_cells < 0.25, "{}", q.mean_distance_cells);
    assert!(q.normal_disagreement <= 0.01, "{}", q.normal_disagreement);
}

/// Lucy (VTK decimation, binary PLY, 49,987 vertices, 99,970 faces; about
/// 1,600 units tall) at cells of 8 units.
#[test]
fn lucy_mesh_clusters_within_a_cell() {
    let q = mesh_run(LUCY, 8.0, 49_987, 99_970);
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert!(q.normal_disagreement <= 0.01, "{}", q.normal_disagreement);
}

/// The bunny's vertices as a raw point cloud (no normals, no faces): PCA
/// normals and the umbrella triangulation. The bunny has holes in its base
/// (the scan's), so boundary loops remain; the figures asserted are the
/// issue's: >= 99% of points within one cell, no overlapping layers.
#[test]
fn stanford_bunny_vertices_as_a_point_cloud() {
    let b = batches(BUNNY);
    let pts = points(&b);
    let stripped: Vec<PointBatch> = pts
        .iter()
        .map(|p| PointBatch {
            positions: p.positions.clone(),
            ..Default::default()
        })
        .collect();
    let run = simplify_support::run_points(&stripped, 0.003).unwrap();
    let q = &run.quality;
    eprintln!("bunny points: {q:#?}\n{:#?}", run.stats);
    assert!(q.beyond_one_cell <= 0.01, "{}", q.beyond_one_cell);
    assert!(q.overlap_fraction <= 1e-3, "{}", q.overlap_fraction);
    assert_eq!(q.topology.non_manifold_edges, 0);
}
