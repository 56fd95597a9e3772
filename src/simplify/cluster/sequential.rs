//! The one-thread clusterer: [`Clusterer`] takes point (or vertex) batches
//! and, for meshes, face batches in file order on the caller's thread, and
//! adds each point to its cell at once through a hash map (with a
//! direct-mapped cache of recent cells in front of it). Output: a
//! [`Clustering`] from [`Clusterer::finish`]. Memory: `cells x`
//! [`BYTES_PER_CELL`](super::BYTES_PER_CELL), at most twice that while the
//! map grows, plus 16 bytes per input vertex and per surviving face for
//! meshes (faces arrive after every vertex, so each vertex's cell and
//! position are kept).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::HashSet;
use std::hash::BuildHasherDefault;

use crate::error::{Error, Result};
use crate::scan::{FaceBatch, PointBatch};
use glam::{DVec3, Vec3};

use super::cells::{point_normal, Cells, PointRecord};
use super::grid::{CellHasher, CellKey, CellMap, Grid, GridLocator, AXIS_BITS};
use super::{representatives, ClusterStats, Clustering, InputKind};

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

pub(super) const NO_CELL: u32 = u32::MAX;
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
        let loc = GridLocator::new(grid);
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
                &PointRecord::new(key, loc.offset(f, rel), normal, color.is_some()),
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
            let v = [0, 1, 2].map(|j| Vec3::from(self.vertex_pos[t[j] as usize]).as_dvec3());
            let cr = (v[1] - v[0]).cross(v[2] - v[0]);
            let len = cr.length();
            if len > 0.0 && len.is_finite() {
                let n = cr / len;
                let area = 0.5 * len;
                for (j, &ci) in cells.iter().enumerate() {
                    if cells[..j].contains(&ci) {
                        continue;
                    }
                    let c = grid.centre_local(Grid::unpack(self.keys[ci as usize]));
                    // Plane n . x = n . v0, written relative to the cell centre.
                    let d = n.dot(v[0] - DVec3::from(c));
                    self.cells.add_face(ci as usize, n.to_array(), d, area);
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
