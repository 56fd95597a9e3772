//! Golden files of `.ivga` 1.1: the writer must reproduce
//! `fixtures/golden/v1.1.ivga`, and the reader must read it, and the 1.0
//! files before it, back to the analytic example values. A change that
//! alters what the golden file holds changes the format and must come with
//! a new version and change-log entry in `format-spec/ivga.md`; regenerate
//! with `tools/dev/make-golden.sh` only then.
//!
//! What "reproduce" means: the header's first 16 bytes, every TOC entry's
//! type, flags, codec, ident and raw size, and the stored bytes of every
//! chunk stored raw are compared byte for byte; a zstd-compressed chunk is
//! compared by its decoded payload, because the compressed bytes are the
//! zstd library's choice (spec section 6: "the compression level is the
//! writer's choice; it does not change the format"), which a zstd update
//! may change without changing the format (issue 22, item 15).

use ivga::format::example::{self, ExampleParams};
use ivga::format::raw::CODEC_RAW;
use ivga::format::{Asset, ChunkKind};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/golden/v1.1.ivga");
/// The smallest valid file: the spec's worked example (section 10.1).
const MINIMAL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/golden/v1.1-minimal.ivga"
);
/// The 1.2 file: the golden asset's metadata, mesh as `MSHC` and tile
/// pages, stored raw (the spec's worked example, section 10.3).
const GOLDEN_COMPACT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/golden/v1.2-compact-mesh.ivga"
);
/// The 1.3 file: the golden asset's metadata, float mesh and tile pages
/// as `TILC` (LOCAL8 with every level, BC5 with one), stored raw (the
/// spec's worked example, section 10.4).
const GOLDEN_TILES: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/golden/v1.3-compact-tiles.ivga"
);
/// The 1.0 files, kept: a 1.x reader reads every minor version.
const GOLDEN_1_0: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/golden/v1.0.ivga");
const MINIMAL_1_0: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/golden/v1.0-minimal.ivga"
);
const MINIMAL_JSON: &[u8] =
    br#"{"tool_version":"t","units":"m","origin":[0,0,0],"bounds":{"min":[0,0,0],"max":[1,1,1]}}"#;
/// The golden file uses zstd level 19 for every chunk that shrinks.
const LEVEL: Option<i32> = Some(19);

/// Compares `made` with the golden `golden` as the module documentation
/// says; panics naming the first difference.
fn same_format(made: &[u8], golden: &[u8], name: &str) {
    assert_eq!(
        made[..16],
        golden[..16],
        "{name}: magic, version or flags differ: a format change needs a new version"
    );
    let (m, g) = (Asset::open(made).unwrap(), Asset::open(golden).unwrap());
    assert_eq!(m.toc().len(), g.toc().len(), "{name}: chunk count");
    for (a, b) in m.toc().iter().zip(g.toc()) {
        // The codec is left out: storing a chunk raw where zstd does not
        // shrink it is the writer's choice too (spec section 6).
        let fields =
            |e: &ivga::format::TocEntry| (e.raw.kind, e.raw.flags, e.raw.ident, e.raw.raw_size);
        assert_eq!(
            fields(a),
            fields(b),
            "{name}: chunk {}: type, flags, ident or raw size differ",
            b.index
        );
        if (a.raw.codec, b.raw.codec) == (CODEC_RAW, CODEC_RAW) {
            assert!(
                m.stored_bytes(a).unwrap() == g.stored_bytes(b).unwrap(),
                "{name}: raw chunk {} differs byte for byte",
                b.index
            );
        } else {
            assert!(
                m.payload(a).unwrap() == g.payload(b).unwrap(),
                "{name}: chunk {} decodes to other bytes",
                b.index
            );
        }
    }
}

