//! One headless render of a scene file or a bare asset: `ivga render` as a
//! library call.
//!
//! Input: [`RenderOptions`] (the file, the view, the size, what to shade),
//! [`DrawOptions`] (grids, tile budget, area-light shadow samples,
//! supersampling) and an opened [`Gpu`]. Output: the [`Rendered`] image
//! and a [`RenderReport`] (adapter, size, the options as applied, timings,
//! device memory by kind).
//! Everything that can be refused (an unknown camera, a view the file
//! cannot have) is refused before the objects are loaded. Memory: the
//! scene's (see [`super::scene`]), the shadow maps' (see
//! [`super::shadow`]) and the forward pass's targets at the supersampled
//! size (`k^2` times the image's). Runs on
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
use crate::render::gpu::stream::{scene_tiles, TileStreamReport};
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

/// `--gpu-budget`'s default: 512 MiB of tile pages.
pub const DEFAULT_GPU_BUDGET: u64 = 512 << 20;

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
    /// `--area-shadow-samples` as asked, and as the device's layer limit
    /// let it be (the same but where the layers did not fit).
    pub area_shadow_samples_asked: u32,
    pub area_shadow_samples: u32,
    /// The shadow maps' side (lowered to fit `shadow::MAX_SHADOW_BYTES`)
    /// and layers.
    pub shadow_size: u32,
    pub shadow_layers: u32,
    /// Samples a pixel side.
    pub supersample: u32,
    pub load_s: f64,
    pub upload_s: f64,
    pub compile_s: f64,
    /// Drawing the shadow maps.
    pub shadow_s: f64,
    /// Drawing and reading the image back.
    pub render_s: f64,
    pub gpu_memory: GpuMemory,
    /// The tile pages streamed for the frame (with normal maps, where an
    /// object comes from an asset with tiles).
    pub tiles: Option<TileStreamReport>,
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

/// Uploads `p`, draws it as `frame` says and reads the image back, with
/// the default tile budget.
pub fn draw(
    gpu: &Gpu,
    p: Prepared,
    frame: &FrameOptions,
) -> Result<(Rendered, RenderReport), GpuError> {
    draw_with(gpu, p, frame, DrawOptions::default())
}

/// `--supersample`'s default: 2 x 2 samples a pixel (docs/render.md
/// measures the statue scene's ΔE and frame time against the factor).
pub const DEFAULT_SUPERSAMPLE: u32 = 2;
/// The largest `--supersample` factor.
pub const MAX_SUPERSAMPLE: u32 = 8;

/// How [`draw_with`] packs the grids, streams the tiles, shadows area
/// lights and antialiases.
#[derive(Debug, Clone, Copy)]
pub struct DrawOptions {
    /// The grids' reconstruction and invalid vertices' weight.
    pub indirect: IndirectOptions,
    /// Device bytes for the tile pages, streamed for the camera until full
    /// detail before the frame is drawn.
    pub gpu_budget: u64,
    /// Sub-patches of each rectangle or disk light, each shadowed from its
    /// centre (a square: [`shadow::samples_side`]).
    pub area_shadow_samples: u32,
    /// Samples a pixel side: the image is drawn `k` times larger and each
    /// `k x k` block averaged (1: the pixel's centre alone).
    pub supersample: u32,
}

impl Default for DrawOptions {
    fn default() -> Self {
        DrawOptions {
            indirect: IndirectOptions::default(),
            gpu_budget: DEFAULT_GPU_BUDGET,
            area_shadow_samples: shadow::DEFAULT_AREA_SAMPLES,
            supersample: DEFAULT_SUPERSAMPLE,
        }
    }
}

/// `camera` drawn `k` times larger a side: pixel `(x, y)` of the image is
/// the block `k x .. k x + k` of the drawn one, whose centres stratify it.
fn supersampled(camera: &Camera, k: u32) -> Result<Camera, GpuError> {
    if k == 0 || k > MAX_SUPERSAMPLE {
        return Err(Error::Invalid(format!(
            "--supersample {k}: expected 1 to {MAX_SUPERSAMPLE} samples a pixel side"
        ))
        .into());
    }
    if k == 1 {
        return Ok(*camera);
    }
    let (w, h) = (camera.width(), camera.height());
    Ok(Camera::look_at(
        camera.eye(),
        camera.target(),
        camera.up_hint(),
        camera.fov_y(),
        w * k,
        h * k,
        camera.near(),
        camera.far(),
    )
    .map_err(|e| {
        Error::Invalid(format!(
            "--supersample {k} of a {w} x {h} image: {e}; lower --supersample or the size"
        ))
    })?)
}

/// [`draw`] with the grids packed and the tiles streamed as `o` says.
pub fn draw_with(
    gpu: &Gpu,
    p: Prepared,
    frame: &FrameOptions,
    o: DrawOptions,
) -> Result<(Rendered, RenderReport), GpuError> {
    let Prepared {
        data,
        camera,
        load_s,
    } = p;
    shadow::samples_side(o.area_shadow_samples)?;
    let drawn = supersampled(&camera, o.supersample)?;
    let input = data.path.clone();
    let t = Instant::now();
    let mut scene = GpuScene::upload(&gpu.device, &gpu.queue, data);
    let area_shadow_samples = shadow::replan(gpu, &mut scene, o.area_shadow_samples)?;
    let upload_s = t.elapsed().as_secs_f64();

    let tiles = match frame.normal_maps {
        true => scene_tiles(gpu, &scene.data, &camera, o.gpu_budget)?,
        false => None,
    };
    let t = Instant::now();
    let stand_ins = StandIns::new(&gpu.device);
    let grids = Indirect::from_grids(
        gpu,
        &scene.data.grids,
        glam::DVec3::from(scene.data.origin),
        o.indirect,
    )?;
    let indirect = grids.plugin();
    let normals = match &tiles {
        Some(t) => t.streamer.pool().plugin(),
        None => stand_ins.normals(),
    };
    let pass = ForwardPass::new(gpu, &scene, &indirect, &normals)?;
    let compile_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let shadows = ShadowMaps::render(gpu, &scene, shadow::DEFAULT_SIZE)?;
    let shadow_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let image = pass
        .render(gpu, &scene, &shadows, &drawn, frame, &indirect, &normals)?
        .downsample(o.supersample);
    let render_s = t.elapsed().as_secs_f64();

    let (w, h) = (u64::from(drawn.width()), u64::from(drawn.height()));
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
        area_shadow_samples_asked: o.area_shadow_samples,
        area_shadow_samples,
        shadow_size: shadows.size,
        shadow_layers: shadows.layers,
        supersample: o.supersample,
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
            // Colour and depth (16 + 4 bytes a drawn pixel) and the
            // readback copy, its rows padded to 256 bytes.
            targets: w * h * 20 + (w * 16).div_ceil(256) * 256 * h,
        },
        tiles: tiles.as_ref().map(TileStreamReport::of),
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
