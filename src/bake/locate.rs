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
//! centre, exceeds the best distance found (widened by the seam slack).
//! Points are located a group of up to sixteen of one cell at a time
//! ([`PointGroup`], [`Querier::locate_group`]), one point a vector lane
//! (sixteen lanes with AVX-512, else eight at a time): each candidate is
//! read once for the lanes, and they stop where none of their points can
//! take more (measured on the 20M-point statue: about 13 candidates for
//! eight lanes, 14 for sixteen, of a dense cell's 30; the exact distance
//! is computed for about a third of them). A point's answer does not
//! depend on the group it is in (see `locate_group_body`).
//! Memory: `120 T` bytes of triangle records, `5` bytes per (cell,
//! triangle) entry (a `u32` triangle and a `u8` bound; about 29 entries per
//! occupied cell when `d = g` and edges are about `g`: some `330 T` bytes in
//! all, measured), `16` bytes per hash slot (`2x` the occupied cells), and
//! per querier 16.5 KiB of seam candidates (64 rows). Built on the calling
//! thread; queries are read-only and run on any number of threads. The
//! group kernel is compiled three times ([`super::lanes`]): for AVX-512
//! and for AVX2 (chosen at run time, [`Kernel`]) and for plain arrays; all
//! make the same single-precision operations in the same order, so they
//! agree bit for bit.

use glam::Vec3;

use super::lanes::{self, Lanes, Row, MAX_LANES};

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
    /// `e2 - e1`, the edge `v1 v2`.
    e12: Vec3,
    /// `1 / |e|^2` of the edges `v1 v2`, `v0 v2`, `v0 v1` (0 for an edge
    /// of zero length), for the exact distance.
    inv: [f32; 3],
    /// Altitudes of the vertices over their opposite edges, negated: a
    /// barycentric weight `-w` (outside that edge) puts the point `w h`
    /// from the edge's line, a lower bound of its distance to the
    /// triangle in the plane.
    neg_alt: [f32; 3],
    /// The tile square grown by the seam margins ([`Tri::square`]): a
    /// point reaches the tile when `u, v >= square[0]`, `u, v <= square[1]`
    /// and `u + v <= square[2]`.
    square: [f32; 3],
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

/// Up to [`PointGroup::CAPACITY`] points of one grid cell, structure of
/// arrays: what [`Querier::locate_group`] answers at once (see
/// [`Locator::locate`]).
#[derive(Debug, Clone, Default)]
pub struct PointGroup {
    p: [Row; 3],
    /// The points' normals, zero for those without one.
    m: [Row; 3],
    /// Bit `i` set where point `i` has a normal (the facing test applies).
    check: u32,
    len: usize,
}

impl PointGroup {
    /// Most points a group holds: sixteen, the lanes of the AVX-512
    /// kernel (the eight-lane kernels take a full group in two halves).
    pub const CAPACITY: usize = MAX_LANES;

    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn is_full(&self) -> bool {
        self.len == MAX_LANES
    }

    /// Adds a point; `false`, and nothing added, when the group is full.
    #[inline]
    pub fn push(&mut self, p: [f32; 3], normal: Option<[f32; 3]>) -> bool {
        let i = self.len;
        if i >= MAX_LANES {
            return false;
        }
        let m = normal.unwrap_or([0.0; 3]);
        for k in 0..3 {
            self.p[k][i] = p[k];
            self.m[k][i] = m[k];
        }
        self.check = (self.check & !(1 << i)) | (u32::from(normal.is_some()) << i);
        self.len += 1;
        true
    }

    /// Replaces the group by (up to [`PointGroup::CAPACITY`] of) `points`,
    /// whose normals are OCT16 codes (`None`: no normal), decoded all at
    /// once ([`oct::decode_lanes`]: the bits of [`oct::decode`] each).
    ///
    /// [`oct::decode_lanes`]: crate::format::oct::decode_lanes
    /// [`oct::decode`]: crate::format::oct::decode
    #[inline]
    pub fn set_encoded(&mut self, points: impl Iterator<Item = ([f32; 3], Option<[u16; 2]>)>) {
        let mut codes = [[0u16; 2]; MAX_LANES];
        (self.len, self.check) = (0, 0);
        for ((p, code), slot) in points.zip(&mut codes) {
            let i = self.len;
            for (axis, &x) in self.p.iter_mut().zip(&p) {
                axis[i] = x;
            }
            *slot = code.unwrap_or_default();
            self.check |= u32::from(code.is_some()) << i;
            self.len += 1;
        }
        let m = crate::format::oct::decode_lanes(&codes);
        for (k, m) in m.iter().enumerate() {
            for (i, &x) in m.iter().enumerate() {
                self.m[k][i] = if self.check & (1 << i) != 0 { x } else { 0.0 };
            }
        }
    }

    /// Point `i`'s normal, `None` without one.
    #[inline]
    pub fn normal(&self, i: usize) -> Option<[f32; 3]> {
        (i < self.len && self.check & (1 << i) != 0)
            .then(|| [self.m[0][i], self.m[1][i], self.m[2][i]])
    }
}

/// One thread's queries against a [`Locator`] (see [`Locator::querier`]):
/// the cell last looked up, and the scratch of a group's seam candidates.
pub struct Querier<'a> {
    locator: &'a Locator,
    key: u64,
    list: std::ops::Range<usize>,
    centre: Vec3,
    scratch: Box<Scratch>,
}

