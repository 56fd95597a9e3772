//! A z-buffered triangle rasteriser: the low-resolution mesh -> which
//! triangle, at which barycentric coordinates, is nearest at every pixel
//! centre; then the shading normal there, from a caller's function.
//!
//! Input: a [`Mesh`] (positions in the asset's local frame, triangles) and
//! a [`Camera`]. Output: a [`Fragments`] buffer (`20 x width x height`
//! bytes) and from it a [`NormalImage`]. Memory: those buffers and one
//! clipped polygon (on the stack) at a time. Threads: rasterisation runs on
//! the calling thread; the normal lookup runs on the rayon pool.
//!
//! How it works (after Pineda, "A Parallel Algorithm for Polygon
//! Rasterization", SIGGRAPH 1988, and Giesen, "Triangle rasterization in
//! practice", 2013):
//!
//! 1. Each triangle goes to clip space `(x, y, z, w)` through the camera's
//!    [`Camera::view_projection`], the matrix a GPU renderer is given, and
//!    is clipped against the near and far planes (`0 <= z <= w`) and a
//!    guard band one image wide around the image (`|x|, |y| <= 3 w`), so
//!    that every projected coordinate is bounded (|x| < 3 x 16384 pixels)
//!    and the integer arithmetic below cannot overflow. The clipped polygon
//!    carries the barycentric coordinates of the original triangle at each
//!    vertex.
//! 2. The viewport transform (see [`super::camera`]) takes each vertex to
//!    pixels, which snap to 1/256 pixel; the three edge functions are evaluated
//!    exactly in `i64` at pixel centres and stepped incrementally. A pixel
//!    is inside when all three are non-negative, a zero counting only on a
//!    top or left edge (the top-left fill rule, as Direct3D and Vulkan
//!    specify it), so two triangles sharing an edge never both cover a
//!    pixel centre on it and never both miss it. Triangles of either
//!    winding are drawn (nothing is culled).
//! 3. Screen-space barycentrics are made perspective-correct by dividing by
//!    each vertex's `w`, its view depth (attributes `a / w` and `1 / w` are
//!    affine in screen space); the depth test keeps the smallest view
//!    depth, the first triangle winning a tie.

use rayon::prelude::*;

use glam::Vec4;

use super::camera::{unit, Camera};
use super::shade::NormalImage;
use crate::error::{Error, Result};
use crate::format::Mesh;

/// Sub-pixel precision of snapped vertices: 8 bits, as GPUs use.
const SUBPIXEL: f64 = 256.0;

/// Clipping planes as `(a, b, c, d) . (x, y, z, w) >= 0` in clip space:
/// near, the guard band one image size beyond each side, far.
const PLANES: [[f32; 4]; 6] = [
    [0.0, 0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0, 3.0],
    [-1.0, 0.0, 0.0, 3.0],
    [0.0, 1.0, 0.0, 3.0],
    [0.0, -1.0, 0.0, 3.0],
    [0.0, 0.0, -1.0, 1.0],
];

/// A clipped polygon has at most 3 + one vertex per clipping plane.
const MAX_POLY: usize = 3 + PLANES.len();

/// What covers one pixel centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fragment {
    /// Index of the triangle in the mesh.
    pub tri: u32,
    /// Barycentric weights of the triangle's second and third vertices.
    pub u: f32,
    pub v: f32,
    /// View depth (distance along the viewing axis).
    pub depth: f32,
}

/// The nearest fragment at every pixel, row major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragments {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Option<Fragment>>,
}

impl Fragments {
    /// The normal image: `normal(tri, u, v)` at every covered pixel (the
    /// callback's result is renormalised; a zero vector is kept as is).
    pub fn normals<F>(&self, normal: F) -> NormalImage
    where
        F: Fn(usize, f32, f32) -> [f32; 3] + Sync,
    {
        let pixels = self
            .pixels
            .par_iter()
            .map(|f| {
                f.map(|f| {
                    let n = normal(f.tri as usize, f.u, f.v);
                    unit(n.into()).map_or(n, |n| n.to_array())
                })
            })
            .collect();
        NormalImage {
            width: self.width,
            height: self.height,
            pixels,
        }
    }

    pub fn covered(&self) -> usize {
        self.pixels.iter().filter(|p| p.is_some()).count()
    }
}

