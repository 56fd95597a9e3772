//! `ivga build --preset`: each preset resolves to the knobs docs/presets.md
//! documents (triangles from the scan's point count, tile size, mesh
//! codec, the lighting recorded in `META.params.preset`), a knob given on
//! its own overrides the preset's, a build with no resolution flag works
//! (the `default` preset), and one with a resolution but no preset builds
//! as before presets.

mod common;

use std::path::Path;

use common::{ivga, ok_json};
use ivga::format::params::{ResolutionParam, TilesParam};
use ivga::format::raw::KIND_MSHC;
use ivga::pipeline::preset::Preset;

/// Points of the generated scan: enough for every preset's triangle count
/// to come from the point count itself, not from its floor of 2 000
/// (draft's 160 points a triangle give 625 here: the floor applies).
const POINTS: u32 = 120_000;

fn statue(dir: &Path) -> String {
    let p = dir.join("statue.ply");
    let n = POINTS.to_string();
    let args = [
        "-q",
        "generate",
        "--shape",
        "statue",
        "--points",
        &n,
        "--seed",
        "5",
        "--float",
        "-o",
        p.to_str().unwrap(),
    ];
    assert!(ivga(&args).status.success());
    p.to_str().unwrap().to_owned()
}

/// What an asset records of its build.
struct Built {
    resolution: ResolutionParam,
    triangles: u64,
    tiles: TilesParam,
    tile_codec: Option<String>,
    compact_mesh: bool,
    preset: serde_json::Value,
}

fn build(scan: &str, out: &Path, extra: &[&str]) -> Built {
    let o = out.to_str().unwrap();
    let mut args = vec!["--json", "build", scan, "-o", o];
    args.extend_from_slice(extra);
    let report = ok_json(&ivga(&args));
    let asset = ivga::format::open_file(out).unwrap();
    let params = asset.metadata().unwrap().build_params(o).unwrap();
    let s = params.simplify.unwrap();
    Built {
        resolution: s.resolution,
        triangles: report["simplify"]["quality"]["triangles"].as_u64().unwrap(),
        tiles: params.bake.as_ref().unwrap().tiles,
        tile_codec: params.bake.unwrap().tile_codec,
        compact_mesh: asset.toc().iter().any(|e| e.raw.kind == KIND_MSHC),
        preset: params
            .other
            .get("preset")
            .cloned()
            .unwrap_or(serde_json::Value::Null),
    }
}

#[test]
fn presets_resolve_to_the_documented_knobs() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path());
    // docs/presets.md: points a triangle (floor 2 000), tiles, lighting.
    let documented = [
        ("draft", 160.0, Some(2u16), "local-oct8", 256, 64),
        ("default", 40.0, Some(8), "local-oct8", 1024, 256),
        ("high", 10.0, None, "local-oct16", 4096, 1024),
    ];
    for (name, ppt, tile_res, codec, samples, budget) in documented {
        let b = build(
            &scan,
            &dir.path().join(format!("{name}.ivga")),
            &["--preset", name],
        );
        let asked = ((POINTS as f64 / ppt).round() as u64).max(2_000);
        assert_eq!(
            b.resolution,
            ResolutionParam::Triangles { triangles: asked },
            "{name}"
        );
        // The cell size is estimated from a sample: good to a factor of
        // about 2 (tests/simplify_cli.rs).
        assert!(
            b.triangles * 2 >= asked && b.triangles <= asked * 2,
            "{name}: {} triangles for {asked} asked",
            b.triangles
        );
        match (tile_res, b.tiles) {
            (Some(r), TilesParam::Fixed { tile_res }) => assert_eq!(tile_res, r, "{name}"),
            (None, TilesParam::Auto { .. }) => {}
            (want, got) => panic!("{name}: tiles {got:?}, documented {want:?}"),
        }
        assert!(
            b.compact_mesh,
            "{name}: every preset stores the compact mesh"
        );
        assert_eq!(b.tile_codec.as_deref(), Some(codec), "{name}");
        assert_eq!(b.preset["name"], name);
        assert_eq!(b.preset["light"]["samples"], samples, "{name}");
        assert_eq!(b.preset["light"]["grid_budget_mib"], budget, "{name}");
        assert_eq!(b.preset["overridden"], serde_json::json!([]), "{name}");
    }
}

#[test]
fn knobs_given_override_the_preset() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path());
    let b = build(
        &scan,
        &dir.path().join("o.ivga"),
        &[
            "--preset",
            "high",
            "--triangles",
            "3000",
            "--tile-res",
            "3",
            "--mesh-codec",
            "float",
            "--tile-codec",
            "oct16",
        ],
    );
    assert_eq!(b.resolution, ResolutionParam::Triangles { triangles: 3000 });
    assert_eq!(b.tiles, TilesParam::Fixed { tile_res: 3 });
    assert!(!b.compact_mesh);
    assert_eq!(b.tile_codec.as_deref(), Some("oct16"));
    assert_eq!(b.preset["name"], "high");
    assert_eq!(
        b.preset["overridden"],
        serde_json::json!(["triangles", "tile_res", "mesh_codec", "tile_codec"])
    );
    // The lighting not overridden stays the preset's.
    assert_eq!(
        b.preset["light"]["samples"],
        Preset::High.knobs().light.samples
    );

    let c = build(
        &scan,
        &dir.path().join("c.ivga"),
        &["--preset", "default", "--cell", "0.05"],
    );
    assert_eq!(c.resolution, ResolutionParam::Cell { cell: 0.05 });
    assert_eq!(c.preset["overridden"], serde_json::json!(["cell"]));
    assert_eq!(c.tiles, TilesParam::Fixed { tile_res: 8 });
}

/// `--cell` or `--triangles` without `--preset` builds as before presets:
/// texels at the point spacing, OCT16, the float mesh, no preset recorded.
#[test]
fn a_resolution_without_preset_keeps_the_stage_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path());
    let b = build(&scan, &dir.path().join("p.ivga"), &["--cell", "0.05"]);
    assert_eq!(b.resolution, ResolutionParam::Cell { cell: 0.05 });
    assert!(matches!(b.tiles, TilesParam::Auto { .. }), "{:?}", b.tiles);
    assert!(!b.compact_mesh);
    assert_eq!(b.tile_codec.as_deref(), Some("oct16"));
    assert!(b.preset.is_null());
}

/// The fixture of the repository, with no flag but the output: the
/// default preset, whose floor of 2 000 triangles a 1 000-point scan
/// cannot carry, so it gets one triangle a point at most.
#[test]
fn no_flag_build_works_on_a_fixture() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    );
    let out = dir.path().join("f.ivga");
    let r = ok_json(&ivga(&[
        "--json",
        "build",
        fixture,
        "-o",
        out.to_str().unwrap(),
    ]));
    assert!(r["asset_bytes"].as_u64().unwrap() > 0);
    let asset = ivga::format::open_file(&out).unwrap();
    assert!(asset.verify().is_empty());
    let params = asset.metadata().unwrap().build_params("f.ivga").unwrap();
    assert_eq!(params.other["preset"]["name"], "default");
    let points = r["simplify"]["clustering"]["points"].as_u64().unwrap();
    assert_eq!(
        params.simplify.unwrap().resolution,
        ResolutionParam::Triangles { triangles: points }
    );
    // An existing output is not replaced without --force.
    let again = ivga(&["build", fixture, "-o", out.to_str().unwrap()]);
    assert!(!again.status.success());
}
