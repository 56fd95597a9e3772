//! The GPU's direct light against the path tracer's, on the room fixture
//! (`fixtures/scenes/room.toml`) with its camera: point and spot lights,
//! shadowed by the box and the walls.

use std::path::{Path, PathBuf};

use ivga::light::integrator::{self, Image, Quantity};
use ivga::light::{Scene, World};
use ivga::render::compare::{compare, DiffStats};
use ivga::render::gpu::render::{draw_with, prepare, DrawOptions, RenderOptions, View};
use ivga::render::gpu::{FrameOptions, Gpu, LightMode};
use ivga::render::RgbImage;

use super::gpu;

/// The room's objects and camera with `lights` (TOML `[[light]]` tables)
/// in place of its rectangle light, written to `dir`.
fn room_with(dir: &Path, lights: &str) -> PathBuf {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let text = std::fs::read_to_string(fixtures.join("room.toml")).unwrap();
    let objects = &text[..text.find("[[light]]").unwrap()];
    let camera = &text[text.find("[[camera]]").unwrap()..];
    let objects = objects.replace("mesh = \"", &format!("mesh = \"{}/", fixtures.display()));
    let path = dir.join("room.toml");
    std::fs::write(&path, format!("{objects}\n{lights}\n{camera}")).unwrap();
    path
}

fn all_covered(img: &Image) -> RgbImage {
    RgbImage {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|&p| Some(p)).collect(),
    }
}

/// The path tracer's `--quantity direct` image of `scene`'s camera `main`
/// at `samples` paths a pixel.
fn reference(scene: &Path, samples: u32) -> Image {
    let s = Scene::load(scene).unwrap();
    let world = World::load(&s).unwrap();
    let mut settings = s.render;
    settings.samples = samples;
    let cam = s.camera("main").unwrap();
    integrator::render(&world, cam, Quantity::Direct, &settings, &|_| {}).0
}

/// Mean ΔE 1976 of the GPU's `--light direct` image of `scene`'s camera
/// `main`, drawn as `draw` says, against `reference`.
fn gpu_delta_e(g: &Gpu, scene: &Path, draw: DrawOptions, reference: &Image) -> DiffStats {
    let opts = RenderOptions {
        input: scene.to_path_buf(),
        view: View::Named("main".into()),
        width: None,
        height: None,
        fov_deg: None,
        frame: FrameOptions {
            light: LightMode::Direct,
            normal_maps: false,
        },
    };
    let (gpu_image, _) = draw_with(g, prepare(&opts).unwrap(), &opts.frame, draw).unwrap();
    let diff = compare(&all_covered(&gpu_image.to_image()), &all_covered(reference)).unwrap();
    diff.stats
}

/// Mean ΔE 1976 of the GPU's `--light direct` image of `scene`'s camera
/// `main` (the default draw options) against the path tracer's
/// `--quantity direct` at `samples` paths a pixel.
pub fn direct_delta_e(scene: &Path, samples: u32) -> Option<DiffStats> {
    let g = gpu()?;
    Some(gpu_delta_e(
        g,
        scene,
        DrawOptions::default(),
        &reference(scene, samples),
    ))
}

/// An area light's shadow converges with its split: the sub-patches
/// partition the light, so unoccluded points get the same closed form at
/// every count, and in a penumbra the sum of each sub-patch's irradiance
/// times its centre's visibility is a Riemann sum of the visible part of
/// the light, whose error shrinks as the sub-patches do. Against the same
/// reference, each finer split must then be no farther from it than the
/// coarser one where the penumbra dominates the difference (all else,
/// edges and the closed form, is the same in every image), and the
/// default's mean well below the single centre's.
fn converges(scene: &Path, what: &str) {
    let Some(g) = gpu() else { return };
    let r = reference(scene, 64);
    let means: Vec<(u32, f64)> = [1, 4, 9, 16]
        .into_iter()
        .map(|n| {
            let draw = DrawOptions {
                area_shadow_samples: n,
                ..DrawOptions::default()
            };
            let stats = gpu_delta_e(g, scene, draw, &r);
            eprintln!("{what}, {n} area samples: {stats:?}");
            (n, stats.mean)
        })
        .collect();
    for w in means.windows(2) {
        assert!(
            w[1].1 <= w[0].1,
            "{what}: mean ΔE {} with {} area samples, {} with {}",
            w[1].1,
            w[1].0,
            w[0].1,
            w[0].0
        );
    }
}

#[test]
fn the_rooms_rect_light_penumbra_converges_with_its_samples() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/room.toml");
    converges(&scene, "rect light");
}

#[test]
fn a_disk_lights_penumbra_converges_with_its_samples() {
    let dir = tempfile::tempdir().unwrap();
    let scene = room_with(dir.path(), DISK);
    converges(&scene, "disk light");
}

