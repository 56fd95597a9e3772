//! `ivga appearance` end to end: an asset with normal-map tiles against a
//! scan of the same analytic surface, at map coordinates far from zero
//! (the asset's f64 origin must shift the scan before any f32), and the
//! error paths.

mod common;

use std::io::Write;
use std::path::Path;

use common::ivga;
use ivga::format::example::{self, ExampleParams};
use ivga::format::{AssetWriter, WriteOptions};

/// The example height field: 5 x 5 vertices (32 triangles, 0.5 m apart
/// over 2 m), tiles of 16 x 16 texels holding the exact normals.
const PARAMS: ExampleParams = ExampleParams {
    mesh_side: 5,
    tile_resolution: 16,
    tiles_per_page: 8,
    ..ExampleParams::GOLDEN
};

fn write_asset(path: &Path, with_mesh: bool) {
    let mut w = AssetWriter::create(path, WriteOptions::default()).unwrap();
    if with_mesh {
        example::write(&mut w, &PARAMS).unwrap();
    } else {
        w.write_metadata(&example::metadata(&PARAMS)).unwrap();
    }
    w.finish().unwrap();
}

/// `n x n` points on a grid jittered within its cells over the height
/// field, absolute coordinates (origin + local), exact normals, as XYZ.
fn write_scan(path: &Path, n: u32) {
    let meta = example::metadata(&PARAMS);
    let o = meta.origin;
    let mut rng = ivga::synth::SplitMix64::new(5);
    let mut text = String::new();
    let h = 2.0 / f64::from(n);
    for j in 0..n {
        for i in 0..n {
            let x = (f64::from(i) + rng.uniform()) * h;
            let y = (f64::from(j) + rng.uniform()) * h;
            let z = 0.25 * x.sin() * y.cos();
            let nn = example::surface_normal(x, y);
            text.push_str(&format!(
                "{:.6} {:.6} {:.6} {:.7} {:.7} {:.7}\n",
                o[0] + x,
                o[1] + y,
                o[2] + z,
                nn[0],
                nn[1],
                nn[2]
            ));
        }
    }
    std::fs::File::create(path)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = ivga(args);
    assert!(
        out.status.success(),
        "ivga {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn mean(v: &serde_json::Value) -> f64 {
    v["delta_e"]["mean"].as_f64().unwrap()
}

/// Looking straight down on the field at 128 x 128 (a pixel is 2.4 cm,
/// about 7 points per pixel at 280 x 280 points): the tiles hold the exact
/// normals at their texel centres, 3 cm apart, and agree with the scan to
/// well under the acceptance level of 2; the vertex normals, interpolated
/// across 0.5 m triangles, do worse. Every output file is written.
#[test]
fn tiles_beat_vertex_normals_on_the_analytic_field() {
    let dir = tempfile::tempdir().unwrap();
    let asset = dir.path().join("field.ivga");
    let scan = dir.path().join("field.xyz");
    write_asset(&asset, true);
    write_scan(&scan, 280);
    let (a, s) = (asset.to_str().unwrap(), scan.to_str().unwrap());
    let tiles_out = dir.path().join("tiles");
    let common = [
        "--width", "128", "--height", "128", "--view", "0,0,-1", "--json", "--views", "full",
    ];
    let mut args = vec![
        "appearance",
        a,
        "--scan",
        s,
        "--out",
        tiles_out.to_str().unwrap(),
    ];
    args.extend(common);
    let tiles = run_json(&args);
    for f in ["mesh.png", "scan.png", "diff.png", "appearance.json"] {
        assert!(tiles_out.join(f).is_file(), "{f} missing");
    }
    let saved: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tiles_out.join("appearance.json")).unwrap()).unwrap();
    assert_eq!(saved["delta_e"], tiles["delta_e"]);
    assert_eq!(tiles["mesh"]["triangles_with_tiles"], 32);
    assert_eq!(tiles["splat"]["points"], 280 * 280);
    assert!(
        tiles["delta_e"]["hole_fraction"].as_f64().unwrap() < 0.01,
        "{tiles}"
    );

    let vertex_out = dir.path().join("vertex");
    let mut args = vec![
        "appearance",
        a,
        "--scan",
        s,
        "--out",
        vertex_out.to_str().unwrap(),
        "--no-tiles",
    ];
    args.extend(common);
    let vertex = run_json(&args);
    eprintln!(
        "tiles {:.3}, vertex normals {:.3}",
        mean(&tiles),
        mean(&vertex)
    );
    assert!(mean(&tiles) < 1.0, "{tiles}");
    assert!(mean(&tiles) < 0.5 * mean(&vertex), "{tiles} vs {vertex}");

    // The output directory is not overwritten without --force.
    let mut args = vec![
        "appearance",
        a,
        "--scan",
        s,
        "--out",
        tiles_out.to_str().unwrap(),
    ];
    args.extend(common);
    let again = ivga(&args);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    // And --max-mean-delta-e turns a failing comparison into exit 1.
    let mut args = vec![
        "appearance",
        a,
        "--scan",
        s,
        "--out",
        vertex_out.to_str().unwrap(),
        "--no-tiles",
        "--force",
        "--max-mean-delta-e",
        "0.001",
    ];
    args.extend(common);
    assert_eq!(ivga(&args).status.code(), Some(1));
}

