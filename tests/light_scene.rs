//! Scene files: every mistake is an error naming the file, the line and
//! the key, found before any work starts; and `ivga reference` end to end.

mod common;
mod light_support;

use common::{ivga, ok_json};
use light_support::SceneDir;

/// The error of checking `text` as a scene file.
fn error_of(d: &SceneDir, text: &str) -> String {
    let p = d.path("bad.toml");
    std::fs::write(&p, text).unwrap();
    match ivga::light::Scene::load(&p) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

fn with_floor(d: &SceneDir) {
    d.square("floor.ply", 1.0);
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let d = SceneDir::new();
    with_floor(&d);
    let e = error_of(
        &d,
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbdo = [1, 1, 1]\n",
    );
    assert!(e.contains("bad.toml: line 4") && e.contains("albdo"), "{e}");
}

#[test]
fn missing_file_is_named_with_its_line_and_key() {
    let d = SceneDir::new();
    let e = error_of(
        &d,
        "\n[[object]]\nname = \"floor\"\nmesh = \"nowhere.ply\"\n",
    );
    assert!(
        e.contains("line 4") && e.contains("key `mesh`") && e.contains("nowhere.ply"),
        "{e}"
    );
}

#[test]
fn wrong_type_is_named_with_its_line() {
    let d = SceneDir::new();
    with_floor(&d);
    let e = error_of(
        &d,
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = \"white\"\n",
    );
    assert!(e.contains("line 4"), "{e}");
}

#[test]
fn negative_radiance_is_refused() {
    let d = SceneDir::new();
    with_floor(&d);
    let e = error_of(
        &d,
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\n\n[[light]]\ntype = \"rect\"\ncentre = [0, 0, 1]\n\
         edge1 = [1, 0, 0]\nedge2 = [0, 1, 0]\nradiance = [1, -1, 1]\n",
    );
    assert!(
        e.contains("line 10") && e.contains("key `radiance`") && e.contains(">= 0"),
        "{e}"
    );
}

#[test]
fn out_of_range_and_inconsistent_values_are_refused() {
    let d = SceneDir::new();
    with_floor(&d);
    let obj = "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\n";
    let cases: &[(&str, &str)] = &[
        ("[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = [1.2, 0, 0]\n", "albedo"),
        ("[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nscale = 0\n", "scale"),
        ("[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nasset = \"floor.ply\"\n", "exactly one"),
        ("[[object]]\nname = \"a\"\nmesh = \"floor.ply\"\n[[object]]\nname = \"a\"\nmesh = \"floor.ply\"\n", "second object"),
        ("[[object]]\nname = \"s\"\nscan = \"floor.ply\"\n", "cell"),
        ("[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\ngrid = { resolution = [13, 0, 10] }\n", "resolution"),
        ("", "no [[object]]"),
    ];
    for (text, needle) in cases {
        let e = error_of(&d, text);
        assert!(e.contains(needle), "{text:?}: {e}");
    }
    let lights: &[(&str, &str)] = &[
        ("type = \"rect\"\ncentre = [0, 0, 1]\nedge1 = [1, 0, 0]\nedge2 = [2, 0, 0]\nradiance = [1, 1, 1]\n", "no area"),
        ("type = \"point\"\nposition = [0, 0, 1]\nintensity = [1, 1, 1]\nradius = 2\n", "takes no `radius`"),
        ("type = \"spot\"\nposition = [0, 0, 1]\ndirection = [0, 0, -1]\nintensity = [1, 1, 1]\nouter = 200\n", "outer"),
        ("type = \"disk\"\ncentre = [0, 0, 1]\nnormal = [0, 0, 0]\nradius = 1\nradiance = [1, 1, 1]\n", "non-zero direction"),
        ("type = \"laser\"\n", "laser"),
        ("type = \"point\"\nposition = [0, 0, 1]\n", "needs `intensity`"),
        ("type = \"environment\"\nfile = \"none.exr\"\n", "none.exr"),
    ];
    for (light, needle) in lights {
        let e = error_of(&d, &format!("{obj}[[light]]\n{light}"));
        assert!(e.contains(needle) && e.contains("line"), "{light:?}: {e}");
    }
    let e = error_of(
        &d,
        &format!("{obj}[[camera]]\nname = \"c\"\nposition = [0, 0, 1]\ntarget = [0, 0, 1]\n"),
    );
    assert!(e.contains("target"), "{e}");
    let e = error_of(&d, &format!("{obj}[render]\nsamples = 0\n"));
    assert!(e.contains("samples"), "{e}");
}

fn room() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes/room.toml").to_string()
}

