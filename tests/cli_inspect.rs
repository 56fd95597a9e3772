//! `ivga inspect` end to end: what a user sees, the exit codes, and the
//! figures against values computed independently of the pipeline.

use std::process::{Command, Output};

mod common;
use common::{ivga, shared};

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "ivga failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("inspect --json prints JSON")
}

#[test]
fn fixture_counts_and_exit_zero() {
    let f = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    );
    let r = json(&ivga(&["--json", "inspect", f]));
    assert_eq!(r["total"]["points"], 1000);
    assert_eq!(r["total"]["normals_measured"], 1000);
    assert_eq!(
        r["inputs"][0]["info"]["encoding"],
        "ply_binary_little_endian"
    );
    let human = ivga(&["inspect", f]);
    assert!(human.status.success());
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(text.contains("points      1000"), "{text}");
    assert!(text.contains("peak memory"), "{text}");
}

#[test]
fn the_three_encodings_and_xyz_report_the_same_scan() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/");
    let files = [
        "statue-1k-binary-le.ply",
        "statue-1k-binary-be.ply",
        "statue-1k-ascii.ply",
        "statue-1k.xyz",
    ];
    let reports: Vec<_> = files
        .iter()
        .map(|f| json(&ivga(&["--json", "inspect", &format!("{dir}{f}")])))
        .collect();
    for (f, r) in files.iter().zip(&reports) {
        assert_eq!(r["total"]["points"], 1000, "{f}");
        assert_eq!(
            r["total"]["bounds"], reports[0]["total"]["bounds"],
            "{f}: bounds differ"
        );
    }
}

#[test]
fn map_coordinates_keep_exact_f64_bounds() {
    // The bounds must equal the extremes of the decimal values as parsed by
    // Rust's own correctly rounded f64 parser.
    let path = shared("scans/points_cloudcompare.xyz");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let mut n = 0;
    for line in text.lines() {
        let v: Vec<f64> = line
            .split_whitespace()
            .take(3)
            .map(|t| t.parse().unwrap())
            .collect();
        if v.len() < 3 {
            continue;
        }
        n += 1;
        for k in 0..3 {
            min[k] = min[k].min(v[k]);
            max[k] = max[k].max(v[k]);
        }
    }
    let r = json(&ivga(&["--json", "inspect", path.to_str().unwrap()]));
    assert_eq!(r["total"]["points"], n);
    let b = &r["total"]["bounds"];
    for k in 0..3 {
        assert_eq!(b["min"][k].as_f64().unwrap(), min[k], "min[{k}]");
        assert_eq!(b["max"][k].as_f64().unwrap(), max[k], "max[{k}]");
    }
    assert!(min[0] > 665_000.0, "the file is in map coordinates");
}

#[test]
fn a_conf_set_reads_every_scan_with_estimated_normals() {
    let conf = shared("scans/bunny-range/bun.conf");
    let r = json(&ivga(&["--json", "inspect", conf.to_str().unwrap()]));
    let info = &r["inputs"][0]["info"];
    assert_eq!(info["encoding"], "registered_set");
    assert_eq!(info["members"].as_array().unwrap().len(), 3);
    let points = r["total"]["points"].as_u64().unwrap();
    assert_eq!(points, 40_256 + 40_097 + 30_379);
    let est = r["total"]["normals_estimated"].as_u64().unwrap();
    assert!(
        est as f64 >= 0.95 * points as f64,
        "{est} of {points} estimated"
    );
    assert_eq!(
        r["total"]["normals_measured"], 0,
        "range scans carry no normals"
    );
}

#[test]
fn several_inputs_are_summed() {
    let f = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    );
    let g = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/bas-relief-1k-binary-le.ply"
    );
    let r = json(&ivga(&["--json", "inspect", f, g]));
    assert_eq!(r["total"]["points"], 2000);
    assert_eq!(r["total"]["colored"], 1000);
}

#[test]
fn bad_input_exits_one_with_file_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    ))
    .unwrap();
    let cut = dir.path().join("cut.ply");
    std::fs::write(&cut, &good[..good.len() - 7]).unwrap();
    let out = ivga(&["inspect", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cut.ply"), "names the file: {err}");
    assert!(err.contains("byte"), "names the offset: {err}");
    assert!(err.lines().count() <= 2, "one or two lines: {err}");
    assert!(!err.contains("panicked"), "{err}");

    let huge = dir.path().join("huge.ply");
    std::fs::write(
        &huge,
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1099511627776\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
    )
    .unwrap();
    let out = ivga(&["inspect", huge.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("huge.ply"), "{err}");

    let missing = ivga(&["inspect", "/nonexistent/scan.ply"]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/scan.ply"));
}

#[test]
fn usage_errors_exit_two() {
    assert_eq!(ivga(&["inspect"]).status.code(), Some(2));
    assert_eq!(
        ivga(&["inspect", "--chunk-mib", "0", "x.ply"])
            .status
            .code(),
        Some(2)
    );
    assert_eq!(ivga(&["no-such-command"]).status.code(), Some(2));
    assert!(ivga(&["inspect", "--help"]).status.success());
}

#[test]
fn nan_rows_are_counted_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.xyz");
    std::fs::write(&p, "0 0 0\n1 nan 1\n2 2 2\ninf 3 3\n4 4 4\n").unwrap();
    let r = json(&ivga(&["--json", "inspect", p.to_str().unwrap()]));
    assert_eq!(r["total"]["points"], 3);
    assert_eq!(r["total"]["rejects"]["nan"], 1);
    assert_eq!(r["total"]["rejects"]["inf"], 1);
    assert_eq!(r["total"]["first_reject"], "line 2 (byte 6)");
}

#[test]
fn a_closed_stdout_ends_quietly_not_in_a_panic() {
    // Regression: `ivga inspect --json | head -c 1` panicked with "failed
    // printing to stdout: Broken pipe" once the reader had gone.
    let f = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(["--json", "inspect", f])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run ivga");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}
