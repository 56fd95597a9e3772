//! `ivga reference SCENE.toml (--points P.csv | --camera NAME -o IMG)`:
//! ground truth by path tracing the scene's full-resolution inputs:
//! meshes and assets as given, raw scans at their finest mesh (see
//! [`Fidelity::Reference`]).
//!
//! Points: rows `[object,]x,y,z,nx,ny,nz` (scene coordinates; blank lines,
//! `#` comments and a header line without digits skipped) -> the same
//! columns followed by the irradiance `E_r,E_g,E_b` (W/m^2) and its
//! standard error `se_r,se_g,se_b`, as CSV. Camera: an image of reflected
//! radiance, linear EXR or sRGB PNG by the output's extension. Outputs
//! are written whole under a temporary name and renamed.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};

use ivga::light::integrator::{self, Quantity, QueryPoint};
use ivga::light::sampler::SamplerKind;
use ivga::light::world::Fidelity;
use ivga::light::{Scene, World};
use ivga::pipeline::output::{check_target, OutputFile};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scene file (TOML; see docs/scene.md).
    pub scene: PathBuf,
    /// CSV of query points, one `[object,]x,y,z,nx,ny,nz` a row (`-`: stdin).
    #[arg(long, conflicts_with = "camera", required_unless_present = "camera")]
    pub points: Option<PathBuf>,
    /// Render the camera of this name instead (needs -o IMG.exr|IMG.png).
    #[arg(long)]
    pub camera: Option<String>,
    /// Output: CSV for points (default stdout), EXR or PNG for a camera.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// What to estimate: direct, indirect, sky, total, or grid (sky +
    /// indirect: what the irradiance grids hold). See docs/light.md.
    #[arg(long, default_value = "total")]
    pub quantity: Quantity,
    /// Paths per point or pixel (default: the scene's [render] samples, 256).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub samples: Option<u32>,
    #[command(flatten)]
    pub trace: TraceArgs,
    /// With --camera: shade the light the grids hold (sky + indirect) from
    /// the grids of this lit folder (`ivga light`'s output; grids matched
    /// to this scene's objects by name) instead of tracing it: the CPU
    /// reference of the renderer's shading, direct light still traced.
    #[arg(long, requires = "camera")]
    pub grids: Option<PathBuf>,
    /// With --grids: how the grids give the irradiance at a normal:
    /// harmonics (the default), paper, balanced, or paper-compact (the
    /// paper's weights on the compact form, as `ivga render
    /// --reconstruction paper` computes it on the GPU). See docs/light.md.
    #[arg(long, requires = "grids", default_value = "harmonics")]
    pub reconstruction: ivga::light::grid::Reconstruction,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// The path tracer's settings a command may override (shared by
/// `reference` and `light`).
#[derive(clap::Args, Debug)]
pub struct TraceArgs {
    /// Largest number of bounces (default: the scene's, 32).
    #[arg(long)]
    pub max_bounces: Option<u32>,
    /// Seed of the sample streams (default: the scene's, 0).
    #[arg(long)]
    pub seed: Option<u32>,
    /// sobol (Owen-scrambled, the default) or random.
    #[arg(long)]
    pub sampler: Option<SamplerKind>,
}

impl TraceArgs {
    /// The overrides as the library takes them.
    pub fn overrides(&self) -> ivga::light::scene::RenderOverrides {
        ivga::light::scene::RenderOverrides {
            max_bounces: self.max_bounces,
            seed: self.seed,
            sampler: self.sampler,
        }
    }

    /// The scene's settings with the given ones in their place.
    pub fn apply(
        &self,
        s: ivga::light::scene::RenderSettings,
    ) -> ivga::light::scene::RenderSettings {
        self.overrides().apply(s)
    }
}

