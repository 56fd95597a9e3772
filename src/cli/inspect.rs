//! `ivga inspect FILE...`: parses the arguments, calls
//! [`ivga::scan::inspect::inspect`] (every input read through the streaming
//! pipeline) with a progress bar, and prints what each input holds, how
//! fast it was read and the peak memory.

use std::path::PathBuf;
use std::process::ExitCode;

use ivga::pipeline::{self, pass::Inputs};
use ivga::scan::inspect::{self, InspectReport};
use ivga::scan::stats::ScanStats;
use ivga::scan::OpenOptions;

use super::progress::{Mode, Plan, Stages};
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scans to read: .ply, .xyz/.pts/.txt/.csv, or a Stanford .conf set.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Column layout for text inputs, overriding detection
    /// (e.g. x,y,z,nx,ny,nz,r,g,b; `_` skips a column).
    #[arg(long)]
    pub columns: Option<String>,
    #[command(flatten)]
    pub tuning: PipelineArgs,
}

/// Pipeline knobs shared by the streaming subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct PipelineArgs {
    /// Size of one parallel work unit, in MiB (default 4; for the bake's
    /// pass 2, 1: see docs/bake.md).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub chunk_mib: Option<u64>,
    /// Work units in flight at most (memory bound: see `ivga::pipeline`);
    /// default 2 x threads + 2.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub window: Option<u64>,
}

impl PipelineArgs {
    /// The pipeline's defaults with the values given on the command line.
    pub fn config(&self) -> pipeline::Config {
        self.over(pipeline::Config::default())
    }

    /// `base` with the values given on the command line.
    pub fn over(&self, base: pipeline::Config) -> pipeline::Config {
        let mut cfg = base;
        if let Some(mib) = self.chunk_mib {
            cfg.chunk_bytes = (mib << 20) as usize;
        }
        if let Some(w) = self.window {
            cfg.window = w as usize;
        }
        cfg
    }
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let inputs = Inputs {
        paths: a.inputs.clone(),
        options: OpenOptions {
            columns: a.columns.clone(),
        },
    };
    let bars = Stages::new(
        &inputs,
        Plan::new(vec![ivga::pipeline::pass::Pass::Inspect]),
        Mode::detect(g.quiet, g.json),
    );
    let report = inspect::inspect(&inputs, &a.tuning.config(), &bars)?;
    if g.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !g.quiet {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(r: &InspectReport) {
    for input in &r.inputs {
        let i = &input.info;
        println!("{}", i.path.display());
        println!("  format      {:?}, {} bytes", i.encoding, i.file_bytes);
        for m in &i.members {
            println!(
                "  member      {} ({:?}, {} bytes)",
                m.path.display(),
                m.encoding,
                m.file_bytes
            );
        }
        for e in &i.elements {
            println!(
                "  element     {} x {}: {}",
                e.name,
                e.count,
                e.properties.join(", ")
            );
        }
        if !i.layout.is_empty() {
            println!("  layout      {}", i.layout);
        }
        print_stats(&input.stats, "  ");
        println!(
            "  read        {:.3} s, {:.1} MB/s",
            input.seconds,
            i.file_bytes as f64 / 1e6 / input.seconds.max(1e-9)
        );
    }
    if r.inputs.len() > 1 {
        println!("total");
        print_stats(&r.total, "  ");
    }
    println!(
        "throughput  {:.1} MB/s, {:.2} Mpoints/s ({} bytes in {:.3} s, {} threads, {} MiB spans, window {})",
        r.mb_per_s,
        r.mpoints_per_s,
        r.file_bytes,
        r.seconds,
        r.threads,
        r.chunk_bytes >> 20,
        r.window
    );
    if let Some(rss) = r.peak_rss_bytes {
        println!(
            "peak memory {:.1} MiB resident",
            rss as f64 / (1u64 << 20) as f64
        );
    }
}

fn print_stats(s: &ScanStats, pad: &str) {
    println!("{pad}points      {}", s.points);
    if s.triangles > 0 || s.rejected_faces > 0 {
        println!(
            "{pad}triangles   {} ({} faces rejected)",
            s.triangles, s.rejected_faces
        );
    }
    println!(
        "{pad}normals     {} measured, {} estimated, {} none",
        s.normals_measured, s.normals_estimated, s.normals_none
    );
    println!("{pad}colours     {}", s.colored);
    if let Some(b) = &s.bounds {
        println!(
            "{pad}bbox min    {:.9} {:.9} {:.9}",
            b.min[0], b.min[1], b.min[2]
        );
        println!(
            "{pad}bbox max    {:.9} {:.9} {:.9}",
            b.max[0], b.max[1], b.max[2]
        );
        let e = b.extent();
        println!("{pad}extent      {:.9} {:.9} {:.9}", e[0], e[1], e[2]);
    }
    let rj = &s.rejects;
    if rj.rows_dropped() > 0 || rj.bad_normals > 0 {
        println!(
            "{pad}rejected    {} rows ({}); {} bad normals{}",
            rj.rows_dropped(),
            rj.kinds(),
            rj.bad_normals,
            s.first_reject
                .as_ref()
                .map(|l| format!("; first at {l}"))
                .unwrap_or_default()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only the values given replace a command's own defaults (the bake's
    /// 1 MiB spans stay unless `--chunk-mib` is given).
    #[test]
    fn pipeline_args_override_only_what_is_given() {
        let base = pipeline::Config {
            chunk_bytes: 1 << 20,
            window: 7,
        };
        let none = PipelineArgs {
            chunk_mib: None,
            window: None,
        };
        let cfg = none.over(base.clone());
        assert_eq!((cfg.chunk_bytes, cfg.window), (1 << 20, 7));
        let given = PipelineArgs {
            chunk_mib: Some(8),
            window: Some(3),
        };
        let cfg = given.over(base);
        assert_eq!((cfg.chunk_bytes, cfg.window), (8 << 20, 3));
        assert_eq!(
            none.config().chunk_bytes,
            pipeline::Config::default().chunk_bytes
        );
    }
}
