//! Colour science for the appearance comparison: linear RGB -> sRGB ->
//! CIE XYZ (D65) -> CIE L*a*b*, the 1976 colour difference, and the
//! false-colour map of the difference image.
//!
//! Input: linear-RGB radiances (the shading's output, any non-negative
//! value); output: display sRGB bytes, Lab triples, ΔE values, heat-map
//! bytes. Pure functions, no allocation, any thread.
//!
//! The difference is measured on what a viewer sees: the radiance is
//! clamped to the display range `[0, 1]` and encoded with the sRGB transfer
//! function (IEC 61966-2-1), and that sRGB colour is converted to Lab
//! (CIE 15:2004, section 8.2.1) with the sRGB primaries and the D65 white
//! point. ΔE 1976 is the Euclidean distance in Lab; 1 is about the smallest
//! difference a trained observer can see side by side, 2 is the acceptance
//! bound of the normal-map issue.

/// D65 white in XYZ with Y = 1 (IEC 61966-2-1 values: x = 0.3127,
/// y = 0.3290, rounded as the sRGB standard's matrix is).
pub const D65_WHITE: [f64; 3] = [0.950_47, 1.0, 1.088_83];

/// Linear sRGB -> XYZ (IEC 61966-2-1, D65), rows X, Y, Z.
const RGB_TO_XYZ: [[f64; 3]; 3] = [
    [0.412_456_4, 0.357_576_1, 0.180_437_5],
    [0.212_672_9, 0.715_152_2, 0.072_175_0],
    [0.019_333_9, 0.119_192_0, 0.950_304_1],
];

