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
