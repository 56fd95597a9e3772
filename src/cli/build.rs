//! `ivga build IN... -o OUT.ivga [--preset draft|default|high] [--cell SIZE
//! | --triangles N] [--tile-res R | --texel-size S] [--mesh-codec C]` and
//! `ivga bake ASSET --scan S... -o OUT`: parse the arguments (the preset,
//! `default` unless given, fills every knob not given on its own), call [`ivga::pipeline::asset::build`] or
//! [`ivga::pipeline::asset::rebake`] (simplification then the normal-map
//! bake, or the bake alone, written as one asset: metadata, mesh with tile
//! addresses, tile pages) with a progress bar per pass, and print both
//! reports; `--measure` adds a pass that measures the baked normals
//! against the points' own.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use ivga::bake::accuracy::AngleReport;
use ivga::bake::build::{self as bake, BakeReport};
use ivga::bake::layout::Resolution as TileResolution;
use ivga::bake::tiles::Channel;
use ivga::format::tiles::codec::TexelCodec;
use ivga::pipeline::asset::{self, BakeOptions, BakeOutcome, BuildOptions, Output, RebakeOptions};
use ivga::pipeline::preset::{self, Preset};
use ivga::scan::OpenOptions;
use ivga::simplify::build::{self, SimplifyReport};

