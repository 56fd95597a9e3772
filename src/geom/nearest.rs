//! Nearest-neighbour queries on a uniform hash grid.
//!
//! Input: a set of `n` points and a cell size `h`. Output: for a query point
//! and a radius `r`, the nearest point within `r` (or none). The points are
//! sorted by cell once; a query visits the `(2 ceil(r / h) + 1)^3` cells
//! around it (or every point, when that is fewer), so it costs a constant
//! when `r` is a small multiple of `h` and the points are about `h` apart
//! (surface samples: `O(1)` points per cell).
//!
//! Memory bound: `28 n` bytes (24 for the point, 4 for its index) plus
//! about `48` bytes per occupied cell for the hash table. Threads: building
//! runs on the caller's thread; queries take `&self` and may run on many
//! threads at once.

use std::collections::HashMap;

/// Points bucketed into cubes of side `cell`.
pub struct PointGrid {
    cell: f64,
    /// The points, reordered so that each cell's points are contiguous.
    points: Vec<[f64; 3]>,
    /// Caller's index of each reordered point.
    index: Vec<u32>,
    /// Cell -> range in `points`.
    cells: HashMap<[i64; 3], (u32, u32)>,
}

impl PointGrid {
    /// Buckets `points` (at most `u32::MAX` of them; more are ignored) into
    /// cubes of side `cell`. Non-finite points are left out. A `cell` that
    /// is not positive and finite is replaced by 1.
    pub fn new(points: &[[f64; 3]], cell: f64) -> PointGrid {
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        let mut keyed: Vec<([i64; 3], u32)> = points
            .iter()
            .take(u32::MAX as usize)
            .enumerate()
            .filter(|(_, p)| p.iter().all(|v| v.is_finite()))
            .map(|(k, p)| (key(*p, cell), k as u32))
            .collect();
        keyed.sort_unstable();
        let mut cells = HashMap::new();
        let mut start = 0usize;
        for k in 1..=keyed.len() {
            let boundary = match (keyed.get(k), keyed.get(start)) {
                (Some(a), Some(b)) => a.0 != b.0,
                _ => true,
            };
            if boundary {
                if let Some(first) = keyed.get(start) {
                    cells.insert(first.0, (start as u32, k as u32));
                }
                start = k;
            }
        }
        PointGrid {
            cell,
            // `i` enumerates `points`.
            points: keyed.iter().map(|&(_, i)| points[i as usize]).collect(),
            index: keyed.iter().map(|&(_, i)| i).collect(),
            cells,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `q` within distance `radius`, as (the caller's
    /// index, distance); `exclude` leaves one index out (the query point
    /// itself, when measuring spacing within one set).
    pub fn nearest(
        &self,
        q: [f64; 3],
        radius: f64,
        exclude: Option<usize>,
    ) -> Option<(usize, f64)> {
        // Written so that a NaN radius is refused too.
        if radius.is_nan() || radius < 0.0 || !q.iter().all(|v| v.is_finite()) {
            return None;
        }
        let reach = (radius / self.cell).ceil().min(1e6) as i64;
        let mut best: Option<(usize, f64)> = None;
        let mut best_d2 = radius * radius;
        let mut visit = |a: u32, b: u32| {
            // A cell's range lies in `points` and `index`, one entry per
            // keyed point each (`PointGrid::new`).
            let pts = &self.points[a as usize..b as usize];
            let ids = &self.index[a as usize..b as usize];
            for (p, &id) in pts.iter().zip(ids) {
                if exclude == Some(id as usize) {
                    continue;
                }
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                if d2 <= best_d2 {
                    best_d2 = d2;
                    best = Some((id as usize, d2));
                }
            }
        };
        let side = 2 * reach + 1;
        if side.saturating_mul(side).saturating_mul(side) >= self.cells.len() as i64 {
            // A radius this large relative to the cells: scanning every
            // point is cheaper than visiting the empty cells.
            visit(0, self.points.len() as u32);
        } else {
            let c = key(q, self.cell);
            for dx in -reach..=reach {
                for dy in -reach..=reach {
                    for dz in -reach..=reach {
                        let cell = [
                            c[0].saturating_add(dx),
                            c[1].saturating_add(dy),
                            c[2].saturating_add(dz),
                        ];
                        if let Some(&(a, b)) = self.cells.get(&cell) {
                            visit(a, b);
                        }
                    }
                }
            }
        }
        best.map(|(id, d2)| (id, d2.sqrt()))
    }
}

fn key(p: [f64; 3], cell: f64) -> [i64; 3] {
    // `as` saturates, so far-away points share the border cells instead of
    // overflowing.
    [
        (p[0] / cell).floor() as i64,
        (p[1] / cell).floor() as i64,
        (p[2] / cell).floor() as i64,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        let mut s = 12345u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1e6
        };
        let pts: Vec<[f64; 3]> = (0..2000).map(|_| [rnd(), rnd(), rnd()]).collect();
        let grid = PointGrid::new(&pts, 0.05);
        assert_eq!(grid.len(), pts.len());
        for _ in 0..300 {
            let q = [rnd(), rnd(), rnd()];
            let brute = pts
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    (
                        k,
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt(),
                    )
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((bk, bd)) = brute else {
                panic!("points exist")
            };
            match grid.nearest(q, 0.12, None) {
                Some((k, d)) => {
                    assert!((d - bd).abs() < 1e-15, "{d} vs {bd}");
                    assert!(k == bk || (d - bd).abs() < 1e-15);
                }
                None => assert!(bd > 0.12, "missed a neighbour at {bd}"),
            }
        }
    }

    #[test]
    fn exclude_skips_the_query_point() {
        let pts = [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [5.0, 5.0, 5.0]];
        let grid = PointGrid::new(&pts, 1.0);
        assert_eq!(grid.nearest(pts[0], 1.0, Some(0)).map(|h| h.0), Some(1));
        assert_eq!(grid.nearest(pts[0], 1.0, None).map(|h| h.0), Some(0));
        assert_eq!(grid.nearest(pts[2], 1.0, Some(2)), None);
        assert_eq!(grid.nearest([f64::NAN, 0.0, 0.0], 1.0, None), None);
        // Far beyond the grid, and with a huge radius: no overflow, a
        // linear scan.
        assert_eq!(grid.nearest([1e300, 0.0, 0.0], 1.0, None), None);
        assert_eq!(
            grid.nearest([1e10, 0.0, 0.0], f64::INFINITY, None)
                .map(|h| h.0),
            Some(2)
        );
    }
}
