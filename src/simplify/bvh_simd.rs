//! Four `f32` lanes for the triangle tree's node and triangle tests: SSE
//! registers on x86_64 (SSE2 is part of that architecture's baseline, so
//! no CPU check is needed and no `-C target-cpu` either), plain arrays
//! elsewhere. Both forms give bit-identical results: every operation is
//! one IEEE-754 single-precision operation per lane, and `min`/`max`
//! follow the SSE rule (the second operand when either is NaN), which the
//! fallback spells out.
//!
//! Also a cache prefetch hint, for the children a ray will visit next.
//!
//! Input and output: values only, no memory beyond the registers; any
//! thread.
//!
//! # Safety
//!
//! The only unsafe code of the tree lives here. Loads and stores go
//! through `&[f32; 4]` / `&mut [f32; 4]`, so the 16 bytes they touch are
//! valid, and the unaligned forms (`loadu`/`storeu`) need no alignment.
//! A prefetch is a hint that never faults, and its addresses lie inside a
//! live `&T` anyway.
//! The arithmetic intrinsics need only SSE and SSE2, which every x86_64
//! CPU has (`target_feature = "sse2"` is on for every x86_64 target); the
//! `cfg` below selects this path only there. Rust 1.87 made those
//! arithmetic intrinsics safe to call; the crate's minimum (1.80) still
//! needs the `unsafe` blocks, hence `allow(unused_unsafe)`.

#![allow(unused_unsafe)]

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod imp {
    use std::arch::x86_64::*;

    /// Asks for every cache line of `*r` to be fetched into all levels.
    #[inline(always)]
    pub fn prefetch<T>(r: &T) {
        let p = (r as *const T).cast::<i8>();
        let n = std::mem::size_of::<T>();
        let mut off = 0;
        while off < n {
            // SAFETY: `p + off` lies inside `*r`; prefetching cannot fault.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
        // The last line, when `*r` does not start on a line boundary.
        // SAFETY: as above, `n - 1 < size_of::<T>()`.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(n.saturating_sub(1))) };
    }

    #[derive(Clone, Copy)]
    pub struct F4(__m128);

    impl F4 {
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> F4 {
            // SAFETY: `a` is 16 readable bytes; loadu has no alignment need.
            F4(unsafe { _mm_loadu_ps(a.as_ptr()) })
        }
        /// Lanes `4 h .. 4 h + 4` of `a` (`h` taken modulo 2).
        #[inline(always)]
        pub fn load_half(a: &[f32; 8], h: usize) -> F4 {
            // SAFETY: `4 (h & 1) + 4 <= 8`, so the 16 bytes lie in `a`.
            F4(unsafe { _mm_loadu_ps(a.as_ptr().add(4 * (h & 1))) })
        }
        /// Writes lanes `4 h .. 4 h + 4` of `out` (`h` taken modulo 2).
        #[inline(always)]
        pub fn store_half(self, out: &mut [f32; 8], h: usize) {
            // SAFETY: as in `load_half`, the 16 bytes lie in `out`.
            unsafe { _mm_storeu_ps(out.as_mut_ptr().add(4 * (h & 1)), self.0) }
        }
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4(unsafe { _mm_set1_ps(x) })
        }
        #[inline(always)]
        pub fn store(self, out: &mut [f32; 4]) {
            // SAFETY: `out` is 16 writable bytes; storeu has no alignment need.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            F4(unsafe { _mm_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            F4(unsafe { _mm_sub_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            F4(unsafe { _mm_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            F4(unsafe { _mm_div_ps(self.0, b.0) })
        }
        /// `if self < b { self } else { b }` per lane.
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            F4(unsafe { _mm_min_ps(self.0, b.0) })
        }
        /// `if self > b { self } else { b }` per lane.
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            F4(unsafe { _mm_max_ps(self.0, b.0) })
        }
        /// Clears the sign bits.
        #[inline(always)]
        pub fn abs(self) -> F4 {
            F4(unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), self.0) })
        }
        /// Bit `l` set where `self <= b` (false for NaN).
        #[inline(always)]
        pub fn le(self, b: F4) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmple_ps(self.0, b.0)) as u32 }
        }
        /// Bit `l` set where `self < b` (false for NaN).
        #[inline(always)]
        pub fn lt(self, b: F4) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmplt_ps(self.0, b.0)) as u32 }
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
mod imp {
    /// A hint only; without SSE there is nothing to ask.
    #[inline(always)]
    pub fn prefetch<T>(_r: &T) {}

    #[derive(Clone, Copy)]
    pub struct F4([f32; 4]);

    impl F4 {
        #[inline(always)]
        fn zip(self, b: F4, f: impl Fn(f32, f32) -> f32) -> F4 {
            F4([0, 1, 2, 3].map(|l| f(self.0[l], b.0[l])))
        }
        #[inline(always)]
        fn bits(self, b: F4, f: impl Fn(f32, f32) -> bool) -> u32 {
            (0..4).fold(0, |m, l| m | (u32::from(f(self.0[l], b.0[l])) << l))
        }
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> F4 {
            F4(*a)
        }
        #[inline(always)]
        pub fn load_half(a: &[f32; 8], h: usize) -> F4 {
            let o = 4 * (h & 1);
            F4([a[o], a[o + 1], a[o + 2], a[o + 3]])
        }
        #[inline(always)]
        pub fn store_half(self, out: &mut [f32; 8], h: usize) {
            let o = 4 * (h & 1);
            out[o..o + 4].copy_from_slice(&self.0);
        }
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4([x; 4])
        }
        #[inline(always)]
        pub fn store(self, out: &mut [f32; 4]) {
            *out = self.0;
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            self.zip(b, |x, y| x + y)
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            self.zip(b, |x, y| x - y)
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            self.zip(b, |x, y| x * y)
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            self.zip(b, |x, y| x / y)
        }
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            self.zip(b, |x, y| if x < y { x } else { y })
        }
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            self.zip(b, |x, y| if x > y { x } else { y })
        }
        #[inline(always)]
        pub fn abs(self) -> F4 {
            F4(self.0.map(f32::abs))
        }
        #[inline(always)]
        pub fn le(self, b: F4) -> u32 {
            self.bits(b, |x, y| x <= y)
        }
        #[inline(always)]
        pub fn lt(self, b: F4) -> u32 {
            self.bits(b, |x, y| x < y)
        }
    }
}

