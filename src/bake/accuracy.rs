//! How well the tiles keep the scan's normals: the angle, at every original
//! point, between the baked normal sampled at the point's projection and the
//! point's own normal (measured, estimated, or exact for generated scans).
//!
//! Input: an asset's mesh and pages (positions relative to `origin`), a
//! [`Locator`] over that mesh (the same rule the bake used), and a stream of
//! point batches. Output: an [`AngleReport`] for the baked normals and, as
//! baselines, for the interpolated vertex normals and the flat triangle
//! normals. Memory: three histograms of 18,000 bins (0.01 degree each;
//! percentiles are exact to that) and the caller's pages. Threads: each
//! batch is measured on the rayon pool.

use glam::Vec3;
use serde::Serialize;

use crate::format;
use crate::scan::{NormalSource, PointBatch};

use super::locate::Locator;
use crate::format::tiles::sample::TileSampler;

const BINS: usize = 18_000;
const BIN_DEG: f64 = 180.0 / BINS as f64;

/// A streaming histogram of angles in degrees.
#[derive(Debug, Clone)]
pub struct AngleHistogram {
    bins: Vec<u64>,
    sum: f64,
    count: u64,
    max: f64,
}

impl Default for AngleHistogram {
    fn default() -> Self {
        AngleHistogram {
            bins: vec![0; BINS],
            sum: 0.0,
            count: 0,
            max: 0.0,
        }
    }
}

impl AngleHistogram {
    pub fn add(&mut self, deg: f64) {
        let b = ((deg / BIN_DEG) as usize).min(BINS - 1);
        self.bins[b] += 1;
        self.sum += deg;
        self.count += 1;
        self.max = self.max.max(deg);
    }

    pub fn merge(&mut self, o: &AngleHistogram) {
        for (a, b) in self.bins.iter_mut().zip(&o.bins) {
            *a += b;
        }
        self.sum += o.sum;
        self.count += o.count;
        self.max = self.max.max(o.max);
    }

    /// The `q`-quantile (upper edge of its bin).
    pub fn quantile(&self, q: f64) -> f64 {
        let want = ((self.count as f64 * q).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= want {
                return (i + 1) as f64 * BIN_DEG;
            }
        }
        180.0
    }

    /// Fraction of angles at most `deg`.
    pub fn fraction_within(&self, deg: f64) -> f64 {
        let upto = ((deg / BIN_DEG) as usize).min(BINS);
        let n: u64 = self.bins[..upto].iter().sum();
        n as f64 / self.count.max(1) as f64
    }

    /// The statistics; of no angles, NaN (`null` in JSON) rather than the
    /// 180 degrees an empty histogram's quantiles would say.
    pub fn summary(&self) -> AngleStats {
        if self.count == 0 {
            return AngleStats {
                points: 0,
                mean_deg: f64::NAN,
                median_deg: f64::NAN,
                p95_deg: f64::NAN,
                p99_deg: f64::NAN,
                max_deg: f64::NAN,
                within_1deg: f64::NAN,
                within_5deg: f64::NAN,
            };
        }
        AngleStats {
            points: self.count,
            mean_deg: self.sum / self.count.max(1) as f64,
            median_deg: self.quantile(0.5),
            p95_deg: self.quantile(0.95),
            p99_deg: self.quantile(0.99),
            max_deg: self.max,
            within_1deg: self.fraction_within(1.0),
            within_5deg: self.fraction_within(5.0),
        }
    }
}

/// Summary of one set of angles, in degrees.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct AngleStats {
    pub points: u64,
    pub mean_deg: f64,
    pub median_deg: f64,
    pub p95_deg: f64,
    pub p99_deg: f64,
    pub max_deg: f64,
    pub within_1deg: f64,
    pub within_5deg: f64,
}

/// The angles of the baked normals, and of the two baselines.
#[derive(Debug, Clone, Serialize)]
pub struct AngleReport {
    pub baked: AngleStats,
    pub vertex_normals: AngleStats,
    pub flat: AngleStats,
    /// Points without a normal, or with no facing triangle in reach.
    pub skipped: u64,
}

