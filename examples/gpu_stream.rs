//! Tile streaming measured: an asset's pages streamed into a GPU pool of
//! `--gpu-budget` MiB while a camera first holds still on a close-up of the
//! asset, then orbits it.
//!
//! Usage: `cargo run --release --example gpu_stream -- ASSET [--gpu-budget
//! MIB] [--width W] [--height H] [--orbit-frames N] [--deg-per-frame D]
//! [--upload-mib MIB] [--frame-ms MS]`. Prints one JSON object a frame (time since start,
//! phase, the streamer's counters, the frame's time), then one summary
//! object: time to the first frame (device, asset header, mesh, page
//! headers, pool, first update), time to full detail (every page the still
//! camera needs resident) and the peak resident bytes. A frame here is the
//! streamer's update and the queue's completion of its uploads (the frame
//! the forward pass would draw; `ivga render` draws it), paced to one
//! every `--frame-ms` (default 60 Hz) as a display would. Memory: the mesh,
//! the pool (the budget), at most `max_in_flight` decoded atlases. Threads:
//! this one and the streamer's decoder.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use glam::{Mat4, Vec3};
use ivga::format;
use ivga::render::camera::Camera;
use ivga::render::gpu::pages::TileUpload;
use ivga::render::gpu::stream::{FrameView, StreamParams, Streamer};
use ivga::render::gpu::Gpu;

struct Args {
    asset: String,
    budget_mib: f64,
    width: u32,
    height: u32,
    orbit_frames: u32,
    deg_per_frame: f32,
    upload_mib: f64,
    frame_ms: f64,
}

fn parse() -> anyhow::Result<Args> {
    let mut a = Args {
        asset: String::new(),
        budget_mib: 16.0,
        width: 1280,
        height: 720,
        orbit_frames: 360,
        deg_per_frame: 1.0,
        upload_mib: 16.0,
        frame_ms: 1000.0 / 60.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match s.as_str() {
            "--gpu-budget" => a.budget_mib = value(&s)?.parse()?,
            "--width" => a.width = value(&s)?.parse()?,
            "--height" => a.height = value(&s)?.parse()?,
            "--orbit-frames" => a.orbit_frames = value(&s)?.parse()?,
            "--deg-per-frame" => a.deg_per_frame = value(&s)?.parse()?,
            "--upload-mib" => a.upload_mib = value(&s)?.parse()?,
            "--frame-ms" => a.frame_ms = value(&s)?.parse()?,
            _ if s.starts_with("--") => bail!("unknown option {s}"),
            _ => a.asset = s,
        }
    }
    if a.asset.is_empty() {
        bail!("usage: gpu_stream ASSET [--gpu-budget MIB] [--width W] [--height H] [--orbit-frames N] [--deg-per-frame D] [--upload-mib MIB] [--frame-ms MS]");
    }
    Ok(a)
}

/// The close-up: the upper third of the object's bounds seen from
/// `theta` around its vertical (`z`) axis at a third of its height.
fn close_up(lo: Vec3, hi: Vec3, theta: f32, w: u32, h: u32) -> anyhow::Result<Camera> {
    let size = hi - lo;
    let target = Vec3::new(
        0.5 * (lo.x + hi.x),
        0.5 * (lo.y + hi.y),
        lo.z + 0.75 * size.z,
    );
    let d = 0.45 * size.z;
    let eye = target + Vec3::new(d * theta.cos(), d * theta.sin(), 0.0);
    Ok(Camera::look_at(
        eye.to_array(),
        target.to_array(),
        [0.0, 0.0, 1.0],
        40f32.to_radians(),
        w,
        h,
        0.01 * size.z,
        4.0 * size.z,
    )?)
}

