//! `ivga view`: a window onto a scene or an asset, drawn by the GPU
//! renderer's passes every frame, with orbit and fly cameras, keys that
//! toggle what is drawn, and the frame time on screen.
//!
//! Input: a scene file (or a lit folder's `scene.toml`) or a bare asset,
//! loaded as `ivga render` loads it ([`SceneData::load`]), and the
//! window's size; then the window's events (keys, mouse, resizes).
//! Output: frames presented to an sRGB swapchain until Esc or the window
//! closes; nothing is written to disk. Each frame: the forward pass into a
//! radiance target ([`ForwardPass::record`]), the [`PresentPass`] copy into
//! the swapchain, the probe and residency passes over it (tested against
//! the forward pass's depth) when toggled, the text overlay last. Memory:
//! the scene's GPU upload ([`GpuScene`]), one [`super::probe::Probe`] of 32
//! bytes a grid vertex and 4 bytes of tile state a triangle, the radiance
//! and depth targets (`20 W H` bytes) and the swapchain, the overlay's
//! fixed buffers. One thread (the main one, as winit requires) handles
//! events, records and submits.
//!
//! Without a display (no `DISPLAY` nor `WAYLAND_DISPLAY`, or a server that
//! refuses the connection) or without an adapter, [`run`] returns a
//! [`ViewError`] saying so; it does not panic.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use glam::{DVec3, Vec3};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::{Window, WindowId};

use super::controls::{Bounds, Controls, Input};
use super::device::{Gpu, GpuError};
use super::forward::{self, ForwardPass, FrameOptions, StandIns};
use super::indirect::{Indirect, IndirectOptions};
use super::overlay::{self, Overlay};
use super::present::PresentPass;
use super::probe::{self, ProbePass};
use super::render::DEFAULT_GPU_BUDGET;
use super::residency::{self, ResidencyPass, TileState};
use super::scene::{GpuScene, SceneData, Vertex};
use super::shadow::{self, ShadowMaps};
use super::stream::{scene_streamer, FrameView, SceneStreamer};
pub use super::view_state::{action, keys_help, status_lines, Action, FrameTimer, Toggles, KEYS};
use crate::light::grid::Grid;

/// Why the viewer could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(
        "no display to open a window on: {0} (set DISPLAY or WAYLAND_DISPLAY; on a machine \
         without one, run it under Xvfb, or render to a file with `ivga render`)"
    )]
    NoDisplay(String),
    #[error("could not open a window: {0}")]
    Window(String),
    #[error("could not draw into the window: {0}")]
    Surface(String),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(transparent)]
    Scene(#[from] crate::error::Error),
}

/// What `ivga view` opens.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    /// A scene file (or a lit folder's `scene.toml`).
    pub input: PathBuf,
    /// The window's inner size, pixels.
    pub width: u32,
    pub height: u32,
    /// The scene camera to start from (default: the scene's first, or a
    /// view framing the scene where it has none).
    pub camera: Option<String>,
    /// Sub-patches of each rectangle or disk light, each shadowed from its
    /// centre (a square; `ivga render --area-shadow-samples`).
    pub area_shadow_samples: u32,
}

/// What a session did, for the CLI's report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewReport {
    pub adapter: String,
    pub frames: u64,
    /// From the window's creation to the first frame presented.
    pub first_frame: Option<Duration>,
    /// The last smoothed frame time.
    pub frame_ms: f32,
}

/// The scene as the viewer holds it before any window exists.
struct Loaded {
    /// Until the window opens and it is uploaded.
    data: Option<SceneData>,
    bounds: Bounds,
    start: Start,
    probes: Vec<probe::Probe>,
    invalid: u32,
    /// Per triangle (global id), for the residency overlay.
    tiles: Vec<TileState>,
}

/// The first view: a camera (the scene's or the asset's default), or one
/// framing the bounds.
enum Start {
    Camera {
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fov_y: f32,
    },
    Framing,
}

