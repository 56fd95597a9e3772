//! The locator's grid: [`Locator::new`] takes the mesh and builds a
//! hashed uniform grid whose occupied cells list every triangle within the
//! reach of their centre, sorted by a lower bound of the distance (two
//! passes over the same cells: counted, then filled, so that the lists are
//! one flat array); the lookups ([`Locator::cell_key`],
//! [`Locator::cell_order`]) name the cell of a point. Memory as in the
//! module documentation of [`super`]; built on the calling thread, read by
//! any number.

use glam::Vec3;

use crate::error::{Error, Result};

use super::kernel::Kernel;
use super::tri::Tri;
use super::Locator;

/// Most (cell, triangle) entries a locator may list (512 MiB of `u32`):
/// about 29 a triangle at the default reach, so meshes of millions of
/// triangles fit; a reach many cells wide is refused before it allocates.
const MAX_ENTRIES: u64 = 1 << 27;

/// Bits per axis of a packed grid key.
const AXIS_BITS: u32 = 21;
const AXIS_CELLS: i64 = 1 << AXIS_BITS;
pub(super) const EMPTY: u64 = u64::MAX;

impl Locator {
    /// Builds the grid over `triangles` with cells of `cell` and maximum
    /// distance `max_dist` (both in the units of `positions`). `res[t]` is
    /// triangle `t`'s tile resolution (the seam margins are in its texels,
    /// see [`Tri::square`]).
    pub fn new(
        positions: &[[f32; 3]],
        triangles: &[[u32; 3]],
        res: &[u16],
        cell: f32,
        max_dist: f32,
    ) -> Result<Locator> {
        if !(cell > 0.0 && cell.is_finite() && max_dist >= 0.0 && max_dist.is_finite()) {
            return Err(Error::Invalid(format!(
                "locator: cell {cell} and distance {max_dist} must be positive and finite"
            )));
        }
        let pos = |i: u32| -> Result<Vec3> {
            positions
                .get(i as usize)
                .map(|&p| Vec3::from(p))
                .filter(|p| p.is_finite())
                .ok_or_else(|| {
                    Error::Invalid(format!(
                        "locator: vertex {i} is missing or not finite ({} vertices)",
                        positions.len()
                    ))
                })
        };
        let mut tris = Vec::with_capacity(triangles.len());
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (t, tri) in triangles.iter().enumerate() {
            let [p0, p1, p2] = [pos(tri[0])?, pos(tri[1])?, pos(tri[2])?];
            lo = lo.min(p0.min(p1).min(p2));
            hi = hi.max(p0.max(p1).max(p2));
            let r = f32::from(res.get(t).copied().unwrap_or(1).max(1));
            tris.push(Tri::new(p0, p1, p2, r));
        }
        let origin = lo - Vec3::splat(max_dist + cell);
        let span = ((hi - origin) / cell).max_element();
        if span.is_nan() || span >= (AXIS_CELLS - 2) as f32 {
            return Err(Error::Invalid(format!(
                "locator: the mesh spans {span:.0} cells of {cell} on one axis, more than {}",
                AXIS_CELLS - 2
            )));
        }
        let mut loc = Locator {
            tris,
            origin,
            inv_cell: 1.0 / cell,
            max_dist2: max_dist * max_dist,
            slots: Vec::new(),
            mask: 0,
            shift: 63,
            entries: Vec::new(),
            near: Vec::new(),
            near_unit: 0.0,
            cell,
            kernel: Kernel::detect(),
        };
        loc.fill(cell, max_dist)?;
        Ok(loc)
    }

