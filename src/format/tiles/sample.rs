//! Reading a baked normal back: tile-space lookup with bilinear filtering,
//! exactly as a renderer samples a tile.
//!
//! Input: an asset's [`format::Mesh`] and the [`TilePage`]s its tile
//! addresses name; a triangle and barycentric coordinates. Output: the unit
//! object-space normal there. Memory: the pages the caller loaded (`4 R^2`
//! bytes per tile) plus one index entry per page. No threads; a
//! [`TileSampler`] is `Sync` and can be shared by many.
//!
//! Tile space (format spec, section 7.3): triangle `(p0, p1, p2)` covers the
//! half `u + v <= 1` of its tile, with `(u, v)` its barycentric weights of
//! `p1` and `p2`; texel `(s, t)` has its centre at `((s + 0.5) / R,
//! (t + 0.5) / R)`. Bilinear filtering clamps the sample position to the
//! texel centres (`[0.5 / R, 1 - 0.5 / R]`), which is what an atlas with a
//! one-texel clamp-to-edge gutter gives on the GPU: no sample reads another
//! tile's texels. The blended vector is renormalised (filtering of unit
//! vectors is not unit).

use crate::format::{self, oct, TileAddress, TilePage};

/// Looks up baked normals of one asset.
#[derive(Debug, Clone)]
pub struct TileSampler<'a> {
    mesh: &'a format::Mesh,
    /// The pages sorted by id, one per id (the last given wins): a binary
    /// search is several times cheaper than hashing the id, and the bake's
    /// seam measure looks up millions of samples.
    pages: Vec<(u32, &'a TilePage)>,
}

impl<'a> TileSampler<'a> {
    /// A sampler over `mesh` and whichever of its `pages` are loaded;
    /// triangles whose page is missing fall back to the vertex normals.
    pub fn new(mesh: &'a format::Mesh, pages: &'a [TilePage]) -> Self {
        // Reversed, then a stable sort: of several pages with one id the
        // last given comes first, and `dedup` keeps it.
        let mut pages: Vec<(u32, &TilePage)> = pages.iter().rev().map(|p| (p.page, p)).collect();
        pages.sort_by_key(|p| p.0);
        pages.dedup_by_key(|p| p.0);
        TileSampler { mesh, pages }
    }

    /// The loaded page with id `page`.
    fn page(&self, page: u32) -> Option<&'a TilePage> {
        let i = self.pages.binary_search_by_key(&page, |p| p.0).ok()?;
        self.pages.get(i).map(|p| p.1)
    }

    /// The baked normal of triangle `tri` at barycentric weights `(u, v)`
    /// of its second and third vertices (clamped into the triangle's
    /// tile). `None` when the triangle does not exist. A triangle without a
    /// tile (or whose page is not loaded) gives its interpolated vertex
    /// normal.
    pub fn normal(&self, tri: usize, u: f32, v: f32) -> Option<[f32; 3]> {
        let address = *self.mesh.tiles.get(tri)?;
        if let Some(n) = self.tile_normal(address, u, v) {
            return Some(n);
        }
        self.vertex_normal(tri, u, v)
    }

    /// The resolution of triangle `tri`'s tile, when it has a loaded one.
    pub fn resolution(&self, tri: usize) -> Option<u16> {
        let a = self.mesh.tiles.get(tri)?;
        self.page(a.page).map(|p| p.resolution)
    }

    /// The interpolated vertex normal of `tri` at `(u, v)`.
    pub fn vertex_normal(&self, tri: usize, u: f32, v: f32) -> Option<[f32; 3]> {
        let t = self.mesh.triangles.get(tri)?;
        let w = [1.0 - u - v, u, v];
        let mut n = [0.0f32; 3];
        for (k, &i) in t.iter().enumerate() {
            let vn = self.mesh.normals.get(i as usize)?;
            for a in 0..3 {
                n[a] += w[k] * vn[a];
            }
        }
        Some(normalize_or(n, [0.0, 0.0, 1.0]))
    }

    /// Bilinear lookup in a tile; `None` when the address is
    /// [`TileAddress::NONE`] or its page or slot is not there.
    pub fn tile_normal(&self, address: TileAddress, u: f32, v: f32) -> Option<[f32; 3]> {
        if address == TileAddress::NONE {
            return None;
        }
        let page = self.page(address.page)?;
        let tile = page.tile(address.slot as usize)?;
        Some(bilinear(tile, usize::from(page.resolution), u, v))
    }
}

