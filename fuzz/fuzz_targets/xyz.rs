//! Fuzzes the XYZ / PTS / TXT reader: byte 0 picks the options (the file
//! name's extension, which turns on PTS detection, and a `columns` layout or
//! detection), the rest is the file, opened with `XyzSource::from_bytes`,
//! cut into small spans and into one span, every span parsed. The reader
//! must return an error or batches, never panic, and read the same data
//! however it is cut.
//!
//! Run: `RUSTC_BOOTSTRAP=1 cargo fuzz run xyz fuzz/corpus/xyz fuzz/seeds/xyz`
//! (seeds: `tools/dev/make-fuzz-seeds.sh`; all targets: `tools/dev/fuzz.sh`).

#![no_main]

use ivga::scan::xyz::XyzSource;
use ivga::scan::OpenOptions;
use libfuzzer_sys::fuzz_target;

#[path = "common/scan.rs"]
mod scan;

/// `--columns` layouts: detection first, then one of each kind the reader
/// knows, and two it must refuse.
const COLUMNS: [Option<&str>; 8] = [
    None,
    Some("x,y,z"),
    Some("x,y,z,nx,ny,nz"),
    Some("x,y,z,r,g,b"),
    Some("x,y,z,i,r,g,b"),
    Some("x,y,z,r,g,b,a,nx,ny,nz"),
    Some("_,x,skip,y,z,i"),
    Some("x,y,nx"),
];

fuzz_target!(|data: &[u8]| {
    let Some((&pick, file)) = data.split_first() else {
        return;
    };
    let name = if pick & 0x80 != 0 {
        "fuzz.pts"
    } else {
        "fuzz.xyz"
    };
    let opts = OpenOptions {
        columns: COLUMNS[(pick & 0x07) as usize].map(str::to_string),
    };
    let Ok(src) = XyzSource::from_bytes(name, file.to_vec(), &opts) else {
        return;
    };
    // Bits 3..7 pick the span size, 1..=16 bytes: boundaries everywhere.
    let small = 1 + ((pick >> 3) & 0x0f) as usize;
    scan::check(&src, small);
});
