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
//! Memory: `cells x` [`BYTES_PER_CELL`] (192: the 128-byte cell record, 40
//! bytes of colour sums, its 8-byte key and at most 16 bytes of index; 152
//! for inputs without colours, which allocate no colour sums), at most
//! twice that while the table grows, independent of the number of points. The partitioned
//! [`ParallelClusterer`] (point inputs) adds a fixed
//! [`pending_bytes`]`(window, span records, threads)` of points waiting for
//! their cells (123 MiB with the pipeline's defaults on 2 threads, 4
//! bytes more per record, 15 MiB, for coloured inputs; its spans are
//! partitioned as they are decoded, so the pipeline holds no batches) and
//! at most `1024 x 31` unused records in partly filled
//! blocks (3.9 MiB). Mesh inputs add 16 bytes per input vertex (its cell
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

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::pipeline::{self, Parsed};
use crate::scan::fixed::{Columns, FixedPoints, COLUMN_ROWS};
use crate::scan::{Batch, ChunkSpan, FaceBatch, NormalSource, PointBatch, Rejects, ScanSource};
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
/// Bytes per occupied cell once the table is built, at most: the record,
/// its colour sums ([`COLOR_BYTES`], only for inputs with colours), its key
/// in the key list and its index: a hash slot of [`Clusterer`]
/// (`(8 + 4) / 0.875` rounded up plus one control byte: 15), or the
/// `u32` slots of a [`ParallelClusterer`] table, between a quarter and half
/// full (at most 16).
pub const BYTES_PER_CELL: usize = CELL_BYTES + COLOR_BYTES + 8 + 16;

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

/// What one occupied cell accumulates, all positions relative to the cell
/// centre: 128 bytes, two cache lines and aligned to them, so that adding a
/// point touches two lines (the 184-byte record this replaced, with its
/// colour sums inside, touched three or four, and 22% more bytes in the
/// walk of [`Table::touch`]). What it leaves out lives beside it in
/// [`Cells`]: the colour sums, only for inputs with colours, and the high
/// halves of the counts, only past `2^32` points.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Cell {
    /// The quadric's `A` and `b` (see [`Quadric`]); its constant `c` is
    /// left out: no minimiser reads it.
    a: [f64; 6],
    b: [f64; 3],
    pos_sum: [f64; 3],
    normal_sum: [f64; 3],
    /// The low 32 bits of the point count and of the count of points (for
    /// meshes, faces) with a normal.
    count: u32,
    normal_count: u32,
}

impl Cell {
    /// [`Quadric::add_plane`] without `c`: the same bits.
    #[inline(always)]
    fn add_plane(&mut self, n: [f64; 3], d: f64, w: f64) {
        super::quadric::add_plane_terms(&mut self.a, &mut self.b, n, d, w);
    }

    /// The cell's quadric, with `c = 0` (minimisers ignore it).
    fn quadric(&self) -> Quadric {
        Quadric {
            a: self.a,
            b: self.b,
            c: 0.0,
        }
    }
}

/// One cell's colour sums (RGBA) and the number of points they hold.
#[derive(Debug, Clone, Copy, Default)]
struct ColorSum {
    sum: [u64; 4],
    count: u64,
}

/// The size of a [`ColorSum`] in bytes.
pub const COLOR_BYTES: usize = std::mem::size_of::<ColorSum>();

/// The cells of one clusterer (or one flush task): their [`Cell`] records,
/// indexed `0..len`, and what the records leave out.
#[derive(Debug, Default)]
struct Cells {
    sums: Vec<Cell>,
    /// Colour sums by cell: empty until the first coloured point (inputs
    /// without colours never allocate it), then grown to the records'
    /// capacity whenever a coloured point lands past its end; cells past
    /// its end have none.
    colors: Vec<ColorSum>,
    /// The counts' high halves, `[points, with normals]` in units of
    /// `2^32`, by cell: written once per `2^32` points of one cell.
    carries: HashMap<usize, [u64; 2]>,
}

impl Cells {
    fn with_capacity(n: usize) -> Self {
        Cells {
            sums: Vec::with_capacity(n),
            ..Cells::default()
        }
    }

    fn len(&self) -> usize {
        self.sums.len()
    }

    /// Appends `n` empty cells.
    fn grow(&mut self, n: usize) {
        self.sums.resize(self.sums.len() + n, Cell::default());
    }