#[test]
fn writer_reproduces_golden_file() {
    let made = example::bytes(&ExampleParams::GOLDEN, LEVEL).unwrap();
    if std::env::var_os("IVGA_BLESS").is_some() {
        std::fs::write(GOLDEN, &made).unwrap();
    }
    let golden = std::fs::read(GOLDEN)
        .unwrap_or_else(|e| panic!("{GOLDEN}: {e}; generate it with tools/dev/make-golden.sh"));
    same_format(&made, &golden, GOLDEN);
    // Stored raw, the same asset is byte-exact whatever zstd does.
    let raw = example::bytes(&ExampleParams::GOLDEN, None).unwrap();
    let again = example::bytes(&ExampleParams::GOLDEN, None).unwrap();
    assert_eq!(raw, again);
    same_format(&raw, &raw, "raw");
}

/// The comparison itself: it is blind to how zstd compressed a chunk but
/// sees any change of what a chunk holds.
#[test]
fn golden_comparison_ignores_the_compressor_and_sees_the_content() {
    let p = ExampleParams::GOLDEN;
    let level19 = example::bytes(&p, LEVEL).unwrap();
    let level1 = example::bytes(&p, Some(1)).unwrap();
    assert_ne!(level19, level1, "levels 1 and 19 compress differently");
    same_format(&level1, &level19, "level 1 against level 19");
    let other = ExampleParams {
        grid2_dims: [1, 1],
        ..p
    };
    let changed = example::bytes(&other, LEVEL).unwrap();
    let r = std::panic::catch_unwind(|| same_format(&changed, &level19, "changed"));
    assert!(r.is_err(), "a changed grid must read as a change");
}

#[test]
fn minimal_file_matches_spec_example() {
    use ivga::format::{AssetWriter, WriteOptions};
    let mut w = AssetWriter::in_memory(WriteOptions {
        overwrite: false,
        zstd_level: None,
    });
    w.add_chunk(*b"META", 0, true, MINIMAL_JSON).unwrap();
    let made = w.finish_to_vec().unwrap();
    if std::env::var_os("IVGA_BLESS").is_some() {
        std::fs::write(MINIMAL, &made).unwrap();
    }
    // Every chunk raw: byte-exact.
    let golden = std::fs::read(MINIMAL).unwrap_or_else(|e| panic!("{MINIMAL}: {e}"));
    assert_eq!(made, golden, "writer output differs from {MINIMAL}");
    assert_eq!(made.len(), 64 + MINIMAL_JSON.len() + 40);
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!(a.metadata().unwrap().bounds.max, [1.0; 3]);
    // The 1.0 file differs only in the minor version and the header CRC.
    let old = std::fs::read(MINIMAL_1_0).unwrap_or_else(|e| panic!("{MINIMAL_1_0}: {e}"));
    let differ: Vec<usize> = (0..old.len()).filter(|&i| old[i] != made[i]).collect();
    assert!(
        differ.iter().all(|&i| i == 10 || (60..64).contains(&i)),
        "{differ:?}"
    );
}

fn reads_back_to_example_values(path: &str, minor: u16) {
    let golden = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let p = ExampleParams::GOLDEN;
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!(
        (a.header().version_major, a.header().version_minor),
        (1, minor)
    );
    assert!(a.verify().is_empty(), "{:?}", a.verify());
    assert_eq!(a.metadata().unwrap(), example::metadata(&p));
    let mesh = example::mesh(&p);
    assert_eq!(a.mesh().unwrap(), mesh);
    let pages = example::tile_pages(&p, &mesh);
    assert_eq!(a.tile_pages(), vec![0, 1]);
    for page in &pages {
        assert_eq!(&a.tile_page(page.page).unwrap(), page);
    }
    assert_eq!(a.grid3(0).unwrap(), example::grid3(&p));
    assert_eq!(a.grid2(0).unwrap(), example::grid2(&p));
    assert_eq!(a.preview().unwrap().unwrap().png, example::PREVIEW_PNG);
    let kinds: Vec<ChunkKind> = a.toc().iter().map(|e| e.kind).collect();
    use ChunkKind::*;
    assert_eq!(
        kinds,
        [Metadata, Mesh, TilePage, TilePage, Grid3, Grid2, Preview]
    );
}

