//! Fuzzes the `.ivga` reader: any bytes, opened as an asset, fully
//! verified, and every typed accessor called. The reader must return an
//! error or a value, never panic, and never allocate past its limits (the
//! limit here is lowered to 64 MiB per chunk so that libFuzzer's memory cap
//! would catch an allocation from an unchecked count).
//!
//! Run: `RUSTC_BOOTSTRAP=1 cargo fuzz run ivga_reader fuzz/corpus/ivga fuzz/seeds/ivga`
//! (seeds: `tools/make-fuzz-seeds.sh`).

#![no_main]

use ivga::format::{Asset, ReadLimits};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = ReadLimits {
        max_chunk_raw: 64 << 20,
    };
    let Ok(a) = Asset::open_with(data, limits) else {
        return;
    };
    let _ = a.verify();
    let _ = a.metadata();
    let _ = a.mesh();
    for id in a.tile_pages() {
        let _ = a.tile_page(id);
    }
    for id in a.grids3() {
        let _ = a.grid3(id);
    }
    for id in a.grids2() {
        let _ = a.grid2(id);
    }
    let _ = a.preview();
});