    /// Adds one point to cell `i`: its plane quadric (when `plane` and it
    /// has a normal; Lindstrom 2000 for points with normals), and its
    /// position, normal and colour (`color`, when the record says it has
    /// one) to the sums.
    #[inline(always)]
    fn add_point(&mut self, i: usize, p: &Pending, color: [u8; 4], plane: bool) {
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
    fn add_face(&mut self, i: usize, n: [f64; 3], d: f64, area: f64) {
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
    fn merge(&mut self, i: usize, other: &Cells, j: usize) {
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

    fn count(&self, i: usize) -> u64 {
        let low = self.sums.get(i).map_or(0, |c| c.count as u64);
        low + (self.carries.get(&i).map_or(0, |h| h[0]) << 32)
    }

    fn normal_count(&self, i: usize) -> u64 {
        let low = self.sums.get(i).map_or(0, |c| c.normal_count as u64);
        low + (self.carries.get(&i).map_or(0, |h| h[1]) << 32)
    }

    /// Cell `i`'s mean colour, rounded to nearest (zero when it has none).
    fn mean_color(&self, i: usize) -> [u8; 4] {
        let c = self.colors.get(i).copied().unwrap_or_default();
        let n = c.count.max(1);
        c.sum.map(|s| ((s + n / 2) / n).min(255) as u8)
    }

    fn any_color(&self) -> bool {
        self.colors.iter().any(|c| c.count > 0)
    }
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
    /// Point rows the readers dropped (a NaN or infinite coordinate, a
    /// damaged text row), and rows kept without their bad normal.
    pub rejects: Rejects,
}

/// Streams batches into a cell table.
pub struct Clusterer {
    kind: InputKind,
    cell: f64,
    grid: Option<Grid>,
    map: CellMap<u32>,
    cells: Cells,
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
            cells: Cells::default(),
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
            self.cells.grow(1);
            self.keys.push(key);
        }
        self.recent[slot] = (key, i);
        Ok(i)
    }

    /// Accumulates one batch of points (or, for mesh inputs, vertices; their
    /// rows must arrive in order, `first_row` continuing the previous batch).
    pub fn add_points(&mut self, batch: &PointBatch) -> Result<()> {
        let Some(first) = batch.positions.first() else {
            return Ok(());
        };
        let grid = *self.grid.get_or_insert(Grid::new(*first, self.cell)?);
        let has_n = batch.normals.len() == batch.len() && batch.normal_source.len() == batch.len();
        let has_c = batch.colors.len() == batch.len();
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
        let loc = Locator::new(grid);
        for (i, &p) in batch.positions.iter().enumerate() {
            let (f, rel) = loc.locate(p)?;
            let key = Grid::pack(f.map(|x| x as i64));
            let idx = self.cell_index(key)?;
            let normal = point_normal(batch, i, has_n);
            let color = if has_c {
                batch.colors.get(i).copied()
            } else {
                None
            };
            self.cells.add_point(
                idx as usize,
                &Pending::new(key, loc.offset(f, rel), normal, color.is_some()),
                color.unwrap_or_default(),
                point_quadrics,
            );
            if normal.is_some() {
                self.stats.points_with_normals += 1;
            }
            if self.kind == InputKind::Mesh {
                self.vertex_cell.push(idx);
                self.vertex_pos
                    .push([rel[0] as f32, rel[1] as f32, rel[2] as f32]);
            }
        }
        self.stats.points += batch.len() as u64;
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
                    self.cells.add_face(ci as usize, n, d, area);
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
        for (j, &key) in other.keys.iter().enumerate() {
            let i = self.cell_index(key)? as usize;
            self.cells.merge(i, &other.cells, j);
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
        let any_color = self.cells.any_color();
        let mut out = representatives(self.kind, grid, &self.cells, self.keys, any_color);
        out.faces = self.face_list;
        out.stats = ClusterStats {
            cells: out.stats.cells,
            ..self.stats
        };
        Ok(out)
    }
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

/// Regions of the partitioned clusterer (the first partition).
pub const REGIONS: usize = 32;
/// Tables per region (the second partition): `REGIONS x TABLES` = 1024
/// tables, so that a table stays in L2 up to about 10 million occupied
/// cells (`10^7 / 1024 x 152` bytes ~ 1.5 MiB).
pub const TABLES: usize = 32;
const REGION_BITS: u32 = REGIONS.trailing_zeros();
const TABLE_BITS: u32 = TABLES.trailing_zeros();

/// Points a region collects, on average, before it adds them to its
/// tables: every region is flushed once [`FLUSH_RECORDS`] points wait in
/// all. Each table run then adds `REGIONS x REGION_PENDING / cells` points
/// per cell on average; 64k gives 9.3 at the statue's 225k cells. Each
/// flush also walks every table's cells once (see [`Table::add`]), so
/// fewer, larger flushes walk less per point: 64k took 8-10% less CPU per
/// point than 32k on the 20M-point statue (2-core VM, docs/bench), 128k
/// no less than 64k for 80 MiB more of parts.
pub const REGION_PENDING: usize = 64 << 10;

/// Points waiting in all regions that trigger a flush of every region.
pub const FLUSH_RECORDS: usize = REGIONS * REGION_PENDING;

/// The size of a [`Pending`] record in bytes.
pub const PENDING_BYTES: usize = std::mem::size_of::<Pending>();

/// The capacity of one task's counting-sort buffer: a region's records at
/// its flush, [`REGION_PENDING`] plus the span that crossed the threshold.
const SORTED_RECORDS: usize = REGION_PENDING + REGION_PENDING / 4;

/// Span parts ([`SpanPart`]) that [`ParallelClusterer::stream`] allocates
/// before the pass: `window` in the pipeline, the parts that wait for the
/// next flush (`FLUSH_RECORDS / span_records` of them, rounded up), and
/// the one that crosses the threshold.
pub const fn stream_parts(window: usize, span_records: usize) -> usize {
    window + FLUSH_RECORDS.div_ceil(if span_records == 0 { 1 } else { span_records }) + 1
}

/// The records one [`SpanPart`] holds before a region's vector grows: each
/// region's expected share of `span_records` plus a sixteenth and 256 (a
/// region's share of a 175k-record span is about 5.5k, binomial, with a
/// standard deviation of 74, well inside the margin).
pub const fn part_records(span_records: usize) -> usize {
    REGIONS * (span_records / REGIONS + span_records / REGIONS / 16 + 256)
}

/// Bytes of [`ParallelClusterer::stream`] that do not depend on the
/// number of cells: the span parts ([`stream_parts`] x [`part_records`] x
/// [`PENDING_BYTES`]) and one counting-sort buffer per task. Independent of
/// the number of points: 123 MiB with the pipeline's defaults on 2 tasks
/// (window 6, 4 MiB spans of 24-byte records); coloured inputs add 4 bytes
/// per record (their colours, see [`Inbox`]), grown as they come. Outside
/// the pass, this replaces the pipeline's batches, which the fused reader
/// never makes.
pub const fn pending_bytes(window: usize, span_records: usize, tasks: usize) -> usize {
    (stream_parts(window, span_records) * part_records(span_records) + tasks * SORTED_RECORDS)
        * PENDING_BYTES
}

/// The Fibonacci hash of a key (Knuth, TAOCP 6.4): its top bits name the
/// region, the next ones the table, the next ones the slot in the table's
/// index, so that the cells of a surface spread evenly whatever its
/// orientation (a product's top bits depend on every bit of the key).
#[inline(always)]
fn spread(key: CellKey) -> u64 {
    key.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

#[inline(always)]
fn region_of(key: CellKey, bits: u32) -> usize {
    (spread(key) >> (64 - bits)) as usize
}

#[inline(always)]
fn table_of(key: CellKey, bits: u32) -> usize {
    ((spread(key) << bits) >> (64 - TABLE_BITS)) as usize
}

/// One point on its way to its cell: exactly what [`Cells::add_point`]
/// reads (with the colour, kept beside it: see [`Inbox`]), so that a point
/// adds the same numbers whether it is added at once ([`Clusterer`]) or
/// later from a region's pending records. 32 bytes: two to a cache line.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Pending {
    /// The cell's key, low and high halves; bit 63 (unused by keys) set
    /// when the point has a colour.
    key: [u32; 2],
    /// Position relative to the cell's centre, rounded to `f32` (within
    /// `2^-25` cell: the offset is at most half a cell) by both clusterers,
    /// so that they stay bit-identical. The sums stay `f64` (see the module
    /// documentation). Records of 36 bytes (now 32, the colour apart)
    /// instead of 48 (`f64`) cut the memory traffic of the partition, which
    /// writes every record once and reads it back once, by a quarter
    /// (docs/bench, the fused reader's section); an earlier version with the same rounding moved 273 of the
    /// statue's 182k mesh vertices by more than 1e-5 cell (the
    /// triangulation's choices; the same 11 beyond 1e-3 as the `f64` one).
    d: [f32; 3],
    /// The unit normal, or zero when the point has none (the readers flag
    /// zero normals [`NormalSource::None`], so no unit normal reads as zero).
    normal: [f32; 3],
}

const COLOR_BIT: u64 = 1 << 63;

impl Pending {
    #[inline(always)]
    fn new(key: CellKey, d: [f64; 3], normal: Option<[f32; 3]>, color: bool) -> Self {
        Pending {
            key: {
                let k = key | if color { COLOR_BIT } else { 0 };
                [k as u32, (k >> 32) as u32]
            },
            d: d.map(|x| x as f32),
            normal: normal.unwrap_or_default(),
        }
    }

    #[inline(always)]
    fn key(&self) -> CellKey {
        (self.key[0] as u64 | (self.key[1] as u64) << 32) & !COLOR_BIT
    }

    #[inline(always)]
    fn has_color(&self) -> bool {
        self.key[1] as u64 & (COLOR_BIT >> 32) != 0
    }
}

/// Cells a table takes from its task's arena at a time.
const BLOCK: usize = 32;

/// Cells each task's arena reserves up front (8 MiB of address space).
const ARENA_RESERVE: usize = 1 << 16;

/// One table of cells: their keys in order of first sight, the arena
/// blocks that hold their records, and an open-addressing index over them.
///
/// The records live in one arena per task (a `Vec<Cell>` cut into blocks
/// of [`BLOCK`]), not in a vector per table: a thousand small vectors,
/// grown by doubling on the pool threads, left their old copies in those
/// threads' malloc arenas, resident through the later phases (measured:
/// +30 MiB of peak RSS at 225k cells), where one large vector per task
/// grows in place (mremap) and goes back to the system when dropped.
#[derive(Default)]
struct Table {
    /// Linear probing on the hash bits below the region and table bits:
    /// `slots[h]` is a cell number plus one, zero when empty; at most half
    /// full, so a look-up probes two slots on average (Knuth, TAOCP 6.4).
    slots: Vec<u32>,
    /// `log2(slots.len())`.
    slot_bits: u32,
    keys: Vec<CellKey>,
    /// Arena block of cells `BLOCK k .. BLOCK (k + 1)`.
    blocks: Vec<u32>,
}

impl Table {
    fn len(&self) -> usize {
        self.keys.len()
    }

    /// The home slot of `key`: the hash bits just below those that chose
    /// the region and the table (the top bits of a Fibonacci hash depend on
    /// every key bit).
    #[inline(always)]
    fn home(&self, key: CellKey) -> usize {
        ((spread(key) << (REGION_BITS + TABLE_BITS)) >> (64 - self.slot_bits)) as usize
    }

    /// Where cell number `i` of this table sits in the arena.
    #[inline(always)]
    fn at(&self, i: usize) -> usize {
        self.blocks
            .get(i / BLOCK)
            .map_or(usize::MAX, |&b| b as usize * BLOCK + i % BLOCK)
    }

    /// The arena position of `key`'s cell, a new cell when it has none.
    #[inline(always)]
    fn index(&mut self, key: CellKey, arena: &mut Cells) -> usize {
        if 2 * (self.len() + 1) > self.slots.len() {
            self.grow();
        }
        let mask = self.slots.len() - 1;
        let mut h = self.home(key);
        loop {
            match self.slots.get(h).copied() {
                Some(0) | None => break,
                Some(i) => {
                    let i = i as usize - 1;
                    if self.keys.get(i) == Some(&key) {
                        return self.at(i);
                    }
                }
            }
            h = (h + 1) & mask;
        }
        let i = self.len();
        if i.is_multiple_of(BLOCK) {
            self.blocks.push((arena.len() / BLOCK) as u32);
            arena.grow(BLOCK);
        }
        self.keys.push(key);
        if let Some(s) = self.slots.get_mut(h) {
            *s = i as u32 + 1;
        }
        self.at(i)
    }

    /// Doubles the index and re-inserts every key.
    fn grow(&mut self) {
        self.slot_bits = (self.slot_bits + 1).max(4);
        self.slots = vec![0; 1 << self.slot_bits];
        let mask = self.slots.len() - 1;
        for (i, &key) in self.keys.iter().enumerate() {
            let mut h = self.home(key);
            while self.slots.get(h).is_some_and(|&s| s != 0) {
                h = (h + 1) & mask;
            }
            if let Some(s) = self.slots.get_mut(h) {
                *s = i as u32 + 1;
            }
        }
    }

    /// The arena positions of the table's cells, in order of first sight.
    fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).map(|i| self.at(i))
    }

    /// Reads the table's records front to back: a walk that the hardware
    /// prefetcher streams, where the points visit them in random order,
    /// one cache miss at a time (measured: 6-10% of pass 1 less).
    /// Every field read is within 64 bytes of the last, so every cache
    /// line of the records is touched.
    fn touch(&self, arena: &Cells) {
        let touch = self.blocks.iter().fold(0u64, |s, &b| {
            let block = arena.sums.get(b as usize * BLOCK..(b as usize + 1) * BLOCK);
            block
                .unwrap_or_default()
                .iter()
                .fold(s, |s, c| s ^ c.a[0].to_bits() ^ c.normal_sum[1].to_bits())
        });
        std::hint::black_box(touch);
        std::hint::black_box(self.slots.iter().step_by(16).fold(0u32, |s, &i| s ^ i));
        std::hint::black_box(self.keys.iter().step_by(8).fold(0u64, |s, &k| s ^ k));
    }

    /// Adds `points` to their cells, in order; `colors` is empty when no
    /// point has a colour, else parallel to `points`.
    #[inline(always)]
    fn add(&mut self, points: &[Pending], colors: &[[u8; 4]], arena: &mut Cells) {
        self.touch(arena);
        for (j, p) in points.iter().enumerate() {
            let i = self.index(p.key(), arena);
            arena.add_point(i, p, colors.get(j).copied().unwrap_or_default(), true);
        }
    }
}

/// One region's share of a [`SpanPart`]: its records in input order and
/// how many go to each of the region's tables.
struct Inbox {
    recs: Vec<Pending>,
    /// The records' colours: empty while no record has one (colourless
    /// inputs never fill it), else one per record (zero for the records
    /// without). Kept apart so that the records of colourless points, the
    /// common input, are 32 bytes instead of 36.
    colors: Vec<[u8; 4]>,
    counts: [u32; TABLES],
}

/// The points of one span (or one slice of a batch), partitioned by
/// region on the thread that parsed them: what
/// [`ParallelClusterer::add_part`] takes, in input order.
pub struct SpanPart {
    regions: Vec<Inbox>,
    points: u64,
    with_normals: u64,
    /// Rows of the span the reader dropped, and where the first is.
    rejects: Rejects,
    first_reject: Option<crate::error::Location>,
}

impl SpanPart {
    /// An empty part whose region vectors hold `part_records(span_records)`
    /// records in all before they grow.
    fn new(span_records: usize) -> Self {
        let each = part_records(span_records) / REGIONS;
        SpanPart {
            regions: (0..REGIONS)
                .map(|_| Inbox {
                    recs: Vec::with_capacity(each),
                    colors: Vec::new(),
                    counts: [0; TABLES],
                })
                .collect(),
            points: 0,
            with_normals: 0,
            rejects: Rejects::default(),
            first_reject: None,
        }
    }

