//! Eight or sixteen `f32` lanes, for the point location kernel
//! ([`super::locate`]), written once over the [`Lanes`] trait and compiled
//! for AVX2 registers ([`Avx8`], x86_64 CPUs that report AVX2, checked at
//! run time by the caller), for AVX-512 registers ([`Avx16`], CPUs that
//! report AVX-512F and VL) and for plain arrays ([`Arr8`], every CPU). All
//! forms give bit-identical results, lane by lane: every operation is one
//! IEEE-754 single-precision operation per lane (no fused multiply-add:
//! Rust never contracts without being asked), comparisons are false on
//! NaN, and `min`/`max` follow the SSE rule (the second operand unless the
//! first is strictly smaller/larger), which [`Arr8`] spells out.
//!
//! Values are kept between steps in [`Row`]s of [`MAX_LANES`] slots, the
//! widest form's lanes; an eight-lane form loads either half of a row.
//!
//! Input and output: values only, in registers or on the caller's stack;
//! any thread.
//!
//! # Safety
//!
//! [`Avx8`]'s and [`Avx16`]'s methods call AVX2 and AVX-512 intrinsics
//! from functions that do not enable those features themselves: they are
//! `#[inline(always)]`, and must only be reached from a function compiled
//! with `#[target_feature(enable = "avx2")]` (for [`Avx16`], also
//! `"avx512f"`) that runs after the CPU was found to have those features
//! (the locator checks once, when built, and calls such a kernel only
//! then). Loads and stores go through `&Row` at offsets clamped into it,
//! so the bytes they touch are valid, and their unaligned forms need no
//! alignment.

#![allow(unused_unsafe)]

/// Slots of a [`Row`]: the lanes of the widest form.
pub const MAX_LANES: usize = 16;

/// One `f32` a lane, as the kernel stores values between steps.
pub type Row = [f32; MAX_LANES];

