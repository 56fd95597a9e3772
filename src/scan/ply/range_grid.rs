//! Stanford raw range scans: the `range_grid` element and normals from it.
//!
//! Input: a PLY file with `element range_grid ROWS*COLS` (one list of 0 or
//! 1 vertex index per grid cell, row after row) and `obj_info num_rows` /
//! `num_cols` lines, as the Stanford 3D Scanning Repository's Cyberware
//! scans have. Output: the whole vertex element in memory, each point
//! without a file normal given one estimated from its grid neighbours
//! ([`NormalSource::Estimated`]), served as spans. Memory: the grid, `rows x
//! cols x 4` bytes, the points, `41` bytes each, and while estimating a list
//! of neighbour distances, `<= 2 x points x 8` bytes; grids of more than
//! [`MAX_CELLS`] cells are refused. Runs on the opening thread.
//!
//! How a normal is estimated: for a point `p` at cell `(r, c)` take its four
//! grid neighbours in one fixed rotational order (right, down, left, up);
//! for each consecutive pair `(a, b)` that both exist and lie within
//! `max_edge` of `p`, add the unit vector `(a - p) x (b - p)`; normalise the
//! sum. The fixed order gives every normal of a scan the same winding.
//! `max_edge` is 4 times the median distance between grid neighbours: a
//! surface sampled on a regular grid has neighbour distances of about
//! `spacing / cos(slope)`, so 4 times admits slopes up to ~75 degrees and
//! refuses the jumps across depth discontinuities (silhouettes), which would
//! otherwise tilt normals along every occluding contour. Finally the whole
//! scan is oriented towards the scanner: in Stanford range data the scanner
//! looks along -z from +z in the scan's own frame, so if the normals' mean z
//! is negative every estimated normal is flipped (one global decision, so
//! the winding stays consistent). A point with no usable neighbour pair
//! keeps no normal.

use glam::DVec3;

use crate::error::{Error, Location, Result};
use crate::scan::{ChunkSpan, NormalSource, PointBatch, Rejects};

use super::chunks::Walker;
use super::vertex::{unit, Drop, Dropped};
use super::{PlySource, Role};

/// The largest range grid ivga loads (64 Mi cells, a 256 MiB grid): far
/// beyond any triangulation scanner's image (the Cyberware 3030's is
/// 400 x 512).
pub const MAX_CELLS: u64 = 1 << 26;

const EMPTY: u32 = u32::MAX;

/// A range scan held in memory: kept rows in file order.
#[derive(Debug, Clone)]
pub struct RangeScan {
    positions: Vec<[f64; 3]>,
    normals: Vec<[f32; 3]>,
    normal_source: Vec<NormalSource>,
    colors: Vec<[u8; 4]>,
    /// Rows dropped while reading, in row order.
    dropped: Vec<Dropped>,
}

impl RangeScan {
    /// The slot of the first kept row at or after `row`.
    fn slot(&self, row: u64) -> usize {
        let before = self.dropped.partition_point(|d| d.row < row);
        (row as usize)
            .saturating_sub(before)
            .min(self.positions.len())
    }

    /// The batch of a vertex span, copied from memory.
    pub fn serve(&self, span: &ChunkSpan) -> PointBatch {
        let (r0, r1) = (
            span.first_record,
            span.first_record.saturating_add(span.records),
        );
        let (s0, s1) = (self.slot(r0), self.slot(r1).max(self.slot(r0)));
        let mut rejects = Rejects::default();
        let d0 = self.dropped.partition_point(|d| d.row < r0);
        let d1 = self.dropped.partition_point(|d| d.row < r1);
        let dropped = self.dropped.get(d0..d1).unwrap_or_default();
        for d in dropped {
            match d.why {
                Drop::Nan => rejects.nan += 1,
                Drop::Inf => rejects.inf += 1,
                Drop::ShortRow => rejects.short_rows += 1,
                Drop::BadNumber => rejects.bad_numbers += 1,
            }
        }
        PointBatch {
            first_row: r0,
            positions: self.positions.get(s0..s1).unwrap_or_default().to_vec(),
            normals: self.normals.get(s0..s1).unwrap_or_default().to_vec(),
            normal_source: self.normal_source.get(s0..s1).unwrap_or_default().to_vec(),
            colors: self.colors.get(s0..s1).unwrap_or_default().to_vec(),
            // Bad file normals were replaced by estimates at load and are
            // counted in the source's note, not here.
            rejects,
            first_reject: dropped.first().map(|d| d.at),
        }
    }
}

