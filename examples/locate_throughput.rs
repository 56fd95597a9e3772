//! Locates the points of a scan against a baked asset's mesh, on one
//! thread, the way pass 2 of `ivga bake` does (points in spatial buckets of
//! 8192, each bucket sorted by grid cell, each cell's points located eight
//! at a time: `Querier::locate_group`), and prints the CPU time per point
//! of the location alone: the kernel of pass 2, measured apart from
//! parsing, routing and splatting.
//!
//! Usage: `cargo run --release --example locate_throughput -- ASSET SCAN
//! CELL [POINTS]`. Input: a baked asset (its mesh and tile pages give the
//! locator exactly as the bake built it), the scan it was baked from, the
//! mesh's cell size; the first POINTS points (default 6M: about 16 a
//! triangle on a 364k-triangle mesh) are put in Morton order and cut into
//! buckets of 8192. Output: one line with ns per point (thread CPU time),
//! the counts, and a checksum of the answers to compare variants by.
//! Memory: the points (24 bytes each) and the locator. Threads: the
//! pipeline parses on the rayon pool; location runs on the main thread.

use std::fs::File;
use std::path::Path;

use glam::Vec3;
use ivga::bake::locate::{Miss, PointGroup, Targets};
use ivga::bake::route::morton_key;
use ivga::format::{Asset, FileSource};
use ivga::scan::Batch;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = || anyhow::anyhow!("usage: locate_throughput ASSET SCAN CELL [POINTS]");
    let asset = args.next().ok_or_else(usage)?;
    let scan = args.next().ok_or_else(usage)?;
    let cell: f64 = args.next().ok_or_else(usage)?.parse()?;
    let want: usize = match args.next() {
        Some(n) => n.parse()?,
        None => 6_000_000,
    };
    let reader = Asset::open(FileSource::new(File::open(&asset)?)?)?;
    let meta = reader.metadata()?;
    let mesh = reader.mesh()?;
    let pages = reader
        .tile_pages()
        .into_iter()
        .map(|p| reader.tile_page(p))
        .collect::<Result<Vec<_>, _>>()?;
    let locator = ivga::bake::build::locator_for(&mesh, &pages, cell, 1.0)?;

    let source = ivga::scan::open(Path::new(&scan), &ivga::scan::OpenOptions::default())?;
    let o = meta.origin;
    let mut pts: Vec<([f32; 3], [f32; 3])> = Vec::with_capacity(want);
    ivga::pipeline::run(
        source.as_ref(),
        &ivga::pipeline::Config::default(),
        &ivga::pipeline::NoProgress,
        |_, b| {
            if let Batch::Points(p) = b {
                for (q, n) in p.positions.iter().zip(&p.normals) {
                    if pts.len() < want {
                        let r = [q[0] - o[0], q[1] - o[1], q[2] - o[2]];
                        pts.push((r.map(|x| x as f32), *n));
                    }
                }
            }
            Ok(())
        },
    )?;

    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in &mesh.positions {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    let scale = ((1u32 << 21) - 1) as f32 / (hi - lo).max_element();
    pts.sort_by_cached_key(|(p, _)| morton_key(Vec3::from(*p), lo, scale));

    // IVGA_REPEAT: times over the points (for profilers: the setup is then
    // a smaller share of the samples).
    let repeat: usize = std::env::var("IVGA_REPEAT")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(1);
    let cpu0 = thread_cpu_s();
    let (mut far, mut facing, mut seams, mut sum) = (0u64, 0u64, 0u64, 0u64);
    let mut q = locator.querier();
    let mut group = PointGroup::default();
    let mut out = [Targets::EMPTY; PointGroup::CAPACITY];
    for bucket in (0..repeat.max(1)).flat_map(|_| pts.chunks(8192)) {
        let order = locator.cell_order(bucket.iter().map(|(p, _)| *p));
        for run in order.chunk_by(|a, b| a.0 == b.0) {
            for part in run.chunks(PointGroup::CAPACITY) {
                group.clear();
                for &(_, i) in part {
                    let (p, n) = bucket[i as usize];
                    group.push(p, Some(n));
                }
                let answers = q.locate_group(part[0].0, &group, &mut out);
                for (a, t) in answers.iter().zip(&out).take(part.len()) {
                    match a {
                        Ok(()) => {
                            seams += t.seam_count as u64;
                            sum = sum.wrapping_mul(31).wrapping_add(u64::from(t.own.tri));
                            for s in &t.seams[..t.seam_count] {
                                sum = sum.wrapping_add(u64::from(s.tri) << 32);
                            }
                        }
                        Err(Miss::Far) => far += 1,
                        Err(Miss::Facing) => facing += 1,
                    }
                }
            }
        }
    }
    let cpu = thread_cpu_s() - cpu0;
    println!(
        "{} points: {:.1} ns a point (thread CPU), {far} too far, {facing} facing away, \
         {seams} seam targets, checksum {sum:016x}",
        pts.len(),
        cpu * 1e9 / (pts.len() * repeat.max(1)).max(1) as f64,
    );
    Ok(())
}

/// CPU seconds of the calling thread.
fn thread_cpu_s() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}
