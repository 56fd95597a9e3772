//! `ivga build IN... -o OUT.ivga (--cell SIZE | --triangles N)
//! [--tile-res R | --texel-size S]`: simplification then the normal-map
//! bake ([`ivga::bake::build`]), written as one asset (metadata, mesh with
//! tile addresses, tile pages), with both reports; `--measure` adds a pass
//! that measures the baked normals against the points' own.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;
use serde_json::json;

use ivga::bake::accuracy::{AccuracyMeter, AngleReport};
use ivga::bake::build::{self as bake, BakeReport, Baked};
use ivga::bake::layout::Resolution as TileResolution;
use ivga::bake::tiles::Channel;
use ivga::format::{self, WriteOptions};
use ivga::pipeline::memory::peak_rss_bytes;
use ivga::pipeline::pass::{member_bytes, stream, Inputs, Pass};
use ivga::pipeline::Progress;
use ivga::scan::{Batch, OpenOptions};
use ivga::simplify::build::{self, Resolution};

use super::inspect::PipelineArgs;
use super::progress::Bars;
use super::simplify::{print_report, Report as SimplifyPrint};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
#[group(id = "build_args")]
pub struct Args {
    #[command(flatten)]
    pub simplify: super::simplify::Args,
    #[command(flatten)]
    pub bake: BakeArgs,
}

/// `ivga bake ASSET --scan S... -o OUT`: the tiles of an asset that
/// `ivga simplify` wrote, from the scans it was made of.
#[derive(clap::Args, Debug)]
#[group(id = "rebake_args")]
pub struct RebakeArgs {
    /// The asset whose mesh to bake (its metadata gives the cell size).
    pub asset: PathBuf,
    /// The scans to splat (normally those the mesh was made from).
    #[arg(long = "scan", required = true)]
    pub scans: Vec<PathBuf>,
    /// The asset to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Column layout for text inputs, overriding detection.
    #[arg(long)]
    pub columns: Option<String>,
    #[command(flatten)]
    pub tuning: PipelineArgs,
    #[command(flatten)]
    pub bake: BakeArgs,
}

/// The bake's own settings, shared by `build` and `bake`.
#[derive(clap::Args, Debug)]
#[group(id = "bake_args")]
pub struct BakeArgs {
    /// Every tile R x R texels.
    #[arg(long, conflicts_with = "texel_size", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub tile_res: Option<u16>,
    /// Per triangle, the tile resolution that gives texels of this size
    /// (scan units) along the triangle's legs. Default: 0.7 of the scan's
    /// mean point spacing over the mesh (`0.7 sqrt(area / points)`), made
    /// coarser if needed to fit --memory-budget.
    #[arg(long, allow_negative_numbers = true, value_parser = super::positive)]
    pub texel_size: Option<f64>,
    /// Bytes the tiles may take while baking (20 per texel); suffixes K, M, G.
    #[arg(long, default_value = "2G", value_parser = parse_bytes)]
    pub memory_budget: u64,
    /// Points farther than this from the mesh, in cells (at most 4), are not
    /// splatted.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = super::reach_cells)]
    pub max_distance: f64,
    /// Splat heights instead of normals even when the scan has normals.
    #[arg(long)]
    pub heights: bool,
    /// Do not average the texels along shared edges with the neighbouring
    /// tile (seams then differ by about a texel's worth of detail).
    #[arg(long)]
    pub no_stitch: bool,
    /// Measure the baked normals against the points' normals (one more pass).
    #[arg(long)]
    pub measure: bool,
    /// zstd level of the asset's chunks (1..=22; 0 stores them raw).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(0..=22))]
    pub zstd_level: i32,
}

/// Parses `123`, `64K`, `512M`, `2G` (powers of 1024).
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let s = s.trim();
    let (num, mult) = match s.char_indices().last() {
        Some((i, 'K' | 'k')) => (&s[..i], 1u64 << 10),
        Some((i, 'M' | 'm')) => (&s[..i], 1 << 20),
        Some((i, 'G' | 'g')) => (&s[..i], 1 << 30),
        _ => (s, 1),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}': expected a byte count such as 512M or 2G"))?;
    if !(v >= 0.0 && v.is_finite()) {
        return Err(format!("'{s}': expected a non-negative byte count"));
    }
    Ok((v * mult as f64) as u64)
}

#[derive(Serialize)]
struct Report<'a> {
    /// The simplification (`build` only).
    simplify: Option<&'a ivga::simplify::build::SimplifyReport>,
    threads: usize,
    output: &'a Path,
    asset_bytes: u64,
    write_s: f64,
    total_s: f64,
    peak_rss_bytes: Option<u64>,
    bake: &'a BakeReport,
    accuracy: Option<&'a AngleReport>,
    measure_s: Option<f64>,
    /// What the text report prints as warnings, so that `--json` carries
    /// them too.
    warnings: Vec<String>,
}

