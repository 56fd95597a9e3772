//! Octahedral encoding of unit vectors in two 16-bit unsigned integers
//! (Cigolle, Donow, Evangelakos, Mara, McGuire, Meyer, "A Survey of
//! Efficient Representations for Independent Unit Vectors", JCGT 3(2), 2014,
//! listings 1 and 2, with the `oct_wrap` fold for the lower hemisphere).
//!
//! Input: a unit vector (any non-zero vector is normalised first; zero maps
//! to +Z); output: `[u16; 2]` and back. The worst-case angular error of the
//! 16-bit form is below 1e-4 rad: rounding moves a point of the octahedron
//! by at most sqrt(2) / 65535 = 2.2e-5, and the map from the octahedron to
//! the sphere stretches distances by at most about 3 (measured worst over a
//! dense sphere sampling: 6.3e-5 rad). No memory, no threads.
//!
//! The rounding is part of the format: `q = round((p * 0.5 + 0.5) * 65535)`
//! with round-half-away-from-zero, clamped to 0..=65535, so that any
//! implementation produces the same bytes for the same f32 input.

#[inline]
fn sign_not_zero(x: f32) -> f32 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// Encodes a direction; `[32768, 32768]`-ish values for +Z.
#[inline]
pub fn encode(n: [f32; 3]) -> [u16; 2] {
    let l1 = n[0].abs() + n[1].abs() + n[2].abs();
    if !(l1 > 0.0 && l1.is_finite()) {
        return encode([0.0, 0.0, 1.0]);
    }
    let (mut px, mut py) = (n[0] / l1, n[1] / l1);
    if n[2] < 0.0 {
        let (ax, ay) = (px.abs(), py.abs());
        px = (1.0 - ay) * sign_not_zero(px);
        py = (1.0 - ax) * sign_not_zero(py);
    }
    [quantise(px), quantise(py)]
}

#[inline]
fn quantise(p: f32) -> u16 {
    let x = (p * 0.5 + 0.5) * 65535.0;
    // Round half away from zero, clamped, without `f32::round` (a libm
    // call on the x86-64 baseline, a tenth of the bake's fill phase): for
    // `0 < x < 65535`, `t = trunc(x)` and `x - t` is exact (Sterbenz), so
    // comparing the fraction with one half rounds exactly as `round` does.
    // NaN and everything below 0 give 0, as before.
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    if x >= 65535.0 {
        return 65535;
    }
    let t = x as u32;
    (t + u32::from(x - t as f32 >= 0.5)) as u16
}

/// Decodes to a unit vector.
#[inline]
pub fn decode(q: [u16; 2]) -> [f32; 3] {
    let px = f32::from(q[0]) / 65535.0 * 2.0 - 1.0;
    let py = f32::from(q[1]) / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - px.abs() - py.abs();
    let (mut x, mut y) = (px, py);
    if z < 0.0 {
        x = (1.0 - py.abs()) * sign_not_zero(px);
        y = (1.0 - px.abs()) * sign_not_zero(py);
    }
    let len = (x * x + y * y + z * z).sqrt();
    [x / len, y / len, z / len]
}

/// [`encode`] of `L` vectors `(x[i], y[i], z[i])` at once, bit for bit,
/// written without branches (selects instead) so that it compiles to SIMD:
/// every step is one IEEE operation in the order [`encode`] makes it, and
/// the fallback for a zero or non-finite L1 norm is the same `+Z`.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub fn encode_lanes<const L: usize>(x: &[f32; L], y: &[f32; L], z: &[f32; L]) -> [[u16; 2]; L] {
    let mut q = [[0u16; 2]; L];
    for i in 0..L {
        let l1 = x[i].abs() + y[i].abs() + z[i].abs();
        let finite = l1 > 0.0 && l1 < f32::INFINITY;
        let (nx, ny, nz, l1) = if finite {
            (x[i], y[i], z[i], l1)
        } else {
            (0.0, 0.0, 1.0, 1.0)
        };
        let (px, py) = (nx / l1, ny / l1);
        let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
        let (fx, fy) = ((1.0 - py.abs()) * sign(px), (1.0 - px.abs()) * sign(py));
        let (px, py) = if nz < 0.0 { (fx, fy) } else { (px, py) };
        q[i] = [quantise_lane(px), quantise_lane(py)];
    }
    q
}

/// [`quantise`] without branches: the scaled value clamped to
/// `[+0, 65535]` (NaN and everything below zero to 0), then rounded half
/// up, which for a non-negative value is half away from zero; `c -
/// trunc(c)` is exact (Sterbenz).
#[inline(always)]
fn quantise_lane(p: f32) -> u16 {
    let x = (p * 0.5 + 0.5) * 65535.0;
    let c = if x > 0.0 { x } else { 0.0 };
    let c = if c < 65535.0 { c } else { 65535.0 };
    let t = c as i32;
    (t + i32::from(c - t as f32 >= 0.5)) as u16
}

