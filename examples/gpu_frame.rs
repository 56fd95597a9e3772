//! Frame time of the forward pass with and without the grids' indirect
//! light, as a ratio in one run (`tools/bench/gpu_frame.sh` runs it).
//!
//! Input: a lit scene (`ivga light`'s `scene.toml`), its camera `main` at
//! the size asked. Two forward pipelines over one uploaded scene: one
//! composed with the grid atlas (`indirect.wgsl`, every fragment reads it),
//! one with `indirect_none.wgsl` (no fetch at all: the same shading without
//! indirect light). After a warm-up frame each (lavapipe compiles on first
//! use), frames alternate A/B; a frame is one `ForwardPass::render`: draw,
//! copy and read back, `device.poll` waiting for it, timed on the wall
//! clock. Memory: the scene, the atlas and one frame's targets. One thread.
//!
//! Usage: gpu_frame LIT/scene.toml [WIDTH HEIGHT [PAIRS]]

use std::path::PathBuf;
use std::time::Instant;

use ivga::render::gpu::forward::{ForwardPass, FrameOptions, LightMode, StandIns};
use ivga::render::gpu::indirect::{Indirect, IndirectOptions};
use ivga::render::gpu::render::{prepare, RenderOptions, View};
use ivga::render::gpu::scene::GpuScene;
use ivga::render::gpu::shadow::{self, ShadowMaps};
use ivga::render::gpu::Gpu;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(scene) = args.first() else {
        anyhow::bail!("usage: gpu_frame LIT/scene.toml [WIDTH HEIGHT [PAIRS]]");
    };
    let num = |i: usize, d: u32| args.get(i).map_or(Ok(d), |s| s.parse::<u32>());
    let (w, h, pairs) = (num(1, 1920)?, num(2, 1080)?, num(3, 10)?);
    let o = RenderOptions {
        input: PathBuf::from(scene),
        view: View::Named("main".into()),
        width: Some(w),
        height: Some(h),
        fov_deg: None,
        frame: FrameOptions {
            light: LightMode::Both,
            normal_maps: false,
        },
    };
    let prepared = prepare(&o)?;
    let gpu = Gpu::new()?;
    let scene = GpuScene::upload(&gpu.device, &gpu.queue, prepared.data);
    let camera = prepared.camera;
    let grids = Indirect::from_grids(
        &gpu,
        &scene.data.grids,
        glam::DVec3::from(scene.data.origin),
        IndirectOptions::default(),
    )?;
    // Both passes shade with the same shadow maps, drawn once.
    let shadows = ShadowMaps::render(&gpu, &scene, shadow::DEFAULT_SIZE)?;
    let stand_ins = StandIns::new(&gpu.device);
    let (with, without, normals) = (grids.plugin(), stand_ins.indirect(), stand_ins.normals());
    let pass_with = ForwardPass::new(&gpu, &scene, &with, &normals)?;
    let pass_without = ForwardPass::new(&gpu, &scene, &without, &normals)?;
    let frame = |indirect: bool| -> anyhow::Result<f64> {
        let t = Instant::now();
        if indirect {
            pass_with.render(&gpu, &scene, &shadows, &camera, &o.frame, &with, &normals)?;
        } else {
            pass_without.render(
                &gpu, &scene, &shadows, &camera, &o.frame, &without, &normals,
            )?;
        }
        Ok(t.elapsed().as_secs_f64())
    };
    frame(true)?;
    frame(false)?;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..pairs {
        a.push(frame(true)?);
        b.push(frame(false)?);
        println!(
            "pair {i}: with indirect {:.1} ms, without {:.1} ms",
            a[i as usize] * 1e3,
            b[i as usize] * 1e3
        );
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (ma, mb) = (median(&mut a), median(&mut b));
    println!("adapter: {}", gpu.describe());
    println!(
        "{w}x{h}, {pairs} pairs: median frame with indirect {:.1} ms, without {:.1} ms, ratio {:.3}",
        ma * 1e3,
        mb * 1e3,
        ma / mb
    );
    println!(
        "grids: {} in an atlas of {:?} texels x {} slabs, {} bytes on the device",
        scene.data.grids.len(),
        grids.atlas.size,
        grids.options.reconstruction.slabs(),
        grids.bytes()
    );
    Ok(())
}