    fn clear(&mut self) {
        for r in &mut self.regions {
            r.recs.clear();
            r.colors.clear();
            r.counts = [0; TABLES];
        }
        self.points = 0;
        self.with_normals = 0;
        self.rejects = Rejects::default();
        self.first_reject = None;
    }

    /// Counts a reader's rejections of this part's span.
    fn note_rejects(&mut self, rejects: &Rejects, first: Option<crate::error::Location>) {
        self.rejects.add(rejects);
        self.first_reject = self.first_reject.or(first);
    }

    fn records(&self) -> usize {
        self.regions.iter().map(|r| r.recs.len()).sum()
    }

    /// Appends one point's record to its region (a zero normal reads as
    /// none, as [`point_normal`] has it).
    #[inline(always)]
    fn push(
        &mut self,
        loc: &Locator,
        p: [f64; 3],
        normal: Option<[f32; 3]>,
        color: Option<[u8; 4]>,
    ) -> Result<()> {
        let (f, rel) = loc.locate(p)?;
        let key = Grid::pack(f.map(|x| x as i64));
        self.points += 1;
        let Some(inbox) = self.regions.get_mut(region_of(key, REGION_BITS)) else {
            return Ok(());
        };
        let normal = normal.filter(|n| *n != [0.0; 3]);
        self.with_normals += normal.is_some() as u64;
        match color {
            Some(c) => {
                inbox.colors.resize(inbox.recs.len(), [0; 4]);
                inbox.colors.push(c);
            }
            None if !inbox.colors.is_empty() => inbox.colors.push([0; 4]),
            None => {}
        }
        inbox.recs.push(Pending::new(
            key,
            loc.offset(f, rel),
            normal,
            color.is_some(),
        ));
        if let Some(c) = inbox.counts.get_mut(table_of(key, REGION_BITS)) {
            *c += 1;
        }
        Ok(())
    }

