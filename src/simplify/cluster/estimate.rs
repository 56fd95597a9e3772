//! The cell size for a triangle count: [`cell_for_triangles`] takes a
//! sample of the scan's points (drawn evenly from the whole scan by the
//! caller) and returns the cell size that should give about the asked
//! number of triangles. Memory: one key set of at most the sample's size;
//! runs on the caller's thread.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::HashSet;
use std::hash::BuildHasherDefault;

use glam::DVec3;

use crate::error::{Error, Result};

use super::grid::{CellHasher, CellKey, Grid};

/// A cell size that should give about `target` triangles for the surface
/// sampled by `sample` (points drawn evenly from the whole scan).
///
/// A surface of area `S` occupies about `k S / h^2` cells of size `h`, and
/// a closed triangulated surface has two triangles per vertex (Euler), so
/// the count scales as `h^-2`. The occupancy is measured on the sample at a
/// probe size fine enough to see the surface's area but coarse enough that
/// the sample fills its cells (halving from a quarter of the diagonal while
/// the sample has at least 16 points per occupied cell), then
/// scaled to `h = h_probe sqrt(2 cells_probe / target)`.
pub fn cell_for_triangles(sample: &[[f64; 3]], target: u64) -> Result<f64> {
    if target == 0 {
        return Err(Error::Invalid("--triangles must be at least 1".into()));
    }
    let Some(&first) = sample.first() else {
        return Err(Error::Invalid(
            "no points to estimate a cell size from".into(),
        ));
    };
    let (mut lo, mut hi) = (first, first);
    for p in sample {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let diag = (DVec3::from(hi) - DVec3::from(lo)).length();
    if !diag.is_finite() {
        // Not coincident points but the opposite: an extent past f64
        // (one outlier at 1e300 does it).
        let far = |b: [f64; 3]| b.map(crate::error::short_number).join(", ");
        return Err(Error::Invalid(format!(
            "the points span from ({}) to ({}), too far for a cell size to be derived from a \
             triangle count (an outlier far from the rest?); remove it, or give --cell",
            far(lo),
            far(hi)
        )));
    }
    if diag <= 0.0 {
        return Err(Error::Invalid(
            "all points coincide: a cell size cannot be derived from a triangle count; give --cell"
                .into(),
        ));
    }
    let mut h = diag / 4.0;
    let mut cells;
    loop {
        let grid = Grid::new(lo, h)?;
        let mut set: HashSet<CellKey, BuildHasherDefault<CellHasher>> = HashSet::default();
        for &p in sample {
            set.insert(Grid::pack(grid.coords(p)?));
        }
        cells = set.len() as f64;
        if sample.len() as f64 / cells < 16.0 || h < diag / 4096.0 {
            break;
        }
        h *= 0.5;
    }
    Ok(h * (2.0 * cells / target as f64).sqrt())
}
