//! The committed scan fuzz seeds (tools/dev/make-fuzz-seeds.sh) are files the
//! readers accept, so that libFuzzer starts inside the parsers rather than
//! at their first rejection.

mod ply_support;

use std::path::{Path, PathBuf};

use ivga::scan::ply::PlySource;
use ivga::scan::xyz::XyzSource;
use ivga::scan::OpenOptions;

fn seeds(kind: &str) -> Vec<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/seeds")).join(kind);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    assert!(v.len() >= 5, "{}: {} seeds", dir.display(), v.len());
    v
}

#[test]
fn ply_seeds_read_whole_with_points() {
    for p in seeds("ply") {
        let bytes = std::fs::read(&p).unwrap();
        assert!(bytes.len() < 2048, "{}", p.display());
        let src = PlySource::from_bytes(&p, bytes).unwrap_or_else(|e| panic!("{e}"));
        let got = ply_support::walk(&src, 1).unwrap_or_else(|e| panic!("{e}"));
        assert!(!got.positions.is_empty(), "{}", p.display());
        assert_eq!(got.rejects.rows_dropped(), 0, "{}", p.display());
    }
}

/// XYZ seeds begin with the fuzz target's options byte; those that ask for
/// detection (low three bits 0) are read here with it.
#[test]
fn xyz_seeds_with_detection_read_with_points() {
    let mut detected = 0;
    for p in seeds("xyz") {
        let bytes = std::fs::read(&p).unwrap();
        assert!(bytes.len() < 2048, "{}", p.display());
        let (&pick, file) = bytes.split_first().unwrap();
        if pick & 7 != 0 {
            continue;
        }
        let name = if pick & 0x80 != 0 {
            "seed.pts"
        } else {
            "seed.xyz"
        };
        let src = XyzSource::from_bytes(name, file.to_vec(), &OpenOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let got = ply_support::walk(&src, 1).unwrap_or_else(|e| panic!("{e}"));
        assert!(got.positions.len() >= 3, "{}", p.display());
        assert_eq!(got.rejects.rows_dropped(), 0, "{}", p.display());
        detected += 1;
    }
    assert!(detected >= 4);
}