/// Loads the scene or asset as `ivga render` does ([`SceneData::load`]),
/// its probes and the triangles' tile states.
fn load(options: &ViewOptions) -> Result<Loaded, ViewError> {
    let data = SceneData::load(&options.input, options.width, options.height)?;
    let bounds = Bounds {
        min: data.bounds.0,
        max: data.bounds.1,
    };
    let spec = match &options.camera {
        Some(name) => Some(data.named_camera(name, None)?),
        None => match data.cameras.first() {
            Some(c) => Some(data.named_camera(&c.name, None)?),
            None => data.default_camera,
        },
    };
    let start = spec.map_or(Start::Framing, |c| Start::Camera {
        eye: Vec3::from(c.eye()),
        target: Vec3::from(c.target()),
        up: Vec3::from(c.up_hint()),
        fov_y: c.fov_y(),
    });
    let grids: Vec<&Grid> = data.grids.iter().collect();
    let probes = probe::probes(&grids, DVec3::from(data.origin));
    let invalid = probes.iter().filter(|p| p.valid == 0).count() as u32;
    let mut tiles = Vec::new();
    for o in &data.objects {
        let n = o.triangles as usize;
        let mut states = match &o.asset {
            Some(path) => residency::asset_states(path)?,
            None => Vec::new(),
        };
        // An object whose asset numbers its triangles otherwise than the
        // scene loaded them (none should) is shown without tiles rather
        // than with another triangle's state.
        if states.len() != n {
            states = vec![TileState::VertexNormals; n];
        }
        tiles.extend(states);
    }
    Ok(Loaded {
        data: Some(data),
        bounds,
        start,
        probes,
        invalid,
        tiles,
    })
}

/// Opens the window and runs until the user quits. Errors: no display, no
/// adapter, a scene that does not load (before any window opens).
pub fn run(options: ViewOptions) -> Result<ViewReport, ViewError> {
    let loaded = load(&options)?;
    let event_loop =
        EventLoop::new().map_err(|e| ViewError::NoDisplay(os_message(&e.to_string())))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let aspect = options.width as f32 / options.height.max(1) as f32;
    let controls = match loaded.start {
        Start::Camera {
            eye,
            target,
            up,
            fov_y,
        } => Controls::from_camera(eye, target, up, fov_y, loaded.bounds),
        Start::Framing => Controls::framing(loaded.bounds, Vec3::Z, 50f32.to_radians(), aspect),
    };
    let mut app = App {
        options,
        loaded,
        controls,
        toggles: Toggles::default(),
        input: Input::default(),
        dragging: false,
        cursor: None,
        timer: FrameTimer::new(),
        opened: None,
        report: ViewReport::default(),
        running: None,
        error: None,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewError::Window(e.to_string()))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(app.report),
    }
}

/// winit's message without the source location it starts with ("os
/// error at FILE:LINE: why"), which names winit's code, not the user's
/// problem.
fn os_message(m: &str) -> String {
    match m
        .strip_prefix("os error at ")
        .and_then(|rest| rest.split_once(": "))
    {
        Some((_, why)) => why.to_string(),
        None => m.to_string(),
    }
}

/// The window and what draws into it.
struct Running {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    gpu: Gpu,
    scene: GpuScene,
    /// The lights' shadow maps, drawn once: the scene does not move.
    shadows: ShadowMaps,
    /// The grids' atlas (indirect light) and the vertex-normal stand-in
    /// (the normals of a scene without tiles).
    grids: Indirect,
    stand_ins: StandIns,
    /// The tile pages of the scene's tiled asset, streamed each frame for
    /// the camera without waiting (vertex normals until a page arrives).
    tiles: Option<SceneStreamer>,
    /// Per triangle of the streamed object, its page's index in the pool
    /// (`u32::MAX`: no tile), for the residency overlay's live states.
    tile_pages: Vec<u32>,
    /// The streamed object's first global triangle id.
    tile_first: u32,
    forward: ForwardPass,
    present: PresentPass,
    targets: Targets,
    overlay: Overlay,
    probes: ProbePass,
    residency: ResidencyPass,
    /// The device's first uncaptured error (wgpu would panic on it by
    /// default); the next frame returns it.
    errors: Arc<Mutex<Option<String>>>,
}

/// The window-sized targets the forward pass draws into: its radiance
/// (copied into the swapchain by the present pass) and its depth (which
/// the probes and the residency tint are tested against).
struct Targets {
    radiance: wgpu::TextureView,
    depth: wgpu::TextureView,
    present: wgpu::BindGroup,
}