#[test]
fn golden_reads_back_to_example_values() {
    reads_back_to_example_values(GOLDEN, 1);
    // 1.1: `bounds` holds the mesh (spec section 7.1).
    let bytes = std::fs::read(GOLDEN).unwrap();
    let a = Asset::open(bytes.as_slice()).unwrap();
    let m = a.metadata().unwrap();
    assert!(m
        .bounds
        .contains_all(m.origin, &a.mesh().unwrap().positions));
}

#[test]
fn golden_1_0_still_reads_back_to_example_values() {
    reads_back_to_example_values(GOLDEN_1_0, 0);
}

/// With `IVGA_SEEDS=DIR` (tools/dev/make-fuzz-seeds.sh), writes small seed
/// assets there; without it, checks that they are valid and small.
#[test]
fn write_fuzz_seeds() {
    use ivga::format::Precision;
    let seeds = [
        (
            "raw.ivga",
            ExampleParams {
                preview: false,
                ..ExampleParams::GOLDEN
            },
            None,
        ),
        (
            "compact-f32.ivga",
            ExampleParams {
                full: Some(Precision::F32),
                grid3_dims: [3, 2, 1],
                grid2_dims: [1, 1],
                ..ExampleParams::GOLDEN
            },
            Some(1),
        ),
    ];
    for (name, p, level) in seeds {
        let b = example::bytes(&p, level).unwrap();
        assert!(b.len() < 8192, "{name}: {} bytes", b.len());
        assert!(Asset::open(b.as_slice()).unwrap().verify().is_empty());
        if let Some(dir) = std::env::var_os("IVGA_SEEDS") {
            std::fs::write(std::path::Path::new(&dir).join(name), &b).unwrap();
        }
    }
    // Payload seeds for the fuzz target's direct-decoder mode: one byte
    // choosing the decoder (0 mesh, 1 tile, 2 GRD3, 3 GRD2, 4 META, 5 MSHC), then
    // the golden file's payload of that type.
    let golden = example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap();
    let a = Asset::open(golden.as_slice()).unwrap();
    for e in a.toc() {
        let pick = match e.kind {
            ChunkKind::Mesh => 0u8,
            ChunkKind::TilePage if e.raw.ident == 0 => 1,
            ChunkKind::Grid3 => 2,
            ChunkKind::Grid2 => 3,
            ChunkKind::Metadata => 4,
            _ => continue,
        };
        let mut seed = vec![pick];
        seed.extend(a.payload(e).unwrap());
        if let Some(dir) = std::env::var_os("IVGA_SEEDS") {
            let name = format!("payload-{}.bin", ivga::format::raw::kind_name(e.raw.kind));
            std::fs::write(std::path::Path::new(&dir).join(name), &seed).unwrap();
        }
    }
    // The compact mesh (decoder 5) and its golden file.
    let compact = example::compact_mesh_bytes(&ExampleParams::GOLDEN).unwrap();
    let a = Asset::open(compact.as_slice()).unwrap();
    for e in a.toc().iter().filter(|e| e.kind == ChunkKind::CompactMesh) {
        let mut seed = vec![5u8];
        seed.extend(a.payload(e).unwrap());
        if let Some(dir) = std::env::var_os("IVGA_SEEDS") {
            let dir = std::path::Path::new(&dir);
            std::fs::write(dir.join("payload-MSHC.bin"), &seed).unwrap();
            std::fs::write(dir.join("compact-mesh.ivga"), &compact).unwrap();
        }
    }
}

