//! `ivga light SCENE.toml -o OUT`: precomputes every object's irradiance
//! grid on the scene as given (the simplified meshes with their normal
//! maps) and writes the lit folder `OUT` (the scene and one asset per
//! object, see `ivga::light::lit`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;

use ivga::light::precompute::{self, GridParams, GridReport, NoGrid};
use ivga::light::{lit, Scene, World};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scene file (TOML; see docs/scene.md).
    pub scene: PathBuf,
    /// The lit folder to write (the scene and one asset per object).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Paths per grid vertex (with --target-error: the most a vertex takes).
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
    pub samples: u32,
    /// Stop each vertex once its relative standard error is this small
    /// (e.g. 0.02), checked every 64 paths.
    #[arg(long, value_parser = positive_fraction)]
    pub target_error: Option<f64>,
    /// The most memory one grid may take, MiB (217 bytes a vertex).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..))]
    pub grid_budget: u64,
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
}

fn positive_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x > 0.0 && x < 1.0 => Ok(x),
        _ => Err(format!(
            "expected a relative error between 0 and 1, found {s:?}"
        )),
    }
}

#[derive(serde::Serialize)]
struct Summary<'a> {
    scene: &'a Path,
    output: &'a Path,
    grids: Vec<GridReport>,
    without_grid: Vec<(String, NoGrid)>,
    load_s: f64,
    light_s: f64,
    write_s: f64,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let _inputs = ivga::pipeline::inputs::Session::begin([&a.scene]);
    if a.output.exists() && !a.force {
        bail!("{} exists; pass --force to replace it", a.output.display());
    }
    let scene = Scene::load(&a.scene)?;
    let dir = match a.scene.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let (Ok(out), Ok(dir)) = (std::fs::canonicalize(&a.output), std::fs::canonicalize(dir)) {
        if out == dir {
            bail!(
                "{}: is the scene's own folder; refusing to replace it",
                a.output.display()
            );
        }
    }
    let render = a.trace.apply(scene.render);
    let params = GridParams {
        samples: a.samples,
        target_error: a.target_error,
        budget_bytes: a.grid_budget << 20,
        render,
        dilate: !a.no_dilate,
    };
    let t = Instant::now();
    let world = World::load(&scene)?;
    let load_s = t.elapsed().as_secs_f64();
    // Every grid is planned (and refused beyond the budget) before any
    // is computed.
    let plans = precompute::plan(&world, &scene, &params)?;
    let quiet = g.quiet || g.json;
    let t = Instant::now();
    let mut grids = vec![None; scene.objects.len()];
    let mut reports = Vec::new();
    let mut without = Vec::new();
    for (i, p) in plans.iter().enumerate() {
        match p {
            Err(why) => without.push((scene.objects[i].name.clone(), why.clone())),
            Ok(plan) => {
                let bar = super::progress::count_bar(
                    plan.frame.vertex_count() as u64,
                    quiet,
                    &format!("grid {}", scene.objects[i].name),
                    "vertices",
                );
                let (grid, report) =
                    precompute::compute(&world, &scene, plan, &params, i as u32, &|k| bar.inc(k))?;
                bar.finish_and_clear();
                if precompute::is_dark(&grid) {
                    without.push((scene.objects[i].name.clone(), NoGrid::Dark));
                } else {
                    grids[i] = Some(grid);
                    reports.push(report);
                }
            }
        }
    }
    let light_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let record = serde_json::json!({
        "scene": a.scene.display().to_string(),
        "samples": params.samples,
        "target_error": params.target_error,
        "max_bounces": render.max_bounces,
        "seed": render.seed,
        "sampler": render.sampler,
        "dilate": params.dilate,
    });
    lit::write(&a.output, &scene, &world, &grids, record, a.force)?;
    let write_s = t.elapsed().as_secs_f64();
    let summary = Summary {
        scene: &a.scene,
        output: &a.output,
        grids: reports,
        without_grid: without,
        load_s,
        light_s,
        write_s,
    };
    if g.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !g.quiet {
        println!("light {} -> {}", a.scene.display(), a.output.display());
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
        println!("  time        load {load_s:.2} s, grids {light_s:.2} s, write {write_s:.2} s");
    }
    Ok(ExitCode::SUCCESS)
}
