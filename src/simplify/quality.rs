//! Quality of a low-resolution mesh against the original points.
//!
//! Input: the [`Mesh`], its [`Bvh`] and the original points, streamed as
//! [`PointBatch`]es (a second pass over the scan). Output: a
//! [`QualityReport`]. Memory: 8 bytes per triangle (normal agreement
//! counters) plus the topology pass's edge map (`~24` bytes per edge,
//! `36 t` bytes for `t` triangles); nothing per point. Threads: each batch
//! is split over the rayon pool.
//!
//! Sampling: measuring a point costs a nearest-triangle query and a ray
//! cast through the tree (about 2 Mpoints/s), several times what reading
//! it costs, so by default ([`QualitySample::DEFAULT`]) only a uniform
//! random sample of [`DEFAULT_SAMPLE_POINTS`] points is measured: point
//! `i` of the pass (file order) is kept when a hash of `i` and
//! [`SAMPLE_SEED`] falls below `n / M` of the hash range (Bernoulli
//! sampling: the same points on every run and thread count, about `n` of
//! them). A scan of at most `n` points is measured whole. The report says
//! how many points were measured of how many, and gives the standard error
//! of each point statistic (with the finite-population correction, so a
//! census has none); the max is the sample's max, a lower bound of the
//! scan's. [`QualitySample::All`] measures every point.
//!
//! Definitions (all distances in cells of size [`Mesh::cell`] and in world
//! units):
//! - *distance*: from each original point to the nearest point of the mesh;
//! - *normal disagreement*: a triangle disagrees when most of the original
//!   points whose nearest triangle it is, within one cell, have a normal
//!   more than 90 degrees from the triangle's (a flipped triangle);
//! - *overlapping layers*: from each original point within one cell of the
//!   mesh, a segment through the point along the nearest triangle's normal,
//!   one cell either side, is intersected with the mesh; hits on triangles
//!   facing the same way as the nearest one are counted once per distinct
//!   depth (hits closer than 1e-3 cell are one crossing, e.g. through a
//!   shared edge). Two or more such crossings are two layers of the same
//!   sheet of surface stacked within a cell: the overlap fraction is the
//!   fraction of points that see them. (A thin wall's far side faces the
//!   other way and is not counted.)

use std::collections::HashMap;
use std::hash::BuildHasherDefault;
use std::sync::atomic::{AtomicU32, Ordering};

/// Points per parallel task of [`QualityAccumulator::add`].
const CHUNK: usize = 4096;

/// Points the quality pass measures by default. A fraction's standard
/// error is at most `0.5 / sqrt(n)`: 2^20 points give at most 0.049
/// percentage points (95% interval +-0.096), finer than the report's
/// figures need, and cost about half a second at the tree's ~2 Mpoints/s
/// whatever the scan's size. A fixed count rather than a fraction: the
/// error depends on the sample's size, not on the scan's.
pub const DEFAULT_SAMPLE_POINTS: u64 = 1 << 20;

/// Seed of the sample's hash (recorded in the report): any fixed value
/// makes the asset reproducible; below 2^53 so that every JSON reader
/// holds it exactly.
pub const SAMPLE_SEED: u64 = 0x5eed_1f6a_c0de;

/// Which points the quality pass measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QualitySample {
    /// Every point (`--quality-sample all`).
    All,
    /// A uniform random sample of about this many points (all of them when
    /// the scan has no more).
    Points(u64),
}

impl QualitySample {
    pub const DEFAULT: QualitySample = QualitySample::Points(DEFAULT_SAMPLE_POINTS);
}