    /// Partitions points `range` of `batch`.
    fn fill_batch(
        &mut self,
        loc: &Locator,
        batch: &PointBatch,
        range: std::ops::Range<usize>,
    ) -> Result<()> {
        let has_n = batch.normals.len() == batch.len() && batch.normal_source.len() == batch.len();
        let has_c = batch.colors.len() == batch.len();
        // The callers split `0..batch.len()`.
        let points = &batch.positions[range.clone()];
        for (i, &p) in range.zip(points) {
            let color = if has_c {
                batch.colors.get(i).copied()
            } else {
                None
            };
            self.push(loc, p, point_normal(batch, i, has_n), color)?;
        }
        Ok(())
    }

    /// Partitions a span of fixed-size binary records as it decodes them:
    /// the same points as [`SpanPart::fill_batch`] of the span's parsed
    /// batch, without the batch; by columns where the layout has them
    /// ([`FixedPoints::decode_columns`]).
    /// `avx2`: the CPU has AVX2 and FMA ([`crate::cpu::avx2_fma`]).
    fn fill_fixed(&mut self, loc: &Locator, span: &FixedPoints, avx2: bool) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the caller found AVX2 and FMA.
            return unsafe { self.fill_fixed_avx2(loc, span) };
        }
        let _ = avx2;
        self.fill_fixed_body(loc, span)
    }

    /// [`SpanPart::fill_fixed`] compiled for AVX2: the column loops
    /// (selects, compares, `f64` rounding) then run four rows an
    /// instruction instead of two, or one. No fused multiply-adds are
    /// made (Rust does not contract `a * b + c`), so the records are the
    /// same bits (test `avx2_span_parts_are_the_plain_ones`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_fixed_avx2(&mut self, loc: &Locator, span: &FixedPoints) -> Result<()> {
        self.fill_fixed_body(loc, span)
    }

    #[inline(always)]
    fn fill_fixed_body(&mut self, loc: &Locator, span: &FixedPoints) -> Result<()> {
        let (mut rejects, mut first) = (Rejects::default(), None);
        let by_columns = span.decode_columns(
            &mut rejects,
            &mut first,
            #[inline(always)]
            |c| self.push_columns(loc, c),
        )?;
        if !by_columns {
            // Inlined into each of the decoder's four loops: called through
            // a record on the stack instead, the load of the record stalled
            // on its stores (40% of the pass in `perf`).
            span.decode(
                &mut rejects,
                &mut first,
                #[inline(always)]
                |q| self.push(loc, q.position, q.normal, q.color),
            )?;
        }
        self.note_rejects(&rejects, first);
        Ok(())
    }

    /// [`SpanPart::push`] of each row of `c`, in order: the cell
    /// coordinates, keys and offsets computed first as loops over the
    /// columns (packed SSE2, see [`floor_in_range`] and [`axis_bits`]),
    /// then the records appended. The same arithmetic as
    /// [`Locator::locate`] and [`Locator::offset`], so the same records.
    #[inline(always)]
    fn push_columns(&mut self, loc: &Locator, c: &Columns) -> Result<()> {
        let n = c.len.min(COLUMN_ROWS);
        let (o, inv, h, half) = (loc.grid.origin, loc.inv, loc.grid.cell, loc.half);
        let range = AXIS_HALF_RANGE as f64;
        let mut key = [0u64; COLUMN_ROWS];
        let mut d = [[0.0f32; COLUMN_ROWS]; 3];
        let mut outside = 0usize;
        for a in 0..3 {
            let shift = (2 - a as u32) * AXIS_BITS;
            let (p, d) = (&c.position[a][..n], &mut d[a][..n]);
            for ((&p, d), key) in p.iter().zip(d).zip(&mut key[..n]) {
                let rel = p - o[a];
                let s = rel * inv;
                outside += !(s >= -range && s < range) as usize;
                let f = floor_in_range(s);
                *d = (rel - (f + 0.5) * h).clamp(-half, half) as f32;
                *key |= axis_bits(f) << shift;
            }
        }
        if outside > 0 {
            // Let `push` name the first point outside the key range.
            for k in 0..n {
                let p = [0, 1, 2].map(|a| c.position[a][k]);
                let normal = [0, 1, 2].map(|a| c.normal[a][k]);
                self.push(loc, p, Some(normal), None)?;
            }
            return Ok(());
        }
        let mut with_normals = 0;
        for k in 0..n {
            let key = key[k];
            let normal = [c.normal[0][k], c.normal[1][k], c.normal[2][k]];
            let has_normal = normal != [0.0; 3];
            with_normals += has_normal as u64;
            let Some(inbox) = self.regions.get_mut(region_of(key, REGION_BITS)) else {
                continue;
            };
            inbox.recs.push(Pending {
                key: [key as u32, (key >> 32) as u32],
                d: [d[0][k], d[1][k], d[2][k]],
                normal: if has_normal { normal } else { [0.0; 3] },
            });
            if !inbox.colors.is_empty() {
                inbox.colors.push([0; 4]);
            }
            if let Some(c) = inbox.counts.get_mut(table_of(key, REGION_BITS)) {
                *c += 1;
            }
        }
        self.with_normals += with_normals;
        self.points += n as u64;
        Ok(())
    }
}

impl Parsed for SpanPart {
    fn points(&self) -> u64 {
        self.points
    }
    fn triangles(&self) -> u64 {
        0
    }
}

/// The second partition: one region's tables.
struct Region {
    tables: Vec<Table>,
}

/// Adds region `r` of every part (in input order) to the region's tables:
/// a stable counting sort by table into `sorted` (which stays in L2; each
/// record is read once, sequentially), then each table adds its run.
/// `avx2` as for [`SpanPart::fill_fixed`].
fn flush_region(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
    avx2: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller found AVX2 and FMA.
        return unsafe { flush_region_avx2(region, r, parts, sorted, arena) };
    }
    let _ = avx2;
    flush_region_body(region, r, parts, sorted, arena)
}

