//! `ivga simplify` end to end: the asset it writes passes `ivga verify`,
//! its mesh reads back with the counts the command printed, its metadata
//! holds the build parameters, the source hashes and the quality report;
//! the quality figures the issue asks for on a generated statue and on the
//! Stanford bunny (mesh and registered range scans); exit codes.

use std::path::Path;
use std::process::Output;

mod common;
use common::{damage_record, ivga, ok_text, shared};

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn ok_json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "ivga failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("--json prints JSON")
}

/// Runs `ivga --json simplify INPUTS -o OUT ARGS`, checks the asset with
/// `ivga verify` and against the printed report, and returns the report.
fn simplify(inputs: &[&str], out: &Path, args: &[&str]) -> serde_json::Value {
    let o = out.to_str().unwrap();
    let mut all = vec!["--json", "simplify"];
    all.extend_from_slice(inputs);
    all.extend_from_slice(&["-o", o]);
    all.extend_from_slice(args);
    let r = ok_json(&ivga(&all));

    let v = ivga(&["verify", o]);
    assert!(
        v.status.success(),
        "verify rejected {o}: {}",
        String::from_utf8_lossy(&v.stdout)
    );

    let asset = ivga::format::open_file(out).unwrap();
    let mesh = asset.mesh().unwrap();
    let q = &r["quality"];
    assert_eq!(
        mesh.triangles.len() as u64,
        q["triangles"].as_u64().unwrap()
    );
    assert_eq!(mesh.positions.len() as u64, q["vertices"].as_u64().unwrap());
    assert_eq!(mesh.normals.len(), mesh.positions.len());
    assert!(mesh
        .tiles
        .iter()
        .all(|t| *t == ivga::format::TileAddress::NONE));

    let meta = asset.metadata().unwrap();
    let stored = &meta.params["simplify"]["report"];
    assert_eq!(&stored["quality"], q, "metadata holds the printed report");
    for phase in ["pass1_s", "triangulation_s", "tree_s", "pass2_s"] {
        assert!(r["timings"][phase].as_f64().unwrap() >= 0.0, "{phase}");
    }
    assert!(
        stored.get("timings").is_none(),
        "timings are printed, not stored (the asset is reproducible)"
    );
    assert!(meta.params["simplify"]["triangulation"]["cone_deg"].is_number());
    assert_eq!(
        meta.tool_version,
        format!("ivga {}", env!("CARGO_PKG_VERSION"))
    );
    for s in &meta.sources {
        let bytes = std::fs::read(&s.path).unwrap();
        assert_eq!(s.bytes, bytes.len() as u64, "{}", s.path);
        let h = xxhash_rust::xxh3::xxh3_64(&bytes);
        assert_eq!(s.hash, format!("xxh3-64:{h:016x}"), "{}", s.path);
    }
    // The points lie inside the stored bounds, and so does the mesh, up to
    // how far a representative may leave its cell (a point cloud's stays in
    // it: one cell; a mesh's within MESH_BOUND_CELLS of its centre).
    let out_cells = match r["input"].as_str() {
        Some("mesh") => ivga::simplify::cluster::MESH_BOUND_CELLS + 0.5,
        _ => 1.0,
    };
    let cell = r["cell"].as_f64().unwrap() * out_cells;
    for p in &mesh.positions {
        for (a, x) in p.iter().enumerate() {
            let w = *x as f64 + meta.origin[a];
            assert!(w >= meta.bounds.min[a] - cell && w <= meta.bounds.max[a] + cell);
        }
    }
    r
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// The 1k-point fixtures in every encoding give the same mesh: the
/// encodings hold the same values (the PLY's are floats, the XYZ's decimal
/// text of them).
#[test]
fn fixtures_in_every_encoding_give_one_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let mut counts = Vec::new();
    for name in [
        "statue-1k-binary-le.ply",
        "statue-1k-binary-be.ply",
        "statue-1k-ascii.ply",
    ] {
        let out = dir.path().join(format!("{name}.ivga"));
        let r = simplify(&[&fixture(name)], &out, &["--cell", "0.1"]);
        assert_eq!(r["input"], "points");
        assert_eq!(r["quality"]["points"], 1000);
        assert_eq!(r["quality"]["beyond_one_cell"], 0.0);
        counts.push((r["quality"]["triangles"].clone(), r["cells"].clone()));
    }
    assert!(counts.windows(2).all(|w| w[0] == w[1]), "{counts:?}");

    let text = ivga(&[
        "simplify",
        &fixture("statue-1k-binary-le.ply"),
        "-o",
        dir.path().join("human.ivga").to_str().unwrap(),
        "--cell",
        "0.1",
    ]);
    assert!(text.status.success());
    let s = String::from_utf8_lossy(&text.stdout);
    for line in [
        "triangles",
        "beyond 1 cell",
        "pass 1",
        "Mpoints/s",
        "peak memory",
    ] {
        assert!(s.contains(line), "report lacks {line:?}:\n{s}");
    }
}

