//! Irradiance Vector Grids: the estimator against closed forms, the
//! validity rule, frames far from the origin, 2D against 3D, the lit
//! folder end to end (`ivga light`, `ivga query --irradiance`).

mod common;
mod light_support;

use glam::{DVec3, Vec3};
use ivga::light::grid::{Frame, Lookup, Validity};
use ivga::light::precompute::{self, GridParams};
use ivga::light::{lit, Scene, World};

use common::{ivga, ok_json};
use light_support::*;

fn params(samples: u32) -> GridParams {
    GridParams {
        samples,
        ..GridParams::default()
    }
}

/// Under a constant environment of radiance L, with nothing in the way,
/// `E_d = ∫_{H(d)} L ω dω = π L d` for each of the six directions.
#[test]
fn constant_environment_gives_pi_l_along_each_direction() {
    let d = SceneDir::new();
    d.square("speck.ply", 0.001);
    let scene = d.scene(
        "[[object]]\nname = \"speck\"\nmesh = \"speck.ply\"\ntranslate = [0, 0, -1000]\n\
         [[light]]\ntype = \"sky\"\nradiance = [1, 2, 3]\n",
    );
    let world = World::load(&scene).unwrap();
    let frame = Frame {
        origin: DVec3::ZERO,
        axes: [DVec3::X, DVec3::Y, DVec3::Z],
        spacing: [1.0; 3],
        dims: [1, 1, 1],
    };
    let p = world.to_local([0.0, 0.0, 0.0]);
    let v = precompute::vertex(&world, &frame, p, Vec3::Z, &params(4096), 7);
    assert!(!v.inside);
    for dir in 0..6 {
        let want = ivga::light::grid::direction(dir);
        for (c, l) in [1.0f32, 2.0, 3.0].iter().enumerate() {
            let got = v.vectors[dir][c];
            let err =
                (got - want * (std::f32::consts::PI * l)).length() / (std::f32::consts::PI * l);
            assert!(
                err < 0.01,
                "direction {dir}, channel {c}: {got} against pi L d (error {err})"
            );
        }
    }
}

/// The room's floor grid has vertices under the box (inside it: their
/// rays meet the box's inner faces); leaving them out keeps the floor
/// beside the box as bright as the path tracer says, where interpolating
/// them darkens it.
#[test]
fn invalid_vertices_under_a_box_do_not_darken_the_floor_beside_it() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/room.toml"
    )))
    .unwrap();
    let world = World::load(&scene).unwrap();
    // Exact per-vertex values: no dilation, so that interpolating every
    // vertex shows what invalid ones do.
    let p = GridParams {
        dilate: false,
        ..params(512)
    };
    let plans = precompute::plan(&world, &scene, &p).unwrap();
    let floor = scene
        .objects
        .iter()
        .position(|o| o.name == "floor")
        .unwrap();
    let plan = plans[floor].as_ref().unwrap();
    assert!(
        plan.frame.is_planar(),
        "the floor is quasi-planar: a 2D grid"
    );
    let (grid, report) = precompute::compute(&world, &scene, plan, &p, 0, &|_| {}).unwrap();
    assert!(
        report.invalid > 0,
        "vertices under the box are invalid: {report:?}"
    );
    // Floor points just outside the box's four sides (the box: a 0.3 m
    // cube turned 20 degrees about z at (0.55, 0.45)).
    let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
    let corner = DVec3::new(0.55, 0.45, 0.0);
    let ex = DVec3::new(c, s, 0.0) * 0.3;
    let ey = DVec3::new(-s, c, 0.0) * 0.3;
    let gap = 0.012;
    let mut pts = Vec::new();
    for t in [0.25, 0.5, 0.75] {
        pts.push(corner + ex * t - ey.normalize() * gap);
        pts.push(corner + ey * t - ex.normalize() * gap);
        pts.push(corner + ex + ey * t + ex.normalize() * gap);
        pts.push(corner + ey + ex * t + ey.normalize() * gap);
    }
    let queries: Vec<_> = pts
        .iter()
        .map(|p| q(p.to_array(), [0.0, 0.0, 1.0]))
        .collect();
    let reference = estimate(
        &world,
        &queries,
        ivga::light::Quantity::Grid,
        &settings(4096),
    );
    let lum = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let (mut kept, mut naive) = (0.0, 0.0);
    for (p, r) in pts.iter().zip(&reference) {
        let want = lum(r.mean);
        let e1 = grid
            .irradiance_with(*p, DVec3::Z, Lookup::default())
            .irradiance
            .map(f64::from);
        let e2 = grid
            .irradiance_with(
                *p,
                DVec3::Z,
                Lookup {
                    validity: Validity::Ignore,
                    ..Lookup::default()
                },
            )
            .irradiance
            .map(f64::from);
        kept += ((lum(e1) - want) / want).powi(2);
        naive += ((lum(e2) - want) / want).powi(2);
    }
    let (kept, naive) = (
        (kept / pts.len() as f64).sqrt(),
        (naive / pts.len() as f64).sqrt(),
    );
    eprintln!(
        "floor beside the box: relative RMS {kept:.4} with the validity rule, {naive:.4} without"
    );
    assert!(kept < 0.12, "with the validity rule: {kept}");
    assert!(naive > 1.5 * kept, "without it: {naive} against {kept}");
}