/// Bilinear filtering of an `r x r` OCT16 tile at tile coordinates `(u, v)`,
/// clamped to the texel centres; the result is renormalised.
pub fn bilinear(tile: &[[u16; 2]], r: usize, u: f32, v: f32) -> [f32; 3] {
    bilinear_with(r, u, v, |s, t| {
        tile.get(t * r + s)
            .map(|&q| oct::decode(q))
            .unwrap_or([0.0, 0.0, 1.0])
    })
}

/// Bilinear filtering of the normals `at(s, t)` of an `r x r` tile at
/// `(u, v)`, clamped to the texel centres, renormalised.
#[inline]
pub fn bilinear_with(r: usize, u: f32, v: f32, at: impl Fn(usize, usize) -> [f32; 3]) -> [f32; 3] {
    let (s0, s1, fs) = taps(u, r);
    let (t0, t1, ft) = taps(v, r);
    let (a, b, c, d) = (at(s0, t0), at(s1, t0), at(s0, t1), at(s1, t1));
    let mut n = [0.0f32; 3];
    for k in 0..3 {
        let bottom = a[k] + (b[k] - a[k]) * fs;
        let top = c[k] + (d[k] - c[k]) * fs;
        n[k] = bottom + (top - bottom) * ft;
    }
    normalize_or(n, a)
}

/// The two texel indices along one axis and the weight of the second, for
/// tile coordinate `x`, with the position clamped to the texel centres.
#[inline]
pub fn taps(x: f32, r: usize) -> (usize, usize, f32) {
    let last = r.saturating_sub(1) as f32;
    let p = (x * r as f32 - 0.5).clamp(0.0, last);
    let p = if p.is_finite() { p } else { 0.0 };
    // `p` is in `[0, r - 1]` and never -0 (the clamp's lower bound is +0,
    // and `x r - 0.5` is -0 for no `x`): truncation is its floor, without
    // the libm call `floor` is on the x86-64 baseline.
    let i0 = p as u32 as f32;
    let i1 = (i0 + 1.0).min(last);
    (i0 as usize, i1 as usize, p - i0)
}

/// `n / |n|`, or `fallback` when `n` is zero or not finite.
#[inline]
pub fn normalize_or(n: [f32; 3], fallback: [f32; 3]) -> [f32; 3] {
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 1e-20 && l.is_finite() {
        n.map(|x| x / l)
    } else {
        fallback
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page(r: u16, normals: &[[f32; 3]]) -> TilePage {
        TilePage {
            page: 7,
            resolution: r,
            texels: normals.iter().map(|&n| oct::encode(n)).collect(),
        }
    }

    /// At a texel centre the lookup returns that texel; halfway between two
    /// centres it returns their normalised mean; outside the centres it
    /// clamps to the edge texel.
    #[test]
    fn bilinear_hits_centres_and_clamps() {
        let x = [1.0, 0.0, 0.0];
        let z = [0.0, 0.0, 1.0];
        let p = page(2, &[x, z, x, z]);
        let tile = p.tile(0).unwrap();
        let at = |u: f32, v: f32| bilinear(tile, 2, u, v);
        let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-4);
        assert!(close(at(0.25, 0.25), x));
        assert!(close(at(0.75, 0.75), z));
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(at(0.5, 0.3), [h, 0.0, h]));
        assert!(close(at(0.0, 0.0), x), "clamped to the first centre");
        assert!(close(at(1.0, 1.0), z), "clamped to the last centre");
        assert!(close(at(f32::NAN, 0.25), x), "NaN clamps to texel 0");
    }

    /// A triangle without a tile gives its interpolated vertex normals; an
    /// address whose page is not loaded does the same.
    #[test]
    fn missing_tiles_fall_back_to_vertex_normals() {
        let mesh = format::Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            normals: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            colours: None,
            triangles: vec![[0, 1, 2], [0, 1, 2]],
            tiles: vec![TileAddress::NONE, TileAddress { page: 3, slot: 0 }],
        };
        let s = TileSampler::new(&mesh, &[]);
        for tri in 0..2 {
            let n = s.normal(tri, 0.5, 0.0).unwrap();
            let h = std::f32::consts::FRAC_1_SQRT_2;
            assert!((n[0] - h).abs() < 1e-6 && (n[2] - h).abs() < 1e-6);
        }
        assert!(s.normal(2, 0.0, 0.0).is_none());
    }
}