/// [`flush_region`] compiled for AVX2 (the same sums in the same order,
/// as for [`SpanPart::fill_fixed`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn flush_region_avx2(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
) {
    flush_region_body(region, r, parts, sorted, arena)
}

#[inline(always)]
fn flush_region_body(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
) {
    let inboxes = || parts.iter().filter_map(|p| p.regions.get(r));
    let mut at = [0usize; TABLES];
    let mut sum = 0;
    for (t, start) in at.iter_mut().enumerate() {
        *start = sum;
        sum += inboxes()
            .map(|b| b.counts.get(t).copied().unwrap_or(0) as usize)
            .sum::<usize>();
    }
    if sum == 0 {
        return;
    }
    // Every slot below `sum` is written below; stale records above it are
    // never read.
    if sorted.recs.len() < sum {
        sorted.recs.resize(sum, Pending::default());
    }
    let coloured = inboxes().any(|b| !b.colors.is_empty());
    if coloured && sorted.colors.len() < sum {
        sorted.colors.resize(sum, [0; 4]);
    }
    for b in inboxes() {
        for (j, p) in b.recs.iter().enumerate() {
            if let Some(i) = at.get_mut(table_of(p.key(), REGION_BITS)) {
                if let Some(slot) = sorted.recs.get_mut(*i) {
                    *slot = *p;
                }
                if coloured {
                    if let Some(slot) = sorted.colors.get_mut(*i) {
                        *slot = b.colors.get(j).copied().unwrap_or_default();
                    }
                }
                *i += 1;
            }
        }
    }
    let mut start = 0;
    for (table, &end) in region.tables.iter_mut().zip(&at) {
        // The tables' ends are the prefix sums of the counts, at most
        // `sum`, and both arrays were grown to `sum` above: in bounds.
        let points = &sorted.recs[start..end];
        let colors = match coloured {
            true => &sorted.colors[start..end],
            false => &[],
        };
        table.add(points, colors, arena);
        start = end;
    }
}

/// A flush task's counting-sort buffer: records and, for coloured inputs,
/// their colours (see [`Inbox`]).
#[derive(Default)]
struct Sorted {
    recs: Vec<Pending>,
    colors: Vec<[u8; 4]>,
}

/// What one flush task owns: its first region's number, its regions, its
/// sort buffer and its arena.
type Owned<'a> = (usize, &'a mut [Region], &'a mut Sorted, &'a mut Cells);

/// Pass 1 for point inputs, partitioned so that cell records are updated
/// while they sit in cache.
///
/// How it works: the key space is split by the top bits of a key hash into
/// [`REGIONS`] regions of [`TABLES`] small cell tables each. A point is not
/// added to its cell at once: its [`Pending`] record is appended to its
/// region's vector in a [`SpanPart`] (a sequential write to one of a few
/// dozen streams, which the hardware write-combines). When
/// [`FLUSH_RECORDS`] points wait, each region in turn is counting-sorted by
/// table into a buffer that stays in L2, and each table adds its run while
/// its few hundred cells are in cache. Adding each point at once instead
/// touches a random record of a table far larger than the cache: on the
/// generated 20M-point statue (points in random surface order, 225k cells,
/// 46 MB of records) every point missed cache, and sorting each pipeline
/// batch by cell did not help, because a batch of ~170k points touches each
/// cell less than once (docs/bench). Buffering across batches is what
/// gathers several points per cell: each table run adds about `REGIONS x
/// REGION_PENDING / cells` points per cell (9.3 at 225k cells). Two
/// partitions of 32 instead of one of 1024: writing to 1024 streams at once
/// cost more than the whole second partition (measured; the hardware tracks
/// a few dozen write streams).
///
/// Threads: [`ParallelClusterer::stream`] partitions each span on the
/// rayon worker that parses it, straight from the file's records where the
/// source hands them out ([`ScanSource::fixed_points`]: a binary PLY
/// without lists), from the parsed batch otherwise; the parts reach
/// [`ParallelClusterer::add_part`] in file order. [`ParallelClusterer::add_points`]
/// partitions `threads` slices of a batch on as many rayon tasks. A flush
/// runs `threads` rayon tasks, task `t` owning a contiguous range of
/// regions and reading every waiting part's records for them in input
/// order. No two tasks touch one table, nothing is locked or merged, and
/// every cell sees its points in input order: its sums, and the
/// representatives, are bit-identical to one [`Clusterer`]'s, for any
/// number of threads and whichever path read the points. The output lists
/// the cells table by table, in first-sight order within a table, also
/// independent of the number of threads.
///
/// Memory: `cells x` [`BYTES_PER_CELL`] (the tables) plus, in
/// [`ParallelClusterer::stream`], [`pending_bytes`] of span parts and sort
/// buffers (allocated up front; a part's region vector grows only when a
/// span brings it more than its margin), plus the partly filled arena
/// blocks (`REGIONS x TABLES x (BLOCK - 1) x 128` bytes = 3.9 MiB at most);
/// independent of the number of points. [`ParallelClusterer::add_points`]
/// keeps the parts of at most [`FLUSH_RECORDS`] points plus one batch.
pub struct ParallelClusterer {
    cell: f64,
    grid: Option<Grid>,
    regions: Vec<Region>,
    /// Parts waiting for the next flush, in input order, and their records.
    parts: Vec<SpanPart>,
    waiting: usize,
    /// Emptied parts, for the next spans.
    free: Arc<Mutex<Vec<SpanPart>>>,
    /// One counting-sort buffer per task.
    sorted: Vec<Sorted>,
    /// The cell records of each task's tables (see [`Table`]).
    arenas: Vec<Cells>,
    max_cells: u64,
    stats: ClusterStats,
    first_reject: Option<String>,
    /// The hot loops' AVX2 copies are taken (the CPU has AVX2 and FMA).
    avx2: bool,
}

impl ParallelClusterer {
    pub fn new(cell: f64, origin: Option<[f64; 3]>, threads: usize) -> Result<Self> {
        let grid = match origin {
            Some(o) => Some(Grid::new(o, cell)?),
            None => {
                Grid::new([0.0; 3], cell)?;
                None
            }
        };
        let tasks = threads.clamp(1, REGIONS);
        Ok(ParallelClusterer {
            cell,
            grid,
            regions: (0..REGIONS)
                .map(|_| Region {
                    tables: (0..TABLES).map(|_| Table::default()).collect(),
                })
                .collect(),
            parts: Vec::new(),
            waiting: 0,
            free: Arc::new(Mutex::new(Vec::new())),
            // Allocated here, on the caller's thread, before any batch: a
            // buffer that a pool thread allocates mid-pass comes from that
            // thread's malloc arena and stays resident after the pass
            // (measured: +63 MiB of peak RSS in the later phases), where
            // these, allocated before the first large free, are mappings
            // of their own that go back to the system when dropped.
            sorted: (0..tasks)
                .map(|_| Sorted {
                    recs: Vec::with_capacity(SORTED_RECORDS),
                    colors: Vec::new(),
                })
                .collect(),
            // Reserved (not touched: no resident pages until used) for the
            // same reason: a mapping from the start grows by mremap, where
            // growing from empty leaves the copies below the malloc mmap
            // threshold (several MiB by then) in the pool threads' arenas.
            arenas: (0..tasks)
                .map(|_| Cells::with_capacity(ARENA_RESERVE))
                .collect(),
            max_cells: NO_CELL as u64 - 1,
            stats: ClusterStats::default(),
            first_reject: None,
            avx2: crate::cpu::avx2_fma(),
        })
    }