/// [`decode`] of `L` codes at once, bit for bit, without branches (see
/// [`encode_lanes`]): the unit vectors as `(x, y, z)` columns.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub fn decode_lanes<const L: usize>(q: &[[u16; 2]; L]) -> [[f32; L]; 3] {
    let mut out = [[0.0f32; L]; 3];
    for i in 0..L {
        let px = f32::from(q[i][0]) / 65535.0 * 2.0 - 1.0;
        let py = f32::from(q[i][1]) / 65535.0 * 2.0 - 1.0;
        let z = 1.0 - px.abs() - py.abs();
        let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
        let (fx, fy) = ((1.0 - py.abs()) * sign(px), (1.0 - px.abs()) * sign(py));
        let (x, y) = if z < 0.0 { (fx, fy) } else { (px, py) };
        let len = (x * x + y * y + z * z).sqrt();
        out[0][i] = x / len;
        out[1][i] = y / len;
        out[2][i] = z / len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Round trip over a Fibonacci sphere: the angle between a direction and
    /// its decoded code stays below the bound of the module comment.
    #[test]
    fn round_trip_error_below_bound() {
        let n = 20_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut worst = 0f64;
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            let v = [(r * t.cos()) as f32, (r * t.sin()) as f32, z as f32];
            let d = decode(encode(v));
            // atan2(|v x d|, v . d): acos of a dot product near 1 would
            // turn f32 rounding of the inputs into 5e-4 rad of noise.
            let (a, b) = (v.map(f64::from), d.map(f64::from));
            let cross = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            let sin = cross.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cos: f64 = (0..3).map(|k| a[k] * b[k]).sum();
            worst = worst.max(sin.atan2(cos));
        }
        assert!(worst < 1e-4, "worst angular error {worst} rad");
    }

    #[test]
    fn poles_and_zero() {
        for v in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ] {
            let d = decode(encode(v));
            for k in 0..3 {
                assert!((d[k] - v[k]).abs() < 1e-4, "{v:?} -> {d:?}");
            }
        }
        assert_eq!(encode([0.0; 3]), encode([0.0, 0.0, 1.0]));
    }

    /// The quantiser is the format's `round((p / 2 + 1/2) 65535)`, half away
    /// from zero, clamped: checked against `f32::round` on every input that
    /// lands exactly on or next to a half (where a shortcut such as
    /// `floor(x + 0.5)` rounds wrongly), on a dense sweep, and outside the
    /// range.
    #[test]
    fn quantise_rounds_as_the_format_says() {
        let reference = |p: f32| ((p * 0.5 + 0.5) * 65535.0).round().clamp(0.0, 65535.0) as u16;
        let mut inputs = vec![
            -2.0,
            -1.0,
            1.0,
            2.0,
            0.0,
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
        ];
        for q in 0..=65535u32 {
            // The p whose scaled value is q + 1/2, and its neighbours.
            let p = ((q as f32 + 0.5) / 65535.0 - 0.5) * 2.0;
            inputs.extend([p, p.next_up(), p.next_down()]);
        }
        inputs.extend((0..200_000).map(|i| i as f32 / 100_000.0 - 1.0));
        for p in inputs {
            assert_eq!(quantise(p), reference(p), "p = {p:e}");
        }
    }

    /// The lane forms give the scalar forms' bits, on special values and
    /// on a dense sweep of directions and codes.
    #[test]
    fn lanes_are_the_scalar_forms() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -1e-30,
            1e30,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            -0.6,
        ];
        let mut vs: Vec<[f32; 3]> = Vec::new();
        for &a in &special {
            for &b in &special {
                for &c in &special {
                    vs.push([a, b, c]);
                }
            }
        }
        let mut seed = 7u64;
        for _ in 0..100_000 {
            let mut r = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            };
            vs.push([r(), r(), r()]);
        }
        for block in vs.chunks_exact(8) {
            let col = |k: usize| std::array::from_fn::<f32, 8, _>(|i| block[i][k]);
            let q = encode_lanes(&col(0), &col(1), &col(2));
            for (v, q) in block.iter().zip(&q) {
                assert_eq!(*q, encode(*v), "{v:?}");
            }
            let d = decode_lanes(&q);
            for (i, &q) in q.iter().enumerate() {
                let want = decode(q);
                let got = [d[0][i], d[1][i], d[2][i]];
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{q:?}");
            }
        }
        let corners = [0u16, 1, 32767, 32768, 65534, 65535];
        for &a in &corners {
            let q: [[u16; 2]; 6] = std::array::from_fn(|i| [a, corners[i]]);
            let d = decode_lanes(&q);
            for (i, &q) in q.iter().enumerate() {
                let got = [d[0][i], d[1][i], d[2][i]];
                assert_eq!(got.map(f32::to_bits), decode(q).map(f32::to_bits));
            }
        }
    }
}
