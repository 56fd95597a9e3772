//! Uniform vertex clustering with error quadrics, streaming (Lindstrom
//! 2000, "Out-of-core simplification of large polygonal models").
//!
//! Input: [`PointBatch`]es (and, for mesh inputs, [`FaceBatch`]es after the
//! vertices), fed in file order by one thread. Output: a [`Clustering`]:
//! one representative per occupied grid cell (the minimiser of the cell's
//! quadric, kept inside the cell for point clouds, within
//! [`MESH_BOUND_CELLS`] of its centre for meshes), its normal, colour and point count, and
//! for mesh inputs the faces whose three vertices fell in three different
//! cells (Lindstrom's topology rule).
//!
//! Memory: `cells x (CELL_BYTES + 8 + ~15)` bytes (cell record, key, hash
//! slot at 7/8 load), at most twice that while the table grows, independent
//! of the number of points: [`BYTES_PER_CELL`] = 207. Mesh inputs add 16
//! bytes per input vertex (its cell index and its `f32` position, needed by
//! the face quadrics because faces arrive after all vertices) and 16 bytes
//! per surviving face (the de-duplication set). Threads: the caller's one;
//! [`Clusterer::merge`] joins clusterers filled on other threads over the
//! same [`Grid`] (point inputs only).
//!
//! Precision: a cell is named by integer coordinates relative to an `f64`
//! grid origin, and each cell's sums are kept relative to the cell's own
//! centre, so map coordinates (1e6 m offsets) cost nothing: the only rounding
//! is `p - origin` in f64 (`|p| * 2^-53`).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use crate::error::{Error, Result};
use crate::scan::{FaceBatch, NormalSource, PointBatch};
use crate::simplify::quadric::{dot, Quadric, MESH_PSEUDO_INVERSE_EPS, PSEUDO_INVERSE_EPS};

/// How far (in cells, on each axis, from its cell's centre) a mesh cell's
/// representative may lie. A point cloud's stays inside its cell (noise
/// must not move it into a neighbour's); a mesh's quadric minimiser is
/// Lindstrom's point on the surface, which for a cell that a feature only
/// grazes lies outside the cell: clamping it to the cell cost 15-25% of
/// the mean error on Lucy (measured: 0.165 -> 0.145 units at 8-unit cells,
/// 1.04 -> 0.85 at 20). The bound only guards against a badly conditioned
/// quadric.
pub const MESH_BOUND_CELLS: f64 = 2.0;

/// Bits per axis of a packed cell key.
pub const AXIS_BITS: u32 = 21;
/// Cells per axis on either side of the grid origin: `2^20`.
pub const AXIS_HALF_RANGE: i64 = 1 << (AXIS_BITS - 1);

/// A cell's name: its integer coordinates relative to the grid origin,
/// offset by [`AXIS_HALF_RANGE`] and packed 21 bits per axis (x high).
pub type CellKey = u64;

/// The size of a [`Cell`] record in bytes.
pub const CELL_BYTES: usize = std::mem::size_of::<Cell>();
/// Bytes per occupied cell once the table is built: the record, its key in
/// the key list and a hash slot (`(8 + 4) / 0.875` rounded up plus one
/// control byte).
pub const BYTES_PER_CELL: usize = CELL_BYTES + 8 + 15;

/// A uniform grid: cell `k` spans `origin + [k, k+1) * cell` on each axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub origin: [f64; 3],
    pub cell: f64,
}

impl Grid {
    /// Checks that `cell` is a positive finite size and that it is not
    /// below the f64 resolution of coordinates near `origin` (a cell must
    /// span at least 2^20 ulps of the origin's magnitude, so that the
    /// rounding of `p - origin` moves a point by at most 2^-20 cell).
    pub fn new(origin: [f64; 3], cell: f64) -> Result<Grid> {
        if !(cell.is_finite() && cell > 0.0) {
            return Err(Error::Invalid(format!(
                "cell size must be a positive finite number, found {cell}"
            )));
        }
        if origin.iter().any(|c| !c.is_finite()) {
            return Err(Error::Invalid(format!(
                "grid origin must be finite, found {origin:?}"
            )));
        }
        let mag = origin.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let ulp = mag * f64::EPSILON;
        if cell < ulp * (1u64 << 20) as f64 {
            return Err(Error::Invalid(format!(
                "cell size {cell} is too small for coordinates of magnitude {mag:e}: \
                 it must be at least {:e} (2^20 f64 ulps) so that cells are resolvable",
                ulp * (1u64 << 20) as f64
            )));
        }
        Ok(Grid { origin, cell })
    }

