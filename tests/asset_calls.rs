//! `ivga simplify`, `ivga build` and `ivga bake` as library calls
//! (`ivga::pipeline::asset`): what the CLI prints comes from their typed
//! outcomes, and the asset's build parameters read back typed.

use std::path::PathBuf;

use ivga::bake::build as bake;
use ivga::bake::layout::Resolution as TileResolution;
use ivga::format::params::{QualitySampleParam, TilesParam, PARAMS_VERSION};
use ivga::pipeline::asset::{self, BakeOptions, Output, RebakeOptions, SimplifyOptions};
use ivga::pipeline::pass::Inputs;
use ivga::pipeline::NoProgress;
use ivga::simplify::build::{Params, Resolution};
use ivga::simplify::quality::QualitySample;

fn statue() -> Inputs {
    Inputs {
        paths: vec![PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/statue-1k-binary-le.ply"
        ))],
        options: Default::default(),
    }
}

fn output(path: PathBuf) -> Output {
    Output {
        path,
        force: false,
        zstd_level: Some(asset::DEFAULT_ZSTD_LEVEL),
        mesh: Default::default(),
        tiles: Default::default(),
    }
}

#[test]
fn simplify_then_rebake_through_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let mut params = Params::new(Resolution::Cell(0.05));
    params.quality_sample = QualitySample::Points(400);
    let s = asset::simplify(
        &SimplifyOptions {
            inputs: statue(),
            params,
            output: output(dir.path().join("s.ivga")),
        },
        &NoProgress,
    )
    .unwrap();
    let q = &s.report.quality;
    assert_eq!(q.sample.points_total, 1000);
    assert!(q.sample.sampled && q.points < 1000, "{q:?}");
    assert!(q.mean_distance_se_cells > 0.0);
    assert_eq!(
        s.written.asset_bytes,
        std::fs::metadata(dir.path().join("s.ivga")).unwrap().len()
    );

    let meta = ivga::format::open_file(&dir.path().join("s.ivga"))
        .unwrap()
        .metadata()
        .unwrap();
    let p = meta.build_params("s.ivga").unwrap();
    assert_eq!(p.version, PARAMS_VERSION);
    let sp = p.simplify.unwrap();
    assert_eq!(sp.report.cell, 0.05);
    assert_eq!(sp.report.clustering.points, 1000);
    assert_eq!(sp.quality_sample, Some(QualitySampleParam::Points(400)));
    assert!(p.bake.is_none());

    let b = asset::rebake(
        &RebakeOptions {
            asset: dir.path().join("s.ivga"),
            scans: statue(),
            bake: BakeOptions {
                params: bake::Params::new(TileResolution::Auto(0)),
                measure: false,
            },
            output: output(dir.path().join("b.ivga")),
        },
        &NoProgress,
    )
    .unwrap();
    assert!(b.simplify.is_none());
    assert!(b.bake.tiles > 0);
    let meta = ivga::format::open_file(&dir.path().join("b.ivga"))
        .unwrap()
        .metadata()
        .unwrap();
    let p = meta.build_params("b.ivga").unwrap();
    // The simplification's record passes through the re-bake unchanged.
    assert_eq!(p.simplify.unwrap().quality_sample, sp.quality_sample);
    assert!(matches!(
        p.bake.unwrap().tiles,
        TilesParam::Auto { points: 1000, .. }
    ));
}

#[test]
fn rebake_of_an_asset_without_a_simplification_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("example.ivga");
    let bytes =
        ivga::format::example::bytes(&ivga::format::example::ExampleParams::GOLDEN, Some(3))
            .unwrap();
    std::fs::write(&src, bytes).unwrap();
    let e = asset::rebake(
        &RebakeOptions {
            asset: src,
            scans: statue(),
            bake: BakeOptions {
                params: bake::Params::new(TileResolution::Fixed(4)),
                measure: false,
            },
            output: output(dir.path().join("b.ivga")),
        },
        &NoProgress,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("params.simplify.report.cell"), "{e}");
}

/// `--mesh-codec compact`: simplify and re-bake write `MSHC` (format 1.2)
/// on a grid of `step_cells x cell`; the mesh reads back with the float
/// run's triangles in the same order, positions within the bound, and the
/// re-bake of the compact asset verifies clean.
#[test]
fn compact_mesh_codec_through_simplify_and_rebake() {
    use ivga::format::ChunkKind;
    let dir = tempfile::tempdir().unwrap();
    let cell = 0.05;
    let run = |name: &str, mesh: asset::MeshChoice| {
        let mut params = Params::new(Resolution::Cell(cell));
        params.quality_sample = QualitySample::Points(400);
        asset::simplify(
            &SimplifyOptions {
                inputs: statue(),
                params,
                output: Output {
                    mesh,
                    ..output(dir.path().join(name))
                },
            },
            &NoProgress,
        )
        .unwrap();
        ivga::format::open_file(&dir.path().join(name)).unwrap()
    };
    let step_cells = 1.0 / 256.0;
    let float = run("f.ivga", asset::MeshChoice::Float);
    let compact = run("c.ivga", asset::MeshChoice::Compact { step_cells });
    assert_eq!(float.header().version_minor, 1);
    assert_eq!(compact.header().version_minor, 2);
    assert!(compact
        .toc()
        .iter()
        .any(|e| e.kind == ChunkKind::CompactMesh));
    let (f, c) = (float.mesh().unwrap(), compact.mesh().unwrap());
    assert_eq!(f.triangles.len(), c.triangles.len());
    let bound = ivga::format::mesh_codec::max_error((step_cells * cell) as f32) * 1.0001;
    for (a, b) in f.triangles.iter().zip(&c.triangles) {
        for k in 0..3 {
            let (p, q) = (f.positions[a[k] as usize], c.positions[b[k] as usize]);
            let e = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f32>().sqrt();
            assert!(e <= bound, "{e} > {bound}");
        }
    }
    asset::rebake(
        &RebakeOptions {
            asset: dir.path().join("c.ivga"),
            scans: statue(),
            bake: BakeOptions {
                params: bake::Params::new(TileResolution::Auto(0)),
                measure: false,
            },
            output: Output {
                mesh: asset::MeshChoice::Compact { step_cells },
                ..output(dir.path().join("cb.ivga"))
            },
        },
        &NoProgress,
    )
    .unwrap();
    let b = ivga::format::open_file(&dir.path().join("cb.ivga")).unwrap();
    assert_eq!(b.header().version_minor, 2);
    assert!(b.verify().is_empty(), "{:?}", b.verify());
}
