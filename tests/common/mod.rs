//! Helpers shared by the integration tests: running the `ivga` binary and
//! finding the real scans of `../shared/data`, which are read in place.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `ivga` binary built for these tests.
pub fn ivga(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .output()
        .expect("run ivga")
}

/// Runs the `ivga` binary with extra environment variables.
pub fn ivga_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("run ivga")
}

/// A file of `../shared/data`; fails (never skips) when it is missing.
pub fn shared(rel: &str) -> PathBuf {
    let p = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/")).join(rel);
    assert!(
        p.exists(),
        "test data missing: {} (CI puts ../shared beside the checkout)",
        p.display()
    );
    p
}

/// The JSON report of a run that must have succeeded.
pub fn ok_json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "ivga failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON report")
}

/// The standard output of a run that must have succeeded.
pub fn ok_text(out: &Output) -> String {
    assert!(
        out.status.success(),
        "ivga failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Overwrites field `field` (an `f32`) of vertex record `record` of a
/// binary little-endian PLY whose records are `stride` bytes (no list
/// properties), e.g. with a NaN. Returns the record's byte offset.
pub fn damage_record(
    ply: &std::path::Path,
    stride: usize,
    record: usize,
    field: usize,
    value: f32,
) -> usize {
    let mut data = std::fs::read(ply).expect("read the PLY");
    let h = data
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("a PLY header")
        + 11;
    let at = h + stride * record;
    data[at + 4 * field..at + 4 * field + 4].copy_from_slice(&value.to_le_bytes());
    std::fs::write(ply, &data).expect("write the PLY");
    at
}

/// `ivga generate`s a statue of `points` points with normals into
/// `dir/statue.ply` (binary PLY).
pub fn generated_statue(dir: &Path, points: u32) -> PathBuf {
    let p = dir.join("statue.ply");
    ok_text(&ivga(&[
        "-q",
        "generate",
        "--points",
        &points.to_string(),
        "--normals",
        "--format",
        "ply-binary-le",
        "-o",
        p.to_str().unwrap(),
    ]));
    p
}

/// The names in `dir`, sorted.
pub fn sorted_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
