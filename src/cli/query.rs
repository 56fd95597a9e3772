//! `ivga query ASSET --normals --points FILE.csv [-o OUT.csv]`: for each
//! row `x,y,z` (absolute coordinates, the scan's), the point's projection
//! onto the asset's low-resolution mesh (its nearest point, at any
//! distance), the triangle, its tile coordinates and the baked normal there,
//! as CSV, so that anyone can check the bake against their own reference.
//! The answers are library calls ([`ivga::bake::query`] for `--normals`,
//! [`ivga::light::query`] for `--irradiance`); this file reads the rows
//! and writes them out.
//!
//! Input rows: three numbers separated by commas (spaces or tabs also do);
//! blank lines, `#` comments and one header line without digits are
//! skipped. Any other row is an error naming its line. With `--json` the
//! answer is a JSON document instead (`asset`, and `rows`: one object per
//! row with the CSV's column names), like every other subcommand's
//! `--json`. Memory: the mesh, its triangle tree and every tile page (the
//! pages are read once), and with `--json` the answers (13 numbers a row).

use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use serde_json::json;

use ivga::bake::query::{BakedNormals, Projector};
use ivga::light::grid::{Lookup, Validity};
use ivga::light::query::LitScene;
use ivga::light::{lit, Scene};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
#[command(group = clap::ArgGroup::new("what").required(true).args(["normals", "irradiance"]))]
pub struct Args {
    /// The asset to query (--normals), or a lit folder written by `ivga
    /// light` or its scene file (--irradiance).
    pub asset: PathBuf,
    /// Report the baked normals at the points' projections onto the mesh.
    #[arg(long)]
    pub normals: bool,
    /// Report the irradiance the objects' grids give at surface points:
    /// rows `[object,]x,y,z,nx,ny,nz` in scene coordinates (without an
    /// object, the nearest object's surface decides).
    #[arg(long)]
    pub irradiance: bool,
    /// With --irradiance: interpolate invalid vertices too, as a grid
    /// without validity bits would (to measure what the rule buys).
    #[arg(long, requires = "irradiance")]
    pub ignore_validity: bool,
    /// With --irradiance: how the directions' vectors give the irradiance
    /// at a normal: `harmonics` (a band-2 spherical-harmonic fit of all
    /// six, the default), `paper` (weights n_i² over the three the normal
    /// picks) or `balanced` (weights |n_i|); see docs/light.md.
    #[arg(long, requires = "irradiance", default_value = "harmonics")]
    pub reconstruction: ivga::light::grid::Reconstruction,
    /// With --irradiance: `trilinear` (the 8 corners of the point's cell,
    /// the default) or `tricubic` (Catmull-Rom over the 64 around it).
    #[arg(long, requires = "irradiance", default_value = "trilinear")]
    pub interpolation: ivga::light::grid::Interpolation,
    /// CSV file of query points: `x,y,z` per row for --normals,
    /// `[object,]x,y,z,nx,ny,nz` for --irradiance (`-` for stdin).
    #[arg(long)]
    pub points: PathBuf,
    /// Where to write the answer (default: stdout). Written to a
    /// temporary file beside it and published when complete.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    if a.irradiance {
        return irradiance(a, g);
    }
    let points = (a.points.as_os_str() != "-").then_some(&a.points);
    let _inputs = ivga::pipeline::inputs::Session::begin(std::iter::once(&a.asset).chain(points));
    let baked = BakedNormals::open(&a.asset)?;
    let projector = baked.projector();

    let input: Box<dyn BufRead> = if a.points.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let f = std::fs::File::open(&a.points)
            .with_context(|| format!("{}: cannot open", a.points.display()))?;
        Box::new(std::io::BufReader::new(f))
    };
    // Through the atomic writer: a complete answer or none, never over an
    // input (the asset, the points) or a device, even with --force.
    let mut file = match &a.output {
        Some(p) => Some(ivga::pipeline::output::OutputFile::create(
            p,
            a.force,
            1 << 16,
        )?),
        None => None,
    };
    let out: Box<dyn Write + '_> = match file.as_mut() {
        Some(f) => Box::new(f.out()?),
        None => Box::new(std::io::stdout().lock()),
    };
    answer(&a, g.json, input, out, &projector)?;
    if let Some(f) = file {
        f.commit()?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Answers every row of `input` on `out`.
fn answer(
    a: &Args,
    json: bool,
    input: Box<dyn BufRead>,
    out: Box<dyn Write + '_>,
    projector: &Projector,
) -> anyhow::Result<()> {
    const COLUMNS: [&str; 13] = [
        "x", "y", "z", "px", "py", "pz", "distance", "triangle", "u", "v", "nx", "ny", "nz",
    ];
    let mut out = BufWriter::new(out);
    let mut rows = Vec::new();
    if !json {
        writeln!(out, "{}", COLUMNS.join(","))?;
    }
    let mut seen_row = false;
    for (i, line) in input.lines().enumerate() {
        let line =
            line.with_context(|| format!("{}: line {}: cannot read", a.points.display(), i + 1))?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = text
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let nums: Option<Vec<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        let p = match nums {
            Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
                seen_row = true;
                [v[0], v[1], v[2]]
            }
            None if !seen_row && !text.bytes().any(|b| b.is_ascii_digit()) => {
                // A header line (`x,y,z`: no digits) before the first row.
                seen_row = true;
                continue;
            }
            _ => bail!(
                "{}: line {}: expected three finite numbers `x,y,z`, found `{}`",
                a.points.display(),
                i + 1,
                text
            ),
        };
        let Some(hit) = projector.project(p) else {
            bail!(
                "{}: the mesh has no triangle to project onto",
                a.asset.display()
            );
        };
        let (proj, n) = (hit.point, hit.normal);
        let (u, v) = (hit.u, hit.v);
        if json {
            let values = [
                json!(p[0]),
                json!(p[1]),
                json!(p[2]),
                json!(proj[0]),
                json!(proj[1]),
                json!(proj[2]),
                json!(hit.distance),
                json!(hit.triangle),
                json!(u),
                json!(v),
                json!(n[0]),
                json!(n[1]),
                json!(n[2]),
            ];
            let row: serde_json::Map<String, serde_json::Value> =
                COLUMNS.iter().map(|c| c.to_string()).zip(values).collect();
            rows.push(serde_json::Value::Object(row));
            continue;
        }
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p[0],
            p[1],
            p[2],
            proj[0],
            proj[1],
            proj[2],
            hit.distance,
            hit.triangle,
            u,
            v,
            n[0],
            n[1],
            n[2]
        )?;
    }
    if json {
        let doc = json!({ "asset": a.asset, "rows": rows });
        writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
    }
    out.flush()?;
    Ok(())
}

