//! The path tracer against closed-form answers: the white furnace, a
//! point light over a plane, a plane under a uniform sky, an environment
//! map, the form factors of a rectangle, a disk and an emitting mesh,
//! convergence rates, and determinism across thread counts.

mod light_support;

use std::f64::consts::PI;

use ivga::light::integrator::Quantity;
use ivga::light::sampler::SamplerKind;
use ivga::light::World;
use light_support::*;

/// Inside a closed enclosure of albedo `a` emitting `Le` everywhere, the
/// radiance is `Le / (1 - a)` in every direction, so the irradiance at any
/// point is `pi Le / (1 - a)`: `pi Le` of it direct, the rest indirect.
#[test]
fn white_furnace_gives_le_over_one_minus_albedo() {
    let d = SceneDir::new();
    d.sphere("sphere.ply");
    for a in [0.5, 0.8] {
        let scene = d.scene(&format!(
            "[[object]]\nname = \"shell\"\nmesh = \"sphere.ply\"\nalbedo = [{a}, {a}, {a}]\nemission = [1, 1, 1]\n\
             [render]\nmax_bounces = 1000\n"
        ));
        let world = World::load(&scene).unwrap();
        let pts = [
            q([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            q([0.3, -0.2, 0.1], [0.6, 0.0, -0.8]),
        ];
        let s = settings(4096);
        let le = 1.0;
        for (quantity, want) in [
            (Quantity::Total, PI * le / (1.0 - a)),
            (Quantity::Direct, PI * le),
            (Quantity::Indirect, PI * le * a / (1.0 - a)),
        ] {
            for e in estimate(&world, &pts, quantity, &s) {
                assert_close(
                    &format!("albedo {a}, {quantity:?}"),
                    &e,
                    [want; 3],
                    5.0,
                    2e-3,
                );
            }
        }
    }
}

/// `E = I cos(theta) / r^2`, exactly: a point light has no variance.
#[test]
fn point_light_over_a_plane_gives_i_cos_over_r2() {
    let d = SceneDir::new();
    d.square("plane.ply", 50.0);
    let scene = d.scene(
        "[[object]]\nname = \"plane\"\nmesh = \"plane.ply\"\n\
         [[light]]\ntype = \"point\"\nposition = [0, 0, 2]\nintensity = [5, 10, 20]\n",
    );
    let world = World::load(&scene).unwrap();
    let pts = [
        q([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        q([0.0, -3.0, 0.0], [0.0, 0.0, 1.0]),
    ];
    let e = estimate(&world, &pts, Quantity::Direct, &settings(1));
    for (p, e) in pts.iter().zip(&e) {
        let r2 = p.position[0].powi(2) + p.position[1].powi(2) + 4.0;
        let cos = 2.0 / r2.sqrt();
        let want = [5.0, 10.0, 20.0].map(|i| i * cos / r2);
        // Within the ray offset (3e-5 of the scene's magnitude) of the exact point.
        assert_close("point light", e, want, 0.0, 1e-4);
    }
    // Nothing else in the scene reflects light back to the plane.
    for e in estimate(&world, &pts, Quantity::Indirect, &settings(64)) {
        assert_eq!(e.mean, [0.0; 3]);
    }
}

/// A plane under a constant sky of radiance `L` receives `pi L`; the sky
/// is environment light, not direct, and a lone plane bounces nothing
/// back to itself.
#[test]
fn plane_under_a_uniform_sky_gets_pi_l() {
    let d = SceneDir::new();
    d.square("plane.ply", 50.0);
    let scene = d.scene(
        "[[object]]\nname = \"plane\"\nmesh = \"plane.ply\"\n\
         [[light]]\ntype = \"sky\"\nradiance = [1, 2, 3]\n",
    );
    let world = World::load(&scene).unwrap();
    let pts = [q([0.5, 0.5, 0.0], [0.0, 0.0, 1.0])];
    let s = settings(256);
    let sky = estimate(&world, &pts, Quantity::Sky, &s);
    assert_close("sky", &sky[0], [PI, 2.0 * PI, 3.0 * PI], 0.0, 1e-5);
    let grid = estimate(&world, &pts, Quantity::Grid, &s);
    assert_close(
        "grid (sky + indirect)",
        &grid[0],
        [PI, 2.0 * PI, 3.0 * PI],
        0.0,
        1e-5,
    );
    assert_eq!(
        estimate(&world, &pts, Quantity::Direct, &s)[0].mean,
        [0.0; 3]
    );
    assert_eq!(
        estimate(&world, &pts, Quantity::Indirect, &s)[0].mean,
        [0.0; 3]
    );
}

/// An environment map bright above the horizon and black below, with its
/// pole on +z: a surface facing up gets `pi L`, one facing sideways half
/// of its cosine-weighted hemisphere, `pi L / 2`, and one facing down
/// nothing. Checks the map's orientation and its importance sampling.
#[test]
fn environment_map_half_bright_gives_the_cosine_weighted_share() {
    use exr::prelude::*;
    let d = SceneDir::new();
    d.square("far.ply", 0.01);
    let (w, h) = (64usize, 32usize);
    write_rgb_file(d.path("env.exr"), w, h, |_x, y| {
        if y < h / 2 {
            (2.0f32, 2.0, 2.0)
        } else {
            (0.0, 0.0, 0.0)
        }
    })
    .unwrap();
    let scene = d.scene(
        "[[object]]\nname = \"speck\"\nmesh = \"far.ply\"\ntranslate = [0, 0, -1000]\n\
         [[light]]\ntype = \"environment\"\nfile = \"env.exr\"\nup = [0, 0, 1]\n",
    );
    let world = World::load(&scene).unwrap();
    let pts = [
        q([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        q([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        q([0.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
        q([0.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
    ];
    let e = estimate(&world, &pts, Quantity::Sky, &settings(4096));
    assert_close("facing up", &e[0], [2.0 * PI; 3], 5.0, 1e-3);
    assert_close("facing +x", &e[1], [PI; 3], 5.0, 1e-3);
    assert_close("facing -y", &e[2], [PI; 3], 5.0, 1e-3);
    assert_close("facing down", &e[3], [0.0; 3], 5.0, 1e-6);
}

/// The form factor from a point to a parallel rectangle with a corner
/// above it (sides `a`, `b` at height `c`): Howell's catalogue, C-11.
fn corner_form_factor(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * PI)
}

/// Irradiance `pi L F` under a rectangle light, a disk light and an
/// emitting mesh of the rectangle's shape, against closed-form form
/// factors, with next-event estimation and MIS (direct light only).
#[test]
fn area_lights_match_their_form_factors() {
    let d = SceneDir::new();
    d.square("floor.ply", 50.0);
    d.square("panel.ply", 0.5);
    let l = 3.0;
    let height = 0.8;
    let scene = d.scene(&format!(
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = [0, 0, 0]\n\
         [[light]]\ntype = \"rect\"\ncentre = [0, 0, {height}]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [{l}, {l}, {l}]\n"
    ));
    let world = World::load(&scene).unwrap();
    // Under the centre: four corner rectangles of 0.5 x 0.5; off centre
    // at (0.2, 0.1): rectangles of 0.7 / 0.3 by 0.6 / 0.4.
    let f_centre = 4.0 * corner_form_factor(0.5, 0.5, height);
    let f_off = corner_form_factor(0.7, 0.6, height)
        + corner_form_factor(0.3, 0.6, height)
        + corner_form_factor(0.7, 0.4, height)
        + corner_form_factor(0.3, 0.4, height);
    let pts = [
        q([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        q([0.2, 0.1, 0.0], [0.0, 0.0, 1.0]),
    ];
    let s = settings(4096);
    let e = estimate(&world, &pts, Quantity::Direct, &s);
    assert_close("rect, centre", &e[0], [PI * l * f_centre; 3], 5.0, 2e-3);
    assert_close("rect, off centre", &e[1], [PI * l * f_off; 3], 5.0, 2e-3);

    // The same square as an emitting mesh, facing down.
    let scene = d.scene(&format!(
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = [0, 0, 0]\n\
         [[light]]\ntype = \"mesh\"\nname = \"panel\"\nmesh = \"panel.ply\"\ntranslate = [0, 0, {height}]\n\
         two_sided = true\nradiance = [{l}, {l}, {l}]\n"
    ));
    let world = World::load(&scene).unwrap();
    let e = estimate(&world, &pts, Quantity::Direct, &s);
    assert_close("mesh, centre", &e[0], [PI * l * f_centre; 3], 5.0, 2e-3);
    assert_close("mesh, off centre", &e[1], [PI * l * f_off; 3], 5.0, 2e-3);

    // A disk of radius R at height c on the axis: F = R^2 / (R^2 + c^2).
    let r = 0.4;
    let scene = d.scene(&format!(
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = [0, 0, 0]\n\
         [[light]]\ntype = \"disk\"\ncentre = [0, 0, {height}]\nnormal = [0, 0, -1]\nradius = {r}\nradiance = [{l}, {l}, {l}]\n"
    ));
    let world = World::load(&scene).unwrap();
    let e = estimate(&world, &pts[..1], Quantity::Direct, &s);
    let f = r * r / (r * r + height * height);
    assert_close("disk, on axis", &e[0], [PI * l * f; 3], 5.0, 2e-3);
}

/// Two parallel unit squares a distance `c` apart, one emitting `L`: the
/// power the other receives is `L pi A F12`, with the plate-to-plate form
/// factor of Howell's C-11 integrated over the receiver. Estimated as the
/// mean irradiance over a grid of points on the receiver.
#[test]
fn parallel_plates_exchange_their_form_factor() {
    let d = SceneDir::new();
    d.square("plate.ply", 0.5);
    let (l, c) = (1.0, 1.0);
    let scene = d.scene(&format!(
        "[[object]]\nname = \"receiver\"\nmesh = \"plate.ply\"\nalbedo = [0, 0, 0]\n\
         [[light]]\ntype = \"rect\"\ncentre = [0, 0, {c}]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [{l}, {l}, {l}]\n"
    ));
    let world = World::load(&scene).unwrap();
    let n = 24;
    let pts: Vec<_> = (0..n * n)
        .map(|i| {
            let (x, y) = ((i % n) as f64, (i / n) as f64);
            q(
                [(x + 0.5) / n as f64 - 0.5, (y + 0.5) / n as f64 - 0.5, 0.0],
                [0.0, 0.0, 1.0],
            )
        })
        .collect();
    let e = estimate(&world, &pts, Quantity::Direct, &settings(256));
    let mean: f64 = e.iter().map(|e| e.mean[0]).sum::<f64>() / pts.len() as f64;
    // Form factor between aligned parallel unit squares at distance 1.
    let (x, y) = (1.0 / c, 1.0 / c);
    let (x2, y2) = (1.0f64 + x * x, 1.0f64 + y * y);
    let f12 = 2.0 / (PI * x * y)
        * ((x2 * y2 / (1.0 + x * x + y * y)).sqrt().ln()
            + x * y2.sqrt() * (x / y2.sqrt()).atan()
            + y * x2.sqrt() * (y / x2.sqrt()).atan()
            - x * x.atan()
            - y * y.atan());
    // The midpoint rule over 24 x 24 points is within 1e-3 of the integral
    // of this smooth irradiance.
    let want = PI * l * f12;
    assert!(
        (mean - want).abs() < 2e-3 * want,
        "mean irradiance {mean} against pi L F12 = {want} (F12 = {f12})"
    );
}

/// RMS error over independent estimates at one point, against the exact
/// answer, for `samples` paths each.
fn rms_error(world: &World, kind: SamplerKind, samples: u32, want: f64) -> f64 {
    let pts: Vec<_> = (0..128)
        .map(|_| q([0.2, 0.1, 0.0], [0.0, 0.0, 1.0]))
        .collect();
    let mut s = settings(samples);
    s.sampler = kind;
    let e = estimate(world, &pts, Quantity::Direct, &s);
    (e.iter().map(|e| (e.mean[0] - want).powi(2)).sum::<f64>() / e.len() as f64).sqrt()
}

/// The error falls as `1 / sqrt(N)` with independent samples, and faster
/// with Owen-scrambled Sobol points (the rectangle light's integrand is
/// smooth, where scrambled nets reach `N^-3/2` on the variance's square
/// root in the limit).
#[test]
fn error_converges_as_one_over_sqrt_n_and_faster_with_sobol() {
    let d = SceneDir::new();
    d.square("floor.ply", 50.0);
    let height = 0.8;
    let scene = d.scene(&format!(
        "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\nalbedo = [0, 0, 0]\n\
         [[light]]\ntype = \"rect\"\ncentre = [0, 0, {height}]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [1, 1, 1]\n"
    ));
    let world = World::load(&scene).unwrap();
    let f = corner_form_factor(0.7, 0.6, height)
        + corner_form_factor(0.3, 0.6, height)
        + corner_form_factor(0.7, 0.4, height)
        + corner_form_factor(0.3, 0.4, height);
    let want = PI * f;
    let ns = [16u32, 64, 256, 1024];
    let random: Vec<f64> = ns
        .iter()
        .map(|&n| rms_error(&world, SamplerKind::Random, n, want))
        .collect();
    let sobol: Vec<f64> = ns
        .iter()
        .map(|&n| rms_error(&world, SamplerKind::Sobol, n, want))
        .collect();
    let slope = |e: &[f64]| {
        (e[e.len() - 1] / e[0]).ln() / (f64::from(ns[ns.len() - 1]) / f64::from(ns[0])).ln()
    };
    eprintln!(
        "RMS error at N = {ns:?}: random {random:?} (slope {:.3}), sobol {sobol:?} (slope {:.3})",
        slope(&random),
        slope(&sobol)
    );
    let r = slope(&random);
    assert!(
        (-0.62..=-0.38).contains(&r),
        "random sampler: error slope {r}, expected -0.5"
    );
    let s = slope(&sobol);
    assert!(
        s < -0.62,
        "Sobol sampler: error slope {s}, expected steeper than -0.5"
    );
    assert!(
        sobol[3] * 4.0 < random[3],
        "Sobol {} against random {} at N = 1024",
        sobol[3],
        random[3]
    );
}

/// The same estimates, bit for bit, on one thread and on two.
#[test]
fn estimates_are_bit_identical_whatever_the_thread_count() {
    let scene = ivga::light::Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/room.toml"
    )))
    .unwrap();
    let world = World::load(&scene).unwrap();
    let pts: Vec<_> = (0..40)
        .map(|i| {
            let t = f64::from(i) / 40.0;
            q([0.05 + 0.9 * t, 0.3 + 0.5 * t, 0.0], [0.0, 0.0, 1.0])
        })
        .collect();
    let s = settings(32);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| estimate(&world, &pts, Quantity::Total, &s))
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    // Points under the box get nothing; the others are lit.
    assert!(one.iter().all(|e| e.mean.iter().all(|c| c.is_finite())));
    assert!(one.iter().filter(|e| e.mean[0] > 0.0).count() >= 20);
}