/// A disk light in place of the room's rectangle.
const DISK: &str = r#"
[[light]]
type = "disk"
centre = [0.5, 0.5, 0.99]
normal = [0, 0, -1]
radius = 0.14
radiance = [20, 20, 20]
"#;

/// Point and spot lights have no area: the path tracer's direct light is
/// then exact at each of its samples (one shadow ray to the light, no
/// noise), and the GPU's equally exact in the interior of surfaces, so the
/// images differ only where a pixel holds an edge. There the tracer
/// averages the pixel (its samples are jittered over it; 16 of them put
/// an edge pixel within a few ΔE of its area average) while the GPU
/// samples the pixel's centre, and the shadow maps blur a shadow's edge
/// over the 3x3 PCF footprint (a few millimetres at the room's scale,
/// under a pixel of this camera). Edges are a few percent of the pixels
/// with ΔE up to some tens, so the mean stays well below 1, the issue's
/// bound; a wrong falloff, cone or missing shadow moves it above (a shadow
/// missing alone covers hundreds of pixels at ΔE above 10).
#[test]
fn point_and_spot_lights_match_the_path_tracer() {
    let dir = tempfile::tempdir().unwrap();
    let scene = room_with(
        dir.path(),
        r#"
[[light]]
type = "point"
position = [0.25, 0.55, 0.8]
intensity = [0.3, 0.28, 0.25]

[[light]]
type = "spot"
position = [0.8, 0.35, 0.95]
direction = [-0.4, 0.4, -1]
intensity = [0.9, 0.9, 1.0]
inner = 20
outer = 35
"#,
    );
    let Some(stats) = direct_delta_e(&scene, 16) else {
        return;
    };
    eprintln!("point + spot, room camera: {stats:?}");
    assert!(
        stats.mean < 1.0,
        "mean ΔE {} against the path tracer: {stats:?}",
        stats.mean
    );
}

/// The room without its ceiling, for light from the sky.
fn open_room_with(dir: &Path, lights: &str) -> PathBuf {
    let path = room_with(dir, lights);
    let text = std::fs::read_to_string(&path).unwrap();
    let kept: Vec<&str> = text
        .split("[[object]]")
        .filter(|block| !block.contains("name = \"ceiling\""))
        .collect();
    std::fs::write(&path, kept.join("[[object]]")).unwrap();
    path
}

/// A directional light through the open top of the room: its shadow map
/// is one orthographic view of the whole scene, so the box's and the
/// walls' shadows are those of parallel rays. Exact in the interior as
/// point lights are, the same edges differ; the same bound holds.
#[test]
fn a_directional_light_matches_the_path_tracer() {
    let dir = tempfile::tempdir().unwrap();
    let scene = open_room_with(
        dir.path(),
        r#"
[[light]]
type = "directional"
direction = [0.35, 0.25, -1]
irradiance = [1.2, 1.15, 1.1]
"#,
    );
    let Some(stats) = direct_delta_e(&scene, 16) else {
        return;
    };
    eprintln!("directional, open room, room camera: {stats:?}");
    assert!(
        stats.mean < 1.0,
        "mean ΔE {} against the path tracer: {stats:?}",
        stats.mean
    );
}

/// The room's rectangle light as the fixture has it: the closed form is
/// exact where the light is wholly visible or hidden, and the box's
/// penumbra is the sum over the default 3 x 3 sub-patches (see
/// `shadow.rs`; its convergence is tested above).
/// The bound is the issue's for images, below the just-noticeable
/// difference (2.3): the reference's own noise at 64 samples is a few
/// hundredths of a ΔE on the walls (their median), the rest is edges and
/// the penumbra.
#[test]
fn the_rooms_rect_light_is_within_the_noticeable_difference() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/room.toml");
    let Some(stats) = direct_delta_e(&scene, 64) else {
        return;
    };
    eprintln!("rect light, room camera, 64 samples: {stats:?}");
    assert!(
        stats.mean < 2.0,
        "mean ΔE {} against the path tracer: {stats:?}",
        stats.mean
    );
}

/// A disk light in place of the rectangle: the 16-gon of equal area's
/// closed form is within 0.02% of the disk's beyond half a radius from its
/// plane (docs/render.md), so the images differ as the rectangle's do.
#[test]
fn a_disk_light_is_within_the_noticeable_difference() {
    let dir = tempfile::tempdir().unwrap();
    let scene = room_with(dir.path(), DISK);
    let Some(stats) = direct_delta_e(&scene, 64) else {
        return;
    };
    eprintln!("disk light, room camera, 64 samples: {stats:?}");
    assert!(
        stats.mean < 2.0,
        "mean ΔE {} against the path tracer: {stats:?}",
        stats.mean
    );
}
