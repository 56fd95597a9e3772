//! Cell names: a [`Grid`] maps a point (`f64`, world units) to the integer
//! coordinates of its cell and packs them into a 63-bit [`CellKey`];
//! [`CellHasher`] hashes those keys for the cell maps, and [`GridLocator`]
//! is the hot loops' form of a grid (reciprocal and half cell computed
//! once, a branch-free floor that vectorises on the x86-64 baseline). No
//! memory beyond the values themselves; pure functions, called from any
//! thread.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::error::{Error, Result};

/// Bits per axis of a packed cell key.
pub const AXIS_BITS: u32 = 21;
/// Cells per axis on either side of the grid origin: `2^20`.
pub const AXIS_HALF_RANGE: i64 = 1 << (AXIS_BITS - 1);

/// A cell's name: its integer coordinates relative to the grid origin,
/// offset by [`AXIS_HALF_RANGE`] and packed 21 bits per axis (x high).
pub type CellKey = u64;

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

/// The hot-loop form of a [`Grid`]: the cell's reciprocal and half size
/// computed once.
#[derive(Debug, Clone, Copy)]
pub(super) struct GridLocator {
    pub(super) grid: Grid,
    pub(super) inv: f64,
    pub(super) half: f64,
}

impl GridLocator {
    pub(super) fn new(grid: Grid) -> Self {
        GridLocator {
            grid,
            inv: 1.0 / grid.cell,
            half: 0.5 * grid.cell,
        }
    }

    /// The integer cell coordinates of `p` (as floats) and `p` relative to
    /// the origin; an error naming the point when it is not finite or
    /// outside the key range.
    #[inline(always)]
    pub(super) fn locate(&self, p: [f64; 3]) -> Result<([f64; 3], [f64; 3])> {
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
    pub(super) fn offset(&self, f: [f64; 3], rel: [f64; 3]) -> [f64; 3] {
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
/// libm call without SSE4.1, a large share of pass 1 in `perf`:
/// docs/bench/simplify.md) nor the truncation
/// (no packed `f64 -> i64` conversion before AVX-512) vectorises on the
/// x86-64 baseline; these adds and compares do, two rows per SSE2
/// instruction.
#[inline(always)]
pub(super) fn floor_in_range(x: f64) -> f64 {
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
pub(super) fn axis_bits(f: f64) -> u64 {
    const BIAS: f64 = (AXIS_HALF_RANGE as f64) + 4_503_599_627_370_496.0;
    (f + BIAS).to_bits() & ((1u64 << AXIS_BITS) - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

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
