//! Encoding: [`Tiles::encode_page`] turns the filled accumulators of a
//! page's triangles into OCT16 texels as the format stores them, eight
//! texels a block so that the normalisation and the encoding vectorise
//! (the same bits as the scalar path). Memory: the page's texels, 4 bytes
//! each, written in place; one rayon task per tile.

use crate::format::oct;
use crate::format::tiles::sample::normalize_or;

use super::Tiles;

impl Tiles {
    /// The OCT16 texels of one page's tiles (after [`Tiles::fill`]), in
    /// slot order.
    pub fn encode_page(&self, triangles: &[u32]) -> Vec<[u16; 2]> {
        use rayon::prelude::*;
        let layout = &self.layout;
        let tile = |t: u32| -> &[[f32; 4]] {
            let (Some(&r), Some(&start)) =
                (layout.res.get(t as usize), layout.offset.get(t as usize))
            else {
                return &[];
            };
            let (r, start) = (usize::from(r), start as usize);
            self.acc.get(start..start + r * r).unwrap_or(&[])
        };
        // Written in place, tile by tile: no per-tile vectors to concatenate.
        let total = triangles.iter().map(|&t| tile(t).len()).sum();
        let mut texels = vec![[0u16; 2]; total];
        let mut parts = Vec::with_capacity(triangles.len());
        let mut rest: &mut [[u16; 2]] = &mut texels;
        for &t in triangles {
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(tile(t).len());
            parts.push((t, part));
            rest = tail;
        }
        parts
            .into_par_iter()
            .for_each(|(t, out)| encode_texels(tile(t), out));
        texels
    }
}

/// `oct::encode(normalize_or(a, +Z))` of each texel `a` of `src` into
/// `dst`, bit for bit, in blocks of [`LANES`] written without branches
/// (selects instead), which the compiler turns into SIMD: every step is
/// one IEEE operation (multiply, add, divide, square root, compare), so
/// the lanes compute exactly what the scalar code does.
pub(super) fn encode_texels(src: &[[f32; 4]], dst: &mut [[u16; 2]]) {
    let mut s = src.chunks_exact(LANES);
    let mut d = dst.chunks_exact_mut(LANES);
    for (s, d) in (&mut s).zip(&mut d) {
        encode_block(s, d);
    }
    for (a, q) in s.remainder().iter().zip(d.into_remainder()) {
        *q = oct::encode(normalize_or([a[0], a[1], a[2]], [0.0, 0.0, 1.0]));
    }
}

/// Texels per block of [`encode_texels`].
const LANES: usize = 8;

/// One block of [`encode_texels`] (`LANES` texels each side).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn encode_block(src: &[[f32; 4]], dst: &mut [[u16; 2]]) {
    let (mut x, mut y, mut z) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for (i, a) in src.iter().take(LANES).enumerate() {
        (x[i], y[i], z[i]) = (a[0], a[1], a[2]);
    }
    for i in 0..LANES {
        // `normalize_or`: `l.is_finite()` is `l < inf` once `l > 1e-20`.
        let l = (x[i] * x[i] + y[i] * y[i] + z[i] * z[i]).sqrt();
        let unit = l > 1e-20 && l < f32::INFINITY;
        (x[i], y[i], z[i]) = if unit {
            (x[i] / l, y[i] / l, z[i] / l)
        } else {
            (0.0, 0.0, 1.0)
        };
    }
    for (d, q) in dst.iter_mut().zip(oct::encode_lanes(&x, &y, &z)) {
        *d = q;
    }
}
