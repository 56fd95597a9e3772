//! `ivga light SCENE.toml -o OUT`: parses the arguments, calls
//! [`ivga::light::lit::light_scene`] (every object's irradiance grid
//! precomputed on the scene as given and the lit folder `OUT` written: the
//! scene and one asset per object) with the one progress display (a stage
//! per grid: [`super::progress::Grids`]), and prints its report. The assets
//! of `scan = ...` objects are built first, or reused when up to date
//! ([`ivga::light::assets`]), each build with its own stages.

use std::path::PathBuf;
use std::process::ExitCode;

use ivga::light::assets::BuildProgress;
use ivga::light::lit::{self, LightOptions, ScanAssets};
use ivga::light::precompute::NoGrid;
use ivga::pipeline::pass::Inputs;
use ivga::pipeline::Progress;

use super::progress::{Grids, Mode, Plan, Stages};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scene file (TOML; see docs/scene.md).
    pub scene: PathBuf,
    /// The lit folder to write (the scene and one asset per object).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Paths per grid vertex (with --target-error: the most a vertex
    /// takes). Default: the preset's (1024 for `default`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub samples: Option<u32>,
    /// Stop each vertex once its relative standard error is this small
    /// (e.g. 0.02), checked every 64 paths.
    #[arg(long, value_parser = positive_fraction)]
    pub target_error: Option<f64>,
    /// The most memory one grid may take, MiB (217 bytes a vertex).
    /// Default: the preset's (256 for `default`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub grid_budget: Option<u64>,
    /// Paths and grid memory as `ivga build --preset` implies them:
    /// draft (256 paths, 64 MiB), default (1024, 256) or high (4096,
    /// 1024); --samples and --grid-budget override.
    #[arg(long, value_enum, default_value = "default")]
    pub preset: super::build::PresetArg,
    #[command(flatten)]
    pub trace: super::reference::TraceArgs,
    /// Keep what invalid vertices' samples gave instead of filling them
    /// from their valid neighbours (to measure naive interpolation with
    /// `ivga query --irradiance --ignore-validity`).
    #[arg(long)]
    pub no_dilate: bool,
    /// Replace an existing output folder.
    #[arg(long)]
    pub force: bool,
    /// Then render the lit scene with the GPU renderer into this image
    /// (.png or .exr), as `ivga render OUTPUT/scene.toml -o IMG` does at its
    /// defaults (direct and indirect light, normal maps): scans in, a lit
    /// image out, one command. Checked before any work.
    #[arg(long, value_name = "IMG")]
    pub render: Option<PathBuf>,
    /// With --render: the scene's camera of this name (default: its first).
    #[arg(long, requires = "render")]
    pub camera: Option<String>,
    /// Where the assets of `scan = ...` objects are built and reused, keyed
    /// by their scans and parameters (docs/scene.md, "Objects from raw
    /// scans"). Default: OUTPUT.assets beside the lit folder.
    #[arg(long)]
    pub asset_cache: Option<PathBuf>,
}

/// Each scan object's build: a line, then its passes' bars.
struct BuildBars {
    mode: Mode,
}

impl BuildProgress for BuildBars {
    fn building(&self, object: &str, inputs: &Inputs) -> Box<dyn Progress + '_> {
        if self.mode != Mode::Hidden {
            eprintln!("building the asset of {object} from {}", inputs.names());
        }
        // The build's passes: simplify, then the bake (a sampling pass,
        // where the resolution asks for one, is inserted as it begins).
        Box::new(Stages::new(inputs, Plan::build(false, false), self.mode))
    }
}

fn positive_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x > 0.0 && x < 1.0 => Ok(x),
        _ => Err(format!(
            "expected a relative error between 0 and 1, found {s:?}"
        )),
    }
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    if let Some(img) = &a.render {
        super::gpu_render::check_image_target(img, a.force)?;
    }
    let render = a.render.clone().map(|output| (output, a.camera.clone()));
    let cache = a
        .asset_cache
        .clone()
        .unwrap_or_else(|| ivga::light::assets::default_cache(&a.output));
    let light = a.preset.preset().knobs().light;
    let options = LightOptions {
        scene: a.scene,
        output: a.output,
        samples: a.samples.unwrap_or(light.samples),
        target_error: a.target_error,
        budget_bytes: a.grid_budget.unwrap_or(light.grid_budget_mib) << 20,
        trace: a.trace.overrides(),
        dilate: !a.no_dilate,
        force: a.force,
    };
    let mode = Mode::detect(g.quiet, g.json);
    let bars = Grids::new(mode);
    let builds = BuildBars { mode };
    let scan_assets = ScanAssets {
        cache: &cache,
        progress: &builds,
        preset: a.preset.preset(),
    };
    let summary = lit::light_scene_with(&options, &bars, Some(scan_assets))?;
    if !g.json && !g.quiet {
        print_summary(&summary);
    }
    let rendered = match render {
        Some((output, camera)) => Some(super::gpu_render::render(
            super::gpu_render::Args {
                input: lit::scene_path(&summary.output),
                camera,
                look_from: None,
                look_at: None,
                fov: None,
                output,
                width: None,
                height: None,
                light: super::gpu_render::Light::Both,
                no_normal_maps: false,
                gpu_budget: ivga::render::gpu::render::DEFAULT_GPU_BUDGET >> 20,
                reconstruction: Default::default(),
                area_shadow_samples: ivga::render::gpu::shadow::DEFAULT_AREA_SAMPLES,
                supersample: ivga::render::gpu::render::DEFAULT_SUPERSAMPLE,
                force: a.force,
            },
            g,
        )?),
        None => None,
    };
    if g.json {
        let mut json = serde_json::to_value(&summary)?;
        if let (Some(r), Some(m)) = (rendered, json.as_object_mut()) {
            m.insert("render".into(), r);
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(summary: &lit::LightReport) {
    println!(
        "light {} -> {}",
        summary.scene.display(),
        summary.output.display()
    );
    for b in &summary.scan_assets {
        if b.built {
            println!(
                "  {:<12} asset built {}{} in {:.2} s",
                b.object,
                b.asset.display(),
                if b.resumed { " (resumed)" } else { "" },
                b.build_s
            );
        } else {
            println!(
                "  {:<12} asset up to date {} (reused)",
                b.object,
                b.asset.display()
            );
        }
    }
    for r in &summary.grids {
        println!(
                "  {:<12} {} grid {} x {} x {}: {} vertices, {} computed, {} skipped (far from the surface), \
                 {} invalid (inside), {} filled; error median {:.2}%, p95 {:.2}%, max {:.2}%; \
                 compact form p95 {:.2}%; {:.2} s",
                r.object,
                r.kind,
                r.dims[0],
                r.dims[1],
                r.dims[2],
                r.vertices,
                r.computed,
                r.skipped,
                r.invalid,
                r.filled,
                100.0 * r.error_median,
                100.0 * r.error_p95,
                100.0 * r.error_max,
                100.0 * r.compact_error[1],
                r.seconds
            );
    }
    for (name, why) in &summary.without_grid {
        let why = match why {
            NoGrid::Disabled => "grid kind none",
            NoGrid::Black => "albedo 0: nothing to reflect",
            NoGrid::Unlit => "the scene has no light",
            NoGrid::Dark => "no light reaches it indirectly",
        };
        println!("  {name:<12} no grid ({why})");
    }
    println!(
        "  time        load {:.2} s, grids {:.2} s, write {:.2} s",
        summary.load_s, summary.light_s, summary.write_s
    );
}
