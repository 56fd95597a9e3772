//! Headless renders: a bare asset against the CPU appearance renderer's
//! shading of the same camera and lights, and `ivga render`'s outputs and
//! error paths.

use std::path::{Path, PathBuf};
use std::process::Command;

use ivga::format::example::{self, ExampleParams};
use ivga::render::compare::compare;
use ivga::render::gpu::forward::Rendered;
use ivga::render::gpu::render::{draw_with, DrawOptions, Prepared};
use ivga::render::gpu::{FrameOptions, LightMode, SceneData};
use ivga::render::raster::rasterize;
use ivga::render::{Camera, CameraRig, RgbImage};

use super::gpu;

/// A height-field asset (`z = a sin x cos y`, 2 (n-1)^2 triangles with
/// their vertex normals and tiles) written to `dir`.
fn height_field(dir: &Path, side: u32) -> PathBuf {
    let p = ExampleParams {
        mesh_side: side,
        ..ExampleParams::GOLDEN
    };
    let path = dir.join(format!("height-field-{side}.ivga"));
    std::fs::write(&path, example::bytes(&p, None).unwrap()).unwrap();
    path
}

/// The GPU image with coverage as the CPU renderer's images hold it.
fn to_rgb(r: &Rendered) -> RgbImage {
    RgbImage {
        width: r.width,
        height: r.height,
        pixels: r
            .pixels
            .iter()
            .map(|p| (p[3] > 0.5).then_some([p[0], p[1], p[2]]))
            .collect(),
    }
}

/// The CPU appearance renderer and the GPU shade a bare asset alike: the
/// same camera framing (`Camera::fit` of the declared bounds), the same
/// studio rig turned into the world frame, the same vertex normals. Both
/// evaluate `albedo (E / pi + ambient)` in f32 from normals interpolated
/// perspective-correctly and renormalised, so they differ by rounding
/// (relative 1e-6, a ΔE near 1e-4) and, where the GPU's horizon test on
/// the geometric normal drops a light the vertex normal still sees, by
/// that light's `E n.l`, which is small there because `n` and the
/// geometric normal are close on this smooth field. A mean ΔE of 0.05 is
/// far above the rounding and far below what any error of frame, normal
/// or radiometry would give (a light's direction off by one degree alone
/// moves the mean by more than 0.3). Coverage may differ only on the
/// silhouette, where the two rasterisers' tie rules differ. Both sample
/// pixel centres (the GPU's `--supersample 1`).
#[test]
fn a_bare_asset_matches_the_cpu_appearance_shading() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = height_field(dir.path(), 33);
    let (w, h) = (160, 120);
    let view = [0.2, 0.6, -1.0];
    let fov = 30f32.to_radians();
    let data = SceneData::from_asset_along(&path, view, fov, w, h).unwrap();
    let camera = data.default_camera.unwrap();
    let frame = FrameOptions {
        light: LightMode::Direct,
        normal_maps: false,
    };
    let prepared = Prepared {
        data,
        camera,
        load_s: 0.0,
    };
    // The CPU rasteriser samples each pixel's centre: so does the GPU
    // here, without supersampling.
    let one = DrawOptions {
        supersample: 1,
        ..DrawOptions::default()
    };
    let (gpu_image, report) = draw_with(g, prepared, &frame, one).unwrap();

    let asset = ivga::format::open_file(&path).unwrap();
    let meta = asset.metadata().unwrap();
    let mesh = asset.mesh().unwrap();
    let local = |p: [f64; 3]| [0, 1, 2].map(|k| (p[k] - meta.origin[k]) as f32);
    let cpu_camera = Camera::fit(
        local(meta.bounds.min),
        local(meta.bounds.max),
        view,
        fov,
        w,
        h,
    )
    .unwrap();
    let lighting = CameraRig::studio().to_world(&cpu_camera);
    let sampler = ivga::format::tiles::sample::TileSampler::new(&mesh, &[]);
    let normals = rasterize(&mesh, &cpu_camera)
        .unwrap()
        .normals(|t, u, v| sampler.vertex_normal(t, u, v).unwrap_or_default());
    let cpu_image = lighting.shade(&normals);

    let diff = compare(&to_rgb(&gpu_image), &cpu_image).unwrap();
    let s = &diff.stats;
    eprintln!("bare asset against the CPU appearance shading: {s:?}");
    let pixels = u64::from(w * h);
    assert!(s.both > pixels / 8, "the asset covers too little: {s:?}");
    assert_eq!(report.covered_pixels as u64, s.mesh_covered);
    let silhouette = s.only_mesh + s.only_scan;
    assert!(silhouette * 50 < s.both, "coverage differs: {s:?}");
    assert!(
        s.mean < 0.05,
        "mean ΔE {} against the CPU shading: {s:?}",
        s.mean
    );

    // Not blank, not flat: the field's normals tilt by up to atan(0.25)
    // = 14 degrees, which moves the key light's cosine by well over 2%.
    let lum: Vec<f32> = gpu_image
        .pixels
        .iter()
        .filter(|p| p[3] > 0.5)
        .map(|p| p[0] + p[1] + p[2])
        .collect();
    let (lo, hi) = lum
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi > 1.02 * lo && lo > 0.1, "radiance from {lo} to {hi}");
}

fn ivga() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ivga"))
}

fn room() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/room.toml")
}

