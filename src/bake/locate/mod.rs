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
//!
//! The files: `grid` builds the grid and its cell lists and looks cells
//! up; `tri` is a triangle's query record; `kernel` the group kernel and
//! its three compilations; `seam` the seam targets a point's footprint
//! reaches and the rows the kernel keeps for them. This file holds the
//! answers and the query interface ([`Locator`], [`Querier`],
//! [`PointGroup`]).

mod grid;
mod kernel;
mod seam;
#[cfg(test)]
mod tests;
mod tri;

pub use seam::{Targets, MAX_SEAMS};

use glam::Vec3;

use super::lanes::{self, Row, MAX_LANES};
use grid::EMPTY;
#[cfg(target_arch = "x86_64")]
use kernel::{locate_group_avx2, locate_group_avx512};
use kernel::{locate_group_body, Cell, Kernel};
use seam::{Scratch, SeamRow, MAX_ROWS};
use tri::Tri;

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

impl Locator {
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
}

const EMPTY_LOCATION: Location = Location {
    tri: u32::MAX,
    dist2: 0.0,
    u: 0.0,
    v: 0.0,
    height: 0.0,
};
