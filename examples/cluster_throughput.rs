//! Streams one point scan through `ParallelClusterer::stream` (pass 1 of
//! `ivga simplify`; with `IVGA_GENERIC` set, through `pipeline::run` and
//! `ParallelClusterer::add_points`) and prints its throughput.
//!
//! Usage: `cargo run --release --example cluster_throughput -- FILE CELL [THREADS]`.
//! Input: any point file `ivga::scan::open` reads. Output: one line with
//! points, occupied cells, seconds and Mpoints/s. Memory: the pipeline's
//! window plus the clusterer's (see `simplify::cluster`). Threads: a rayon
//! pool of THREADS (default: all cores).

use std::path::Path;
use std::time::Instant;

use ivga::scan::Batch;
use ivga::simplify::cluster::ParallelClusterer;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = || anyhow::anyhow!("usage: cluster_throughput FILE CELL [THREADS]");
    let path = args.next().ok_or_else(usage)?;
    let cell: f64 = args.next().ok_or_else(usage)?.parse()?;
    if let Some(threads) = args.next() {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads.parse()?)
            .build_global()?;
    }
    let threads = rayon::current_num_threads();
    let source = ivga::scan::open(Path::new(&path), &ivga::scan::OpenOptions::default())?;
    let cfg = ivga::pipeline::Config::default();
    let start = Instant::now();
    let mut c = ParallelClusterer::new(cell, None, threads)?;
    if std::env::var_os("IVGA_GENERIC").is_some() {
        // The generic path, for comparison: parsed batches, partitioned
        // on the consumer's call.
        ivga::pipeline::run(
            source.as_ref(),
            &cfg,
            &ivga::pipeline::NoProgress,
            |_, b| match b {
                Batch::Points(p) => c.add_points(&p),
                Batch::Faces(_) => Ok(()),
            },
        )?;
    } else {
        c.stream(source.as_ref(), &cfg, &ivga::pipeline::NoProgress)?;
    }
    let clustering = c.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let points = clustering.stats.points;
    println!(
        "{path}: {points} points, {} cells in {secs:.3} s: {:.1} Mpoints/s on {threads} threads",
        clustering.stats.cells,
        points as f64 / secs / 1e6,
    );
    Ok(())
}