    /// Integer cell coordinates of `p`, or an error naming the point when it
    /// lies outside the `2^21` cells per axis a key can hold.
    #[inline]
    pub fn coords(&self, p: [f64; 3]) -> Result<[i64; 3]> {
        let mut k = [0i64; 3];
        // The clusterer's hot loop multiplies by the same reciprocal, so
        // both name the same cell for every point.
        let inv = 1.0 / self.cell;
        for a in 0..3 {
            let f = ((p[a] - self.origin[a]) * inv).floor();
            if !(f >= -(AXIS_HALF_RANGE as f64) && f < AXIS_HALF_RANGE as f64) {
                return Err(Error::Invalid(format!(
                    "point {p:?} lies {f} cells from the grid origin {:?} along axis {a}; \
                     a grid holds {AXIS_HALF_RANGE} cells either side: use a larger cell than {}",
                    self.origin, self.cell
                )));
            }
            k[a] = f as i64;
        }
        Ok(k)
    }

    #[inline]
    pub fn pack(k: [i64; 3]) -> CellKey {
        let m = (1u64 << AXIS_BITS) - 1;
        let f = |v: i64| ((v + AXIS_HALF_RANGE) as u64) & m;
        (f(k[0]) << (2 * AXIS_BITS)) | (f(k[1]) << AXIS_BITS) | f(k[2])
    }

    #[inline]
    pub fn unpack(key: CellKey) -> [i64; 3] {
        let m = (1u64 << AXIS_BITS) - 1;
        [
            ((key >> (2 * AXIS_BITS)) & m) as i64 - AXIS_HALF_RANGE,
            ((key >> AXIS_BITS) & m) as i64 - AXIS_HALF_RANGE,
            (key & m) as i64 - AXIS_HALF_RANGE,
        ]
    }

    /// The centre of cell `k`, relative to the origin.
    #[inline]
    pub fn centre_local(&self, k: [i64; 3]) -> [f64; 3] {
        [
            (k[0] as f64 + 0.5) * self.cell,
            (k[1] as f64 + 0.5) * self.cell,
            (k[2] as f64 + 0.5) * self.cell,
        ]
    }
}

/// A multiply-xorshift hasher for packed cell keys (the murmur3 64-bit
/// finaliser): one multiply pair per key, and every key bit reaches the top
/// bits that the hash table uses for its control bytes.
#[derive(Default, Clone, Copy)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ b as u64;
        }
    }
    #[inline]
    fn write_u64(&mut self, x: u64) {
        self.0 = self.0.rotate_left(29) ^ x;
    }
    #[inline]
    fn write_u32(&mut self, x: u32) {
        self.0 = self.0.rotate_left(21) ^ x as u64;
    }
    #[inline]
    fn finish(&self) -> u64 {
        let mut x = self.0;
        x ^= x >> 33;
        x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
        x ^= x >> 33;
        x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        x ^ (x >> 33)
    }
}

pub type CellMap<V> = HashMap<CellKey, V, BuildHasherDefault<CellHasher>>;

/// What one occupied cell accumulates; all positions relative to the cell
/// centre.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cell {
    pub quadric: Quadric,
    pub pos_sum: [f64; 3],
    pub normal_sum: [f64; 3],
    pub color_sum: [u64; 4],
    pub count: u64,
    pub normal_count: u64,
    pub color_count: u64,
}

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
}

/// Streams batches into a cell table.
pub struct Clusterer {
    kind: InputKind,
    cell: f64,
    grid: Option<Grid>,
    map: CellMap<u32>,
    cells: Vec<Cell>,
    keys: Vec<CellKey>,
    /// A direct-mapped cache of recently used cells: scanner rows revisit
    /// the cells of the previous rows, and 1024 entries (16 KiB, in L1)
    /// catch those visits before the hash table's cache misses.
    recent: Box<[(CellKey, u32); RECENT]>,
    max_cells: u64,
    /// Mesh inputs: per vertex row, its cell index (`u32::MAX` for rows that
    /// were rejected) and its position relative to the grid origin.
    vertex_cell: Vec<u32>,
    vertex_pos: Vec<[f32; 3]>,
    faces: HashSet<[u32; 3], BuildHasherDefault<CellHasher>>,
    face_list: Vec<[u32; 3]>,
    stats: ClusterStats,
}