/// The bake's warnings, for the text report and the JSON one alike.
fn bake_warnings(b: &BakeReport) -> Vec<String> {
    let s = &b.splat;
    let pct = |a: u64, b: u64| 100.0 * a as f64 / b.max(1) as f64;
    let mut w = Vec::new();
    // Real scans put more than 99% of their points within one cell of
    // their mesh (docs/bake.md): a tenth beyond it is a scan that does
    // not match the mesh, or a reach too short.
    let missed = s.too_far + s.facing_away;
    if missed * 10 > s.points {
        w.push(format!(
            "{:.1}% of the points were not splatted (too far from the mesh, or \
             facing away from it): is the mesh made from these scans, in the same units? \
             (--max-distance widens the reach)",
            pct(missed, s.points)
        ));
    }
    w
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let start = Instant::now();
    let s = &a.simplify;
    super::check_output_extension(&s.output, &["ivga"], "build")?;
    // The inputs, noted before anything is read: none may be the output
    // (even with --force), and none may change before the output is
    // published (see ivga::pipeline::inputs).
    let _inputs = ivga::pipeline::inputs::Session::begin(&s.inputs);
    // Before the passes: a path that cannot be written fails now, not
    // after them.
    format::AssetWriter::check_target(&s.output, s.force)?;
    let resolution = match (s.cell, s.triangles) {
        (Some(h), _) => Resolution::Cell(h),
        (None, Some(n)) => Resolution::Triangles(n),
        (None, None) => anyhow::bail!("give --cell SIZE or --triangles N"),
    };
    let inputs = Inputs {
        paths: s.inputs.clone(),
        options: OpenOptions {
            columns: s.columns.clone(),
        },
    };
    let mut sparams = build::Params::new(resolution);
    sparams.pipeline = s.tuning.config();
    sparams.units = s.units.clone();
    let mut bparams = bake_params(&a.bake, &s.tuning)?;

    let bars = Bars {
        member_bytes: member_bytes(&inputs.open()?),
        quiet: g.quiet || g.json,
        current: Mutex::new(None),
    };
    let result = build::simplify_scan(&inputs, &sparams, &bars)?;
    let c = &result.report.clustering;
    let points = if c.points_with_normals > 0 {
        c.points_with_normals
    } else {
        c.points
    };
    let out = Output {
        path: &s.output,
        force: s.force,
    };
    bake_and_write(
        &inputs,
        &result.mesh,
        result.metadata.clone(),
        Some(&result.report),
        points,
        &mut bparams,
        &a.bake,
        out,
        start,
        &bars,
        g,
    )
}

/// `ivga bake`: re-bakes the mesh of an asset.
pub fn rebake(a: RebakeArgs, g: &Global) -> CmdResult {
    let start = Instant::now();
    super::check_output_extension(&a.output, &["ivga"], "bake")?;
    // The inputs, noted before anything is read: none may be the output
    // (even with --force), and none may change before the output is
    // published (see ivga::pipeline::inputs).
    let _inputs =
        ivga::pipeline::inputs::Session::begin(std::iter::once(&a.asset).chain(a.scans.iter()));
    // Before the passes: a path that cannot be written fails now, not
    // after them.
    format::AssetWriter::check_target(&a.output, a.force)?;
    let asset = format::open_file(&a.asset)?;
    if !asset.has_mesh() {
        anyhow::bail!("{}: the asset holds no mesh to bake", a.asset.display());
    }
    let metadata = asset.metadata()?;
    let m = asset.mesh()?;
    let simplify = &metadata.params["simplify"];
    let cell = simplify["report"]["cell"].as_f64().ok_or_else(|| {
        anyhow::anyhow!(
            "{}: its metadata has no params.simplify.report.cell (the clustering cell size), \
             which the bake's reach is measured in; was it written by `ivga simplify`?",
            a.asset.display()
        )
    })?;
    let points = match (a.bake.tile_res, a.bake.texel_size) {
        (None, None) => simplify["report"]["clustering"]["points"]
            .as_u64()
            .filter(|&n| n > 0)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: its metadata has no params.simplify.report.clustering.points, which \
                     the default texel size is derived from; give --tile-res or --texel-size",
                    a.asset.display()
                )
            })?,
        _ => 0,
    };
    let mesh = ivga::simplify::Mesh::from_asset(m, metadata.origin, cell);
    let inputs = Inputs {
        paths: a.scans.clone(),
        options: OpenOptions {
            columns: a.columns.clone(),
        },
    };
    let mut bparams = bake_params(&a.bake, &a.tuning)?;
    let bars = Bars {
        member_bytes: member_bytes(&inputs.open()?),
        quiet: g.quiet || g.json,
        current: Mutex::new(None),
    };
    let out = Output {
        path: &a.output,
        force: a.force,
    };
    bake_and_write(
        &inputs,
        &mesh,
        metadata,
        None,
        points,
        &mut bparams,
        &a.bake,
        out,
        start,
        &bars,
        g,
    )
}