/// A scene moved 1e6 away lights as the centred one: grids are placed in
/// `f64` scene coordinates and sampled in the world's re-centred frame.
#[test]
fn grids_1e6_away_equal_the_centred_ones() {
    let d = SceneDir::new();
    d.cube("cube.ply");
    d.square("floor.ply", 2.0);
    let scene_at = |o: [f64; 3]| {
        d.scene(&format!(
            "[[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\ntranslate = [{}, {}, {}]\ngrid = {{ kind = \"2d\", resolution = [9, 9, 1] }}\n\
             [[object]]\nname = \"box\"\nmesh = \"cube.ply\"\nscale = 0.5\ntranslate = [{}, {}, {}]\ngrid = {{ resolution = [5, 5, 5] }}\n\
             [[light]]\ntype = \"rect\"\ncentre = [{}, {}, {}]\nedge1 = [1, 0, 0]\nedge2 = [0, -1, 0]\nradiance = [5, 5, 5]\n",
            o[0], o[1], o[2], o[0] + 0.3, o[1], o[2], o[0], o[1], o[2] + 2.0
        ))
    };
    let offset = [1.0e6, -2.0e6, 3.0e5];
    let grids = |o: [f64; 3]| {
        let scene = scene_at(o);
        let world = World::load(&scene).unwrap();
        let p = params(256);
        precompute::plan(&world, &scene, &p)
            .unwrap()
            .iter()
            .map(|plan| {
                precompute::compute(&world, &scene, plan.as_ref().unwrap(), &p, 0, &|_| {})
                    .unwrap()
                    .0
            })
            .collect::<Vec<_>>()
    };
    let centred = grids([0.0; 3]);
    let far = grids(offset);
    let at = |o: [f64; 3], p: [f64; 3]| DVec3::new(o[0] + p[0], o[1] + p[1], o[2] + p[2]);
    for (g0, g1) in centred.iter().zip(&far) {
        assert_eq!(g0.valid, g1.valid);
        for p in [[-0.5, 0.4, 0.0], [0.9, -1.2, 0.0], [0.55, 0.25, 0.5]] {
            for n in [DVec3::Z, DVec3::X, DVec3::new(0.3, -0.5, 0.8).normalize()] {
                let a = g0.irradiance(at([0.0; 3], p), n).irradiance;
                let b = g1.irradiance(at(offset, p), n).irradiance;
                for c in 0..3 {
                    assert!(
                        (a[c] - b[c]).abs() <= 0.02 * a[c].max(0.05),
                        "{p:?} {n}: {a:?} against {b:?}"
                    );
                }
            }
        }
    }
}