/// Loads the vertex and range grid elements of `src` and estimates normals;
/// returns the scan and a note for the report.
pub(super) fn load(src: &PlySource) -> Result<(RangeScan, String)> {
    let path = src.file.path();
    let elements = &src.header.elements;
    let mut grid_at = None;
    let mut vertex = None;
    for (i, role) in src.roles.iter().enumerate() {
        match role {
            Role::Vertex(layout) => vertex = Some((i, &**layout)),
            &Role::RangeGrid { list } => grid_at = grid_at.or(Some((i, list))),
            _ => {}
        }
    }
    let Some((gi, list)) = grid_at else {
        return Err(Error::Invalid("no range grid".into()));
    };
    let grid_element = elements
        .get(gi)
        .ok_or_else(|| Error::Invalid("no range grid".into()))?;
    let Some((vi, layout)) = vertex else {
        return Err(Error::parse(
            path,
            grid_element.at,
            "a vertex element for the range grid",
            "none",
        ));
    };
    let dim = |key: &str| -> Result<u64> {
        src.header
            .obj_info(key)
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| {
                Error::parse(
                    path,
                    grid_element.at,
                    format!("an obj_info {key} N line for the range grid"),
                    format!("{:?}", src.header.obj_info(key).unwrap_or("none")),
                )
            })
    };
    let (rows, cols) = (dim("num_rows")?, dim("num_cols")?);
    let cells = rows.saturating_mul(cols);
    if cells != grid_element.count {
        return Err(Error::parse(
            path,
            grid_element.at,
            format!("num_rows x num_cols = {rows} x {cols} range_grid cells"),
            format!("element range_grid {}", grid_element.count),
        ));
    }
    if cells > MAX_CELLS {
        return Err(Error::TooLarge {
            path: path.into(),
            at: grid_element.at,
            what: "range grid cells".into(),
            claimed: cells,
            limit: MAX_CELLS,
        });
    }
    let vertex_count = src.vertex_count;
    if vertex_count > u32::MAX as u64 {
        return Err(Error::Unsupported {
            path: path.into(),
            at: Location::File,
            what: format!("a range grid over {vertex_count} vertices (indices are 32-bit)"),
        });
    }

    // One span per element: the walker's target is unbounded.
    let all = vec![true; elements.len()];
    let mut vspan = None;
    let mut gspan = None;
    for span in Walker::new(src.data(), &all, usize::MAX) {
        let span = span?;
        if span.element == vi {
            vspan = Some(span);
        } else if span.element == gi {
            gspan = Some(span);
        }
    }

    let read = match &vspan {
        Some(span) => src.read_vertices(span, layout, true)?,
        None => super::vertex::Rows::new(
            0,
            0,
            layout.has_normals,
            layout.has_colors,
            src.header.origin,
        ),
    };
    let dropped = read.dropped.unwrap_or_default();
    let mut batch = read.batch;
    let n = batch.positions.len();
    if !layout.has_normals {
        batch.normals = vec![[0.0; 3]; n];
        batch.normal_source = vec![NormalSource::None; n];
    }
    let slot_of = |row: u64| -> Option<u32> {
        match dropped.binary_search_by_key(&row, |d| d.row) {
            Ok(_) => None,
            Err(before) => Some((row - before as u64) as u32),
        }
    };

    // Cells count was checked against MAX_CELLS and against the file size.
    let mut grid: Vec<u32> = Vec::with_capacity(cells as usize);
    let mut fault: Option<Error> = None;
    if let Some(span) = &gspan {
        src.read_lists(span, list, |_, at, items| {
            if fault.is_some() {
                return;
            }
            match items {
                [] => grid.push(EMPTY),
                &[i] if i >= 0 && (i as u64) < vertex_count => {
                    grid.push(slot_of(i as u64).unwrap_or(EMPTY))
                }
                &[i] => {
                    fault = Some(Error::parse(
                        path,
                        at,
                        format!("a vertex index below {vertex_count} in the range grid"),
                        i.to_string(),
                    ))
                }
                more => {
                    fault = Some(Error::parse(
                        path,
                        at,
                        "0 or 1 vertex index per range grid cell",
                        format!("{} indices", more.len()),
                    ))
                }
            }
        })?;
    }
    if let Some(e) = fault {
        return Err(e);
    }

    let bad_normals = batch.rejects.bad_normals;
    let est = estimate(
        &grid,
        rows as usize,
        cols as usize,
        &batch.positions,
        &mut batch.normals,
        &mut batch.normal_source,
    );
    let note =
        format!(
        "ivga: range grid {rows} x {cols}: normals estimated for {} points from grid neighbours \
         (max edge {:.3e} = 4 x median neighbour distance{}), {} points without usable neighbours, \
         {bad_normals} zero or non-finite file normals",
        est.estimated,
        est.max_edge,
        if est.flipped { ", flipped to face +z" } else { "" },
        est.isolated
    );
    Ok((
        RangeScan {
            positions: batch.positions,
            normals: batch.normals,
            normal_source: batch.normal_source,
            colors: batch.colors,
            dropped,
        },
        note,
    ))
}

