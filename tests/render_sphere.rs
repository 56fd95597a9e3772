//! The appearance comparison on a sphere, where every normal is known:
//! a fine mesh shaded with the exact normals and the sphere's points with
//! their exact normals agree to a ΔE bounded from the sampling geometry;
//! the same mesh flat-shaded does not.

use ivga::format::Mesh;
use ivga::render::color::{delta_e76, linear_to_lab};
use ivga::render::compare::compare;
use ivga::render::raster::render_mesh;
use ivga::render::splat::{DepthPass, SplatOptions};
use ivga::render::{Camera, CameraRig, Lighting};
use ivga::scan::{NormalSource, Origin, PointBatch};
use ivga::synth::SplitMix64;

const SIZE: u32 = 160;
const DISTANCE: f32 = 3.5;
const FOV: f32 = std::f32::consts::FRAC_PI_6;
const POINTS: usize = 800_000;

fn camera() -> Camera {
    Camera::look_at(
        [0.3, -DISTANCE, 0.4],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        FOV,
        SIZE,
        SIZE,
        0.5,
        10.0,
    )
    .unwrap()
}

/// The unit icosphere: the icosahedron with every triangle split in four
/// `levels` times, new vertices pushed onto the sphere.
fn icosphere(levels: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut p: Vec<[f32; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&v| unit(v))
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let mut m = |i: u32, j: u32| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    let (u, v) = (p[i as usize], p[j as usize]);
                    p.push(unit([u[0] + v[0], u[1] + v[1], u[2] + v[2]]));
                    p.len() as u32 - 1
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    Mesh {
        normals: p.clone(),
        positions: p,
        triangles: tris,
        ..Mesh::default()
    }
}

fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

/// The point of triangle `t` at barycentrics `(u, v)`.
fn at(m: &Mesh, t: usize, u: f32, v: f32) -> [f32; 3] {
    let [a, b, c] = m.triangles[t].map(|i| m.positions[i as usize]);
    [0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]))
}

/// `POINTS` points uniform on the unit sphere (Archimedes: z uniform),
/// each with its exact normal, splatted with the default options.
fn sphere_points(c: &Camera) -> ivga::render::NormalImage {
    let mut rng = SplitMix64::new(11);
    let mut b = PointBatch::default();
    for _ in 0..POINTS {
        let z = 2.0 * rng.uniform() - 1.0;
        let a = std::f64::consts::TAU * rng.uniform();
        let r = (1.0 - z * z).sqrt();
        let p = [r * a.cos(), r * a.sin(), z];
        b.positions.push(p);
        b.normals.push(p.map(|x| x as f32));
        b.normal_source.push(NormalSource::Measured);
    }
    let mut d = DepthPass::new(*c, Origin::default(), SplatOptions::for_camera(c)).unwrap();
    d.add(&b);
    let mut n = d.into_normal_pass();
    n.add(&b);
    let (img, stats) = n.finish();
    assert_eq!(stats.without_normals, 0);
    img
}

