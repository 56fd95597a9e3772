//! `ivga info`, `ivga verify`, `ivga extract`: look inside an `.ivga` asset.
//!
//! Each is a library call ([`ivga::format::info::info`],
//! [`ivga::format::info::verify`], [`ivga::format::extract::extract`],
//! whose documentation gives their reads and memory); this file prints
//! their outcomes as text or `--json`. Exit codes: `verify` 1 for any fault
//! or limit; `extract` 2 when asked for nothing, 1 when it wrote nothing.
//! Single-threaded.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use ivga::format::extract::{ExtractOptions, Extracted, MeshCoordinates};
use ivga::format::{self, FormatError};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    /// The .ivga asset.
    pub file: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// The .ivga asset.
    pub file: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct ExtractArgs {
    /// The .ivga asset.
    pub file: PathBuf,
    /// Write the low-resolution mesh as binary PLY, in the scan's own
    /// coordinates (asset origin + position, in f64) so that MeshLab or
    /// CloudCompare shows it on top of the scan. Positions are `float`
    /// where f32's rounding at the largest coordinate (half its spacing
    /// there) stays within 1/100 of the mesh's resolution (the clustering
    /// cell, or lacking one the mean edge length), `double` otherwise (map
    /// coordinates with cm cells). Like --tiles and --grid, creates the folders it writes into.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// With --mesh: write positions relative to the asset origin, as
    /// stored (`float`), with a comment line recording the origin.
    #[arg(long, requires = "mesh")]
    pub relative: bool,
    /// Write each tile page as an atlas: 16-bit PNG (normal * 0.5 + 0.5)
    /// and float EXR (the unit normal). An atlas has at most 2^26 texels
    /// (8192 x 8192), a limit of this tool; a page of no tiles is skipped,
    /// with a warning.
    #[arg(long)]
    pub tiles: Option<PathBuf>,
    /// Texels of clamp-to-edge gutter around each tile in the atlases (1
    /// is what a GPU's bilinear filter needs; 0 packs tiles edge to edge).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(0..=64))]
    pub gutter: u16,
    /// Write each grid slice as EXR (every vector component, and validity)
    /// and a 16-bit PNG of the +Z irradiance magnitudes.
    #[arg(long)]
    pub grid: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
}

pub fn info(a: InfoArgs, g: &Global) -> CmdResult {
    let info = format::info::info(&a.file)?;
    let h = &info.header;
    let file_len = h.file_length;
    let overhead = info.header_and_toc_bytes;
    let frac = |b: u64| b as f64 / file_len.max(1) as f64;
    if g.json {
        let chunks: Vec<_> = info
            .toc
            .iter()
            .map(|e| {
                serde_json::json!({
                    "index": e.index,
                    "type": format::raw::kind_name(e.raw.kind),
                    "ident": e.raw.ident,
                    "required": e.raw.required(),
                    "codec": if e.raw.codec == format::raw::CODEC_ZSTD { "zstd" } else { "raw" },
                    "offset": e.raw.offset,
                    "stored_bytes": e.raw.stored_size,
                    "raw_bytes": e.raw.raw_size,
                    "crc32c": format!("{:08x}", e.raw.crc32c),
                })
            })
            .collect();
        let parts: Vec<_> = info
            .parts
            .iter()
            .map(|p| {
                serde_json::json!({
                    "part": p.kind.describe(),
                    "type": format::raw::kind_name(p.kind.code()),
                    "chunks": p.chunks,
                    "stored_bytes": p.stored_bytes,
                    "raw_bytes": p.raw_bytes,
                    "fraction_of_file": frac(p.stored_bytes),
                })
            })
            .collect();
        let out = serde_json::json!({
            "file": a.file,
            "version": format!("{}.{}", h.version_major, h.version_minor),
            "file_bytes": file_len,
            "header_and_toc_bytes": overhead,
            "parts": parts,
            "chunks": chunks,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    if g.quiet {
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: .ivga {}.{}, {} bytes, {} chunks",
        a.file.display(),
        h.version_major,
        h.version_minor,
        file_len,
        h.chunk_count
    );
    if let Some(m) = &info.metadata {
        println!(
            "  written by {}, units {}, origin {:?}",
            m.tool_version, m.units, m.origin
        );
    }
    println!(
        "  {:<22} {:>6} {:>12} {:>12} {:>7} {:>7}",
        "part", "chunks", "stored", "raw", "ratio", "share"
    );
    for p in &info.parts {
        println!(
            "  {:<22} {:>6} {:>12} {:>12} {:>6.2}x {:>6.1}%",
            p.kind.describe(),
            p.chunks,
            p.stored_bytes,
            p.raw_bytes,
            p.raw_bytes as f64 / p.stored_bytes.max(1) as f64,
            100.0 * frac(p.stored_bytes)
        );
    }
    println!(
        "  {:<22} {:>6} {:>12} {:>12} {:>7} {:>6.1}%",
        "header + toc",
        "",
        overhead,
        overhead,
        "",
        100.0 * frac(overhead)
    );
    Ok(ExitCode::SUCCESS)
}

pub fn verify(a: VerifyArgs, g: &Global) -> CmdResult {
    let v = format::info::verify(&a.file)?;
    let line = |f: &FormatError| format!("{}: {f}", a.file.display());
    let faults: Vec<String> = v.faults.iter().map(line).collect();
    let limits: Vec<String> = v.limits.iter().map(line).collect();
    report_faults(&a.file, &faults, &limits, v.chunks, g)?;
    Ok(if v.ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn report_faults(
    file: &Path,
    faults: &[String],
    limits: &[String],
    chunks: usize,
    g: &Global,
) -> anyhow::Result<()> {
    let ok = faults.is_empty() && limits.is_empty();
    if g.json {
        let out = serde_json::json!({
            "file": file,
            "ok": ok,
            "chunks": chunks,
            "faults": faults,
            "limits": limits,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for f in faults {
        eprintln!("ivga: fault: {f}");
    }
    for l in limits {
        eprintln!("ivga: limit: {l}");
    }
    if ok && !g.quiet {
        println!(
            "{}: ok ({chunks} chunks, structure and every CRC-32C checked)",
            file.display()
        );
    }
    Ok(())
}

pub fn extract(a: ExtractArgs, g: &Global) -> CmdResult {
    if a.mesh.is_none() && a.tiles.is_none() && a.grid.is_none() {
        return Err(super::Usage(
            "nothing to extract: give --mesh FILE.ply, --tiles DIR and/or --grid DIR".into(),
        )
        .into());
    }
    let Extracted { written, warnings } = format::extract::extract(&ExtractOptions {
        file: a.file,
        mesh: a.mesh,
        coordinates: if a.relative {
            MeshCoordinates::Relative
        } else {
            MeshCoordinates::Scan
        },
        tiles: a.tiles,
        gutter: a.gutter,
        grid: a.grid,
        force: a.force,
    })?;
    let notes = warnings;
    if written.is_empty() {
        // Exit 1: a run that wrote nothing did not do what it was asked.
        anyhow::bail!("nothing written: {}", notes.join("; "));
    }
    if g.json {
        let out = serde_json::json!({ "written": written, "warnings": notes });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for n in &notes {
            eprintln!("ivga: warning: {n}");
        }
        if !g.quiet {
            for w in &written {
                println!("wrote {}", w.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
