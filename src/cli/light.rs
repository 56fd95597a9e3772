//! `ivga light SCENE.toml -o OUT`: parses the arguments, calls
//! [`ivga::light::lit::light_scene`] (every object's irradiance grid
//! precomputed on the scene as given and the lit folder `OUT` written: the
//! scene and one asset per object) with a progress bar per grid, and prints
//! its report.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use indicatif::ProgressBar;

use ivga::light::lit::{self, GridProgress, LightOptions};
use ivga::light::precompute::NoGrid;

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
}

fn positive_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x > 0.0 && x < 1.0 => Ok(x),
        _ => Err(format!(
            "expected a relative error between 0 and 1, found {s:?}"
        )),
    }
}

/// The progress bar of the grid being computed (none before the first).
struct Bars {
    quiet: bool,
    bar: Mutex<ProgressBar>,
}

impl GridProgress for Bars {
    fn begin(&self, object: &str, vertices: u64) {
        let bar =
            super::progress::count_bar(vertices, self.quiet, &format!("grid {object}"), "vertices");
        *self.bar.lock().unwrap_or_else(|e| e.into_inner()) = bar;
    }
    fn advance(&self, vertices: u64) {
        self.bar
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .inc(vertices);
    }
    fn end(&self) {
        self.bar
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .finish_and_clear();
    }
}

pub fn run(a: Args, g: &Global) -> CmdResult {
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
    let bars = Bars {
        quiet: g.quiet || g.json,
        bar: Mutex::new(ProgressBar::hidden()),
    };
    let summary = lit::light_scene(&options, &bars)?;
    if g.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !g.quiet {
        println!(
            "light {} -> {}",
            summary.scene.display(),
            summary.output.display()
        );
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
    Ok(ExitCode::SUCCESS)
}
