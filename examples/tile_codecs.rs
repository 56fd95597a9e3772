//! Re-encodes every tile page of an asset with each texel codec of
//! `ivga::format::tiles::codec` and reports, per codec: bytes a texel after zstd
//! (the page's bytes at the writer's level, over the page's `N R^2` texels,
//! padding included, as the asset stores them), the angular error the codec
//! adds against the asset's OCT16 normals (median, p95, max, over texels
//! whose centre lies on the triangle, `u + v <= 1`), and encode and decode
//! speed (Mtexels/s on one thread, zstd excluded, the codecs alternated in
//! each of ROUNDS rounds and the median round kept); then per codec what
//! the mip levels down to 1 x 1 add to a page's TILC chunk (format 1.3).
//!
//! Usage: `cargo run --release --example tile_codecs -- ASSET [ROUNDS]
//! [ZSTD_LEVEL]` (defaults 3 and 19, the writer's level). Prints one JSON
//! object per codec, one a line. Memory: the asset's tiles (4 bytes a
//! texel) and their normals (12) plus one page's encodings. Threads: one.

use std::fs::File;
use std::time::Instant;

use ivga::format::tiles::codec::{self as texels, TexelCodec, TileFrame};
use ivga::format::tiles::compact::{self, TileIndex};
use ivga::format::{Asset, FileSource};

struct Page {
    page: ivga::format::TilePage,
    resolution: u16,
    frames: Vec<TileFrame>,
    normals: Vec<[f32; 3]>,
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: tile_codecs ASSET [ROUNDS] [ZSTD_LEVEL]"))?;
    let rounds: usize = args.next().map_or(Ok(3), |s| s.parse())?;
    let level: i32 = args.next().map_or(Ok(19), |s| s.parse())?;
    let asset = Asset::open(FileSource::new(File::open(&path)?)?)?;
    let mesh = asset.mesh()?;

    // Each slot's frame as format-spec 7.9 defines it (a slot no triangle
    // names keeps the flat frame: it is measured too).
    let index = TileIndex::new(mesh.clone());
    let mut pages = Vec::new();
    for id in asset.tile_pages() {
        let page = asset.tile_page(id)?;
        let frames: Vec<TileFrame> = index.frames(id, page.tile_count());
        let normals = page
            .texels
            .iter()
            .map(|&q| ivga::format::oct::decode(q))
            .collect();
        pages.push(Page {
            resolution: page.resolution,
            page,
            frames,
            normals,
        });
    }
    let texels: usize = pages.iter().map(|p| p.normals.len()).sum();
    eprintln!(
        "{path}: {} pages, {} triangles, {texels} texels",
        pages.len(),
        mesh.triangles.len()
    );

    let mut encode_s = vec![Vec::new(); TexelCodec::ALL.len()];
    let mut decode_s = vec![Vec::new(); TexelCodec::ALL.len()];
    let mut stored = vec![0usize; TexelCodec::ALL.len()];
    let mut zstd_bytes = vec![0usize; TexelCodec::ALL.len()];
    let mut errors: Vec<Vec<f32>> = vec![Vec::new(); TexelCodec::ALL.len()];
    for round in 0..rounds {
        for (c, &codec) in TexelCodec::ALL.iter().enumerate() {
            let (mut enc, mut dec) = (0.0, 0.0);
            for p in &pages {
                let t0 = Instant::now();
                let bytes = texels::encode_page(codec, p.resolution, &p.frames, &p.normals);
                enc += t0.elapsed().as_secs_f64();
                let t1 = Instant::now();
                let back = texels::decode_page(codec, p.resolution, &p.frames, &bytes)?;
                dec += t1.elapsed().as_secs_f64();
                if round == 0 {
                    stored[c] += bytes.len();
                    zstd_bytes[c] += zstd::bulk::compress(&bytes, level)?.len();
                    let r = usize::from(p.resolution);
                    for (i, (a, b)) in p.normals.iter().zip(&back).enumerate() {
                        let (s, t) = (i % r, (i / r) % r);
                        if (s + t + 1) <= r {
                            errors[c].push(texels::angle(*a, *b));
                        }
                    }
                }
            }
            encode_s[c].push(enc);
            decode_s[c].push(dec);
        }
    }
    for (c, &codec) in TexelCodec::ALL.iter().enumerate() {
        let e = &mut errors[c];
        e.sort_by(f32::total_cmp);
        let q = |f: f64| {
            e.get(((e.len() as f64 - 1.0) * f).round() as usize)
                .copied()
                .unwrap_or(0.0)
        };
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let mt = texels as f64 / 1e6;
        println!(
            "{{\"codec\":\"{}\",\"texels\":{texels},\"stored_bytes\":{},\"zstd_bytes\":{},\"bytes_per_texel\":{:.4},\"err_median_deg\":{:.4},\"err_p95_deg\":{:.4},\"err_max_deg\":{:.4},\"encode_mtexels_s\":{:.2},\"decode_mtexels_s\":{:.2},\"zstd_level\":{level},\"rounds\":{rounds}}}",
            codec.name(),
            stored[c],
            zstd_bytes[c],
            zstd_bytes[c] as f64 / texels as f64,
            q(0.5).to_degrees(),
            q(0.95).to_degrees(),
            q(1.0).to_degrees(),
            mt / median(&mut encode_s[c]),
            mt / median(&mut decode_s[c]),
        );
    }
    // Mip levels for streaming (a renderer fetches the coarse ones first):
    // each page as the TILC chunk stores it (format-spec 7.9), level 0
    // alone and with every level down to 1 x 1, compressed as one chunk.
    // Reported: the levels' bytes over level 0's, per codec.
    for &codec in &TexelCodec::ALL {
        let (mut base, mut all) = (0usize, 0usize);
        for p in &pages {
            let chunk = |mips| compact::encode(&p.page, codec, mips, &p.frames);
            base += zstd::bulk::compress(&chunk(0), level)?.len();
            all += zstd::bulk::compress(&chunk(u8::MAX), level)?.len();
        }
        let extra = all.saturating_sub(base);
        println!(
            "{{\"codec\":\"{}\",\"mips\":true,\"level0_zstd_bytes\":{base},\"mip_zstd_bytes\":{extra},\"mip_over_level0\":{:.4}}}",
            codec.name(),
            extra as f64 / base.max(1) as f64
        );
    }
    Ok(())
}