    /// Refuses to grow past `max` cells (see [`Clusterer::with_max_cells`]).
    pub fn with_max_cells(mut self, max: u64) -> Self {
        self.max_cells = max.min(NO_CELL as u64 - 1);
        self
    }

    /// Occupied cells so far (points still pending may add more).
    pub fn cells(&self) -> usize {
        self.tables().map(Table::len).sum()
    }

    fn tables(&self) -> impl Iterator<Item = &Table> {
        self.regions.iter().flat_map(|r| &r.tables)
    }

    fn check_cells(&self) -> Result<()> {
        let cells = self.cells() as u64;
        if cells > self.max_cells {
            return Err(Error::TooLarge {
                path: Default::default(),
                at: crate::error::Location::File,
                what: format!("occupied cells at cell size {}", self.cell),
                claimed: cells,
                limit: self.max_cells,
            });
        }
        Ok(())
    }

    /// Partitions one batch on `threads` rayon tasks (a slice each), then
    /// adds the parts in order (see the type's documentation).
    pub fn add_points(&mut self, batch: &PointBatch) -> Result<()> {
        use rayon::prelude::*;
        let Some(first) = batch.positions.first() else {
            return Ok(());
        };
        let grid = *self.grid.get_or_insert(Grid::new(*first, self.cell)?);
        let loc = Locator::new(grid);
        let tasks = self.sorted.len();
        let len = batch.len();
        let parts = (0..tasks)
            .into_par_iter()
            .map(|t| -> Result<SpanPart> {
                let mut part = SpanPart::new(len / tasks);
                part.fill_batch(&loc, batch, t * len / tasks..(t + 1) * len / tasks)?;
                Ok(part)
            })
            .collect::<Result<Vec<SpanPart>>>()?;
        self.stats.rejects.add(&batch.rejects);
        for part in parts {
            self.add_part(part)?;
        }
        Ok(())
    }

    /// Takes the next part in input order; flushes every region when
    /// [`FLUSH_RECORDS`] points wait.
    pub fn add_part(&mut self, part: SpanPart) -> Result<()> {
        self.stats.points += part.points;
        self.stats.points_with_normals += part.with_normals;
        self.stats.rejects.add(&part.rejects);
        self.waiting += part.records();
        self.parts.push(part);
        if self.waiting >= FLUSH_RECORDS {
            self.flush();
        }
        self.check_cells()
    }

    /// Pass 1 over one source: every span partitioned on the worker that
    /// parses it (from the undecoded records where
    /// [`ScanSource::fixed_points`] has them), the parts added in file
    /// order. The grid origin, when none was given, is the source's first
    /// point, as for [`ParallelClusterer::add_points`].
    pub fn stream(
        &mut self,
        source: &dyn ScanSource,
        cfg: &pipeline::Config,
        progress: &dyn pipeline::Progress,
    ) -> Result<pipeline::RunStats> {
        let grid = match self.grid {
            Some(g) => g,
            None => match first_point(source, cfg)? {
                Some(p) => *self.grid.insert(Grid::new(p, self.cell)?),
                None => return pipeline::run(source, cfg, progress, |_, _| Ok(())),
            },
        };
        let loc = Locator::new(grid);
        // A span of the common input (binary PLY, float positions and
        // normals: 24-byte records); other inputs' parts grow or stay
        // part empty.
        let span_records = cfg.chunk_bytes / 24;
        {
            let mut free = self.free.lock().map_err(|_| poisoned())?;
            let want = stream_parts(cfg.window, span_records);
            while free.len() + self.parts.len() < want {
                free.push(SpanPart::new(span_records));
            }
        }
        let free = Arc::clone(&self.free);
        let avx2 = self.avx2;
        let parse = |span: &ChunkSpan| -> Result<SpanPart> {
            let part = free.lock().map_err(|_| poisoned())?.pop();
            let mut part = part.unwrap_or_else(|| SpanPart::new(span_records));
            match source.fixed_points(span)? {
                Some(records) => part.fill_fixed(&loc, &records, avx2)?,
                None => {
                    if let Batch::Points(b) = source.parse(span)? {
                        part.fill_batch(&loc, &b, 0..b.len())?;
                        part.note_rejects(&b.rejects, b.first_reject);
                    }
                }
            }
            Ok(part)
        };
        pipeline::run_with(source, cfg, progress, parse, |span, part| {
            if let (None, Some(at)) = (&self.first_reject, part.first_reject) {
                self.first_reject = Some(source.info().place(span.member, at));
            }
            self.add_part(part)
        })
    }

    /// Where the first row that the readers dropped is (`FILE: line L` or
    /// `FILE: byte B`), over every source streamed so far.
    pub fn first_reject(&self) -> Option<&str> {
        self.first_reject.as_deref()
    }

    /// Adds every waiting part to its tables, each region by its owning
    /// task, and returns the parts, emptied, to the free list.
    fn flush(&mut self) {
        use rayon::prelude::*;
        let n = self.regions.len();
        let tasks = self.sorted.len();
        // Owner `t` gets regions `t n / tasks ..`.
        let mut owned: Vec<Owned> = Vec::with_capacity(tasks);
        let mut regions = &mut self.regions[..];
        for (t, (sorted, arena)) in self.sorted.iter_mut().zip(&mut self.arenas).enumerate() {
            let size = (t + 1) * n / tasks - t * n / tasks;
            let (mine, rest) = std::mem::take(&mut regions).split_at_mut(size);
            regions = rest;
            owned.push((t * n / tasks, mine, sorted, arena));
        }
        let (parts, avx2) = (&self.parts[..], self.avx2);
        owned
            .into_par_iter()
            .for_each(|(first, mine, sorted, arena)| {
                for (j, region) in mine.iter_mut().enumerate() {
                    flush_region(region, first + j, parts, sorted, arena, avx2);
                }
            });
        self.waiting = 0;
        let mut done = std::mem::take(&mut self.parts);
        done.iter_mut().for_each(SpanPart::clear);
        // A poisoned list only loses the parts for reuse.
        if let Ok(mut free) = self.free.lock() {
            free.append(&mut done);
        }
    }

