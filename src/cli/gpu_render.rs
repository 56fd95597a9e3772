//! `ivga render SCENE_OR_ASSET [--camera NAME | --look-from X,Y,Z
//! --look-at X,Y,Z] -o IMG.png|IMG.exr`: a headless GPU render of a scene
//! file or a bare asset ([`ivga::render::gpu::render::render_file`]).
//!
//! Input: the file and the view; output: one image, linear EXR or sRGB PNG
//! by its extension, encoded exactly as `ivga reference -o` encodes its
//! (same channels, same sRGB transfer, no exposure), written whole under
//! a temporary name and renamed, never over an existing file without
//! `--force`. The report (or `--json`) names the adapter, the size, the
//! timings and the device memory of meshes, grids and tiles.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;

use ivga::pipeline::output::{check_target, OutputFile};
use ivga::render::gpu::render::{draw_with, prepare, DrawOptions, RenderOptions, View};
use ivga::render::gpu::{FrameOptions, Gpu, LightMode};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A scene file (.toml, e.g. a lit folder's scene.toml) or an .ivga asset.
    pub input: PathBuf,
    /// The scene's camera of this name (default: its first camera; an
    /// asset is framed by the default camera, see docs/render.md).
    #[arg(long, conflicts_with_all = ["look_from", "look_at"])]
    pub camera: Option<String>,
    /// Eye position x,y,z (scene or asset coordinates); needs --look-at.
    #[arg(long, requires = "look_at", allow_hyphen_values = true, value_parser = parse_point)]
    pub look_from: Option<[f64; 3]>,
    /// Point looked at x,y,z; needs --look-from.
    #[arg(long, requires = "look_from", allow_hyphen_values = true, value_parser = parse_point)]
    pub look_at: Option<[f64; 3]>,
    /// Vertical field of view with --look-from, degrees (default: the
    /// scene's first camera's, 30 for an asset).
    #[arg(long, requires = "look_from", allow_negative_numbers = true, value_parser = super::field_of_view)]
    pub fov: Option<f32>,
    /// The image: .png (sRGB, 8 bits) or .exr (linear radiance, f32).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image width (default: the camera's, 512 for an asset).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(ivga::render::camera::MAX_IMAGE_EDGE)))]
    pub width: Option<u32>,
    /// Image height (default: the camera's, 512 for an asset).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(ivga::render::camera::MAX_IMAGE_EDGE)))]
    pub height: Option<u32>,
    /// Which light: direct, indirect (the grids'), or both (with emitters
    /// seen directly, as `ivga reference --quantity total`).
    #[arg(long, value_enum, default_value = "both")]
    pub light: Light,
    /// Shade with vertex normals instead of the normal-map tiles.
    #[arg(long)]
    pub no_normal_maps: bool,
    /// Device memory for resident normal-map tile pages, MiB; pages past
    /// it are streamed by priority (see docs/render.md).
    #[arg(long, value_name = "MIB", default_value_t = 512, value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    pub gpu_budget: u64,
    /// How the grids give the irradiance at a normal: harmonics (the
    /// default, as `ivga reference --grids`) or paper (the compact form
    /// with the paper's weights, as `--reconstruction paper-compact` there).
    #[arg(long, default_value = "harmonics")]
    pub reconstruction: ivga::render::gpu::indirect::IndirectReconstruction,
    /// Sub-patches of each rectangle or disk light, each shadowed from its
    /// centre: a square (1, 4, 9, 16, ...); fewer where the shadow maps'
    /// layers do not fit the device (see docs/render.md).
    #[arg(long, default_value_t = ivga::render::gpu::shadow::DEFAULT_AREA_SAMPLES)]
    pub area_shadow_samples: u32,
    /// Antialiasing: K x K samples a pixel (the image drawn K times larger
    /// and box-filtered down); 1 samples the pixel's centre.
    #[arg(long, value_name = "K", default_value_t = ivga::render::gpu::render::DEFAULT_SUPERSAMPLE,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(ivga::render::gpu::render::MAX_SUPERSAMPLE)))]
    pub supersample: u32,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Light {
    Direct,
    Indirect,
    Both,
}

fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y, z] = parts.as_slice() else {
        return Err(format!("expected x,y,z, found {s:?}"));
    };
    let num = |t: &str| {
        t.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("expected a number, found {t:?} in {s:?}"))
    };
    Ok([num(x)?, num(y)?, num(z)?])
}

#[derive(serde::Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    render: &'a ivga::render::gpu::render::RenderReport,
    light: LightMode,
    normal_maps: bool,
    output: &'a std::path::Path,
    write_s: f64,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let report = render(a, g)?;
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}

/// Refused before any work: an output that exists (without --force), is
/// an input or a device, or names no image format.
pub fn check_image_target(output: &std::path::Path, force: bool) -> anyhow::Result<()> {
    check_target(output, force)?;
    if super::reference::image_kind(output).is_none() {
        bail!(
            "{}: expected an image name ending in .exr or .png",
            output.display()
        );
    }
    Ok(())
}