/// Rasterises `mesh` with a depth test: the nearest fragment per pixel.
pub fn rasterize(mesh: &Mesh, camera: &Camera) -> Result<Fragments> {
    let (w, h) = (camera.width(), camera.height());
    let mut pixels: Vec<Option<Fragment>> = vec![None; w as usize * h as usize];
    for_each_fragment(mesh, camera, |x, y, f| {
        let i = y as usize * w as usize + x as usize;
        if let Some(slot) = pixels.get_mut(i) {
            match slot {
                Some(old) if old.depth <= f.depth => {}
                _ => *slot = Some(f),
            }
        }
    })?;
    Ok(Fragments {
        width: w,
        height: h,
        pixels,
    })
}

/// Renders the normal image of `mesh`: [`rasterize`], then `normal(tri, u,
/// v)` at every covered pixel. For an asset,
/// `|t, u, v| sampler.normal(t, u, v).unwrap_or_default()` with a
/// [`crate::format::tiles::sample::TileSampler`] gives the baked normals.
pub fn render_mesh<F>(mesh: &Mesh, camera: &Camera, normal: F) -> Result<NormalImage>
where
    F: Fn(usize, f32, f32) -> [f32; 3] + Sync,
{
    Ok(rasterize(mesh, camera)?.normals(normal))
}

/// A vertex of a clipped polygon: clip coordinates and the original
/// triangle's barycentric `(u, v)`.
#[derive(Debug, Clone, Copy)]
struct ClipVertex {
    clip: Vec4,
    uv: [f32; 2],
}

/// Calls `emit(x, y, fragment)` for every pixel centre every triangle
/// covers, without a depth test, in triangle order. A triangle naming a
/// vertex the mesh does not have is an error (nothing is emitted for it).
pub fn for_each_fragment<E>(mesh: &Mesh, camera: &Camera, mut emit: E) -> Result<()>
where
    E: FnMut(u32, u32, Fragment),
{
    let n_vertices = mesh.positions.len();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let mut corners = [[0.0f32; 3]; 3];
        for (k, &i) in tri.iter().enumerate() {
            corners[k] = *mesh.positions.get(i as usize).ok_or_else(|| {
                Error::Invalid(format!(
                    "mesh triangle {t} names vertex {i}, but the mesh has {n_vertices} vertices"
                ))
            })?;
        }
        let mut poly = [ClipVertex {
            clip: Vec4::ZERO,
            uv: [0.0; 2],
        }; MAX_POLY];
        let uvs = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        for k in 0..3 {
            poly[k] = ClipVertex {
                clip: camera.to_clip(corners[k]),
                uv: uvs[k],
            };
        }
        let mut n = 3;
        for plane in &PLANES {
            n = clip_polygon(&mut poly, n, plane);
            if n < 3 {
                break;
            }
        }
        for k in 1..n.saturating_sub(1) {
            raster_triangle(
                [poly[0], poly[k], poly[k + 1]],
                t as u32,
                camera.width(),
                camera.height(),
                &mut emit,
            );
        }
    }
    Ok(())
}

/// Sutherland-Hodgman clipping of the first `n` vertices of `poly` against
/// one plane, in place; returns the new vertex count. Every vertex of the
/// input, and of the result, is a convex combination of the triangle's
/// corners, so interpolating `(x, y, z, w)` and `(u, v)` linearly is exact.
fn clip_polygon(poly: &mut [ClipVertex; MAX_POLY], n: usize, plane: &[f32; 4]) -> usize {
    let plane = Vec4::from(*plane);
    let dist = |v: &ClipVertex| plane.dot(v.clip);
    if poly[..n].iter().all(|v| dist(v) >= 0.0) {
        return n;
    }
    let input = *poly;
    let mut m = 0;
    for i in 0..n {
        let a = input[i];
        let b = input[(i + 1) % n];
        let (da, db) = (dist(&a), dist(&b));
        if da >= 0.0 && m < MAX_POLY {
            poly[m] = a;
            m += 1;
        }
        if (da >= 0.0) != (db >= 0.0) && m < MAX_POLY {
            let s = da / (da - db);
            let lerp = |x: f32, y: f32| x + (y - x) * s;
            poly[m] = ClipVertex {
                clip: a.clip + (b.clip - a.clip) * s,
                uv: [0, 1].map(|k| lerp(a.uv[k], b.uv[k])),
            };
            m += 1;
        }
    }
    m
}