use super::inspect::PipelineArgs;
use super::progress::{Mode, Plan, Stages};
use super::simplify::{print_report, Report as SimplifyPrint};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
#[group(id = "build_args")]
pub struct Args {
    #[command(flatten)]
    pub simplify: super::simplify::Args,
    #[command(flatten)]
    pub bake: BakeArgs,
    /// Start over instead of resuming from the checkpoint an interrupted
    /// run of the same build left in OUT.ivga.partial/ (which is removed).
    #[arg(long)]
    pub no_resume: bool,
    /// The knobs not given on their own: draft (quick look), default (at
    /// most 10% of the binary scan, close-up mean ΔE at most 1) or high
    /// (near-lossless, for archiving); see docs/presets.md. Default:
    /// `default` when neither --cell nor --triangles is given; with one of
    /// them and no --preset, the stages' own defaults.
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PresetArg {
    Draft,
    Default,
    High,
}

impl PresetArg {
    pub fn preset(self) -> Preset {
        match self {
            PresetArg::Draft => Preset::Draft,
            PresetArg::Default => Preset::Default,
            PresetArg::High => Preset::High,
        }
    }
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
    #[command(flatten)]
    pub mesh: MeshArgs,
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
    /// Tile texel codec: oct16 (two u16 a texel), oct8 (two u8), local-oct16
    /// and local-oct8 (the same in the frame of the interpolated vertex
    /// normal, which compresses), bc5 (4x4 blocks a GPU samples, 1 byte a
    /// texel). Anything but oct16 without mips writes TILC pages, format
    /// 1.3. Default: the preset's for `build` (docs/presets.md), the
    /// asset's own for `bake`.
    #[arg(long, value_parser = parse_tile_codec)]
    pub tile_codec: Option<TexelCodec>,
    /// Mip levels below full resolution in each tile page, coarsest stored
    /// first: a number, or `all` (down to 1x1). Default: 0 for `build`,
    /// the asset's own for `bake`.
    #[arg(long, value_parser = parse_tile_mips)]
    pub tile_mips: Option<u8>,
    /// zstd level of the asset's chunks (1..=22; 0 stores them raw).
    #[arg(long, default_value_t = asset::DEFAULT_ZSTD_LEVEL, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(0..=22))]
    pub zstd_level: i32,
}

/// How the asset stores its mesh, shared by `simplify`, `build` (through
/// `simplify`'s arguments) and `bake`.
#[derive(clap::Args, Debug)]
pub struct MeshArgs {
    /// `float` (MESH: f32 positions and normals) or `compact` (MSHC,
    /// format 1.2: quantised positions, OCT16 normals, meshoptimizer's
    /// codecs; vertices reordered, triangle order kept). Default: float for
    /// `simplify` and `bake`, the preset's (compact) for `build`.
    #[arg(long, value_enum)]
    pub mesh_codec: Option<MeshCodecArg>,
    /// The compact mesh's grid step in cells, as a number or a fraction
    /// (`1/256`); each vertex moves at most step x sqrt(3) / 2.
    #[arg(long, default_value = "1/256", value_parser = parse_step_cells)]
    pub mesh_step_cells: f64,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshCodecArg {
    Float,
    Compact,
}

impl MeshArgs {
    /// The codec given, or `default`'s codec (with the step given).
    pub fn choice(&self, default: asset::MeshChoice) -> asset::MeshChoice {
        let codec = self.mesh_codec.unwrap_or(match default {
            asset::MeshChoice::Float => MeshCodecArg::Float,
            asset::MeshChoice::Compact { .. } => MeshCodecArg::Compact,
        });
        match codec {
            MeshCodecArg::Float => asset::MeshChoice::Float,
            MeshCodecArg::Compact => asset::MeshChoice::Compact {
                step_cells: self.mesh_step_cells,
            },
        }
    }
}

/// Parses a positive step in cells: `0.004` or `1/256`.
fn parse_step_cells(s: &str) -> Result<f64, String> {
    let bad = || format!("'{s}': expected a positive number of cells such as 1/256 or 0.004");
    let v = match s.split_once('/') {
        Some((n, d)) => {
            let n: f64 = n.trim().parse().map_err(|_| bad())?;
            let d: f64 = d.trim().parse().map_err(|_| bad())?;
            n / d
        }
        None => s.trim().parse().map_err(|_| bad())?,
    };
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(bad())
    }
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
    simplify: Option<&'a SimplifyReport>,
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
    warnings: &'a [String],
    /// The checkpoint this build resumed from (its simplification is then
    /// in the asset's metadata, not in `simplify`).
    resumed: Option<&'a Path>,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let s = &a.simplify;
    super::check_output_extension(&s.output, &["ivga"], "build")?;
    let options = build_options(&a)?;
    // Any resolution but a cell size asks the sampling pass first.
    let plan = Plan::build(
        !matches!(options.simplify.resolution, build::Resolution::Cell(_)),
        a.bake.measure,
    );
    let bars = Stages::new(&options.inputs, plan, Mode::detect(g.quiet, g.json));
    report(&asset::build(&options, &bars)?, g)
}

/// What `ivga build` runs: the preset's knobs, each overridden by the one
/// given on its own.
pub fn build_options(a: &Args) -> anyhow::Result<BuildOptions> {
    let s = &a.simplify;
    let given = super::simplify::given_resolution(s);
    let preset = match (a.preset, given) {
        (Some(p), _) => p.preset(),
        (None, None) => Preset::Default,
        // `--cell` or `--triangles` without `--preset`: every other knob
        // at its stage's own default, as builds made before presets were.
        (None, Some(r)) => return plain_build_options(a, r),
    };
    let knobs = preset.knobs();
    let mut overridden = Vec::new();
    if given.is_some() {
        overridden.push(if s.cell.is_some() {
            "cell"
        } else {
            "triangles"
        });
    }
    let bake = bake_options(&a.bake, &s.tuning, knobs.tiles)?;
    let resolution = match (given, a.bake.tile_res, a.bake.texel_size) {
        (Some(r), _, _) => r,
        // The preset's own tiles: its ceiling fits them in the budget.
        (None, None, None) => preset.resolution_within(bake.params.memory_budget),
        (None, _, _) => preset.resolution(),
    };
    let mut sparams = build::Params::new(resolution);
    sparams.pipeline = s.tuning.config();
    sparams.units = s.units.clone();
    sparams.quality_sample = s.quality_sample;
    if a.bake.tile_res.is_some() {
        overridden.push("tile_res");
    }
    if a.bake.texel_size.is_some() {
        overridden.push("texel_size");
    }
    if s.mesh.mesh_codec.is_some() {
        overridden.push("mesh_codec");
    }
    let mut out = output(&s.output, s.force, &a.bake, &s.mesh, knobs.mesh);
    match out.tiles.codec {
        Some(_) => overridden.push("tile_codec"),
        None => out.tiles.codec = Some(knobs.tile_codec),
    }
    Ok(BuildOptions {
        inputs: super::simplify::inputs(s),
        simplify: sparams,
        bake,
        output: out,
        preset: Some(preset::Record::new(preset, overridden)),
        resume: !a.no_resume,
    })
}

/// A build without a preset: the resolution given, the stages' defaults
/// (texels at 0.7 of the point spacing, OCT16, the float mesh).
fn plain_build_options(a: &Args, resolution: build::Resolution) -> anyhow::Result<BuildOptions> {
    let s = &a.simplify;
    let mut sparams = build::Params::new(resolution);
    sparams.pipeline = s.tuning.config();
    sparams.units = s.units.clone();
    sparams.quality_sample = s.quality_sample;
    Ok(BuildOptions {
        inputs: super::simplify::inputs(s),
        simplify: sparams,
        bake: bake_options(&a.bake, &s.tuning, TileResolution::Auto(0))?,
        output: output(
            &s.output,
            s.force,
            &a.bake,
            &s.mesh,
            asset::MeshChoice::Float,
        ),
        preset: None,
        resume: !a.no_resume,
    })
}

/// `ivga bake`: re-bakes the mesh of an asset.
pub fn rebake(a: RebakeArgs, g: &Global) -> CmdResult {
    super::check_output_extension(&a.output, &["ivga"], "bake")?;
    let options = RebakeOptions {
        asset: a.asset.clone(),
        scans: ivga::pipeline::pass::Inputs {
            paths: a.scans.clone(),
            options: OpenOptions {
                columns: a.columns.clone(),
            },
        },
        bake: bake_options(&a.bake, &a.tuning, TileResolution::Auto(0))?,
        output: output(
            &a.output,
            a.force,
            &a.bake,
            &a.mesh,
            asset::MeshChoice::Float,
        ),
    };
    let bars = Stages::new(
        &options.scans,
        Plan::rebake(a.bake.measure),
        Mode::detect(g.quiet, g.json),
    );
    report(&asset::rebake(&options, &bars)?, g)
}

fn output(
    path: &Path,
    force: bool,
    a: &BakeArgs,
    mesh: &MeshArgs,
    default_mesh: asset::MeshChoice,
) -> Output {
    Output {
        path: path.to_path_buf(),
        force,
        zstd_level: (a.zstd_level > 0).then_some(a.zstd_level),
        mesh: mesh.choice(default_mesh),
        tiles: asset::TileChoice {
            codec: a.tile_codec,
            mips: a.tile_mips,
        },
    }
}

fn parse_tile_codec(s: &str) -> Result<TexelCodec, String> {
    TexelCodec::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = TexelCodec::ALL.iter().map(|c| c.name()).collect();
        format!("'{s}': expected one of {}", names.join(", "))
    })
}

