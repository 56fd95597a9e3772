//! Re-encodes every tile page of an asset with each texel codec of
//! `ivga::format::tiles::codec` and reports, per codec: bytes a texel after zstd
//! (the page's bytes at the writer's level, over the page's `N R^2` texels,
//! padding included, as the asset stores them), the angular error the codec
//! adds against the asset's OCT16 normals (median, p95, max, over texels
//! whose centre lies on the triangle, `u + v <= 1`), and encode and decode
//! speed (Mtexels/s on one thread, zstd excluded, the codecs alternated in
//! each of ROUNDS rounds and the median round kept).
//!
//! Usage: `cargo run --release --example tile_codecs -- ASSET [ROUNDS]
//! [ZSTD_LEVEL]` (defaults 3 and 19, the writer's level). Prints one JSON
//! object per codec, one a line. Memory: the asset's tiles decoded (12
//! bytes a texel) plus one page's encodings. Threads: one.

use std::fs::File;
use std::time::Instant;

use ivga::format::tiles::codec::{self as texels, TexelCodec, TileFrame};
use ivga::format::{Asset, FileSource};

struct Page {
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

    // Which triangle sits in each slot of each page.
    let mut slots: std::collections::HashMap<u32, Vec<(u32, usize)>> = Default::default();
    for (t, a) in mesh.tiles.iter().enumerate() {
        if a.page != u32::MAX {
            slots.entry(a.page).or_default().push((a.slot, t));
        }
    }
    let mut pages = Vec::new();
    for id in asset.tile_pages() {
        let page = asset.tile_page(id)?;
        let mut by_slot = vec![None; page.tile_count()];
        for &(slot, t) in slots.get(&id).map(Vec::as_slice).unwrap_or(&[]) {
            if let Some(s) = by_slot.get_mut(slot as usize) {
                *s = TileFrame::of_triangle(&mesh, t);
            }
        }
        // A slot no triangle names keeps a flat frame: it is measured too.
        let flat = TileFrame {
            normals: [glam::Vec3::Z; 3],
            edge: glam::Vec3::X,
            face: glam::Vec3::Z,
        };
        let frames = by_slot.into_iter().map(|f| f.unwrap_or(flat)).collect();
        let normals = page
            .texels
            .iter()
            .map(|&q| ivga::format::oct::decode(q))
            .collect();
        pages.push(Page {
            resolution: page.resolution,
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
    // each level halves R (rounding up) by a 2x2 box of the normals,
    // renormalised, down to 1 texel; each level of each page is encoded and
    // compressed on its own, as a chunk would be. Reported: the levels'
    // bytes over level 0's, per codec.
    for &codec in &TexelCodec::ALL {
        let (mut base, mut extra) = (0usize, 0usize);
        for p in &pages {
            base += zstd::bulk::compress(
                &texels::encode_page(codec, p.resolution, &p.frames, &p.normals),
                level,
            )?
            .len();
            let (mut r, mut normals) = (usize::from(p.resolution), p.normals.clone());
            while r > 1 {
                let h = r.div_ceil(2);
                normals = halve(&normals, p.frames.len(), r, h);
                r = h;
                let bytes = texels::encode_page(codec, r as u16, &p.frames, &normals);
                extra += zstd::bulk::compress(&bytes, level)?.len();
            }
        }
        println!(
            "{{\"codec\":\"{}\",\"mips\":true,\"level0_zstd_bytes\":{base},\"mip_zstd_bytes\":{extra},\"mip_over_level0\":{:.4}}}",
            codec.name(),
            extra as f64 / base.max(1) as f64
        );
    }
    Ok(())
}

/// One mip step of `tiles` tiles of `r x r` normals to `h x h`
/// (`h = ceil(r / 2)`): texel `(s, t)` averages texels `2s..2s+1` by
/// `2t..2t+1` that exist, renormalised.
fn halve(normals: &[[f32; 3]], tiles: usize, r: usize, h: usize) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity(tiles * h * h);
    for k in 0..tiles {
        let tile = &normals[k * r * r..(k + 1) * r * r];
        for t in 0..h {
            for s in 0..h {
                let mut sum = glam::Vec3::ZERO;
                for (ds, dt) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (x, y) = (2 * s + ds, 2 * t + dt);
                    if x < r && y < r {
                        sum += glam::Vec3::from(tile[y * r + x]);
                    }
                }
                out.push(sum.normalize_or(glam::Vec3::Z).to_array());
            }
        }
    }
    out
}