impl Querier<'_> {
    /// [`Locator::locate`] through this querier's scratch (a group of one).
    pub fn locate(&mut self, p: [f32; 3], normal: Option<[f32; 3]>) -> Result<Targets, Miss> {
        let mut group = PointGroup::default();
        group.push(p, normal);
        let mut out = [Targets::EMPTY; MAX_LANES];
        let key = self.locator.cell_key(p);
        let answer = self.locate_group(key, &group, &mut out)[0];
        answer.map(|()| out[0])
    }

    /// Locates every point of `group`, all in the cell `key` (see
    /// [`Locator::cell_key`]): point `i`'s answer is `answers[i]`, its
    /// targets written into `out[i]` when that is `Ok`.
    #[inline]
    pub fn locate_group(
        &mut self,
        key: u64,
        group: &PointGroup,
        out: &mut [Targets; MAX_LANES],
    ) -> [Result<(), Miss>; MAX_LANES] {
        let loc = self.locator;
        if self.key != key {
            self.key = key;
            self.list = loc.list_of(key);
            self.centre = loc.centre_of(key);
        }
        // `list_of` returns a range within `entries`, and `near` has one
        // flag per entry (the locator's construction).
        let ids = &loc.entries[self.list.clone()];
        let near = &loc.near[self.list.clone()];
        let cell = Cell {
            ids,
            near,
            centre: self.centre,
        };
        let mut answers = [Err(Miss::Far); MAX_LANES];
        let s = &mut self.scratch;
        let a = &mut answers;
        match loc.kernel {
            // SAFETY: `kernel` is `Avx512` only when the CPU reports AVX2,
            // AVX-512F and AVX-512VL, `Avx2` only when it reports AVX2 (see
            // `Kernel::detect`); the functions have no other requirement.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { locate_group_avx512(loc, &cell, group, s, out, a) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as for `Avx512` above: `Avx2` is chosen only where the
            // CPU reports AVX2 (`Kernel::detect`).
            Kernel::Avx2 => unsafe { locate_group_avx2(loc, &cell, group, s, out, a) },
            // Plain arrays, for every CPU.
            _ => locate_group_body::<lanes::Arr8>(loc, &cell, group, s, out, a),
        }
        answers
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
    /// The group kernel this CPU runs.
    kernel: Kernel,
}

/// Which compilation of the group kernel ([`locate_group_body`]) runs: all
/// three give the same answers, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum Kernel {
    /// Plain arrays, eight lanes, for every CPU.
    Plain,
    /// AVX2 registers, eight lanes.
    Avx2,
    /// AVX-512 registers, sixteen lanes ([`lanes::Avx16`]), compiled with
    /// AVX-512F and VL enabled (32 vector registers, mask registers for
    /// the comparisons). A group of sixteen reads about as many
    /// candidates as a group of eight (counted on 6M points of the
    /// 20M-point statue with a counting build of
    /// `examples/locate_throughput`: 13.97 a group against 13.18), so it
    /// makes some 40% fewer candidate tests. Measured with that example
    /// (one thread, alternating with the eight-lane AVX-512 build, two
    /// sets of 8): medians 135 against 148 ns a point (faster in 5 of 8
    /// pairs), then 162 against 207 (8 of 8); see
    /// `docs/bench/bake-2026-12-14-vm.md`.
    Avx512,
}

impl Kernel {
    fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if !crate::cpu::avx2() {
                Kernel::Plain
            } else if crate::cpu::avx512_vl() {
                Kernel::Avx512
            } else {
                Kernel::Avx2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Kernel::Plain
        }
    }
}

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
    /// the distance, facing the same way, whose tile square (grown by the
    /// seam margins, [`Tri::square`]) holds the point's projection, and whose distance is within
    /// the seam slack of the nearest's.
    ///
    /// The cell's list is sorted by a lower bound `c_k` of each triangle's
    /// distance to the cell's centre, so a triangle of the list is at
    /// least `c_k - |p - centre|` from the point (triangle inequality), and
    /// so are all those after it. A query reads the list in order and
    /// stops where that bound exceeds what can still matter: the best
    /// distance so far widened by the seam slack. On a surface sampled
    /// densely this reads about a third of the list. Callers with many
    /// points sort them by [`Locator::cell_key`] and hand them over a
    /// [`PointGroup`] at a time ([`Querier::locate_group`]): the points of
    /// a group are tested against each candidate at once, one point a
    /// vector lane, so that a cell's candidates are read once per group
    /// and the tests run as vector instructions. This single-point form is
    /// a group of one.
    pub fn locate(&self, p: [f32; 3], normal: Option<[f32; 3]>) -> Result<Targets, Miss> {
        self.querier().locate(p, normal)
    }

    /// A query state of its own, for a caller that locates many points on
    /// one thread (answers written in place; [`Querier::locate`] for one
    /// point at a time without a fresh scratch each).
    pub fn querier(&self) -> Querier<'_> {
        Querier {
            locator: self,
            key: EMPTY,
            list: 0..0,
            centre: Vec3::ZERO,
            scratch: Box::new(Scratch {
                rows: [SeamRow {
                    id: 0,
                    lanes: 0,
                    d2: [0.0; MAX_LANES],
                    u: [0.0; MAX_LANES],
                    v: [0.0; MAX_LANES],
                    h: [0.0; MAX_LANES],
                }; MAX_ROWS + 1],
                n_rows: 0,
            }),
        }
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
/// a fraction of the reach. The diagonal's padding reaches three texels
/// past the hypotenuse (at R = 16, about a fifth of a leg, where legs are
/// about the cell and so the reach), which a smaller slack would cut
/// off. The seam targets' share of pass 2 (21-29% on a Zen 3) is
/// measured by `tools/bench-seam-cost.sh`, which edits this line in a
/// scratch build.
const SEAM_SLACK: f32 = 0.25;