/// The 1.2 golden file: written byte for byte again (every chunk raw; the
/// MSHC streams are meshoptimizer's encoders' output, which the pinned
/// crate version fixes), read back to the example mesh within the bound,
/// and sound. Its header says 1.2; the float-mesh files stay 1.1.
#[test]
fn writer_reproduces_compact_mesh_golden_file() {
    let made = example::compact_mesh_bytes(&ExampleParams::GOLDEN).unwrap();
    if std::env::var_os("IVGA_BLESS").is_some() {
        std::fs::write(GOLDEN_COMPACT, &made).unwrap();
    }
    let golden = std::fs::read(GOLDEN_COMPACT).unwrap_or_else(|e| {
        panic!("{GOLDEN_COMPACT}: {e}; generate it with tools/dev/make-golden.sh")
    });
    assert_eq!(made, golden, "writer output differs from {GOLDEN_COMPACT}");
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!((a.header().version_major, a.header().version_minor), (1, 2));
    assert!(a.verify().is_empty(), "{:?}", a.verify());
    assert!(a.toc().iter().any(|e| e.kind == ChunkKind::CompactMesh));
    let want = example::mesh(&ExampleParams::GOLDEN);
    let got = a.mesh().unwrap();
    assert_eq!(got.tiles, want.tiles);
    let bound = ivga::format::mesh_codec::max_error(example::GOLDEN_MESH_STEP) * 1.0001;
    for (t, (w, g)) in want.triangles.iter().zip(&got.triangles).enumerate() {
        for k in 0..3 {
            let (p, q) = (want.positions[w[k] as usize], got.positions[g[k] as usize]);
            let e = (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f32>().sqrt();
            assert!(e <= bound, "triangle {t} corner {k}: {e} > {bound}");
        }
    }
    // The float-mesh golden file is 1.1: a writer of 1.2 writes the lowest
    // version a file's features need.
    let float = example::bytes(&ExampleParams::GOLDEN, LEVEL).unwrap();
    assert_eq!(
        Asset::open(float.as_slice())
            .unwrap()
            .header()
            .version_minor,
        1
    );
}

/// The 1.3 golden file: written byte for byte again (every chunk raw; the
/// BC5 blocks are the pinned texpresso's), sound, its header 1.3, and each
/// page's level 0 within its codec's bound of the example's OCT16 pages
/// (LOCAL8 one code step, `3 sqrt(2) / 255` rad; BC5 half of one of the 7
/// steps between a block's endpoints in each channel, `sqrt(2) / 7`; each
/// plus 2e-4 for OCT16's rounding on both sides).
#[test]
fn writer_reproduces_compact_tiles_golden_file() {
    use ivga::format::tiles::codec::{angle, TexelCodec};
    let made = example::compact_tiles_bytes(&ExampleParams::GOLDEN).unwrap();
    if std::env::var_os("IVGA_BLESS").is_some() {
        std::fs::write(GOLDEN_TILES, &made).unwrap();
    }
    let golden = std::fs::read(GOLDEN_TILES).unwrap_or_else(|e| {
        panic!("{GOLDEN_TILES}: {e}; generate it with tools/dev/make-golden.sh")
    });
    assert_eq!(made, golden, "writer output differs from {GOLDEN_TILES}");
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!((a.header().version_major, a.header().version_minor), (1, 3));
    assert!(a.verify().is_empty(), "{:?}", a.verify());
    let mesh = example::mesh(&ExampleParams::GOLDEN);
    let want = example::tile_pages(&ExampleParams::GOLDEN, &mesh);
    assert_eq!(a.tile_pages(), vec![0, 1]);
    for (page, codec) in want.iter().zip([TexelCodec::LocalOct8, TexelCodec::Bc5]) {
        let h = a.compact_tile_header(page.page).unwrap().unwrap();
        assert_eq!(h.codec, codec);
        let bound = match codec {
            TexelCodec::Bc5 => 2f32.sqrt() / 7.0,
            _ => 3.0 * 2f32.sqrt() / 255.0,
        } + 2e-4;
        let got = a.tile_page(page.page).unwrap();
        assert_eq!(got.texels.len(), page.texels.len());
        for (x, y) in page.texels.iter().zip(&got.texels) {
            let e = angle(ivga::format::oct::decode(*x), ivga::format::oct::decode(*y));
            assert!(e <= bound, "page {}: {e} > {bound}", page.page);
        }
    }
}