impl Default for QualitySample {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How the reported statistics were sampled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SampleInfo {
    /// Points the pass read (all of the scan's).
    pub points_total: u64,
    /// Sample size asked for; `None`: every point.
    pub requested: Option<u64>,
    /// Whether only a sample was measured (`points < points_total`).
    pub sampled: bool,
    /// Seed of the point hash ([`SAMPLE_SEED`]).
    pub seed: u64,
}

/// splitmix64's finaliser (Steele, Lea and Flood, "Fast splittable
/// pseudorandom number generators", OOPSLA 2014): a bijection of `u64`
/// whose outputs for consecutive inputs pass BigCrush.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Whether point `index` of the pass is in the sample of `threshold / 2^64`.
fn in_sample(index: u64, threshold: u64) -> bool {
    mix64(SAMPLE_SEED.wrapping_add(index.wrapping_mul(0x9e37_79b9_7f4a_7c15))) < threshold
}

use rayon::prelude::*;
use serde::Serialize;

use crate::geom::bvh::{Bvh, Ray};
use crate::geom::triangle::dot3;
use crate::scan::{NormalSource, PointBatch};
use crate::simplify::cluster::CellHasher;
use crate::simplify::Mesh;

/// Topology of a triangle mesh.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Topology {
    /// Edges used by exactly one triangle.
    pub boundary_edges: u64,
    /// Closed loops formed by the boundary edges.
    pub boundary_loops: u64,
    /// Edges used by three or more triangles.
    pub non_manifold_edges: u64,
    /// Edges used twice in the same direction (neighbours disagree on
    /// orientation).
    pub misoriented_edges: u64,
}

/// Undirected edge -> (uses a->b with a<b, uses b->a).
fn edge_uses(triangles: &[[u32; 3]]) -> HashMap<u64, (u32, u32), BuildHasherDefault<CellHasher>> {
    let mut m: HashMap<u64, (u32, u32), BuildHasherDefault<CellHasher>> = HashMap::default();
    m.reserve(triangles.len() * 3 / 2);
    for t in triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let e = m
                .entry(((a.min(b) as u64) << 32) | a.max(b) as u64)
                .or_insert((0, 0));
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    m
}

/// Counts boundary and non-manifold edges and the boundary loops.
pub fn topology(triangles: &[[u32; 3]]) -> Topology {
    let uses = edge_uses(triangles);
    let mut t = Topology::default();
    for &(f, b) in uses.values() {
        let n = f + b;
        if n == 1 {
            t.boundary_edges += 1;
        } else if n > 2 {
            t.non_manifold_edges += 1;
        }
        if f > 1 || b > 1 {
            t.misoriented_edges += 1;
        }
    }
    t.boundary_loops = boundary_loops(triangles).len() as u64;
    t
}

/// The boundary loops: chains of directed edges `a -> b` whose reverse no
/// triangle uses, followed head to tail. At a vertex where several loops
/// touch, the outgoing edges are taken in order of discovery, so the loop
/// count is exact and the split of touching loops arbitrary.
pub fn boundary_loops(triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let uses = edge_uses(triangles);
    let mut next: HashMap<u32, Vec<u32>, BuildHasherDefault<CellHasher>> = HashMap::default();
    let mut edges = 0usize;
    for t in triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
            if let Some(&(f, r)) = uses.get(&key) {
                if f + r == 1 {
                    next.entry(a).or_default().push(b);
                    edges += 1;
                }
            }
        }
    }
    let mut loops = Vec::new();
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    for s in starts {
        while let Some(b) = next.get_mut(&s).and_then(|v| v.pop()) {
            let mut lp = vec![s];
            let mut cur = b;
            // A chain can run at most `edges` steps.
            let mut steps = 0;
            while cur != s && steps <= edges {
                lp.push(cur);
                match next.get_mut(&cur).and_then(|v| v.pop()) {
                    Some(n) => cur = n,
                    None => break,
                }
                steps += 1;
            }
            loops.push(lp);
        }
    }
    loops
}

/// The figures `ivga build` prints and stores with the asset.
#[derive(Debug, Clone, Default, Serialize)]
pub struct QualityReport {
    pub vertices: u64,
    pub triangles: u64,
    pub cell: f64,
    pub points: u64,
    pub mean_distance_cells: f64,
    pub max_distance_cells: f64,
    pub mean_distance_world: f64,
    /// The max over the measured points: with a sample, the sample's max
    /// (a lower bound of the scan's).
    pub max_distance_world: f64,
    /// Standard error of `mean_distance_cells` (0 when every point was
    /// measured).
    pub mean_distance_se_cells: f64,
    /// Fraction of original points farther than one cell from the mesh.
    pub beyond_one_cell: f64,
    /// Standard error of `beyond_one_cell`.
    pub beyond_one_cell_se: f64,
    /// Fraction of triangles with nearby point normals that disagree with
    /// them (see the module documentation).
    pub normal_disagreement: f64,
    /// Triangles that no original point with a normal had as its nearest
    /// within one cell (not counted in `normal_disagreement`).
    pub triangles_without_points: u64,
    /// Fraction of points within one cell that see overlapping layers.
    pub overlap_fraction: f64,
    /// Standard error of `overlap_fraction`.
    pub overlap_fraction_se: f64,
    pub topology: Topology,
    /// `points` is how many were measured, of `sample.points_total`;
    /// `normal_disagreement` and `triangles_without_points` count the
    /// votes of the measured points only.
    pub sample: SampleInfo,
}

