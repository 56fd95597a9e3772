//! Uniform vertex clustering with error quadrics, streaming (Lindstrom
//! 2000, "Out-of-core simplification of large polygonal models").
//!
//! Input: [`PointBatch`](crate::scan::PointBatch)es (and, for mesh inputs,
//! [`FaceBatch`](crate::scan::FaceBatch)es after the
//! vertices), fed in file order by one thread. Output: a [`Clustering`]:
//! one representative per occupied grid cell (the minimiser of the cell's
//! quadric, kept inside the cell for point clouds, within
//! [`MESH_BOUND_CELLS`] of its centre for meshes), its normal, colour and point count, and
//! for mesh inputs the faces whose three vertices fell in three different
//! cells (Lindstrom's topology rule).
//!
//! Memory: `cells x` [`BYTES_PER_CELL`] (192: the 128-byte cell record, 40
//! bytes of colour sums, its 8-byte key and at most 16 bytes of index; 152
//! for inputs without colours, which allocate no colour sums), at most
//! twice that while the table grows, independent of the number of points. The partitioned
//! [`ParallelClusterer`] (point inputs) adds a fixed
//! [`pending_bytes`]`(window, span records, threads)` of points waiting for
//! their cells (its spans are partitioned as they are decoded, so the
//! pipeline holds no batches) and at most `1024 x 31` unused records in
//! partly filled blocks. Mesh inputs add 16 bytes per input vertex (its cell
//! index and its `f32` position, needed by the face quadrics because faces
//! arrive after all vertices) and 16 bytes per surviving face (the
//! de-duplication set).
//!
//! Threads: [`Clusterer`] runs on the caller's thread; [`Clusterer::merge`]
//! joins clusterers filled on other threads over the same [`Grid`] (point
//! inputs only). [`ParallelClusterer`] partitions each span on the rayon
//! worker that decodes it and flushes on `threads` rayon tasks that share
//! no cell.
//!
//! Precision: a cell is named by integer coordinates relative to an `f64`
//! grid origin, and each cell's sums are kept in `f64` relative to the
//! cell's own centre, so map coordinates (1e6 m offsets) cost nothing: the
//! only rounding is `p - origin` in f64 (`|p| * 2^-53`). The sums stay
//! `f64`: a cell may hold millions of points (a scan's dense spot, or a
//! whole scan at a coarse cell), and an `f32` sum of `n` terms loses
//! `n 2^-24` relative, a visible fraction of a cell at `n = 10^5`.
//!
//! The files, by concern: `grid` names cells (the [`Grid`], packed keys,
//! their hasher, the hot-loop locator); `cells` is what a cell accumulates
//! and the record a point brings to it; `sequential` the one-thread
//! [`Clusterer`] (meshes, and points where no pool is wanted); `inbox`,
//! `table` and `parallel` the partitioned [`ParallelClusterer`] (its span
//! parts, its small cell tables, its flush); `estimate` the cell size for a
//! triangle count. This file holds what they share: the output
//! ([`Clustering`]) and the quadric minimisation that fills it.

mod cells;
mod estimate;
mod grid;
mod inbox;
mod parallel;
mod sequential;
mod table;

pub use cells::COLOR_BYTES;
pub use estimate::cell_for_triangles;
pub use grid::{CellHasher, CellKey, CellMap, Grid, AXIS_BITS, AXIS_HALF_RANGE};
pub use inbox::SpanPart;
pub use parallel::{
    part_records, pending_bytes, stream_parts, ParallelClusterer, FLUSH_RECORDS, PENDING_BYTES,
    REGIONS, REGION_PENDING, TABLES,
};
pub use sequential::Clusterer;

use crate::scan::Rejects;
use crate::simplify::quadric::{dot, Quadric, MESH_PSEUDO_INVERSE_EPS, PSEUDO_INVERSE_EPS};
use cells::{Cell, Cells};

