//! `ivga build` end to end on generated statues with exact normals: the
//! baked normals' accuracy, the asset's integrity, `ivga query`, the memory
//! budget's refusal, height splatting for scans without normals.

mod common;

use std::path::Path;

use common::{damage_record, ivga, ok_json, ok_text};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A statue of `points` points, exact normals, no noise.
fn statue(dir: &Path, points: u32, extra: &[&str]) -> String {
    let p = dir.join(format!("statue-{points}.ply"));
    let n = points.to_string();
    let mut args = vec![
        "-q", "generate", "--shape", "statue", "--points", &n, "--seed", "3", "--float",
    ];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", p.to_str().unwrap()]);
    let out = ivga(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    p.to_str().unwrap().to_owned()
}

/// A statue of `points` points (see [`statue`]) and the asset that
/// `command` (`simplify` or `build`) makes of it at cells of `cell`: the
/// scan's path and the asset's.
fn statue_asset(dir: &Path, points: u32, command: &str, cell: &str) -> (String, String) {
    let scan = statue(dir, points, &[]);
    let asset = dir.join("s.ivga").to_str().unwrap().to_owned();
    ok_text(&ivga(&["-q", command, &scan, "-o", &asset, "--cell", cell]));
    (scan, asset)
}

/// The baked normals, sampled where each original point projects, stay
/// close to the points' exact normals and far better than the vertex
/// normals; the seams between tiles differ less than two points one texel
/// apart inside one tile do; the asset verifies, and `query` gives back the
/// normal the bake measured. (300k points undersample the statue's
/// grooves, so the bounds are those measured for this scan, 0.36 and 4.97
/// degrees, with a margin; the figures at the default settings come
/// from denser statues, `tools/bench/bench-bake.sh`.)
#[test]
fn statue_bake_accuracy_query_and_verify() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 300_000, &[]);
    let asset = dir.path().join("s.ivga");
    let a = asset.to_str().unwrap();
    let r = ok_json(&ivga(&[
        "--json",
        "build",
        &scan,
        "-o",
        a,
        "--cell",
        "0.03",
        "--tile-res",
        "32",
        "--measure",
    ]));
    let acc = &r["accuracy"];
    let (median, p95) = (f(&acc["baked"]["median_deg"]), f(&acc["baked"]["p95_deg"]));
    assert!(median <= 0.6 && p95 <= 6.0, "baked: {}", acc["baked"]);
    assert!(
        f(&acc["vertex_normals"]["median_deg"]) > 2.0 * median,
        "the tiles add detail: {acc}"
    );
    let b = &r["bake"];
    assert_eq!(f(&b["splat"]["points"]), 300_000.0);
    assert!(
        f(&b["splat"]["splatted"]) >= 0.999 * 300_000.0,
        "{}",
        b["splat"]
    );
    assert!(
        f(&b["seams"]["mean_deg"]) < f(&b["seams"]["baseline_mean_deg"]),
        "{}",
        b["seams"]
    );
    assert_eq!(b["channel"], "normal");

    let v = ivga(&["verify", a]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));

    // Query a few original points: the baked normal agrees with their own.
    let pts = read_some_points(Path::new(&scan), 50);
    let csv = dir.path().join("q.csv");
    let rows: Vec<String> = pts
        .iter()
        .map(|p| format!("{},{},{}", p[0], p[1], p[2]))
        .collect();
    std::fs::write(&csv, format!("x,y,z\n{}\n", rows.join("\n"))).unwrap();
    let out = ivga(&["query", a, "--normals", "--points", csv.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut close = 0;
    for (line, p) in text.lines().skip(1).zip(&pts) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 13);
        assert!(v[6] < 0.03, "within a cell of the mesh: {line}");
        let dot = v[10] * p[3] + v[11] * p[4] + v[12] * p[5];
        if dot > 5f64.to_radians().cos() {
            close += 1;
        }
    }
    assert!(close >= 45, "{close} of 50 within 5 deg");

    // A malformed row names its line; nothing is written.
    std::fs::write(&csv, "x,y,z\n1,2,3\n1,2\n").unwrap();
    let dst = dir.path().join("answer.csv");
    let out = ivga(&[
        "query",
        a,
        "--normals",
        "--points",
        csv.to_str().unwrap(),
        "-o",
        dst.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 3"));
    assert!(!dst.exists());
    // A first row with numbers in it is not a header, even when malformed.
    std::fs::write(&csv, "1;2;3\n").unwrap();
    let out = ivga(&["query", a, "--normals", "--points", csv.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 1"));
}

/// Every `stride`-th record of a binary float PLY with normals.
fn read_some_points(ply: &Path, count: usize) -> Vec<[f64; 6]> {
    let data = std::fs::read(ply).unwrap();
    let h = data.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let n = (data.len() - h) / 24;
    (0..count)
        .map(|i| {
            let at = h + 24 * (i * n / count);
            let mut v = [0f64; 6];
            for (k, x) in v.iter_mut().enumerate() {
                let b = &data[at + 4 * k..at + 4 * k + 4];
                *x = f64::from(f32::from_le_bytes(b.try_into().unwrap()));
            }
            v
        })
        .collect()
}

/// Tiles over the memory budget stop the build before pass 2, with what
/// would fit; no output appears. An existing output is not replaced.
#[test]
fn budget_and_existing_output() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 20_000, &[]);
    let asset = dir.path().join("s.ivga");
    let a = asset.to_str().unwrap();
    let out = ivga(&[
        "build",
        &scan,
        "-o",
        a,
        "--cell",
        "0.05",
        "--tile-res",
        "64",
        "--memory-budget",
        "1M",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("memory budget") && err.contains("--tile-res"),
        "{err}"
    );
    assert!(!asset.exists());

    std::fs::write(&asset, b"mine").unwrap();
    let out = ivga(&["build", &scan, "-o", a, "--cell", "0.05", "--tile-res", "4"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(std::fs::read(&asset).unwrap(), b"mine");
}

/// A scan without normals (XYZ, positions only) splats heights; the
/// gradient normals of the filled height field still beat the vertex
/// normals. Forcing heights on a scan with normals works too.
#[test]
fn heights_for_scans_without_normals() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 200_000, &[]);
    let xyz = dir.path().join("s.xyz");
    let pts = read_some_points(Path::new(&scan), 200_000);
    let text: Vec<String> = pts
        .iter()
        .map(|p| format!("{} {} {}", p[0], p[1], p[2]))
        .collect();
    std::fs::write(&xyz, text.join("\n")).unwrap();
    let asset = dir.path().join("h.ivga");
    let r = ok_json(&ivga(&[
        "--json",
        "build",
        xyz.to_str().unwrap(),
        "-o",
        asset.to_str().unwrap(),
        "--cell",
        "0.03",
        "--tile-res",
        "8",
    ]));
    assert_eq!(r["bake"]["channel"], "height");
    assert!(f(&r["bake"]["splat"]["splatted"]) >= 0.99 * 200_000.0);

    // Accuracy of heights, measured against the exact normals of the PLY.
    let asset2 = dir.path().join("h2.ivga");
    let r = ok_json(&ivga(&[
        "--json",
        "build",
        &scan,
        "-o",
        asset2.to_str().unwrap(),
        "--cell",
        "0.03",
        "--tile-res",
        "8",
        "--heights",
        "--measure",
    ]));
    assert_eq!(r["bake"]["channel"], "height");
    let acc = &r["accuracy"];
    assert!(
        f(&acc["baked"]["median_deg"]) < f(&acc["vertex_normals"]["median_deg"]),
        "{acc}"
    );
}

/// The same scan and parameters give the same asset, byte for byte, on any
/// number of threads: nothing measured (timings) is stored, and the bake's
/// sums do not depend on how the work is split.
#[test]
fn assets_are_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 50_000, &[]);
    let build = |name: &str, threads: &str| {
        let p = dir.path().join(name);
        let out = common::ivga_env(
            &[
                "-q",
                "build",
                &scan,
                "-o",
                p.to_str().unwrap(),
                "--cell",
                "0.05",
            ],
            &[("RAYON_NUM_THREADS", threads)],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(p).unwrap()
    };
    let a = build("a.ivga", "2");
    assert!(a == build("b.ivga", "2"), "two runs differ");
    assert!(a == build("c.ivga", "1"), "one thread differs from two");
}

/// Damaged rows of the scans (a NaN or infinite coordinate) are dropped
/// and reported with the first one's place, from binary PLY (decoded by
/// columns) and from text alike; the other points bake as before. A scan
/// that does not lie on the mesh (here: moved a kilometre away) stops the
/// bake with a message and no output; one that is a quarter off gets a
/// warning. Normals that are declared but all zero stop the bake with a
/// pointer to `--heights`, which then bakes them.
#[test]
fn dropped_rows_and_scans_off_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, a) = statue_asset(dir.path(), 20_000, "build", "0.05");
    let a = a.as_str();

    // Records 10 and 20 of the binary PLY get a NaN x and an infinite z.
    let damaged = dir.path().join("damaged.ply");
    std::fs::copy(&scan, &damaged).unwrap();
    let first = damage_record(&damaged, 24, 10, 0, f32::NAN);
    damage_record(&damaged, 24, 20, 2, f32::INFINITY);
    let baked = dir.path().join("d.ivga");
    let bake = |scan: &Path, out: &Path| {
        ivga(&[
            "bake",
            a,
            "--scan",
            scan.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--force",
        ])
    };
    let text = ok_text(&bake(&damaged, &baked));
    let at = format!("the first at {}: byte {first}", damaged.display());
    assert!(
        text.contains("2 rows dropped (1 NaN, 1 Inf") && text.contains(&at),
        "{text}"
    );
    assert!(text.contains("19998 splatted of 19998"), "{text}");

    // The same from text: the line of the first.
    let pts = read_some_points(Path::new(&scan), 1000);
    let mut rows: Vec<String> = pts
        .iter()
        .map(|p| format!("{} {} {} {} {} {}", p[0], p[1], p[2], p[3], p[4], p[5]))
        .collect();
    rows[4] = "nan 0 0 0 0 1".into();
    let xyz = dir.path().join("damaged.xyz");
    std::fs::write(&xyz, rows.join("\n")).unwrap();
    let r = ok_json(&ivga(&[
        "--json",
        "bake",
        a,
        "--scan",
        xyz.to_str().unwrap(),
        "-o",
        baked.to_str().unwrap(),
        "--force",
    ]));
    assert_eq!(r["bake"]["rejects"]["nan"], 1);
    assert_eq!(r["bake"]["splat"]["points"], 999);
    let first = r["bake"]["first_reject"].as_str().unwrap();
    assert!(first.contains("damaged.xyz: line 5 (byte "), "{first}");

    // Normals declared but all zero: heights are the way out.
    let zero: Vec<String> = pts
        .iter()
        .map(|p| format!("{} {} {} 0 0 0", p[0], p[1], p[2]))
        .collect();
    let flat = dir.path().join("zero-normals.xyz");
    std::fs::write(&flat, zero.join("\n")).unwrap();
    let (f, o) = (flat.to_str().unwrap(), baked.to_str().unwrap());
    // Read as normals, not as colours: the columns are given.
    let normals = [
        "bake",
        a,
        "--scan",
        f,
        "-o",
        o,
        "--force",
        "--columns",
        "x,y,z,nx,ny,nz",
    ];
    let out = ivga(&normals);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has a usable normal") && err.contains("--heights"),
        "{err}"
    );
    let text = ok_text(&ivga(&[&normals[..], &["--heights"]].concat()));
    assert!(
        text.contains("1000 points with a zero or non-finite normal"),
        "{text}"
    );

    // Off the mesh: all of it, then a quarter of it.
    let moved: Vec<String> = pts
        .iter()
        .map(|p| {
            format!(
                "{} {} {} {} {} {}",
                p[0] + 1000.0,
                p[1],
                p[2],
                p[3],
                p[4],
                p[5]
            )
        })
        .collect();
    let far = dir.path().join("far.xyz");
    std::fs::write(&far, moved.join("\n")).unwrap();
    let none = dir.path().join("none.ivga");
    let out = bake(&far, &none);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no point lies within the bake's reach") && err.contains("1000 too far"),
        "{err}"
    );
    assert!(!none.exists());
    let mut mixed = rows[5..].to_vec();
    mixed.extend_from_slice(&moved[..400]);
    let part = dir.path().join("part.xyz");
    std::fs::write(&part, mixed.join("\n")).unwrap();
    let text = ok_text(&bake(&part, &baked));
    assert!(
        text.contains("warning     28.7% of the points were not splatted"),
        "{text}"
    );
}

