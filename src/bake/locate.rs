//! Which low-resolution triangle an original point belongs to, and where on
//! it: the nearest triangle within a maximum distance whose normal faces the
//! same way as the point's.
//!
//! Input: the mesh (positions relative to its origin, f32) and a maximum
//! distance `d`. Output: a [`Locator`], queried per point with its position
//! and, when the scan has one, its normal; the answer is the triangle, the
//! distance and the point's projection onto the triangle's plane in tile
//! coordinates `(u, v)`, plus the other triangles whose tiles the point's
//! footprint reaches (for seams).
//!
//! The rule, and why: among the triangles within `d` whose geometric normal
//! makes an acute angle with the point's normal, the nearest. On thin parts
//! (a finger, a fold of drapery thinner than `d`) the plain nearest triangle
//! is often the one on the far side; its tile would receive normals that
//! point the other way, which the diffusion then averages into nonsense. The
//! facing test sends each point to its own sheet. Projecting along the
//! point's normal instead (a ray) is unstable where normals are noisy or
//! grazing and misses near silhouettes; the nearest-point rule keeps the
//! projection orthogonal, so a detail lands on the texel under it. Points
//! without a normal take the plain nearest triangle (their heights are
//! splatted; a far-side triangle gives a height of the wrong sign that the
//! distance test bounds).
//!
//! Structure: a uniform grid of cell `g` (the mesh's cell size), hashed;
//! each occupied cell lists every triangle within `d + g sqrt(3) / 2` of
//! its centre (the reach plus the farthest a point of the cell can be from
//! the centre), sorted by a lower bound of its distance to the centre. A
//! query reads one cell, so it sees every triangle within `d` of the point,
//! and it stops reading where the bound, less the point's offset from the
//! centre, exceeds the best distance found (widened by the seam slack):
//! about 14 of a dense cell's 30 to 40 triangles on the statues.
//! Memory: `88 T` bytes of triangle records, `5` bytes per (cell, triangle)
//! entry (a `u32` triangle and a `u8` bound; about 29 entries per occupied
//! cell when `d = g` and edges are about `g`: some `330 T` bytes in all,
//! measured), `16` bytes per hash slot (`2x` the occupied cells), and per
//! querying thread the blocks of one cell's candidates as arrays (`100`
//! bytes a candidate). Built on the calling thread; queries are read-only
//! and run on any number of threads. The per-block test is compiled twice,
//! for the x86-64 baseline and for AVX2 (chosen at run time); both make the
//! same single-precision operations in the same order, so they agree bit
//! for bit.

use glam::Vec3;

use crate::error::{Error, Result};

/// One triangle, ready for point queries.
#[derive(Debug, Clone, Copy)]
struct Tri {
    v0: Vec3,
    /// Unit geometric normal (`(p1 - p0) x (p2 - p0)`, normalised).
    n: Vec3,
    /// Dual basis of the edges in the plane: `u = a1 . (q - v0)`,
    /// `v = a2 . (q - v0)` for `q` in the plane.
    a1: Vec3,
    a2: Vec3,
    e1: Vec3,
    e2: Vec3,
    /// Altitudes of the vertices over their opposite edges: a barycentric
    /// weight `-w` (outside that edge) puts the point `w h` from the edge's
    /// line, a lower bound of its distance to the triangle in the plane.
    alt: [f32; 3],
    /// Tile resolution, for the seam margin (1.5 texels).
    margin: f32,
}

/// The answer for one point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Location {
    pub tri: u32,
    /// Squared distance from the point to the triangle.
    pub dist2: f32,
    /// Tile coordinates of the point's projection onto the triangle's plane
    /// (not clamped into the triangle).
    pub u: f32,
    pub v: f32,
    /// Signed height of the point above the triangle's plane.
    pub height: f32,
}

/// Why a point has no triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Miss {
    /// No triangle within the maximum distance.
    Far,
    /// Triangles within the distance, none facing the point's way.
    Facing,
}

/// Most seam targets one point can have besides its own triangle.
pub const MAX_SEAMS: usize = 6;

/// A point's own triangle and the neighbours its footprint reaches.
#[derive(Debug, Clone, Copy)]
pub struct Targets {
    pub own: Location,
    pub seams: [Location; MAX_SEAMS],
    pub seam_count: usize,
}

impl Targets {
    /// No triangle yet (what [`Querier::locate_keyed`] overwrites).
    pub const EMPTY: Targets = Targets {
        own: EMPTY_LOCATION,
        seams: [EMPTY_LOCATION; MAX_SEAMS],
        seam_count: 0,
    };
}

