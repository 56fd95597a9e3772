//! Fuzzes the PLY reader: any bytes, opened with `PlySource::from_bytes`,
//! cut into small spans (many spans per element, every span boundary case)
//! and into one span per element, every span parsed. The reader must return
//! an error or batches, never panic, never allocate from a count the data
//! cannot hold, and read the same data however it is cut.
//!
//! Run: `RUSTC_BOOTSTRAP=1 cargo fuzz run ply fuzz/corpus/ply fuzz/seeds/ply`
//! (seeds: `tools/dev/make-fuzz-seeds.sh`; all targets: `tools/dev/fuzz.sh`).

#![no_main]

use ivga::scan::ply::PlySource;
use libfuzzer_sys::fuzz_target;

#[path = "common/scan.rs"]
mod scan;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = PlySource::from_bytes("fuzz.ply", data.to_vec()) else {
        return;
    };
    // The last byte picks the span size (1..=256 bytes), so that boundaries
    // fall everywhere; the PLY magic leaves no room for it at the front.
    let small = 1 + data.last().copied().unwrap_or(0) as usize;
    scan::check(&src, small);
});