impl Targets {
    fn new(device: &wgpu::Device, present: &PresentPass, width: u32, height: u32) -> Targets {
        let radiance = texture(
            device,
            width,
            height,
            forward::TARGET_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = texture(
            device,
            width,
            height,
            forward::DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        Targets {
            present: present.bind(device, &radiance),
            radiance,
            depth,
        }
    }
}

/// Background of the frame where nothing is drawn (linear RGB).
const BACKGROUND: wgpu::Color = wgpu::Color {
    r: 0.02,
    g: 0.02,
    b: 0.03,
    a: 1.0,
};

struct App {
    options: ViewOptions,
    loaded: Loaded,
    controls: Controls,
    toggles: Toggles,
    input: Input,
    dragging: bool,
    cursor: Option<[f64; 2]>,
    timer: FrameTimer,
    opened: Option<Instant>,
    report: ViewReport,
    running: Option<Running>,
    error: Option<ViewError>,
}

/// The adapter `IVGA_ADAPTER` names (as [`Gpu::new`] chooses), else the
/// best one that can present to `surface`.
fn adapter_for(
    instance: &wgpu::Instance,
    surface: &wgpu::Surface<'_>,
) -> Result<wgpu::Adapter, GpuError> {
    let wanted = std::env::var("IVGA_ADAPTER").ok().filter(|w| !w.is_empty());
    if let Some(w) = &wanted {
        let needle = w.to_lowercase();
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        return adapters
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&needle))
            .ok_or_else(|| GpuError::NoAdapter {
                wanted: wanted.clone(),
                detail: format!("adapters present: {names:?}"),
            });
    }
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: Some(surface),
        apply_limit_buckets: false,
    }))
    .map_err(|e| GpuError::NoAdapter {
        wanted: None,
        detail: e.to_string(),
    })
}