/// A flat plate lit by a sky and a rectangle light: its 2D grid and a 3D
/// grid over it give the same irradiance at its surface points, within
/// the grids' Monte Carlo noise and their different interpolation (8%).
#[test]
fn a_2d_grid_on_a_plane_matches_a_3d_grid() {
    let d = SceneDir::new();
    d.square("plate.ply", 1.0);
    d.square("wall.ply", 1.0);
    let scene_with = |kind: &str| {
        d.scene(&format!(
            "[[object]]\nname = \"plate\"\nmesh = \"plate.ply\"\ngrid = {{ kind = \"{kind}\", cell = 0.2 }}\n\
             [[object]]\nname = \"wall\"\nmesh = \"wall.ply\"\nrotate = [90, 0, 0]\ntranslate = [0, 1, 1]\nalbedo = [0.9, 0.3, 0.2]\n\
             [[light]]\ntype = \"sky\"\nradiance = [0.2, 0.2, 0.3]\n\
             [[light]]\ntype = \"rect\"\ncentre = [0, -0.5, 1.5]\nedge1 = [0.5, 0, 0]\nedge2 = [0, -0.5, 0]\nradiance = [20, 20, 20]\n"
        ))
    };
    let grid_of = |kind: &str| {
        let scene = scene_with(kind);
        let world = World::load(&scene).unwrap();
        let p = params(1024);
        let plan = precompute::plan(&world, &scene, &p)
            .unwrap()
            .remove(0)
            .unwrap();
        assert_eq!(plan.frame.is_planar(), kind == "2d");
        precompute::compute(&world, &scene, &plan, &p, 0, &|_| {})
            .unwrap()
            .0
    };
    let g2 = grid_of("2d");
    let g3 = grid_of("3d");
    for p in [
        [-0.5, -0.5, 0.0],
        [0.3, 0.1, 0.0],
        [0.7, 0.6, 0.0],
        [0.0, 0.0, 0.0],
    ] {
        let p = DVec3::from(p);
        let a = g2.irradiance(p, DVec3::Z).irradiance;
        let b = g3.irradiance(p, DVec3::Z).irradiance;
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 0.08 * a[c].max(b[c]),
                "{p}: 2D {a:?} against 3D {b:?}"
            );
        }
    }
}

#[test]
fn a_grid_beyond_the_memory_budget_is_refused_with_its_size() {
    let d = SceneDir::new();
    d.cube("cube.ply");
    let scene = d.scene(
        "[[object]]\nname = \"box\"\nmesh = \"cube.ply\"\ngrid = { resolution = [400, 400, 400] }\n\
         [[light]]\ntype = \"sky\"\nradiance = [1, 1, 1]\n",
    );
    let world = World::load(&scene).unwrap();
    let e = precompute::plan(&world, &scene, &params(16))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("400 x 400 x 400") && e.contains("MiB") && e.contains("budget"),
        "{e}"
    );
}

#[test]
fn grids_are_bit_identical_whatever_the_thread_count() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/room.toml"
    )))
    .unwrap();
    let world = World::load(&scene).unwrap();
    let p = params(16);
    let plans = precompute::plan(&world, &scene, &p).unwrap();
    let bx = scene.objects.iter().position(|o| o.name == "box").unwrap();
    let plan = plans[bx].as_ref().unwrap();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                precompute::compute(&world, &scene, plan, &p, 3, &|_| {})
                    .unwrap()
                    .0
            })
    };
    assert_eq!(run(1), run(2));
}

