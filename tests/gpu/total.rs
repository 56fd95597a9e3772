//! The GPU's whole image (`ivga render --light both`: direct light, the
//! grids' indirect light, emitters seen directly) against the CPU
//! reference of the same total (`ivga reference --camera main --quantity
//! total --grids LIT`: direct light path traced, the rest from the same
//! grids), on the room fixture with a floating panel, lit by `ivga light`.

use std::path::PathBuf;
use std::sync::OnceLock;

use ivga::light::grid::Lookup;
use ivga::light::integrator::{self, Image, Quantity};
use ivga::light::lit;
use ivga::light::{Scene, World};
use ivga::render::compare::compare;
use ivga::render::gpu::render::{draw_with, prepare, DrawOptions, RenderOptions, View};
use ivga::render::gpu::{FrameOptions, LightMode};
use ivga::render::RgbImage;

use super::gpu;
use super::indirect::light_variant;

/// The room fixture (walls, the box, the rectangle light) with a square
/// panel (the floor's mesh, 0.3 m) floating at 0.45 m above the box, lit
/// at 16 paths a vertex: the panel casts a penumbra on the box and the
/// floor. The box, a mesh turned into an asset by `ivga light`, has vertex
/// normals smoothed across its edges but no tiles: the GPU shades it with
/// its geometric normals, as the path tracer does (src/render/gpu/scene.rs).
/// Returns the lit scene.
fn lit_panel_room() -> &'static (tempfile::TempDir, PathBuf) {
    static ROOM: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    ROOM.get_or_init(|| {
        let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes");
        let room = std::fs::read_to_string(format!("{fixtures}/room.toml")).unwrap();
        let light = room.find("[[light]]").unwrap();
        let panel = "[[object]]\nname = \"panel\"\nmesh = \"floor.ply\"\nscale = 0.3\n\
                     translate = [0.35, 0.4, 0.45]\nalbedo = [0.7, 0.7, 0.7]\ntwo_sided = true\n\n";
        let text = format!("{}{panel}{}", &room[..light], &room[light..])
            .replace("mesh = \"", &format!("mesh = \"{fixtures}/"));
        light_variant("panel", text, 16)
    })
}

fn all_covered(img: &Image) -> RgbImage {
    RgbImage {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|&p| Some(p)).collect(),
    }
}

/// The gate for the renderer against its CPU reference: mean ΔE
/// 1976 at most 1. The two halves are tested apart (tests/gpu/direct.rs:
/// the direct light against the path tracer's; tests/gpu/indirect.rs: the
/// grids' light against the CPU's lookups, within f16 and filter
/// rounding); in the sum a pixel's relative error is at most the larger of
/// its halves', so the total stays within what each half is held to.
/// Both sides read the same grids ([`lit_panel_room`]: their noise is
/// common); the reference traces the direct light at 64 paths a pixel (its
/// noise a few hundredths of a ΔE on the walls, tests/gpu/direct.rs) and
/// averages jittered samples over each pixel, as the GPU's default 2 x 2
/// supersampling does; the panel's penumbra is the default 9 sub-patches'.
#[test]
fn the_lit_rooms_whole_image_matches_the_cpu_reference_within_one_delta_e() {
    let Some(g) = gpu() else { return };
    let (_dir, path) = lit_panel_room();
    let scene = Scene::load(path).unwrap();
    let world = World::load(&scene).unwrap();
    let grids = lit::load_grids(&scene).unwrap();
    let mut settings = scene.render;
    settings.samples = 64;
    let camera = scene.camera("main").unwrap();
    let (cpu, _) = integrator::render_with(
        &world,
        camera,
        Quantity::Total,
        &settings,
        Some(&grids),
        Lookup::default(),
        &|_| {},
    );
    let o = RenderOptions {
        input: path.clone(),
        view: View::Named("main".into()),
        width: None,
        height: None,
        fov_deg: None,
        frame: FrameOptions {
            light: LightMode::Both,
            normal_maps: false,
        },
    };
    let (image, report) =
        draw_with(g, prepare(&o).unwrap(), &o.frame, DrawOptions::default()).unwrap();
    let stats = compare(&all_covered(&image.to_image()), &all_covered(&cpu))
        .unwrap()
        .stats;
    eprintln!(
        "lit panel room, --light both against --quantity total --grids, {} area samples, {}x{} supersampling: {stats:?}",
        report.area_shadow_samples, report.supersample, report.supersample
    );
    assert!(
        stats.mean <= 1.0,
        "mean ΔE {} against the CPU reference: {stats:?}",
        stats.mean
    );
}
