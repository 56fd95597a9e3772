//! Issue 28, "The chain": `ivga light SCENE.toml -o LIT` on a scene whose
//! object is a raw scan builds its asset (with normal-map tiles) into the
//! cache beside the lit folder, reuses it while the scan and the
//! parameters are unchanged, and rebuilds it (removing the stale entry)
//! when the scan is touched or the object's resolution changes. Whether
//! it rebuilt is read from the JSON report's `scan_assets[].built`, not
//! from timings.

mod common;

use std::path::Path;

use common::{ivga, ok_json, ok_text};

const FLOOR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes/floor.ply");

fn scene(dir: &Path, triangles: u32) -> String {
    let path = dir.join("scene.toml");
    std::fs::write(
        &path,
        format!(
            "units = \"m\"\n\
             [[object]]\nname = \"floor\"\nmesh = \"{FLOOR}\"\n\
             [[object]]\nname = \"statue\"\nscan = \"statue.ply\"\ntriangles = {triangles}\n\
             scale = 0.3\ntranslate = [0.5, 0.5, 0.2]\n\
             [[light]]\ntype = \"rect\"\ncentre = [0.5, 0.5, 0.99]\n\
             edge1 = [0.25, 0, 0]\nedge2 = [0, -0.25, 0]\nradiance = [20, 20, 20]\n"
        ),
    )
    .unwrap();
    path.to_str().unwrap().to_owned()
}

/// `ivga --json light`, and its one scan asset's report.
fn light(scene: &str, lit: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["--json", "light", scene, "-o", lit, "--samples", "2"];
    args.extend_from_slice(extra);
    let r = ok_json(&ivga(&args));
    let assets = r["scan_assets"].as_array().unwrap();
    assert_eq!(assets.len(), 1, "{r}");
    assert_eq!(assets[0]["object"], "statue");
    assets[0].clone()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn scan_objects_are_built_once_reused_and_rebuilt_when_stale() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("statue.ply");
    ok_text(&ivga(&[
        "-q",
        "generate",
        "--points",
        "30000",
        "--normals",
        "--format",
        "ply-binary-le",
        "-o",
        scan.to_str().unwrap(),
    ]));
    let scan_bytes = std::fs::read(&scan).unwrap();
    let s = scene(dir.path(), 1500);
    let lit = dir.path().join("lit");
    let l = lit.to_str().unwrap();
    let cache = dir.path().join("lit.assets");

    let first = light(&s, l, &[]);
    assert_eq!(first["built"], true, "{first}");
    let asset = first["asset"].as_str().unwrap().to_owned();
    assert!(Path::new(&asset).starts_with(&cache), "{asset}");
    // The lit object carries the built asset's normal-map tiles.
    let info = ok_text(&ivga(&["info", lit.join("statue.ivga").to_str().unwrap()]));
    assert!(info.contains("normal-map tiles"), "{info}");

    let second = light(&s, l, &["--force"]);
    assert_eq!(
        second["built"], false,
        "{second}: an up-to-date asset was rebuilt"
    );
    assert_eq!(second["asset"], asset.as_str());
    assert_eq!(second["build_s"], 0.0);

    // Touched: same bytes, new modification time, so the key differs.
    let f = std::fs::File::options().write(true).open(&scan).unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(5))
        .unwrap();
    drop(f);
    let third = light(&s, l, &["--force"]);
    assert_eq!(third["built"], true, "{third}: a stale asset was reused");
    assert_ne!(third["asset"], asset.as_str());
    assert_eq!(third["removed_stale"], 1);
    assert_eq!(entries(&cache).len(), 1, "{:?}", entries(&cache));

    // Another resolution is another asset.
    let s = scene(dir.path(), 1000);
    let fourth = light(&s, l, &["--force"]);
    assert_eq!(fourth["built"], true, "{fourth}");
    assert_ne!(fourth["asset"], third["asset"]);

    // A damaged entry is rebuilt, not trusted.
    let entry = fourth["asset"].as_str().unwrap().to_owned();
    std::fs::write(&entry, b"not an asset").unwrap();
    let fifth = light(&s, l, &["--force"]);
    assert_eq!(fifth["built"], true, "{fifth}");
    assert_eq!(fifth["asset"], entry.as_str());

    // The scan was only read.
    assert!(std::fs::read(&scan).unwrap() == scan_bytes);
}