/// The default view set on the field at 32 x 32 pixels: the tiles' texels
/// are 0.5 m / 16 = 3.1 cm (the example's META has no texel size, so the
/// planner measures the tiles), so a close-up covers 1 m of the 2 m field
/// and stands 1.9 m from it. The JSON lists every view under both light
/// sets, full view first, with finite statistics over covered pixels, the
/// close-ups at one (planned) texel per pixel within 10% (the field's
/// relief, 0.25 m high, moves the surface by up to 7% of the distance),
/// and each entry's
/// images are in its folder.
#[test]
fn the_default_views_are_listed_with_finite_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let asset = dir.path().join("field.ivga");
    let scan = dir.path().join("field.xyz");
    write_asset(&asset, true);
    write_scan(&scan, 280);
    let out = dir.path().join("views");
    let (a, s, o) = (
        asset.to_str().unwrap(),
        scan.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let args = [
        "appearance",
        a,
        "--scan",
        s,
        "--out",
        o,
        "--width",
        "32",
        "--height",
        "32",
        "--view",
        "0,0,-1",
        "--json",
    ];
    let report = run_json(&args);
    let saved: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("appearance.json")).unwrap()).unwrap();
    assert_eq!(saved["views"], report["views"]);
    let plan = &report["plan"];
    assert_eq!(plan["texel_source"], "tiles", "{plan}");
    let found = plan["closeups_found"].as_u64().unwrap();
    assert!(found >= 2, "{plan}");
    let views = report["views"].as_array().unwrap();
    assert_eq!(views.len() as u64, 2 * (1 + found));
    let mut names = vec!["full-studio".to_string(), "full-grazing".to_string()];
    for i in 1..=found {
        names.push(format!("closeup-{i}-studio"));
        names.push(format!("closeup-{i}-grazing"));
    }
    let listed: Vec<&str> = views.iter().map(|v| v["name"].as_str().unwrap()).collect();
    assert_eq!(listed, names);
    for v in views {
        let d = &v["delta_e"];
        assert!(d["both"].as_u64().unwrap() > 100, "{v}");
        for stat in ["mean", "p95"] {
            assert!(d[stat].as_f64().unwrap().is_finite(), "{v}");
        }
        assert!(v["camera"]["eye"].is_array() && v["camera"]["fov_y"].is_number());
        for image in ["mesh.png", "scan.png", "diff.png"] {
            let name = v["name"].as_str().unwrap();
            assert!(out.join(name).join(image).is_file(), "{name}/{image}");
        }
        if v["kind"] == "closeup" {
            // The planner's texel (the median tile's) at one pixel; half
            // the triangles have a diagonal leg, texels sqrt 2 larger.
            let ratio = v["pixels_per_texel"]["nominal"].as_f64().unwrap();
            assert!((ratio - 1.0).abs() < 0.1, "{v}");
            let tiles = v["pixels_per_texel"]["tiles"].as_f64().unwrap();
            assert!(tiles > 0.9 && tiles < 1.1 * 2f64.sqrt(), "{v}");
        }
    }
    // Nothing is replaced without --force, and `--views closeups` lists
    // the close-ups alone.
    assert_eq!(ivga(&args).status.code(), Some(1));
    let mut closeups = args.to_vec();
    closeups.extend(["--views", "closeups", "--lighting", "raking", "--force"]);
    let report = run_json(&closeups);
    let views = report["views"].as_array().unwrap();
    assert_eq!(views.len() as u64, found);
    assert!(views.iter().all(|v| v["light_set"] == "raking"));
}

/// An asset without a mesh, a missing asset, a bad --view and a scan
/// without normals are refused
/// with a message that names the problem, before any output is written.
#[test]
fn errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let asset = dir.path().join("meta-only.ivga");
    let scan = dir.path().join("s.xyz");
    write_asset(&asset, false);
    write_scan(&scan, 10);
    let out = dir.path().join("out");
    let (a, s, o) = (
        asset.to_str().unwrap(),
        scan.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let r = ivga(&["appearance", a, "--scan", s, "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("no mesh") && e.contains("meta-only.ivga"), "{e}");
    let missing = dir.path().join("none.ivga");
    let r = ivga(&[
        "appearance",
        missing.to_str().unwrap(),
        "--scan",
        s,
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("none.ivga"));
    let r = ivga(&["appearance", a, "--scan", s, "--out", o, "--view", "1,2"]);
    assert_eq!(r.status.code(), Some(2));
    let field = dir.path().join("field.ivga");
    write_asset(&field, true);
    let f = field.to_str().unwrap();
    let r = ivga(&["appearance", f, "--scan", s, "--out", o, "--view", "0,0,0"]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("view direction"), "{e}");
    let bare = dir.path().join("bare.xyz");
    std::fs::write(
        &bare,
        "651235.0 6862111.0 120.1\n651235.5 6862111.5 120.0\n",
    )
    .unwrap();
    let r = ivga(&[
        "appearance",
        f,
        "--scan",
        bare.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("no point with a normal"), "{e}");
    assert!(!out.exists(), "nothing is written on an error");
}
