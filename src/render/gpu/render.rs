//! One headless render of a scene file or a bare asset: `ivga render` as a
//! library call.
//!
//! Input: [`RenderOptions`] (the file, the view, the size, what to shade)
//! and an opened [`Gpu`]. Output: the [`Rendered`] image and a
//! [`RenderReport`] (adapter, size, timings, device memory by kind).
//! Everything that can be refused (an unknown camera, a view the file
//! cannot have) is refused before the objects are loaded. Memory: the
//! scene's (see [`super::scene`]) plus the forward pass's targets. Runs on
//! the calling thread.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::Error;
use crate::light::Scene;
use crate::render::gpu::device::{Gpu, GpuError};
use crate::render::gpu::forward::{ForwardPass, FrameOptions, Rendered, StandIns};
use crate::render::gpu::indirect::{Indirect, IndirectOptions};
use crate::render::gpu::scene::{GpuScene, SceneData, ASSET_FOV_DEG};
use crate::render::gpu::shadow::{self, ShadowMaps};
use crate::render::Camera;

/// Where the camera stands.
#[derive(Debug, Clone, PartialEq)]
pub enum View {
    /// A scene's first camera; the framing camera of a bare asset.
    Default,
    /// The scene's camera of this name.
    Named(String),
    /// From `from` towards `at`, scene (or asset) coordinates.
    LookAt { from: [f64; 3], at: [f64; 3] },
}

/// What `ivga render` takes.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// A scene (`.toml`) or an asset (`.ivga`).
    pub input: PathBuf,
    pub view: View,
    /// Image size; each defaults to the scene camera's, else 512.
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// Vertical field of view (degrees) for [`View::LookAt`]; defaults to
    /// the scene's first camera's, else 30 (an asset's).
    pub fov_deg: Option<f32>,
    pub frame: FrameOptions,
}

/// Device memory by what it holds, bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct GpuMemory {
    /// Vertices, object uniforms and lights.
    pub meshes: u64,
    /// The lights' shadow maps and their matrices.
    pub shadows: u64,
    /// The irradiance grid atlas.
    pub grids: u64,
    /// Resident normal-map tile pages.
    pub tiles: u64,
    /// Colour, depth and readback targets of one frame.
    pub targets: u64,
}

/// What a render did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RenderReport {
    pub input: PathBuf,
    pub adapter: String,
    pub width: u32,
    pub height: u32,
    pub objects: usize,
    pub triangles: u64,
    pub lights: usize,
    /// Lights the renderer does not shade directly (their kinds).
    pub unshaded_lights: Vec<&'static str>,
    pub grids: usize,
    pub covered_pixels: usize,
    pub load_s: f64,
    pub upload_s: f64,
    pub compile_s: f64,
    /// Drawing the shadow maps.
    pub shadow_s: f64,
    /// Drawing and reading the image back.
    pub render_s: f64,
    pub gpu_memory: GpuMemory,
}

/// The default edge of an image without a camera to take it from.
pub const DEFAULT_EDGE: u32 = 512;

/// A scene or asset loaded on the host, with the camera asked for: what
/// [`draw`] needs, ready before any device is opened.
pub struct Prepared {
    pub data: SceneData,
    pub camera: Camera,
    pub load_s: f64,
}

/// Loads `o.input` and places the camera, refusing a view the file cannot
/// have (an unknown camera, a camera asked of an asset) before loading its
/// objects.
pub fn prepare(o: &RenderOptions) -> Result<Prepared, GpuError> {
    let t = Instant::now();
    let data = load(o)?;
    let camera = camera(&data, o)?;
    Ok(Prepared {
        data,
        camera,
        load_s: t.elapsed().as_secs_f64(),
    })
}

/// Uploads `p`, draws it as `frame` says and reads the image back.
pub fn draw(
    gpu: &Gpu,
    p: Prepared,
    frame: &FrameOptions,
) -> Result<(Rendered, RenderReport), GpuError> {
    draw_with(gpu, p, frame, IndirectOptions::default())
}

