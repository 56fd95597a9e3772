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
