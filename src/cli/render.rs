//! `ivga appearance ASSET.ivga --scan SCAN... --out DIR`: renders the
//! asset's mesh (with its normal maps) and the scans' points under the same
//! cameras and lights ([`ivga::render::appearance`]) and reports the CIE
//! ΔE 1976 statistics. With `--views full` and one light set, one view:
//! `mesh.png`, `scan.png`, `diff.png` and `appearance.json` in DIR, as
//! before issue #24. Otherwise (the default: the full view and close-ups
//! at one texel per pixel, each under the studio and grazing lights) one
//! folder `DIR/VIEW-LIGHTS/` of the three images per view and light set,
//! and `DIR/appearance.json` listing them all.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use serde::Serialize;

use ivga::pipeline::pass::member_bytes;
use ivga::render::appearance::{
    appearance, appearance_views, Appearance, AppearanceOptions, LightSet, MeshStats, TexelScale,
    ViewAppearance, ViewsOptions, CLOSEUP_RADIUS_PX, CLOSEUP_VISIBILITY_RADIUS_PX,
};
use ivga::render::compare::{
    write_png, DiffStats, BACKGROUND_COLOUR, HEAT_FULL_SCALE, ONLY_MESH_COLOUR, ONLY_SCAN_COLOUR,
};
use ivga::render::splat::{SplatOptions, SplatStats};
use ivga::render::views::{PlanReport, Region, ViewKind, ViewSet, DEFAULT_CLOSEUPS};
use ivga::render::{Camera, Lighting, RgbImage};
use ivga::scan::{self, OpenOptions};

use super::inspect::PipelineArgs;
use super::progress::{Mode, Plan, Stages};
use super::{CmdResult, Global};

/// Background of the two renderings (a dark grey, apart from black shadows).
const RENDER_BACKGROUND: [u8; 3] = [24, 24, 28];

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The asset (an .ivga file with a mesh).
    pub asset: PathBuf,
    /// A full-resolution scan the asset was built from (repeat for several).
    #[arg(long = "scan", required = true)]
    pub scans: Vec<PathBuf>,
    /// Directory for appearance.json and the images (created if missing):
    /// VIEW-LIGHTS/{mesh,scan,diff}.png per view and light set, or
    /// mesh.png, scan.png and diff.png for one full view.
    #[arg(long)]
    pub out: PathBuf,
    /// Which views: all (the full view and the close-ups), full (the
    /// --view only) or closeups.
    #[arg(long, value_enum, default_value = "all")]
    pub views: Views,
    /// Close-ups to look for: the densest well-separated regions of the
    /// scans, seen at one tile texel per pixel.
    #[arg(long, default_value_t = DEFAULT_CLOSEUPS as u32, value_parser = clap::value_parser!(u32).range(0..=16))]
    pub closeups: u32,
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Viewing direction, from the camera towards the object, as x,y,z.
    #[arg(long, default_value = "0,1,0", allow_hyphen_values = true, value_parser = parse_vec3)]
    pub view: [f32; 3],
    /// Image up direction as x,y,z (default +z, or +y when looking along z).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3)]
    pub up: Option<[f32; 3]>,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = super::field_of_view)]
    pub fov: f32,
    /// Light sets, fixed to the camera, comma-separated: studio (key,
    /// fill, rim), raking (one light 75 degrees off the view; stricter on
    /// fine relief), grazing (80 degrees). Default: studio for --views
    /// full, studio,grazing otherwise.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub lighting: Vec<Lights>,
    /// Shade the mesh with its vertex normals instead of its tiles.
    #[arg(long)]
    pub no_tiles: bool,
    /// Footprint radius of a point, pixels (0: its own pixel only).
    #[arg(long, default_value_t = 0)]
    pub radius: u32,
    /// Radius, pixels, over which a point hides what lies behind it
    /// (default 1).
    #[arg(long)]
    pub visibility_radius: Option<u32>,
    /// Footprint radius of a point in the close-ups, pixels.
    #[arg(long, default_value_t = CLOSEUP_RADIUS_PX)]
    pub closeup_radius: u32,
    /// Visibility radius in the close-ups, pixels (above the footprint
    /// radius, or the surface behind shows through).
    #[arg(long, default_value_t = CLOSEUP_VISIBILITY_RADIUS_PX)]
    pub closeup_visibility_radius: u32,
    /// Relative depth tolerance of the front surface (default: 4 pixel
    /// footprints, 4 x the pixel's angle).
    #[arg(long, allow_negative_numbers = true)]
    pub depth_tolerance: Option<f32>,
    /// Exit with status 1 when the mean ΔE (of any view) exceeds this.
    #[arg(long, allow_negative_numbers = true)]
    pub max_mean_delta_e: Option<f64>,
    /// Replace an existing appearance.json (and its images) in DIR.
    #[arg(long)]
    pub force: bool,
    /// Column layout for text scans, overriding detection.
    #[arg(long)]
    pub columns: Option<String>,
    #[command(flatten)]
    pub tuning: PipelineArgs,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lights {
    Studio,
    Raking,
    Grazing,
}