#[test]
fn reference_writes_irradiance_rows_and_refuses_to_overwrite() {
    let d = SceneDir::new();
    let pts = d.path("p.csv");
    std::fs::write(
        &pts,
        "object,x,y,z,nx,ny,nz\nfloor,0.2,0.2,0,0,0,1\n# a comment\nback,0.5,1,0.5,0,-1,0\n",
    )
    .unwrap();
    let out = d.path("e.csv");
    let (pts_s, out_s) = (pts.to_str().unwrap(), out.to_str().unwrap());
    let r = ivga(&[
        "--json",
        "reference",
        &room(),
        "--points",
        pts_s,
        "--samples",
        "64",
        "--quantity",
        "indirect",
        "-o",
        out_s,
    ]);
    let j = ok_json(&r);
    assert_eq!(j["points"], 2);
    assert_eq!(j["paths"], 128);
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "object,x,y,z,nx,ny,nz,E_r,E_g,E_b,se_r,se_g,se_b");
    assert_eq!(lines.len(), 3);
    for l in &lines[1..] {
        let v: Vec<f64> = l.split(',').skip(7).map(|c| c.parse().unwrap()).collect();
        assert!(
            v[..3].iter().all(|e| *e > 0.1) && v[3..].iter().all(|s| *s >= 0.0),
            "{l}"
        );
    }
    // An existing output is kept without --force.
    let again = ivga(&["reference", &room(), "--points", pts_s, "-o", out_s]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
    // The points file cannot be the output, even with --force.
    let same = ivga(&[
        "reference",
        &room(),
        "--points",
        pts_s,
        "-o",
        pts_s,
        "--force",
    ]);
    assert_eq!(same.status.code(), Some(1));
    assert!(std::fs::read_to_string(&pts).unwrap().contains("floor,0.2"));
}

#[test]
fn reference_names_the_bad_row() {
    let d = SceneDir::new();
    let pts = d.path("p.csv");
    for (text, needle) in [
        ("0.2,0.2,0,0,0,1\n0.2,0.2,zero,0,0,1\n", "line 2"),
        ("0.2,0.2,0,0,0\n", "found 5 fields"),
        ("0.2,0.2,0,0,0,0\n", "non-zero normal"),
        ("statue,0.2,0.2,0,0,0,1\n", "no object named \"statue\""),
    ] {
        std::fs::write(&pts, text).unwrap();
        let r = ivga(&["reference", &room(), "--points", pts.to_str().unwrap()]);
        assert_eq!(r.status.code(), Some(1), "{text}");
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(e.contains(needle) && e.contains("p.csv"), "{text}: {e}");
    }
}