const NO_CELL: u32 = u32::MAX;
const RECENT: usize = 1024;
/// Packed keys use 63 bits, so this key names no cell.
const NO_KEY: CellKey = u64::MAX;

#[inline(always)]
fn recent_slot(key: CellKey) -> usize {
    // The low 10 bits of each axis, folded: neighbouring cells land in
    // different slots.
    ((key ^ (key >> AXIS_BITS) ^ (key >> (2 * AXIS_BITS))) as usize) & (RECENT - 1)
}

impl Clusterer {
    /// A clusterer with cells of `cell` world units. The grid origin is
    /// `origin` or, when `None`, the first point delivered.
    pub fn new(kind: InputKind, cell: f64, origin: Option<[f64; 3]>) -> Result<Self> {
        let grid = match origin {
            Some(o) => Some(Grid::new(o, cell)?),
            None => {
                Grid::new([0.0; 3], cell)?;
                None
            }
        };
        Ok(Clusterer {
            kind,
            cell,
            grid,
            map: CellMap::default(),
            cells: Vec::new(),
            keys: Vec::new(),
            recent: Box::new([(NO_KEY, 0); RECENT]),
            max_cells: NO_CELL as u64 - 1,
            vertex_cell: Vec::new(),
            vertex_pos: Vec::new(),
            faces: HashSet::default(),
            face_list: Vec::new(),
            stats: ClusterStats::default(),
        })
    }

    /// Refuses to grow past `max` cells (a memory budget:
    /// `max x BYTES_PER_CELL` bytes).
    pub fn with_max_cells(mut self, max: u64) -> Self {
        self.max_cells = max.min(NO_CELL as u64 - 1);
        self
    }

    pub fn grid(&self) -> Option<Grid> {
        self.grid
    }

    pub fn cells(&self) -> usize {
        self.cells.len()
    }

    #[inline]
    fn cell_index(&mut self, key: CellKey) -> Result<u32> {
        let slot = recent_slot(key);
        let (k, i) = self.recent[slot];
        if k == key {
            return Ok(i);
        }
        let next = self.cells.len() as u32;
        let i = *self.map.entry(key).or_insert(next);
        if i == next {
            if self.cells.len() as u64 >= self.max_cells {
                return Err(Error::TooLarge {
                    path: Default::default(),
                    at: crate::error::Location::File,
                    what: format!("occupied cells at cell size {}", self.cell),
                    claimed: self.cells.len() as u64 + 1,
                    limit: self.max_cells,
                });
            }
            self.cells.push(Cell::default());
            self.keys.push(key);
        }
        self.recent[slot] = (key, i);
        Ok(i)
    }

    /// Accumulates one batch of points (or, for mesh inputs, vertices; their
    /// rows must arrive in order, `first_row` continuing the previous batch).
    pub fn add_points(&mut self, batch: &PointBatch) -> Result<()> {
        self.accumulate(batch, None)
    }