impl Lights {
    fn set(self) -> LightSet {
        match self {
            Lights::Studio => LightSet::Studio,
            Lights::Raking => LightSet::Raking,
            Lights::Grazing => LightSet::Grazing,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Views {
    All,
    Full,
    Closeups,
}

fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y, z] = parts.as_slice() else {
        return Err(format!("expected x,y,z, found {s:?}"));
    };
    let num = |t: &str| {
        t.parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("expected a number, found {t:?} in {s:?}"))
    };
    Ok([num(x)?, num(y)?, num(z)?])
}

#[derive(Serialize)]
struct Report<'a> {
    asset: &'a Path,
    scans: &'a [PathBuf],
    out: &'a Path,
    delta_e: DiffStats,
    /// Heat-map scale of diff.png: ΔE 0 (dark purple) to this (yellow).
    heat_full_scale: f32,
    only_mesh_colour: [u8; 3],
    only_scan_colour: [u8; 3],
    background_colour: [u8; 3],
    mesh: MeshStats,
    splat: SplatStats,
    splat_options: SplatOptions,
    camera: &'a Camera,
    lighting: &'a Lighting,
    seconds: f64,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let start = Instant::now();
    let json_path = a.out.join("appearance.json");
    let _inputs =
        ivga::pipeline::inputs::Session::begin(std::iter::once(&a.asset).chain(a.scans.iter()));
    let view_set = match a.views {
        Views::All => ViewSet::All,
        Views::Full => ViewSet::Full,
        Views::Closeups => ViewSet::Closeups,
    };
    let mut light_sets: Vec<LightSet> = match (a.lighting.is_empty(), view_set) {
        (true, ViewSet::Full) => vec![LightSet::Studio],
        (true, _) => vec![LightSet::Studio, LightSet::Grazing],
        (false, _) => a.lighting.iter().map(|l| l.set()).collect(),
    };
    // A set named twice would write one folder twice.
    let mut seen = Vec::new();
    light_sets.retain(|l| {
        let new = !seen.contains(l);
        seen.push(*l);
        new
    });
    // One full view keeps the layout and the report of the single-view
    // check, which scripts read.
    let single = view_set == ViewSet::Full && light_sets.len() == 1;
    // Every output, before the renders: none is replaced without --force.
    if single {
        for name in OUTPUT_NAMES {
            ivga::pipeline::output::check_target(&a.out.join(name), a.force)?;
        }
    } else {
        ivga::pipeline::output::check_target(&json_path, a.force)?;
        let mut names = Vec::new();
        if view_set.has_full() {
            names.push("full".to_string());
        }
        if view_set.has_closeups() {
            names.extend((1..=a.closeups).map(|i| format!("closeup-{i}")));
        }
        for view in &names {
            for l in &light_sets {
                for image in IMAGE_NAMES {
                    let path = a.out.join(format!("{view}-{}", l.name())).join(image);
                    ivga::pipeline::output::check_target(&path, a.force)?;
                }
            }
        }
    }
    let opts = OpenOptions {
        columns: a.columns.clone(),
    };
    let sources = a
        .scans
        .iter()
        .map(|p| scan::open(p, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&dyn scan::ScanSource> = sources.iter().map(|s| s.as_ref()).collect();
    let member_bytes = member_bytes(&sources);
    let options = AppearanceOptions {
        width: a.width,
        height: a.height,
        view_dir: a.view,
        up: a.up,
        fov_y: a.fov.to_radians(),
        lights: light_sets.first().copied().unwrap_or_default(),
        tiles: !a.no_tiles,
        radius_px: a.radius,
        visibility_radius_px: a.visibility_radius,
        depth_tolerance: a.depth_tolerance,
        pipeline: a.tuning.config(),
    };
    let bars = Stages::with_sizes(member_bytes, Plan::open(), Mode::detect(g.quiet, g.json));
    if !single {
        let options = ViewsOptions {
            render: options,
            views: view_set,
            closeups: a.closeups as usize,
            light_sets,
            closeup_radius_px: a.closeup_radius,
            closeup_visibility_radius_px: a.closeup_visibility_radius,
        };
        return run_views(&a, g, start, &refs, &options, &bars);
    }
    let result = appearance(&a.asset, &refs, &options, &bars)?;

    std::fs::create_dir_all(&a.out).map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))?;
    write_outputs(&a.out, &result, a.force)?;
    let report = Report {
        asset: &a.asset,
        scans: &a.scans,
        out: &a.out,
        delta_e: result.diff.stats,
        heat_full_scale: HEAT_FULL_SCALE,
        only_mesh_colour: ONLY_MESH_COLOUR,
        only_scan_colour: ONLY_SCAN_COLOUR,
        background_colour: BACKGROUND_COLOUR,
        mesh: result.mesh,
        splat: result.splat,
        splat_options: result.splat_options,
        camera: &result.camera,
        lighting: &result.lighting,
        seconds: start.elapsed().as_secs_f64(),
    };
    let text = write_json(&json_path, &report, a.force)?;
    if g.json {
        println!("{text}");
    } else if !g.quiet {
        print_report(&report);
    }
    let stats = &result.diff.stats;
    let mean = stats.mean;
    match a.max_mean_delta_e {
        Some(_) if stats.both == 0 => {
            eprintln!("ivga: no pixel is covered by both images; nothing was compared");
            Ok(ExitCode::from(1))
        }
        Some(limit) if mean.is_nan() || mean > limit => {
            eprintln!("ivga: mean ΔE {mean:.3} exceeds --max-mean-delta-e {limit}");
            Ok(ExitCode::from(1))
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// The files `ivga appearance` writes into its output directory for one
/// view.
const OUTPUT_NAMES: [&str; 4] = ["mesh.png", "scan.png", "diff.png", "appearance.json"];

/// The images of a view, in its folder `DIR/VIEW-LIGHTS/` when there are
/// several.
const IMAGE_NAMES: [&str; 3] = ["mesh.png", "scan.png", "diff.png"];

/// One view and light set in the multi-view `appearance.json`.
#[derive(Serialize)]
struct ViewEntry {
    /// `VIEW-LIGHTS`, the folder of its images.
    name: String,
    view: String,
    kind: ViewKind,
    light_set: LightSet,
    delta_e: DiffStats,
    pixels_per_texel: TexelScale,
    region: Option<Region>,
    camera: Camera,
    lighting: Lighting,
    mesh: MeshStats,
    splat: SplatStats,
    splat_options: SplatOptions,
}

#[derive(Serialize)]
struct ViewsReport<'a> {
    asset: &'a Path,
    scans: &'a [PathBuf],
    out: &'a Path,
    view_set: ViewSet,
    light_sets: &'a [LightSet],
    heat_full_scale: f32,
    only_mesh_colour: [u8; 3],
    only_scan_colour: [u8; 3],
    background_colour: [u8; 3],
    plan: PlanReport,
    views: Vec<ViewEntry>,
    seconds: f64,
}

/// The multi-view form: every planned view under every light set, each
/// view's images written as soon as it is compared.
fn run_views(
    a: &Args,
    g: &Global,
    start: Instant,
    scans: &[&dyn scan::ScanSource],
    options: &ViewsOptions,
    bars: &Stages,
) -> CmdResult {
    let mut entries = Vec::new();
    let mut sink = |v: ViewAppearance| -> ivga::Result<()> {
        let dir = a.out.join(&v.name);
        std::fs::create_dir_all(&dir).map_err(|e| {
            ivga::Error::Invalid(format!("{}: creating the folder: {e}", dir.display()))
        })?;
        write_images(&dir, &v.mesh_image, &v.scan_image, &v.diff, a.force)?;
        entries.push(ViewEntry {
            name: v.name,
            view: v.view,
            kind: v.kind,
            light_set: v.light_set,
            delta_e: v.diff.stats,
            pixels_per_texel: v.pixels_per_texel,
            region: v.region,
            camera: v.camera,
            lighting: v.lighting,
            mesh: v.mesh,
            splat: v.splat,
            splat_options: v.splat_options,
        });
        Ok(())
    };
    let summary = appearance_views(&a.asset, scans, options, bars, &mut sink)?;
    let report = ViewsReport {
        asset: &a.asset,
        scans: &a.scans,
        out: &a.out,
        view_set: options.views,
        light_sets: &options.light_sets,
        heat_full_scale: HEAT_FULL_SCALE,
        only_mesh_colour: ONLY_MESH_COLOUR,
        only_scan_colour: ONLY_SCAN_COLOUR,
        background_colour: BACKGROUND_COLOUR,
        plan: summary.plan,
        views: entries,
        seconds: start.elapsed().as_secs_f64(),
    };
    let text = write_json(&a.out.join("appearance.json"), &report, a.force)?;
    if g.json {
        println!("{text}");
    } else if !g.quiet {
        print_views_report(&report);
    }
    for v in &report.views {
        let stats = &v.delta_e;
        match a.max_mean_delta_e {
            Some(_) if stats.both == 0 => {
                eprintln!(
                    "ivga: no pixel of {} is covered by both images; nothing was compared",
                    v.name
                );
                return Ok(ExitCode::from(1));
            }
            Some(limit) if stats.mean.is_nan() || stats.mean > limit => {
                eprintln!(
                    "ivga: mean ΔE {:.3} of {} exceeds --max-mean-delta-e {limit}",
                    stats.mean, v.name
                );
                return Ok(ExitCode::from(1));
            }
            _ => {}
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_views_report(r: &ViewsReport) {
    println!("{}", r.out.display());
    let p = &r.plan;
    if let (Some(t), Some(d)) = (p.texel_size, p.closeup_distance) {
        println!(
            "  close-ups   {} of {}: texel {:.3e} ({}), distance {:.4}, footprint {:.4}, \
             density grid {}x{}x{} of {:.4}",
            p.closeups_found,
            p.closeups_wanted,
            t,
            match p.texel_source {
                Some(ivga::render::views::TexelSource::Tiles) => "tiles",
                _ => "META",
            },
            d,
            p.closeup_footprint.unwrap_or(0.0),
            p.grid_dims[0],
            p.grid_dims[1],
            p.grid_dims[2],
            p.grid_cell
        );
    }
    if let Some(note) = &p.note {
        println!("  note        {note}");
    }
    println!(
        "  {:<20} {:>8} {:>8} {:>9} {:>8} {:>10}",
        "view", "mean ΔE", "p95", "pixels", "holes", "px/texel"
    );
    for v in &r.views {
        let d = &v.delta_e;
        let texel = v
            .pixels_per_texel
            .tiles
            .or(v.pixels_per_texel.nominal)
            .map_or("-".to_string(), |t| format!("{t:.3}"));
        println!(
            "  {:<20} {:>8.3} {:>8.3} {:>9} {:>7.3}% {:>10}",
            v.name,
            d.mean,
            d.p95,
            d.both,
            100.0 * d.hole_fraction,
            texel
        );
    }
    println!(
        "  images      VIEW/mesh.png scan.png diff.png (ΔE 0..{} viridis; red: only mesh, grey: only scan)",
        r.heat_full_scale
    );
    println!("  time        {:.3} s", r.seconds);
}

fn write_outputs(dir: &Path, r: &Appearance, force: bool) -> anyhow::Result<()> {
    Ok(write_images(
        dir,
        &r.mesh_image,
        &r.scan_image,
        &r.diff,
        force,
    )?)
}

/// `mesh.png`, `scan.png` and `diff.png` into `dir`.
fn write_images(
    dir: &Path,
    mesh: &RgbImage,
    scan: &RgbImage,
    diff: &ivga::render::compare::Diff,
    force: bool,
) -> ivga::Result<()> {
    let (w, h) = (mesh.width, mesh.height);
    write_png(
        &dir.join("mesh.png"),
        w,
        h,
        mesh.to_srgb8(RENDER_BACKGROUND),
        force,
    )?;
    write_png(
        &dir.join("scan.png"),
        w,
        h,
        scan.to_srgb8(RENDER_BACKGROUND),
        force,
    )?;
    write_png(
        &dir.join("diff.png"),
        w,
        h,
        diff.heat_map(HEAT_FULL_SCALE),
        force,
    )
}

fn print_report(r: &Report) {
    let d = &r.delta_e;
    let m = &r.mesh;
    let s = &r.splat;
    println!("{}", r.out.display());
    println!(
        "  delta E     mean {:.3}, median {:.3}, p95 {:.3}, max {:.3} (CIE 1976, over {} pixels)",
        d.mean, d.median, d.p95, d.max, d.both
    );
    println!(
        "  coverage    mesh {} px, scan {} px; only mesh {} ({:.3}% of the mesh's: holes), only scan {}",
        d.mesh_covered,
        d.scan_covered,
        d.only_mesh,
        100.0 * d.hole_fraction,
        d.only_scan
    );
    println!(
        "  mesh        {} triangles, {} with tiles, {} tile pages, shaded with {}",
        m.triangles,
        m.triangles_with_tiles,
        m.tile_pages,
        if m.tiles_used {
            "tiles (vertex normals where a triangle has none)"
        } else {
            "vertex normals"
        }
    );
    println!(
        "  points      {} splatted ({} hidden, {} outside), {} without normals; radius {} px, visibility radius {} px, depth tolerance {:.5}",
        s.points,
        s.hidden,
        s.outside,
        s.without_normals,
        r.splat_options.radius_px,
        r.splat_options.visibility_radius_px,
        r.splat_options.depth_tolerance
    );
    println!(
        "  images      mesh.png scan.png diff.png (ΔE 0..{} viridis; red: only mesh, grey: only scan)",
        r.heat_full_scale
    );
    println!("  time        {:.3} s", r.seconds);
}

/// Writes `report` as pretty JSON to `path` (atomically, as every output)
/// and returns the text, which `--json` also prints.
fn write_json(path: &Path, report: &impl Serialize, force: bool) -> anyhow::Result<String> {
    let text = serde_json::to_string_pretty(report)?;
    let mut json = ivga::pipeline::output::OutputFile::create(path, force, 1 << 16)?;
    json.write_all(format!("{text}\n").as_bytes())?;
    json.commit()?;
    Ok(text)
}