/// `--irradiance`: the grids' interpolated irradiance at each row, as CSV:
/// the row's columns, then `object` (whose grid answered, empty for none),
/// `kind` (3d, 2d or none), `all_valid` (every corner of the cell valid)
/// and `E_r,E_g,E_b` (W/m^2, the last three columns).
fn irradiance(a: Args, g: &Global) -> CmdResult {
    let scene_path = lit::scene_path(&a.asset);
    let points = (a.points.as_os_str() != "-").then_some(&a.points);
    let _inputs =
        ivga::pipeline::inputs::Session::begin(std::iter::once(&scene_path).chain(points));
    if let Some(out) = &a.output {
        ivga::pipeline::output::check_target(out, a.force)?;
    }
    let scene = Scene::load(&scene_path)?;
    let rows = super::points::read(&a.points, &scene)?;
    let lit = LitScene::from_scene(scene_path, scene)?;
    let lookup = Lookup {
        validity: if a.ignore_validity {
            Validity::Ignore
        } else {
            Validity::Respect
        },
        reconstruction: a.reconstruction,
        interpolation: a.interpolation,
    };
    let named = rows.iter().any(|r| r.object.is_some());
    let mut s = String::new();
    if named {
        s.push_str("object_given,");
    }
    s.push_str("x,y,z,nx,ny,nz,object,kind,all_valid,E_r,E_g,E_b\n");
    for r in &rows {
        let e = lit.irradiance(r.object.as_deref(), &r.query, lookup);
        s.push_str(&r.columns(named));
        let name = e
            .object
            .map(|o| lit.scene.objects[o].name.as_str())
            .unwrap_or("");
        match e.kind {
            Some(kind) => s.push_str(&format!(
                ",{name},{kind},{},{:.9e},{:.9e},{:.9e}\n",
                e.all_valid, e.irradiance[0], e.irradiance[1], e.irradiance[2]
            )),
            None => s.push_str(&format!(",{name},none,false,0,0,0\n")),
        }
    }
    // With --json the rows are JSON objects keyed by the columns' names,
    // to the file or to stdout alike.
    if g.json {
        let mut text = serde_json::to_string_pretty(&super::points::csv_to_json(&s))?;
        text.push('\n');
        s = text;
    }
    match &a.output {
        Some(out) => {
            let mut f = ivga::pipeline::output::OutputFile::create(out, a.force, 1 << 16)?;
            f.write_all(s.as_bytes())?;
            f.commit()?;
        }
        None => {
            let mut o = std::io::stdout().lock();
            o.write_all(s.as_bytes()).context("writing to stdout")?;
            o.flush().context("writing to stdout")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