/// The cell a group is in: its candidates (triangle ids and lower bounds
/// of their distances to the centre, nearest first) and its centre.
struct Cell<'a> {
    ids: &'a [u32],
    near: &'a [u8],
    centre: Vec3,
}

/// One candidate that some lanes may take as a seam target: which lanes,
/// and every lane's distance, tile coordinates and height.
#[derive(Clone, Copy)]
struct SeamRow {
    id: u32,
    lanes: u32,
    d2: Row,
    u: Row,
    v: Row,
    h: Row,
}

/// The seam candidates of one group, in list order (see [`MAX_ROWS`]),
/// and a row the kernel writes the other candidates into (see
/// `locate_lanes`).
struct Scratch {
    rows: [SeamRow; MAX_ROWS + 1],
    n_rows: usize,
}

/// An x86-64 entry to [`locate_group_body`] over the lanes given,
/// compiled with the target features given.
macro_rules! avx_kernel {
    ($(#[$doc:meta])* $name:ident, $lanes:ty, $features:literal) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name(
            loc: &Locator,
            cell: &Cell,
            g: &PointGroup,
            s: &mut Scratch,
            out: &mut [Targets; MAX_LANES],
            answers: &mut [Result<(), Miss>; MAX_LANES],
        ) {
            locate_group_body::<$lanes>(loc, cell, g, s, out, answers)
        }
    };
}

avx_kernel!(
    /// [`locate_group_body`] over eight AVX2 lanes.
    locate_group_avx2,
    lanes::Avx8,
    "avx2"
);
avx_kernel!(
    /// [`locate_group_body`] over sixteen AVX-512 lanes (see
    /// [`Kernel::Avx512`]).
    locate_group_avx512,
    lanes::Avx16,
    "avx2,avx512f,avx512vl"
);

/// See [`Querier::locate_group`]. Each candidate is tested against all the
/// group's points at once, one point a lane: the plane distance `h`, the
/// tile coordinates `(u, v)`, the facing test, a lower bound of the
/// distance (exact inside the triangle: `h^2`; outside, `h^2` plus the
/// square of the distance to the farthest separating edge line), whether
/// the projection lies in the tile square grown by the seam margin. Only
/// when some lane's projection lies outside the triangle and its bound can
/// still matter is the exact distance computed (for all lanes at once,
/// see [`exact_d2`]). A candidate that some lane may take as a seam
/// target is stored whole, all lanes at once (a [`SeamRow`]); once the
/// list is read, the rows within the seam slack of each lane's nearest,
/// other than the nearest itself, are that lane's seam targets. (Keeping
/// them lane by lane as they came, in a loop over the lanes, took a
/// quarter of the kernel's instructions: cachegrind, 2M points of the
/// 20M-point statue, 165 against 124 a point; its time gain is within
/// the noise of the VM it was measured on.)
///
/// A group holds up to [`PointGroup::CAPACITY`] points; a kernel of fewer
/// lanes takes them `V::N` at a time (the same answers: a point's does not
/// depend on the others of its group, see below).
#[inline(always)]
fn locate_group_body<V: Lanes>(
    loc: &Locator,
    cell: &Cell,
    g: &PointGroup,
    s: &mut Scratch,
    out: &mut [Targets; MAX_LANES],
    answers: &mut [Result<(), Miss>; MAX_LANES],
) {
    for at in (0..g.len.min(MAX_LANES)).step_by(V::N) {
        locate_lanes::<V>(loc, cell, g, at, s, out, answers);
    }
}