/// The render `run` does: the image written, the report printed on stderr
/// (unless quiet or `--json`) and returned as JSON (what `--json` prints;
/// `ivga light --render` puts it in its own report).
pub fn render(a: Args, g: &Global) -> anyhow::Result<serde_json::Value> {
    let _inputs = ivga::pipeline::inputs::Session::begin(std::iter::once(&a.input));
    check_image_target(&a.output, a.force)?;
    let view = match (&a.camera, a.look_from, a.look_at) {
        (Some(name), _, _) => View::Named(name.clone()),
        (None, Some(from), Some(at)) => View::LookAt { from, at },
        _ => View::Default,
    };
    let light = match a.light {
        Light::Direct => LightMode::Direct,
        Light::Indirect => LightMode::Indirect,
        Light::Both => LightMode::Both,
    };
    let opts = RenderOptions {
        input: a.input.clone(),
        view,
        width: a.width,
        height: a.height,
        fov_deg: a.fov,
        frame: FrameOptions {
            light,
            normal_maps: !a.no_normal_maps,
        },
    };
    // The scene and the camera first: a bad file or camera is refused
    // even where no device could be opened.
    let prepared = prepare(&opts)?;
    let gpu = Gpu::new()?;
    let draw = DrawOptions {
        indirect: ivga::render::gpu::indirect::IndirectOptions {
            reconstruction: a.reconstruction,
            ..Default::default()
        },
        gpu_budget: a.gpu_budget << 20,
        area_shadow_samples: a.area_shadow_samples,
        supersample: a.supersample,
    };
    let (image, report) = draw_with(&gpu, prepared, &opts.frame, draw)?;
    if report.area_shadow_samples < report.area_shadow_samples_asked && !g.quiet {
        eprintln!(
            "note: --area-shadow-samples {} lowered to {}: the lights' shadow maps need more than the device's {} layers",
            report.area_shadow_samples_asked,
            report.area_shadow_samples,
            gpu.device.limits().max_texture_array_layers
        );
    }
    if report.shadow_size < ivga::render::gpu::shadow::DEFAULT_SIZE && !g.quiet {
        eprintln!(
            "note: the {} shadow maps are {} texels a side, not {}, to stay within {} MiB",
            report.shadow_layers,
            report.shadow_size,
            ivga::render::gpu::shadow::DEFAULT_SIZE,
            ivga::render::gpu::shadow::MAX_SHADOW_BYTES >> 20
        );
    }

    let t = Instant::now();
    let bytes = super::reference::encode_image(&image.to_image(), &a.output)?;
    let mut f = OutputFile::create(&a.output, a.force, 1 << 16)?;
    f.write_all(&bytes)?;
    f.commit()?;
    let write_s = t.elapsed().as_secs_f64();

    let json = serde_json::to_value(Report {
        render: &report,
        light,
        normal_maps: opts.frame.normal_maps,
        output: &a.output,
        write_s,
    })?;
    if !g.json && !g.quiet {
        let mib = |b: u64| b as f64 / f64::from(1 << 20);
        let m = report.gpu_memory;
        eprintln!("render: {} on {}", a.input.display(), report.adapter);
        eprintln!(
            "  scene     {} objects, {} triangles, {} lights, {} grids, loaded in {:.2} s, uploaded in {:.3} s",
            report.objects,
            report.triangles,
            report.lights,
            report.grids,
            report.load_s,
            report.upload_s
        );
        if !report.unshaded_lights.is_empty() {
            eprintln!(
                "  not shaded directly: {} (see docs/render.md)",
                report.unshaded_lights.join(", ")
            );
        }
        eprintln!(
            "  drawn     {} x {}, {} pixels covered, compiled in {:.3} s, shadow maps in {:.3} s, drawn and read back in {:.3} s",
            report.width,
            report.height,
            report.covered_pixels,
            report.compile_s,
            report.shadow_s,
            report.render_s
        );
        eprintln!(
            "  shadows   {} maps of {} x {}, {} sub-patches an area light, {} x {} samples a pixel",
            report.shadow_layers,
            report.shadow_size,
            report.shadow_size,
            report.area_shadow_samples,
            report.supersample,
            report.supersample
        );
        eprintln!(
            "  gpu       meshes {:.2} MiB, shadow maps {:.2} MiB, grids {:.2} MiB, tiles {:.2} MiB, targets {:.2} MiB",
            mib(m.meshes),
            mib(m.shadows),
            mib(m.grids),
            mib(m.tiles),
            mib(m.targets)
        );
        if let Some(t) = &report.tiles {
            let c = &t.counters;
            eprintln!(
                "  tiles     {} pages resident ({} in view, a pool of {} within --gpu-budget {} MiB), streamed in {} frames, {:.3} s",
                c.pages_resident, c.pages_visible, c.pages_capacity, a.gpu_budget, t.frames, t.stream_s
            );
        }
        eprintln!("  wrote     {}", a.output.display());
    }
    Ok(json)
}