/// One thread's queries against a [`Locator`] (see [`Locator::querier`]).
pub struct Querier<'a> {
    locator: &'a Locator,
    batch: CellBatch,
}

impl Querier<'_> {
    /// [`Locator::locate_keyed`], the answer written into `out` (only
    /// when it is `Ok`).
    #[inline]
    pub fn locate_keyed(
        &mut self,
        key: u64,
        p: [f32; 3],
        normal: Option<[f32; 3]>,
        out: &mut Targets,
    ) -> Result<(), Miss> {
        if self.batch.key != key {
            self.locator.enter(&mut self.batch, key);
        }
        self.locator.locate_in(&mut self.batch, p, normal, out)
    }
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Locator {
    tris: Vec<Tri>,
    /// Grid origin (cell `0` starts here) and cell size.
    origin: Vec3,
    inv_cell: f32,
    max_dist2: f32,
    /// Open-addressed hash of occupied cells: key, and the range of the
    /// cell's list in `entries`.
    slots: Vec<(u64, u32, u32)>,
    mask: usize,
    /// `64 - log2(slots)`: the hash keeps the product's top bits.
    shift: u32,
    entries: Vec<u32>,
    /// Per entry, a lower bound of the triangle's distance to the cell's
    /// centre in units of `near_unit` (rounded down); each cell's list is
    /// sorted by it, nearest first, so that a query stops reading the list
    /// where no later triangle can matter (see [`Locator::locate`]).
    near: Vec<u8>,
    near_unit: f32,
    cell: f32,
    /// Whether this CPU runs AVX2 (see [`Locator::block_test`]).
    avx2: bool,
    /// See [`Locator::id`].
    serial: u64,
}

/// Serial numbers of locators (see [`Locator::id`]); 0 is never given.
static SERIAL: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// Most (cell, triangle) entries a locator may list (512 MiB of `u32`):
/// about 29 a triangle at the default reach, so meshes of millions of
/// triangles fit; a reach many cells wide is refused before it allocates.
const MAX_ENTRIES: u64 = 1 << 27;

/// Bits per axis of a packed grid key.
const AXIS_BITS: u32 = 21;
const AXIS_CELLS: i64 = 1 << AXIS_BITS;
const EMPTY: u64 = u64::MAX;