/// The sRGB transfer function (IEC 61966-2-1): linear `[0, 1]` ->
/// encoded `[0, 1]`; the input is clamped to the display range first.
pub fn srgb_encode(linear: f64) -> f64 {
    let c = if linear.is_finite() {
        linear.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The inverse of [`srgb_encode`]: encoded `[0, 1]` -> linear.
pub fn srgb_decode(encoded: f64) -> f64 {
    let c = if encoded.is_finite() {
        encoded.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear RGB radiance -> the 8-bit sRGB a display shows.
pub fn linear_to_srgb8(rgb: [f32; 3]) -> [u8; 3] {
    rgb.map(|c| (srgb_encode(f64::from(c)) * 255.0).round() as u8)
}

/// Encoded sRGB in `[0, 1]` -> CIE L*a*b* (D65).
pub fn srgb_to_lab(srgb: [f64; 3]) -> [f64; 3] {
    let lin = srgb.map(srgb_decode);
    let xyz = RGB_TO_XYZ.map(|row| row[0] * lin[0] + row[1] * lin[1] + row[2] * lin[2]);
    xyz_to_lab(xyz)
}

/// CIE XYZ (Y = 1 for the white) -> CIE L*a*b* relative to [`D65_WHITE`]
/// (CIE 15:2004, eq. 8.1-8.5, with the exact constants
/// `epsilon = (6/29)^3`, `kappa = (29/3)^3`).
pub fn xyz_to_lab(xyz: [f64; 3]) -> [f64; 3] {
    const DELTA: f64 = 6.0 / 29.0;
    let f = |t: f64| {
        if t > DELTA * DELTA * DELTA {
            t.cbrt()
        } else {
            t / (3.0 * DELTA * DELTA) + 4.0 / 29.0
        }
    };
    let fx = f(xyz[0] / D65_WHITE[0]);
    let fy = f(xyz[1] / D65_WHITE[1]);
    let fz = f(xyz[2] / D65_WHITE[2]);
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// Linear RGB radiance -> Lab of its displayed (clamped, sRGB-encoded)
/// colour.
pub fn linear_to_lab(rgb: [f32; 3]) -> [f64; 3] {
    srgb_to_lab(rgb.map(|c| srgb_encode(f64::from(c))))
}

/// CIE 1976 colour difference: the Euclidean distance in Lab.
pub fn delta_e76(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Stops of the heat map (viridis at 0, 1/4, 1/2, 3/4, 1; van der Walt and
/// Smith's perceptually uniform map, monotone in lightness so the image
/// reads in grey too).
const HEAT_STOPS: [[f32; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
];

/// The heat-map colour of `value` on the scale `[0, full_scale]`; values
/// above the scale (and NaN) show the top colour.
pub fn heat(value: f32, full_scale: f32) -> [u8; 3] {
    let t = if value.is_nan() || full_scale <= 0.0 {
        1.0
    } else {
        (value / full_scale).clamp(0.0, 1.0)
    };
    let x = t * (HEAT_STOPS.len() - 1) as f32;
    let i = (x.floor() as usize).min(HEAT_STOPS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (HEAT_STOPS[i], HEAT_STOPS[i + 1]);
    [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * f).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference Lab values of the sRGB primaries and white, as tabulated
    /// from the IEC 61966-2-1 matrix and D65 (e.g. Lindbloom's calculator):
    /// white (100, 0, 0), red (53.2408, 80.0925, 67.2032), green (87.7347,
    /// -86.1827, 83.1793), blue (32.2970, 79.1875, -107.8602), grey 128
    /// (53.5850, 0, 0). Tolerance 0.01: the published tables differ from
    /// one another by that much through the rounding of the white point.
    #[test]
    fn lab_of_known_srgb_colours() {
        let cases: [([f64; 3], [f64; 3]); 5] = [
            ([1.0, 1.0, 1.0], [100.0, 0.0, 0.0]),
            ([1.0, 0.0, 0.0], [53.2408, 80.0925, 67.2032]),
            ([0.0, 1.0, 0.0], [87.7347, -86.1827, 83.1793]),
            ([0.0, 0.0, 1.0], [32.2970, 79.1875, -107.8602]),
            ([128.0 / 255.0; 3], [53.5850, 0.0, 0.0]),
        ];
        for (srgb, want) in cases {
            let lab = srgb_to_lab(srgb);
            for k in 0..3 {
                assert!(
                    (lab[k] - want[k]).abs() <= 0.01,
                    "{srgb:?}: got {lab:?}, want {want:?}"
                );
            }
        }
        assert_eq!(srgb_to_lab([0.0; 3]), [0.0, 0.0, 0.0]);
    }

    /// The transfer function and its inverse agree to f64 rounding, and
    /// the two pieces meet at the break points (continuity to 1e-7, the
    /// standard's rounding of 0.0031308).
    #[test]
    fn srgb_transfer_round_trips_and_is_continuous() {
        for i in 0..=1000 {
            let x = f64::from(i) / 1000.0;
            assert!((srgb_decode(srgb_encode(x)) - x).abs() < 1e-12);
        }
        let lo = 12.92 * 0.003_130_8;
        let hi = 1.055 * 0.003_130_8f64.powf(1.0 / 2.4) - 0.055;
        assert!((lo - hi).abs() < 1e-7);
        assert!((srgb_encode(2.0) - 1.0).abs() < 1e-15, "clamped to white");
        assert_eq!(srgb_encode(f64::NAN), 0.0);
    }

    /// Lightness alone: two greys differ by exactly their L* difference.
    #[test]
    fn delta_e_of_greys_is_the_lightness_difference() {
        let a = srgb_to_lab([0.5; 3]);
        let b = srgb_to_lab([0.6; 3]);
        assert!((delta_e76(a, b) - (b[0] - a[0]).abs()).abs() < 1e-9);
    }

    #[test]
    fn heat_map_ends_and_saturates() {
        assert_eq!(heat(0.0, 10.0), [68, 1, 84]);
        assert_eq!(heat(10.0, 10.0), [253, 231, 37]);
        assert_eq!(heat(50.0, 10.0), [253, 231, 37]);
        assert_eq!(heat(f32::NAN, 10.0), [253, 231, 37]);
        assert_eq!(heat(5.0, 10.0), [33, 145, 140]);
    }
}
