//! Tests of the view planner: close-ups on a sphere with dense caps (which
//! regions, from where, at what scale, refused from inside) and the density
//! grid's exactness.

use super::*;
use crate::scan::NormalSource;
use crate::synth::SplitMix64;

/// A UV sphere of radius `r` at the origin, counter-clockwise seen
/// from outside.
fn sphere(r: f32, rings: u32, segments: u32) -> Mesh {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            positions.push([
                r * theta.sin() * phi.cos(),
                r * theta.sin() * phi.sin(),
                r * theta.cos(),
            ]);
        }
    }
    let at = |i: u32, j: u32| i * segments + j % segments;
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    let normals = positions
        .iter()
        .map(|p: &[f32; 3]| p.map(|x| x / r))
        .collect();
    Mesh {
        positions,
        normals,
        colours: None,
        triangles,
        tiles: Vec::new(),
    }
}

/// Points on the unit sphere, uniform, plus `extra / (i + 1)` more in
/// a cap of about 0.1 around `hot[i]` (the first densest); normals
/// outward times `sign`.
fn sphere_points(n: usize, hot: &[[f64; 3]], extra: usize, sign: f32) -> PointBatch {
    let mut rng = SplitMix64::new(11);
    let mut b = PointBatch::default();
    let mut push = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let u = p.map(|x| x / l);
        b.positions.push(u);
        b.normals.push(u.map(|x| sign * x as f32));
        b.normal_source.push(NormalSource::Measured);
    };
    let gauss = |rng: &mut SplitMix64| {
        let (a, c) = (rng.uniform().max(1e-12), rng.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * c).cos()
    };
    for _ in 0..n {
        let g = [gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)];
        push(g);
    }
    for (i, h) in hot.iter().enumerate() {
        for _ in 0..extra / (i + 1) {
            let g = [gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)];
            push([0, 1, 2].map(|k| h[k] + 0.1 * g[k]));
        }
    }
    b
}

fn options(closeups: usize) -> PlanOptions {
    PlanOptions {
        width: 96,
        height: 80,
        fov_y: 30f32.to_radians(),
        view_dir: [0.0, 1.0, 0.0],
        up: None,
        views: ViewSet::All,
        closeups,
    }
}

const TEXEL: f64 = 0.004;

fn plan_sphere(points: &PointBatch, opts: &PlanOptions) -> (Mesh, Plan) {
    let mesh = sphere(1.0, 48, 96);
    let (min, max) = ([-1.0f32; 3], [1.0f32; 3]);
    let (s, _) = closeup_scale(opts, TEXEL);
    let mut grid = DensityGrid::new(min, max, 0.5 * s).unwrap();
    grid.add(points, &Origin::default());
    let plan = plan_views(
        min,
        max,
        &mesh,
        Some((TEXEL, TexelSource::Meta)),
        Some(&grid),
        opts,
    )
    .unwrap();
    (mesh, plan)
}

/// Two dense caps on a sphere, one twice as dense as the other: the
/// first two close-ups look at them (densest first), every region lies inside the bounds, every
/// close-up is separated from the others by its footprint, stands
/// outside the sphere looking against the outward normal, and a full
/// rendering shows, over its centre, triangles facing the camera.
#[test]
fn closeups_find_the_dense_regions_and_see_them_from_outside() {
    let hot = [[0.6, -0.8, 0.0], [0.0, 0.6, 0.8]];
    let points = sphere_points(40_000, &hot, 30_000, 1.0);
    let opts = options(3);
    let (mesh, plan) = plan_sphere(&points, &opts);
    assert_eq!(plan.views[0].kind, ViewKind::Full);
    assert_eq!(plan.views.len(), 4, "{:?}", plan.report);
    let (s, d) = closeup_scale(&opts, TEXEL);
    let closeups: Vec<&PlannedView> = plan.views[1..].iter().collect();
    for (view, h) in closeups.iter().zip(hot) {
        let c = Vec3::from(view.region.unwrap().centroid);
        let h = Vec3::from(h.map(|x| x as f32)).normalize();
        assert!(c.normalize().dot(h) > 0.97, "{c} vs {h}");
    }
    for (i, v) in closeups.iter().enumerate() {
        let r = v.region.unwrap();
        assert!(r.centroid.iter().all(|x| x.abs() <= 1.0), "{r:?}");
        assert!(r.seen >= MIN_SEEN);
        let eye = Vec3::from(v.camera.eye());
        let target = Vec3::from(v.camera.target());
        // Outside, at the distance, looking towards the centre.
        assert!((eye.length() - (1.0 + d)).abs() < 0.02 * d, "{eye}");
        assert!((eye.distance(target) - d).abs() < 1e-3 * d);
        assert!(Vec3::from(v.camera.forward()).dot(-target.normalize()) > 0.999);
        for w in &closeups[i + 1..] {
            let other = Vec3::from(w.region.unwrap().centroid);
            assert!(other.distance(Vec3::from(r.centroid)) >= s);
        }
        let full = Camera::look_at(
            v.camera.eye(),
            v.camera.target(),
            v.camera.up_hint(),
            v.camera.fov_y(),
            opts.width,
            opts.height,
            v.camera.near(),
            v.camera.far(),
        )
        .unwrap();
        let (seen, centre) = seen(&mesh, &check_camera(&full), d, s, &opts).unwrap();
        assert!(seen > 0.99 && centre.is_some(), "{seen}");
    }
}

