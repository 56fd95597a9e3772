//! Tile pages read and uploaded per codec: what a page costs the
//! streamer's worker (read, CRC, zstd, laid out as the pool samples it) and
//! the render thread (its upload), and what it costs on the device.
//!
//! Usage: `cargo run --release --example gpu_tile_upload -- ASSET[@decoded]...
//! [--rounds N]`. Each asset is one variant (`@decoded` forces the CPU
//! decode, [`TileUpload::Decoded`]); each round runs every variant once in
//! turn (A, B, C, A, B, C, ...) so that a machine loaded by others slows
//! all of them alike. A variant's run: a pool with room for every page,
//! every page read as the pool plans it ([`read_page`], the worker's path),
//! timed, then uploaded and the queue waited on, timed. Prints one JSON
//! object a run, then a summary a variant: the pool's format, device bytes
//! per tile texel with every page resident (texels and frames over `N R^2`
//! of all pages), the median read and upload times and their ratios to the
//! first variant's. Memory: the mesh, one page's image at a time on the
//! host, every page on the device. Threads: this one.

use std::time::Instant;

use anyhow::{bail, Context};
use ivga::format;
use ivga::render::gpu::pages::{read_page, TileUpload};
use ivga::render::gpu::tiles::{page_shapes, TilePool};
use ivga::render::gpu::Gpu;

struct Variant {
    path: String,
    upload: TileUpload,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let mut variants = Vec::new();
    let mut rounds = 5usize;
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        match s.as_str() {
            "--rounds" => rounds = it.next().context("--rounds needs a value")?.parse()?,
            _ if s.starts_with("--") => bail!("unknown option {s}"),
            _ => {
                let (path, upload) = match s.strip_suffix("@decoded") {
                    Some(p) => (p.to_string(), TileUpload::Decoded),
                    None => (s, TileUpload::AsStored),
                };
                variants.push(Variant { path, upload });
            }
        }
    }
    if variants.is_empty() {
        bail!("usage: gpu_tile_upload ASSET[@decoded]... [--rounds N]");
    }
    let gpu = Gpu::new()?;
    let mut assets = Vec::new();
    for v in &variants {
        let asset = format::open_file(v.path.as_ref())?;
        let mesh = asset.mesh()?;
        let shapes = page_shapes(&asset)
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        assets.push((asset, mesh, shapes));
    }
    let mut times: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); variants.len()];
    let mut pools = Vec::new();
    for round in 0..rounds {
        pools.clear();
        for (k, (v, (asset, mesh, shapes))) in variants.iter().zip(&assets).enumerate() {
            let mut pool = TilePool::new(&gpu, mesh, 0, shapes, u64::MAX, v.upload)?;
            if (pool.capacity() as usize) < shapes.len() {
                bail!(
                    "{}: {} pages, the adapter holds {} layers",
                    v.path,
                    shapes.len(),
                    pool.capacity()
                );
            }
            let t0 = Instant::now();
            let mut images = Vec::with_capacity(shapes.len());
            for (i, s) in shapes.iter().enumerate() {
                let codec = pool.codec_of(i as u32).context("a planned codec")?;
                images.push(read_page(asset, *s, codec, pool.format())?);
            }
            let read_s = t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let mut bytes = 0u64;
            for (i, image) in images.iter().enumerate() {
                pool.upload(&gpu.queue, i as u32, image)?;
                bytes += image.texel_bytes();
            }
            pool.flush(&gpu.queue);
            gpu.queue.submit([]);
            gpu.device
                .poll(wgpu::PollType::wait_indefinitely())
                .context("waiting for the uploads")?;
            let upload_s = t1.elapsed().as_secs_f64();
            times[k].0.push(read_s);
            times[k].1.push(upload_s);
            println!(
                "{}",
                serde_json::json!({ "round": round, "variant": k, "asset": v.path,
                    "upload": format!("{:?}", v.upload), "read_s": read_s,
                    "upload_s": upload_s, "texel_bytes_uploaded": bytes })
            );
            // Kept until the round ends: the next variant's pool does not
            // reuse this one's memory.
            pools.push(pool);
        }
    }
    let mut base: Option<(f64, f64)> = None;
    for (k, (v, (_, _, shapes))) in variants.iter().zip(&assets).enumerate() {
        let pool = TilePool::new(&gpu, &assets[k].1, 0, shapes, u64::MAX, v.upload)?;
        let texels: u64 = shapes
            .iter()
            .map(|s| u64::from(s.tiles) * u64::from(s.resolution).pow(2))
            .sum();
        let (read, upload) = (median(&mut times[k].0), median(&mut times[k].1));
        let (read0, upload0) = *base.get_or_insert((read, upload));
        println!(
            "{}",
            serde_json::json!({ "summary": {
                "asset": v.path, "upload": format!("{:?}", v.upload),
                "adapter": gpu.describe(), "pages": shapes.len(), "tile_texels": texels,
                "pool_format": format!("{:?}", pool.format()),
                "device_bytes_per_texel": pool.pool_bytes() as f64 / texels as f64,
                "texel_bytes_per_texel":
                    (pool.layer_texel_bytes() * u64::from(pool.capacity())) as f64 / texels as f64,
                "rounds": rounds, "read_s_median": read, "upload_s_median": upload,
                "read_ratio": read / read0, "upload_ratio": upload / upload0,
                "texels_per_s_read": texels as f64 / read,
                "texels_per_s_upload": texels as f64 / upload } })
        );
    }
    Ok(())
}