/// The largest ΔE per radian of normal rotation over the visible
/// hemisphere, measured by finite differences (1 mrad, 4 directions) on
/// 4000 normals: the Lipschitz constant `K` of normal -> displayed Lab.
fn lipschitz(l: &Lighting, c: &Camera) -> f64 {
    let f = c.forward();
    let h = 1e-3f32;
    let mut k = 0.0f64;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    for i in 0..4000 {
        let z = 1.0 - 2.0 * (i as f32 + 0.5) / 4000.0;
        let r = (1.0 - z * z).sqrt();
        let n = [
            r * (golden * i as f32).cos(),
            r * (golden * i as f32).sin(),
            z,
        ];
        if n[0] * f[0] + n[1] * f[1] + n[2] * f[2] > 0.0 {
            continue;
        }
        let lab = linear_to_lab(l.radiance(n));
        for d in [[h, 0.0, 0.0], [0.0, h, 0.0], [0.0, 0.0, h], [-h, -h, h]] {
            let m = unit([n[0] + d[0], n[1] + d[1], n[2] + d[2]]);
            // atan2(|n x m|, n . m) in f64: acos of a dot product near 1
            // has no precision left at 1 mrad.
            let (a, b) = (n.map(f64::from), m.map(f64::from));
            let cross = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            let sin = (cross[0].powi(2) + cross[1].powi(2) + cross[2].powi(2)).sqrt();
            let angle = sin.atan2(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
            k = k.max(delta_e76(lab, linear_to_lab(l.radiance(m))) / angle);
        }
    }
    k
}

/// Exact normals on both sides. The only differences are sampling ones:
///
/// - splat: a pixel's normal is the mean over its `k` points, whose
///   centroid is off the pixel centre by `s / sqrt(12 k)` per axis (`s` the
///   pixel footprint, uniform points); on the unit sphere, seen at angle
///   `alpha`, that turns the normal by about `sqrt(2) s / (sqrt(12 k)
///   cos alpha)`, and `k = k0 / cos alpha` (more surface per pixel at a
///   slant), `k0 = N s^2 / (4 pi)`. Averaged over the projected disc, the
///   mean of `|gaussian| (0.80) / sqrt(cos alpha)` is `0.80 x 4/3`, so the
///   mean angle is `delta_s = 0.80 x 4/3 x sqrt(2/12) x s / sqrt(k0)`.
/// - mesh: the ray meets a flat triangle at most a sagitta `e^2 / 8` inside
///   the sphere (`e` the longest edge); the normal there is off by at most
///   `e^2 / 8 x tan alpha`, whose mean over the disc is `pi / 2` times
///   `e^2 / 8`.
///
/// The mean ΔE is then at most `K (delta_s + delta_m)`; the test allows
/// twice that (the estimate of `delta_s` is a mean, not a bound).
#[test]
fn exact_normals_agree_within_the_sampling_bound() {
    let c = camera();
    let lighting = CameraRig::studio().to_world(&c);
    let mesh = icosphere(5);
    let exact = |t: usize, u: f32, v: f32| unit(at(&mesh, t, u, v));
    let mesh_img = lighting.shade(&render_mesh(&mesh, &c, exact).unwrap());
    let scan_img = lighting.shade(&sphere_points(&c));
    let d = compare(&mesh_img, &scan_img).unwrap();

    let s = f64::from(DISTANCE / c.focal());
    let k0 = POINTS as f64 * s * s / (4.0 * std::f64::consts::PI);
    let delta_s = 0.80 * 4.0 / 3.0 * (2.0f64 / 12.0).sqrt() * s / k0.sqrt();
    let e = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let q = t.map(|i| mesh.positions[i as usize]);
            (0..3).map(move |k| {
                let (a, b) = (q[k], q[(k + 1) % 3]);
                f64::from(
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt(),
                )
            })
        })
        .fold(0.0, f64::max);
    let delta_m = std::f64::consts::FRAC_PI_2 * e * e / 8.0;
    let k = lipschitz(&lighting, &c);
    let bound = 2.0 * k * (delta_s + delta_m);
    let st = d.stats;
    eprintln!(
        "exact: mean {:.3} median {:.3} p95 {:.3} max {:.3}; K {k:.1}/rad, k0 {k0:.1}, delta_s {delta_s:.2e}, delta_m {delta_m:.2e}, bound {bound:.3}; holes {:.4}",
        st.mean, st.median, st.p95, st.max, st.hole_fraction
    );
    assert!(
        st.mean <= bound,
        "mean ΔE {} above the bound {bound}",
        st.mean
    );
    assert!(
        bound < 2.0,
        "the bound itself must sit under the acceptance level"
    );
    // With about k0 points per pixel a pixel is empty with probability
    // below e^-k0 (and its neighbours occlude it): essentially no holes,
    // and the silhouettes agree to a ring of about one pixel.
    assert!(st.hole_fraction < 0.01, "{st:?}");
    let ring = 2.0 * std::f64::consts::PI * f64::from(c.focal()) / f64::from(DISTANCE);
    assert!((st.only_mesh + st.only_scan) as f64 <= 2.0 * ring, "{st:?}");
}

/// The 80-triangle icosphere flat-shaded (one face normal per triangle)
/// against the exact points: the facets turn the normal by up to the angle
/// between a face centre and its corners (about 18 degrees at this level,
/// 9 on average); at the typical slope of the studio lighting (about 30
/// ΔE per radian where the key light grazes at 50 degrees) that is well
/// above the acceptance level of 2, which is what the comparison must say.
#[test]
fn flat_shading_is_flagged() {
    let c = camera();
    let lighting = CameraRig::studio().to_world(&c);
    let mesh = icosphere(1);
    let flat = |t: usize, _: f32, _: f32| unit(at(&mesh, t, 1.0 / 3.0, 1.0 / 3.0));
    let mesh_img = lighting.shade(&render_mesh(&mesh, &c, flat).unwrap());
    let scan_img = lighting.shade(&sphere_points(&c));
    let st = compare(&mesh_img, &scan_img).unwrap().stats;
    eprintln!(
        "flat: mean {:.3} median {:.3} p95 {:.3} max {:.3}",
        st.mean, st.median, st.p95, st.max
    );
    assert!(st.mean > 2.0, "{st:?}");
    // The same facets with the exact normal per pixel pass: what fails is
    // the shading normal, not the coarse silhouette.
    let exact = |t: usize, u: f32, v: f32| unit(at(&mesh, t, u, v));
    let smooth = lighting.shade(&render_mesh(&mesh, &c, exact).unwrap());
    let smooth_st = compare(&smooth, &scan_img).unwrap().stats;
    assert!(smooth_st.mean < st.mean / 2.0, "{smooth_st:?}");
}