/// Streams original points against a mesh.
pub struct QualityAccumulator<'a> {
    mesh: &'a Mesh,
    bvh: &'a Bvh,
    tri_normals: Vec<[f32; 3]>,
    agree: Vec<AtomicU32>,
    disagree: Vec<AtomicU32>,
    sums: Sums,
    /// Points seen so far (the index of the next batch's first point).
    seen: u64,
    /// Keep point `i` when its hash is below this; `None`: keep all.
    threshold: Option<u64>,
    requested: Option<u64>,
}

#[derive(Default, Clone, Copy)]
struct Sums {
    points: u64,
    dist_sum: f64,
    dist_sq_sum: f64,
    dist_max: f64,
    beyond: u64,
    overlap_tested: u64,
    overlap: u64,
}

impl Sums {
    fn add(mut self, o: Sums) -> Sums {
        self.points += o.points;
        self.dist_sum += o.dist_sum;
        self.dist_sq_sum += o.dist_sq_sum;
        self.dist_max = self.dist_max.max(o.dist_max);
        self.beyond += o.beyond;
        self.overlap_tested += o.overlap_tested;
        self.overlap += o.overlap;
        self
    }
}

impl<'a> QualityAccumulator<'a> {
    pub fn new(mesh: &'a Mesh, bvh: &'a Bvh) -> Self {
        let t = mesh.triangles.len();
        QualityAccumulator {
            mesh,
            bvh,
            tri_normals: (0..t).map(|i| mesh.triangle_normal(i)).collect(),
            agree: (0..t).map(|_| AtomicU32::new(0)).collect(),
            disagree: (0..t).map(|_| AtomicU32::new(0)).collect(),
            sums: Sums::default(),
            seen: 0,
            threshold: None,
            requested: None,
        }
    }

    /// Measures `sample` of the `total` points the pass will stream (see
    /// the module documentation).
    pub fn sampled(mut self, sample: QualitySample, total: u64) -> Self {
        self.requested = match sample {
            QualitySample::All => None,
            QualitySample::Points(n) => Some(n),
        };
        self.threshold = match sample {
            QualitySample::Points(n) if n < total => {
                // floor(n / total x 2^64), below 2^64 since n < total.
                Some(((u128::from(n) << 64) / u128::from(total)) as u64)
            }
            _ => None,
        };
        self
    }

    pub fn add(&mut self, batch: &PointBatch) {
        let h = self.mesh.cell as f32;
        let o = self.mesh.origin;
        let has_n = batch.has_normals() && batch.normal_source.len() == batch.len();
        let this = &*self;
        let first = self.seen;
        // Sums per fixed chunk, added in chunk order: the floating-point
        // totals are then the same on every run, whatever the threads.
        let parts: Vec<Sums> = batch
            .positions
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut s = Sums::default();
                let mut hits = Vec::new();
                for (j, p) in chunk.iter().enumerate() {
                    let i = c * CHUNK + j;
                    if let Some(t) = this.threshold {
                        if !in_sample(first + i as u64, t) {
                            continue;
                        }
                    }
                    let q = [
                        (p[0] - o[0]) as f32,
                        (p[1] - o[1]) as f32,
                        (p[2] - o[2]) as f32,
                    ];
                    s.points += 1;
                    let Some(hit) = this.bvh.nearest(q, f32::INFINITY) else {
                        s.beyond += 1;
                        continue;
                    };
                    let d = (hit.dist2 as f64).sqrt();
                    s.dist_sum += d;
                    s.dist_sq_sum += d * d;
                    s.dist_max = s.dist_max.max(d);
                    if d > h as f64 {
                        s.beyond += 1;
                        continue;
                    }
                    // The tree is over this mesh: one normal per triangle.
                    let tn = this.tri_normals[hit.tri as usize];
                    if has_n
                        && batch
                            .normal_source
                            .get(i)
                            .is_some_and(|&n| n != NormalSource::None)
                    {
                        let agree = dot3(batch.normals[i], tn) >= 0.0;
                        let c = if agree { &this.agree } else { &this.disagree };
                        if let Some(c) = c.get(hit.tri as usize) {
                            c.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    if tn != [0.0; 3] {
                        s.overlap_tested += 1;
                        if this.layers(q, tn, h, &mut hits) >= 2 {
                            s.overlap += 1;
                        }
                    }
                }
                s
            })
            .collect();
        let s = parts.into_iter().fold(Sums::default(), Sums::add);
        self.sums = self.sums.add(s);
        self.seen += batch.len() as u64;
    }

