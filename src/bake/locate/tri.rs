//! A triangle's query record ([`Tri`]): its plane, the dual basis that
//! gives tile coordinates, the edges and altitudes for the exact distance
//! and its lower bound, and the tile square grown by the seam margins.
//! 120 bytes a triangle, built once with the locator.

use glam::Vec3;

/// One triangle, ready for point queries.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tri {
    pub(super) v0: Vec3,
    /// Unit geometric normal (`(p1 - p0) x (p2 - p0)`, normalised).
    pub(super) n: Vec3,
    /// Dual basis of the edges in the plane: `u = a1 . (q - v0)`,
    /// `v = a2 . (q - v0)` for `q` in the plane.
    pub(super) a1: Vec3,
    pub(super) a2: Vec3,
    pub(super) e1: Vec3,
    pub(super) e2: Vec3,
    /// `e2 - e1`, the edge `v1 v2`.
    pub(super) e12: Vec3,
    /// `1 / |e|^2` of the edges `v1 v2`, `v0 v2`, `v0 v1` (0 for an edge
    /// of zero length), for the exact distance.
    pub(super) inv: [f32; 3],
    /// Altitudes of the vertices over their opposite edges, negated: a
    /// barycentric weight `-w` (outside that edge) puts the point `w h`
    /// from the edge's line, a lower bound of its distance to the
    /// triangle in the plane.
    pub(super) neg_alt: [f32; 3],
    /// The tile square grown by the seam margins ([`Tri::square`]): a
    /// point reaches the tile when `u, v >= square[0]`, `u, v <= square[1]`
    /// and `u + v <= square[2]`.
    pub(super) square: [f32; 3],
}

impl Tri {
    /// `r`: the tile's resolution, for the seam margins.
    pub(super) fn new(p0: Vec3, p1: Vec3, p2: Vec3, r: f32) -> Tri {
        let e1 = p1 - p0;
        let e2 = p2 - p0;
        let c = e1.cross(e2);
        let len = c.length();
        let (e11, e12, e22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let den = e11 * e22 - e12 * e12;
        // Zero-area (or sub-f32) triangles get a zero normal: the grid
        // skips them, and their tiles fall back to vertex normals.
        if !(len > 0.0 && den > f32::MIN_POSITIVE && len.is_finite()) {
            return Tri {
                v0: p0,
                n: Vec3::ZERO,
                a1: Vec3::ZERO,
                a2: Vec3::ZERO,
                e1,
                e2,
                e12: e2 - e1,
                inv: [0.0; 3],
                neg_alt: [0.0; 3],
                square: Tri::square(r),
            };
        }
        // Twice the area over each edge's length.
        let alt = [
            len / (e2 - e1).length(),
            len / e2.length(),
            len / e1.length(),
        ];
        Tri {
            v0: p0,
            n: c / len,
            a1: (e1 * e22 - e2 * e12) / den,
            a2: (e2 * e11 - e1 * e12) / den,
            e1,
            e2,
            e12: e2 - e1,
            inv: [e2 - e1, e2, e1].map(|e| {
                let ee = e.length_squared();
                if ee > 0.0 {
                    1.0 / ee
                } else {
                    0.0
                }
            }),
            neg_alt: alt.map(|a| -a),
            square: Tri::square(r),
        }
    }

    /// The region of tile coordinates from which a splat reaches a texel
    /// of an `r x r` tile that matters: `[lo, hi, diagonal]` for `lo <= u,
    /// v <= hi` and `u + v <= diagonal`.
    ///
    /// A splat weighs the texel centres within one texel of it on each
    /// axis ([`crate::bake::tiles`]), and the outermost centres lie half a texel
    /// inside the square's sides: from farther than half a texel outside a
    /// side, every weight falls outside the tile and is dropped. So the
    /// sides grow by half a texel (and 1/64 of one, so that rounding at
    /// that limit can only keep a point, never lose a weight). Across the
    /// diagonal the padding half is in the tile: the renderer's bilinear
    /// lookups inside the triangle read the texels `(i, j)` with `i + j <=
    /// r`, which splats reach from `u + v < 1 + 3 / r`. (Until 2026-12-13
    /// the sides grew by 1.5 texels too: 36% of the seam splats of the
    /// 20M-point statue then fell wholly outside their tile.)
    fn square(r: f32) -> [f32; 3] {
        let side = (0.5 + 1.0 / 64.0) / r;
        [-side, 1.0 + side, 1.0 + 2.0 * (1.5 / r)]
    }

    #[inline(always)]
    pub(super) fn dist2(&self, p: Vec3) -> f32 {
        let (q, _) = crate::geom::triangle::closest_on_triangle(
            p.into(),
            &[self.v0.into(), self.e1.into(), self.e2.into()],
        );
        (Vec3::from(q) - p).length_squared()
    }
}