/// How far (in cells, on each axis, from its cell's centre) a mesh cell's
/// representative may lie. A point cloud's stays inside its cell (noise
/// must not move it into a neighbour's); a mesh's quadric minimiser is
/// Lindstrom's point on the surface, which for a cell that a feature only
/// grazes lies outside the cell: clamping it to the cell raised the mean
/// error on Lucy markedly (docs/bench/simplify.md, "Figures behind the
/// constants"). The bound only guards against a badly conditioned quadric.
pub const MESH_BOUND_CELLS: f64 = 2.0;

/// The size of a [`Cell`] record in bytes.
pub const CELL_BYTES: usize = std::mem::size_of::<Cell>();
/// Bytes per occupied cell once the table is built, at most: the record,
/// its colour sums ([`COLOR_BYTES`], only for inputs with colours), its key
/// in the key list and its index: a hash slot of [`Clusterer`]
/// (`(8 + 4) / 0.875` rounded up plus one control byte: 15), or the
/// `u32` slots of a [`ParallelClusterer`] table, between a quarter and half
/// full (at most 16).
pub const BYTES_PER_CELL: usize = CELL_BYTES + COLOR_BYTES + 8 + 16;

/// Whether the input is a point cloud (plane quadric per point with a
/// normal) or a mesh (area-weighted face quadrics, Lindstrom's topology).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    Points,
    Mesh,
}

/// Counts of what a clustering saw, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ClusterStats {
    pub points: u64,
    pub points_with_normals: u64,
    pub cells: u64,
    pub faces_in: u64,
    /// Faces whose three vertices fall in three different cells, before
    /// de-duplication.
    pub faces_surviving: u64,
    /// Faces that referred to a vertex row that was never delivered.
    pub faces_rejected: u64,
    /// Point rows the readers dropped (a NaN or infinite coordinate, a
    /// damaged text row), and rows kept without their bad normal.
    pub rejects: Rejects,
}

/// The representatives of a finished clustering, indexed like its cells.
#[derive(Debug, Clone)]
pub struct Clustering {
    pub grid: Grid,
    pub kind: InputKind,
    pub keys: Vec<CellKey>,
    /// Representative positions relative to `grid.origin` (f32: see
    /// [`crate::scan::Origin`] for the precision bound).
    pub positions: Vec<[f32; 3]>,
    /// Unit mean normal of the cell's points (or faces); zero when none.
    pub normals: Vec<[f32; 3]>,
    /// Mean colour; empty when no point had a colour.
    pub colors: Vec<[u8; 4]>,
    pub counts: Vec<u64>,
    /// Mesh inputs: surviving faces, as cell indices, de-duplicated.
    pub faces: Vec<[u32; 3]>,
    pub stats: ClusterStats,
}

impl Clustering {
    /// `n` cells' outputs, zeroed, to be filled in place; `colors` only
    /// when `any_color`; `stats` with its cell count set to `n`.
    fn zeroed(
        grid: Grid,
        kind: InputKind,
        keys: Vec<CellKey>,
        n: usize,
        any_color: bool,
        stats: ClusterStats,
    ) -> Clustering {
        Clustering {
            grid,
            kind,
            keys,
            positions: vec![[0.0; 3]; n],
            normals: vec![[0.0; 3]; n],
            colors: vec![[0; 4]; if any_color { n } else { 0 }],
            counts: vec![0; n],
            faces: Vec::new(),
            stats: ClusterStats {
                cells: n as u64,
                ..stats
            },
        }
    }
}

/// The representative, normal, colour and count of each of `cells` (named
/// by `keys`), in their order; `colors` is filled only when `any_color`
/// (colourless cells then read as zero). Stats other than `cells` are zero.
fn representatives(
    kind: InputKind,
    grid: Grid,
    cells: &Cells,
    keys: Vec<CellKey>,
    any_color: bool,
) -> Clustering {
    let n = cells.len();
    let mut out = Clustering::zeroed(grid, kind, keys, n, any_color, ClusterStats::default());
    let to = Represented {
        positions: &mut out.positions,
        normals: &mut out.normals,
        colors: &mut out.colors,
        counts: &mut out.counts,
    };
    to.fill(kind, grid, cells, 0..n, &out.keys);
    out
}