/// What [`estimate`] did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Estimate {
    pub estimated: u64,
    pub isolated: u64,
    pub max_edge: f64,
    /// Whether the fixed winding pointed away from the scanner and every
    /// estimated normal was flipped.
    pub flipped: bool,
}

/// Estimates a normal for every gridded point whose source is not
/// [`NormalSource::Measured`]; `grid` holds slots into `pos` (or `EMPTY`).
pub fn estimate(
    grid: &[u32],
    rows: usize,
    cols: usize,
    pos: &[[f64; 3]],
    normals: &mut [[f32; 3]],
    source: &mut [NormalSource],
) -> Estimate {
    let cell = |r: usize, c: usize| -> Option<(usize, [f64; 3])> {
        if r >= rows || c >= cols {
            return None;
        }
        let s = *grid.get(r * cols + c)?;
        (s != EMPTY)
            .then(|| pos.get(s as usize).map(|&p| (s as usize, p)))
            .flatten()
    };
    let mut dists = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if let Some((_, p)) = cell(r, c) {
                for q in [cell(r, c + 1), cell(r + 1, c)].into_iter().flatten() {
                    dists.push((DVec3::from(q.1) - DVec3::from(p)).length());
                }
            }
        }
    }
    let mut out = Estimate::default();
    if dists.is_empty() {
        out.isolated = grid.iter().filter(|&&s| s != EMPTY).count() as u64;
        return out;
    }
    let mid = dists.len() / 2;
    let (_, median, _) = dists.select_nth_unstable_by(mid, f64::total_cmp);
    let max_edge = 4.0 * *median;
    drop(dists);
    out.max_edge = max_edge;

    let mut estimated = Vec::new();
    let mut sum_z = 0.0f64;
    for r in 0..rows {
        for c in 0..cols {
            let Some((slot, p)) = cell(r, c) else {
                continue;
            };
            if source.get(slot) == Some(&NormalSource::Measured) {
                continue;
            }
            let near = |q: Option<(usize, [f64; 3])>| {
                q.map(|q| DVec3::from(q.1) - DVec3::from(p)).filter(|d| {
                    let l = d.length();
                    l > 0.0 && l <= max_edge
                })
            };
            // Right, down, left, up: one rotational order for every point.
            let ring = [
                near(cell(r, c + 1)),
                near(cell(r + 1, c)),
                c.checked_sub(1).and_then(|c| near(cell(r, c))),
                r.checked_sub(1).and_then(|r| near(cell(r, c))),
            ];
            let mut n = DVec3::ZERO;
            for k in 0..4 {
                if let (Some(a), Some(b)) = (ring[k], ring[(k + 1) % 4]) {
                    let x = a.cross(b);
                    let l = x.length();
                    if l > 0.0 {
                        n += x / l;
                    }
                }
            }
            match (
                unit(n.to_array()),
                normals.get_mut(slot),
                source.get_mut(slot),
            ) {
                (Some(u), Some(dst), Some(src)) => {
                    *dst = u;
                    *src = NormalSource::Estimated;
                    sum_z += u[2] as f64;
                    estimated.push(slot);
                }
                _ => out.isolated += 1,
            }
        }
    }
    if sum_z < 0.0 {
        out.flipped = true;
        for &s in &estimated {
            if let Some(n) = normals.get_mut(s) {
                *n = [-n[0], -n[1], -n[2]];
            }
        }
    }
    out.estimated = estimated.len() as u64;
    out
}