/// A generated statue (200k points, 0.5 mm noise; 2 m tall) at a triangle
/// target: the figures for point inputs, and the target met. The
/// estimate scales the occupancy of a probe grid by `h^-2` and assumes two
/// triangles per vertex (Euler, closed surface); the welding of close
/// representatives and the curvature of the surface at the probe scale
/// make it land a few percent off (measured: +0.4% at 5,000 triangles),
/// hence the 15% bound.
#[test]
fn generated_statue_within_one_cell_no_layers() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("statue.ply");
    let g = ivga(&[
        "--quiet",
        "generate",
        "--shape",
        "statue",
        "--points",
        "200000",
        "--seed",
        "1",
        "--noise",
        "0.0005",
        "--float",
        "-o",
        ply.to_str().unwrap(),
    ]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let r = simplify(
        &[ply.to_str().unwrap()],
        &dir.path().join("statue.ivga"),
        &["--triangles", "5000"],
    );
    let q = &r["quality"];
    let t = f(&q["triangles"]);
    assert!((t / 5000.0 - 1.0).abs() < 0.15, "{t} triangles for 5000");
    assert!(f(&q["beyond_one_cell"]) <= 0.01, "{q}");
    assert!(f(&q["overlap_fraction"]) <= 1e-3, "{q}");
    assert_eq!(q["topology"]["non_manifold_edges"], 0);
    assert!(f(&q["normal_disagreement"]) <= 0.01, "{q}");
    assert_eq!(r["sample"][0], 200000, "the sample is the whole scan");
}

/// The Stanford bunny mesh (35,947 vertices) through Lindstrom's face rule
/// at 2 mm cells: every original vertex within a cell (the representatives
/// minimise their cell's face quadrics).
#[test]
fn bunny_mesh_input() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = shared("scans/meshes/bun_zipper.ply");
    let r = simplify(
        &[bunny.to_str().unwrap()],
        &dir.path().join("bunny.ivga"),
        &["--cell", "0.002"],
    );
    assert_eq!(r["input"], "mesh");
    assert_eq!(r["clustering"]["points"], 35947);
    assert_eq!(r["clustering"]["faces_in"], 69451);
    assert!(f(&r["quality"]["beyond_one_cell"]) <= 0.01, "{r}");
    assert!(f(&r["quality"]["mean_distance_cells"]) < 0.25, "{r}");
}

/// The bunny's three registered range scans (`bun.conf`) as one point
/// cloud, at 3 mm cells: the scans' faces index their own rows and are not
/// used; every member is hashed.
#[test]
fn bunny_range_scans_registered() {
    let dir = tempfile::tempdir().unwrap();
    let conf = shared("scans/bunny-range/bun.conf");
    let out = dir.path().join("range.ivga");
    let r = simplify(&[conf.to_str().unwrap()], &out, &["--cell", "0.003"]);
    assert_eq!(r["input"], "points");
    let q = &r["quality"];
    assert!(f(&q["beyond_one_cell"]) <= 0.01, "{q}");
    assert!(f(&q["overlap_fraction"]) <= 1e-3, "{q}");
    assert_eq!(q["topology"]["non_manifold_edges"], 0);
    let meta = ivga::format::open_file(&out).unwrap().metadata().unwrap();
    assert_eq!(meta.sources.len(), 4, "the .conf and its three scans");
}

