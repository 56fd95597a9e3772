//! Helpers shared by the integration tests: running the `ivga` binary and
//! finding the real scans of `../shared/data`, which are read in place.
#![allow(dead_code)]

use std::path::PathBuf;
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
