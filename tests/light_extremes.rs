//! The path tracer at the extremes: one sample, no lights, a light inside
//! an object, degenerate triangles, a scene far from the origin, an
//! albedo-1 closed room.

mod light_support;

use ivga::light::integrator::{self, Quantity};
use ivga::light::World;
use light_support::*;

#[test]
fn one_sample_gives_finite_estimates_with_zero_error() {
    let scene = ivga::light::Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/room.toml"
    )))
    .unwrap();
    let world = World::load(&scene).unwrap();
    let pts = [
        q([0.2, 0.2, 0.0], [0.0, 0.0, 1.0]),
        q([0.0, 0.5, 0.5], [1.0, 0.0, 0.0]),
    ];
    for quantity in [Quantity::Direct, Quantity::Indirect, Quantity::Total] {
        for e in estimate(&world, &pts, quantity, &settings(1)) {
            assert!(
                e.mean.iter().all(|c| c.is_finite() && *c >= 0.0),
                "{quantity:?}: {e:?}"
            );
            assert_eq!(e.stderr, [0.0; 3]);
        }
    }
}

#[test]
fn a_scene_without_lights_is_black_not_nan() {
    let d = SceneDir::new();
    d.cube("cube.ply");
    let scene = d.scene("[[object]]\nname = \"box\"\nmesh = \"cube.ply\"\n[[camera]]\nname = \"c\"\nposition = [3, 3, 3]\ntarget = [0.5, 0.5, 0.5]\nwidth = 8\nheight = 8\n");
    let world = World::load(&scene).unwrap();
    let pts = [q([0.5, 0.5, 1.0], [0.0, 0.0, 1.0])];
    for quantity in [
        Quantity::Direct,
        Quantity::Indirect,
        Quantity::Sky,
        Quantity::Total,
        Quantity::Grid,
    ] {
        let e = estimate(&world, &pts, quantity, &settings(16));
        assert_eq!(e[0].mean, [0.0; 3], "{quantity:?}");
        assert_eq!(e[0].stderr, [0.0; 3], "{quantity:?}");
    }
    let (img, _) = integrator::render(
        &world,
        &scene.cameras[0],
        Quantity::Total,
        &settings(4),
        &|_| {},
    );
    assert!(img.pixels.iter().all(|p| *p == [0.0; 3]));
}

/// A point light sealed inside a closed box lights nothing outside it.
#[test]
fn a_light_inside_a_closed_object_lights_nothing_outside() {
    let d = SceneDir::new();
    d.cube("cube.ply");
    d.square("floor.ply", 20.0);
    let scene = d.scene(
        "[[object]]\nname = \"box\"\nmesh = \"cube.ply\"\ntranslate = [0, 0, 0.5]\n\
         [[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\n\
         [[light]]\ntype = \"point\"\nposition = [0.5, 0.5, 1.0]\nintensity = [100, 100, 100]\n",
    );
    let world = World::load(&scene).unwrap();
    let outside = [
        q([3.0, 0.5, 0.0], [0.0, 0.0, 1.0]),
        q([0.5, 0.5, 1.5], [0.0, 0.0, 1.0]),
    ];
    for quantity in [Quantity::Direct, Quantity::Indirect, Quantity::Total] {
        for e in estimate(&world, &outside, quantity, &settings(64)) {
            assert_eq!(e.mean, [0.0; 3], "{quantity:?}");
        }
    }
    // Inside, the box's walls are lit and light each other.
    let inside = [q([0.5, 0.5, 0.5001], [0.0, 0.0, 1.0])];
    let e = estimate(&world, &inside, Quantity::Indirect, &settings(64));
    assert!(e[0].mean[0] > 0.0);
}