#[test]
fn reference_renders_a_camera_to_png_and_exr() {
    let d = SceneDir::new();
    for name in ["room.png", "room.exr"] {
        let out = d.path(name);
        let r = ivga(&[
            "-q",
            "reference",
            &room(),
            "--camera",
            "main",
            "--samples",
            "2",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(std::fs::metadata(&out).unwrap().len() > 100);
    }
    let img = image::open(d.path("room.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (160, 160));
    // The red wall on the left, the green one on the right.
    let left = img.get_pixel(5, 80);
    let right = img.get_pixel(154, 80);
    assert!(
        left[0] > left[1] && right[1] > right[0],
        "left {left:?}, right {right:?}"
    );
    let r = ivga(&[
        "reference",
        &room(),
        "--camera",
        "nope",
        "-o",
        d.path("x.png").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr)
        .contains("no camera named \"nope\" (the scene has main)"));
    let r = ivga(&[
        "reference",
        &room(),
        "--camera",
        "main",
        "-o",
        d.path("x.jpg").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1));
}

/// The held-out kind of scene: a closed room of PLY walls with coloured
/// albedos, a one-sided rectangle light under the ceiling, and a scanned
/// statue standing on the floor, both as an `ivga build` asset (shaded
/// with its normal-map tiles) and as the raw scan simplified on load.
#[test]
fn a_scanned_statue_in_a_room_is_expressible_without_code() {
    let d = SceneDir::new();
    let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures");
    let scan = format!("{fixtures}/statue-1k-binary-le.ply");
    let asset = d.statue_asset("statue.ivga");
    let mut text = String::new();
    for (name, albedo) in [
        ("floor", "[0.7, 0.7, 0.7]"),
        ("ceiling", "[0.7, 0.7, 0.7]"),
        ("back", "[0.7, 0.7, 0.7]"),
        ("front", "[0.7, 0.7, 0.7]"),
        ("left", "[0.6, 0.1, 0.1]"),
        ("right", "[0.1, 0.5, 0.1]"),
    ] {
        text.push_str(&format!(
            "[[object]]\nname = \"{name}\"\nmesh = \"{fixtures}/scenes/{name}.ply\"\nalbedo = {albedo}\nscale = 3\n\n"
        ));
    }
    // The statue's bounds are about +-0.35 by +-0.32 by +-0.97 around the
    // origin: lifted onto the floor of the 3 m room.
    for (name, source) in [
        ("statue", format!("asset = \"{}\"", asset.display())),
        ("statue_scan", format!("scan = \"{scan}\"\ntriangles = 300")),
    ] {
        let shift = if name == "statue" { "1.0" } else { "2.0" };
        let mut t = text.clone();
        t.push_str(&format!(
            "[[object]]\nname = \"{name}\"\n{source}\ntranslate = [{shift}, 1.5, 0.97]\nalbedo = [0.8, 0.75, 0.7]\n\n\
             [[light]]\ntype = \"rect\"\ncentre = [1.5, 1.5, 2.98]\nedge1 = [0.6, 0, 0]\nedge2 = [0, -0.6, 0]\nradiance = [15, 15, 15]\n"
        ));
        let scene = d.path("room.toml");
        std::fs::write(&scene, t).unwrap();
        let pts = d.path("p.csv");
        std::fs::write(
            &pts,
            format!(
                "floor,0.5,0.5,0,0,0,1\nfloor,{shift},2.2,0,0,0,1\n{name},{shift},1.5,2.0,0,0,1\n"
            ),
        )
        .unwrap();
        let r = ivga(&[
            "--json",
            "reference",
            scene.to_str().unwrap(),
            "--points",
            pts.to_str().unwrap(),
            "--samples",
            "32",
            "--quantity",
            "indirect",
            "-o",
            d.path("e.csv").to_str().unwrap(),
            "--force",
        ]);
        let j = ok_json(&r);
        assert_eq!(j["objects"], 7);
        assert!(j["triangles"].as_u64().unwrap() > 100, "{j}");
        if name == "statue_scan" {
            // Ground truth traces the finest mesh of the scan, the scene's
            // own 300-triangle one is what the grids will be computed on.
            let scene = ivga::light::Scene::load(&scene).unwrap();
            let simplified = ivga::light::World::load(&scene).unwrap().triangle_count();
            assert!(
                j["triangles"].as_u64().unwrap() as usize > simplified + 200,
                "{j} against {simplified}"
            );
        }
        let out = std::fs::read_to_string(d.path("e.csv")).unwrap();
        for l in out.lines().skip(1) {
            let e: f64 = l.split(',').nth(7).unwrap().parse().unwrap();
            assert!(e > 0.0 && e.is_finite(), "{name}: {l}");
        }
    }
}

/// `--json` without `-o` prints one JSON object (the summary and the
/// rows), never CSV and JSON mixed on one stream.
#[test]
fn reference_json_without_output_is_one_json_document() {
    let d = SceneDir::new();
    let pts = d.path("p.csv");
    std::fs::write(&pts, "0.2,0.2,0,0,0,1\n0.5,0.999,0.5,0,-1,0\n").unwrap();
    let r = ivga(&[
        "--json",
        "reference",
        &room(),
        "--points",
        pts.to_str().unwrap(),
        "--samples",
        "8",
    ]);
    let j = ok_json(&r);
    assert_eq!(j["summary"]["points"], 2);
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert!(
        rows[0]["E_r"].as_f64().unwrap() > 0.0 && rows[1]["z"].as_f64() == Some(0.5),
        "{j}"
    );
}
