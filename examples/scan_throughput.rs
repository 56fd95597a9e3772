//! Streams one scan through `pipeline::run` and prints its throughput.
//!
//! Usage: `cargo run --release --example scan_throughput -- FILE [THREADS]`.
//! Input: any file `ivga::scan::open` reads. Output: one line with data
//! bytes, points, seconds and MB/s (10^6 bytes of span data per second,
//! headers excluded). Memory: the pipeline's window (see its docs); the sink
//! only counts. Threads: a rayon pool of THREADS (default: all cores).

use std::path::Path;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: scan_throughput FILE [THREADS]"))?;
    if let Some(threads) = args.next() {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads.parse()?)
            .build_global()?;
    }
    let source = ivga::scan::open(Path::new(&path), &ivga::scan::OpenOptions::default())?;
    let cfg = ivga::pipeline::Config::default();
    let stats = ivga::pipeline::run(
        source.as_ref(),
        &cfg,
        &ivga::pipeline::NoProgress,
        |_, _| Ok(()),
    )?;
    let secs = stats.elapsed.as_secs_f64();
    println!(
        "{path}: layout {} | {} bytes, {} points in {secs:.3} s: {:.1} MB/s on {} threads",
        source.info().layout,
        stats.data_bytes,
        stats.points,
        stats.data_bytes as f64 / secs / 1e6,
        rayon::current_num_threads()
    );
    Ok(())
}
