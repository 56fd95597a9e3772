//! Issue 22, item 23: values that came from a caller were read through
//! `.get(..).unwrap_or_default()`, so a broken mesh or grid became
//! silently wrong data (zero positions, zero vectors). Input is now
//! checked where it enters, with a typed error; inside, the arrays are
//! indexed.

use ivga::bake::build::{self as bake, Params};
use ivga::bake::layout::Resolution;
use ivga::format::{FormatError, GridData, Precision};
use ivga::pipeline::pass::Inputs;
use ivga::pipeline::NoProgress;
use ivga::simplify::Mesh;

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

fn triangle(indices: [u32; 3], normals: usize) -> Mesh {
    Mesh {
        origin: [0.0; 3],
        cell: 0.1,
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; normals],
        colours: Vec::new(),
        triangles: vec![indices],
    }
}

#[test]
fn bake_refuses_a_mesh_whose_indices_pass_its_vertices() {
    assert!(triangle([0, 1, 2], 3).check().is_ok());
    let inputs = Inputs {
        paths: vec![fixture("statue-1k-binary-le.ply")],
        options: Default::default(),
    };
    let params = Params::new(Resolution::Fixed(4));
    for (mesh, words) in [
        (triangle([0, 1, 3], 3), "indexes past its 3 vertices"),
        (triangle([0, 1, 2], 2), "3 vertices with 2 normals"),
    ] {
        let Err(e) = bake::bake(&inputs, &mesh, &params, &NoProgress) else {
            panic!("a broken mesh is refused");
        };
        assert!(matches!(e, ivga::Error::Invalid(_)), "{e}");
        assert!(e.to_string().contains(words), "{e}");
    }
}

#[test]
fn compact_vectors_without_full_ones_are_an_error() {
    let mut g = GridData {
        valid: vec![true; 2],
        full: None,
        compact: None,
    };
    assert!(matches!(
        g.derive_compact(),
        Err(FormatError::Unwritable { .. })
    ));
    // One vertex's vectors for two flags: refused, not padded with zeros.
    g.full = Some((Precision::F32, vec![1.0; 54]));
    assert!(g.derive_compact().is_err());
    assert!(g.compact.is_none());
    g.full = Some((Precision::F32, vec![1.0; 108]));
    g.derive_compact().unwrap();
    let c = g.compact.as_ref().unwrap();
    assert_eq!(c.len(), 12);
    assert!(c.iter().all(|v| v.colour.iter().all(|&x| x > 0.0)));
}