/// Where the asset goes.
#[derive(Clone, Copy)]
struct Output<'a> {
    path: &'a Path,
    force: bool,
}

fn bake_params(a: &BakeArgs, tuning: &PipelineArgs) -> anyhow::Result<bake::Params> {
    let tiles = match (a.tile_res, a.texel_size) {
        (_, Some(t)) => TileResolution::TexelSize(t),
        (Some(r), None) => TileResolution::Fixed(r),
        (None, None) => TileResolution::Auto(0),
    };
    // The locator lists each triangle in every cell within the reach: its
    // memory grows with the cube of the reach in cells.
    if !(a.max_distance > 0.0 && a.max_distance <= 4.0) {
        anyhow::bail!(
            "--max-distance {}: expected a number of cells above 0 and at most 4",
            a.max_distance
        );
    }
    let mut p = bake::Params::new(tiles);
    p.pipeline = tuning.over(p.pipeline);
    p.memory_budget = a.memory_budget;
    p.max_distance_cells = a.max_distance;
    p.stitch = !a.no_stitch;
    if a.heights {
        p.channel = Some(Channel::Height);
    }
    Ok(p)
}

/// Bakes `mesh`, measures if asked, writes the asset, reports.
#[allow(clippy::too_many_arguments)]
fn bake_and_write(
    inputs: &Inputs,
    mesh: &ivga::simplify::Mesh,
    mut metadata: format::Metadata,
    simplify_report: Option<&ivga::simplify::build::SimplifyReport>,
    points: u64,
    bparams: &mut bake::Params,
    a: &BakeArgs,
    out: Output,
    start: Instant,
    bars: &Bars,
    g: &Global,
) -> CmdResult {
    if let TileResolution::Auto(_) = bparams.resolution {
        bparams.resolution = TileResolution::Auto(points);
    }
    let baked = bake::bake(inputs, mesh, bparams, bars)?;
    let asset_mesh = baked.asset_mesh();

    let (accuracy, measure_s) = if a.measure {
        let t = Instant::now();
        let r = measure(inputs, bparams, &baked, &asset_mesh, bars)?;
        (Some(r), Some(t.elapsed().as_secs_f64()))
    } else {
        (None, None)
    };

    // `bounds` holds everything the asset holds (spec section 7.1): an
    // asset of an older ivga re-baked here gets bounds that hold its mesh.
    metadata
        .bounds
        .include(metadata.origin, &asset_mesh.positions);
    if !metadata.params.is_object() {
        metadata.params = json!({});
    }
    // Timings are printed, not stored: the same scan and parameters then
    // give the same asset, byte for byte.
    let mut report = serde_json::to_value(&baked.report)?;
    if let Some(r) = report.as_object_mut() {
        r.remove("timings");
    }
    if let Some(p) = metadata.params.as_object_mut() {
        p.insert(
            "bake".into(),
            json!({
                "tiles": match bparams.resolution {
                    TileResolution::Fixed(r) => json!({ "tile_res": r }),
                    TileResolution::TexelSize(t) => json!({ "texel_size": t }),
                    TileResolution::Auto(points) => json!({
                        "texel_size": "auto",
                        "points": points,
                        "resolved": baked.report.texel_size,
                    }),
                },
                "memory_budget": bparams.memory_budget,
                "max_distance_cells": bparams.max_distance_cells,
                "locator_cell": baked.mesh.cell,
                "max_distance": bparams.max_distance_cells * baked.mesh.cell,
                "page_texels": bparams.page_texels,
                "stitch": bparams.stitch,
                "report": report,
                "accuracy": serde_json::to_value(&accuracy)?,
            }),
        );
    }

    let t = Instant::now();
    let mut w = format::AssetWriter::create(
        out.path,
        WriteOptions {
            overwrite: out.force,
            zstd_level: (a.zstd_level > 0).then_some(a.zstd_level),
        },
    )?;
    w.write_metadata(&metadata)?;
    w.write_mesh(&asset_mesh)?;
    for p in &baked.pages {
        w.write_tile_page(p)?;
    }
    w.finish()?;
    let write_s = t.elapsed().as_secs_f64();

    let asset_bytes = std::fs::metadata(out.path).map(|m| m.len()).unwrap_or(0);
    let total_s = start.elapsed().as_secs_f64();
    let simplify = simplify_report.map(|r| SimplifyPrint {
        output: out.path,
        asset_bytes,
        write_s,
        total_s,
        peak_rss_bytes: peak_rss_bytes(),
        threads: rayon::current_num_threads(),
        build: r,
    });
    let report = Report {
        simplify: simplify_report,
        threads: rayon::current_num_threads(),
        output: out.path,
        asset_bytes,
        write_s,
        total_s,
        peak_rss_bytes: peak_rss_bytes(),
        bake: &baked.report,
        accuracy: accuracy.as_ref(),
        measure_s,
        warnings: bake_warnings(&baked.report),
    };
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        match &simplify {
            Some(s) => print_report(s),
            None => println!("{} ({asset_bytes} bytes)", out.path.display()),
        }
        print_bake(&baked.report, accuracy.as_ref(), measure_s);
        if simplify.is_none() {
            println!("  write       {write_s:.3} s, total {total_s:.3} s");
            if let Some(rss) = peak_rss_bytes() {
                println!(
                    "  peak memory {:.1} MiB resident",
                    rss as f64 / (1u64 << 20) as f64
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The measuring pass over the inputs, against the baked asset.
fn measure(
    inputs: &Inputs,
    params: &bake::Params,
    baked: &Baked,
    mesh: &format::Mesh,
    progress: &dyn Progress,
) -> anyhow::Result<AngleReport> {
    let locator = bake::locator_for(
        mesh,
        &baked.pages,
        baked.mesh.cell,
        params.max_distance_cells,
    )?;
    let mut meter = AccuracyMeter::new(mesh, baked.mesh.origin, &baked.pages, &locator);
    let sources = inputs.open()?;
    stream(&sources, &params.pipeline, Pass::Measure, progress, |b| {
        if let Batch::Points(p) = b {
            meter.add(&p);
        }
        Ok(())
    })?;
    Ok(meter.finish())
}

fn print_bake(b: &BakeReport, acc: Option<&AngleReport>, measure_s: Option<f64>) {
    let mib = |x: u64| x as f64 / (1u64 << 20) as f64;
    let pct = |a: u64, b: u64| 100.0 * a as f64 / b.max(1) as f64;
    let t = &b.timings;
    println!("bake");
    if let Some(t) = b.texel_size {
        println!("  texel size  {t:.6}");
    }
    println!(
        "  tiles       {} in {} pages, R {}..{}, {} texels ({:.1} MiB while baking)",
        b.tiles,
        b.pages,
        b.res_min,
        b.res_max,
        b.texels,
        mib(b.tile_bytes)
    );
    let s = &b.splat;
    println!(
        "  points      {} splatted of {} ({:.3}% too far, {:.3}% facing away, {:.3}% without normal), {} seam splats",
        s.splatted,
        s.points,
        pct(s.too_far, s.points),
        pct(s.facing_away, s.points),
        pct(s.without_normal, s.points),
        s.seam_splats
    );
    super::print_rejects(&b.rejects, b.first_reject.as_deref());
    for w in bake_warnings(b) {
        println!("  warning     {w}");
    }
    println!(
        "  fill        {:.1}% of triangle texels hit, {} empty tiles (vertex normals)",
        pct(b.fill.texels_hit, b.fill.texels_triangle),
        b.fill.empty_tiles
    );
    println!(
        "  seams       {} edges: mean {:.2} deg, p95 {:.2} deg between the two tiles \
         (one texel inside a tile: mean {:.2}, p95 {:.2})",
        b.seams.edges,
        b.seams.mean_deg,
        b.seams.p95_deg,
        b.seams.baseline_mean_deg,
        b.seams.baseline_p95_deg
    );
    println!(
        "  time        layout {:.3} s, locator and tiles {:.3} s ({:.1} MiB, {:.1} per cell), pass {:.3} s ({:.2} Mpoints/s), fill {:.3} s",
        t.layout_s,
        t.locator_s,
        mib(b.locator_bytes),
        b.locator_mean_list,
        t.pass2_s,
        t.pass2_mpoints_per_s,
        t.fill_s
    );
    if let Some(a) = acc {
        let row = |name: &str, s: &ivga::bake::accuracy::AngleStats| {
            if s.points == 0 {
                // Statistics of nothing are not 180 degrees.
                println!("  {name:<11} not measured: no point has a normal to compare with");
                return;
            }
            println!(
                "  {name:<11} median {:.3} deg, p95 {:.3} deg, mean {:.3} deg ({} points)",
                s.median_deg, s.p95_deg, s.mean_deg, s.points
            )
        };
        println!("accuracy (angle to the points' normals)");
        row("baked", &a.baked);
        row("vertex", &a.vertex_normals);
        row("flat", &a.flat);
        if let Some(m) = measure_s {
            println!("  time        {m:.3} s");
        }
    }
}