fn main() -> anyhow::Result<()> {
    let a = parse()?;
    let start = Instant::now();
    let gpu = Gpu::new()?;
    let device_s = start.elapsed().as_secs_f64();
    let asset = Arc::new(format::open_file(a.asset.as_ref())?);
    let mesh = asset.mesh()?;
    let mesh_s = start.elapsed().as_secs_f64();
    let budget = (a.budget_mib * 1048576.0) as u64;
    let params = StreamParams {
        upload_bytes_per_frame: (a.upload_mib * 1048576.0) as u64,
        upload: TileUpload::from_env(),
        ..StreamParams::default()
    };
    let mut streamer = Streamer::new(&gpu, Arc::clone(&asset), &mesh, 0, budget, params)?;
    let streamer_s = start.elapsed().as_secs_f64();
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &p in &mesh.positions {
        lo = lo.min(Vec3::from(p));
        hi = hi.max(Vec3::from(p));
    }
    let tiles_bytes: u64 = asset
        .toc()
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                format::ChunkKind::TilePage | format::ChunkKind::CompactTilePage
            )
        })
        .map(|e| e.raw.raw_size.saturating_sub(16))
        .sum();
    // The page that sizes a layer: layer bytes over its texels are the
    // resident bytes a tile texel costs.
    let largest_page_texels = streamer
        .pool()
        .shapes()
        .iter()
        .map(|s| u64::from(s.tiles) * u64::from(s.resolution).pow(2))
        .max()
        .unwrap_or(0);
    let (mut first_frame_s, mut full_detail_s) = (None, None);
    let mut peak = 0u64;
    let mut theta = 0.0f32;
    let mut orbit = 0u32;
    let mut frame = 0u64;
    // Still until full detail (or 2000 frames), then the orbit.
    while orbit < a.orbit_frames {
        let still = full_detail_s.is_none();
        if still && frame >= 2000 {
            bail!(
                "no full detail after 2000 frames: {:?}",
                streamer.counters()
            );
        }
        let cam = close_up(lo, hi, theta, a.width, a.height)?;
        let t0 = Instant::now();
        let c = streamer.update(&gpu, &FrameView::new(&cam, Mat4::IDENTITY), false)?;
        gpu.queue.submit([]);
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .context("waiting for the frame's uploads")?;
        let frame_s = t0.elapsed().as_secs_f64();
        let period = std::time::Duration::from_secs_f64(a.frame_ms / 1000.0);
        if let Some(rest) = period.checked_sub(t0.elapsed()) {
            std::thread::sleep(rest);
        }
        let t = start.elapsed().as_secs_f64();
        first_frame_s.get_or_insert(t);
        if still && c.full_detail {
            full_detail_s = Some(t);
        }
        peak = peak.max(c.resident_bytes);
        let phase = if still { "still" } else { "orbit" };
        println!(
            "{}",
            serde_json::json!({ "t_s": t, "phase": phase, "theta_deg": theta.to_degrees(),
                "frame_s": frame_s, "counters": c })
        );
        if !still {
            theta += a.deg_per_frame.to_radians();
            orbit += 1;
        }
        frame += 1;
    }
    let c = streamer.counters();
    println!(
        "{}",
        serde_json::json!({ "summary": {
            "asset": a.asset, "adapter": gpu.describe(), "triangles": mesh.triangles.len(),
            "pages": streamer.pool().shapes().len(), "tiles_bytes": tiles_bytes,
            "pool_format": format!("{:?}", streamer.pool().format()),
            "largest_page_texels": largest_page_texels,
            "budget_bytes": budget, "pool_bytes": c.pool_bytes, "layer_bytes": streamer.pool().layer_bytes(),
            "pages_capacity": c.pages_capacity, "width": a.width, "height": a.height,
            "device_s": device_s, "mesh_loaded_s": mesh_s, "streamer_ready_s": streamer_s,
            "first_frame_s": first_frame_s, "full_detail_s": full_detail_s,
            "peak_resident_bytes": peak, "final": c,
            "failures": streamer.failures().iter().map(|e| e.to_string()).collect::<Vec<_>>(),
        }})
    );
    Ok(())
}
