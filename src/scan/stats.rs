//! What a pass over a scan saw: counts, the exact f64 bounding box, normal
//! and colour coverage, rejected rows. Fed batch by batch by the pipeline's
//! consumer; O(1) memory.

use serde::Serialize;

use crate::error::Location;
use crate::scan::{Batch, NormalSource, Origin, Rejects};

/// Accumulated statistics of one or more passes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ScanStats {
    pub points: u64,
    pub triangles: u64,
    pub normals_measured: u64,
    pub normals_estimated: u64,
    pub normals_none: u64,
    pub colored: u64,
    /// Exact f64 bounds of the accepted points; `None` when there are none.
    pub bounds: Option<Bounds>,
    pub rejects: Rejects,
    pub rejected_faces: u64,
    /// The first rejected row or face, as text (`line 12` / `byte 4096`).
    pub first_reject: Option<String>,
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Bounds {
    pub fn origin(&self) -> Origin {
        Origin::centre_of(self.min, self.max)
    }
    pub fn extent(&self) -> [f64; 3] {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }
    pub fn union(&self, o: &Bounds) -> Bounds {
        let mut b = *self;
        for k in 0..3 {
            b.min[k] = b.min[k].min(o.min[k]);
            b.max[k] = b.max[k].max(o.max[k]);
        }
        b
    }
}

impl ScanStats {
    pub fn add(&mut self, batch: &Batch) {
        match batch {
            Batch::Points(p) => {
                let n = p.len() as u64;
                self.points += n;
                if p.has_normals() {
                    // Counted with comparisons, not a match, so that the
                    // loops vectorise: this runs on the pipeline's single
                    // consumer thread, for every point.
                    let flags = &p.normal_source;
                    let measured = flags
                        .iter()
                        .filter(|&&s| s == NormalSource::Measured)
                        .count() as u64;
                    let estimated = flags
                        .iter()
                        .filter(|&&s| s == NormalSource::Estimated)
                        .count() as u64;
                    self.normals_measured += measured;
                    self.normals_estimated += estimated;
                    self.normals_none += flags.len() as u64 - measured - estimated;
                } else {
                    self.normals_none += n;
                }
                if p.has_colors() {
                    self.colored += n;
                }
                if let Some(b) = bounds_of(&p.positions) {
                    self.bounds = Some(match &self.bounds {
                        Some(a) => a.union(&b),
                        None => b,
                    });
                }
                self.rejects.add(&p.rejects);
                self.note_reject(p.first_reject);
            }
            Batch::Faces(f) => {
                self.triangles += f.triangles.len() as u64;
                self.rejected_faces += f.rejected_faces;
                self.note_reject(f.first_reject);
            }
        }
    }

    /// Combines the statistics of another input.
    pub fn merge(&mut self, o: &ScanStats) {
        self.points += o.points;
        self.triangles += o.triangles;
        self.normals_measured += o.normals_measured;
        self.normals_estimated += o.normals_estimated;
        self.normals_none += o.normals_none;
        self.colored += o.colored;
        self.bounds = match (self.bounds, o.bounds) {
            (Some(a), Some(b)) => Some(a.union(&b)),
            (a, b) => a.or(b),
        };
        self.rejects.add(&o.rejects);
        self.rejected_faces += o.rejected_faces;
        if self.first_reject.is_none() {
            self.first_reject = o.first_reject.clone();
        }
    }

    fn note_reject(&mut self, at: Option<Location>) {
        if self.first_reject.is_none() {
            self.first_reject = at.map(|l| l.to_string());
        }
    }
}