/// The bake is the same at map coordinates (the statue moved to UTM-like
/// eastings and northings) and scaled to a fifth of a millimetre or to two
/// thousand kilometres: the mesh is made at the same relative cell, and the
/// baked normals' angles to the points' normals agree to within rounding
/// (measured: the same medians and 95th percentiles to the hundredth of a
/// degree; 30k points undersample the statue at this cell, so the angles
/// themselves are larger than at the default settings).
#[test]
fn bake_at_map_coordinates_and_extreme_scales() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 30_000, &[]);
    let pts = read_some_points(Path::new(&scan), 30_000);
    let mut medians = Vec::new();
    for (name, offset, scale) in [
        ("centred", [0.0; 3], 1.0),
        ("map", [512_345.678, 5_412_345.678, 312.5], 1.0),
        ("tiny", [0.0; 3], 1e-4),
        ("huge", [0.0; 3], 1e6),
    ] {
        let rows: Vec<String> = pts
            .iter()
            .map(|p| {
                let q = |k: usize| p[k] * scale + offset[k];
                format!(
                    "{:?} {:?} {:?} {} {} {}",
                    q(0),
                    q(1),
                    q(2),
                    p[3],
                    p[4],
                    p[5]
                )
            })
            .collect();
        let xyz = dir.path().join(format!("{name}.xyz"));
        std::fs::write(&xyz, rows.join("\n")).unwrap();
        let cell = format!("{:?}", 0.05 * scale);
        let out = dir.path().join(format!("{name}.ivga"));
        let r = ok_json(&ivga(&[
            "--json",
            "build",
            xyz.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--cell",
            &cell,
            "--measure",
        ]));
        let splat = &r["bake"]["splat"];
        assert_eq!(splat["splatted"], 30_000, "{name}: {splat}");
        let acc = &r["accuracy"];
        assert!(
            f(&acc["baked"]["median_deg"]) < f(&acc["vertex_normals"]["median_deg"]),
            "{name}: {acc}"
        );
        medians.push((
            name,
            f(&acc["baked"]["median_deg"]),
            f(&acc["baked"]["p95_deg"]),
        ));
    }
    let (_, m0, p0) = medians[0];
    for &(name, m, p) in &medians[1..] {
        assert!(
            (m - m0).abs() <= 0.02 && (p - p0).abs() <= 0.1,
            "{name}: {medians:?}"
        );
    }
}