/// Runs `ivga` with `args`, expecting failure; returns stderr.
fn fails(args: &[&std::ffi::OsStr]) -> String {
    let out = ivga().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "succeeded: {args:?}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// Every refusal comes before a device is needed, with a message naming
/// what was wrong; nothing is written.
#[test]
fn render_refuses_bad_requests_with_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("out.png");
    let os = |s: &str| std::ffi::OsString::from(s);
    let room = room().into_os_string();

    let err = fails(&[
        &os("render"),
        &room,
        &os("--camera"),
        &os("nope"),
        &os("-o"),
        png.as_os_str(),
    ]);
    assert!(
        err.contains("no camera named \"nope\"") && err.contains("main"),
        "{err}"
    );

    let err = fails(&[
        &os("render"),
        &room,
        &os("-o"),
        dir.path().join("out.jpg").as_os_str(),
    ]);
    assert!(err.contains(".exr or .png"), "{err}");

    let bad = dir.path().join("bad.ivga");
    std::fs::write(&bad, b"not an asset at all").unwrap();
    let err = fails(&[&os("render"), bad.as_os_str(), &os("-o"), png.as_os_str()]);
    assert!(err.contains("bad.ivga"), "{err}");

    let asset = height_field(dir.path(), 3);
    let err = fails(&[
        &os("render"),
        asset.as_os_str(),
        &os("--camera"),
        &os("main"),
        &os("-o"),
        png.as_os_str(),
    ]);
    assert!(err.contains("an asset has no cameras"), "{err}");
    assert!(!png.exists());

    // No adapter of that name: the device's error, after the scene was
    // found good.
    let out = ivga()
        .env("IVGA_ADAPTER", "no-such-adapter-anywhere")
        .args([&os("render"), &room, &os("-o"), png.as_os_str()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && !err.contains("panicked"), "{err}");
    assert!(
        err.contains("no GPU adapter found matching IVGA_ADAPTER=\"no-such-adapter-anywhere\""),
        "{err}"
    );
    assert!(!png.exists());

    std::fs::write(&png, b"keep me").unwrap();
    let err = fails(&[&os("render"), &room, &os("-o"), png.as_os_str()]);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&png).unwrap(), b"keep me");
}

/// `ivga render` writes the room as PNG and EXR with the camera's size,
/// replaces a file only with `--force`, and reports in JSON.
#[test]
fn render_writes_png_and_exr_of_a_scene() {
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("room.png");
    let exr = dir.path().join("room.exr");
    for out in [&png, &exr] {
        let o = ivga()
            .arg("render")
            .arg(room())
            .args(["--light", "direct", "--json", "-o"])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(report["width"], 160);
        assert_eq!(report["light"], "direct");
        assert!(report["gpu_memory"]["meshes"].as_u64().unwrap() > 0);
    }
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (160, 160));
    let exr_img = exr::prelude::read_first_rgba_layer_from_file(
        &exr,
        |r, _| vec![[0.0f32; 3]; r.0 * r.1],
        |px: &mut Vec<[f32; 3]>, p, (r, g, b, _): (f32, f32, f32, f32)| {
            px[p.1 * 160 + p.0] = [r, g, b]
        },
    )
    .unwrap();
    let px = &exr_img.layer_data.channel_data.pixels;
    // The sRGB PNG is the EXR's radiance encoded, pixel for pixel.
    for (k, p) in px.iter().enumerate() {
        let want = ivga::render::color::linear_to_srgb8(*p);
        let got = img.as_raw()[3 * k..3 * k + 3].to_vec();
        assert_eq!(got, want.to_vec(), "pixel {k}");
    }
    let o = ivga()
        .arg("render")
        .arg(room())
        .args(["--force", "-q", "--width", "40", "--height", "30", "-o"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(image::open(&png).unwrap().to_rgb8().dimensions(), (40, 30));
}

/// `ivga light SCENE -o LIT --render IMG`: the lighting, then the lit
/// scene rendered as `ivga render LIT/scene.toml -o IMG` renders it (the
/// same pixels), the render's report inside the light's JSON; an image
/// name that cannot be written is refused before any lighting.
#[test]
fn light_renders_what_it_lit_in_one_command() {
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let lit = dir.path().join("lit");
    let png = dir.path().join("lit.png");
    let o = ivga()
        .arg("light")
        .arg(room())
        .arg("-o")
        .arg(&lit)
        .args(["--samples", "4", "--json", "--camera", "main", "--render"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(report["grids"].as_array().is_some_and(|g| !g.is_empty()));
    assert_eq!(report["render"]["light"], "both");
    assert_eq!(report["render"]["width"], 160);
    let again = dir.path().join("again.png");
    let o = ivga()
        .arg("render")
        .arg(lit.join("scene.toml"))
        .args(["--camera", "main", "-q", "-o"])
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (
        image::open(&png).unwrap().to_rgb8(),
        image::open(&again).unwrap().to_rgb8(),
    );
    assert_eq!(a.dimensions(), (160, 160));
    assert!(a.as_raw().iter().any(|&v| v > 16), "a black image");
    assert_eq!(a.as_raw(), b.as_raw());

    let lit2 = dir.path().join("lit2");
    let out = ivga()
        .arg("light")
        .arg(room())
        .arg("-o")
        .arg(&lit2)
        .args(["--samples", "4", "--render"])
        .arg(dir.path().join("lit.txt"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("expected an image name ending in .exr or .png"),
        "{err}"
    );
    assert!(!lit2.exists(), "lit before the image name was checked");
}