/// A render pass into `target` (and `depth`), cleared when `clear`, else
/// drawing over what the previous pass left.
fn begin<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: Option<&wgpu::TextureView>,
    clear: bool,
) -> wgpu::RenderPass<'e> {
    let (colour_load, depth_load) = if clear {
        (wgpu::LoadOp::Clear(BACKGROUND), wgpu::LoadOp::Clear(1.0))
    } else {
        (wgpu::LoadOp::Load, wgpu::LoadOp::Load)
    };
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("view"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: colour_load,
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: depth.map(|view| wgpu::RenderPassDepthStencilAttachment {
            view,
            depth_ops: Some(wgpu::Operations {
                load: depth_load,
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

fn texture(
    device: &wgpu::Device,
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("view target"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            texture_binding_view_dimension: None,
            view_formats: &[],
        })
        .create_view(&wgpu::TextureViewDescriptor::default())
}

impl App {
    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<Running, ViewError> {
        let attributes = Window::default_attributes()
            .with_title(format!("ivga view {}", self.options.input.display()))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.options.width,
                self.options.height,
            ));
        let window = Arc::new(
            event_loop
                .create_window(attributes)
                .map_err(|e| ViewError::Window(e.to_string()))?,
        );
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle().with_env());
        let surface = instance.create_surface(window.clone()).map_err(|e| {
            ViewError::Surface(format!(
                "{e} (no GPU driver can present here; on Linux without a GPU, install \
                     mesa-vulkan-drivers for lavapipe)"
            ))
        })?;
        let gpu = Gpu::from_adapter(adapter_for(&instance, &surface)?)?;
        let errors = Arc::new(Mutex::new(None));
        let sink = errors.clone();
        gpu.device
            .on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut slot) = sink.lock() {
                    slot.get_or_insert_with(|| e.to_string());
                }
            }));
        let caps = surface.get_capabilities(&gpu.adapter);
        // Shaders write linear values; an sRGB swapchain encodes them.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.remove_srgb_suffix() != *f)
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| {
                ViewError::Surface(format!(
                    "the adapter {} cannot present to this window",
                    gpu.info.name
                ))
            })?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: Default::default(),
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: wgpu::CompositeAlphaMode::Auto,
            view_formats: vec![],
        };
        surface.configure(&gpu.device, &config);
        let data = self.loaded.data.take().ok_or_else(|| {
            ViewError::Window("the window was opened twice; the scene is already on the GPU".into())
        })?;
        let device = &gpu.device;
        let mut scene = GpuScene::upload(device, &gpu.queue, data);
        shadow::replan(&gpu, &mut scene, self.options.area_shadow_samples)?;
        let shadows = ShadowMaps::render(&gpu, &scene, shadow::DEFAULT_SIZE)?;
        let grids = Indirect::from_grids(
            &gpu,
            &scene.data.grids,
            DVec3::from(scene.data.origin),
            IndirectOptions::default(),
        )
        .map_err(GpuError::from)?;
        let stand_ins = StandIns::new(device);
        let tiles = scene_streamer(&gpu, &scene.data, DEFAULT_GPU_BUDGET)?;
        // Every tiled object's triangles, from the draw's triangle 0.
        let (tile_pages, tile_first) = match &tiles {
            Some(t) => (t.streamer.pool().triangle_pages().to_vec(), 0),
            None => (Vec::new(), 0),
        };
        let normals = match &tiles {
            Some(t) => t.streamer.pool().plugin(),
            None => stand_ins.normals(),
        };
        let forward = ForwardPass::new(&gpu, &scene, &grids.plugin(), &normals)?;
        let present = PresentPass::new(device, format);
        let targets = Targets::new(device, &present, config.width, config.height);
        let overlay = Overlay::new(device, format);
        let depth = Some(forward::DEPTH_FORMAT);
        let probes = ProbePass::new(device, format, depth, &self.loaded.probes);
        let residency = ResidencyPass::new(
            device,
            format,
            forward::DEPTH_FORMAT,
            Vertex::layout(),
            &self.loaded.tiles,
        );
        self.report.adapter = gpu.describe();
        Ok(Running {
            window,
            surface,
            config,
            gpu,
            scene,
            shadows,
            grids,
            stand_ins,
            tiles,
            tile_pages,
            tile_first,
            forward,
            present,
            targets,
            overlay,
            probes,
            residency,
            errors,
        })
    }

    fn resize(&mut self, width: u32, height: u32) {
        let Some(r) = &mut self.running else { return };
        if width == 0 || height == 0 {
            return;
        }
        r.config.width = width;
        r.config.height = height;
        r.surface.configure(&r.gpu.device, &r.config);
        r.targets = Targets::new(&r.gpu.device, &r.present, width, height);
    }

    /// Draws and presents one frame. `Ok(false)` when the swapchain gave
    /// no image this time (occluded, timed out, reconfigured).
    fn frame(&mut self) -> Result<bool, ViewError> {
        let Some(r) = &mut self.running else {
            return Ok(false);
        };
        let texture = match r.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                return Ok(false)
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                r.surface.configure(&r.gpu.device, &r.config);
                return Ok(false);
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err(ViewError::Surface(
                    "the swapchain refused to give an image (validation error)".into(),
                ))
            }
        };
        let dt = self.timer.tick(Instant::now());
        self.controls.update(&self.input, dt);
        self.input.drag = [0.0; 2];
        self.input.wheel = 0.0;
        let (width, height) = (r.config.width, r.config.height);
        let camera = self.controls.camera(width, height)?;
        let target = texture
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let lines = status_lines(
            &self.timer,
            &self.toggles,
            &self.controls.mode,
            (r.probes.count(), self.loaded.invalid),
        );
        let glyphs = overlay::layout(&lines, [8.0, 8.0], 2.0);
        r.overlay.prepare(&r.gpu.queue, &glyphs, width, height);
        if self.toggles.probes {
            r.probes.prepare(
                &r.gpu.queue,
                camera.view_projection(),
                Vec3::from(camera.eye()),
                self.loaded.bounds.radius(),
                width,
                height,
            );
        }
        if self.toggles.residency {
            r.residency.prepare(&r.gpu.queue, camera.view_projection());
        }
        let mut encoder = r
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("view frame"),
            });
        let frame = FrameOptions {
            light: self.toggles.light,
            normal_maps: self.toggles.normal_maps,
        };
        if let Some(t) = &mut r.tiles {
            let view = FrameView::new(&camera, t.model);
            t.streamer
                .update(&r.gpu, &view, false)
                .map_err(|e| crate::error::Error::Invalid(format!("{}: {e}", t.path.display())))?;
        }
        let normals = match &r.tiles {
            Some(t) => t.streamer.pool().plugin(),
            None => r.stand_ins.normals(),
        };
        if let (true, Some(t)) = (self.toggles.residency, &r.tiles) {
            // The streamed objects' live states: resident, requested but
            // not yet resident, or no tile at all.
            let states: Vec<TileState> = r
                .tile_pages
                .iter()
                .map(|&page| match page {
                    u32::MAX => TileState::VertexNormals,
                    p if t.streamer.is_resident(p) => TileState::Resident,
                    _ => TileState::Pending,
                })
                .collect();
            r.residency.update(&r.gpu.queue, r.tile_first, &states);
        }
        r.forward.record(
            &r.gpu,
            &mut encoder,
            &r.scene,
            &r.shadows,
            &camera,
            &frame,
            &r.grids.plugin(),
            &normals,
            &r.targets.radiance,
            &r.targets.depth,
        );
        {
            let mut pass = begin(&mut encoder, &target, None, true);
            r.present.draw(&mut pass, &r.targets.present);
        }
        if self.toggles.probes || self.toggles.residency {
            // Over the shaded frame, against its depth.
            let mut pass = begin(&mut encoder, &target, Some(&r.targets.depth), false);
            if self.toggles.residency {
                let vertices = (3 * r.scene.data.triangle_count()).min(u64::from(u32::MAX));
                r.residency
                    .draw(&mut pass, &r.scene.vertices, vertices as u32);
            }
            if self.toggles.probes {
                r.probes.draw(&mut pass);
            }
        }
        {
            // The overlay draws over everything, with no depth.
            let mut pass = begin(&mut encoder, &target, None, false);
            r.overlay.draw(&mut pass);
        }
        r.gpu.queue.submit([encoder.finish()]);
        if let Some(e) = r.errors.lock().ok().and_then(|mut e| e.take()) {
            return Err(ViewError::Surface(format!(
                "the GPU reported an error: {e}"
            )));
        }
        r.window.pre_present_notify();
        r.gpu.queue.present(texture);
        self.report.frames += 1;
        self.report.frame_ms = self.timer.ms;
        if self.report.first_frame.is_none() {
            let since = self.opened.map(|t| t.elapsed()).unwrap_or_default();
            self.report.first_frame = Some(since);
            // The smoke script (tools/dev/view-smoke.sh) waits for this line.
            eprintln!(
                "ivga view: first frame after {:.0} ms on {}",
                since.as_secs_f64() * 1e3,
                self.report.adapter
            );
        }
        Ok(true)
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, code: KeyCode, pressed: bool, repeat: bool) {
        match code {
            KeyCode::KeyW => self.input.forward = pressed,
            KeyCode::KeyS => self.input.back = pressed,
            KeyCode::KeyA => self.input.left = pressed,
            KeyCode::KeyD => self.input.right = pressed,
            KeyCode::KeyE | KeyCode::Space => self.input.up = pressed,
            KeyCode::KeyQ | KeyCode::ControlLeft => self.input.down = pressed,
            KeyCode::ShiftLeft | KeyCode::ShiftRight => self.input.fast = pressed,
            _ => {}
        }
        if !pressed || repeat {
            return;
        }
        match action(code) {
            Some(Action::Quit) => event_loop.exit(),
            Some(Action::Orbit) => self.controls.to_orbit(),
            Some(Action::Fly) => self.controls.to_fly(),
            Some(a) => self.toggles.apply(a),
            None => {}
        }
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: ViewError) {
        self.error.get_or_insert(e);
        event_loop.exit();
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.running.is_some() {
            return;
        }
        self.opened = Some(Instant::now());
        match self.open(event_loop) {
            Ok(r) => self.running = Some(r),
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => self.resize(size.width, size.height),
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame() {
                    self.fail(event_loop, e);
                }
            }
            WindowEvent::KeyboardInput { event, .. } => {
                if let PhysicalKey::Code(code) = event.physical_key {
                    let pressed = event.state == ElementState::Pressed;
                    self.key(event_loop, code, pressed, event.repeat);
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                if matches!(button, MouseButton::Left | MouseButton::Right) {
                    self.dragging = state == ElementState::Pressed;
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let now = [position.x, position.y];
                if let (true, Some(last)) = (self.dragging, self.cursor) {
                    self.input.drag[0] += (now[0] - last[0]) as f32;
                    self.input.drag[1] += (now[1] - last[1]) as f32;
                }
                self.cursor = Some(now);
            }
            WindowEvent::MouseWheel { delta, .. } => {
                self.input.wheel += match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    // About one line a 40 pixels, as browsers scroll.
                    MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
                };
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(r) = &self.running {
            r.window.request_redraw();
        }
    }
}