#[derive(serde::Serialize)]
struct Summary<'a> {
    scene: &'a Path,
    quantity: Quantity,
    samples: u32,
    max_bounces: u32,
    sampler: SamplerKind,
    objects: usize,
    triangles: usize,
    lights: usize,
    world_bytes: usize,
    load_s: f64,
    trace_s: f64,
    paths: u64,
    rays: u64,
    paths_per_s: f64,
    rays_per_s: f64,
    points: Option<usize>,
    output: Option<&'a Path>,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let _inputs =
        ivga::pipeline::inputs::Session::begin(std::iter::once(&a.scene).chain(a.points.iter()));
    let scene = Scene::load(&a.scene)?;
    let mut settings = a.trace.apply(scene.render);
    if let Some(n) = a.samples {
        settings.samples = n;
    }
    // Everything that can be refused is refused before the work.
    let camera = match &a.camera {
        Some(name) => Some(scene.camera(name)?.clone()),
        None => None,
    };
    if let Some(out) = &a.output {
        // Not an input, not a device, not existing without --force.
        check_target(out, a.force)?;
        if camera.is_some() && image_kind(out).is_none() {
            bail!(
                "{}: expected an image name ending in .exr or .png",
                out.display()
            );
        }
    } else if camera.is_some() {
        bail!("--camera needs -o IMAGE.exr or -o IMAGE.png");
    }
    let points = match &a.points {
        Some(p) => Some(super::points::read(p, &scene)?),
        None => None,
    };

    let t = Instant::now();
    let world = World::load_with(&scene, Fidelity::Reference)?;
    let load_s = t.elapsed().as_secs_f64();
    let quiet = g.quiet || g.json;
    let t = Instant::now();
    let (body, work, count) = match (&points, &camera) {
        (Some(rows), _) => {
            let bar = super::progress::count_bar(rows.len() as u64, quiet, "tracing", "points");
            let q: Vec<QueryPoint> = rows.iter().map(|r| r.query).collect();
            let (est, work) =
                integrator::irradiance(&world, &q, a.quantity, &settings, &|k| bar.inc(k))?;
            bar.finish_and_clear();
            (points_csv(rows, &est), work, Some(rows.len()))
        }
        (None, Some(cam)) => {
            let grids = match &a.grids {
                Some(lit_dir) => Some(ivga::light::lit::grids_by_name(lit_dir, &scene)?),
                None => None,
            };
            let bar = super::progress::count_bar(u64::from(cam.height), quiet, "tracing", "rows");
            let (img, work) = integrator::render_with(
                &world,
                cam,
                a.quantity,
                &settings,
                grids.as_deref(),
                ivga::light::grid::Lookup {
                    reconstruction: a.reconstruction,
                    ..Default::default()
                },
                &|k| bar.inc(k),
            );
            bar.finish_and_clear();
            let out = a.output.as_deref().unwrap_or(Path::new(""));
            (encode_image(&img, out)?, work, None)
        }
        (None, None) => bail!("give --points FILE or --camera NAME"),
    };
    let trace_s = t.elapsed().as_secs_f64();
    if let Some(out) = &a.output {
        let mut f = OutputFile::create(out, a.force, 1 << 16)?;
        f.write_all(&body)?;
        f.commit()?;
    }
    let summary = Summary {
        scene: &a.scene,
        quantity: a.quantity,
        samples: settings.samples,
        max_bounces: settings.max_bounces,
        sampler: settings.sampler,
        objects: world.objects.len(),
        triangles: world.triangle_count(),
        lights: world.lights.len(),
        world_bytes: world.bytes(),
        load_s,
        trace_s,
        paths: work.paths,
        rays: work.rays,
        paths_per_s: work.paths as f64 / trace_s.max(1e-9),
        rays_per_s: work.rays as f64 / trace_s.max(1e-9),
        points: count,
        output: a.output.as_deref(),
    };
    if a.output.is_none() {
        // No file: the rows on stdout; with --json one object holding the
        // summary and the rows (never CSV and JSON mixed).
        let mut o = std::io::stdout().lock();
        if g.json {
            let text = String::from_utf8_lossy(&body);
            let all = serde_json::json!({
                "summary": serde_json::to_value(&summary)?,
                "rows": super::points::csv_to_json(&text),
            });
            writeln!(o, "{}", serde_json::to_string_pretty(&all)?).context("writing to stdout")?;
        } else {
            o.write_all(&body).context("writing to stdout")?;
        }
        o.flush().context("writing to stdout")?;
    }
    if g.json {
        // The answer went to the file: the summary alone on stdout.
        if a.output.is_some() {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        }
    } else if !g.quiet {
        eprintln!(
            "reference: {} objects, {} triangles ({:.1} MiB with the tree), {} lights, loaded in {:.2} s",
            summary.objects,
            summary.triangles,
            summary.world_bytes as f64 / (1 << 20) as f64,
            summary.lights,
            load_s
        );
        eprintln!(
            "  traced    {} paths, {} rays in {:.2} s ({:.3} M paths/s, {:.2} M rays/s), {} samples, {:?} sampler",
            work.paths,
            work.rays,
            trace_s,
            summary.paths_per_s / 1e6,
            summary.rays_per_s / 1e6,
            settings.samples,
            settings.sampler
        );
        if let Some(out) = &a.output {
            eprintln!("  wrote     {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Clone, Copy, PartialEq)]
pub(super) enum ImageKind {
    Exr,
    Png,
}

pub(super) fn image_kind(p: &Path) -> Option<ImageKind> {
    match p.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "exr" => Some(ImageKind::Exr),
        "png" => Some(ImageKind::Png),
        _ => None,
    }
}

pub(super) fn encode_image(img: &integrator::Image, out: &Path) -> anyhow::Result<Vec<u8>> {
    let (w, h) = (img.width as usize, img.height as usize);
    let mut bytes = std::io::Cursor::new(Vec::new());
    match image_kind(out) {
        Some(ImageKind::Png) => {
            let px: Vec<u8> = img
                .pixels
                .iter()
                .flat_map(|p| ivga::render::color::linear_to_srgb8(*p))
                .collect();
            let buf = image::RgbImage::from_raw(img.width, img.height, px)
                .context("image buffer size")?;
            buf.write_to(&mut bytes, image::ImageFormat::Png)
                .context("encoding the PNG")?;
        }
        Some(ImageKind::Exr) => {
            use exr::prelude::*;
            let pixels = &img.pixels;
            let layer = Layer::new(
                (w, h),
                LayerAttributes::named("radiance"),
                Encoding::FAST_LOSSLESS,
                SpecificChannels::rgb(|p: Vec2<usize>| {
                    let [r, g, b] = pixels[p.1 * w + p.0];
                    (r, g, b)
                }),
            );
            Image::from_layer(layer)
                .write()
                .to_buffered(&mut bytes)
                .context("encoding the EXR")?;
        }
        None => bail!(
            "{}: expected an image name ending in .exr or .png",
            out.display()
        ),
    }
    Ok(bytes.into_inner())
}

fn points_csv(rows: &[super::points::Row], est: &[ivga::light::Estimate]) -> Vec<u8> {
    let named = rows.iter().any(|r| r.object.is_some());
    let mut s = String::new();
    if named {
        s.push_str("object,");
    }
    s.push_str("x,y,z,nx,ny,nz,E_r,E_g,E_b,se_r,se_g,se_b\n");
    for (r, e) in rows.iter().zip(est) {
        s.push_str(&r.columns(named));
        for x in e.mean.iter().chain(&e.stderr) {
            s.push_str(&format!(",{x:.9e}"));
        }
        s.push('\n');
    }
    s.into_bytes()
}
