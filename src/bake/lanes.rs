//! Eight `f32` lanes, for the point location kernel ([`super::locate`]),
//! written once over the [`Lanes`] trait and compiled for AVX2 registers
//! ([`Avx8`], x86_64 CPUs that report AVX2, checked at run time by the
//! caller; a second copy of it with AVX-512 enabled, which only changes
//! the registers and encodings the compiler may use) and for plain arrays
//! ([`Arr8`], every CPU). All forms
//! give bit-identical results: every operation is one IEEE-754
//! single-precision operation per lane (no fused multiply-add: Rust never
//! contracts without being asked), comparisons are false on NaN, and
//! `min`/`max` follow the SSE rule (the second operand unless the first is
//! strictly smaller/larger), which [`Arr8`] spells out.
//!
//! Input and output: values only, in registers or on the caller's stack;
//! any thread.
//!
//! # Safety
//!
//! [`Avx8`]'s methods call AVX and AVX2 intrinsics from functions that do
//! not enable those features themselves: they are `#[inline(always)]`, and
//! must only be reached from a function compiled with
//! `#[target_feature(enable = "avx2")]` that runs after the CPU was found
//! to have AVX2 (the locator checks once, when built, and calls its AVX2
//! kernel only then). Loads and stores go through `&[f32; 8]`, so the
//! bytes they touch are valid, and their unaligned forms need no
//! alignment.

#![allow(unused_unsafe)]

/// Eight `f32` lanes and their masks.
pub trait Lanes: Copy {
    type Mask: Copy;
    fn splat(x: f32) -> Self;
    fn load(a: &[f32; 8]) -> Self;
    fn store(self, out: &mut [f32; 8]);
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
    /// Lane `i` set where bit `i` of `b` is.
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

    #[inline(always)]
    fn splat(x: f32) -> Arr8 {
        Arr8([x; 8])
    }

    #[inline(always)]
    fn load(a: &[f32; 8]) -> Arr8 {
        Arr8(*a)
    }

    #[inline(always)]
    fn store(self, out: &mut [f32; 8]) {
        *out = self.0;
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

#[cfg(target_arch = "x86_64")]
pub use avx::Avx8;

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use super::Lanes;

    /// The AVX2 form (see the module's safety section).
    #[derive(Debug, Clone, Copy)]
    pub struct Avx8(__m256);

    // SAFETY (every block below): the intrinsics need AVX or AVX2, which
    // the calling kernel enables and the CPU was checked for (see the
    // module documentation); loads and stores touch exactly the 32 bytes
    // of a `[f32; 8]` reference.
    impl Lanes for Avx8 {
        type Mask = __m256;

        #[inline(always)]
        fn splat(x: f32) -> Avx8 {
            Avx8(unsafe { _mm256_set1_ps(x) })
        }

        #[inline(always)]
        fn load(a: &[f32; 8]) -> Avx8 {
            Avx8(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }

        #[inline(always)]
        fn store(self, out: &mut [f32; 8]) {
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) }
        }

        #[inline(always)]
        fn add(self, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_add_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sub(self, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_sub_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn mul(self, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_mul_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn min(self, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_min_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn max(self, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_max_ps(self.0, b.0) })
        }

        #[inline(always)]
        fn sqrt(self) -> Avx8 {
            Avx8(unsafe { _mm256_sqrt_ps(self.0) })
        }

        #[inline(always)]
        fn le(self, b: Avx8) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn lt(self, b: Avx8) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn gt(self, b: Avx8) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn ge(self, b: Avx8) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(self.0, b.0) }
        }

        #[inline(always)]
        fn and(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_and_ps(a, b) }
        }

