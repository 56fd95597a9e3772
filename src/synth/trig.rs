//! `sin` and `cos` of one argument together, for the relief's many waves.
//!
//! Rust's `f64::sin_cos` makes two libm calls; the generator spends most of
//! its time in them (21 waves per surface evaluation). This computes both
//! from one range reduction with the fdlibm kernels (Sun Microsystems,
//! `k_sin.c` and `k_cos.c`: minimax polynomials on `[-pi/4, pi/4]` with
//! error below 1 ulp) and a three-part Cody-Waite reduction by `pi/2`
//! (fdlibm `e_rem_pio2.c` constants, exact for `|n| < 2^20`). Arguments
//! here stay below 1e4 in magnitude; beyond [`MAX_ARG`] it falls back to
//! libm. Being plain IEEE arithmetic, it also gives the same bits on every
//! platform, which keeps generated fixtures reproducible. Pure functions,
//! any thread.

// The constants keep fdlibm's published digits (more than f64 holds), so
// that they can be checked against the source character by character.
#![allow(clippy::excessive_precision)]

/// Largest `|x|` reduced here: `n = round(x 2/pi)` then has at most 20
/// bits, so `n x PIO2_1` (33 bits) is exact in f64.
pub const MAX_ARG: f64 = 1.0e6;

const ROUNDER: f64 = 6_755_399_441_055_744.0;
/// `pi/2` in three parts, each the next 33 bits.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
/// The tail beyond `PIO2_1 + PIO2_2 + PIO2_3`.
const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > MAX_ARG {
        return x.sin_cos();
    }
    // Round to nearest by the 1.5 x 2^52 trick: adding it leaves no
    // fraction bits, subtracting it back is exact. `f64::round` is a libm
    // call on baseline x86-64 (no SSE4.1) and cost a tenth of the run.
    let n = (x * std::f64::consts::FRAC_2_PI + ROUNDER) - ROUNDER;
    // Each product is exact (n has <= 20 bits, the parts <= 33), so the
    // reduction loses only the tail, |n| x 8.5e-32.
    let r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_3 - n * PIO2_3T;
    let z = r * r;
    let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    // fdlibm's form: 1 - hz is rounded, so add back what the rounding lost
    // ((1 - w) - hz) before the polynomial tail.
    let c =
        w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within 2 ulps (of 1, for results near zero) of libm, whose `sin` and
    /// `cos` are correctly rounded or within 1 ulp, over the arguments the
    /// generator uses and beyond.
    #[test]
    fn agrees_with_libm() {
        let mut x = -5000.0;
        let mut worst = 0f64;
        while x < 5000.0 {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            let tol = |v: f64| 2.0 * f64::EPSILON * v.abs().max(1.0);
            worst = worst
                .max((s - ls).abs() / tol(ls))
                .max((c - lc).abs() / tol(lc));
            x += 0.000_731_3 + x.abs() * 1e-6;
        }
        assert!(worst <= 1.0, "error {worst} x the tolerance");
        for x in [
            0.0,
            1e-300,
            -0.5,
            std::f64::consts::FRAC_PI_4,
            1e5,
            -9.9e5,
            2e6,
            f64::INFINITY,
        ] {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            assert!(
                (s - ls).abs() <= 4.0 * f64::EPSILON || (s.is_nan() && ls.is_nan()),
                "sin {x}"
            );
            assert!(
                (c - lc).abs() <= 4.0 * f64::EPSILON || (c.is_nan() && lc.is_nan()),
                "cos {x}"
            );
        }
    }
}