/// [`locate_group_body`] for the points `at .. at + V::N` of `g`.
#[inline(always)]
fn locate_lanes<V: Lanes>(
    loc: &Locator,
    cell: &Cell,
    g: &PointGroup,
    at: usize,
    s: &mut Scratch,
    out: &mut [Targets; MAX_LANES],
    answers: &mut [Result<(), Miss>; MAX_LANES],
) {
    let max_d2 = loc.max_dist2;
    let slack = max_d2 * SEAM_SLACK * SEAM_SLACK;
    let (px, py, pz) = (
        V::load(&g.p[0], at),
        V::load(&g.p[1], at),
        V::load(&g.p[2], at),
    );
    let (mx, my, mz) = (
        V::load(&g.m[0], at),
        V::load(&g.m[1], at),
        V::load(&g.m[2], at),
    );
    let c = cell.centre;
    let (dx, dy, dz) = (
        px.sub(V::splat(c.x)),
        py.sub(V::splat(c.y)),
        pz.sub(V::splat(c.z)),
    );
    let offset = dx.mul(dx).add(dy.mul(dy)).add(dz.mul(dz)).sqrt();
    // The lanes this call takes, and those among them without a normal.
    let n = g.len.saturating_sub(at).min(V::N);
    let (used_bits, check) = ((1u32 << n) - 1, g.check >> at);
    let used = V::mask(used_bits);
    let unchecked = V::mask(!check & used_bits);
    let (zero, one) = (V::splat(0.0), V::splat(1.0));
    let (max_d2v, slack_v) = (V::splat(max_d2), V::splat(slack));
    // The nearest so far, per lane: squared distance (the reach until one
    // is found), triangle (its bits), tile coordinates and height.
    let mut best = max_d2v;
    let mut found = V::mask(0);
    let (mut best_id, mut best_u, mut best_v, mut best_h) = (zero, zero, zero, zero);
    let mut near_any = V::mask(0);
    s.n_rows = 0;
    for (&id, &lower) in cell.ids.iter().zip(cell.near) {
        // Everything from here on is at least `lower - offset` from the
        // point: stop when no lane can take anything nearer than its best
        // (plus the seam slack).
        let lo = V::splat(f32::from(lower) * loc.near_unit).sub(offset);
        let go = V::and(used, V::or(lo.le(zero), lo.mul(lo).le(best.add(slack_v))));
        if V::bits(go) == 0 {
            break;
        }
        let Some(t) = loc.tris.get(id as usize) else {
            continue;
        };
        let (dx, dy, dz) = (
            px.sub(V::splat(t.v0.x)),
            py.sub(V::splat(t.v0.y)),
            pz.sub(V::splat(t.v0.z)),
        );
        let h = dot3(t.n, dx, dy, dz);
        let f = dot3(t.n, mx, my, mz);
        let u = dot3(t.a1, dx, dy, dz);
        let v = dot3(t.a2, dx, dy, dz);
        let w = one.sub(u).sub(v);
        // `-w alt` as `w (-alt)`: the same bits.
        let o = w
            .mul(V::splat(t.neg_alt[0]))
            .max(u.mul(V::splat(t.neg_alt[1])))
            .max(v.mul(V::splat(t.neg_alt[2])));
        let oc = o.max(zero);
        let bound = h.mul(h).add(oc.mul(oc));
        let [lo_m, hi_m, hi_sum] = t.square;
        let (lo_m, hi_m) = (V::splat(lo_m), V::splat(hi_m));
        let in_square = V::and(
            V::and(
                V::and(u.ge(lo_m), v.ge(lo_m)),
                V::and(u.le(hi_m), v.le(hi_m)),
            ),
            u.add(v).le(V::splat(hi_sum)),
        );
        // Within the reach by the lower bound (exact inside). A NaN normal
        // faces nothing (the comparison is false).
        let in_reach = V::and(used, bound.le(max_d2v));
        let live = V::and(in_reach, V::or(unchecked, f.gt(zero)));
        // Counted only while the lane would still read the list alone (a
        // lower bound of the distance is no upper bound of `lo`), so that
        // a point's answer does not depend on its group.
        near_any = V::or(near_any, V::and(in_reach, go));
        if V::bits(live) == 0 {
            continue;
        }
        let inside = o.le(zero);
        let seam = V::and(V::and(live, in_square), bound.le(best.add(slack_v)));
        // Outside its triangle the bound is a lower bound: the exact
        // distance is wanted where it can beat the best, or decide a seam.
        let need = V::and_not(V::and(live, V::or(bound.le(best), seam)), inside);
        let d2 = if V::bits(need) != 0 {
            V::select(need, exact_d2(t, [dx, dy, dz], h, u, v, w), bound)
        } else {
            bound
        };
        // Candidates: inside lanes (the bound is exact), and the outside
        // lanes whose exact distance was taken; the others are farther
        // than the best. Ties go to the first in the list.
        let cand = V::and(live, V::or(inside, need));
        let nearer = V::or(V::and(found, d2.lt(best)), V::and_not(d2.le(best), found));
        let better = V::and(cand, nearer);
        // Unconditionally: whether any lane improves is as good as random.
        best = V::select(better, d2, best);
        best_id = V::select(better, V::splat(f32::from_bits(id)), best_id);
        best_u = V::select(better, u, best_u);
        best_v = V::select(better, v, best_v);
        best_h = V::select(better, h, best_h);
        found = V::or(found, better);
        // Every candidate is written as a row, kept (counted) only where
        // it is a seam target: which candidates are is as good as random
        // (38% of those read on the 20M-point statue), and the stores cost
        // less than a branch's misses.
        let seam = V::bits(seam);
        let k = s.n_rows.min(MAX_ROWS);
        if let Some(row) = s.rows.get_mut(k) {
            row.id = id;
            row.lanes = seam;
            d2.store(&mut row.d2);
            u.store(&mut row.u);
            v.store(&mut row.v);
            h.store(&mut row.h);
        }
        s.n_rows = k + usize::from((seam != 0) & (k < MAX_ROWS));
    }
    let mut lane = [[0.0f32; MAX_LANES]; 5];
    best.store(&mut lane[0]);
    best_id.store(&mut lane[1]);
    best_u.store(&mut lane[2]);
    best_v.store(&mut lane[3]);
    best_h.store(&mut lane[4]);
    let (found, near_any) = (V::bits(found), V::bits(near_any));
    // The seam targets: lanes whose nearest was found, on another triangle
    // within the seam slack of it; the first `MAX_SEAMS` in list order. A
    // seam target lies on the same surface as the point's own triangle:
    // about as near. A layer stacked within the reach (a fold facing the
    // same way) is farther by its separation.
    let reach = best.add(slack_v);
    let mut seam_count = [0usize; MAX_LANES];
    // `n_rows` counts the rows written, within the scratch's capacity.
    for row in &s.rows[..s.n_rows] {
        // Not the lane's own triangle: the ids compared as the bits of
        // floats (an id is far below the NaNs' bits, and `+0` is id 0).
        let id = V::splat(f32::from_bits(row.id));
        let own = V::and(id.le(best_id), id.ge(best_id));
        let near = V::and_not(V::load(&row.d2, 0).le(reach), own);
        let mut take = row.lanes & found & V::bits(near);
        while take != 0 {
            let i = take.trailing_zeros() as usize;
            take &= take - 1;
            let (Some(t), Some(n)) = (out.get_mut(at + i), seam_count.get_mut(i)) else {
                continue;
            };
            if *n < MAX_SEAMS {
                t.seams[*n] = Location {
                    tri: row.id,
                    dist2: row.d2[i],
                    u: row.u[i],
                    v: row.v[i],
                    height: row.h[i],
                };
                *n += 1;
            }
        }
    }
    for i in 0..n {
        let Some(answer) = answers.get_mut(at + i) else {
            continue;
        };
        if (found >> i) & 1 == 0 {
            *answer = Err(if (near_any >> i) & 1 != 0 && check & (1 << i) != 0 {
                Miss::Facing
            } else {
                Miss::Far
            });
            continue;
        }
        let own = Location {
            tri: lane[1][i].to_bits(),
            dist2: lane[0][i],
            u: lane[2][i],
            v: lane[3][i],
            height: lane[4][i],
        };
        if let Some(t) = out.get_mut(at + i) {
            t.own = own;
            t.seam_count = seam_count[i];
        }
        *answer = Ok(());
    }
}