pub use imp::{prefetch, F4};

use super::{Bvh, Ray, RayHit, Wide};

/// What the slab test needs of a ray: its origin, the inverse of its
/// direction, and per axis the index (0 min, 1 max) of the plane it
/// enters a slab through.
pub struct Slab {
    pub org: [f32; 3],
    pub rcp: [f32; 3],
    pub near: [usize; 3],
}

/// The slab test of a node's eight children (Kay and Kajiya 1986) as two
/// four-lane halves: bit `l` is set when the ray's segment `[0, tmax]`
/// meets child `l`'s box, and `tn[l]` is where it enters. `max` and `min`
/// return their second operand for a NaN (a ray lying in a slab plane,
/// `0 * inf`), so NaN never culls; empty slots have inverted bounds and
/// never pass.
#[inline(always)]
pub fn slab8_sse(w: &Wide, r: &Slab, tmax: f32, tn_out: &mut [f32; 8]) -> u32 {
    let mut mask = 0;
    for h in 0..2 {
        let mut tn = F4::splat(0.0);
        let mut tf = F4::splat(tmax);
        for a in 0..3 {
            let o = F4::splat(r.org[a]);
            let i = F4::splat(r.rcp[a]);
            let lo = F4::load_half(&w.bounds[r.near[a] & 1][a], h);
            let hi = F4::load_half(&w.bounds[(r.near[a] & 1) ^ 1][a], h);
            tn = lo.sub(o).mul(i).max(tn);
            tf = hi.sub(o).mul(i).min(tf);
        }
        mask |= tn.le(tf) << (4 * h);
        tn.store_half(tn_out, h);
    }
    mask
}

/// Squared distances from `p` to the eight child boxes of `w` (zero
/// inside; infinite for empty slots).
#[inline(always)]
pub fn box_dist2(w: &Wide, p: [f32; 3], out: &mut [f32; 8]) {
    for h in 0..2 {
        let mut d2 = F4::splat(0.0);
        for a in 0..3 {
            let pa = F4::splat(p[a]);
            let below = F4::load_half(&w.bounds[0][a], h).sub(pa);
            let above = pa.sub(F4::load_half(&w.bounds[1][a], h));
            let d = below.max(above).max(F4::splat(0.0));
            d2 = d2.add(d.mul(d));
        }
        d2.store_half(out, h);
    }
}

/// Whether this CPU runs the eight-lane kernels below (AVX2 and FMA).
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`slab8_sse`] in one pass of eight AVX lanes: the same IEEE operations
/// in the same order, so the same bits.
///
/// # Safety
///
/// The CPU must support AVX2 and FMA ([`avx2_available`]). The loads and
/// the store go through `&[f32; 8]` / `&mut [f32; 8]`, 32 valid bytes
/// each, with the unaligned forms.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub unsafe fn slab8_avx2(w: &Wide, r: &Slab, tmax: f32, tn_out: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let mut tn = _mm256_setzero_ps();
    let mut tf = _mm256_set1_ps(tmax);
    for a in 0..3 {
        let o = _mm256_set1_ps(r.org[a]);
        let i = _mm256_set1_ps(r.rcp[a]);
        let lo = _mm256_loadu_ps(w.bounds[r.near[a] & 1][a].as_ptr());
        let hi = _mm256_loadu_ps(w.bounds[(r.near[a] & 1) ^ 1][a].as_ptr());
        tn = _mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(lo, o), i), tn);
        tf = _mm256_min_ps(_mm256_mul_ps(_mm256_sub_ps(hi, o), i), tf);
    }
    _mm256_storeu_ps(tn_out.as_mut_ptr(), tn);
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) as u32
}

/// Elsewhere the flag that selects it is never set; this keeps the
/// caller's code the same on every target.
///
/// # Safety
///
/// None needed: it is [`slab8_sse`].
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
pub unsafe fn slab8_avx2(w: &Wide, r: &Slab, tmax: f32, tn_out: &mut [f32; 8]) -> u32 {
    slab8_sse(w, r, tmax, tn_out)
}

/// The whole ray traversal compiled with AVX2 and FMA enabled, so that
/// [`slab8_avx2`] and every four-lane operation inline into it (the
/// latter as VEX-encoded SSE).
///
/// # Safety
///
/// The CPU must support AVX2 and FMA ([`avx2_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn traverse_avx2<const N: usize>(
    bvh: &Bvh,
    ray: &Ray,
    tmax: &mut f32,
    shrink: bool,
    on_hit: impl FnMut(RayHit) -> bool,
) {
    bvh.traverse_with::<true, N>(ray, tmax, shrink, on_hit)
}

/// See the `x86_64` form; never called elsewhere.
///
/// # Safety
///
/// None needed.
#[cfg(not(target_arch = "x86_64"))]
pub unsafe fn traverse_avx2<const N: usize>(
    bvh: &Bvh,
    ray: &Ray,
    tmax: &mut f32,
    shrink: bool,
    on_hit: impl FnMut(RayHit) -> bool,
) {
    bvh.traverse_with::<false, N>(ray, tmax, shrink, on_hit)
}
