//! What a cell accumulates: a [`PointRecord`] (one point, relative to its
//! cell's centre) goes into the [`Cell`] record of its cell in a [`Cells`]
//! (quadric, position, normal and colour sums, counts), and
//! [`Cells::merge`] joins two clusterers' records. Memory: [`CELL_BYTES`]
//! per cell in `Cells::sums`, [`COLOR_BYTES`] more once a coloured point
//! arrives, and one map entry per cell that passed `2^32` points. A
//! `Cells` belongs to one thread (one clusterer, or one flush task of the
//! partitioned clusterer); both clusterers add a point through the same
//! [`Cells::add_point`], which is what keeps their sums bit-identical.
//!
//! [`CELL_BYTES`]: super::CELL_BYTES

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;

use crate::scan::{NormalSource, PointBatch};
use crate::simplify::quadric::{dot, Quadric};

use super::grid::CellKey;

/// What one occupied cell accumulates, all positions relative to the cell
/// centre: 128 bytes, two cache lines and aligned to them, so that adding a
/// point touches two lines (the 184-byte record this replaced, with its
/// colour sums inside, touched three or four, and made the walk of
/// [`Table::touch`] longer: docs/bench/simplify.md, "Figures behind the
/// constants"). What it leaves out lives beside it in
/// [`Cells`]: the colour sums, only for inputs with colours, and the high
/// halves of the counts, only past `2^32` points.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Cell {
    /// The quadric's `A` and `b` (see [`Quadric`]); its constant `c` is
    /// left out: no minimiser reads it.
    pub(super) a: [f64; 6],
    pub(super) b: [f64; 3],
    pub(super) pos_sum: [f64; 3],
    pub(super) normal_sum: [f64; 3],
    /// The low 32 bits of the point count and of the count of points (for
    /// meshes, faces) with a normal.
    pub(super) count: u32,
    pub(super) normal_count: u32,
}

impl Cell {
    /// [`Quadric::add_plane`] without `c`: the same bits.
    #[inline(always)]
    pub(super) fn add_plane(&mut self, n: [f64; 3], d: f64, w: f64) {
        crate::simplify::quadric::add_plane_terms(&mut self.a, &mut self.b, n, d, w);
    }

    /// The cell's quadric, with `c = 0` (minimisers ignore it).
    #[inline]
    pub(super) fn quadric(&self) -> Quadric {
        Quadric {
            a: self.a,
            b: self.b,
            c: 0.0,
        }
    }
}

/// One cell's colour sums (RGBA) and the number of points they hold.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ColorSum {
    sum: [u64; 4],
    count: u64,
}

/// The size of a [`ColorSum`] in bytes.
pub const COLOR_BYTES: usize = std::mem::size_of::<ColorSum>();

/// The cells of one clusterer (or one flush task): their [`Cell`] records,
/// indexed `0..len`, and what the records leave out.
#[derive(Debug, Default)]
pub(super) struct Cells {
    pub(super) sums: Vec<Cell>,
    /// Colour sums by cell: empty until the first coloured point (inputs
    /// without colours never allocate it), then grown to the records'
    /// capacity whenever a coloured point lands past its end; cells past
    /// its end have none.
    pub(super) colors: Vec<ColorSum>,
    /// The counts' high halves, `[points, with normals]` in units of
    /// `2^32`, by cell: written once per `2^32` points of one cell.
    carries: HashMap<usize, [u64; 2]>,
}

impl Cells {
    pub(super) fn with_capacity(n: usize) -> Self {
        Cells {
            sums: Vec::with_capacity(n),
            ..Cells::default()
        }
    }

    pub(super) fn len(&self) -> usize {
        self.sums.len()
    }

    /// Appends `n` empty cells.
    pub(super) fn grow(&mut self, n: usize) {
        self.sums.resize(self.sums.len() + n, Cell::default());
    }

    /// Adds one point to cell `i`: its plane quadric (when `plane` and it
    /// has a normal; Lindstrom 2000 for points with normals), and its
    /// position, normal and colour (`color`, when the record says it has
    /// one) to the sums.
    #[inline(always)]
    pub(super) fn add_point(&mut self, i: usize, p: &PointRecord, color: [u8; 4], plane: bool) {
        let Some(cell) = self.sums.get_mut(i) else {
            return;
        };
        let d = p.d.map(f64::from);
        let (count, wrapped) = cell.count.overflowing_add(1);
        cell.count = count;
        for a in 0..3 {
            cell.pos_sum[a] += d[a];
        }
        let mut normal_wrapped = false;
        if p.normal != [0.0; 3] {
            let n = p.normal.map(f64::from);
            if plane {
                cell.add_plane(n, dot(n, d), 1.0);
            }
            for a in 0..3 {
                cell.normal_sum[a] += n[a];
            }
            (cell.normal_count, normal_wrapped) = cell.normal_count.overflowing_add(1);
        }
        if wrapped | normal_wrapped {
            self.carry(i, [wrapped as u64, normal_wrapped as u64]);
        }
        if p.has_color() {
            self.add_color(i, color.map(u64::from), 1);
        }
    }

