//! `ivga convert`: any readable scans -> one binary little-endian PLY
//! ([`ivga::scan::convert`] does the work; this file parses arguments and
//! reports).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use ivga::pipeline::pass::source_member_bytes;
use ivga::pipeline::Progress;
use ivga::scan::convert::{self, ConvertOptions, ConvertProgress};
use ivga::scan::{OpenOptions, ScanSource};

use super::progress::Bar;
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input scans: PLY, XYZ/PTS/TXT/CSV, or a .conf set of range scans.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output PLY (binary little-endian). Written under a temporary name and
    /// renamed when complete: nothing appears here if conversion fails.
    #[arg(short, long)]
    output: PathBuf,
    /// Store positions as float relative to the bounding-box centre (kept
    /// in a `comment ivga origin X Y Z` line) instead of absolute doubles.
    /// Needs the bounding box first: the inputs are read twice.
    #[arg(long)]
    f32: bool,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Column layout of text inputs, e.g. `x,y,z,nx,ny,nz` (default:
    /// detected).
    #[arg(long)]
    columns: Option<String>,
}

/// The bytes of each member of each source, in reading order, and the index
/// of each source's first member in that list.
fn member_bytes(sources: &[Box<dyn ScanSource>]) -> (Vec<u64>, Vec<usize>) {
    let mut bytes = Vec::new();
    let mut first = Vec::new();
    for s in sources {
        first.push(bytes.len());
        bytes.extend(source_member_bytes(s.as_ref()));
    }
    (bytes, first)
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    super::check_output_extension(&a.output, &["ply"], "convert")?;
    // The inputs, noted before anything is read: none may be the output
    // (even with --force), and none may change before the output is
    // published (see ivga::pipeline::inputs).
    let _inputs = ivga::pipeline::inputs::Session::begin(&a.inputs);
    ivga::pipeline::output::check_target(&a.output, a.force)?;
    let open = OpenOptions {
        columns: a.columns.clone(),
    };
    let sources = a
        .inputs
        .iter()
        .map(|p| ivga::scan::open(p, &open))
        .collect::<Result<Vec<_>, _>>()?;
    let opts = ConvertOptions {
        f32_positions: a.f32,
        overwrite: a.force,
        open,
        ..ConvertOptions::default()
    };
    let (bytes, first) = member_bytes(&sources);
    let quiet = g.quiet || g.json;
    let bbox_bar = Bar::new(&bytes, quiet || !a.f32, "bbox");
    let write_bar = Bar::new(&bytes, quiet, "convert");
    let bbox: Vec<_> = first.iter().map(|&i| bbox_bar.for_input(i)).collect();
    let write: Vec<_> = first.iter().map(|&i| write_bar.for_input(i)).collect();
    let progress = ConvertProgress {
        bbox: bbox.iter().map(|p| p as &dyn Progress).collect(),
        write: write.iter().map(|p| p as &dyn Progress).collect(),
    };
    let refs: Vec<&dyn ScanSource> = sources.iter().map(|s| s.as_ref()).collect();
    let report = convert::convert_sources(&refs, &a.output, &opts, &progress)
        .with_context(|| format!("converting into {}", a.output.display()))?;
    bbox_bar.finish();
    write_bar.finish();
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        eprintln!(
            "wrote {} points and {} triangles ({:.1} MB) to {}{}{}",
            report.points,
            report.triangles,
            report.output_bytes as f64 / 1e6,
            report.output.display(),
            if report.rejects.rows_dropped() > 0 {
                format!("; {} damaged rows dropped", report.rejects.rows_dropped())
            } else {
                String::new()
            },
            if report.dropped_faces > 0 {
                format!(
                    "; {} faces dropped (they used dropped rows)",
                    report.dropped_faces
                )
            } else {
                String::new()
            },
        );
    }
    Ok(ExitCode::SUCCESS)
}