    /// Adds the pending points and computes the representatives, table by
    /// table on the rayon pool, straight into the output's vectors.
    pub fn finish(mut self) -> Result<Clustering> {
        use rayon::prelude::*;
        let Some(grid) = self.grid else {
            return Err(Error::Invalid(
                "the scan holds no points to simplify".into(),
            ));
        };
        self.flush();
        self.check_cells()?;
        // Unmapping the span parts (~100 MiB) is kernel work on one
        // thread: done beside the representatives, not before them.
        let spare = (
            std::mem::take(&mut self.free),
            std::mem::take(&mut self.sorted),
        );
        let any_color = self.arenas.iter().any(Cells::any_color);
        // Region `r` belongs to task `r tasks / n` (see `flush`).
        let (n, tasks) = (self.regions.len(), self.arenas.len());
        let tables: Vec<(usize, Table)> = self
            .regions
            .into_iter()
            .enumerate()
            .flat_map(|(r, region)| {
                let owner = (0..tasks).rfind(|&t| t * n / tasks <= r).unwrap_or(0);
                region.tables.into_iter().map(move |t| (owner, t))
            })
            .collect();
        let cells: usize = tables.iter().map(|(_, t)| t.len()).sum();
        let mut out = Clustering::zeroed(
            grid,
            InputKind::Points,
            Vec::with_capacity(cells),
            cells,
            any_color,
            self.stats,
        );
        let mut rest = Represented {
            positions: &mut out.positions,
            normals: &mut out.normals,
            colors: &mut out.colors,
            counts: &mut out.counts,
        };
        let mut jobs = Vec::with_capacity(tables.len());
        for (owner, t) in &tables {
            let (mine, others) = rest.split(t.len());
            rest = others;
            jobs.push((*owner, t, mine));
        }
        let arenas = &self.arenas;
        let none = Cells::default();
        rayon::join(
            move || drop(spare),
            || {
                jobs.into_par_iter().for_each(|(owner, t, to)| {
                    let arena = arenas.get(owner).unwrap_or(&none);
                    to.fill(InputKind::Points, grid, arena, t.cells(), &t.keys);
                })
            },
        );
        for (_, t) in tables {
            out.keys.extend(t.keys);
        }
        Ok(out)
    }
}

/// The first point a source delivers (its first kept row), or `None` when
/// it has none; decodes no more than it must.
fn first_point(source: &dyn ScanSource, cfg: &pipeline::Config) -> Result<Option<[f64; 3]>> {
    for span in source.chunks(cfg.chunk_bytes.max(4096)) {
        let span = span?;
        if let Some(records) = source.fixed_points(&span)? {
            let (mut rejects, mut at) = (Rejects::default(), None);
            let mut first = None;
            // `Err` stops the decoding at the first kept row.
            let _ = records.decode(&mut rejects, &mut at, |q| {
                first = Some(q.position);
                Err(())
            });
            if first.is_some() {
                return Ok(first);
            }
        } else if let Batch::Points(b) = source.parse(&span)? {
            if let Some(&p) = b.positions.first() {
                return Ok(Some(p));
            }
        }
    }
    Ok(None)
}

fn poisoned() -> Error {
    Error::Invalid("a pass-1 worker panicked".into())
}

/// The hot-loop form of a [`Grid`]: the cell's reciprocal and half size
/// computed once.
#[derive(Debug, Clone, Copy)]
struct Locator {
    grid: Grid,
    inv: f64,
    half: f64,
}

impl Locator {
    fn new(grid: Grid) -> Self {
        Locator {
            grid,
            inv: 1.0 / grid.cell,
            half: 0.5 * grid.cell,
        }
    }

    /// The integer cell coordinates of `p` (as floats) and `p` relative to
    /// the origin; an error naming the point when it is not finite or
    /// outside the key range.
    #[inline(always)]
    fn locate(&self, p: [f64; 3]) -> Result<([f64; 3], [f64; 3])> {
        let o = self.grid.origin;
        let rel = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        let s = [rel[0] * self.inv, rel[1] * self.inv, rel[2] * self.inv];
        // `floor(x)` lies in `[-range, range)` exactly when `x` does, the
        // bounds being integers.
        let range = AXIS_HALF_RANGE as f64;
        if !s.iter().all(|&x| x >= -range && x < range) {
            // Not finite or outside the key range: let `coords` word it.
            self.grid.coords(p)?;
        }
        Ok((s.map(floor_in_range), rel))
    }

    /// `rel` relative to the centre of cell `f`. Within the cell by
    /// construction, up to the rounding of the product; clamped so that
    /// every sum stays cell-bounded.
    #[inline(always)]
    fn offset(&self, f: [f64; 3], rel: [f64; 3]) -> [f64; 3] {
        let (h, half) = (self.grid.cell, self.half);
        [
            (rel[0] - (f[0] + 0.5) * h).clamp(-half, half),
            (rel[1] - (f[1] + 0.5) * h).clamp(-half, half),
            (rel[2] - (f[2] + 0.5) * h).clamp(-half, half),
        ]
    }
}

