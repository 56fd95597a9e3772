//! `ivga info`, `ivga verify`, `ivga extract` on generated assets: exit
//! codes, the JSON summary's arithmetic, and the extracted files' shapes.

use std::path::Path;
use std::process::{Command, Output};

use ivga::format::example::{self, ExampleParams};

fn ivga(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .output()
        .unwrap()
}

fn asset(dir: &Path) -> String {
    let path = dir.join("a.ivga");
    std::fs::write(
        &path,
        example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap(),
    )
    .unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn info_json_accounts_for_every_byte() {
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    let out = ivga(&["info", "--json", &a]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["version"], "1.1");
    let file = v["file_bytes"].as_u64().unwrap();
    let parts = v["parts"].as_array().unwrap();
    let stored: u64 = parts
        .iter()
        .map(|p| p["stored_bytes"].as_u64().unwrap())
        .sum();
    assert_eq!(stored + v["header_and_toc_bytes"].as_u64().unwrap(), file);
    let frac: f64 = parts
        .iter()
        .map(|p| p["fraction_of_file"].as_f64().unwrap())
        .sum();
    assert!((frac - stored as f64 / file as f64).abs() < 1e-12);
    assert_eq!(v["chunks"].as_array().unwrap().len(), 7);
    let human = ivga(&["info", &a]);
    assert!(human.status.success());
    assert!(String::from_utf8_lossy(&human.stdout).contains("normal-map tiles"));
}

#[test]
fn verify_exits_1_on_any_fault() {
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    assert_eq!(ivga(&["verify", &a]).status.code(), Some(0));
    let mut b = std::fs::read(&a).unwrap();
    let mid = b.len() / 2;
    b[mid] ^= 4;
    std::fs::write(&a, &b).unwrap();
    let out = ivga(&["verify", &a]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("CRC-32C mismatch") && err.contains("chunk"),
        "{err}"
    );
    std::fs::write(&a, &b[..100]).unwrap();
    assert_eq!(ivga(&["verify", &a]).status.code(), Some(1));
}

#[test]
fn extract_writes_ply_png_and_exr() {
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    let d = dir.path();
    let (ply, tiles, grid) = (d.join("m.ply"), d.join("tiles"), d.join("grid"));
    let args = [
        "extract",
        &a,
        "--mesh",
        ply.to_str().unwrap(),
        "--tiles",
        tiles.to_str().unwrap(),
        "--grid",
        grid.to_str().unwrap(),
    ];
    let out = ivga(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p = std::fs::read(&ply).unwrap();
    let end = p.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let text = String::from_utf8_lossy(&p[..end]);
    assert!(
        text.contains("element vertex 9") && text.contains("element face 8"),
        "{text}"
    );
    // The example's origin is in map coordinates (6.9e6 m, where f32
    // values lie half a metre apart): positions are double. 9 vertices x
    // (24 + 12 + 4) bytes, 8 faces x (1 + 12 + 8) bytes.
    assert!(text.contains("property double x"), "{text}");
    assert_eq!(p.len() - end, 9 * 40 + 8 * 21);
    // Page 0 holds 4 tiles of 4 x 4, each with a one-texel gutter: a 2 x 2
    // atlas of 6 x 6 cells.
    let img = image::open(tiles.join("page-00000.png")).unwrap();
    assert_eq!((img.width(), img.height()), (12, 12));
    assert!(matches!(img, image::DynamicImage::ImageRgb16(_)));
    assert!(tiles.join("page-00001.exr").exists());
    // The 2 x 2 x 2 grid gives two z slices; the 2 x 3 plane grid one image.
    for z in 0..2 {
        assert!(grid.join(format!("grid3-0-z{z:03}.exr")).exists());
    }
    let g2 = image::open(grid.join("grid2-0.png")).unwrap();
    assert_eq!((g2.width(), g2.height()), (2, 3));
    // Existing outputs are kept without --force.
    assert_eq!(ivga(&args).status.code(), Some(1));
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(ivga(&forced).status.success());
}