        #[inline(always)]
        fn or(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_or_ps(a, b) }
        }

        #[inline(always)]
        fn and_not(a: __m256, b: __m256) -> __m256 {
            // `andnot(x, y)` is `!x & y`.
            unsafe { _mm256_andnot_ps(b, a) }
        }

        #[inline(always)]
        fn select(m: __m256, a: Avx8, b: Avx8) -> Avx8 {
            Avx8(unsafe { _mm256_blendv_ps(b.0, a.0, m) })
        }

        #[inline(always)]
        fn bits(m: __m256) -> u32 {
            unsafe { _mm256_movemask_ps(m) as u32 }
        }

        #[inline(always)]
        fn mask(b: u32) -> __m256 {
            unsafe {
                let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
                let set = _mm256_and_si256(_mm256_set1_epi32(b as i32), lane);
                _mm256_castsi256_ps(_mm256_cmpeq_epi32(set, lane))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 form and the portable one agree bit for bit on every
    /// operation, special values included (on a CPU without AVX2 the
    /// test has nothing to compare and checks the portable form alone).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_arrays_agree() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        // SAFETY: the CPU has AVX2 (checked above).
        unsafe { agree() }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn agree() {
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
        let next = |k: &mut usize| {
            *k += 1;
            vals[(*k * 7 + *k / 10) % vals.len()]
        };
        for _ in 0..200 {
            let a: [f32; 8] = std::array::from_fn(|_| next(&mut k));
            let b: [f32; 8] = std::array::from_fn(|_| next(&mut k));
            let m = (k as u32).wrapping_mul(2654435761) >> 24;
            let arr = |x: Arr8| {
                let mut o = [0.0; 8];
                x.store(&mut o);
                o.map(f32::to_bits)
            };
            let avx = |x: Avx8| {
                let mut o = [0.0; 8];
                x.store(&mut o);
                o.map(f32::to_bits)
            };
            let (pa, pb) = (Arr8::load(&a), Arr8::load(&b));
            let (va, vb) = (Avx8::load(&a), Avx8::load(&b));
            assert_eq!(arr(pa.add(pb)), avx(va.add(vb)));
            assert_eq!(arr(pa.sub(pb)), avx(va.sub(vb)));
            assert_eq!(arr(pa.mul(pb)), avx(va.mul(vb)));
            assert_eq!(arr(pa.min(pb)), avx(va.min(vb)));
            assert_eq!(arr(pa.max(pb)), avx(va.max(vb)));
            assert_eq!(arr(pa.sqrt()), avx(va.sqrt()));
            assert_eq!(Arr8::bits(pa.le(pb)), Avx8::bits(va.le(vb)));
            assert_eq!(Arr8::bits(pa.lt(pb)), Avx8::bits(va.lt(vb)));
            assert_eq!(Arr8::bits(pa.gt(pb)), Avx8::bits(va.gt(vb)));
            assert_eq!(Arr8::bits(pa.ge(pb)), Avx8::bits(va.ge(vb)));
            assert_eq!(Arr8::bits(Arr8::mask(m)), Avx8::bits(Avx8::mask(m)));
            assert_eq!(Arr8::bits(Arr8::mask(m)), m);
            let (ma, mb) = (pa.le(pb), Arr8::mask(m));
            let (xa, xb) = (va.le(vb), Avx8::mask(m));
            assert_eq!(Arr8::bits(Arr8::and(ma, mb)), Avx8::bits(Avx8::and(xa, xb)));
            assert_eq!(Arr8::bits(Arr8::or(ma, mb)), Avx8::bits(Avx8::or(xa, xb)));
            assert_eq!(
                Arr8::bits(Arr8::and_not(ma, mb)),
                Avx8::bits(Avx8::and_not(xa, xb))
            );
            assert_eq!(arr(Arr8::select(mb, pa, pb)), avx(Avx8::select(xb, va, vb)));
        }
    }

    #[test]
    fn arrays_follow_the_sse_rules() {
        let a = Arr8::load(&[f32::NAN, 1.0, 0.0, -0.0, 2.0, 2.0, f32::NAN, 1.0]);
        let b = Arr8::load(&[1.0, f32::NAN, -0.0, 0.0, 3.0, 1.0, f32::NAN, 1.0]);
        let mut o = [0.0; 8];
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