/// Rasterises one clipped triangle (all `w >= near > 0`).
fn raster_triangle<E>(v: [ClipVertex; 3], tri: u32, width: u32, height: u32, emit: &mut E)
where
    E: FnMut(u32, u32, Fragment),
{
    // The viewport transform, in sub-pixel units: `(x / w + 1) width / 2`
    // across, `(1 - y / w) height / 2` down.
    let (sx, sy) = (0.5 * f64::from(width), 0.5 * f64::from(height));
    let snap = |ndc: f64, scale: f64| (ndc * scale * SUBPIXEL).round() as i64;
    let mut p = v.map(|c| {
        let w = f64::from(c.clip.w);
        [
            snap(f64::from(c.clip.x) / w + 1.0, sx),
            snap(1.0 - f64::from(c.clip.y) / w, sy),
        ]
    });
    let mut v = v;
    let edge = |a: [i64; 2], b: [i64; 2], q: [i64; 2]| {
        (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
    };
    let mut area = edge(p[0], p[1], p[2]);
    if area == 0 {
        return;
    }
    if area < 0 {
        p.swap(1, 2);
        v.swap(1, 2);
        area = -area;
    }
    // Pixel centres are at 256 i + 128 in sub-pixel units.
    let half = (SUBPIXEL / 2.0) as i64;
    let step = SUBPIXEL as i64;
    let lo = |a: i64| (a - half + step - 1).div_euclid(step);
    let hi = |a: i64| (a - half).div_euclid(step);
    let x0 = lo(p[0][0].min(p[1][0]).min(p[2][0])).max(0);
    let x1 = hi(p[0][0].max(p[1][0]).max(p[2][0])).min(i64::from(width) - 1);
    let y0 = lo(p[0][1].min(p[1][1]).min(p[2][1])).max(0);
    let y1 = hi(p[0][1].max(p[1][1]).max(p[2][1])).min(i64::from(height) - 1);
    if x0 > x1 || y0 > y1 {
        return;
    }
    // Edge k is opposite vertex k; its function is that vertex's weight.
    let edges = [(p[1], p[2]), (p[2], p[0]), (p[0], p[1])];
    // Top-left rule with y down and positive area: the interior lies on
    // the positive side; a "left" edge runs upwards (dy < 0), a "top" edge
    // is horizontal running right (dy = 0, dx > 0). Other edges do not own
    // their points: `-1` turns `>= 0` into `> 0` in integers.
    let bias = edges.map(|(a, b)| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        if dy < 0 || (dy == 0 && dx > 0) {
            0
        } else {
            -1
        }
    });
    let start = [x0 * step + half, y0 * step + half];
    let mut row = [0, 1, 2].map(|k| edge(edges[k].0, edges[k].1, start));
    let dx = edges.map(|(a, b)| -(b[1] - a[1]) * step);
    let dy = edges.map(|(a, b)| (b[0] - a[0]) * step);
    let inv_w = v.map(|c| 1.0 / f64::from(c.clip.w));
    let area = area as f64;
    for y in y0..=y1 {
        let mut e = row;
        for x in x0..=x1 {
            if (0..3).all(|k| e[k] + bias[k] >= 0) {
                // Perspective-correct weights: l_k / W_k, normalised.
                let pw = [0, 1, 2].map(|k| e[k] as f64 / area * inv_w[k]);
                let sum = pw[0] + pw[1] + pw[2];
                if sum > 0.0 {
                    let u = (pw[0] * f64::from(v[0].uv[0])
                        + pw[1] * f64::from(v[1].uv[0])
                        + pw[2] * f64::from(v[2].uv[0]))
                        / sum;
                    let vv = (pw[0] * f64::from(v[0].uv[1])
                        + pw[1] * f64::from(v[1].uv[1])
                        + pw[2] * f64::from(v[2].uv[1]))
                        / sum;
                    emit(
                        x as u32,
                        y as u32,
                        Fragment {
                            tri,
                            u: u as f32,
                            v: vv as f32,
                            depth: (1.0 / sum) as f32,
                        },
                    );
                }
            }
            for k in 0..3 {
                e[k] += dx[k];
            }
        }
        for k in 0..3 {
            row[k] += dy[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(w: u32, h: u32) -> Camera {
        Camera::look_at(
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            0.8,
            w,
            h,
            0.01,
            100.0,
        )
        .unwrap()
    }

    fn mesh(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
        Mesh {
            positions,
            triangles,
            ..Mesh::default()
        }
    }

    /// Hits per pixel over every triangle, no depth test.
    fn hits(m: &Mesh, c: &Camera) -> Vec<u32> {
        let mut count = vec![0u32; (c.width() * c.height()) as usize];
        for_each_fragment(m, c, |x, y, _| count[(y * c.width() + x) as usize] += 1).unwrap();
        count
    }

    /// Two triangles making a quad larger than the image cover every pixel
    /// exactly once: the diagonal they share is owned by one of them.
    #[test]
    fn full_screen_quad_covers_every_pixel_once() {
        let c = camera(37, 23);
        let corner = |x: f32, y: f32| c.unproject(x, y, 2.0);
        let m = mesh(
            vec![
                corner(-1.0, -1.0),
                corner(38.0, -1.0),
                corner(38.0, 24.0),
                corner(-1.0, 24.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        assert!(hits(&m, &c).iter().all(|&n| n == 1));
    }

    /// A fan of 16 triangles around a vertex at a pixel centre, whose
    /// spokes run through pixel centres (horizontal, vertical, diagonal and
    /// steeper), inside a rectangle whose sides lie on pixel centres: every
    /// pixel centre strictly inside is covered exactly once; of those on
    /// the rectangle's sides, the top and left ones are, the bottom and
    /// right ones are not.
    #[test]
    fn shared_edges_are_covered_exactly_once() {
        let c = camera(64, 64);
        let (lo, hi, mid) = (10.5f32, 50.5f32, 30.5f32);
        let mut ring = Vec::new();
        for k in 0..4 {
            ring.push([lo + 10.0 * k as f32, lo]);
        }
        for k in 0..4 {
            ring.push([hi, lo + 10.0 * k as f32]);
        }
        for k in 0..4 {
            ring.push([hi - 10.0 * k as f32, hi]);
        }
        for k in 0..4 {
            ring.push([lo, hi - 10.0 * k as f32]);
        }
        let mut positions = vec![c.unproject(mid, mid, 3.0)];
        positions.extend(ring.iter().map(|q| c.unproject(q[0], q[1], 3.0)));
        // Alternate windings: nothing is culled.
        let triangles = (0..16u32)
            .map(|k| {
                let (a, b) = (1 + k, 1 + (k + 1) % 16);
                if k % 2 == 0 {
                    [0, a, b]
                } else {
                    [0, b, a]
                }
            })
            .collect();
        let count = hits(&mesh(positions, triangles), &c);
        for y in 0..64u32 {
            for x in 0..64u32 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let inside = px >= lo && px < hi && py >= lo && py < hi;
                let want = u32::from(inside);
                assert_eq!(count[(y * 64 + x) as usize], want, "pixel ({x}, {y})");
            }
        }
    }

    /// Perspective-correct barycentrics: the point `p0 + u (p1 - p0) + v
    /// (p2 - p0)` of a strongly slanted triangle projects back onto the
    /// pixel centre (to 1e-3 px, f32 rounding of the unprojection), and its
    /// depth is the fragment's.
    #[test]
    fn barycentrics_are_perspective_correct() {
        let c = camera(48, 48);
        let p = [
            c.unproject(2.0, 3.0, 0.5),
            c.unproject(46.0, 10.0, 8.0),
            c.unproject(10.0, 45.0, 2.0),
        ];
        let m = mesh(p.to_vec(), vec![[0, 1, 2]]);
        let f = rasterize(&m, &c).unwrap();
        let mut seen = 0;
        for (i, frag) in f.pixels.iter().enumerate() {
            let Some(frag) = frag else { continue };
            let q = [0, 1, 2]
                .map(|k| p[0][k] + frag.u * (p[1][k] - p[0][k]) + frag.v * (p[2][k] - p[0][k]));
            let s = c.project(q).unwrap();
            let (x, y) = ((i % 48) as f32 + 0.5, (i / 48) as f32 + 0.5);
            assert!(
                (s[0] - x).abs() < 1e-3 && (s[1] - y).abs() < 1e-3,
                "{s:?} vs ({x}, {y})"
            );
            assert!((s[2] - frag.depth).abs() < 1e-4 * s[2]);
            seen += 1;
        }
        assert!(seen > 300);
    }

    /// A point of the triangle, at the barycentrics the rasteriser found
    /// for a pixel, goes through `view_projection` (as a GPU vertex shader
    /// would take it) and the viewport transform onto that pixel's centre
    /// (to 1e-3 px), with `z / w` in `[0, 1]` and equal to the perspective
    /// depth of the fragment's view depth `d`, `far (d - near) / (d (far -
    /// near))`.
    #[test]
    fn view_projection_lands_on_the_rasterised_pixel() {
        let c = Camera::look_at(
            [0.2, -0.3, 0.1],
            [0.0, 1.0, 0.3],
            [0.0, 0.0, 1.0],
            0.9,
            40,
            30,
            0.4,
            9.0,
        )
        .unwrap();
        let p = [
            c.unproject(-3.0, 2.0, 0.5),
            c.unproject(41.0, 9.0, 8.5),
            c.unproject(12.0, 33.0, 2.0),
        ];
        let m = mesh(p.to_vec(), vec![[0, 1, 2]]);
        let f = rasterize(&m, &c).unwrap();
        let vp = c.view_projection();
        let (near, far) = (c.near(), c.far());
        let mut seen = 0;
        for (i, frag) in f.pixels.iter().enumerate() {
            let Some(frag) = frag else { continue };
            let q = [0, 1, 2]
                .map(|k| p[0][k] + frag.u * (p[1][k] - p[0][k]) + frag.v * (p[2][k] - p[0][k]));
            let clip = vp * Vec4::new(q[0], q[1], q[2], 1.0);
            let x = (clip.x / clip.w + 1.0) * 0.5 * 40.0;
            let y = (1.0 - clip.y / clip.w) * 0.5 * 30.0;
            let (cx, cy) = ((i % 40) as f32 + 0.5, (i / 40) as f32 + 0.5);
            assert!(
                (x - cx).abs() < 1e-3 && (y - cy).abs() < 1e-3,
                "({x}, {y}) vs ({cx}, {cy})"
            );
            let z = clip.z / clip.w;
            let d = frag.depth;
            let want = far * (d - near) / (d * (far - near));
            assert!(
                (0.0..=1.0).contains(&z) && (z - want).abs() < 1e-5,
                "{z} vs {want}"
            );
            seen += 1;
        }
        assert!(seen > 400, "{seen} pixels");
    }

    /// Geometry beyond the far plane is clipped there, as on a GPU: a
    /// triangle reaching from depth 2 to depth 20 behind a far plane at 9
    /// covers only pixels whose depth is at most 9.
    #[test]
    fn far_plane_clipping() {
        let c = Camera::look_at(
            [0.0; 3],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            0.8,
            32,
            32,
            0.1,
            9.0,
        )
        .unwrap();
        let p = [
            c.unproject(2.0, 30.0, 2.0),
            c.unproject(30.0, 30.0, 2.0),
            c.unproject(16.0, 2.0, 20.0),
        ];
        let f = rasterize(&mesh(p.to_vec(), vec![[0, 1, 2]]), &c).unwrap();
        assert!(f.covered() > 50);
        let deepest = f
            .pixels
            .iter()
            .flatten()
            .map(|p| p.depth)
            .fold(0.0, f32::max);
        assert!(deepest <= 9.0 * 1.0001 && deepest > 8.0, "{deepest}");
    }

    /// The depth test keeps the nearer of two overlapping triangles,
    /// whichever comes first.
    #[test]
    fn depth_test_keeps_the_nearest() {
        let c = camera(16, 16);
        let tri = |d: f32| {
            [
                c.unproject(-5.0, -5.0, d),
                c.unproject(40.0, -5.0, d),
                c.unproject(-5.0, 40.0, d),
            ]
        };
        for order in [[1.0f32, 2.0], [2.0, 1.0]] {
            let mut positions = tri(order[0]).to_vec();
            positions.extend(tri(order[1]));
            let f = rasterize(&mesh(positions, vec![[0, 1, 2], [3, 4, 5]]), &c).unwrap();
            let near = if order[0] < order[1] { 0 } else { 1 };
            assert!(f.pixels.iter().all(|p| p.is_some_and(|p| p.tri == near)));
        }
    }

    /// A triangle crossing the eye plane is clipped at the near plane: the
    /// part in front is drawn, nothing behind the eye is, and every depth
    /// is at least the near distance.
    #[test]
    fn near_plane_clipping() {
        let c = camera(32, 32);
        let m = mesh(
            vec![[-1.0, -1.0, -0.1], [1.0, -1.0, -0.1], [0.0, 3.0, -0.1]],
            vec![[0, 1, 2]],
        );
        let f = rasterize(&m, &c).unwrap();
        assert!(f.covered() > 0);
        assert!(f
            .pixels
            .iter()
            .flatten()
            .all(|p| p.depth >= c.near() * 0.999));
        // The plane z = -0.1 is below the eye: only the lower half shows.
        for (i, p) in f.pixels.iter().enumerate() {
            if p.is_some() {
                assert!(i / 32 >= 16, "pixel row {} above the horizon", i / 32);
            }
        }
    }

    #[test]
    fn bad_vertex_index_is_an_error() {
        let c = camera(8, 8);
        let m = mesh(vec![[0.0, 1.0, 0.0]; 3], vec![[0, 1, 3]]);
        let e = rasterize(&m, &c).unwrap_err().to_string();
        assert!(e.contains("triangle 0") && e.contains("vertex 3"), "{e}");
    }
}
