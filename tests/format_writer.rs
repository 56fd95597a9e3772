//! The writer: what it writes reads back equal (with and without zstd),
//! the output appears only when complete, an existing output is kept
//! unless overwriting was asked, and damage in a larger file is caught at a
//! dense sample of bit positions.

use ivga::format::example::{self, ExampleParams};
use ivga::format::raw::{CODEC_RAW, CODEC_ZSTD};
use ivga::format::{open_file, Asset, AssetWriter, Precision, WriteOptions};

fn larger() -> ExampleParams {
    ExampleParams {
        mesh_side: 17,
        tile_resolution: 8,
        tiles_per_page: 64,
        grid3_dims: [13, 14, 10],
        grid2_dims: [9, 7],
        full: Some(Precision::F32),
        compact: true,
        preview: true,
    }
}

fn assert_reads_back(bytes: &[u8], p: &ExampleParams) {
    let a = Asset::open(bytes).unwrap();
    assert!(a.verify().is_empty(), "{:?}", a.verify());
    assert_eq!(a.metadata().unwrap(), example::metadata(p));
    let mesh = example::mesh(p);
    assert_eq!(a.mesh().unwrap(), mesh);
    for page in example::tile_pages(p, &mesh) {
        assert_eq!(a.tile_page(page.page).unwrap(), page);
    }
    assert_eq!(a.grid3(0).unwrap(), example::grid3(p));
    assert_eq!(a.grid2(0).unwrap(), example::grid2(p));
}

#[test]
fn round_trip_zstd_and_raw() {
    let p = larger();
    let z = example::bytes(&p, Some(3)).unwrap();
    let r = example::bytes(&p, None).unwrap();
    assert_reads_back(&z, &p);
    assert_reads_back(&r, &p);
    let codecs = |b: &[u8]| {
        Asset::open(b)
            .unwrap()
            .toc()
            .iter()
            .map(|e| e.raw.codec)
            .collect::<Vec<_>>()
    };
    assert!(codecs(&r).iter().all(|&c| c == CODEC_RAW));
    // zstd is used wherever it shrinks the chunk; the PNG preview is
    // already deflated and stays raw.
    let zc = codecs(&z);
    assert_eq!(zc.last(), Some(&CODEC_RAW));
    assert!(
        zc[..zc.len() - 1].iter().all(|&c| c == CODEC_ZSTD),
        "{zc:?}"
    );
    assert!(z.len() < r.len());
}

/// Compact-only and f16 grids: the compact form reconstructs the analytic
/// vectors to within what a shared direction per RGB triple can represent
/// (the example's channels differ only in weight, so the direction is
/// common and the error is the f16 and octahedral rounding: relative
/// 2^-11 + 1e-4).
#[test]
fn compact_form_reconstructs_vectors() {
    let p = ExampleParams {
        full: None,
        ..larger()
    };
    let b = example::bytes(&p, Some(3)).unwrap();
    let g = Asset::open(b.as_slice()).unwrap().grid3(0).unwrap();
    assert!(g.data.full.is_none());
    let cv = g.data.compact.as_ref().unwrap();
    let full = example::grid3(&ExampleParams {
        full: Some(Precision::F32),
        ..p
    });
    let mut worst = 0f32;
    for (i, c) in cv.iter().enumerate() {
        let want = full.data.full_vectors(i / 6, i % 6).unwrap();
        let got = c.to_rgb_vectors();
        for ch in 0..3 {
            let norm = want[ch].iter().map(|x| x * x).sum::<f32>().sqrt();
            for k in 0..3 {
                worst = worst.max((got[ch][k] - want[ch][k]).abs() / norm);
            }
        }
    }
    assert!(
        worst < 2f32.powi(-11) + 1e-4,
        "worst relative error {worst}"
    );
}

/// Every header byte, every TOC entry, and 24 evenly spread positions of
/// every chunk, each with a pseudo-random bit; and 256 evenly spread cuts.
#[test]
fn dense_bit_flips_in_a_larger_file_are_detected() {
    let b = example::bytes(&larger(), Some(3)).unwrap();
    let a = Asset::open(b.as_slice()).unwrap();
    let mut positions: Vec<usize> = (0..64).collect();
    let toc = a.header().toc_offset as usize;
    positions.extend((toc..b.len()).step_by(13));
    for e in a.toc() {
        let (o, n) = (e.raw.offset as usize, e.raw.stored_size as usize);
        positions.extend((0..24).map(|k| o + k * n / 24));
    }
    let mut x = 0x9E37_79B9u32;
    for byte in positions {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let mut d = b.clone();
        d[byte] ^= 1 << (x % 8);
        let ok = Asset::open(d.as_slice())
            .map(|a| a.verify().is_empty())
            .unwrap_or(false);
        assert!(!ok, "flip at byte {byte} undetected");
    }
    for k in 0..256 {
        let len = k * b.len() / 256;
        assert!(Asset::open(&b[..len]).is_err(), "cut at {len} opened");
    }
}

#[test]
fn output_appears_only_when_finished() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.ivga");
    let opts = WriteOptions {
        overwrite: false,
        zstd_level: Some(3),
    };
    let mut w = AssetWriter::create(&path, opts).unwrap();
    example::write(&mut w, &ExampleParams::GOLDEN).unwrap();
    assert!(!path.exists(), "output visible before finish");
    let names = || std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(names(), 1, "one temporary file while writing");
    w.finish().unwrap();
    assert_eq!(names(), 1, "temporary file renamed, not copied");
    let a = open_file(&path).unwrap();
    assert!(a.verify().is_empty());

    // A writer dropped mid-way (an error, a panic unwinding) leaves nothing.
    let other = dir.path().join("b.ivga");
    let mut w = AssetWriter::create(&other, opts).unwrap();
    example::write(&mut w, &ExampleParams::GOLDEN).unwrap();
    drop(w);
    assert_eq!(names(), 1);
    assert!(!other.exists());
}

#[test]
fn existing_output_is_kept_unless_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.ivga");
    std::fs::write(&path, b"precious").unwrap();
    let opts = WriteOptions {
        overwrite: false,
        zstd_level: Some(3),
    };
    let e = AssetWriter::create(&path, opts).err().unwrap();
    assert!(e.to_string().contains("--force"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
    let mut w = AssetWriter::create(
        &path,
        WriteOptions {
            overwrite: true,
            ..opts
        },
    )
    .unwrap();
    example::write(&mut w, &ExampleParams::GOLDEN).unwrap();
    w.finish().unwrap();
    assert!(open_file(&path).unwrap().verify().is_empty());
}

/// A process killed while writing leaves its temporary file, which starts
/// with 64 zero bytes where the header goes: no reader accepts it.
#[test]
fn unfinished_file_never_reads_as_valid() {
    let b = example::bytes(&ExampleParams::GOLDEN, Some(3)).unwrap();
    let toc_offset = Asset::open(b.as_slice()).unwrap().header().toc_offset as usize;
    let mut partial = b[..toc_offset].to_vec();
    partial[..64].fill(0);
    assert!(Asset::open(partial.as_slice()).is_err());
}

#[test]
fn metadata_is_required_to_finish() {
    let w = AssetWriter::in_memory(WriteOptions::default());
    assert!(w.finish_to_vec().is_err());
}