impl Locator {
    /// Builds the grid over `triangles` with cells of `cell` and maximum
    /// distance `max_dist` (both in the units of `positions`). `res[t]` is
    /// triangle `t`'s tile resolution (the seam margin is 1.5 of its texels).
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
            tris.push(Tri::new(p0, p1, p2, 1.5 / r));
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
            avx2: avx2_available(),
            serial: SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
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
    fn list_of(&self, key: u64) -> std::ops::Range<usize> {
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
            super::prefetch(slot);
        }
    }

    /// The centre of the cell `key`.
    fn centre_of(&self, key: u64) -> Vec3 {
        let m = AXIS_CELLS as u64 - 1;
        let (x, y, z) = (key >> (2 * AXIS_BITS), (key >> AXIS_BITS) & m, key & m);
        self.origin + (Vec3::new(x as f32, y as f32, z as f32) + 0.5) * self.cell
    }

    /// The point's triangle (see the module documentation) and the seam
    /// neighbours whose tiles its footprint reaches: other triangles within
    /// the distance, facing the same way, whose tile square (grown by 1.5
    /// texels) holds the point's projection.
    ///
    /// The cell's list is sorted by a lower bound `c_k` of each triangle's
    /// distance to the cell's centre, so a triangle of the list is at
    /// least `c_k - |p - centre|` from the point (triangle inequality), and
    /// so are all those after it. The query reads the list in blocks and
    /// stops at the first block whose bound exceeds what can still matter:
    /// the best distance so far widened by the seam slack. On a surface
    /// sampled densely this reads about a third of the list. The
    /// candidates are loaded, as they are reached, into a thread's
    /// [`CellBatch`] (structure of arrays) and reused while the queries stay
    /// in that cell, so that callers that sort their points by
    /// [`Locator::cell_key`] read each cell's triangles once, and the
    /// first stage runs as a vectorised loop over plain arrays.
    pub fn locate(&self, p: [f32; 3], normal: Option<[f32; 3]>) -> Result<Targets, Miss> {
        self.locate_keyed(self.cell_key(p), p, normal)
    }

    /// [`Locator::locate`] for a caller that has the point's
    /// [`Locator::cell_key`] already (having sorted by it).
    pub fn locate_keyed(
        &self,
        key: u64,
        p: [f32; 3],
        normal: Option<[f32; 3]>,
    ) -> Result<Targets, Miss> {
        BATCH.with(|b| {
            let mut b = b.borrow_mut();
            if b.key != key || b.owner != self.id() {
                self.enter(&mut b, key);
            }
            let mut out = Targets::EMPTY;
            self.locate_in(&mut b, p, normal, &mut out).map(|()| out)
        })
    }

    /// A query state of its own, for a caller that locates many points on
    /// one thread (no thread-local lookup, answers written in place).
    pub fn querier(&self) -> Querier<'_> {
        Querier {
            locator: self,
            batch: CellBatch {
                key: EMPTY,
                owner: self.id(),
                ..Default::default()
            },
        }
    }

    /// Makes `b` the batch of cell `key`, nothing loaded yet.
    fn enter(&self, b: &mut CellBatch, key: u64) {
        b.clear();
        b.key = key;
        b.owner = self.id();
        b.list = self.list_of(key);
        b.centre = self.centre_of(key);
    }

    /// An identity for the thread-local cache, unique per locator built in
    /// this process (an address could be reused by a later locator).
    fn id(&self) -> u64 {
        self.serial
    }

    /// Loads the cell's candidates up to position `end` of its list, in
    /// whole blocks.
    fn load_upto(&self, b: &mut CellBatch, end: usize) {
        while b.loaded < end.min(b.list.len()) {
            let from = b.list.start + b.loaded;
            let to = (from + LANES).min(b.list.end);
            let ids = self.entries.get(from..to).unwrap_or_default();
            // Reused in place: a block is 800 bytes, worth neither a
            // fresh zeroing nor a copy.
            let k = b.loaded / LANES;
            if b.blocks.len() <= k {
                b.blocks.push(Block::default());
            }
            let Some(block) = b.blocks.get_mut(k) else {
                return;
            };
            for (l, &t) in ids.iter().enumerate() {
                if let Some(tri) = self.tris.get(t as usize) {
                    block.set(l, t, tri);
                }
            }
            block.len = ids.len() as u32;
            b.loaded += LANES;
        }
    }

    fn locate_in(
        &self,
        b: &mut CellBatch,
        p: [f32; 3],
        normal: Option<[f32; 3]>,
        out: &mut Targets,
    ) -> Result<(), Miss> {
        let pv = Vec3::from(p);
        let m = normal.map(Vec3::from).unwrap_or(Vec3::ZERO);
        let query = Query {
            p: pv,
            m,
            check_facing: normal.is_some(),
            max_d2: self.max_dist2,
            slack: self.max_dist2 * SEAM_SLACK * SEAM_SLACK,
        };
        let slack = query.slack;
        let offset = (pv - b.centre).length();
        let near = self.near.get(b.list.clone()).unwrap_or_default();
        let mut near_any = false;
        // Per block: the lane-parallel stage (plane distance, facing, tile
        // coordinates, a lower bound of the distance and whether the
        // candidate can matter), then, lane by lane for the few that can,
        // the exact distance (Ericson's closest point) of those outside
        // their triangle whose bound beats the best so far.
        // The seam candidates, in the batch's buffer (reused, not
        // initialised per query).
        let mut n_kept = 0;
        let mut best_d2 = self.max_dist2;
        let mut best: Option<Location> = None;
        let mut base = 0;
        while base < near.len() {
            // Everything from `base` on is at least this far.
            let lower = near[base] as f32 * self.near_unit - offset;
            if lower > 0.0 && lower * lower > best_d2 + slack {
                break;
            }
            if b.loaded <= base {
                self.load_upto(b, base + LANES);
            }
            let Some(block) = b.blocks.get(base / LANES) else {
                break;
            };
            let (lanes, kept) = (&mut b.lanes, &mut b.kept);
            base += LANES;
            let (mut mask, seams, near_block) = self.block_test(block, &query, best_d2, lanes);
            near_any |= near_block;
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let bound = lanes.bound[i];
                let inside = lanes.out[i] <= 0.0;
                let mut l = Location {
                    tri: block.ids[i],
                    dist2: bound,
                    u: lanes.u[i],
                    v: lanes.v[i],
                    height: lanes.h[i],
                };
                // Inside its triangle the bound is the exact distance;
                // outside, the exact one is worth computing only when the
                // bound beats the best (it is then exact in `kept`, else a
                // lower bound, which the seam test below accepts).
                if !inside && bound <= best_d2 {
                    l.dist2 = block.exact_d2(i, pv, l.height, l.u, l.v);
                }
                if l.dist2 <= best_d2 && best.map_or(true, |b| l.dist2 < b.dist2) {
                    best_d2 = l.dist2;
                    best = Some(l);
                }
                // Only seam targets are kept: the nearest is tracked
                // apart, and nothing else is answered.
                if seams & (1 << i) == 0 {
                    continue;
                }
                if n_kept < MAX_KEPT {
                    kept[n_kept] = l;
                    n_kept += 1;
                } else if let Some(worst) = kept
                    .iter_mut()
                    .max_by(|a, b| a.dist2.total_cmp(&b.dist2))
                    .filter(|w| w.dist2 > l.dist2)
                {
                    *worst = l;
                }
            }
        }
        let Some(own) = best else {
            return Err(if near_any && query.check_facing {
                Miss::Facing
            } else {
                Miss::Far
            });
        };
        out.own = own;
        out.seam_count = 0;
        // A seam target lies on the same surface as the point's own
        // triangle: about as near. A layer stacked within the reach (a
        // fold facing the same way) is farther by its separation.
        for l in &b.kept[..n_kept] {
            if l.tri != own.tri && out.seam_count < MAX_SEAMS && l.dist2 <= own.dist2 + slack {
                out.seams[out.seam_count] = *l;
                out.seam_count += 1;
            }
        }
        Ok(())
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