    /// Counts, then fills, the cell lists (two passes over the same cells,
    /// so that the lists are one flat array without a sort).
    fn fill(&mut self, cell: f32, max_dist: f32) -> Result<()> {
        let reach = max_dist + cell * 0.5 * 3f32.sqrt();
        self.near_unit = reach / 255.0;
        let mut total = 0u64;
        let mut counts: Vec<(u64, u32)> = Vec::new();
        let mut index: crate::simplify::cluster::CellMap<u32> = Default::default();
        for pass in 0..2 {
            let mut cursor: Vec<u32> = Vec::new();
            if pass == 1 {
                let cells = counts.len();
                let cap = (cells * 2).next_power_of_two().max(16);
                self.slots = vec![(EMPTY, 0, 0); cap];
                self.mask = cap - 1;
                self.shift = 64 - cap.trailing_zeros();
                let mut start = 0u32;
                cursor.reserve(cells);
                for &(key, n) in &counts {
                    self.insert(key, start, n);
                    cursor.push(start);
                    start += n;
                }
                self.entries = vec![0; start as usize];
                self.near = vec![0; start as usize];
            }
            for (t, tri) in self.tris.iter().enumerate() {
                if tri.n == Vec3::ZERO {
                    continue;
                }
                let p1 = tri.v0 + tri.e1;
                let p2 = tri.v0 + tri.e2;
                let lo = tri.v0.min(p1).min(p2) - Vec3::splat(max_dist);
                let hi = tri.v0.max(p1).max(p2) + Vec3::splat(max_dist);
                let c0 = ((lo - self.origin) * self.inv_cell).floor();
                let c1 = ((hi - self.origin) * self.inv_cell).floor();
                for z in c0.z as i64..=c1.z as i64 {
                    for y in c0.y as i64..=c1.y as i64 {
                        for x in c0.x as i64..=c1.x as i64 {
                            let centre = self.origin
                                + (Vec3::new(x as f32, y as f32, z as f32) + 0.5) * cell;
                            // The plane test is the cheap reject; the exact
                            // distance also drops the cells near the plane
                            // but beside the triangle (the box's corners).
                            if tri.n.dot(centre - tri.v0).abs() > reach {
                                continue;
                            }
                            let d2 = tri.dist2(centre);
                            if d2 > reach * reach {
                                continue;
                            }
                            let key = pack(x, y, z);
                            if pass == 0 {
                                total += 1;
                                if total > MAX_ENTRIES {
                                    return Err(Error::Invalid(format!(
                                        "locator: {} triangles at cells of {cell} with a reach \
                                         of {max_dist} need more than {MAX_ENTRIES} cell entries \
                                         ({} MiB): the reach is too large for the cell size \
                                         (use a smaller --max-distance or a coarser mesh)",
                                        self.tris.len(),
                                        (MAX_ENTRIES * 4) >> 20
                                    )));
                                }
                                let next = counts.len() as u32;
                                let i = *index.entry(key).or_insert(next);
                                if i == next {
                                    counts.push((key, 0));
                                }
                                counts[i as usize].1 += 1;
                            } else if let Some(&i) = index.get(&key) {
                                let at = cursor[i as usize] as usize;
                                self.entries[at] = t as u32;
                                // Rounded down: a lower bound.
                                self.near[at] = (d2.sqrt() / self.near_unit).min(255.0) as u8;
                                cursor[i as usize] += 1;
                            }
                        }
                    }
                }
            }
        }
        self.sort_lists();
        Ok(())
    }

    /// Sorts every cell's list by its lower bound, nearest first (ties by
    /// triangle, so the order is deterministic).
    fn sort_lists(&mut self) {
        let mut pairs: Vec<(u8, u32)> = Vec::new();
        for &(key, start, len) in &self.slots {
            if key == EMPTY {
                continue;
            }
            let r = start as usize..(start + len) as usize;
            let (Some(ids), Some(near)) = (self.entries.get_mut(r.clone()), self.near.get_mut(r))
            else {
                continue;
            };
            pairs.clear();
            pairs.extend(near.iter().copied().zip(ids.iter().copied()));
            pairs.sort_unstable();
            for ((n, id), &(pn, pid)) in near.iter_mut().zip(ids.iter_mut()).zip(&pairs) {
                *n = pn;
                *id = pid;
            }
        }
    }

    fn insert(&mut self, key: u64, start: u32, len: u32) {
        let mut i = hash(key, self.shift) & self.mask;
        while self.slots[i].0 != EMPTY {
            i = (i + 1) & self.mask;
        }
        self.slots[i] = (key, start, len);
    }

