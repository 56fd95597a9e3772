//! `ivga appearance ASSET.ivga --scan SCAN... --out DIR`: renders the
//! asset's mesh (with its normal maps) and the scans' points under the same
//! camera and lights ([`ivga::render::appearance`]), writes `mesh.png`,
//! `scan.png`, `diff.png` and `appearance.json` into DIR, and reports the
//! CIE ΔE 1976 statistics.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use serde::Serialize;

use ivga::pipeline::pass::member_bytes;
use ivga::render::appearance::{appearance, Appearance, AppearanceOptions, LightSet, MeshStats};
use ivga::render::compare::{
    write_png, DiffStats, BACKGROUND_COLOUR, HEAT_FULL_SCALE, ONLY_MESH_COLOUR, ONLY_SCAN_COLOUR,
};
use ivga::render::splat::{SplatOptions, SplatStats};
use ivga::render::{Camera, Lighting};
use ivga::scan::{self, OpenOptions};

use super::inspect::PipelineArgs;
use super::progress::Bars;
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
    /// Directory for mesh.png, scan.png, diff.png and appearance.json
    /// (created if missing).
    #[arg(long)]
    pub out: PathBuf,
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
    /// Light set, fixed to the camera: studio (key, fill, rim) or raking
    /// (one light 75 degrees off the view; stricter on fine relief).
    #[arg(long, value_enum, default_value = "studio")]
    pub lighting: Lights,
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
    /// Relative depth tolerance of the front surface (default: 4 pixel
    /// footprints, 4 x the pixel's angle).
    #[arg(long, allow_negative_numbers = true)]
    pub depth_tolerance: Option<f32>,
    /// Exit with status 1 when the mean ΔE exceeds this.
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

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Lights {
    Studio,
    Raking,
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
    // Every output, before the renders: none is replaced without --force.
    for name in OUTPUT_NAMES {
        ivga::pipeline::output::check_target(&a.out.join(name), a.force)?;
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
        lights: match a.lighting {
            Lights::Studio => LightSet::Studio,
            Lights::Raking => LightSet::Raking,
        },
        tiles: !a.no_tiles,
        radius_px: a.radius,
        visibility_radius_px: a.visibility_radius,
        depth_tolerance: a.depth_tolerance,
        pipeline: a.tuning.config(),
    };
    let bars = Bars::with_sizes(member_bytes, g.quiet || g.json);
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
    let text = serde_json::to_string_pretty(&report)?;
    let mut json = ivga::pipeline::output::OutputFile::create(&json_path, a.force, 1 << 16)?;
    json.write_all(format!("{text}\n").as_bytes())?;
    json.commit()?;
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

/// The files `ivga appearance` writes into its output directory.
const OUTPUT_NAMES: [&str; 4] = ["mesh.png", "scan.png", "diff.png", "appearance.json"];

fn write_outputs(dir: &Path, r: &Appearance, force: bool) -> anyhow::Result<()> {
    let (w, h) = (r.camera.width(), r.camera.height());
    write_png(
        &dir.join("mesh.png"),
        w,
        h,
        r.mesh_image.to_srgb8(RENDER_BACKGROUND),
        force,
    )?;
    write_png(
        &dir.join("scan.png"),
        w,
        h,
        r.scan_image.to_srgb8(RENDER_BACKGROUND),
        force,
    )?;
    write_png(
        &dir.join("diff.png"),
        w,
        h,
        r.diff.heat_map(HEAT_FULL_SCALE),
        force,
    )?;
    Ok(())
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
