//! Fuzzes the `.ivga` reader: any bytes, opened as an asset, fully
//! verified, and every typed accessor called; and the same bytes handed to
//! each payload decoder directly. The reader must return an
//! error or a value, never panic, and never allocate past its limits (the
//! limit here is lowered to 64 MiB per chunk so that libFuzzer's memory cap
//! would catch an allocation from an unchecked count).
//!
//! Run: `RUSTC_BOOTSTRAP=1 cargo fuzz run ivga_reader fuzz/corpus/ivga fuzz/seeds/ivga`
//! (seeds: `tools/dev/make-fuzz-seeds.sh`).

#![no_main]

use ivga::format::{
    mesh_codec, Asset, ChunkRef, IrradianceGrid2, IrradianceGrid3, Mesh, Metadata, ReadLimits,
    TilePage,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The CRCs turn away almost every mutation of a whole file, so the
    // payload decoders are also fed the raw bytes directly, as if a
    // checksum had matched: byte 0 picks the decoder, the rest is the
    // payload, and its TOC ident is 0 (the seeds' ident).
    if let Some((&pick, payload)) = data.split_first() {
        let c = ChunkRef { index: 0, kind: *b"FUZZ", ident: 0, offset: 64 };
        match pick % 6 {
            0 => drop(Mesh::decode(c, payload)),
            1 => drop(TilePage::decode(c, payload)),
            2 => drop(IrradianceGrid3::decode(c, payload)),
            3 => drop(IrradianceGrid2::decode(c, payload)),
            4 => drop(Metadata::decode(c, payload)),
            // The compact mesh, its decoded size capped as the limits below.
            _ => drop(mesh_codec::decode(c, payload, 64 << 20)),
        }
    }
    let limits = ReadLimits {
        max_chunk_raw: 64 << 20,
        max_window: 64 << 20,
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
