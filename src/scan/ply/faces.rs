//! Face records -> triangles: polygons fan-triangulated, strips unrolled.
//!
//! Input: one record's index list and the declared vertex count. Output:
//! triangles appended to a [`FaceBatch`], or the record counted as
//! rejected. Memory: only the output. Runs on pipeline workers.
//!
//! A polygon `v0 v1 .. vk` becomes the fan `(v0, vi, vi+1)`, which keeps its
//! winding. A triangle strip (the `tristrips` element of the PLY spec's
//! examples, `-1` ending one strip and starting the next) becomes
//! `(vi, vi+1, vi+2)` for even `i` and `(vi+1, vi, vi+2)` for odd `i`, so
//! every triangle keeps the first one's orientation; triangles with a
//! repeated index are the zero-area joins writers use to stitch strips and
//! are left out. A record with fewer than three indices, or with an index
//! outside `0..vertex_count`, is dropped whole and counted.

use crate::error::Location;
use crate::scan::FaceBatch;

#[inline]
fn index(i: i64, vertex_count: u64) -> Option<u32> {
    // vertex_count <= u32::MAX + 1 is checked when the source is opened.
    (i >= 0 && (i as u64) < vertex_count).then_some(i as u32)
}

#[cold]
fn reject(out: &mut FaceBatch, at: Location) {
    out.rejected_faces += 1;
    out.first_reject.get_or_insert(at);
}

/// Appends the fan of polygon `idx`, or rejects it.
#[inline]
pub fn polygon(idx: &[i64], vertex_count: u64, out: &mut FaceBatch, at: impl FnOnce() -> Location) {
    if idx.len() < 3 || idx.iter().any(|&i| index(i, vertex_count).is_none()) {
        reject(out, at());
        return;
    }
    let v = |k: usize| idx.get(k).map_or(0, |&i| i as u32);
    let first = v(0);
    for k in 1..idx.len() - 1 {
        out.triangles.push([first, v(k), v(k + 1)]);
    }
}

/// Appends the triangles of strip record `idx` (`-1` restarts), or rejects
/// it.
pub fn strip(idx: &[i64], vertex_count: u64, out: &mut FaceBatch, at: impl FnOnce() -> Location) {
    let valid = idx
        .iter()
        .all(|&i| i == -1 || index(i, vertex_count).is_some());
    if idx.iter().filter(|&&i| i != -1).count() < 3 || !valid {
        reject(out, at());
        return;
    }
    for run in idx.split(|&i| i == -1) {
        for (k, w) in run.windows(3).enumerate() {
            let &[a, b, c] = w else { continue };
            let (a, b, c) = (a as u32, b as u32, c as u32);
            if a == b || b == c || a == c {
                continue;
            }
            out.triangles
                .push(if k % 2 == 0 { [a, b, c] } else { [b, a, c] });
        }
    }
}