    /// Distinct same-facing crossings of the segment `q +- h n`.
    fn layers(
        &self,
        q: [f32; 3],
        n: [f32; 3],
        h: f32,
        hits: &mut Vec<crate::geom::bvh::RayHit>,
    ) -> usize {
        let ray = Ray {
            origin: [q[0] - h * n[0], q[1] - h * n[1], q[2] - h * n[2]],
            dir: n,
        };
        self.bvh.all_hits(&ray, 2.0 * h, hits);
        let mut ts: Vec<f32> = hits
            .iter()
            .filter(|r| dot3(self.tri_normals[r.tri as usize], n) > 0.0)
            .map(|r| r.t)
            .collect();
        ts.sort_by(f32::total_cmp);
        let mut layers = 0;
        let mut last = f32::NEG_INFINITY;
        for t in ts {
            if t - last > 1e-3 * h {
                layers += 1;
                last = t;
            }
        }
        layers
    }

    pub fn finish(self) -> QualityReport {
        let s = self.sums;
        let h = self.mesh.cell;
        let mut with_points = 0u64;
        let mut disagreeing = 0u64;
        for (a, d) in self.agree.iter().zip(&self.disagree) {
            let (a, d) = (a.load(Ordering::Relaxed), d.load(Ordering::Relaxed));
            if a + d > 0 {
                with_points += 1;
                if d > a {
                    disagreeing += 1;
                }
            }
        }
        let t = self.mesh.triangles.len() as u64;
        let mean = if s.points > 0 {
            s.dist_sum / s.points as f64
        } else {
            0.0
        };
        let total = self.seen;
        // The sampling error of a mean of `n` of `total` values of
        // variance `var` (Cochran, "Sampling Techniques", 3rd ed., eq. 2.12,
        // with the finite-population correction `1 - n / total`: zero for
        // a census). Bernoulli sampling makes `n` random too; conditioned
        // on `n` the formula holds.
        let fpc = if total > 0 {
            (1.0 - s.points as f64 / total as f64).max(0.0)
        } else {
            0.0
        };
        let se = |var: f64, n: u64| {
            if n < 2 {
                return 0.0;
            }
            (var.max(0.0) / (n - 1) as f64 * fpc).sqrt()
        };
        let frac = |k: u64, n: u64| if n > 0 { k as f64 / n as f64 } else { 0.0 };
        let dist_var = if s.points > 0 {
            s.dist_sq_sum / s.points as f64 - mean * mean
        } else {
            0.0
        };
        let beyond = frac(s.beyond, s.points);
        let overlap = frac(s.overlap, s.overlap_tested);
        QualityReport {
            vertices: self.mesh.positions.len() as u64,
            triangles: t,
            cell: h,
            points: s.points,
            mean_distance_cells: mean / h,
            max_distance_cells: s.dist_max / h,
            mean_distance_world: mean,
            max_distance_world: s.dist_max,
            mean_distance_se_cells: se(dist_var, s.points) / h,
            beyond_one_cell: beyond,
            beyond_one_cell_se: se(beyond * (1.0 - beyond), s.points),
            normal_disagreement: if with_points > 0 {
                disagreeing as f64 / with_points as f64
            } else {
                0.0
            },
            triangles_without_points: t - with_points,
            overlap_fraction: overlap,
            overlap_fraction_se: se(overlap * (1.0 - overlap), s.overlap_tested),
            topology: topology(&self.mesh.triangles),
            sample: SampleInfo {
                points_total: total,
                requested: self.requested,
                sampled: s.points < total,
                seed: SAMPLE_SEED,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::PointBatch;

    /// The unit square at z = 0 in two triangles, cells of 0.01.
    fn square() -> Mesh {
        Mesh {
            origin: [0.0; 3],
            cell: 0.01,
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            normals: vec![[0.0, 0.0, 1.0]; 4],
            colours: Vec::new(),
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    /// `n` points over the square's interior, at heights uniform in
    /// `+-1.5` cells: distances uniform in `[0, 1.5]` cells (mean 0.75, a
    /// third beyond one cell).
    fn points(n: usize) -> Vec<[f64; 3]> {
        let u = |i: usize, k: u64| (mix64(i as u64 * 3 + k) >> 11) as f64 / (1u64 << 53) as f64;
        (0..n)
            .map(|i| {
                [
                    0.01 + 0.98 * u(i, 0),
                    0.01 + 0.98 * u(i, 1),
                    0.015 * (2.0 * u(i, 2) - 1.0),
                ]
            })
            .collect()
    }

    fn measure(pts: &[[f64; 3]], sample: QualitySample, split: usize) -> QualityReport {
        let mesh = square();
        let bvh = Bvh::build(&mesh.positions, &mesh.triangles).unwrap();
        let mut q = QualityAccumulator::new(&mesh, &bvh).sampled(sample, pts.len() as u64);
        for part in pts.chunks(split) {
            q.add(&PointBatch {
                positions: part.to_vec(),
                ..Default::default()
            });
        }
        q.finish()
    }

    #[test]
    fn a_census_has_no_sampling_error() {
        let pts = points(20_000);
        let all = measure(&pts, QualitySample::All, 7_000);
        // A sample as large as the scan is the scan.
        let same = measure(&pts, QualitySample::Points(20_000), 7_000);
        assert_eq!(all.points, 20_000);
        assert!(!all.sample.sampled && !same.sample.sampled);
        assert_eq!(all.mean_distance_se_cells, 0.0);
        assert_eq!(all.beyond_one_cell_se, 0.0);
        assert_eq!(all.mean_distance_cells, same.mean_distance_cells);
        assert!((all.mean_distance_cells - 0.75).abs() < 0.02, "{all:?}");
    }

    #[test]
    fn a_sample_agrees_with_the_census_within_its_standard_error() {
        let pts = points(200_000);
        let all = measure(&pts, QualitySample::All, 50_000);
        let n = 10_000u64;
        let s = measure(&pts, QualitySample::Points(n), 50_000);
        assert!(s.sample.sampled);
        assert_eq!(s.sample.points_total, 200_000);
        // Binomial(200000, n / 200000): within 5 standard deviations.
        let sd = (n as f64 * (1.0 - n as f64 / 2e5)).sqrt();
        assert!(
            (s.points as f64 - n as f64).abs() < 5.0 * sd,
            "{}",
            s.points
        );
        // Uniform distances on [0, 1.5] cells: sd 1.5 / sqrt(12), times
        // the finite-population correction.
        let se =
            1.5 / 12f64.sqrt() / (s.points as f64).sqrt() * (1.0 - s.points as f64 / 2e5).sqrt();
        assert!((s.mean_distance_se_cells / se - 1.0).abs() < 0.05, "{s:?}");
        assert!((s.mean_distance_cells - all.mean_distance_cells).abs() < 4.0 * se);
        let p = all.beyond_one_cell;
        assert!((p - 1.0 / 3.0).abs() < 0.01, "{p}");
        assert!(
            (s.beyond_one_cell - p).abs() < 4.0 * s.beyond_one_cell_se,
            "{s:?}"
        );
        assert!(s.max_distance_cells <= all.max_distance_cells);
    }

    #[test]
    fn the_sample_is_the_same_whatever_the_batches() {
        let pts = points(100_000);
        let a = measure(&pts, QualitySample::Points(5_000), 100_000);
        let b = measure(&pts, QualitySample::Points(5_000), 4_097);
        assert_eq!(a.points, b.points);
        assert_eq!(a.max_distance_cells, b.max_distance_cells);
        // The same points, summed in another order.
        assert!((a.mean_distance_cells - b.mean_distance_cells).abs() < 1e-12);
    }
}
