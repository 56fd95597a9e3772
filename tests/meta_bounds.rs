//! Issue 22, item 13: META `bounds` did not contain the mesh (vertices
//! outside it by up to 0.76 mm on the statue and 2.0 mm on the
//! bas-relief), so a viewer culling by it clipped the mesh. Spec section
//! 7.1 now has `bounds` contain every point the asset holds.

mod common;

use common::ivga;

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn meta_bounds_contain_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    for (scan, cell) in [
        ("statue-1k-binary-le.ply", "0.1"),
        ("bas-relief-1k-binary-le.ply", "0.05"),
    ] {
        for tool in ["simplify", "build"] {
            let out = dir.path().join(format!("{tool}-{scan}.ivga"));
            let r = ivga(&[
                tool,
                &fixture(scan),
                "-o",
                out.to_str().unwrap(),
                "--cell",
                cell,
                "-q",
            ]);
            assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
            let asset = ivga::format::open_file(&out).unwrap();
            let meta = asset.metadata().unwrap();
            let mesh = asset.mesh().unwrap();
            assert!(!mesh.positions.is_empty());
            let b = meta.bounds;
            for p in &mesh.positions {
                for a in 0..3 {
                    let x = meta.origin[a] + f64::from(p[a]);
                    assert!(
                        b.min[a] <= x && x <= b.max[a],
                        "{tool} {scan}: vertex {p:?} axis {a}: {x} outside {} .. {}",
                        b.min[a],
                        b.max[a]
                    );
                }
            }
            assert!(b.contains_all(meta.origin, &mesh.positions));
        }
    }
}