fn check_camera(c: &Camera) -> Camera {
    Camera::look_at(
        c.eye(),
        c.target(),
        c.up_hint(),
        c.fov_y(),
        CHECK_EDGE,
        CHECK_EDGE,
        c.near(),
        c.far(),
    )
    .unwrap()
}

/// At the planned distance one texel spans one pixel: on the sphere the
/// median over the close-up's pixels is within 2% of 1 (the surface
/// curves away from the centre by the sagitta, `(s/2)^2 / 2 = 0.02`
/// of the radius at the image's edge, against a distance of 0.7).
#[test]
fn closeups_reach_one_texel_per_pixel() {
    let points = sphere_points(40_000, &[[0.0, 0.0, 1.0]], 20_000, 1.0);
    let (mesh, plan) = plan_sphere(&points, &options(1));
    let view = &plan.views[1];
    let fragments = rasterize(&mesh, &view.camera).unwrap();
    let ratio = pixels_per_texel(&fragments, &view.camera, |_| Some(TEXEL)).unwrap();
    assert!((ratio - 1.0).abs() < 0.02, "{ratio}");
    // The full view is much coarser: a texel is a fraction of a pixel.
    let full = rasterize(&mesh, &plan.views[0].camera).unwrap();
    let coarse = pixels_per_texel(&full, &plan.views[0].camera, |_| Some(TEXEL)).unwrap();
    assert!(coarse < 0.2, "{coarse}");
}

/// Normals pointing inwards (a scan whose normals are flipped) put the
/// camera inside the sphere, where it sees the back of the triangles:
/// every candidate is refused and the report says so.
#[test]
fn a_camera_inside_the_object_is_refused() {
    let points = sphere_points(40_000, &[[0.0, 0.0, 1.0]], 20_000, -1.0);
    let (_, plan) = plan_sphere(&points, &options(2));
    assert_eq!(plan.views.len(), 1);
    assert_eq!(plan.report.closeups_found, 0);
    assert!(plan.report.not_seen > 0);
    assert!(plan
        .report
        .note
        .as_deref()
        .unwrap_or("")
        .contains("not seen"));
}

/// Binning is exact: the same points in another order and other
/// batches give the same grid; points outside the bounds or without a
/// normal are counted apart.
#[test]
fn density_is_order_free_and_counts_what_it_skips() {
    let mut points = sphere_points(5_000, &[], 0, 1.0);
    let mut grid = DensityGrid::new([-1.0; 3], [1.0; 3], 0.3).unwrap();
    grid.add(&points, &Origin::default());
    points.positions.reverse();
    points.normals.reverse();
    let mut other = DensityGrid::new([-1.0; 3], [1.0; 3], 0.3).unwrap();
    let half = points.len() / 2;
    for range in [0..half, half..points.len()] {
        let b = PointBatch {
            positions: points.positions[range.clone()].to_vec(),
            normals: points.normals[range.clone()].to_vec(),
            normal_source: points.normal_source[range].to_vec(),
            ..PointBatch::default()
        };
        other.add(&b, &Origin::default());
    }
    assert_eq!(grid, other);
    assert_eq!(grid.points, 5_000);
    let odd = PointBatch {
        positions: vec![[3.0, 0.0, 0.0], [0.5, 0.0, 0.0]],
        normals: vec![[1.0, 0.0, 0.0]; 2],
        normal_source: vec![NormalSource::Measured, NormalSource::None],
        ..PointBatch::default()
    };
    grid.add(&odd, &Origin::default());
    assert_eq!((grid.outside, grid.without_normals), (1, 1));
    // A grid too fine for the cap is coarsened to fit it.
    let fine = DensityGrid::new([0.0; 3], [1.0; 3], 1e-3).unwrap();
    let n: u32 = fine.dims().iter().product();
    assert!(
        n as usize <= MAX_CELLS && fine.cell() > 1e-3,
        "{:?}",
        fine.dims()
    );
}