/// An output that cannot be written (its directory is missing, or it is a
/// directory) fails before any pass reads a scan, not after them: here the
/// scan does not even exist, and the error is about the output. No
/// temporary file is left behind.
#[test]
fn unwritable_outputs_fail_before_the_passes() {
    let dir = tempfile::tempdir().unwrap();
    let (_, a) = statue_asset(dir.path(), 2_000, "simplify", "0.2");
    let a = a.as_str();
    let missing = dir.path().join("missing.xyz");
    let missing = missing.to_str().unwrap();
    let nowhere = dir.path().join("no-such-dir").join("out.ivga");
    let nowhere = nowhere.to_str().unwrap();
    let here = dir.path().to_str().unwrap();
    for (args, what) in [
        (vec!["bake", a, "--scan", missing, "-o", nowhere], nowhere),
        (
            vec!["build", missing, "--cell", "0.1", "-o", nowhere],
            nowhere,
        ),
        (
            vec!["simplify", missing, "--cell", "0.1", "-o", nowhere],
            nowhere,
        ),
        (
            vec!["bake", a, "--scan", missing, "-o", here, "--force"],
            "is a directory",
        ),
    ] {
        let out = ivga(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(what) && !err.contains("missing.xyz"),
            "{args:?}: {err}"
        );
    }
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