/// `x.floor()` for `|x| < 2^51`, by rounding to the nearest integer with
/// the `1.5 x 2^52` constant (whose ulp is 1) and stepping down where that
/// rounded up: exact, and `+0.0` for every zero result, as the `floor` of
/// truncation it replaces (`x as i64 as f64`). Neither `f64::floor` (a
/// libm call without SSE4.1, 12% of pass 1 in `perf`) nor the truncation
/// (no packed `f64 -> i64` conversion before AVX-512) vectorises on the
/// x86-64 baseline; these adds and compares do, two rows per SSE2
/// instruction.
#[inline(always)]
fn floor_in_range(x: f64) -> f64 {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let t = (x + ROUND) - ROUND;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// The 21 key bits of a cell coordinate `f` (an integer in
/// `[-AXIS_HALF_RANGE, AXIS_HALF_RANGE)`): `f + AXIS_HALF_RANGE` sits in
/// the low mantissa bits of `f + AXIS_HALF_RANGE + 2^52`, exactly; the same
/// bits as [`Grid::pack`] takes from `f as i64`, without the conversion
/// (see [`floor_in_range`]).
#[inline(always)]
fn axis_bits(f: f64) -> u64 {
    const BIAS: f64 = (AXIS_HALF_RANGE as f64) + 4_503_599_627_370_496.0;
    (f + BIAS).to_bits() & ((1u64 << AXIS_BITS) - 1)
}

/// Point `i`'s normal, when the batch has normals and this point has a
/// non-zero one (a [`Pending`] record writes "none" as zero).
#[inline(always)]
fn point_normal(batch: &PointBatch, i: usize, has_n: bool) -> Option<[f32; 3]> {
    if !has_n || batch.normal_source.get(i) == Some(&NormalSource::None) {
        return None;
    }
    batch.normals.get(i).copied().filter(|n| *n != [0.0; 3])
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch of `n` points on a wavy surface in the unit square, with
    /// unit normals (every seventh point without one) and, when `colored`,
    /// colours that vary from point to point.
    fn batch(n: usize, seed: u64, colored: bool) -> PointBatch {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut b = PointBatch::default();
        for i in 0..n {
            let (u, v) = (next(), next());
            b.positions.push([u, v, 0.1 * (6.0 * u).sin() * v]);
            let n = [next() - 0.5, next() - 0.5, 1.0];
            let len = dot(n, n).sqrt();
            let none = i % 7 == 3;
            b.normals.push(match none {
                true => [0.0; 3],
                false => n.map(|c| (c / len) as f32),
            });
            b.normal_source.push(match none {
                true => NormalSource::None,
                false => NormalSource::Measured,
            });
            if colored {
                b.colors
                    .push([(i * 37) as u8, (i * 11) as u8, 200, (i % 256) as u8]);
            }
        }
        b
    }

    /// The AVX2 copies of the span fill and of the region flush give the
    /// plain ones' clustering bit for bit (same representatives, normals
    /// and counts), bad and unnormalised normals and a NaN row included,
    /// on one thread and on three.
    #[test]
    fn avx2_span_parts_are_the_plain_ones() {
        if !crate::cpu::avx2_fma() {
            eprintln!(
                "kernels compared: none (no AVX2+FMA on this CPU: the plain span fill alone runs)"
            );
            return;
        }
        eprintln!("kernels compared: span fill and region flush, AVX2 against plain");
        let b = batch(60_000, 11, false);
        let mut body = Vec::new();
        for (i, (p, n)) in b.positions.iter().zip(&b.normals).enumerate() {
            let mut n = *n;
            match i % 997 {
                1 => n = [f32::NAN, 0.0, 1.0],
                2 => n = [f32::INFINITY, 0.0, 0.0],
                3 => n = [3.0, 4.0, 0.0],
                4 => n = [1e-30, 0.0, 0.0],
                _ => {}
            }
            let x = if i == 30_001 { f32::NAN } else { p[0] as f32 };
            for v in [x, p[1] as f32, p[2] as f32, n[0], n[1], n[2]] {
                body.extend_from_slice(&v.to_le_bytes());
            }
        }
        let mut bytes = format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\nend_header\n",
            b.len()
        )
        .into_bytes();
        bytes.extend_from_slice(&body);
        let src = crate::scan::ply::PlySource::from_bytes("avx2.ply", bytes).unwrap();
        let cfg = pipeline::Config {
            chunk_bytes: 64 << 10,
            window: 3,
        };
        for threads in [1, 3] {
            let run = |avx2: bool| {
                let mut c = ParallelClusterer::new(0.02, None, threads).unwrap();
                c.avx2 = avx2;
                c.stream(&src, &cfg, &pipeline::NoProgress).unwrap();
                c.finish().unwrap()
            };
            let (a, p) = (run(true), run(false));
            assert!(a.stats.cells > 1000, "{:?}", a.stats);
            assert_eq!(a.stats, p.stats);
            assert_eq!(a.keys, p.keys);
            let bits = |v: &[[f32; 3]]| v.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>();
            assert_eq!(bits(&a.positions), bits(&p.positions));
            assert_eq!(bits(&a.normals), bits(&p.normals));
            assert_eq!(a.counts, p.counts);
        }
    }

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
        let with = Pending::new(0, [0.0; 3], Some([0.0, 0.0, 1.0]), false);
        let without = Pending::new(0, [0.0; 3], None, false);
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

    /// Colours live beside the cell records: a cell's colour is the rounded
    /// mean of its coloured points only (colourless points in the same
    /// cell leave it alone), the same from one clusterer as from the
    /// partitioned one on any number of tasks; an input without colours
    /// allocates no colour sums and reports no colours.
    #[test]
    fn colours_beside_the_cells() {
        let cell = 0.05;
        let (coloured, plain) = (batch(30_000, 1, true), batch(30_000, 2, false));
        let grid = Grid::new(coloured.positions[0], cell).unwrap();
        let mut want: CellMap<([u64; 4], u64)> = CellMap::default();
        for (p, c) in coloured.positions.iter().zip(&coloured.colors) {
            let e = want
                .entry(Grid::pack(grid.coords(*p).unwrap()))
                .or_default();
            for a in 0..4 {
                e.0[a] += c[a] as u64;
            }
            e.1 += 1;
        }
        let mut one = Clusterer::new(InputKind::Points, cell, None).unwrap();
        one.add_points(&coloured).unwrap();
        one.add_points(&plain).unwrap();
        let one = one.finish().unwrap();
        let of = |c: &Clustering| -> CellMap<[u8; 4]> {
            c.keys
                .iter()
                .copied()
                .zip(c.colors.iter().copied())
                .collect()
        };
        let serial = of(&one);
        assert_eq!(serial.len(), one.keys.len());
        for (key, colour) in &serial {
            let expected = want
                .get(key)
                .map_or([0; 4], |&(sum, n)| sum.map(|s| ((s + n / 2) / n) as u8));
            assert_eq!(*colour, expected, "cell {key:x}");
        }
        assert!(
            serial.values().any(|c| *c == [0; 4]),
            "some cells hold only colourless points"
        );
        for threads in [1, 3] {
            let mut par = ParallelClusterer::new(cell, None, threads).unwrap();
            par.add_points(&coloured).unwrap();
            par.add_points(&plain).unwrap();
            let par = par.finish().unwrap();
            assert_eq!(of(&par), serial);
            let counts: CellMap<u64> = one
                .keys
                .iter()
                .copied()
                .zip(one.counts.iter().copied())
                .collect();
            let par_counts: CellMap<u64> = par
                .keys
                .iter()
                .copied()
                .zip(par.counts.iter().copied())
                .collect();
            assert_eq!(par_counts, counts);
        }
        let mut par = ParallelClusterer::new(cell, None, 2).unwrap();
        par.add_points(&plain).unwrap();
        par.flush();
        assert!(par.arenas.iter().all(|a| a.colors.is_empty()));
        let plain_out = par.finish().unwrap();
        assert!(plain_out.colors.is_empty());
        assert_eq!(plain_out.stats.points, 30_000);
    }

    /// `floor_in_range` is `floor` bit for bit (zero results `+0.0`, as
    /// the truncation it replaced gave) over the key range, at the values
    /// where rounding to nearest and flooring part: integers, halves, and
    /// one ulp either side of them; and `axis_bits` of the result is the
    /// field `Grid::pack` takes from `as i64`.
    #[test]
    fn floor_in_range_is_floor_and_axis_bits_is_pack() {
        let range = AXIS_HALF_RANGE as f64;
        let mut xs = vec![0.0, -0.0, range - 0.5, -range, range - f64::EPSILON * range];
        for i in -2000i64..2000 {
            for base in [i as f64, i as f64 + 0.5, i as f64 * 523.25 + 0.5] {
                xs.extend([base, base.next_up(), base.next_down()]);
            }
        }
        for x in xs.into_iter().filter(|x| (-range..range).contains(x)) {
            let f = floor_in_range(x);
            let want = if x.floor() == 0.0 { 0.0 } else { x.floor() };
            assert_eq!(f.to_bits(), want.to_bits(), "floor({x:e})");
            let k = [f as i64, 0, 0];
            assert_eq!(
                axis_bits(f) << (2 * AXIS_BITS),
                Grid::pack(k) & !((1 << (2 * AXIS_BITS)) - 1),
                "{x:e}"
            );
        }
    }
}