/// How much farther than the point's own triangle a seam target may be, as
/// a fraction of the reach.
const SEAM_SLACK: f32 = 0.25;

/// Candidates evaluated per vectorised step (and loaded at a time).
const LANES: usize = 8;

fn maxf(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// What one query asks of every candidate.
struct Query {
    p: Vec3,
    /// The point's normal, zero without one.
    m: Vec3,
    check_facing: bool,
    max_d2: f32,
    /// How much farther than the nearest a seam target may be (squared).
    slack: f32,
}

/// The lane-parallel stage's results for one [`Block`].
#[derive(Debug, Default)]
struct Lanes {
    h: [f32; LANES],
    u: [f32; LANES],
    v: [f32; LANES],
    /// Positive when the projection lies outside the triangle: a lower
    /// bound of its distance to the triangle within the plane.
    out: [f32; LANES],
    bound: [f32; LANES],
}

/// Up to [`LANES`] candidate triangles, structure of arrays; lanes past
/// `len` are masked out.
#[derive(Debug, Default, Clone)]
#[repr(C, align(32))]
struct Block {
    v0: [[f32; LANES]; 3],
    n: [[f32; LANES]; 3],
    a1: [[f32; LANES]; 3],
    a2: [[f32; LANES]; 3],
    alt: [[f32; LANES]; 3],
    e1: [[f32; LANES]; 3],
    e2: [[f32; LANES]; 3],
    margin: [f32; LANES],
    ids: [u32; LANES],
    len: u32,
}

impl Block {
    fn set(&mut self, l: usize, id: u32, t: &Tri) {
        if l >= LANES {
            return;
        }
        self.ids[l] = id;
        self.margin[l] = t.margin;
        for k in 0..3 {
            self.v0[k][l] = t.v0[k];
            self.n[k][l] = t.n[k];
            self.a1[k][l] = t.a1[k];
            self.a2[k][l] = t.a2[k];
            self.alt[k][l] = t.alt[k];
            self.e1[k][l] = t.e1[k];
            self.e2[k][l] = t.e2[k];
        }
    }

    /// The exact squared distance from `p` to lane `i`'s triangle, for a
    /// point whose projection lies outside it, from what the lane-parallel
    /// stage found (height `h`, tile coordinates `u`, `v`): `h^2` plus the
    /// squared distance, within the plane, from the projection to the
    /// nearest edge. That edge is one whose line separates the projection
    /// from the triangle, so one opposite a negative barycentric
    /// coordinate (`w = 1 - u - v` for the edge `v1 v2`, `u` for `v0 v2`,
    /// `v` for `v0 v1`); the others are not measured.
    fn exact_d2(&self, i: usize, p: Vec3, h: f32, u: f32, v: f32) -> f32 {
        let lane = |a: &[[f32; LANES]; 3]| Vec3::new(a[0][i], a[1][i], a[2][i]);
        let (v0, n, e1, e2) = (
            lane(&self.v0),
            lane(&self.n),
            lane(&self.e1),
            lane(&self.e2),
        );
        // The projection, relative to `v0`.
        let q = p - v0 - n * h;
        let seg = |x: Vec3, b: Vec3| {
            let bb = b.length_squared();
            let t = if bb > 0.0 {
                (x.dot(b) / bb).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - b * t).length_squared()
        };
        let mut d2 = f32::INFINITY;
        if 1.0 - u - v < 0.0 {
            d2 = d2.min(seg(q - e1, e2 - e1));
        }
        if u < 0.0 {
            d2 = d2.min(seg(q, e2));
        }
        if v < 0.0 {
            d2 = d2.min(seg(q, e1));
        }
        // Not outside after all (a NaN, or rounding at an edge): the plane
        // distance alone.
        if !d2.is_finite() {
            d2 = 0.0;
        }
        h * h + d2
    }
}

/// The candidates of one grid cell, loaded block by block as queries
/// reach them.
#[derive(Debug, Default)]
struct CellBatch {
    key: u64,
    owner: u64,
    /// The cell's list in the locator's entries, and its centre.
    list: std::ops::Range<usize>,
    centre: Vec3,
    /// Positions of the list loaded into `blocks` (a multiple of
    /// [`LANES`]).
    loaded: usize,
    blocks: Vec<Block>,
    /// Scratch of one query: a block's lane results, and its seam
    /// candidates.
    lanes: Lanes,
    kept: [Location; MAX_KEPT],
}

impl CellBatch {
    /// Forgets the cell; its blocks stay allocated, to be overwritten (a
    /// block's lanes past its `len` may hold stale values, which its mask
    /// excludes).
    fn clear(&mut self) {
        self.loaded = 0;
    }
}

impl Locator {
    /// The lane-parallel stage over one block: fills `out` and returns the
    /// mask of lanes that can matter (a candidate for the nearest, given
    /// the best squared distance so far, or a seam target), the mask of
    /// seam targets among all lanes, and whether any lane's triangle lies
    /// within the reach (by its lower bound, whichever way it faces). The
    /// AVX2 form, when the CPU has it, runs the same operations eight
    /// lanes at a time: the same IEEE single-precision operations in the
    /// same order, so the answers are identical.
    #[inline]
    fn block_test(&self, b: &Block, q: &Query, best_d2: f32, out: &mut Lanes) -> (u32, u32, bool) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only when the CPU reports AVX2 (see
            // `Locator::new`); the function has no other requirement.
            return unsafe { block_test_avx2(b, q, best_d2, out) };
        }
        block_test_body(b, q, best_d2, out)
    }
}

