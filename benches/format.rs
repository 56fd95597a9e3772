//! Benchmarks of the `.ivga` container: opening (header + TOC, two reads),
//! fetching one tile page (one read + decode), chunk decode throughput
//! against bare zstd on the same frame, and the sizes of a grid as large as
//! the paper's dragon grid (13 x 14 x 10) in each stored form, printed once
//! before the timings. Results: `docs/format-sizes.md`.
//!
//! Run: `cargo bench --bench format`.

use std::hint::black_box;
use std::io::Write;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ivga::format::example::{self, ExampleParams};
use ivga::format::{Asset, ChunkKind, FileSource, Precision};

/// A mid-sized asset: 64 x 64 vertex mesh (7938 triangles, each a 16 x 16
/// tile, 256 tiles per page: 32 pages of 256 KiB), the dragon-sized grid.
fn params() -> ExampleParams {
    ExampleParams {
        mesh_side: 64,
        tile_resolution: 16,
        tiles_per_page: 256,
        grid3_dims: [13, 14, 10],
        grid2_dims: [32, 32],
        full: Some(Precision::F16),
        compact: true,
        preview: true,
    }
}

fn dragon_sizes() {
    let dims = [13, 14, 10];
    println!("dragon-sized grid {dims:?} ({} vertices):", 13 * 14 * 10);
    println!(
        "  {:<22} {:>10} {:>10} {:>10}",
        "form", "raw", "zstd-3", "zstd-19"
    );
    let forms: [(&str, Option<Precision>, bool); 4] = [
        ("full f16", Some(Precision::F16), false),
        ("full f32", Some(Precision::F32), false),
        ("compact", None, true),
        ("full f16 + compact", Some(Precision::F16), true),
    ];
    for (name, full, compact) in forms {
        let p = ExampleParams {
            grid3_dims: dims,
            full,
            compact,
            ..params()
        };
        let g = example::grid3(&p).encode().unwrap();
        let z3 = zstd::bulk::compress(&g, 3).unwrap().len();
        let z19 = zstd::bulk::compress(&g, 19).unwrap().len();
        println!("  {name:<22} {:>10} {z3:>10} {z19:>10}", g.len());
    }
}

fn bench(c: &mut Criterion) {
    dragon_sizes();
    let p = params();
    let bytes = example::bytes(&p, Some(19)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.ivga");
    std::fs::File::create(&path)
        .unwrap()
        .write_all(&bytes)
        .unwrap();
    println!("bench asset: {} bytes", bytes.len());

    c.bench_function("open: header + toc (file, 2 reads)", |b| {
        b.iter(|| {
            let f = FileSource::new(std::fs::File::open(&path).unwrap()).unwrap();
            black_box(Asset::open(f).unwrap().toc().len())
        })
    });

    let a = Asset::open(FileSource::new(std::fs::File::open(&path).unwrap()).unwrap()).unwrap();
    let page = a
        .toc()
        .iter()
        .find(|e| e.kind == ChunkKind::TilePage)
        .copied()
        .unwrap();
    let grid = a
        .toc()
        .iter()
        .find(|e| e.kind == ChunkKind::Grid3)
        .copied()
        .unwrap();

    let mut g = c.benchmark_group("tile page");
    g.throughput(Throughput::Bytes(page.raw.raw_size));
    g.bench_function("fetch + crc + zstd + decode (1 read)", |b| {
        b.iter(|| black_box(a.tile_page(page.raw.ident).unwrap().texels.len()))
    });
    g.bench_function("fetch + crc + zstd (payload only)", |b| {
        b.iter(|| black_box(a.payload(&page).unwrap().len()))
    });
    let stored = a.stored_bytes(&page).unwrap();
    g.bench_function("bare zstd on the same frame", |b| {
        b.iter(|| {
            black_box(
                zstd::bulk::decompress(&stored, page.raw.raw_size as usize)
                    .unwrap()
                    .len(),
            )
        })
    });
    g.bench_function("crc32c of the stored bytes", |b| {
        b.iter(|| black_box(ivga::format::crc32c::crc32c(&stored)))
    });
    g.finish();

    let mut g = c.benchmark_group("dragon grid (f16 + compact)");
    g.throughput(Throughput::Bytes(grid.raw.raw_size));
    g.bench_function("fetch + crc + zstd + decode", |b| {
        b.iter(|| black_box(a.grid3(grid.raw.ident).unwrap().dims))
    });
    let stored = a.stored_bytes(&grid).unwrap();
    g.bench_function("bare zstd on the same frame", |b| {
        b.iter(|| {
            black_box(
                zstd::bulk::decompress(&stored, grid.raw.raw_size as usize)
                    .unwrap()
                    .len(),
            )
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