    /// [`Clusterer::add_points`] restricted to the cells of shard `shard.0`
    /// of `shard.1` (see [`ParallelClusterer`]).
    fn accumulate(&mut self, batch: &PointBatch, shard: Option<(u64, u64)>) -> Result<()> {
        let Some(first) = batch.positions.first() else {
            return Ok(());
        };
        let grid = *self.grid.get_or_insert(Grid::new(*first, self.cell)?);
        let has_n = batch.has_normals() && batch.normal_source.len() == batch.len();
        let has_c = batch.has_colors() && batch.colors.len() == batch.len();
        if self.kind == InputKind::Mesh {
            // A batch does not say which of its rows the reader dropped, so
            // the rows after a dropped one would take the wrong index and
            // faces would join the wrong cells: refuse rather than guess.
            let dropped = batch.rejects.rows_dropped();
            if dropped > 0 {
                return Err(Error::Invalid(format!(
                    "mesh input: {dropped} vertex rows were rejected (NaN, Inf or damaged){}; \
                     faces refer to vertex rows, so the mesh cannot be clustered as is \
                     (convert it with `ivga convert`, which drops the faces that use those rows)",
                    batch
                        .first_reject
                        .map(|l| format!(", the first at {l}"))
                        .unwrap_or_default()
                )));
            }
            let seen = self.vertex_cell.len() as u64;
            if batch.first_row < seen {
                return Err(Error::Invalid(format!(
                    "vertex batches out of order: batch starts at row {}, but {seen} rows were already seen",
                    batch.first_row
                )));
            }
            let rows = batch.first_row as usize;
            self.vertex_cell.resize(rows, NO_CELL);
            self.vertex_pos.resize(rows, [0.0; 3]);
            self.vertex_cell.reserve(batch.len());
            self.vertex_pos.reserve(batch.len());
        }
        let point_quadrics = self.kind == InputKind::Points;
        let half = 0.5 * grid.cell;
        let inv = 1.0 / grid.cell;
        let range = AXIS_HALF_RANGE as f64;
        let mut accepted = 0u64;
        for (i, &p) in batch.positions.iter().enumerate() {
            let rel = [
                p[0] - grid.origin[0],
                p[1] - grid.origin[1],
                p[2] - grid.origin[2],
            ];
            let f = [
                (rel[0] * inv).floor(),
                (rel[1] * inv).floor(),
                (rel[2] * inv).floor(),
            ];
            if !f.iter().all(|&x| x >= -range && x < range) {
                // Not finite or outside the key range: let `coords` word it.
                grid.coords(p)?;
            }
            let k = [f[0] as i64, f[1] as i64, f[2] as i64];
            if let Some((mine, of)) = shard {
                if shard_of(k, of) != mine {
                    continue;
                }
            }
            accepted += 1;
            let idx = self.cell_index(Grid::pack(k))?;
            let c = [
                (f[0] + 0.5) * grid.cell,
                (f[1] + 0.5) * grid.cell,
                (f[2] + 0.5) * grid.cell,
            ];
            // Within the cell by construction, up to the rounding of the
            // product; clamp so that every sum stays cell-bounded.
            let d = [
                (rel[0] - c[0]).clamp(-half, half),
                (rel[1] - c[1]).clamp(-half, half),
                (rel[2] - c[2]).clamp(-half, half),
            ];
            let Some(cell) = self.cells.get_mut(idx as usize) else {
                continue;
            };
            cell.count += 1;
            for a in 0..3 {
                cell.pos_sum[a] += d[a];
            }
            if has_n && batch.normal_source[i] != NormalSource::None {
                let n = batch.normals[i];
                let n = [n[0] as f64, n[1] as f64, n[2] as f64];
                if point_quadrics {
                    cell.quadric.add_plane(n, dot(n, d), 1.0);
                }
                for a in 0..3 {
                    cell.normal_sum[a] += n[a];
                }
                cell.normal_count += 1;
                self.stats.points_with_normals += 1;
            }
            if has_c {
                let col = batch.colors[i];
                for a in 0..4 {
                    cell.color_sum[a] += col[a] as u64;
                }
                cell.color_count += 1;
            }
            if self.kind == InputKind::Mesh {
                self.vertex_cell.push(idx);
                self.vertex_pos
                    .push([rel[0] as f32, rel[1] as f32, rel[2] as f32]);
            }
        }
        self.stats.points += accepted;
        Ok(())
    }

    /// Accumulates the area-weighted plane quadric of each face into the
    /// cells of its vertices and keeps the face when its vertices lie in
    /// three different cells (Lindstrom 2000, section 3). Faces must follow
    /// all vertex batches.
    pub fn add_faces(&mut self, batch: &FaceBatch) -> Result<()> {
        if self.kind != InputKind::Mesh {
            return Err(Error::Invalid(
                "faces delivered to a point-cloud clusterer; open it with InputKind::Mesh".into(),
            ));
        }
        let Some(grid) = self.grid else {
            self.stats.faces_rejected += batch.triangles.len() as u64;
            self.stats.faces_in += batch.triangles.len() as u64;
            return Ok(());
        };
        for t in &batch.triangles {
            self.stats.faces_in += 1;
            let cells = [0, 1, 2].map(|j| {
                self.vertex_cell
                    .get(t[j] as usize)
                    .copied()
                    .unwrap_or(NO_CELL)
            });
            if cells.contains(&NO_CELL) {
                self.stats.faces_rejected += 1;
                continue;
            }
            let v = [0, 1, 2].map(|j| {
                let p = self.vertex_pos[t[j] as usize];
                [p[0] as f64, p[1] as f64, p[2] as f64]
            });
            let e1 = sub(v[1], v[0]);
            let e2 = sub(v[2], v[0]);
            let cr = cross(e1, e2);
            let len = dot(cr, cr).sqrt();
            if len > 0.0 && len.is_finite() {
                let n = [cr[0] / len, cr[1] / len, cr[2] / len];
                let area = 0.5 * len;
                for (j, &ci) in cells.iter().enumerate() {
                    if cells[..j].contains(&ci) {
                        continue;
                    }
                    let c = grid.centre_local(Grid::unpack(self.keys[ci as usize]));
                    // Plane n . x = n . v0, written relative to the cell centre.
                    let d = dot(n, sub(v[0], c));
                    let cell = &mut self.cells[ci as usize];
                    cell.quadric.add_plane(n, d, area);
                    for a in 0..3 {
                        cell.normal_sum[a] += area * n[a];
                    }
                    cell.normal_count += 1;
                }
            }
            if cells[0] != cells[1] && cells[1] != cells[2] && cells[0] != cells[2] {
                self.stats.faces_surviving += 1;
                let mut sorted = cells;
                sorted.sort_unstable();
                if self.faces.insert(sorted) {
                    self.face_list.push(cells);
                }
            }
        }
        Ok(())
    }

