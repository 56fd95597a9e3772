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
}
