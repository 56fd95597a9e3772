//! `ivga simplify IN... -o OUT.ivga (--cell SIZE | --triangles N)`: parses
//! the arguments, calls [`ivga::pipeline::asset::simplify`] (the streamed
//! simplification written as an asset holding the metadata and the
//! low-resolution mesh) with a progress bar per pass, and prints its report:
//! the mesh's quality, the time of each phase and the peak memory.

use std::path::PathBuf;
use std::process::ExitCode;

use serde::Serialize;

use ivga::pipeline::asset::{self, Output, SimplifyOptions, Written};
use ivga::pipeline::pass::Inputs;
use ivga::scan::OpenOptions;
use ivga::simplify::build::{self, Resolution, SimplifyReport};
use ivga::simplify::quality::QualitySample;

use super::inspect::PipelineArgs;
use super::progress::{Mode, Plan, Stages};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
// Not required: `ivga build` falls back on its preset, `ivga simplify`
// asks for one of them (see `resolution`).
#[command(group(clap::ArgGroup::new("resolution").args(["cell", "triangles"])))]
pub struct Args {
    /// Scans to simplify: .ply, .xyz/.pts/.txt/.csv, or a Stanford .conf
    /// set. A mesh (a PLY with faces) is simplified on its own.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The asset to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Cell size of the clustering grid, in the scan's units.
    #[arg(long, allow_negative_numbers = true, value_parser = super::positive)]
    pub cell: Option<f64>,
    /// About this many triangles (the cell size is estimated from a sample
    /// drawn evenly over the whole scan, in one extra streaming pass).
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u64).range(1..))]
    pub triangles: Option<u64>,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Column layout for text inputs, overriding detection.
    #[arg(long)]
    pub columns: Option<String>,
    /// Length unit of the scan's coordinates, recorded in the asset.
    #[arg(long, default_value = "m")]
    pub units: String,
    /// Points the quality report measures against the mesh: N, a uniform
    /// random sample of about N points (fixed seed; the report gives each
    /// figure's standard error, and the max is the sample's), or `all`.
    #[arg(long, default_value = "1048576", value_parser = parse_quality_sample)]
    pub quality_sample: QualitySample,
    #[command(flatten)]
    pub mesh: super::build::MeshArgs,
    #[command(flatten)]
    pub tuning: PipelineArgs,
}

#[derive(Serialize)]
pub(super) struct Report<'a> {
    #[serde(flatten)]
    pub written: &'a Written,
    #[serde(flatten)]
    pub build: &'a SimplifyReport,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    super::check_output_extension(&a.output, &["ivga"], "simplify")?;
    let resolution = resolution(&a)?;
    let mut params = build::Params::new(resolution);
    params.pipeline = a.tuning.config();
    params.units = a.units.clone();
    params.quality_sample = a.quality_sample;
    let options = SimplifyOptions {
        inputs: inputs(&a),
        params,
        output: Output {
            path: a.output.clone(),
            force: a.force,
            zstd_level: Some(asset::DEFAULT_ZSTD_LEVEL),
            mesh: a.mesh.choice(asset::MeshChoice::Float),
            tiles: Default::default(),
        },
    };
    let bars = Stages::new(
        &options.inputs,
        Plan::simplify(matches!(resolution, Resolution::Triangles(_))),
        Mode::detect(g.quiet, g.json),
    );
    let done = asset::simplify(&options, &bars)?;
    let report = Report {
        written: &done.written,
        build: &done.report,
    };
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

/// `--cell` or `--triangles` (clap's group allows one of them at most).
pub(super) fn resolution(a: &Args) -> anyhow::Result<Resolution> {
    match given_resolution(a) {
        Some(r) => Ok(r),
        // A usage error (exit 2), as clap's own for a missing argument.
        None => Err(super::Usage(
            "give --cell SIZE or --triangles N (or use `ivga build`, whose --preset picks them)"
                .into(),
        )
        .into()),
    }
}

/// `--cell` or `--triangles`, if either was given.
pub(super) fn given_resolution(a: &Args) -> Option<Resolution> {
    match (a.cell, a.triangles) {
        (Some(h), _) => Some(Resolution::Cell(h)),
        (None, Some(n)) => Some(Resolution::Triangles(n)),
        (None, None) => None,
    }
}

pub(super) fn inputs(a: &Args) -> Inputs {
    Inputs {
        paths: a.inputs.clone(),
        options: OpenOptions {
            columns: a.columns.clone(),
        },
    }
}