/// The exact squared distance from the points `v0 + d` to triangle `t`,
/// from what the first stage found (height `h`, barycentric `u`, `v`,
/// `w = 1 - u - v`): `h^2` plus the squared distance, within the plane,
/// from the projection to the nearest edge whose line separates it from
/// the triangle (one opposite a negative coordinate: `w` for the edge
/// `v1 v2`, `u` for `v0 v2`, `v` for `v0 v1`; Ericson's closest point
/// restricted to those); `h^2` alone when none does (inside, or a NaN).
#[inline(always)]
fn exact_d2<V: Lanes>(t: &Tri, d: [V; 3], h: V, u: V, v: V, w: V) -> V {
    // The projection, relative to `v0`.
    let q = [
        d[0].sub(V::splat(t.n.x).mul(h)),
        d[1].sub(V::splat(t.n.y).mul(h)),
        d[2].sub(V::splat(t.n.z).mul(h)),
    ];
    let q1 = [
        q[0].sub(V::splat(t.e1.x)),
        q[1].sub(V::splat(t.e1.y)),
        q[2].sub(V::splat(t.e1.z)),
    ];
    let (zero, inf) = (V::splat(0.0), V::splat(f32::INFINITY));
    let d_w = V::select(w.lt(zero), seg_d2(q1, t.e12, t.inv[0]), inf);
    let d_u = V::select(u.lt(zero), seg_d2(q, t.e2, t.inv[1]), inf);
    let d_v = V::select(v.lt(zero), seg_d2(q, t.e1, t.inv[2]), inf);
    let e = d_w.min(d_u).min(d_v);
    // Not outside after all (a NaN, or rounding at an edge): the plane
    // distance alone.
    let e = V::select(e.le(V::splat(f32::MAX)), e, zero);
    h.mul(h).add(e)
}

/// Squared distance from `x` to the segment from the origin to `b` (`inv`
/// is `1 / |b|^2`, or 0 for a point-like edge). A function, not a
/// closure: closures are not inlined into the AVX2 kernel reliably.
#[inline(always)]
fn seg_d2<V: Lanes>(x: [V; 3], b: Vec3, inv: f32) -> V {
    let along = dot3(b, x[0], x[1], x[2]);
    let t = along
        .mul(V::splat(inv))
        .max(V::splat(0.0))
        .min(V::splat(1.0));
    let r = [
        x[0].sub(V::splat(b.x).mul(t)),
        x[1].sub(V::splat(b.y).mul(t)),
        x[2].sub(V::splat(b.z).mul(t)),
    ];
    r[0].mul(r[0]).add(r[1].mul(r[1])).add(r[2].mul(r[2]))
}

/// `a . (x, y, z)` per lane, in the order `(ax x + ay y) + az z`.
#[inline(always)]
fn dot3<V: Lanes>(a: Vec3, x: V, y: V, z: V) -> V {
    V::splat(a.x)
        .mul(x)
        .add(V::splat(a.y).mul(y))
        .add(V::splat(a.z).mul(z))
}

const EMPTY_LOCATION: Location = Location {
    tri: u32::MAX,
    dist2: 0.0,
    u: 0.0,
    v: 0.0,
    height: 0.0,
};

