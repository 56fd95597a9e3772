//! `ivga build IN... -o OUT.ivga (--cell SIZE | --triangles N)
//! [--tile-res R | --texel-size S]`: simplification then the normal-map
//! bake ([`ivga::bake::build`]), written as one asset (metadata, mesh with
//! tile addresses, tile pages), with both reports; `--measure` adds a pass
//! that measures the baked normals against the points' own.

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
use ivga::pipeline::mmap::peak_rss_bytes;
use ivga::scan::{Batch, OpenOptions};
use ivga::simplify::build::{self, Pass, Resolution};

use super::simplify::{print_report, Bars, Report as SimplifyPrint};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
#[group(id = "bake_args")]
pub struct Args {
    #[command(flatten)]
    pub simplify: super::simplify::Args,
    /// Every tile R x R texels.
    #[arg(long, conflicts_with = "texel_size", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub tile_res: Option<u16>,
    /// Per triangle, the tile resolution that gives texels of this size
    /// (scan units) along the triangle's legs. Default: half the scan's
    /// mean point spacing over the mesh (`0.5 sqrt(area / points)`), made
    /// coarser if needed to fit --memory-budget.
    #[arg(long)]
    pub texel_size: Option<f64>,
    /// Bytes the tiles may take while baking (16 per texel); suffixes K, M, G.
    #[arg(long, default_value = "2G", value_parser = parse_bytes)]
    pub memory_budget: u64,
    /// Points farther than this from the mesh, in cells, are not splatted.
    #[arg(long, default_value_t = 1.0)]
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
    #[serde(flatten)]
    simplify: &'a SimplifyPrint<'a>,
    bake: &'a BakeReport,
    accuracy: Option<&'a AngleReport>,
    measure_s: Option<f64>,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let start = Instant::now();
    let s = &a.simplify;
    if !s.force && s.output.exists() {
        anyhow::bail!(
            "{} exists; pass --force to overwrite it",
            s.output.display()
        );
    }
    let resolution = match (s.cell, s.triangles) {
        (Some(h), _) => Resolution::Cell(h),
        (None, Some(n)) => Resolution::Triangles(n),
        (None, None) => anyhow::bail!("give --cell SIZE or --triangles N"),
    };
    let inputs = build::Inputs {
        paths: s.inputs.clone(),
        options: OpenOptions {
            columns: s.columns.clone(),
        },
    };
    let mut sparams = build::Params::new(resolution);
    sparams.pipeline = s.tuning.config();
    sparams.units = s.units.clone();
    let tiles = match (a.tile_res, a.texel_size) {
        (_, Some(t)) => TileResolution::TexelSize(t),
        (Some(r), None) => TileResolution::Fixed(r),
        (None, None) => TileResolution::Auto(0),
    };
    let mut bparams = bake::Params::new(tiles);
    bparams.pipeline = s.tuning.config();
    bparams.memory_budget = a.memory_budget;
    bparams.max_distance_cells = a.max_distance;
    bparams.stitch = !a.no_stitch;
    if a.heights {
        bparams.channel = Some(Channel::Height);
    }
    if !(a.max_distance > 0.0 && a.max_distance.is_finite()) {
        anyhow::bail!(
            "--max-distance {}: expected a positive number of cells",
            a.max_distance
        );
    }

    let bars = Bars {
        member_bytes: build::member_bytes(&inputs.open()?),
        quiet: g.quiet || g.json,
        current: Mutex::new(None),
    };
    let mut result = build::simplify_scan(&inputs, &sparams, &bars)?;
    if let TileResolution::Auto(_) = bparams.resolution {
        let c = &result.report.clustering;
        let points = if c.points_with_normals > 0 {
            c.points_with_normals
        } else {
            c.points
        };
        bparams.resolution = TileResolution::Auto(points);
    }
    let baked = bake::bake(&inputs, &result.mesh, &bparams, &bars)?;
    let asset_mesh = baked.asset_mesh();

    let (accuracy, measure_s) = if a.measure {
        let t = Instant::now();
        let r = measure(&inputs, &bparams, &baked, &asset_mesh, &bars)?;
        (Some(r), Some(t.elapsed().as_secs_f64()))
    } else {
        (None, None)
    };

    if let Some(p) = result.metadata.params.as_object_mut() {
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
                "report": serde_json::to_value(&baked.report)?,
                "accuracy": serde_json::to_value(&accuracy)?,
            }),
        );
    }

    let t = Instant::now();
    let mut w = format::AssetWriter::create(
        &s.output,
        WriteOptions {
            overwrite: s.force,
            ..WriteOptions::default()
        },
    )?;
    w.write_metadata(&result.metadata)?;
    w.write_mesh(&asset_mesh)?;
    for p in &baked.pages {
        w.write_tile_page(p)?;
    }
    w.finish()?;
    let write_s = t.elapsed().as_secs_f64();

    let asset_bytes = std::fs::metadata(&s.output).map(|m| m.len()).unwrap_or(0);
    let simplify = SimplifyPrint {
        output: &s.output,
        asset_bytes,
        write_s,
        total_s: start.elapsed().as_secs_f64(),
        peak_rss_bytes: peak_rss_bytes(),
        threads: rayon::current_num_threads(),
        build: &result.report,
    };
    let report = Report {
        simplify: &simplify,
        bake: &baked.report,
        accuracy: accuracy.as_ref(),
        measure_s,
    };
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        print_report(&simplify);
        print_bake(&baked.report, accuracy.as_ref(), measure_s);
    }
    Ok(ExitCode::SUCCESS)
}

/// The measuring pass over the inputs, against the baked asset.
fn measure(
    inputs: &build::Inputs,
    params: &bake::Params,
    baked: &Baked,
    mesh: &format::Mesh,
    progress: &dyn build::Progress,
) -> anyhow::Result<AngleReport> {
    let locator = bake::locator_for(
        mesh,
        &baked.pages,
        baked.mesh.cell,
        params.max_distance_cells,
    )?;
    let mut meter = AccuracyMeter::new(mesh, baked.mesh.origin, &baked.pages, &locator);
    let sources = inputs.open()?;
    build::stream(&sources, &params.pipeline, Pass::Measure, progress, |b| {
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
        "  time        layout {:.3} s, locator {:.3} s ({:.1} MiB, {:.1} per cell), pass {:.3} s ({:.2} Mpoints/s), fill {:.3} s",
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
