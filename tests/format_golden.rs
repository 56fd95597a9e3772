//! Golden bytes of `.ivga` 1.0: the writer must reproduce
//! `fixtures/golden/v1.0.ivga` exactly, and the reader must read it back to
//! the analytic example values. A change that alters these bytes changes
//! the format and must come with a new version and change-log entry in
//! `format-spec/ivga.md`; regenerate with `tools/make-golden.sh` only then.

use ivga::format::example::{self, ExampleParams};
use ivga::format::{Asset, ChunkKind};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/golden/v1.0.ivga");
/// The smallest valid file: the spec's worked example (section 9.1).
const MINIMAL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/golden/v1.0-minimal.ivga"
);
const MINIMAL_JSON: &[u8] =
    br#"{"tool_version":"t","units":"m","origin":[0,0,0],"bounds":{"min":[0,0,0],"max":[1,1,1]}}"#;
/// The golden file uses zstd level 19 for every chunk that shrinks.
const LEVEL: Option<i32> = Some(19);

#[test]
fn writer_reproduces_golden_bytes() {
    let made = example::bytes(&ExampleParams::GOLDEN, LEVEL).unwrap();
    if std::env::var_os("IVGA_BLESS").is_some() {
        std::fs::write(GOLDEN, &made).unwrap();
    }
    let golden = std::fs::read(GOLDEN)
        .unwrap_or_else(|e| panic!("{GOLDEN}: {e}; generate it with tools/make-golden.sh"));
    if let Some(i) = made.iter().zip(&golden).position(|(a, b)| a != b) {
        panic!(
            "writer output differs from {GOLDEN} at byte {i}: a format change needs a new version"
        );
    }
    assert_eq!(
        made.len(),
        golden.len(),
        "writer output length differs from {GOLDEN}"
    );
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
    let golden = std::fs::read(MINIMAL).unwrap_or_else(|e| panic!("{MINIMAL}: {e}"));
    assert_eq!(made, golden, "writer output differs from {MINIMAL}");
    assert_eq!(made.len(), 64 + MINIMAL_JSON.len() + 40);
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!(a.metadata().unwrap().bounds.max, [1.0; 3]);
}

#[test]
fn golden_reads_back_to_example_values() {
    let golden = std::fs::read(GOLDEN).unwrap_or_else(|e| panic!("{GOLDEN}: {e}"));
    let p = ExampleParams::GOLDEN;
    let a = Asset::open(golden.as_slice()).unwrap();
    assert_eq!((a.header().version_major, a.header().version_minor), (1, 0));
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

/// With `IVGA_SEEDS=DIR` (tools/make-fuzz-seeds.sh), writes small seed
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
    // choosing the decoder (0 mesh, 1 tile, 2 GRD3, 3 GRD2, 4 META), then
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
}