/// [`draw`] with the grids packed as `indirect` says (reconstruction,
/// invalid vertices' weight).
pub fn draw_with(
    gpu: &Gpu,
    p: Prepared,
    frame: &FrameOptions,
    indirect: IndirectOptions,
) -> Result<(Rendered, RenderReport), GpuError> {
    let Prepared {
        data,
        camera,
        load_s,
    } = p;
    let input = data.path.clone();
    let t = Instant::now();
    let scene = GpuScene::upload(&gpu.device, &gpu.queue, data);
    let upload_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let stand_ins = StandIns::new(&gpu.device);
    let grids = Indirect::from_grids(
        gpu,
        &scene.data.grids,
        glam::DVec3::from(scene.data.origin),
        indirect,
    )?;
    let (indirect, normals) = (grids.plugin(), stand_ins.normals());
    let pass = ForwardPass::new(gpu, &scene, &indirect, &normals)?;
    let compile_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let shadows = ShadowMaps::render(gpu, &scene, shadow::DEFAULT_SIZE)?;
    let shadow_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let image = pass.render(gpu, &scene, &shadows, &camera, frame, &indirect, &normals)?;
    let render_s = t.elapsed().as_secs_f64();

    let (w, h) = (u64::from(camera.width()), u64::from(camera.height()));
    let report = RenderReport {
        input,
        adapter: gpu.describe(),
        width: camera.width(),
        height: camera.height(),
        objects: scene.data.objects.len(),
        triangles: scene.data.triangle_count(),
        lights: scene.data.lights.len(),
        unshaded_lights: scene.data.unshaded_lights.clone(),
        grids: scene.data.grids.len(),
        covered_pixels: image.covered(),
        load_s,
        upload_s,
        compile_s,
        shadow_s,
        render_s,
        gpu_memory: GpuMemory {
            meshes: scene.bytes(),
            shadows: shadows.bytes(),
            grids: indirect.bytes,
            tiles: normals.bytes,
            // Colour and depth (16 + 4 bytes a pixel) and the readback
            // copy, its rows padded to 256 bytes.
            targets: w * h * 20 + (w * 16).div_ceil(256) * 256 * h,
        },
    };
    Ok((image, report))
}

/// [`prepare`], then [`draw`] on `gpu`.
pub fn render_file(gpu: &Gpu, o: &RenderOptions) -> Result<(Rendered, RenderReport), GpuError> {
    draw(gpu, prepare(o)?, &o.frame)
}

fn is_scene(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// The scene or asset, refusing a view it cannot have before loading its
/// objects.
fn load(o: &RenderOptions) -> Result<SceneData, GpuError> {
    if is_scene(&o.input) {
        let scene = Scene::load(&o.input)?;
        if let View::Named(name) = &o.view {
            scene.camera(name)?;
        }
        Ok(SceneData::from_scene(&scene)?)
    } else {
        if let View::Named(name) = &o.view {
            return Err(Error::Invalid(format!(
                "{}: an asset has no cameras (asked for {name:?}); use --look-from and \
                 --look-at, or render a scene file",
                o.input.display()
            ))
            .into());
        }
        let (w, h) = (
            o.width.unwrap_or(DEFAULT_EDGE),
            o.height.unwrap_or(DEFAULT_EDGE),
        );
        Ok(SceneData::from_asset(&o.input, w, h)?)
    }
}

/// The camera `o` asks for, in `data`'s world frame.
fn camera(data: &SceneData, o: &RenderOptions) -> Result<Camera, GpuError> {
    let first = data.cameras.first();
    let size = |w: u32, h: u32| (o.width.unwrap_or(w), o.height.unwrap_or(h));
    let cam = match (&o.view, first, &data.default_camera) {
        (View::Named(name), _, _) => {
            let spec = data.cameras.iter().find(|c| &c.name == name);
            let own = spec.map_or((DEFAULT_EDGE, DEFAULT_EDGE), |c| (c.width, c.height));
            data.named_camera(name, Some(size(own.0, own.1)))?
        }
        (View::Default, _, Some(c)) => *c,
        (View::Default, Some(c), None) => {
            data.named_camera(&c.name, Some(size(c.width, c.height)))?
        }
        (View::Default, None, None) => {
            return Err(Error::Invalid(format!(
                "{}: the scene has no [[camera]]; give --camera NAME or --look-from and --look-at",
                data.path.display()
            ))
            .into())
        }
        (View::LookAt { from, at }, _, _) => {
            let (w, h) = first.map_or((DEFAULT_EDGE, DEFAULT_EDGE), |c| (c.width, c.height));
            let (w, h) = size(w, h);
            let fov = o
                .fov_deg
                .unwrap_or(first.map_or(ASSET_FOV_DEG, |c| c.fov_deg as f32));
            let up = first.map(|c| c.up.map(|x| x as f32));
            data.camera_from(*from, *at, up, fov.to_radians(), w, h)?
        }
    };
    Ok(cam)
}