    /// Adds one face's plane quadric (weighted by its area) and its
    /// area-weighted normal to cell `i` (Lindstrom 2000, section 3).
    #[inline]
    pub(super) fn add_face(&mut self, i: usize, n: [f64; 3], d: f64, area: f64) {
        let Some(cell) = self.sums.get_mut(i) else {
            return;
        };
        cell.add_plane(n, d, area);
        for a in 0..3 {
            cell.normal_sum[a] += area * n[a];
        }
        let wrapped;
        (cell.normal_count, wrapped) = cell.normal_count.overflowing_add(1);
        if wrapped {
            self.carry(i, [0, 1]);
        }
    }

    /// Adds cell `j` of `other` to cell `i`.
    pub(super) fn merge(&mut self, i: usize, other: &Cells, j: usize) {
        let (Some(cell), Some(o)) = (self.sums.get(i).copied(), other.sums.get(j)) else {
            return;
        };
        let mut cell = cell;
        for k in 0..6 {
            cell.a[k] += o.a[k];
        }
        for k in 0..3 {
            cell.b[k] += o.b[k];
            cell.pos_sum[k] += o.pos_sum[k];
            cell.normal_sum[k] += o.normal_sum[k];
        }
        let counts = [
            self.count(i) + other.count(j),
            self.normal_count(i) + other.normal_count(j),
        ];
        (cell.count, cell.normal_count) = (counts[0] as u32, counts[1] as u32);
        if let Some(c) = self.sums.get_mut(i) {
            *c = cell;
        }
        let high = counts.map(|c| c >> 32);
        if high != [0, 0] {
            self.carries.insert(i, high);
        } else {
            self.carries.remove(&i);
        }
        if let Some(c) = other.colors.get(j).filter(|c| c.count > 0) {
            self.add_color(i, c.sum, c.count);
        }
    }

    /// Counts `2^32` more points (`[points, with normals]`) in cell `i`.
    #[cold]
    fn carry(&mut self, i: usize, wrapped: [u64; 2]) {
        let high = self.carries.entry(i).or_default();
        high[0] += wrapped[0];
        high[1] += wrapped[1];
    }

    /// Adds the colour sums of `count` points to cell `i`.
    fn add_color(&mut self, i: usize, sum: [u64; 4], count: u64) {
        if self.colors.len() <= i {
            let len = self.sums.capacity().max(i + 1);
            self.colors.resize(len, ColorSum::default());
        }
        if let Some(c) = self.colors.get_mut(i) {
            for a in 0..4 {
                c.sum[a] += sum[a];
            }
            c.count += count;
        }
    }

    #[inline]
    pub(super) fn count(&self, i: usize) -> u64 {
        let low = self.sums.get(i).map_or(0, |c| c.count as u64);
        low + (self.carries.get(&i).map_or(0, |h| h[0]) << 32)
    }

    #[inline]
    pub(super) fn normal_count(&self, i: usize) -> u64 {
        let low = self.sums.get(i).map_or(0, |c| c.normal_count as u64);
        low + (self.carries.get(&i).map_or(0, |h| h[1]) << 32)
    }

    /// Cell `i`'s mean colour, rounded to nearest (zero when it has none).
    #[inline]
    pub(super) fn mean_color(&self, i: usize) -> [u8; 4] {
        let c = self.colors.get(i).copied().unwrap_or_default();
        let n = c.count.max(1);
        c.sum.map(|s| ((s + n / 2) / n).min(255) as u8)
    }

    pub(super) fn any_color(&self) -> bool {
        self.colors.iter().any(|c| c.count > 0)
    }
}