/// Accumulates [`AngleReport`]s batch by batch.
pub struct AccuracyMeter<'a> {
    mesh: &'a format::Mesh,
    origin: [f64; 3],
    sampler: TileSampler<'a>,
    locator: &'a Locator,
    baked: AngleHistogram,
    vertex: AngleHistogram,
    flat: AngleHistogram,
    skipped: u64,
}

impl<'a> AccuracyMeter<'a> {
    pub fn new(
        mesh: &'a format::Mesh,
        origin: [f64; 3],
        pages: &'a [format::TilePage],
        locator: &'a Locator,
    ) -> Self {
        AccuracyMeter {
            mesh,
            origin,
            sampler: TileSampler::new(mesh, pages),
            locator,
            baked: AngleHistogram::default(),
            vertex: AngleHistogram::default(),
            flat: AngleHistogram::default(),
            skipped: 0,
        }
    }

    pub fn add(&mut self, p: &PointBatch) {
        use rayon::prelude::*;
        if !(p.has_normals() && p.normals.len() == p.len() && p.normal_source.len() == p.len()) {
            self.skipped += p.len() as u64;
            return;
        }
        let o = self.origin;
        let this = &*self;
        let parts: Vec<(AngleHistogram, AngleHistogram, AngleHistogram, u64)> = (0..p.len())
            .into_par_iter()
            .with_min_len(16_384)
            .fold(
                || {
                    (
                        AngleHistogram::default(),
                        AngleHistogram::default(),
                        AngleHistogram::default(),
                        0u64,
                        this.locator.querier(),
                    )
                },
                |(mut b, mut v, mut f, mut skipped, mut querier), i| {
                    if p.normal_source[i] == NormalSource::None {
                        return (b, v, f, skipped + 1, querier);
                    }
                    let q = p.positions[i];
                    let q = [
                        (q[0] - o[0]) as f32,
                        (q[1] - o[1]) as f32,
                        (q[2] - o[2]) as f32,
                    ];
                    let n = Vec3::from(p.normals[i]);
                    let Ok(t) = querier.locate(q, Some(p.normals[i])) else {
                        skipped += 1;
                        return (b, v, f, skipped, querier);
                    };
                    let tri = t.own.tri as usize;
                    let angle = |m: Option<[f32; 3]>| {
                        let m = Vec3::from(m.unwrap_or([0.0, 0.0, 1.0]));
                        f64::from(n.dot(m).clamp(-1.0, 1.0).acos()).to_degrees()
                    };
                    b.add(angle(this.sampler.normal(tri, t.own.u, t.own.v)));
                    v.add(angle(this.sampler.vertex_normal(tri, t.own.u, t.own.v)));
                    f.add(angle(Some(flat_normal(this.mesh, tri))));
                    (b, v, f, skipped, querier)
                },
            )
            .map(|(b, v, f, s, _)| (b, v, f, s))
            .collect();
        for (b, v, f, s) in parts {
            self.baked.merge(&b);
            self.vertex.merge(&v);
            self.flat.merge(&f);
            self.skipped += s;
        }
    }

    pub fn finish(&self) -> AngleReport {
        AngleReport {
            baked: self.baked.summary(),
            vertex_normals: self.vertex.summary(),
            flat: self.flat.summary(),
            skipped: self.skipped,
        }
    }
}

fn flat_normal(mesh: &format::Mesh, t: usize) -> [f32; 3] {
    let Some(tri) = mesh.triangles.get(t) else {
        return [0.0, 0.0, 1.0];
    };
    let p = tri.map(|i| Vec3::from(mesh.positions.get(i as usize).copied().unwrap_or_default()));
    (p[1] - p[0])
        .cross(p[2] - p[0])
        .normalize_or(Vec3::Z)
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles() {
        let mut h = AngleHistogram::default();
        for i in 0..1000 {
            h.add(i as f64 * 0.01);
        }
        let s = h.summary();
        assert_eq!(s.points, 1000);
        assert!((s.median_deg - 5.0).abs() <= 0.011, "{s:?}");
        assert!((s.p95_deg - 9.5).abs() <= 0.011, "{s:?}");
        assert!((s.within_1deg - 0.1).abs() < 1e-9);
        assert!((s.max_deg - 9.99).abs() < 1e-9);
        h.add(500.0);
        assert_eq!(h.quantile(1.0), 180.0);
    }
}
