//! `ivga query ASSET --normals --points FILE.csv [-o OUT.csv]`: for each
//! row `x,y,z` (absolute coordinates, the scan's), the point's projection
//! onto the asset's low-resolution mesh (its nearest point, at any
//! distance), the triangle, its tile coordinates and the baked normal there,
//! as CSV, so that anyone can check the bake against their own reference.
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

use ivga::bake::sample::TileSampler;
use ivga::format;
use ivga::simplify::bvh::Bvh;

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The asset to query.
    pub asset: PathBuf,
    /// Report the baked normals (the only query so far; required so that
    /// later queries can be added without changing this one's meaning).
    #[arg(long, required = true)]
    pub normals: bool,
    /// CSV file of query points, one `x,y,z` per row (`-` for stdin).
    #[arg(long)]
    pub points: PathBuf,
    /// Where to write the answer (default: stdout). Written to a
    /// temporary file and renamed when complete.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let asset = format::open_file(&a.asset)?;
    if !asset.has_mesh() {
        bail!("{}: the asset holds no mesh to query", a.asset.display());
    }
    // Chunk errors name the asset, as opening it does.
    let named = |source: format::FormatError| ivga::Error::Format {
        path: a.asset.clone(),
        source,
    };
    let meta = asset.metadata().map_err(named)?;
    let mesh = asset.mesh().map_err(named)?;
    let pages = asset
        .tile_pages()
        .into_iter()
        .map(|id| asset.tile_page(id).map_err(named))
        .collect::<Result<Vec<_>, _>>()?;
    let tree = Bvh::build(&mesh.positions, &mesh.triangles)?;
    let sampler = TileSampler::new(&mesh, &pages);

    let input: Box<dyn BufRead> = if a.points.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let f = std::fs::File::open(&a.points)
            .with_context(|| format!("{}: cannot open", a.points.display()))?;
        Box::new(std::io::BufReader::new(f))
    };
    let partial = match &a.output {
        Some(p) if p.exists() && !a.force => {
            bail!("{} exists; pass --force to overwrite it", p.display())
        }
        Some(p) => {
            let mut name = p.as_os_str().to_owned();
            name.push(".partial");
            Some(PathBuf::from(name))
        }
        None => None,
    };
    let out: Box<dyn Write> = match &partial {
        Some(p) => Box::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot create", p.display()))?,
        ),
        None => Box::new(std::io::stdout().lock()),
    };
    let result = answer(&a, g.json, input, out, &meta, &tree, &sampler);
    match (&partial, &a.output) {
        (Some(tmp), Some(dst)) if result.is_ok() => std::fs::rename(tmp, dst)
            .with_context(|| format!("{}: cannot rename onto {}", tmp.display(), dst.display()))?,
        (Some(tmp), _) => {
            let _ = std::fs::remove_file(tmp);
        }
        _ => {}
    }
    result?;
    Ok(ExitCode::SUCCESS)
}

/// Answers every row of `input` on `out`.
fn answer(
    a: &Args,
    json: bool,
    input: Box<dyn BufRead>,
    out: Box<dyn Write>,
    meta: &format::Metadata,
    tree: &Bvh,
    sampler: &TileSampler,
) -> anyhow::Result<()> {
    const COLUMNS: [&str; 13] = [
        "x", "y", "z", "px", "py", "pz", "distance", "triangle", "u", "v", "nx", "ny", "nz",
    ];
    let mut out = BufWriter::new(out);
    let mut rows = Vec::new();
    if !json {
        writeln!(out, "{}", COLUMNS.join(","))?;
    }
    let o = meta.origin;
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
        let q = [
            (p[0] - o[0]) as f32,
            (p[1] - o[1]) as f32,
            (p[2] - o[2]) as f32,
        ];
        let Some(hit) = tree.nearest(q, f32::INFINITY) else {
            bail!(
                "{}: the mesh has no triangle to project onto",
                a.asset.display()
            );
        };
        let (u, v) = (hit.bary[1], hit.bary[2]);
        let n = sampler
            .normal(hit.tri as usize, u, v)
            .unwrap_or([0.0, 0.0, 1.0]);
        let proj = [
            o[0] + f64::from(hit.point[0]),
            o[1] + f64::from(hit.point[1]),
            o[2] + f64::from(hit.point[2]),
        ];
        if json {
            let values = [
                json!(p[0]),
                json!(p[1]),
                json!(p[2]),
                json!(proj[0]),
                json!(proj[1]),
                json!(proj[2]),
                json!(f64::from(hit.dist2).sqrt()),
                json!(hit.tri),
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
            f64::from(hit.dist2).sqrt(),
            hit.tri,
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