/// Zero-area triangles (a repeated vertex, three collinear vertices)
/// change nothing: they are never hit.
#[test]
fn degenerate_triangles_change_nothing() {
    let d = SceneDir::new();
    let v = [
        [-5.0, -5.0, 0.0],
        [5.0, -5.0, 0.0],
        [5.0, 5.0, 0.0],
        [-5.0, 5.0, 0.0],
        [0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [2.0, 2.0, 0.0],
    ];
    d.ply("clean.ply", &v, &[[0, 1, 2], [0, 2, 3]]);
    d.ply(
        "dirty.ply",
        &v,
        &[[0, 1, 2], [4, 4, 5], [4, 5, 6], [0, 2, 3], [1, 1, 1]],
    );
    d.square("wall.ply", 5.0);
    let scene_of = |mesh: &str| {
        d.scene(&format!(
            "[[object]]\nname = \"floor\"\nmesh = \"{mesh}\"\n\
             [[object]]\nname = \"wall\"\nmesh = \"wall.ply\"\nrotate = [90, 0, 0]\ntranslate = [0, 2, 0]\n\
             [[light]]\ntype = \"rect\"\ncentre = [0, 0, 3]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [5, 5, 5]\n"
        ))
    };
    let pts = [
        q([0.5, 0.5, 0.0], [0.0, 0.0, 1.0]),
        q([1.5, 1.5, 0.0], [0.0, 0.0, 1.0]),
    ];
    let clean = estimate(
        &World::load(&scene_of("clean.ply")).unwrap(),
        &pts,
        Quantity::Total,
        &settings(64),
    );
    let dirty = estimate(
        &World::load(&scene_of("dirty.ply")).unwrap(),
        &pts,
        Quantity::Total,
        &settings(64),
    );
    assert_eq!(clean, dirty);
}

/// A scene moved 1e6 away (every object and light translated alike, as a
/// scene in map coordinates is) traces as the centred one does: the world
/// re-centres before it stores `f32`, so the estimates agree within their
/// noise, and the rays leave their surfaces without hitting them again.
#[test]
fn a_scene_at_1e6_offsets_matches_the_centred_one() {
    let d = SceneDir::new();
    d.cube("cube.ply");
    d.square("floor.ply", 5.0);
    let scene_at = |o: [f64; 3]| {
        d.scene(&format!(
            "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\ntranslate = [{}, {}, {}]\n\
             [[object]]\nname = \"box\"\nmesh = \"cube.ply\"\nscale = 0.5\ntranslate = [{}, {}, {}]\n\
             [[light]]\ntype = \"rect\"\ncentre = [{}, {}, {}]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [5, 5, 5]\n",
            o[0], o[1], o[2], o[0] + 0.5, o[1], o[2], o[0], o[1], o[2] + 2.0
        ))
    };
    let offset = [1.0e6, -2.0e6, 3.0e5];
    let at = |o: [f64; 3]| {
        vec![
            q([o[0] - 0.3, o[1] + 0.2, o[2]], [0.0, 0.0, 1.0]),
            q([o[0] + 0.5, o[1] + 0.25, o[2] + 0.5], [0.0, 0.0, 1.0]),
            q([o[0] + 0.5, o[1] + 0.25, o[2] + 0.2], [-1.0, 0.0, 0.0]),
        ]
    };
    let s = settings(1024);
    let centred = estimate(
        &World::load(&scene_at([0.0; 3])).unwrap(),
        &at([0.0; 3]),
        Quantity::Total,
        &s,
    );
    let far = estimate(
        &World::load(&scene_at(offset)).unwrap(),
        &at(offset),
        Quantity::Total,
        &s,
    );
    for (c, f) in centred.iter().zip(&far) {
        assert!(c.mean[0] > 0.1, "lit: {c:?}");
        for ch in 0..3 {
            let tol = 4.0 * (c.stderr[ch].hypot(f.stderr[ch])) + 1e-3 * c.mean[ch];
            assert!(
                (c.mean[ch] - f.mean[ch]).abs() <= tol,
                "centred {c:?} against 1e6 away {f:?}"
            );
        }
    }
}

/// An albedo-1 closed room lit from inside never converges (its radiance
/// is unbounded): the path length bound stops every path, and the
/// estimate grows with that bound, finite at each.
#[test]
fn albedo_one_in_a_closed_room_is_stopped_by_the_path_length_bound() {
    let d = SceneDir::new();
    d.cube("room.ply");
    let text = |bounces: u32| {
        format!(
            "[[object]]\nname = \"room\"\nmesh = \"room.ply\"\nalbedo = [1, 1, 1]\n\
             [[light]]\ntype = \"point\"\nposition = [0.5, 0.5, 0.5]\nintensity = [1, 1, 1]\n\
             [render]\nmax_bounces = {bounces}\nrr_bounces = 1000\n"
        )
    };
    let pts = [q([0.5, 0.5, 0.0], [0.0, 0.0, 1.0])];
    let mut last = 0.0;
    for bounces in [4, 16, 64] {
        let scene = d.scene(&text(bounces));
        let world = World::load(&scene).unwrap();
        let e = estimate(
            &world,
            &pts,
            Quantity::Indirect,
            &scene.render.with_samples(64),
        );
        let v = e[0].mean[0];
        assert!(
            v.is_finite() && v > last,
            "{bounces} bounces: {v} after {last}"
        );
        last = v;
    }
}

trait WithSamples {
    fn with_samples(self, n: u32) -> Self;
}

impl WithSamples for ivga::light::scene::RenderSettings {
    fn with_samples(mut self, n: u32) -> Self {
        self.samples = n;
        self
    }
}
