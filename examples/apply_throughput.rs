//! Applies synthetic splats to normal-map accumulators the way pass 2 of
//! `ivga bake` does (`TileRange::apply_by_tile`, one bucket of triangles a
//! task, on the rayon pool), and prints the time per splat: the splat
//! application of pass 2, measured apart from everything else.
//!
//! Usage: `cargo run --release --example apply_throughput -- [TRIANGLES]
//! [SPLATS_PER_BUCKET] [ROUNDS]`. Input: none (the tiles, 9 to 29 texels
//! a side, and the splats, uniform in each triangle and a third of them
//! just outside an edge as seam splats are, come from a fixed seed).
//! Defaults: 360,000 triangles (about 1.7 GB of accumulators, as the
//! 20M-point statue's default bake), buckets of 300 triangles with 23,000
//! splats each (as there: 16,384 points, 1.42 own splats a point), 3
//! rounds over all buckets. Output: a line a round with ns per splat
//! (wall time x threads / splats).

use ivga::bake::layout::{Layout, Resolution};
use ivga::bake::tiles::{Channel, Splat, Tiles};
use rayon::prelude::*;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut arg = |d: usize| -> anyhow::Result<usize> {
        Ok(match args.next() {
            Some(a) => a.parse()?,
            None => d,
        })
    };
    let (triangles, per_bucket, rounds) = (arg(360_000)?, arg(23_000)?, arg(3)?);
    const BUCKET: usize = 300;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    // Legs of 9 to 29 texels of size 1.
    let legs: Vec<[f32; 2]> = (0..triangles)
        .map(|_| {
            let r = 9.0 + (rnd() * 20.0).floor();
            [r - 0.5, r - 0.5]
        })
        .collect();
    let layout = Layout::new(&legs, Resolution::TexelSize(1.0), 1 << 18)?;
    let mut tiles = Tiles::new(layout, Channel::Normal);
    let buckets: Vec<(u32, u32)> = (0..triangles.div_ceil(BUCKET))
        .map(|b| {
            let first = (b * BUCKET) as u32;
            (first, ((b + 1) * BUCKET).min(triangles) as u32)
        })
        .collect();
    // Each bucket's splats in random tile order (as located, by cell).
    let splats: Vec<Vec<Splat>> = buckets
        .iter()
        .map(|&(first, end)| {
            (0..per_bucket)
                .map(|_| {
                    let tri = first + ((rnd() * (end - first) as f32) as u32).min(end - first - 1);
                    let (mut u, mut v) = (rnd(), rnd());
                    if u + v > 1.0 {
                        (u, v) = (1.0 - u, 1.0 - v);
                    }
                    match (rnd() * 6.0) as u32 {
                        0 => u = -0.03 * rnd(),
                        1 => v = -0.03 * rnd(),
                        _ => {}
                    }
                    Splat {
                        tri,
                        u,
                        v,
                        value: [0.48, 0.6, 0.64],
                    }
                })
                .collect()
        })
        .collect();
    let n: usize = splats.iter().map(Vec::len).sum();
    let threads = rayon::current_num_threads();
    for round in 0..rounds {
        let t = std::time::Instant::now();
        let mut views = tiles.ranges_mut(&buckets);
        views
            .par_iter_mut()
            .zip(splats.par_iter())
            .for_each(|(view, s)| view.apply_by_tile(s));
        let s = t.elapsed().as_secs_f64();
        drop(views);
        println!(
            "round {round}: {:.1} ns a splat ({n} splats, {threads} threads, {s:.3} s)",
            s * 1e9 * threads as f64 / n as f64
        );
    }
    Ok(())
}
