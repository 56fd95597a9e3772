//! Streams one point scan through `ParallelClusterer::stream` (pass 1 of
//! `ivga simplify`; with `IVGA_GENERIC` set, through `pipeline::run` and
//! `ParallelClusterer::add_points`) and prints its throughput.
//!
//! Usage: `cargo run --release --example cluster_throughput -- FILE CELL [THREADS]`.
//! Input: any point file `ivga::scan::open` reads. Output: one line with
//! points, occupied cells, seconds (and their split between streaming and
//! the final flush and solve), Mpoints/s and a digest of the output. Memory: the pipeline's
//! window plus the clusterer's (see `simplify::cluster`). Threads: a rayon
//! pool of THREADS (default: all cores).

use std::hash::{Hash, Hasher};
use std::path::Path;
use std::time::Instant;

use ivga::scan::Batch;
use ivga::simplify::cluster::{Clustering, ParallelClusterer};

/// A hash of every bit of the clustering's output (SipHash with fixed
/// keys), so that two builds can be checked for identical pass-1 results.
fn digest(c: &Clustering) -> u64 {
    let mut h = std::hash::DefaultHasher::new();
    c.keys.hash(&mut h);
    for p in c.positions.iter().chain(&c.normals) {
        p.map(f32::to_bits).hash(&mut h);
    }
    c.colors.hash(&mut h);
    c.counts.hash(&mut h);
    c.stats.points_with_normals.hash(&mut h);
    h.finish()
}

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
    let streamed = start.elapsed().as_secs_f64();
    let clustering = c.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let points = clustering.stats.points;
    println!(
        "{path}: {points} points, {} cells in {secs:.3} s (stream {streamed:.3} s, \
         finish {:.3} s): {:.1} Mpoints/s on {threads} threads; digest {:016x}",
        clustering.stats.cells,
        secs - streamed,
        points as f64 / secs / 1e6,
        digest(&clustering),
    );
    Ok(())
}
