//! Shared fixtures of the simplification tests: analytic surfaces sampled
//! with exact normals, and the whole point-cloud path run on them.

#![allow(dead_code)]

use ivga::geom::bvh::Bvh;
use ivga::scan::{NormalSource, PointBatch};
use ivga::simplify::cluster::{Clusterer, Clustering, InputKind};
use ivga::simplify::quality::{QualityAccumulator, QualityReport};
use ivga::simplify::triangulate::{triangulate, Params, TriangulationStats};
use ivga::simplify::Mesh;

/// SplitMix64: a fixed-seed generator, so every run sees the same points.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

pub fn batch(positions: Vec<[f64; 3]>, normals: Option<Vec<[f32; 3]>>) -> PointBatch {
    let n = positions.len();
    let (normals, normal_source) = match normals {
        Some(v) => (v, vec![NormalSource::Measured; n]),
        None => (Vec::new(), Vec::new()),
    };
    PointBatch {
        positions,
        normals,
        normal_source,
        ..Default::default()
    }
}

/// `n` points drawn uniformly by area on a torus (major radius `big`,
/// minor `small`, axis z, centred at `offset`), with their exact normals.
/// Uniform by area: the angle around the tube is accepted with
/// probability `(big + small cos v) / (big + small)`, the area element.
pub fn torus(n: usize, big: f64, small: f64, offset: [f64; 3], seed: u64) -> PointBatch {
    let mut rng = Rng(seed);
    let mut pos = Vec::with_capacity(n);
    let mut nrm = Vec::with_capacity(n);
    let tau = std::f64::consts::TAU;
    while pos.len() < n {
        let u = rng.f64() * tau;
        let v = rng.f64() * tau;
        if rng.f64() * (big + small) > big + small * v.cos() {
            continue;
        }
        let r = big + small * v.cos();
        pos.push([
            offset[0] + r * u.cos(),
            offset[1] + r * u.sin(),
            offset[2] + small * v.sin(),
        ]);
        nrm.push([
            (v.cos() * u.cos()) as f32,
            (v.cos() * u.sin()) as f32,
            v.sin() as f32,
        ]);
    }
    batch(pos, Some(nrm))
}

/// The area of that torus, `4 pi^2 R r`.
pub fn torus_area(big: f64, small: f64) -> f64 {
    4.0 * std::f64::consts::PI * std::f64::consts::PI * big * small
}

pub struct PointRun {
    pub clustering: Clustering,
    pub mesh: Mesh,
    pub stats: TriangulationStats,
    pub quality: QualityReport,
}

/// Clusters, triangulates and measures `batches` with cells of `cell`.
pub fn run_points(batches: &[PointBatch], cell: f64) -> ivga::Result<PointRun> {
    let mut c = Clusterer::new(InputKind::Points, cell, None)?;
    for b in batches {
        c.add_points(b)?;
    }
    let clustering = c.finish()?;
    let (mesh, stats) = triangulate(&clustering, &Params::default())?;
    let bvh = Bvh::build(&mesh.positions, &mesh.triangles)?;
    let mut q = QualityAccumulator::new(&mesh, &bvh);
    for b in batches {
        q.add(b);
    }
    let quality = q.finish();
    Ok(PointRun {
        clustering,
        mesh,
        stats,
        quality,
    })
}