    /// Joins a clusterer filled on another thread over the same grid.
    pub fn merge(&mut self, other: Clusterer) -> Result<()> {
        if self.kind != InputKind::Points || other.kind != InputKind::Points {
            return Err(Error::Invalid(
                "only point-cloud clusterers can be merged".into(),
            ));
        }
        match (self.grid, other.grid) {
            (_, None) => return Ok(()),
            (None, Some(g)) => self.grid = Some(g),
            (Some(a), Some(b)) if a != b => {
                return Err(Error::Invalid(format!(
                    "cannot merge clusterers over different grids: {a:?} vs {b:?}"
                )))
            }
            _ => {}
        }
        for (key, cell) in other.keys.into_iter().zip(other.cells) {
            let i = self.cell_index(key)? as usize;
            let c = &mut self.cells[i];
            c.quadric.add(&cell.quadric);
            for a in 0..3 {
                c.pos_sum[a] += cell.pos_sum[a];
                c.normal_sum[a] += cell.normal_sum[a];
            }
            for a in 0..4 {
                c.color_sum[a] += cell.color_sum[a];
            }
            c.count += cell.count;
            c.normal_count += cell.normal_count;
            c.color_count += cell.color_count;
        }
        self.stats.points += other.stats.points;
        self.stats.points_with_normals += other.stats.points_with_normals;
        Ok(())
    }

    /// Computes the representatives. Fails when no point was delivered.
    pub fn finish(self) -> Result<Clustering> {
        let Some(grid) = self.grid else {
            return Err(Error::Invalid(
                "the scan holds no points to simplify".into(),
            ));
        };
        let n = self.cells.len();
        let mut positions = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        let any_color = self.cells.iter().any(|c| c.color_count > 0);
        let mut colors = Vec::with_capacity(if any_color { n } else { 0 });
        let half = 0.5 * grid.cell;
        let (eps, bound) = match self.kind {
            InputKind::Points => (PSEUDO_INVERSE_EPS, half),
            InputKind::Mesh => (MESH_PSEUDO_INVERSE_EPS, MESH_BOUND_CELLS * grid.cell),
        };
        for (cell, &key) in self.cells.iter().zip(&self.keys) {
            let inv = 1.0 / cell.count.max(1) as f64;
            let mean = [
                cell.pos_sum[0] * inv,
                cell.pos_sum[1] * inv,
                cell.pos_sum[2] * inv,
            ];
            let x = cell.quadric.minimise_near_eps(mean, bound, eps);
            let c = grid.centre_local(Grid::unpack(key));
            positions.push([
                (c[0] + x[0]) as f32,
                (c[1] + x[1]) as f32,
                (c[2] + x[2]) as f32,
            ]);
            let ns = cell.normal_sum;
            let len = dot(ns, ns).sqrt();
            // A normal sum shorter than a tenth of its count means the
            // cell's normals cancel (two sides of a thin wall): no normal.
            let w = if self.kind == InputKind::Points {
                cell.normal_count as f64
            } else {
                0.0
            };
            normals.push(if len > 0.0 && len >= 0.1 * w && len.is_finite() {
                [
                    (ns[0] / len) as f32,
                    (ns[1] / len) as f32,
                    (ns[2] / len) as f32,
                ]
            } else {
                [0.0; 3]
            });
            if any_color {
                let cc = cell.color_count.max(1);
                colors.push(cell.color_sum.map(|s| ((s + cc / 2) / cc).min(255) as u8));
            }
        }
        let counts = self.cells.iter().map(|c| c.count).collect();
        let mut stats = self.stats;
        stats.cells = n as u64;
        Ok(Clustering {
            grid,
            kind: self.kind,
            keys: self.keys,
            positions,
            normals,
            colors,
            counts,
            faces: self.face_list,
            stats,
        })
    }
}