fn write_xyz(dir: &Path, name: &str, pts: &[[f64; 3]]) -> String {
    let p = dir.join(name);
    let text: String = pts
        .iter()
        .map(|q| format!("{} {} {}\n", q[0], q[1], q[2]))
        .collect();
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn fails_with(args: &[&str], code: i32, words: &[&str]) {
    let o = ivga(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    for w in words {
        assert!(err.contains(w), "{args:?}: message lacks {w:?}: {err}");
    }
}

/// Points on a line and a single point span no surface: exit 1 with a
/// message that says so, whichever resolution was asked for.
#[test]
fn degenerate_inputs_exit_one() {
    let dir = tempfile::tempdir().unwrap();
    let line: Vec<[f64; 3]> = (0..500).map(|i| [i as f64 * 0.01, 1.0, 2.0]).collect();
    let line = write_xyz(dir.path(), "line.xyz", &line);
    let one = write_xyz(dir.path(), "one.xyz", &[[1.0, 2.0, 3.0]]);
    let out = dir.path().join("o.ivga");
    let o = out.to_str().unwrap();
    for res in [["--cell", "0.05"], ["--triangles", "100"]] {
        fails_with(
            &["simplify", &line, "-o", o, res[0], res[1]],
            1,
            &["line.xyz", "no surface"],
        );
    }
    fails_with(
        &["simplify", &one, "-o", o, "--cell", "0.05"],
        1,
        &["one.xyz", "no surface"],
    );
    fails_with(
        &["simplify", &one, "-o", o, "--triangles", "100"],
        1,
        &["one.xyz", "coincide"],
    );
    assert!(!out.exists(), "a failed build writes nothing");
}

#[test]
fn usage_errors_exit_two() {
    let f = fixture("statue-1k-binary-le.ply");
    fails_with(
        &["simplify", &f, "-o", "/nonexistent/x.ivga"],
        2,
        &["--cell"],
    );
    fails_with(
        &[
            "simplify",
            &f,
            "-o",
            "x.ivga",
            "--cell",
            "0.1",
            "--triangles",
            "9",
        ],
        2,
        &["cannot be used with"],
    );
}

#[test]
fn existing_output_kept_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.ivga");
    std::fs::write(&out, b"keep me").unwrap();
    let f = fixture("statue-1k-binary-le.ply");
    let o = out.to_str().unwrap();
    fails_with(&["simplify", &f, "-o", o, "--cell", "0.1"], 1, &["--force"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"keep me");
    let r = ivga(&[
        "--quiet", "simplify", &f, "-o", o, "--cell", "0.1", "--force",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(ivga::format::open_file(&out).unwrap().has_mesh());
}

#[test]
fn a_mesh_with_rejected_vertex_rows_is_refused_not_misjoined() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("nan-vertex.ply");
    std::fs::write(
        &mesh,
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n\
         element face 2\nproperty list uchar int vertex_indices\nend_header\n\
         0 0 0\nnan 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 2 3\n3 2 4 3\n",
    )
    .unwrap();
    let out_path = dir.path().join("out.ivga");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args([
            "simplify",
            mesh.to_str().unwrap(),
            "--cell",
            "0.1",
            "-o",
            out_path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rejected") && err.contains("line"), "{err}");
    assert!(!out_path.exists(), "no asset is written");
}

/// Point rows with a NaN or infinite coordinate are dropped, counted by
/// kind and placed (the first one's byte offset in a binary PLY, decoded
/// by columns; its line in text), and the rest is simplified.
#[test]
fn dropped_point_rows_are_counted_and_placed() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("statue.ply");
    let p = ply.to_str().unwrap();
    ok_text(&ivga(&[
        "-q", "generate", "--points", "5000", "--float", "-o", p,
    ]));
    // Records 7 and 9 (24 bytes each: float x, y, z, nx, ny, nz).
    let first_at = damage_record(&ply, 24, 7, 1, f32::NAN);
    damage_record(&ply, 24, 9, 0, f32::NEG_INFINITY);
    let r = simplify(&[p], &dir.path().join("p.ivga"), &["--cell", "0.1"]);
    let c = &r["clustering"];
    assert_eq!(c["points"], 4998, "{c}");
    assert_eq!(
        (c["rejects"]["nan"].as_u64(), c["rejects"]["inf"].as_u64()),
        (Some(1), Some(1)),
        "{c}"
    );
    let first = r["first_reject"].as_str().unwrap();
    assert!(
        first.ends_with(&format!("statue.ply: byte {first_at}")),
        "{first}"
    );

    let xyz = write_xyz(
        dir.path(),
        "s.xyz",
        &[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ],
    );
    let mut text = std::fs::read_to_string(&xyz).unwrap();
    text.push_str("1 nan 0\n0.5 0.5 0\n");
    std::fs::write(&xyz, text).unwrap();
    let out = dir.path().join("x.ivga");
    let o = out.to_str().unwrap();
    let report = ok_text(&ivga(&["simplify", &xyz, "--cell", "0.5", "-o", o]));
    assert!(
        report.contains("1 rows dropped (1 NaN") && report.contains("s.xyz: line 5"),
        "{report}"
    );
}