/// [`block_test_body`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn block_test_avx2(b: &Block, q: &Query, best_d2: f32, out: &mut Lanes) -> (u32, u32, bool) {
    block_test_body(b, q, best_d2, out)
}

/// See [`Locator::block_test`]. Branch-free over the lanes, so that it
/// compiles to vector instructions.
#[inline(always)]
fn block_test_body(b: &Block, q: &Query, best_d2: f32, out: &mut Lanes) -> (u32, u32, bool) {
    let (p, m) = (q.p, q.m);
    let mut keep = [0u32; LANES];
    let mut seams = [0u32; LANES];
    let mut near = [0u32; LANES];
    let mut live_facing = [false; LANES];
    let mut exact = [f32::INFINITY; LANES];
    for i in 0..LANES {
        let (dx, dy, dz) = (p.x - b.v0[0][i], p.y - b.v0[1][i], p.z - b.v0[2][i]);
        let h = b.n[0][i] * dx + b.n[1][i] * dy + b.n[2][i] * dz;
        let f = b.n[0][i] * m.x + b.n[1][i] * m.y + b.n[2][i] * m.z;
        let u = b.a1[0][i] * dx + b.a1[1][i] * dy + b.a1[2][i] * dz;
        let v = b.a2[0][i] * dx + b.a2[1][i] * dy + b.a2[2][i] * dz;
        let w = 1.0 - u - v;
        let o = maxf(maxf(-w * b.alt[0][i], -u * b.alt[1][i]), -v * b.alt[2][i]);
        let h2 = h * h;
        let bound = h2 + maxf(o, 0.0) * maxf(o, 0.0);
        let mg = b.margin[i];
        let seam =
            (u >= -mg) & (v >= -mg) & (u <= 1.0 + mg) & (v <= 1.0 + mg) & (u + v <= 1.0 + 2.0 * mg);
        let live = (i as u32) < b.len;
        // Within the reach by the lower bound (exact inside the triangle).
        let in_reach = live & (bound <= q.max_d2);
        // A NaN normal faces nothing (the comparison is false).
        let faces = !q.check_facing | (f > 0.0);
        live_facing[i] = in_reach & faces;
        // Inside its triangle the bound is the exact distance: an upper
        // bound of the nearest, before any lane is looked at one by one.
        exact[i] = if live_facing[i] & (o <= 0.0) {
            bound
        } else {
            f32::INFINITY
        };
        seams[i] = u32::from(seam);
        near[i] = u32::from(in_reach);
        out.h[i] = h;
        out.u[i] = u;
        out.v[i] = v;
        out.out[i] = o;
        out.bound[i] = bound;
    }
    // A lane can be the nearest only if its bound is within the best of
    // the block's exact distances (and of the earlier blocks'), and a seam
    // target only within that plus the slack (see `Locator::locate_in`):
    // the others are dropped here rather than one by one.
    let best = exact
        .iter()
        .fold(best_d2, |m, &d| if d < m { d } else { m });
    let seam_reach = best + q.slack;
    for i in 0..LANES {
        let bound = out.bound[i];
        keep[i] = u32::from(
            live_facing[i] & ((bound <= best) | ((seams[i] != 0) & (bound <= seam_reach))),
        );
    }
    let (mut mask, mut seam, mut any) = (0u32, 0u32, 0u32);
    for i in 0..LANES {
        mask |= keep[i] << i;
        seam |= seams[i] << i;
        any |= near[i];
    }
    (mask, seam, any != 0)
}

