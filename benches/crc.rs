//! CRC-32C throughput: the `crc32c` crate (SSE4.2 `crc32` instruction, or
//! ARMv8 CRC, detected at run time; its own software fallback otherwise)
//! against the portable slice-by-8 code that `src/format/crc32c.rs` held
//! before issue 23, on buffers of 4 KiB (a header plus a small chunk),
//! 64 KiB, 1 MiB (a tile page) and 16 MiB (a large mesh chunk). Input: one
//! random buffer of 16 MiB, allocated once; output: criterion's timings
//! (bytes per second). Single-threaded.
//!
//! Run: `tools/bench/crc.sh`, which runs this and writes the CSV of
//! `docs/bench/runs/DATE-crc/`; or `cargo bench --bench crc` alone.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

/// The slice-by-8 method (Kounavis and Berry, "A Systematic Approach to
/// Building High Performance Software-based CRC Generators", 2005), kept
/// here as the baseline the crate replaced: eight bytes per step, eight
/// table lookups, 8 KiB of tables built at compile time.
mod slice_by_8 {
    const POLY: u32 = 0x82F6_3B78;

    const TABLES: [[u32; 256]; 8] = build_tables();

    const fn build_tables() -> [[u32; 256]; 8] {
        let mut t = [[0u32; 256]; 8];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { (c >> 1) ^ POLY } else { c >> 1 };
                k += 1;
            }
            t[0][i] = c;
            i += 1;
        }
        let mut i = 0;
        while i < 256 {
            let mut j = 1;
            while j < 8 {
                let prev = t[j - 1][i];
                t[j][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
                j += 1;
            }
            i += 1;
        }
        t
    }

    pub fn crc32c(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let lo = u32::from_le_bytes([c[0], c[1], c[2], c[3]]) ^ crc;
            let hi = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
            crc = TABLES[7][(lo & 0xFF) as usize]
                ^ TABLES[6][((lo >> 8) & 0xFF) as usize]
                ^ TABLES[5][((lo >> 16) & 0xFF) as usize]
                ^ TABLES[4][(lo >> 24) as usize]
                ^ TABLES[3][(hi & 0xFF) as usize]
                ^ TABLES[2][((hi >> 8) & 0xFF) as usize]
                ^ TABLES[1][((hi >> 16) & 0xFF) as usize]
                ^ TABLES[0][(hi >> 24) as usize];
        }
        for &b in chunks.remainder() {
            crc = (crc >> 8) ^ TABLES[0][((crc ^ b as u32) & 0xFF) as usize];
        }
        !crc
    }
}

/// Deterministic bytes (xorshift64*), so runs time the same data.
fn random_bytes(n: usize) -> Vec<u8> {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    (0..n)
        .map(|_| {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let data = random_bytes(16 << 20);
    let mut g = c.benchmark_group("crc32c");
    for (name, size) in [
        ("4KiB", 4usize << 10),
        ("64KiB", 64 << 10),
        ("1MiB", 1 << 20),
        ("16MiB", 16 << 20),
    ] {
        let buf = &data[..size];
        assert_eq!(slice_by_8::crc32c(buf), ivga::format::crc32c::crc32c(buf));
        g.throughput(Throughput::Bytes(size as u64));
        g.bench_with_input(BenchmarkId::new("slice-by-8", name), buf, |b, buf| {
            b.iter(|| slice_by_8::crc32c(black_box(buf)))
        });
        g.bench_with_input(BenchmarkId::new("crate", name), buf, |b, buf| {
            b.iter(|| crc32c::crc32c(black_box(buf)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