/// Exact bounds of a slice of positions; NaN-free input is assumed (readers
/// reject NaN rows), and a NaN would only be ignored by `min`/`max`.
pub fn bounds_of(positions: &[[f64; 3]]) -> Option<Bounds> {
    let first = *positions.first()?;
    // Four points (twelve lanes) at a time, with `if a < b` selects (the
    // semantics of SSE's minpd/maxpd) rather than `f64::min`, whose NaN rule
    // keeps the loop scalar: 8x faster on the consumer thread.
    let mut lo = [0.0f64; 12];
    let mut hi = [0.0f64; 12];
    for k in 0..12 {
        lo[k] = first[k % 3];
        hi[k] = first[k % 3];
    }
    let blocks = positions.chunks_exact(4);
    let rest = blocks.remainder();
    for block in blocks {
        let mut v = [0.0f64; 12];
        for (j, p) in block.iter().enumerate() {
            v[3 * j..3 * j + 3].copy_from_slice(p);
        }
        for k in 0..12 {
            lo[k] = if v[k] < lo[k] { v[k] } else { lo[k] };
            hi[k] = if v[k] > hi[k] { v[k] } else { hi[k] };
        }
    }
    let mut min = first;
    let mut max = first;
    for k in 0..12 {
        let axis = k % 3;
        min[axis] = min[axis].min(lo[k]);
        max[axis] = max[axis].max(hi[k]);
    }
    for p in rest {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    Some(Bounds { min, max })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::PointBatch;

    #[test]
    fn bounds_are_exact_for_map_coordinates() {
        let p = vec![
            [665187.123456789, 5648349.5, 101.25],
            [665190.0, 5648340.25, 99.0],
        ];
        let b = bounds_of(&p).unwrap();
        assert_eq!(b.min, [665187.123456789, 5648340.25, 99.0]);
        assert_eq!(b.max, [665190.0, 5648349.5, 101.25]);
        let o = b.origin();
        let local = o.to_local(p[0]);
        let back = o.to_world(local);
        // Half an ulp of f32 at the half-extent (about 4.6 m) bounds the error.
        let bound = 4.7 * f32::EPSILON as f64;
        for k in 0..3 {
            assert!(
                (back[k] - p[0][k]).abs() <= bound,
                "{k}: {} vs {}",
                back[k],
                p[0][k]
            );
        }
    }

    #[test]
    fn blocked_bounds_equal_a_plain_scan() {
        for n in [1usize, 2, 3, 4, 5, 7, 8, 9, 33, 1000] {
            let p: Vec<[f64; 3]> = (0..n)
                .map(|i| {
                    let x = (i as f64 * 0.618_033_988_75).fract();
                    [x - 0.5, (x * 7.0).fract() * 1e6, -(x * 13.0).fract()]
                })
                .collect();
            let mut min = p[0];
            let mut max = p[0];
            for q in &p {
                for k in 0..3 {
                    min[k] = min[k].min(q[k]);
                    max[k] = max[k].max(q[k]);
                }
            }
            let b = bounds_of(&p).unwrap();
            assert_eq!((b.min, b.max), (min, max), "n = {n}");
        }
    }

    #[test]
    fn counts_normal_sources_and_rejects() {
        let mut s = ScanStats::default();
        let batch = PointBatch {
            first_row: 0,
            positions: vec![[0.0; 3], [1.0; 3], [2.0; 3]],
            normals: vec![[0.0, 0.0, 1.0], [0.0; 3], [1.0, 0.0, 0.0]],
            normal_source: vec![
                NormalSource::Measured,
                NormalSource::None,
                NormalSource::Estimated,
            ],
            colors: vec![],
            rejects: Rejects {
                nan: 2,
                ..Rejects::default()
            },
            first_reject: Some(Location::Line(7)),
        };
        s.add(&Batch::Points(batch));
        assert_eq!(s.points, 3);
        assert_eq!(
            (s.normals_measured, s.normals_estimated, s.normals_none),
            (1, 1, 1)
        );
        assert_eq!(s.rejects.rows_dropped(), 2);
        assert_eq!(s.first_reject.as_deref(), Some("line 7"));
        assert_eq!(s.bounds.unwrap().max, [2.0; 3]);
    }
}