/// `ivga light` writes a lit folder whose assets verify and whose grids
/// `ivga query --irradiance` reads; the input is untouched and an existing
/// output is kept without --force; one sample per vertex still works.
#[test]
fn light_writes_a_lit_folder_that_query_reads() {
    let d = SceneDir::new();
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes/room.toml");
    let before = std::fs::read(room).unwrap();
    let out = d.path("lit");
    let out_s = out.to_str().unwrap();
    let r = ivga(&["--json", "light", room, "-o", out_s, "--samples", "1"]);
    let j = ok_json(&r);
    assert_eq!(j["grids"].as_array().unwrap().len(), 7, "{j}");
    assert_eq!(std::fs::read(room).unwrap(), before);
    for entry in std::fs::read_dir(&out).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) == Some("ivga") {
            let v = ivga(&["verify", p.to_str().unwrap()]);
            assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
        }
    }
    let again = ivga(&["light", room, "-o", out_s]);
    assert_eq!(again.status.code(), Some(1));
    let pts = d.path("p.csv");
    std::fs::write(&pts, "floor,0.2,0.2,0,0,0,1\n0.5,0.999,0.5,0,-1,0\n").unwrap();
    let r = ivga(&[
        "query",
        out_s,
        "--irradiance",
        "--points",
        pts.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "object_given,x,y,z,nx,ny,nz,object,kind,all_valid,E_r,E_g,E_b"
    );
    // The second row names no object: the nearest surface, the back wall.
    assert!(
        lines[2].starts_with(",0.5,0.999,0.5,0,-1,0,back,2d,"),
        "{}",
        lines[2]
    );
    for l in &lines[1..] {
        let e: Vec<f64> = l.rsplit(',').take(3).map(|c| c.parse().unwrap()).collect();
        assert!(e.iter().all(|x| x.is_finite() && *x >= 0.0), "{l}");
    }
    // --json: the same rows as JSON objects.
    let r = ivga(&[
        "--json",
        "query",
        out_s,
        "--irradiance",
        "--points",
        pts.to_str().unwrap(),
    ]);
    let j = ok_json(&r);
    assert_eq!(j.as_array().unwrap().len(), 2);
    assert_eq!(j[1]["object"], "back");
    assert!(j[0]["E_g"].as_f64().unwrap() >= 0.0);
    // The lit scene loads back with every grid.
    let scene = Scene::load(&lit::scene_path(&out)).unwrap();
    assert!(lit::load_grids(&scene).unwrap().iter().all(|g| g.is_some()));
}

/// Light leaking through a thin wall: two closed rooms side by side share
/// one floor object (one 2D grid) and are parted by a wall at x = 0; the
/// light is in the left room, so the right room is black. A floor point
/// of the right room whose cell has a corner across the wall reads that
/// corner's light (the interpolation knows nothing of the wall: the
/// corner is valid, it just lies in another room); beyond one cell from
/// the wall no corner does, and the leak is gone.
#[test]
fn light_leaks_through_a_thin_wall_only_within_one_cell() {
    let d = SceneDir::new();
    let quad = |name: &str, a: [f64; 3], b: [f64; 3], c: [f64; 3], e: [f64; 3]| {
        d.ply(name, &[a, b, c, e], &[[0, 1, 2], [0, 2, 3]]);
    };
    // The two rooms: x in [-2, 2], y in [-1, 1], z in [0, 2], every face
    // towards the inside; the parting wall is two-sided.
    quad(
        "floor.ply",
        [-2.0, -1.0, 0.0],
        [2.0, -1.0, 0.0],
        [2.0, 1.0, 0.0],
        [-2.0, 1.0, 0.0],
    );
    quad(
        "ceiling.ply",
        [-2.0, -1.0, 2.0],
        [-2.0, 1.0, 2.0],
        [2.0, 1.0, 2.0],
        [2.0, -1.0, 2.0],
    );
    quad(
        "south.ply",
        [-2.0, -1.0, 0.0],
        [-2.0, -1.0, 2.0],
        [2.0, -1.0, 2.0],
        [2.0, -1.0, 0.0],
    );
    quad(
        "north.ply",
        [-2.0, 1.0, 0.0],
        [2.0, 1.0, 0.0],
        [2.0, 1.0, 2.0],
        [-2.0, 1.0, 2.0],
    );
    quad(
        "west.ply",
        [-2.0, -1.0, 0.0],
        [-2.0, 1.0, 0.0],
        [-2.0, 1.0, 2.0],
        [-2.0, -1.0, 2.0],
    );
    quad(
        "east.ply",
        [2.0, -1.0, 0.0],
        [2.0, -1.0, 2.0],
        [2.0, 1.0, 2.0],
        [2.0, 1.0, 0.0],
    );
    quad(
        "part.ply",
        [0.0, -1.0, 0.0],
        [0.0, -1.0, 2.0],
        [0.0, 1.0, 2.0],
        [0.0, 1.0, 0.0],
    );
    let mut text = String::new();
    for name in ["floor", "ceiling", "south", "north", "west", "east", "part"] {
        let grid = if name == "floor" {
            "grid = { kind = \"2d\", resolution = [33, 17, 1] }\n"
        } else {
            "grid = { kind = \"none\" }\n"
        };
        text.push_str(&format!("[[object]]\nname = \"{name}\"\nmesh = \"{name}.ply\"\nalbedo = [0.7, 0.7, 0.7]\n{grid}\n"));
    }
    text.push_str("[[light]]\ntype = \"rect\"\ncentre = [-1, 0, 1.99]\nedge1 = [0.5, 0, 0]\nedge2 = [0, -0.5, 0]\nradiance = [20, 20, 20]\n");
    let scene = d.scene(&text);
    let world = World::load(&scene).unwrap();
    let p = params(256);
    let plan = precompute::plan(&world, &scene, &p)
        .unwrap()
        .remove(0)
        .unwrap();
    let (grid, _) = precompute::compute(&world, &scene, &plan, &p, 0, &|_| {}).unwrap();
    let cell = grid.frame.spacing[0];
    let lit = grid
        .irradiance(DVec3::new(-1.0, 0.3, 0.0), DVec3::Z)
        .irradiance[0];
    assert!(lit > 0.1, "the lit room's floor: {lit}");
    let mut leak_near = 0.0f32;
    for k in [0.25, 0.5, 0.75, 1.5, 2.0, 3.0] {
        let x = k * cell;
        let e = grid
            .irradiance(DVec3::new(x, 0.3, 0.0), DVec3::Z)
            .irradiance[0];
        eprintln!("dark room's floor {x:.3} from the wall ({k} cells): {e:.4} W/m^2 ({:.1}% of the lit room's {lit:.3})", 100.0 * e / lit);
        if k < 1.0 {
            leak_near = leak_near.max(e);
        } else {
            assert!(
                e < 1e-3 * lit,
                "{k} cells from the wall: {e} (lit room {lit})"
            );
        }
    }
    // The leak is there within a cell (what the interpolation does about
    // it: nothing; it is bounded by the cell size).
    assert!(leak_near > 0.0);
    // The path tracer: the dark room is black everywhere.
    let r = estimate(
        &world,
        &[q([0.5 * cell, 0.3, 0.0], [0.0, 0.0, 1.0])],
        ivga::light::Quantity::Grid,
        &settings(256),
    );
    assert_eq!(r[0].mean, [0.0; 3]);
}