/// `all` or a positive point count.
fn parse_quality_sample(s: &str) -> Result<QualitySample, String> {
    if s.eq_ignore_ascii_case("all") {
        return Ok(QualitySample::All);
    }
    match s.parse::<u64>() {
        Ok(n) if n > 0 => Ok(QualitySample::Points(n)),
        _ => Err(format!(
            "'{s}': expected `all` or a positive number of points"
        )),
    }
}

pub(super) fn print_report(r: &Report) {
    let (b, w) = (r.build, r.written);
    let q = &b.quality;
    let t = &b.timings;
    let mib = |x: u64| x as f64 / (1u64 << 20) as f64;
    println!("{} ({} bytes)", w.output.display(), w.asset_bytes);
    println!("  input       {} ({} points)", b.input, b.clustering.points);
    super::print_rejects(&b.clustering.rejects, b.first_reject.as_deref());
    match (b.target_triangles, b.sample) {
        (Some(n), Some((s, k))) => println!(
            "  cell        {:.6} (for {n} triangles, from {s} points, {})",
            b.cell,
            if k == 1 {
                "every point".to_string()
            } else {
                format!("one point in {k}")
            }
        ),
        _ => println!("  cell        {:.6}", b.cell),
    }
    println!(
        "  cells       {} ({:.1} MiB at {} bytes/cell)",
        b.cells,
        mib(b.cells * b.bytes_per_cell as u64),
        b.bytes_per_cell
    );
    println!(
        "  mesh        {} triangles, {} vertices",
        q.triangles, q.vertices
    );
    if q.sample.sampled {
        println!(
            "  measured    a uniform sample of {} points of {} (--quality-sample all measures every point)",
            q.points, q.sample.points_total
        );
        println!(
            "  distance    mean {:.4} +- {:.4} cells ({:.6} units), sample max {:.3} cells ({:.6} units)",
            q.mean_distance_cells,
            q.mean_distance_se_cells,
            q.mean_distance_world,
            q.max_distance_cells,
            q.max_distance_world
        );
        println!(
            "  beyond 1 cell {:.4}% +- {:.4}% of points (+- one standard error)",
            100.0 * q.beyond_one_cell,
            100.0 * q.beyond_one_cell_se
        );
    } else {
        println!(
            "  distance    mean {:.4} cells ({:.6} units), max {:.3} cells ({:.6} units)",
            q.mean_distance_cells,
            q.mean_distance_world,
            q.max_distance_cells,
            q.max_distance_world
        );
        println!(
            "  beyond 1 cell {:.4}% of points",
            100.0 * q.beyond_one_cell
        );
    }
    println!(
        "  normals     {:.4}% of triangles disagree with nearby points ({} triangles without {}points)",
        100.0 * q.normal_disagreement,
        q.triangles_without_points,
        if q.sample.sampled { "sampled " } else { "" }
    );
    println!(
        "  topology    {} boundary loops ({} edges), {} non-manifold edges, {} misoriented",
        q.topology.boundary_loops,
        q.topology.boundary_edges,
        q.topology.non_manifold_edges,
        q.topology.misoriented_edges
    );
    if q.sample.sampled {
        println!(
            "  overlap     {:.4}% +- {:.4}% of points see stacked layers",
            100.0 * q.overlap_fraction,
            100.0 * q.overlap_fraction_se
        );
    } else {
        println!(
            "  overlap     {:.4}% of points see stacked layers",
            100.0 * q.overlap_fraction
        );
    }
    if let Some(s) = t.sample_s {
        println!("  sample      {s:.3} s");
    }
    println!(
        "  pass 1      {:.3} s, {:.2} Mpoints/s",
        t.pass1_s, t.pass1_mpoints_per_s
    );
    println!("  surface     {:.3} s", t.triangulation_s);
    println!("  tree        {:.3} s ({} nodes)", t.tree_s, b.tree_nodes);
    println!(
        "  pass 2      {:.3} s, {:.2} Mpoints/s",
        t.pass2_s, t.pass2_mpoints_per_s
    );
    println!("  hash        {:.3} s", t.hash_s);
    println!("  write       {:.3} s", w.write_s);
    println!("  total       {:.3} s, {} threads", w.total_s, w.threads);
    if let Some(rss) = w.peak_rss_bytes {
        println!("  peak memory {:.1} MiB resident", mib(rss));
    }
}
