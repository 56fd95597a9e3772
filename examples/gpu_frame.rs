//! Frame time of the forward pass with and without the grids' indirect
//! light, as ratios in one run (`tools/bench/gpu_frame.sh` runs it).
//!
//! Input: a lit scene (`ivga light`'s `scene.toml`), its camera `main` at
//! the size asked, and the area lights' sub-patches (the shadow split of
//! `ivga render --area-shadow-samples`). Two forward pipelines over one
//! uploaded scene: one composed with the grid atlas (`indirect.wgsl`,
//! every fragment reads it), one with `indirect_none.wgsl` (no fetch at
//! all: the same shading without indirect light). Each frame is timed on
//! the wall clock two ways: the draw alone (`ForwardPass::record` into
//! targets made once, submitted, `device.poll` waiting for it: what a
//! viewer pays a frame) and the draw read back (`ForwardPass::render`:
//! new targets, the copy and the map, as `ivga render` pays it). After a
//! warm-up frame each (lavapipe compiles on first use), the four kinds
//! alternate in every round. Memory: the scene, the atlas, the shadow maps
//! and two frames' targets. One thread.
//!
//! Usage: gpu_frame LIT/scene.toml [WIDTH HEIGHT [PAIRS [AREA_SAMPLES [harmonics|paper]]]]

use std::path::PathBuf;
use std::time::Instant;

use ivga::render::gpu::forward::{
    ForwardPass, FrameOptions, LightMode, StandIns, DEPTH_FORMAT, TARGET_FORMAT,
};
use ivga::render::gpu::indirect::{Indirect, IndirectOptions};
use ivga::render::gpu::render::{prepare, RenderOptions, View};
use ivga::render::gpu::scene::GpuScene;
use ivga::render::gpu::shadow::{self, ShadowMaps};
use ivga::render::gpu::Gpu;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(scene) = args.first() else {
        anyhow::bail!(
            "usage: gpu_frame LIT/scene.toml [WIDTH HEIGHT [PAIRS [AREA_SAMPLES [harmonics|paper]]]]"
        );
    };
    let num = |i: usize, d: u32| args.get(i).map_or(Ok(d), |s| s.parse::<u32>());
    let (w, h, pairs) = (num(1, 1920)?, num(2, 1080)?, num(3, 10)?.max(1));
    let area = num(4, shadow::DEFAULT_AREA_SAMPLES)?;
    let reconstruction = match args.get(5) {
        Some(r) => r.parse().map_err(|e| anyhow::anyhow!("{e}"))?,
        None => Default::default(),
    };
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
    let mut scene = GpuScene::upload(&gpu.device, &gpu.queue, prepared.data);
    let area = shadow::replan(&gpu, &mut scene, area)?;
    let camera = prepared.camera;
    let grids = Indirect::from_grids(
        &gpu,
        &scene.data.grids,
        glam::DVec3::from(scene.data.origin),
        IndirectOptions {
            reconstruction,
            ..Default::default()
        },
    )?;
    // Both passes shade with the same shadow maps, drawn once.
    let shadows = ShadowMaps::render(&gpu, &scene, shadow::DEFAULT_SIZE)?;
    let stand_ins = StandIns::new(&gpu.device);
    let (with, without, normals) = (grids.plugin(), stand_ins.indirect(), stand_ins.normals());
    let pass_with = ForwardPass::new(&gpu, &scene, &with, &normals)?;
    let pass_without = ForwardPass::new(&gpu, &scene, &without, &normals)?;
    let target = |format, usage| {
        gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("gpu_frame target"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
            texture_binding_view_dimension: None,
        })
    };
    let colour = target(TARGET_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let (colour, depth) = (
        colour.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    let frame = |indirect: bool, read_back: bool| -> anyhow::Result<f64> {
        let (pass, plugin) = match indirect {
            true => (&pass_with, &with),
            false => (&pass_without, &without),
        };
        let t = Instant::now();
        if read_back {
            pass.render(&gpu, &scene, &shadows, &camera, &o.frame, plugin, &normals)?;
        } else {
            let mut encoder = gpu.device.create_command_encoder(&Default::default());
            pass.record(
                &gpu,
                &mut encoder,
                &scene,
                &shadows,
                &camera,
                &o.frame,
                plugin,
                &normals,
                &colour,
                &depth,
            );
            gpu.queue.submit([encoder.finish()]);
            gpu.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| anyhow::anyhow!("waiting for the frame: {e}"))?;
        }
        Ok(t.elapsed().as_secs_f64())
    };
    // (indirect, read back) in the order each round runs them.
    const KINDS: [(bool, bool); 4] = [(true, false), (false, false), (true, true), (false, true)];
    for (indirect, read_back) in KINDS {
        frame(indirect, read_back)?;
    }
    let mut times: [Vec<f64>; 4] = Default::default();
    for i in 0..pairs {
        for (k, &(indirect, read_back)) in KINDS.iter().enumerate() {
            times[k].push(frame(indirect, read_back)?);
        }
        println!(
            "round {i}: draw with indirect {:.1} ms, without {:.1} ms; read back {:.1} / {:.1} ms",
            times[0][i as usize] * 1e3,
            times[1][i as usize] * 1e3,
            times[2][i as usize] * 1e3,
            times[3][i as usize] * 1e3
        );
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let m: Vec<f64> = times.iter().map(|t| median(t)).collect();
    // The ratio of each round's pair, so that a slow round weighs on both.
    let ratio = |a: usize, b: usize| {
        let r: Vec<f64> = times[a].iter().zip(&times[b]).map(|(x, y)| x / y).collect();
        median(&r)
    };
    println!("adapter: {}", gpu.describe());
    println!(
        "{w}x{h}, {pairs} rounds, {area} area-light sub-patches ({} shadow layers of {}^2)",
        shadows.layers, shadows.size
    );
    println!(
        "draw alone: median frame with indirect {:.1} ms, without {:.1} ms, ratio {:.3}",
        m[0] * 1e3,
        m[1] * 1e3,
        ratio(0, 1)
    );
    println!(
        "draw read back: median frame with indirect {:.1} ms, without {:.1} ms, ratio {:.3}",
        m[2] * 1e3,
        m[3] * 1e3,
        ratio(2, 3)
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