/// Seam rows kept per group: candidates whose tile square, grown by its
/// margin, holds some lane's projection and that can be near enough for
/// it (measured on the 20M-point statue: about 3 a group; a dense cell's
/// whole list is about 30). Rows beyond these are dropped; the lists are
/// read nearest first, so only seam targets farther than 64 candidates
/// of the cell's list can be lost (the nearest is tracked apart).
const MAX_ROWS: usize = 64;

impl Tri {
    /// `r`: the tile's resolution, for the seam margins.
    fn new(p0: Vec3, p1: Vec3, p2: Vec3, r: f32) -> Tri {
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
                e12: e2 - e1,
                inv: [0.0; 3],
                neg_alt: [0.0; 3],
                square: Tri::square(r),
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
            e12: e2 - e1,
            inv: [e2 - e1, e2, e1].map(|e| {
                let ee = e.length_squared();
                if ee > 0.0 {
                    1.0 / ee
                } else {
                    0.0
                }
            }),
            neg_alt: alt.map(|a| -a),
            square: Tri::square(r),
        }
    }

    /// The region of tile coordinates from which a splat reaches a texel
    /// of an `r x r` tile that matters: `[lo, hi, diagonal]` for `lo <= u,
    /// v <= hi` and `u + v <= diagonal`.
    ///
    /// A splat weighs the texel centres within one texel of it on each
    /// axis ([`super::tiles`]), and the outermost centres lie half a texel
    /// inside the square's sides: from farther than half a texel outside a
    /// side, every weight falls outside the tile and is dropped. So the
    /// sides grow by half a texel (and 1/64 of one, so that rounding at
    /// that limit can only keep a point, never lose a weight). Across the
    /// diagonal the padding half is in the tile: the renderer's bilinear
    /// lookups inside the triangle read the texels `(i, j)` with `i + j <=
    /// r`, which splats reach from `u + v < 1 + 3 / r`. (Until 2026-12-13
    /// the sides grew by 1.5 texels too: 36% of the seam splats of the
    /// 20M-point statue then fell wholly outside their tile.)
    fn square(r: f32) -> [f32; 3] {
        let side = (0.5 + 1.0 / 64.0) / r;
        [-side, 1.0 + side, 1.0 + 2.0 * (1.5 / r)]
    }

    #[inline(always)]
    fn dist2(&self, p: Vec3) -> f32 {
        let (q, _) = crate::geom::triangle::closest_on_triangle(
            p.into(),
            &[self.v0.into(), self.e1.into(), self.e2.into()],
        );
        (Vec3::from(q) - p).length_squared()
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
    use crate::bake::lcg;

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

    /// More seam candidates than a group keeps rows for ([`MAX_ROWS`]): a
    /// stack of identical triangles, every one a candidate for every
    /// point. The nearest is the first in the list, the seam targets the
    /// next [`MAX_SEAMS`], for every point of a full group alike and for
    /// one point alone; nothing past the kept rows is read.
    #[test]
    fn more_seam_candidates_than_rows() {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let t = vec![[0, 1, 2]; MAX_ROWS + 16];
        let l = Locator::new(&p, &t, &[8; MAX_ROWS + 16], 0.25, 0.1).unwrap();
        let mut q = l.querier();
        let mut group = PointGroup::default();
        let pts: Vec<[f32; 3]> = (0..PointGroup::CAPACITY)
            .map(|i| [0.1 + 0.002 * i as f32, 0.1, 0.01])
            .collect();
        for &pt in &pts {
            assert!(group.push(pt, Some([0.0, 0.0, 1.0])));
        }
        let key = l.cell_key(pts[0]);
        assert!(pts.iter().all(|&pt| l.cell_key(pt) == key));
        let mut out = [Targets::EMPTY; MAX_LANES];
        let answers = q.locate_group(key, &group, &mut out);
        for (i, (answer, got)) in answers.iter().zip(&out).enumerate() {
            assert_eq!(*answer, Ok(()), "point {i}");
            let alone = l.locate(pts[i], Some([0.0, 0.0, 1.0])).unwrap();
            assert_eq!(got.seam_count, MAX_SEAMS, "point {i}");
            assert_eq!(alone.seam_count, MAX_SEAMS, "point {i}");
            let ids = |t: &Targets| -> Vec<u32> {
                std::iter::once(&t.own)
                    .chain(&t.seams[..t.seam_count])
                    .map(|l| l.tri)
                    .collect()
            };
            assert_eq!(ids(got), ids(&alone), "point {i}");
            let mut sorted = ids(got);
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), MAX_SEAMS + 1, "distinct: {:?}", ids(got));
            assert!((got.own.height - 0.01).abs() < 1e-6);
        }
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

    /// Whether a splat at tile coordinates `(u, v)` of an `r x r` tile
    /// gives some texel of the tile a weight, and some texel that the
    /// renderer reads from inside the triangle (`i + j <= r`): the
    /// footprint of `tiles::splat_into`, spelt out.
    fn splat_reaches(u: f32, v: f32, r: usize) -> (bool, bool) {
        let (x, y) = (u * r as f32 - 0.5, v * r as f32 - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (mut any, mut read) = (false, false);
        for (sy, wy) in [(y0, 1.0 - fy), (y0 + 1.0, fy)] {
            for (sx, wx) in [(x0, 1.0 - fx), (x0 + 1.0, fx)] {
                let inside = (0.0..r as f32).contains(&sx) && (0.0..r as f32).contains(&sy);
                if inside && wx * wy > 0.0 {
                    any = true;
                    read |= sx + sy <= r as f32;
                }
            }
        }
        (any, read)
    }

    /// On a flat mesh, by brute force over every triangle: a point is
    /// splatted into each other tile whose texels (those the renderer
    /// reads) its footprint reaches, and into no tile that its footprint
    /// misses, but for the 1/64-texel rounding margin of the square's
    /// sides.
    #[test]
    fn seam_targets_are_the_tiles_the_footprint_reaches() {
        let n = 8;
        let (p, t) = height_field(n, |_, _| 0.0);
        let r = 8usize;
        let cell = 1.0 / n as f32;
        let l = Locator::new(&p, &t, &vec![r as u16; t.len()], cell, cell).unwrap();
        let slack = l.max_dist2 * SEAM_SLACK * SEAM_SLACK;
        let mut rnd = lcg(4242);
        let (mut seams, mut reached) = (0, 0);
        for _ in 0..20000 {
            let q = Vec3::new(rnd(), rnd(), (rnd() - 0.5) * 0.01);
            let got = l.locate(q.into(), Some([0.0, 0.0, 1.0])).unwrap();
            let listed = &got.seams[..got.seam_count];
            for (id, tri) in l.tris.iter().enumerate() {
                let id = id as u32;
                if id == got.own.tri {
                    continue;
                }
                let d = q - tri.v0;
                let (u, v) = (tri.a1.dot(d), tri.a2.dot(d));
                let (any, read) = splat_reaches(u, v, r);
                let near = tri.dist2(q) <= got.own.dist2 + slack;
                let seam = listed.iter().find(|s| s.tri == id);
                if read && near {
                    reached += 1;
                    assert!(
                        seam.is_some(),
                        "{q:?}: triangle {id} at ({u}, {v}) is reached but not a seam target"
                    );
                }
                if let Some(s) = seam {
                    seams += 1;
                    let side = (0.5 + 1.0 / 64.0) / r as f32;
                    let rim = (-side..-0.5 / r as f32).contains(&s.u)
                        || (-side..-0.5 / r as f32).contains(&s.v)
                        || (1.0 + 0.5 / r as f32..1.0 + side).contains(&s.u)
                        || (1.0 + 0.5 / r as f32..1.0 + side).contains(&s.v);
                    assert!(
                        any || rim,
                        "{q:?}: seam target {id} at ({}, {}) reaches no texel",
                        s.u,
                        s.v
                    );
                }
            }
        }
        // Both rules were exercised (13466 reached pairs and 13669 seam
        // targets when written: the others reach only padding texels
        // across the diagonal, or the rounding margin).
        assert!(
            reached > 10000 && seams >= reached,
            "{reached} reached, {seams} seam targets"
        );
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
        // Walked in cell order a group at a time (as pass 2 does; the
        // groups are cut at cell changes and at sixteen points), each point
        // gets exactly its single-point answer, whatever the other lanes.
        let mut q = l.querier();
        let mut group = PointGroup::default();
        let mut out = [Targets::EMPTY; PointGroup::CAPACITY];
        let mut groups = 0;
        for run in order.chunk_by(|a, b| a.0 == b.0) {
            for part in run.chunks(PointGroup::CAPACITY) {
                group.clear();
                for (j, &(key, i)) in part.iter().enumerate() {
                    let (pt, nm) = pts[i as usize];
                    assert_eq!(key, l.cell_key(pt));
                    // Every third point without its normal: lanes with and
                    // without the facing test in one group.
                    group.push(pt, (j % 3 != 2).then_some(nm));
                }
                groups += 1;
                let answers = q.locate_group(part[0].0, &group, &mut out);
                for (j, &(_, i)) in part.iter().enumerate() {
                    let (pt, nm) = pts[i as usize];
                    let one = l.locate(pt, (j % 3 != 2).then_some(nm));
                    match answers[j] {
                        Ok(()) => {
                            let one = one.expect("both answer");
                            assert_eq!(one.own, out[j].own);
                            assert_eq!(
                                one.seams[..one.seam_count],
                                out[j].seams[..out[j].seam_count]
                            );
                        }
                        Err(m) => assert_eq!(one.err(), Some(m)),
                    }
                }
            }
        }
        assert!(
            groups < pts.len() / 2,
            "groups hold several points: {groups}"
        );
    }

    /// A group refilled with fewer points, or from OCT16 codes, answers
    /// for its own points only: the stale lanes of a larger earlier group
    /// change nothing, and the codes decode as `oct::decode` does.
    #[test]
    fn refilled_and_encoded_groups() {
        let h = |x: f32, y: f32| 0.05 * (5.0 * x).sin() * (3.0 * y).cos();
        let (l, cell) = wavy_locator(12, h);
        let base = [0.41f32, 0.43];
        let key = l.cell_key([base[0], base[1], h(base[0], base[1])]);
        let mut rnd = lcg(5);
        let mut pts = Vec::new();
        while pts.len() < PointGroup::CAPACITY {
            let (x, y) = (
                base[0] + (rnd() - 0.5) * cell,
                base[1] + (rnd() - 0.5) * cell,
            );
            let p = [x, y, h(x, y) + (rnd() - 0.5) * 0.5 * cell];
            if l.cell_key(p) == key {
                let n = crate::format::oct::encode([rnd() - 0.5, rnd() - 0.5, 1.0]);
                pts.push((p, n));
            }
        }
        let mut q = l.querier();
        let mut group = PointGroup::default();
        let mut out = [Targets::EMPTY; PointGroup::CAPACITY];
        group.set_encoded(pts.iter().map(|&(p, n)| (p, Some(n))));
        assert!(group.is_full());
        let full = q.locate_group(key, &group, &mut out);
        assert!(full.iter().all(|a| a.is_ok()), "{full:?}");
        for keep in [1, 3, 5] {
            // Point 1 without a normal.
            group.set_encoded(
                pts.iter()
                    .take(keep)
                    .enumerate()
                    .map(|(i, &(p, n))| (p, (i != 1).then_some(n))),
            );
            assert_eq!(group.len(), keep);
            let answers = q.locate_group(key, &group, &mut out);
            for (i, &(p, n)) in pts.iter().enumerate() {
                let normal = (i != 1).then(|| crate::format::oct::decode(n));
                if i >= keep {
                    assert_eq!(answers[i], Err(Miss::Far), "lane {i} past {keep}");
                    assert_eq!(group.normal(i), None);
                    continue;
                }
                assert_eq!(
                    group.normal(i).map(|m| m.map(f32::to_bits)),
                    normal.map(|m| m.map(f32::to_bits))
                );
                let one = l.locate(p, normal).expect("near the surface");
                assert_eq!(answers[i], Ok(()));
                assert_eq!(one.own, out[i].own);
                assert_eq!(
                    one.seams[..one.seam_count],
                    out[i].seams[..out[i].seam_count]
                );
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

    /// The AVX2 and AVX-512 kernels and the portable one give the same
    /// answers, bit for bit, point by point and group by group (each
    /// vector kernel is checked where the CPU runs it; on a CPU without
    /// AVX2 the test checks only the portable kernel's determinism).
    #[test]
    fn vector_kernels_and_baseline_agree() {
        let h = |x: f32, y: f32| 0.08 * (9.0 * x).sin() * (6.0 * y).cos();
        let (fast, cell) = wavy_locator(16, h);
        let kernels = match Kernel::detect() {
            Kernel::Avx512 => vec![Kernel::Avx512, Kernel::Avx2],
            Kernel::Avx2 => vec![Kernel::Avx2],
            Kernel::Plain => vec![Kernel::Plain],
        };
        // Every kernel this CPU can run, against the plain one on the same
        // points (issue 22, item 24); `--nocapture` shows the list.
        eprintln!("kernels compared against Plain: {kernels:?}");
        let mut plain = fast.clone();
        plain.kernel = Kernel::Plain;
        for kernel in kernels {
            let mut fast = fast.clone();
            fast.kernel = kernel;
            let (mut qf, mut qp) = (fast.querier(), plain.querier());
            let mut group = PointGroup::default();
            let (mut out_f, mut out_p) = (
                [Targets::EMPTY; PointGroup::CAPACITY],
                [Targets::EMPTY; PointGroup::CAPACITY],
            );
            let mut rnd = lcg(99);
            let mut located = 0;
            for _ in 0..3000 {
                let (x, y) = (rnd() * 1.1 - 0.05, rnd() * 1.1 - 0.05);
                let q = [x, y, h(x, y) + (rnd() - 0.5) * cell];
                let normal = Some([rnd() - 0.5, rnd() - 0.5, 1.0]);
                // Whole groups too: the point and others of its cell,
                // every third without a normal (a full group, or one of
                // a random size).
                let key = fast.cell_key(q);
                group.clear();
                group.push(q, normal);
                let size = if rnd() < 0.5 {
                    PointGroup::CAPACITY
                } else {
                    1 + (rnd() * PointGroup::CAPACITY as f32) as usize
                };
                for i in 1..size.min(PointGroup::CAPACITY) * 4 {
                    if group.len() >= size {
                        break;
                    }
                    let j = [
                        q[0] + (rnd() - 0.5) * cell,
                        q[1] + (rnd() - 0.5) * cell,
                        q[2],
                    ];
                    let n = Some([rnd() - 0.5, rnd() - 0.5, 1.0]).filter(|_| i % 3 != 0);
                    if fast.cell_key(j) == key {
                        group.push(j, n);
                    }
                }
                let ga = qf.locate_group(key, &group, &mut out_f);
                let gb = qp.locate_group(key, &group, &mut out_p);
                assert_eq!(ga, gb, "{kernel:?}");
                for (a, b) in out_f
                    .iter()
                    .zip(&out_p)
                    .zip(&ga)
                    .filter(|x| x.1.is_ok())
                    .map(|x| x.0)
                {
                    assert_eq!(a.own, b.own, "{kernel:?}");
                    assert_eq!(a.seams[..a.seam_count], b.seams[..b.seam_count]);
                }
                let (a, b) = (fast.locate(q, normal), plain.locate(q, normal));
                match (a, b) {
                    (Ok(a), Ok(b)) => {
                        located += 1;
                        assert_eq!(a.own, b.own, "{kernel:?}");
                        assert_eq!(a.seams[..a.seam_count], b.seams[..b.seam_count]);
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b),
                    (a, b) => panic!("{kernel:?}, {q:?}: {a:?} against {b:?}"),
                }
            }
            assert!(located > 2000, "{located}");
        }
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