/// A mip count below 255 (which stands for `all`), or `all`.
fn parse_tile_mips(s: &str) -> Result<u8, String> {
    if s == "all" {
        return Ok(u8::MAX);
    }
    s.parse::<u8>()
        .ok()
        .filter(|&n| n < u8::MAX)
        .ok_or_else(|| format!("'{s}': expected a number of mip levels (0 to 254) or 'all'"))
}

/// The bake's parameters; `default_tiles` where neither --tile-res nor
/// --texel-size is given.
fn bake_options(
    a: &BakeArgs,
    tuning: &PipelineArgs,
    default_tiles: TileResolution,
) -> anyhow::Result<BakeOptions> {
    let tiles = match (a.tile_res, a.texel_size) {
        (_, Some(t)) => TileResolution::TexelSize(t),
        (Some(r), None) => TileResolution::Fixed(r),
        (None, None) => default_tiles,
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
    Ok(BakeOptions {
        params: p,
        measure: a.measure,
    })
}

/// Prints the outcome of `build` or `bake`.
fn report(o: &BakeOutcome, g: &Global) -> CmdResult {
    let w = &o.written;
    let simplify = o.simplify.as_ref().map(|r| SimplifyPrint {
        written: w,
        build: r,
    });
    let report = Report {
        simplify: o.simplify.as_ref(),
        threads: w.threads,
        output: &w.output,
        asset_bytes: w.asset_bytes,
        write_s: w.write_s,
        total_s: w.total_s,
        peak_rss_bytes: w.peak_rss_bytes,
        bake: &o.bake,
        accuracy: o.accuracy.as_ref(),
        measure_s: o.measure_s,
        warnings: &o.warnings,
        resumed: o.resumed.as_deref(),
    };
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        match &simplify {
            Some(s) => print_report(s),
            None => println!("{} ({} bytes)", w.output.display(), w.asset_bytes),
        }
        if let Some(c) = &o.resumed {
            println!(
                "resumed     from {} (the simplification of an interrupted run)",
                c.display()
            );
        }
        print_bake(&o.bake, &o.warnings, o.accuracy.as_ref(), o.measure_s);
        if simplify.is_none() {
            println!("  write       {:.3} s, total {:.3} s", w.write_s, w.total_s);
            if let Some(rss) = w.peak_rss_bytes {
                println!(
                    "  peak memory {:.1} MiB resident",
                    rss as f64 / (1u64 << 20) as f64
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_bake(
    b: &BakeReport,
    warnings: &[String],
    acc: Option<&AngleReport>,
    measure_s: Option<f64>,
) {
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
    for w in warnings {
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