/// An asset's chunks reach the lit folder as they were stored (the tiles
/// are copied, not decoded and compressed again), its old grids give way
/// to the new one, and its META records the light stage's parameters.
#[test]
fn lighting_an_asset_copies_its_tiles_verbatim() {
    let d = SceneDir::new();
    let asset = d.statue_asset("statue.ivga");
    d.square("floor.ply", 2.0);
    let scene = d.path("scene.toml");
    std::fs::write(
        &scene,
        format!(
            "[[object]]\nname = \"statue\"\nasset = \"{}\"\ntranslate = [0, 0, 0.97]\n\
             [[object]]\nname = \"floor\"\nmesh = \"floor.ply\"\n\
             [[light]]\ntype = \"sky\"\nradiance = [1, 1, 1]\n",
            asset.display()
        ),
    )
    .unwrap();
    let out = d.path("lit");
    let r = ivga(&[
        "-q",
        "light",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--samples",
        "4",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let before = ivga::format::open_file(&asset).unwrap();
    let after = ivga::format::open_file(&out.join("statue.ivga")).unwrap();
    let pages = before.tile_pages();
    assert!(!pages.is_empty());
    assert_eq!(after.tile_pages(), pages);
    let stored = |a: &ivga::format::Asset<ivga::format::FileSource>,
                  kind: ivga::format::ChunkKind| {
        a.toc()
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| a.stored_bytes(e).unwrap())
            .collect::<Vec<_>>()
    };
    for kind in [
        ivga::format::ChunkKind::TilePage,
        ivga::format::ChunkKind::Mesh,
    ] {
        assert_eq!(stored(&before, kind), stored(&after, kind), "{kind:?}");
    }
    assert_eq!(after.grids3().len() + after.grids2().len(), 1);
    assert!(after.metadata().unwrap().params["light"]["samples"] == 4);
    assert!(after.verify().is_empty());
}