thread_local! {
    /// Each thread's last cell (see [`Locator::locate`]).
    static BATCH: std::cell::RefCell<CellBatch> = std::cell::RefCell::new(CellBatch {
        key: EMPTY,
        ..Default::default()
    });
}

const EMPTY_LOCATION: Location = Location {
    tri: u32::MAX,
    dist2: 0.0,
    u: 0.0,
    v: 0.0,
    height: 0.0,
};

/// Seam candidates kept per query: those whose tile square, grown by its
/// margin, holds the projection and that can be near enough (a few; a
/// dense cell's whole list is about 30); when more come, the one with the
/// largest distance makes room (the nearest is tracked apart), so only
/// seam targets beyond the first 16 can be lost.
const MAX_KEPT: usize = 16;

impl Tri {
    fn new(p0: Vec3, p1: Vec3, p2: Vec3, margin: f32) -> Tri {
        let e1 = p1 - p0;
        let e2 = p2 - p0;
        let c = e1.cross(e2);
        let len = c.length();
        let (e11, e12, e22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let den = e11 * e22 - e12 * e12;
        // Zero-area (or sub-f32) triangles get a zero normal: the grid
        // skips them, and their tiles fall back to vertex normals.
        if !(len > 0.0 && den > f32::MIN_POSITIVE && len.is_finite()) {
            return Tri {
                v0: p0,
                n: Vec3::ZERO,
                a1: Vec3::ZERO,
                a2: Vec3::ZERO,
                e1,
                e2,
                alt: [0.0; 3],
                margin,
            };
        }
        // Twice the area over each edge's length.
        let alt = [
            len / (e2 - e1).length(),
            len / e2.length(),
            len / e1.length(),
        ];
        Tri {
            v0: p0,
            n: c / len,
            a1: (e1 * e22 - e2 * e12) / den,
            a2: (e2 * e11 - e1 * e12) / den,
            e1,
            e2,
            alt,
            margin,
        }
    }

    fn dist2(&self, p: Vec3) -> f32 {
        let (q, _) = crate::simplify::bvh::closest_on_triangle(
            p.into(),
            &[self.v0.into(), self.e1.into(), self.e2.into()],
        );
        (Vec3::from(q) - p).length_squared()
    }
}

/// Whether the CPU runs AVX2 (asked once per locator).
fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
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
fn hash(key: u64, shift: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> shift) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parallel unit squares (z = 0 facing +z, z = 0.02 facing -z): a
    /// thin part. Each triangle pair is CCW seen along its normal.
    fn sheets() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 0.02],
            [1.0, 0.0, 0.02],
            [1.0, 1.0, 0.02],
            [0.0, 1.0, 0.02],
        ];
        let t = vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]];
        (p, t)
    }

    #[test]
    fn facing_rule_picks_the_points_own_sheet() {
        let (p, t) = sheets();
        let l = Locator::new(&p, &t, &[8; 4], 0.25, 0.1).unwrap();
        // Nearer the top sheet, but facing down: belongs to the bottom one.
        let q = [0.7, 0.2, 0.015];
        let own = l.locate(q, Some([0.0, 0.0, 1.0])).unwrap().own;
        assert!(own.tri < 2, "{own:?}");
        assert!((own.height - 0.015).abs() < 1e-6);
        let plain = l.locate(q, None).unwrap().own;
        assert!(
            plain.tri >= 2,
            "without a normal the nearest wins: {plain:?}"
        );
        // Sideways normal: no sheet faces it.
        assert_eq!(
            l.locate(q, Some([1.0, 0.0, 0.0])).unwrap_err(),
            Miss::Facing
        );
        assert_eq!(l.locate([0.5, 0.5, 0.5], None).unwrap_err(), Miss::Far);
        assert_eq!(l.locate([50.0, 0.5, 0.0], None).unwrap_err(), Miss::Far);
    }

    /// The projection's tile coordinates satisfy `q = v0 + u e1 + v e2`, and
    /// a point on the diagonal shared by two triangles reaches both tiles.
    #[test]
    fn tile_coordinates_and_seams() {
        let (p, t) = sheets();
        let l = Locator::new(&p, &t, &[8; 4], 0.25, 0.1).unwrap();
        let q = [0.6, 0.3, 0.01];
        let r = l.locate(q, Some([0.0, 0.0, 1.0])).unwrap();
        // Triangle 0 = (0,0,0) (1,0,0) (1,1,0): q = u (1,0) + v (1,1).
        assert_eq!(r.own.tri, 0);
        assert!((r.own.u - 0.3).abs() < 1e-6 && (r.own.v - 0.3).abs() < 1e-6);
        assert_eq!(r.seam_count, 0, "far from any edge");
        let r = l.locate([0.5, 0.505, 0.0], Some([0.0, 0.0, 1.0])).unwrap();
        assert_eq!(r.seam_count, 1);
        let tris = [r.own.tri, r.seams[0].tri];
        assert!(tris.contains(&0) && tris.contains(&1), "{tris:?}");
    }

    /// The height field `z = h(x, y)` over the unit square, `n x n` squares
    /// of two triangles each, CCW seen from +z.
    fn height_field(n: u32, h: impl Fn(f32, f32) -> f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
                p.push([x, y, h(x, y)]);
            }
        }
        let at = |i: u32, j: u32| j * (n + 1) + i;
        let mut t = Vec::new();
        for j in 0..n {
            for i in 0..n {
                t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        (p, t)
    }

    /// Uniform numbers in `[0, 1)` from a linear congruential generator.
    fn lcg(mut seed: u64) -> impl FnMut() -> f32 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// Against brute force on a bumpy height field: the located triangle
    /// is at the least distance of all triangles (within rounding), and a
    /// point is missed only when nothing is in reach.
    /// A locator over the `n x n` height field `h` of the unit square,
    /// with cells and reach of one grid step (returned), tiles of 8.
    fn wavy_locator(n: u32, h: impl Fn(f32, f32) -> f32) -> (Locator, f32) {
        let (p, t) = height_field(n, h);
        let cell = 1.0 / n as f32;
        let l = Locator::new(&p, &t, &vec![8; t.len()], cell, cell).unwrap();
        (l, cell)
    }

    /// Points walked in `cell_order` through one `Querier` get the same
    /// answers as one `locate` each; the order is a permutation that keeps
    /// each cell's points together.
    #[test]
    fn querier_in_cell_order_matches_locate() {
        let h = |x: f32, y: f32| 0.05 * (6.0 * x).sin() * (4.0 * y).cos();
        let (l, cell) = wavy_locator(16, h);
        let mut rnd = lcg(777);
        let pts: Vec<([f32; 3], [f32; 3])> = (0..3000)
            .map(|_| {
                let (x, y) = (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1);
                let q = [x, y, h(x, y) + (rnd() - 0.5) * cell];
                (q, [rnd() - 0.5, rnd() - 0.5, 1.0])
            })
            .collect();
        let order = l.cell_order(pts.iter().map(|x| x.0));
        let mut seen: Vec<u32> = order.iter().map(|o| o.1).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..pts.len() as u32).collect::<Vec<_>>());
        // A cell's points are together, unless another cell shares the
        // 16 bits of hash the sort is on.
        let bits = |k: u64| hash(k, 48);
        let mut done = std::collections::HashSet::new();
        for w in order.windows(2) {
            if w[0].0 != w[1].0 && !done.insert(w[0].0) {
                assert!(
                    order
                        .iter()
                        .any(|o| o.0 != w[0].0 && bits(o.0) == bits(w[0].0)),
                    "cell {:x} split without a collision",
                    w[0].0
                );
            }
        }
        assert!(done.len() > 100, "the points span many cells");
        let mut q = l.querier();
        let mut out = Targets::EMPTY;
        for &(key, i) in &order {
            let (pt, nm) = pts[i as usize];
            assert_eq!(key, l.cell_key(pt));
            let one = l.locate(pt, Some(nm));
            match q.locate_keyed(key, pt, Some(nm), &mut out) {
                Ok(()) => {
                    let one = one.expect("both answer");
                    assert_eq!(one.own, out.own);
                    assert_eq!(one.seams[..one.seam_count], out.seams[..out.seam_count]);
                }
                Err(m) => assert_eq!(one.err(), Some(m)),
            }
        }
    }

    #[test]
    fn matches_brute_force() {
        let n = 24;
        let h = |x: f32, y: f32| 0.05 * (7.0 * x).sin() * (5.0 * y).cos();
        let (p, t) = height_field(n, h);
        let cell = 1.0 / n as f32;
        let reach = 0.5 * cell;
        let l = Locator::new(&p, &t, &vec![8; t.len()], cell, reach).unwrap();
        let mut rnd = lcg(12345);
        for _ in 0..5000 {
            let (x, y) = (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1);
            let q = [x, y, h(x, y) + (rnd() - 0.5) * 2.0 * cell];
            let brute = t
                .iter()
                .map(|tri| {
                    let v = tri.map(|i| Vec3::from(p[i as usize]));
                    Tri::new(v[0], v[1], v[2], 0.0).dist2(Vec3::from(q))
                })
                .fold(f32::INFINITY, f32::min);
            match l.locate(q, None) {
                Ok(r) => assert!(
                    (r.own.dist2 - brute).abs() <= 1e-6 * cell * cell + 1e-5 * brute,
                    "{q:?}: {} vs brute {brute}",
                    r.own.dist2
                ),
                Err(_) => assert!(
                    brute > reach * reach * (1.0 - 1e-4),
                    "{q:?}: missed at {brute}"
                ),
            }
        }
    }

    /// The AVX2 block test and the baseline one give the same answers, bit
    /// for bit (on a CPU without AVX2 both runs take the baseline path and
    /// the test checks nothing more than determinism).
    #[test]
    fn avx2_and_baseline_agree() {
        let h = |x: f32, y: f32| 0.08 * (9.0 * x).sin() * (6.0 * y).cos();
        let (fast, cell) = wavy_locator(16, h);
        let mut plain = fast.clone();
        plain.avx2 = false;
        plain.serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut rnd = lcg(99);
        let mut located = 0;
        for _ in 0..3000 {
            let (x, y) = (rnd() * 1.1 - 0.05, rnd() * 1.1 - 0.05);
            let q = [x, y, h(x, y) + (rnd() - 0.5) * cell];
            let normal = Some([rnd() - 0.5, rnd() - 0.5, 1.0]);
            let (a, b) = (fast.locate(q, normal), plain.locate(q, normal));
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    located += 1;
                    assert_eq!(a.own, b.own);
                    assert_eq!(a.seams[..a.seam_count], b.seams[..b.seam_count]);
                }
                (Err(a), Err(b)) => assert_eq!(a, b),
                (a, b) => panic!("{q:?}: {a:?} against {b:?}"),
            }
        }
        assert!(located > 2000, "{located}");
    }

    #[test]
    fn degenerate_and_bad_input() {
        let p = vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let l = Locator::new(&p, &[[0, 1, 2]], &[4], 0.5, 0.5).unwrap();
        assert_eq!(l.locate([1.0, 0.0, 0.0], None).unwrap_err(), Miss::Far);
        assert!(Locator::new(&p, &[[0, 1, 7]], &[4], 0.5, 0.5).is_err());
        assert!(Locator::new(&p, &[[0, 1, 2]], &[4], 0.0, 0.5).is_err());
        let far = vec![[0.0; 3], [1e9, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert!(Locator::new(&far, &[[0, 1, 2]], &[4], 1e-3, 1e-3).is_err());
    }
}