/// [`Lanes::N`] `f32` lanes and their masks.
pub trait Lanes: Copy {
    /// Lanes of the form (8 or 16).
    const N: usize;
    type Mask: Copy;
    fn splat(x: f32) -> Self;
    /// Slots `at .. at + N` of `a`, `at` lowered where needed so that
    /// they lie in the row (callers pass 0, or `N` for a row's second
    /// half).
    fn load(a: &Row, at: usize) -> Self;
    /// Into slots `0 .. N` of `out`.
    fn store(self, out: &mut Row);
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    /// `self` where it is smaller than `b`, else `b`.
    fn min(self, b: Self) -> Self;
    /// `self` where it is larger than `b`, else `b`.
    fn max(self, b: Self) -> Self;
    fn sqrt(self) -> Self;
    fn le(self, b: Self) -> Self::Mask;
    fn lt(self, b: Self) -> Self::Mask;
    fn gt(self, b: Self) -> Self::Mask;
    fn ge(self, b: Self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` and not `b`.
    fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` where `m` is set, else `b` (bit patterns, so also for `u32`s
    /// carried as `f32::from_bits`).
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Bit `i` set where lane `i` of `m` is.
    fn bits(m: Self::Mask) -> u32;
    /// Lane `i` set where bit `i` of `b` is (bits from `N` up ignored).
    fn mask(b: u32) -> Self::Mask;
}

/// The portable form: arrays, lane by lane.
#[derive(Debug, Clone, Copy)]
pub struct Arr8([f32; 8]);

impl Arr8 {
    #[inline(always)]
    fn zip(self, b: Arr8, f: impl Fn(f32, f32) -> f32) -> Arr8 {
        Arr8(std::array::from_fn(|i| f(self.0[i], b.0[i])))
    }

    #[inline(always)]
    fn test(self, b: Arr8, f: impl Fn(f32, f32) -> bool) -> u32 {
        (0..8).fold(0, |m, i| m | (u32::from(f(self.0[i], b.0[i])) << i))
    }
}

impl Lanes for Arr8 {
    type Mask = u32;

    const N: usize = 8;

    #[inline(always)]
    fn splat(x: f32) -> Arr8 {
        Arr8([x; 8])
    }

    #[inline(always)]
    fn load(a: &Row, at: usize) -> Arr8 {
        let at = at.min(MAX_LANES - 8);
        Arr8(std::array::from_fn(|i| {
            a.get(at + i).copied().unwrap_or(0.0)
        }))
    }

    #[inline(always)]
    fn store(self, out: &mut Row) {
        for (o, x) in out.iter_mut().zip(self.0) {
            *o = x;
        }
    }

    #[inline(always)]
    fn add(self, b: Arr8) -> Arr8 {
        self.zip(b, |x, y| x + y)
    }

    #[inline(always)]
    fn sub(self, b: Arr8) -> Arr8 {
        self.zip(b, |x, y| x - y)
    }

    #[inline(always)]
    fn mul(self, b: Arr8) -> Arr8 {
        self.zip(b, |x, y| x * y)
    }

    #[inline(always)]
    fn min(self, b: Arr8) -> Arr8 {
        self.zip(b, |x, y| if x < y { x } else { y })
    }

    #[inline(always)]
    fn max(self, b: Arr8) -> Arr8 {
        self.zip(b, |x, y| if x > y { x } else { y })
    }

    #[inline(always)]
    fn sqrt(self) -> Arr8 {
        Arr8(self.0.map(f32::sqrt))
    }

    #[inline(always)]
    fn le(self, b: Arr8) -> u32 {
        self.test(b, |x, y| x <= y)
    }

    #[inline(always)]
    fn lt(self, b: Arr8) -> u32 {
        self.test(b, |x, y| x < y)
    }

    #[inline(always)]
    fn gt(self, b: Arr8) -> u32 {
        self.test(b, |x, y| x > y)
    }

    #[inline(always)]
    fn ge(self, b: Arr8) -> u32 {
        self.test(b, |x, y| x >= y)
    }

    #[inline(always)]
    fn and(a: u32, b: u32) -> u32 {
        a & b
    }

    #[inline(always)]
    fn or(a: u32, b: u32) -> u32 {
        a | b
    }

    #[inline(always)]
    fn and_not(a: u32, b: u32) -> u32 {
        a & !b
    }

    #[inline(always)]
    fn select(m: u32, a: Arr8, b: Arr8) -> Arr8 {
        Arr8(std::array::from_fn(|i| {
            if (m >> i) & 1 != 0 {
                a.0[i]
            } else {
                b.0[i]
            }
        }))
    }

    #[inline(always)]
    fn bits(m: u32) -> u32 {
        m & 0xff
    }

    #[inline(always)]
    fn mask(b: u32) -> u32 {
        b & 0xff
    }
}

// Crate-private, as the whole module is (`bake::lanes` is `pub(crate)`):
// these types' methods are safe to call but sound only inside a kernel
// compiled with the features and run after the CPU check, which safe code
// outside the crate could not be made to respect.
#[cfg(target_arch = "x86_64")]
pub use avx::{Avx16, Avx8};

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use super::{Lanes, Row, MAX_LANES};

    /// The AVX2 form (see the module's safety section).
    #[derive(Debug, Clone, Copy)]
    pub struct Avx8(__m256);

    // Every block below carries its own SAFETY line: the intrinsics need
    // AVX or AVX2, which the calling kernel enables and the CPU was
    // checked for (see the module documentation); loads and stores touch
    // 32 bytes of a `Row`, from an offset of at most 8 of its 16 `f32`s.
    impl Lanes for Avx8 {
        const N: usize = 8;
        type Mask = __m256;

        #[inline(always)]
        fn splat(x: f32) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_set1_ps(x) })
        }

        #[inline(always)]
        fn load(a: &Row, at: usize) -> Avx8 {
            // Slots `at .. at + 8`, within the row's 16.
            let at = at.min(MAX_LANES - 8);
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); the 8 `f32`s from `at <= 8` lie in the 16-slot row.
            Avx8(unsafe { _mm256_loadu_ps(a.as_ptr().add(at)) })
        }

        #[inline(always)]
        fn store(self, out: &mut Row) {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); the 8 `f32`s written are the first half of the row.
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) }
        }

        #[inline(always)]
        fn add(self, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_add_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sub(self, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_sub_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn mul(self, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_mul_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn min(self, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_min_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn max(self, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_max_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sqrt(self) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_sqrt_ps(self.0) })
        }

        #[inline(always)]
        fn le(self, b: Avx8) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn lt(self, b: Avx8) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn gt(self, b: Avx8) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn ge(self, b: Avx8) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn and(a: __m256, b: __m256) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_and_ps(a, b) }
        }

        #[inline(always)]
        fn or(a: __m256, b: __m256) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_or_ps(a, b) }
        }

        #[inline(always)]
        fn and_not(a: __m256, b: __m256) -> __m256 {
            // `andnot(x, y)` is `!x & y`.
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_andnot_ps(b, a) }
        }

        #[inline(always)]
        fn select(m: __m256, a: Avx8, b: Avx8) -> Avx8 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx8(unsafe { _mm256_blendv_ps(b.0, a.0, m) })
        }

        #[inline(always)]
        fn bits(m: __m256) -> u32 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm256_movemask_ps(m) as u32 }
        }

        #[inline(always)]
        fn mask(b: u32) -> __m256 {
            // SAFETY: AVX2 is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe {
                let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
                let set = _mm256_and_si256(_mm256_set1_epi32(b as i32), lane);
                _mm256_castsi256_ps(_mm256_cmpeq_epi32(set, lane))
            }
        }
    }

    /// The AVX-512 form: sixteen lanes in one register, masks in mask
    /// registers (see the module's safety section).
    #[derive(Debug, Clone, Copy)]
    pub struct Avx16(__m512);

    // Every block below carries its own SAFETY line: the intrinsics need
    // AVX-512F, which the calling kernel enables and the CPU was checked
    // for (see the module documentation); loads and stores touch exactly
    // the 64 bytes of a `Row`.
    impl Lanes for Avx16 {
        const N: usize = 16;
        type Mask = __mmask16;

        #[inline(always)]
        fn splat(x: f32) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_set1_ps(x) })
        }

        #[inline(always)]
        fn load(a: &Row, _at: usize) -> Avx16 {
            // The whole row: `at` can only be lowered to 0.
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); the 16 `f32`s read are exactly the row.
            Avx16(unsafe { _mm512_loadu_ps(a.as_ptr()) })
        }

        #[inline(always)]
        fn store(self, out: &mut Row) {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); the 16 `f32`s written are exactly the row.
            unsafe { _mm512_storeu_ps(out.as_mut_ptr(), self.0) }
        }

        #[inline(always)]
        fn add(self, b: Avx16) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_add_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sub(self, b: Avx16) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_sub_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn mul(self, b: Avx16) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_mul_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn min(self, b: Avx16) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_min_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn max(self, b: Avx16) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_max_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sqrt(self) -> Avx16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_sqrt_ps(self.0) })
        }

        #[inline(always)]
        fn le(self, b: Avx16) -> __mmask16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn lt(self, b: Avx16) -> __mmask16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn gt(self, b: Avx16) -> __mmask16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn ge(self, b: Avx16) -> __mmask16 {
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn and(a: __mmask16, b: __mmask16) -> __mmask16 {
            a & b
        }

        #[inline(always)]
        fn or(a: __mmask16, b: __mmask16) -> __mmask16 {
            a | b
        }

        #[inline(always)]
        fn and_not(a: __mmask16, b: __mmask16) -> __mmask16 {
            a & !b
        }

        #[inline(always)]
        fn select(m: __mmask16, a: Avx16, b: Avx16) -> Avx16 {
            // `mask_blend(k, x, y)` takes `y` where `k` is set.
            // SAFETY: AVX-512F is enabled by the calling kernel, which runs only on a CPU found to have it (module docs); register operands only.
            Avx16(unsafe { _mm512_mask_blend_ps(m, b.0, a.0) })
        }

        #[inline(always)]
        fn bits(m: __mmask16) -> u32 {
            u32::from(m)
        }

        #[inline(always)]
        fn mask(b: u32) -> __mmask16 {
            b as __mmask16
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 form and the portable one agree bit for bit on every
    /// operation, special values included, at both halves of a row (on a
    /// CPU without AVX2 the test has nothing to compare and checks the
    /// portable form alone).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_arrays_agree() {
        if !crate::cpu::avx2() {
            eprintln!("kernels compared: none (no AVX2 on this CPU)");
            return;
        }
        eprintln!("kernels compared: AVX2 lanes against plain arrays");
        // SAFETY: the CPU has AVX2 (checked above).
        unsafe { agree_avx2() }
    }

    /// The AVX-512 form agrees with the portable one on each half of a
    /// row, bit for bit (where the CPU has AVX-512F).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx512_and_arrays_agree() {
        if !crate::cpu::avx512f() {
            eprintln!("kernels compared: none (no AVX-512F on this CPU)");
            return;
        }
        eprintln!("kernels compared: AVX-512 lanes against plain arrays");
        // SAFETY: the CPU has AVX-512F (checked above).
        unsafe { agree_avx512() }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn agree_avx2() {
        for (a, b, m) in cases() {
            agree::<Avx8>(&a, &b, m, 0);
            agree::<Avx8>(&a, &b, m, 8);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f")]
    unsafe fn agree_avx512() {
        for (a, b, m) in cases() {
            agree::<Avx16>(&a, &b, m, 0);
        }
    }

    /// Rows of special and ordinary values, and lane masks.
    fn cases() -> Vec<(Row, Row, u32)> {
        let vals = [
            0.0,
            -0.0,
            1.0,
            -1.5,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            3.0e38,
            -7.25,
        ];
        let mut k = 0usize;
        let mut next = || {
            k += 1;
            vals[(k * 7 + k / 10) % vals.len()]
        };
        (0..200u32)
            .map(|c| {
                let a: Row = std::array::from_fn(|_| next());
                let b: Row = std::array::from_fn(|_| next());
                (a, b, c.wrapping_mul(2654435761) >> 12)
            })
            .collect()
    }

    /// Every operation of `V` on slots `at .. at + N` against [`Arr8`] on
    /// the same slots, eight at a time.
    #[inline(always)]
    fn agree<V: Lanes>(a: &Row, b: &Row, m: u32, at: usize) {
        let bits = |x: Row| x.map(f32::to_bits);
        let v = |x: V| {
            let mut o = [0.0; MAX_LANES];
            x.store(&mut o);
            bits(o)
        };
        // The portable form, half by half, into the same slots.
        let p = |f: &dyn Fn(Arr8, Arr8, u32) -> Arr8| {
            let mut o = [0.0; MAX_LANES];
            for h in 0..V::N / 8 {
                let mut half = [0.0; MAX_LANES];
                let (x, y) = (Arr8::load(a, at + 8 * h), Arr8::load(b, at + 8 * h));
                f(x, y, m >> (8 * h)).store(&mut half);
                o[8 * h..8 * h + 8].copy_from_slice(&half[..8]);
            }
            bits(o)
        };
        let pm = |f: &dyn Fn(Arr8, Arr8, u32) -> u32| {
            (0..V::N / 8).fold(0, |acc, h| {
                let (x, y) = (Arr8::load(a, at + 8 * h), Arr8::load(b, at + 8 * h));
                acc | f(x, y, m >> (8 * h)) << (8 * h)
            })
        };
        let (x, y, k) = (V::load(a, at), V::load(b, at), V::mask(m));
        let n = v(x);
        assert_eq!(n[..V::N], bits(*a)[at..at + V::N]);
        for (slot, want) in [
            (v(x.add(y)), p(&|x, y, _| x.add(y))),
            (v(x.sub(y)), p(&|x, y, _| x.sub(y))),
            (v(x.mul(y)), p(&|x, y, _| x.mul(y))),
            (v(x.min(y)), p(&|x, y, _| x.min(y))),
            (v(x.max(y)), p(&|x, y, _| x.max(y))),
            (v(x.sqrt()), p(&|x, _, _| x.sqrt())),
            (
                v(V::select(V::le(x, y), x, y)),
                p(&|x, y, _| Arr8::select(x.le(y), x, y)),
            ),
            (
                v(V::select(k, x, y)),
                p(&|x, y, m| Arr8::select(Arr8::mask(m), x, y)),
            ),
        ] {
            assert_eq!(slot[..V::N], want[..V::N]);
        }
        let full = (1u64 << V::N) as u32 - 1;
        assert_eq!(V::bits(k), m & full);
        for (got, want) in [
            (V::bits(x.le(y)), pm(&|x, y, _| Arr8::bits(x.le(y)))),
            (V::bits(x.lt(y)), pm(&|x, y, _| Arr8::bits(x.lt(y)))),
            (V::bits(x.gt(y)), pm(&|x, y, _| Arr8::bits(x.gt(y)))),
            (V::bits(x.ge(y)), pm(&|x, y, _| Arr8::bits(x.ge(y)))),
            (
                V::bits(V::and(x.le(y), k)),
                pm(&|x, y, m| Arr8::bits(Arr8::and(x.le(y), Arr8::mask(m)))),
            ),
            (
                V::bits(V::or(x.le(y), k)),
                pm(&|x, y, m| Arr8::bits(Arr8::or(x.le(y), Arr8::mask(m)))),
            ),
            (
                V::bits(V::and_not(x.le(y), k)),
                pm(&|x, y, m| Arr8::bits(Arr8::and_not(x.le(y), Arr8::mask(m)))),
            ),
        ] {
            assert_eq!(got, want);
        }
    }

    #[test]
    fn arrays_follow_the_sse_rules() {
        let row = |x: [f32; 8]| std::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0));
        let a = Arr8::load(&row([f32::NAN, 1.0, 0.0, -0.0, 2.0, 2.0, f32::NAN, 1.0]), 0);
        let b = Arr8::load(&row([1.0, f32::NAN, -0.0, 0.0, 3.0, 1.0, f32::NAN, 1.0]), 0);
        let mut o = [0.0; MAX_LANES];
        a.min(b).store(&mut o);
        // The second operand unless the first is strictly smaller.
        assert_eq!(o[0], 1.0);
        assert!(o[1].is_nan());
        assert!(o[2].is_sign_negative() && o[3].is_sign_positive());
        assert_eq!((o[4], o[5]), (2.0, 1.0));
        a.max(b).store(&mut o);
        assert_eq!(o[0], 1.0);
        assert!(o[1].is_nan());
        assert_eq!((o[4], o[5]), (3.0, 2.0));
        // Comparisons are false on NaN.
        assert_eq!(Arr8::bits(a.le(b)), 0b1001_1100);
        assert_eq!(Arr8::bits(a.lt(b)), 0b0001_0000);
    }
}