/// One point on its way to its cell: exactly what [`Cells::add_point`]
/// reads (with the colour, kept beside it: see [`Inbox`]), so that a point
/// adds the same numbers whether it is added at once ([`Clusterer`]) or
/// later from a region's pending records. 32 bytes: two to a cache line.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PointRecord {
    /// The cell's key, low and high halves; bit 63 (unused by keys) set
    /// when the point has a colour.
    pub(super) key: [u32; 2],
    /// Position relative to the cell's centre, rounded to `f32` (within
    /// `2^-25` cell: the offset is at most half a cell) by both clusterers,
    /// so that they stay bit-identical. The sums stay `f64` (see the module
    /// documentation). Records of 36 bytes (now 32, the colour apart)
    /// instead of 48 (`f64`) cut the memory traffic of the partition, which
    /// writes every record once and reads it back once, by a quarter
    /// (docs/bench, the fused reader's section); an earlier version with the same rounding moved 273 of the
    /// statue's 182k mesh vertices by more than 1e-5 cell (the
    /// triangulation's choices; the same 11 beyond 1e-3 as the `f64` one).
    pub(super) d: [f32; 3],
    /// The unit normal, or zero when the point has none (the readers flag
    /// zero normals [`NormalSource::None`], so no unit normal reads as zero).
    pub(super) normal: [f32; 3],
}

const COLOR_BIT: u64 = 1 << 63;

impl PointRecord {
    #[inline(always)]
    pub(super) fn new(key: CellKey, d: [f64; 3], normal: Option<[f32; 3]>, color: bool) -> Self {
        PointRecord {
            key: {
                let k = key | if color { COLOR_BIT } else { 0 };
                [k as u32, (k >> 32) as u32]
            },
            d: d.map(|x| x as f32),
            normal: normal.unwrap_or_default(),
        }
    }

    #[inline(always)]
    pub(super) fn key(&self) -> CellKey {
        (self.key[0] as u64 | (self.key[1] as u64) << 32) & !COLOR_BIT
    }

    #[inline(always)]
    pub(super) fn has_color(&self) -> bool {
        self.key[1] as u64 & (COLOR_BIT >> 32) != 0
    }
}

/// Point `i`'s normal, when the batch has normals and this point has a
/// non-zero one (a [`PointRecord`] record writes "none" as zero).
#[inline(always)]
pub(super) fn point_normal(batch: &PointBatch, i: usize, has_n: bool) -> Option<[f32; 3]> {
    if !has_n || batch.normal_source.get(i) == Some(&NormalSource::None) {
        return None;
    }
    batch.normals.get(i).copied().filter(|n| *n != [0.0; 3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simplify::quadric::Quadric;

    /// `Cell::add_plane` is `Quadric::add_plane` bit for bit on `A` and
    /// `b`, for unit normals and for the area weights of mesh faces.
    #[test]
    fn cell_plane_sums_are_the_quadric_ones() {
        let (mut cell, mut q) = (Cell::default(), Quadric::default());
        for (k, w) in [1.0, 0.37, 12.5, 1e-6]
            .into_iter()
            .cycle()
            .take(400)
            .enumerate()
        {
            let t = k as f64 * 0.731;
            let n = [t.cos() * t.sin(), t.sin() * t.sin(), t.cos()];
            let d = (k as f64 * 0.17).sin() * 0.5;
            cell.add_plane(n, d, w);
            q.add_plane(n, d, w);
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&cell.quadric().a), bits(&q.a));
        assert_eq!(bits(&cell.quadric().b), bits(&q.b));
    }

    /// The 32-bit counts carry into the side table: a cell two points short
    /// of `2^32` that gets five more (three with normals) counts `2^32 + 3`
    /// points, and merges add the full counts.
    #[test]
    fn counts_carry_past_two_to_the_32() {
        let mut cells = Cells::default();
        cells.grow(2);
        cells.sums[0].count = u32::MAX - 1;
        cells.sums[0].normal_count = u32::MAX;
        let with = PointRecord::new(0, [0.0; 3], Some([0.0, 0.0, 1.0]), false);
        let without = PointRecord::new(0, [0.0; 3], None, false);
        for p in [with, without, with, without, with] {
            cells.add_point(0, &p, [0; 4], true);
        }
        let max = u32::MAX as u64;
        assert_eq!(cells.count(0), max + 4);
        assert_eq!(cells.normal_count(0), max + 3);
        let copy = Cells {
            sums: cells.sums.clone(),
            colors: Vec::new(),
            carries: cells.carries.clone(),
        };
        cells.merge(1, &copy, 0);
        cells.merge(1, &copy, 0);
        assert_eq!(cells.count(1), 2 * (max + 4));
        assert_eq!(cells.normal_count(1), 2 * (max + 3));
        // Merging an empty cell keeps the carried counts.
        cells.merge(0, &copy, 1);
        assert_eq!(cells.count(0), max + 4);
        assert_eq!(cells.normal_count(0), max + 3);
    }
}