/// Where [`Represented::fill`] writes the representatives of a run of
/// cells: slices of a [`Clustering`]'s vectors, `colors` empty when no
/// cell has a colour.
struct Represented<'a> {
    positions: &'a mut [[f32; 3]],
    normals: &'a mut [[f32; 3]],
    colors: &'a mut [[u8; 4]],
    counts: &'a mut [u64],
}

impl<'a> Represented<'a> {
    /// The first `n` cells' slices, and the rest.
    fn split(self, n: usize) -> (Represented<'a>, Represented<'a>) {
        let (p, p2) = self.positions.split_at_mut(n.min(self.positions.len()));
        let (m, m2) = self.normals.split_at_mut(n.min(self.normals.len()));
        let (c, c2) = self.colors.split_at_mut(n.min(self.colors.len()));
        let (k, k2) = self.counts.split_at_mut(n.min(self.counts.len()));
        (
            Represented {
                positions: p,
                normals: m,
                colors: c,
                counts: k,
            },
            Represented {
                positions: p2,
                normals: m2,
                colors: c2,
                counts: k2,
            },
        )
    }

    /// Writes the representative of cells `at` of `cells` (named by
    /// `keys`), the quadrics minimised two at a time
    /// ([`Quadric::minimise_pair`]: the same bits as one at a time).
    fn fill(
        self,
        kind: InputKind,
        grid: Grid,
        cells: &Cells,
        at: impl Iterator<Item = usize>,
        keys: &[CellKey],
    ) {
        let half = 0.5 * grid.cell;
        let (eps, bound) = match kind {
            InputKind::Points => (PSEUDO_INVERSE_EPS, half),
            InputKind::Mesh => (MESH_PSEUDO_INVERSE_EPS, MESH_BOUND_CELLS * grid.cell),
        };
        let mean = |i: usize| {
            let inv = 1.0 / cells.count(i).max(1) as f64;
            let s = cells.sums.get(i).map_or([0.0; 3], |c| c.pos_sum);
            [s[0] * inv, s[1] * inv, s[2] * inv]
        };
        let quadric = |i: usize| cells.sums.get(i).map_or(Quadric::default(), Cell::quadric);
        let mut colors = self.colors.iter_mut();
        let outs = self
            .positions
            .iter_mut()
            .zip(self.normals.iter_mut())
            .zip(self.counts.iter_mut());
        let mut emit = |i: usize, key: CellKey, x: [f64; 3], out: (_, &mut u64)| {
            let ((position, normal), count): ((&mut [f32; 3], &mut [f32; 3]), _) = out;
            let c = grid.centre_local(Grid::unpack(key));
            *position = [
                (c[0] + x[0]) as f32,
                (c[1] + x[1]) as f32,
                (c[2] + x[2]) as f32,
            ];
            let ns = cells.sums.get(i).map_or([0.0; 3], |c| c.normal_sum);
            let len = dot(ns, ns).sqrt();
            // A normal sum shorter than a tenth of its count means the
            // cell's normals cancel (two sides of a thin wall): no normal.
            let w = if kind == InputKind::Points {
                cells.normal_count(i) as f64
            } else {
                0.0
            };
            *normal = if len > 0.0 && len >= 0.1 * w && len.is_finite() {
                [
                    (ns[0] / len) as f32,
                    (ns[1] / len) as f32,
                    (ns[2] / len) as f32,
                ]
            } else {
                [0.0; 3]
            };
            if let Some(color) = colors.next() {
                *color = cells.mean_color(i);
            }
            *count = cells.count(i);
        };
        let mut it = at.zip(keys).zip(outs);
        loop {
            match (it.next(), it.next()) {
                (Some(((a, &ka), oa)), Some(((b, &kb), ob))) => {
                    let [xa, xb] = Quadric::minimise_pair(
                        [&quadric(a), &quadric(b)],
                        [mean(a), mean(b)],
                        bound,
                        eps,
                    );
                    emit(a, ka, xa, oa);
                    emit(b, kb, xb, ob);
                }
                (Some(((a, &ka), oa)), None) => {
                    let x = quadric(a).minimise_near_eps(mean(a), bound, eps);
                    emit(a, ka, x, oa);
                    break;
                }
                _ => break,
            }
        }
    }
}
