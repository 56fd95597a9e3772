//! Issue 22, items 16 to 21: messages and exit codes as a new user meets
//! them. Usage errors exit 2 with the option's own message; a result that
//! misses its request badly is an error saying what was asked, what is
//! possible and what to do; `--json` carries what the text says; `extract`
//! says what it could not do; an output's name matches what is written.

mod common;

use std::path::Path;

use common::ivga;

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Runs `ivga args`, expects exit `code` and every word in its stderr;
/// returns stderr.
fn fails_with(args: &[&str], code: i32, words: &[&str]) -> String {
    let o = ivga(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    for w in words {
        assert!(err.contains(w), "{args:?}: message lacks {w:?}: {err}");
    }
    err
}

/// A small asset (mesh and tiles, no grids) built from the 1k statue.
fn small_asset(dir: &Path) -> String {
    let out = dir.join("small.ivga");
    let o = out.to_str().unwrap();
    let r = ivga(&[
        "build",
        &fixture("statue-1k-binary-le.ply"),
        "-o",
        o,
        "--cell",
        "0.1",
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    o.to_string()
}

/// Item 17: `--cell 0` exited 1; `--cell -1` got clap's tip `use '-- -1'`;
/// `generate --noise -0.1` said "unexpected argument '-0'".
#[test]
fn usage_errors_exit_2_and_negative_numbers_reach_the_validator() {
    let f = fixture("statue-1k-binary-le.ply");
    for cell in ["0", "-1", "nan", "1e400"] {
        let err = fails_with(
            &["build", &f, "-o", "x.ivga", "--cell", cell],
            2,
            &["--cell", "positive finite"],
        );
        assert!(!err.contains("'-- "), "{err}");
    }
    fails_with(
        &["generate", "-o", "g.ply", "--noise", "-0.1"],
        2,
        &["--noise", "found -0.1"],
    );
    fails_with(
        &[
            "build",
            &f,
            "-o",
            "x.ivga",
            "--cell",
            "0.1",
            "--max-distance",
            "-2",
        ],
        2,
        &["--max-distance", "at most 4"],
    );
    fails_with(&["extract", "x.ivga"], 2, &["nothing to extract", "--mesh"]);
    fails_with(
        &[
            "appearance",
            "x.ivga",
            "--scan",
            &f,
            "--out",
            "d",
            "--fov",
            "-3",
        ],
        2,
        &["--fov", "between 0 and 180"],
    );
}

/// Item 16: `--triangles 1000000000` on a small scan exited 0 with a mesh
/// of 2 triangles; `--triangles 1` blamed the points.
#[test]
fn triangle_requests_the_points_cannot_meet_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("s.ply");
    let s = scan.to_str().unwrap();
    let g = ivga(&["generate", "--points", "20000", "-o", s, "-q"]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.path().join("o.ivga");
    let o = out.to_str().unwrap();
    for n in ["1000000000", "10000000", "1000000"] {
        fails_with(
            &["build", s, "-o", o, "--triangles", n],
            1,
            &[
                "s.ply",
                &format!("--triangles {n}"),
                "20000 points",
                "at most about 40000",
                "--triangles 10000",
            ],
        );
    }
    for n in ["1", "4", "10"] {
        let err = fails_with(
            &["simplify", s, "-o", o, "--triangles", n],
            1,
            &[&format!("--triangles {n} is too few"), "at least 100"],
        );
        assert!(!err.contains("lie on a line"), "{err}");
    }
    assert!(!out.exists(), "a refused request writes nothing");
    // A request the points can meet is met within the factor the checks
    // allow.
    let r = ivga(&["simplify", s, "-o", o, "--triangles", "2000", "--json"]);
    let j = common::ok_json(&r);
    let got = j["quality"]["triangles"]
        .as_u64()
        .expect("quality.triangles");
    assert!((500..=8000).contains(&got), "{got}");
}

/// Item 18: `--json` lacked the bake's warnings; `query --json` printed
/// CSV; `verify --json` was one line where the others are pretty.
#[test]
fn json_carries_the_warnings_and_every_json_is_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.ivga");
    let o = out.to_str().unwrap();
    let f = fixture("statue-1k-binary-le.ply");
    // A reach of 0.05 cells leaves a fifth of the points unsplatted.
    let args = [
        "build",
        &f,
        "-o",
        o,
        "--cell",
        "0.1",
        "--max-distance",
        "0.05",
    ];
    let text = common::ok_text(&ivga(&args));
    assert!(
        text.contains("warning") && text.contains("not splatted"),
        "{text}"
    );
    let mut json_args = args.to_vec();
    json_args.extend(["--force", "--json"]);
    let j = common::ok_json(&ivga(&json_args));
    let w = j["warnings"].as_array().expect("warnings");
    assert!(
        w.iter()
            .any(|w| w.as_str().is_some_and(|w| w.contains("not splatted"))),
        "{j}"
    );

    let q = dir.path().join("q.csv");
    std::fs::write(&q, "x,y,z\n0.1,0.2,0.3\n0,0,1\n").unwrap();
    let r = ivga(&[
        "query",
        o,
        "--normals",
        "--points",
        q.to_str().unwrap(),
        "--json",
    ]);
    let j = common::ok_json(&r);
    let rows = j["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    assert!(
        rows[0]["nx"].is_number() && rows[1]["triangle"].is_number(),
        "{j}"
    );

    let r = ivga(&["verify", o, "--json"]);
    let text = String::from_utf8_lossy(&r.stdout).into_owned();
    assert!(text.lines().count() > 3, "pretty, as the others: {text}");
    let j = common::ok_json(&r);
    assert_eq!(j["ok"], true);
}

/// Item 19: `extract` with nothing to do, `--grid` on an asset without
/// grids, `--tiles` on one without tiles exited 0 silently; `--mesh` into
/// a missing folder failed while `--tiles` created its folder.
#[test]
fn extract_says_what_it_could_not_do() {
    let dir = tempfile::tempdir().unwrap();
    let a = small_asset(dir.path());
    let grids = dir.path().join("grids");
    fails_with(
        &["extract", &a, "--grid", grids.to_str().unwrap()],
        1,
        &["small.ivga", "holds no grids", "nothing written"],
    );
    assert!(!grids.exists(), "nothing written, no folder made");
    // A mesh-only asset (simplify writes no tiles).
    let m = dir.path().join("mesh-only.ivga");
    let r = ivga(&[
        "simplify",
        &fixture("statue-1k-binary-le.ply"),
        "-o",
        m.to_str().unwrap(),
        "--cell",
        "0.1",
        "-q",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let tiles = dir.path().join("tiles");
    fails_with(
        &[
            "extract",
            m.to_str().unwrap(),
            "--tiles",
            tiles.to_str().unwrap(),
        ],
        1,
        &["holds no tile pages", "nothing written"],
    );
    // One rule for folders: --mesh creates its folder as --tiles does;
    // what could not be done is still said, as a warning.
    let ply = dir.path().join("new/folder/m.ply");
    let r = ivga(&[
        "extract",
        &a,
        "--mesh",
        ply.to_str().unwrap(),
        "--grid",
        grids.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(ply.exists());
    assert!(
        err.contains("warning") && err.contains("holds no grids"),
        "{err}"
    );
}

/// Item 20: `convert -o x.xyz` wrote a binary PLY named `.xyz`; `build -o
/// out.ply` wrote an asset named `.ply`.
#[test]
fn outputs_are_named_by_what_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("statue-1k-binary-le.ply");
    let xyz = dir.path().join("x.xyz");
    fails_with(
        &["convert", &f, "-o", xyz.to_str().unwrap()],
        2,
        &["x.xyz", "writes .ply", "*.ply"],
    );
    let ply = dir.path().join("out.ply");
    for tool in ["build", "simplify"] {
        fails_with(
            &[tool, &f, "-o", ply.to_str().unwrap(), "--cell", "0.1"],
            2,
            &["out.ply", "writes .ivga"],
        );
    }
    fails_with(
        &["generate", "--points", "10", "-o", xyz.to_str().unwrap()],
        2,
        &["writes .ply"],
    );
    assert!(!xyz.exists() && !ply.exists());
    let ok = ivga(&[
        "generate",
        "--points",
        "10",
        "--format",
        "xyz",
        "-o",
        xyz.to_str().unwrap(),
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

/// Item 21: huge numbers printed as 300 digits; an outlier at 1e300 read
/// as "all points coincide"; a cell larger than the scan blamed the
/// points; chunk errors of `query` and `extract` lacked the asset's name.
#[test]
fn messages_name_the_file_and_the_cause_in_few_digits() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("statue-1k-binary-le.ply");
    let o = dir.path().join("o.ivga");
    let o = o.to_str().unwrap();
    let err = fails_with(
        &["simplify", &f, "-o", o, "--cell", "1e298"],
        1,
        &["--cell 1e298 is too coarse", "smaller --cell"],
    );
    assert!(err.len() < 400 && !err.contains("0000000000"), "{err}");

    let xyz = dir.path().join("outlier.xyz");
    let mut text: String = (0..300)
        .map(|i| format!("{} {} {}\n", i % 17, i % 13, (i % 7) as f64 * 0.5))
        .collect();
    text.push_str("1e300 0 0\n");
    std::fs::write(&xyz, text).unwrap();
    let err = fails_with(
        &[
            "simplify",
            xyz.to_str().unwrap(),
            "-o",
            o,
            "--triangles",
            "100",
        ],
        1,
        &["outlier.xyz", "1e300", "outlier"],
    );
    assert!(!err.contains("coincide"), "{err}");

    // A flipped byte in the last tile page's stored bytes.
    let a = small_asset(dir.path());
    let bytes = std::fs::read(&a).unwrap();
    let asset = ivga::format::Asset::open(bytes.as_slice()).unwrap();
    let page = asset
        .toc()
        .iter()
        .rfind(|e| e.kind == ivga::format::ChunkKind::TilePage)
        .expect("a tile page")
        .raw;
    let mut bad = bytes.clone();
    bad[page.offset as usize] ^= 1;
    let damaged = dir.path().join("damaged.ivga");
    std::fs::write(&damaged, bad).unwrap();
    let d = damaged.to_str().unwrap();
    let q = dir.path().join("q.csv");
    std::fs::write(&q, "0,0,1\n").unwrap();
    fails_with(
        &["query", d, "--normals", "--points", q.to_str().unwrap()],
        1,
        &["damaged.ivga", "CRC-32C"],
    );
    let tiles = dir.path().join("t");
    fails_with(
        &["extract", d, "--tiles", tiles.to_str().unwrap()],
        1,
        &["damaged.ivga", "CRC-32C"],
    );
}

/// Item 21: `build --measure` on a scan without normals printed
/// `median 180.000 deg ... (0 points)`; CR-only line endings read as
/// "more than 64 columns"; the sample line said "every 1th".
#[test]
fn messages_say_what_happened_not_what_a_formula_gave() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("nn.ply");
    let s = scan.to_str().unwrap();
    let g = ivga(&[
        "generate",
        "--points",
        "5000",
        "--no-normals",
        "-o",
        s,
        "-q",
    ]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.path().join("nn.ivga");
    let o = out.to_str().unwrap();
    let text = common::ok_text(&ivga(&["build", s, "-o", o, "--cell", "0.1", "--measure"]));
    assert!(!text.contains("180.000"), "{text}");
    assert!(
        text.contains("not measured: no point has a normal"),
        "{text}"
    );
    let j = common::ok_json(&ivga(&[
        "build",
        s,
        "-o",
        o,
        "--cell",
        "0.1",
        "--measure",
        "--force",
        "--json",
    ]));
    assert_eq!(j["accuracy"]["baked"]["points"], 0);
    assert!(j["accuracy"]["baked"]["median_deg"].is_null(), "{j}");

    let cr = dir.path().join("cr.xyz");
    std::fs::write(&cr, "1 2 3\r4 5 6\r7 8 9\r").unwrap();
    let err = fails_with(
        &["inspect", cr.to_str().unwrap()],
        1,
        &["cr.xyz", "CR alone", "LF or CRLF"],
    );
    assert!(!err.contains("columns"), "{err}");

    let t = common::ok_text(&ivga(&[
        "simplify",
        s,
        "-o",
        dir.path().join("t.ivga").to_str().unwrap(),
        "--triangles",
        "500",
    ]));
    assert!(!t.contains("1th"), "{t}");
}