/// Which of `n` shards owns cell `k`: diagonal slabs of 4-cell blocks, so
/// that a surface spreads evenly over the shards and each shard still sees
/// runs of neighbouring cells (for its recent-cell cache).
#[inline(always)]
fn shard_of(k: [i64; 3], n: u64) -> u64 {
    ((k[0] >> 2) + (k[1] >> 2) + (k[2] >> 2)).rem_euclid(n as i64) as u64
}

/// Pass 1 on several threads for point inputs: every thread reads every
/// batch, but accumulates only the cells of its own shard, so no two
/// threads touch one cell and nothing needs merging (the shards' cells are
/// disjoint). Computing a point's cell is a few flops; the hash look-up and
/// the quadric update, the expensive part, are split `threads` ways. Memory
/// as for one [`Clusterer`] (the cells are split, not copied) plus
/// `threads x 16 KiB` of recent-cell caches.
pub struct ParallelClusterer {
    shards: Vec<Clusterer>,
}

impl ParallelClusterer {
    pub fn new(cell: f64, origin: Option<[f64; 3]>, threads: usize) -> Result<Self> {
        let shards = (0..threads.max(1))
            .map(|_| Clusterer::new(InputKind::Points, cell, origin))
            .collect::<Result<Vec<_>>>()?;
        Ok(ParallelClusterer { shards })
    }

    /// Refuses to grow past `max` cells in all shards together (see
    /// [`Clusterer::with_max_cells`]).
    pub fn with_max_cells(mut self, max: u64) -> Self {
        self.shards = self
            .shards
            .into_iter()
            .map(|s| s.with_max_cells(max))
            .collect();
        self
    }

    pub fn cells(&self) -> usize {
        self.shards.iter().map(|s| s.cells()).sum()
    }

    /// Accumulates one batch on the rayon pool, one task per shard.
    pub fn add_points(&mut self, batch: &PointBatch) -> Result<()> {
        use rayon::prelude::*;
        let n = self.shards.len() as u64;
        if n == 1 {
            return self.shards[0].add_points(batch);
        }
        self.shards
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| s.accumulate(batch, Some((i as u64, n))))
            .collect::<Result<Vec<()>>>()?;
        let cells = self.cells() as u64;
        let max = self.shards.first().map_or(0, |s| s.max_cells);
        if cells > max {
            return Err(Error::TooLarge {
                path: Default::default(),
                at: crate::error::Location::File,
                what: format!("occupied cells at cell size {}", self.shards[0].cell),
                claimed: cells,
                limit: max,
            });
        }
        Ok(())
    }

    /// The representatives of all shards, as one clustering.
    pub fn finish(self) -> Result<Clustering> {
        let mut out: Option<Clustering> = None;
        for s in self.shards {
            if s.grid.is_none() {
                continue;
            }
            let c = s.finish()?;
            match out.as_mut() {
                None => out = Some(c),
                Some(o) => {
                    // Colourless cells read as zero, as in one clusterer.
                    let (on, cn) = (o.positions.len(), c.positions.len());
                    let mut cc = c.colors;
                    if o.colors.is_empty() && !cc.is_empty() {
                        o.colors.resize(on, [0; 4]);
                    }
                    if !o.colors.is_empty() && cc.is_empty() {
                        cc.resize(cn, [0; 4]);
                    }
                    o.colors.extend(cc);
                    o.keys.extend(c.keys);
                    o.positions.extend(c.positions);
                    o.normals.extend(c.normals);
                    o.counts.extend(c.counts);
                    o.stats.points += c.stats.points;
                    o.stats.points_with_normals += c.stats.points_with_normals;
                    o.stats.cells += c.stats.cells;
                }
            }
        }
        out.ok_or_else(|| Error::Invalid("the scan holds no points to simplify".into()))
    }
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
    let diag = dot(sub(hi, lo), sub(hi, lo)).sqrt();
    if !(diag > 0.0 && diag.is_finite()) {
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

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