    /// The packed key of the grid cell holding `p` (`u64::MAX` outside the
    /// grid): queries sorted by it reuse one cell's triangles from cache.
    #[inline]
    pub fn cell_key(&self, p: [f32; 3]) -> u64 {
        let c = (Vec3::from(p) - self.origin) * self.inv_cell;
        if !(c.min_element() >= 0.0 && c.max_element() < (AXIS_CELLS - 1) as f32) {
            return EMPTY;
        }
        // Non-negative: truncation is the floor (and no libm call, which
        // `floor` is on the x86-64 baseline).
        pack(c.x as i64, c.y as i64, c.z as i64)
    }

    /// The cell keys of `points` with their indices, grouped by cell (the
    /// order in which queries reuse each cell's candidates): a stable
    /// radix sort on 16 bits of a hash of the key, two passes of 8 bits,
    /// which costs a fraction of a comparison sort of the keys. Cells
    /// whose hashes collide interleave, which only costs reloading their
    /// candidates.
    pub fn cell_order(&self, points: impl Iterator<Item = [f32; 3]>) -> Vec<(u64, u32)> {
        let mut a: Vec<(u64, u32)> = points
            .enumerate()
            .map(|(i, p)| (self.cell_key(p), i as u32))
            .collect();
        let digit = |k: u64, pass: u32| (hash(k, 48) >> (8 * pass)) & 0xff;
        let mut b = vec![(0u64, 0u32); a.len()];
        for pass in 0..2 {
            let mut start = [0usize; 256];
            for &(k, _) in &a {
                start[digit(k, pass)] += 1;
            }
            let mut at = 0;
            for s in start.iter_mut() {
                let n = *s;
                *s = at;
                at += n;
            }
            for &x in &a {
                let d = digit(x.0, pass);
                if let Some(slot) = b.get_mut(start[d]) {
                    *slot = x;
                }
                start[d] += 1;
            }
            std::mem::swap(&mut a, &mut b);
        }
        a
    }

    /// The range of `entries` listed for the cell `key` (see
    /// [`Locator::cell_key`]); empty when the cell lists nothing.
    #[inline]
    pub(super) fn list_of(&self, key: u64) -> std::ops::Range<usize> {
        if key == EMPTY {
            return 0..0;
        }
        let mut i = hash(key, self.shift) & self.mask;
        loop {
            let Some(&(k, start, len)) = self.slots.get(i) else {
                return 0..0;
            };
            if k == key {
                let r = start as usize..(start + len) as usize;
                return if r.end <= self.entries.len() { r } else { 0..0 };
            }
            if k == EMPTY {
                return 0..0;
            }
            i = (i + 1) & self.mask;
        }
    }

    /// Starts fetching what a later query in the cell `key` reads first
    /// (its hash slot), for callers that walk points sorted by cell.
    #[inline]
    pub fn prefetch_cell(&self, key: u64) {
        if let Some(slot) = self.slots.get(hash(key, self.shift) & self.mask) {
            crate::bake::prefetch(slot);
        }
    }

    /// The centre of the cell `key`.
    #[inline]
    pub(super) fn centre_of(&self, key: u64) -> Vec3 {
        let m = AXIS_CELLS as u64 - 1;
        let (x, y, z) = (key >> (2 * AXIS_BITS), (key >> AXIS_BITS) & m, key & m);
        self.origin + (Vec3::new(x as f32, y as f32, z as f32) + 0.5) * self.cell
    }

    /// Bytes held (triangle records, hash slots, cell lists).
    pub fn bytes(&self) -> usize {
        self.tris.len() * std::mem::size_of::<Tri>()
            + self.slots.len() * std::mem::size_of::<(u64, u32, u32)>()
            + self.entries.len() * 5
    }

    /// Mean number of triangles listed per occupied cell.
    pub fn mean_list(&self) -> f64 {
        let cells = self.slots.iter().filter(|s| s.0 != EMPTY).count();
        self.entries.len() as f64 / cells.max(1) as f64
    }
}

#[inline]
fn pack(x: i64, y: i64, z: i64) -> u64 {
    ((x as u64) << (2 * AXIS_BITS)) | ((y as u64) << AXIS_BITS) | z as u64
}

/// Fibonacci hashing (Knuth, TAOCP 6.4): the top `64 - shift` bits of the
/// product depend on every bit of the key; lower bits would ignore the
/// high (x) part of the packed key.
#[inline]
pub(super) fn hash(key: u64, shift: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> shift) as usize
}
