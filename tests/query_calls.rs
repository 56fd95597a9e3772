//! `ivga query --normals` as a library call (`ivga::bake::query`): on the
//! example height field, whose tiles hold the exact normal field, a point
//! projects onto the surface below it and reads back that field's normal.

use ivga::bake::query::BakedNormals;
use ivga::format::example::{self, ExampleParams};

#[test]
fn baked_normals_project_onto_the_mesh_and_read_the_tile() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("field.ivga");
    let p = ExampleParams {
        mesh_side: 9,
        tile_resolution: 8,
        ..ExampleParams::GOLDEN
    };
    std::fs::write(&path, example::bytes(&p, None).unwrap()).unwrap();
    let baked = BakedNormals::open(&path).unwrap();
    let o = example::metadata(&p).origin;
    assert_eq!(baked.origin, o);
    let projector = baked.projector();
    for (x, y) in [(0.3, 0.4), (1.1, 0.9), (1.7, 1.6)] {
        let z = 0.25 * f64::sin(x) * f64::cos(y);
        let lift = 0.05;
        let q = [o[0] + x, o[1] + y, o[2] + z + lift];
        let hit = projector.project(q).unwrap();
        // The nearest point lies below, no farther than the lift (the mesh
        // is within a few millimetres of the field at this resolution).
        assert!(hit.distance <= lift + 0.01, "{hit:?}");
        let d = (0..3).map(|i| (q[i] - hit.point[i]).powi(2)).sum::<f64>();
        assert!((d.sqrt() - hit.distance).abs() < 1e-4, "{hit:?}");
        let (px, py) = (hit.point[0] - o[0], hit.point[1] - o[1]);
        let want = example::surface_normal(px, py);
        let dot: f32 = (0..3).map(|i| hit.normal[i] * want[i]).sum();
        assert!(dot > 0.999, "{hit:?} against {want:?}");
        assert!(hit.u >= 0.0 && hit.v >= 0.0 && hit.u + hit.v <= 1.0 + 1e-6);
    }
}
