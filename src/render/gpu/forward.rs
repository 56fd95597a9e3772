//! The forward pass: a [`GpuScene`] seen by a [`Camera`], drawn once,
//! depth-tested, into an `Rgba32Float` target of linear radiance, and read
//! back (`forward.wgsl`).
//!
//! Input: the uploaded scene, a camera in the world frame, what to shade
//! ([`FrameOptions`]: direct, indirect or both, normal maps or not), and
//! the two plugged-in parts of the shader: the indirect light
//! (`fn indirect_irradiance` at `@group(2)`) and the shading normal (`fn
//! shading_normal` at `@group(3)`), each a WGSL source with its bind group
//! and layout ([`Plugin`]). Without the grid atlas and the tile pages
//! [`StandIns`] supplies `indirect_none.wgsl` (zero) and
//! `normals_vertex.wgsl` (the vertex normal) with empty groups, so the
//! pass never needs editing when they plug in. Output: a [`Rendered`]
//! image (radiance, alpha 1 where a surface covers the pixel).
//!
//! The radiance is the path tracer's estimand for the same camera
//! (`ivga reference --camera`): `albedo / pi x (direct + indirect)` at the
//! visible surface, plus, with emitters drawn ([`LightMode::Both`], the
//! tracer's `--quantity total`), the emission of emitting objects and light
//! shapes and the constant sky where nothing is hit. Direct light: point,
//! spot and directional lights as `light::lights` defines their
//! radiometry; rectangles by Lambert's closed-form polygon irradiance
//! clipped to the horizon, exact for an unoccluded uniform Lambertian
//! emitter; disks as the regular 16-gon of the same area (its error
//! against the disk, largest beside the rim and close to its plane, is
//! measured in docs/render.md); point, spot and directional lights times
//! their visibility in the shadow maps, rectangles and disks as the sum of
//! their sub-patches' closed forms, each times its own visibility
//! ([`super::shadow`], which states the approximation this makes).
//! Antialiasing is by supersampling: `render::draw_with` has this pass
//! draw the camera at `k` times its size, and [`Rendered::downsample`]
//! averages each `k x k` block, as the tracer averages its jittered
//! samples over a pixel.
//!
//! Memory on the device: the target (`16 W H` bytes), its depth (`4 W
//! H`), the readback copy (`16 W H`, rows padded to 256 bytes) and 112
//! bytes of frame uniforms, `W H` the drawn size (`k^2` times the image's
//! when supersampled); on the host the read-back pixels. One thread
//! records, submits and waits.

use crate::light::integrator::Image;
use crate::render::gpu::device::{Gpu, GpuError};
use crate::render::gpu::scene::{GpuScene, Vertex};
use crate::render::gpu::shaders;
use crate::render::gpu::shadow::{ShadowMaps, BIAS_TEXELS};
use crate::render::Camera;

/// The colour target's format: linear radiance at full precision, so that
/// the read-back image equals what the shader computed.
pub const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The per-frame uniform block. Kept in sync with `common.wgsl`'s `Frame`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FrameUniform {
    /// World to clip, column-major ([`Camera::view_projection`]).
    pub view_proj: [[f32; 4]; 4],
    pub eye: [f32; 3],
    pub light_count: u32,
    pub ambient: [f32; 3],
    pub flags: u32,
    pub shadow_texel: f32,
    pub shadow_bias: f32,
    pub shadow_count: u32,
    pub _pad: u32,
}

/// `common.wgsl`'s `FLAG_*` bits.
pub mod flag {
    pub const DIRECT: u32 = 1;
    pub const INDIRECT: u32 = 2;
    pub const NORMAL_MAPS: u32 = 4;
    pub const EMITTED: u32 = 8;
}

/// Which light reaches the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightMode {
    /// Direct light only (`ivga reference --quantity direct`).
    Direct,
    /// The grids' light only.
    Indirect,
    /// Both, and emitters seen directly (`--quantity total`).
    Both,
}

/// What one frame shades.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameOptions {
    pub light: LightMode,
    /// Shade with `shading_normal` (the tiles) rather than vertex normals.
    pub normal_maps: bool,
}

impl Default for FrameOptions {
    fn default() -> Self {
        FrameOptions {
            light: LightMode::Both,
            normal_maps: true,
        }
    }
}

impl FrameOptions {
    /// The frame's `flags`.
    pub fn flags(&self) -> u32 {
        let light = match self.light {
            LightMode::Direct => flag::DIRECT,
            LightMode::Indirect => flag::INDIRECT,
            LightMode::Both => flag::DIRECT | flag::INDIRECT | flag::EMITTED,
        };
        light
            | if self.normal_maps {
                flag::NORMAL_MAPS
            } else {
                0
            }
    }
}

/// A plugged-in part of the forward shader: the WGSL file defining its
/// function and its bindings, and its bind group.
#[derive(Clone, Copy)]
pub struct Plugin<'a> {
    pub wgsl: &'static str,
    pub layout: &'a wgpu::BindGroupLayout,
    pub group: &'a wgpu::BindGroup,
    /// Device memory it holds (textures, buffers), for reports.
    pub bytes: u64,
}

/// The stand-ins for the grid atlas and the tile pages: no indirect light,
/// vertex normals, each with an empty bind group.
pub struct StandIns {
    layout: wgpu::BindGroupLayout,
    group: wgpu::BindGroup,
}

impl StandIns {
    pub fn new(device: &wgpu::Device) -> StandIns {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ivga empty"),
            entries: &[],
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ivga empty"),
            layout: &layout,
            entries: &[],
        });
        StandIns { layout, group }
    }

    /// `indirect_none.wgsl`.
    pub fn indirect(&self) -> Plugin<'_> {
        Plugin {
            wgsl: shaders::INDIRECT_NONE,
            layout: &self.layout,
            group: &self.group,
            bytes: 0,
        }
    }

    /// `normals_vertex.wgsl`.
    pub fn normals(&self) -> Plugin<'_> {
        Plugin {
            wgsl: shaders::NORMALS_VERTEX,
            layout: &self.layout,
            group: &self.group,
            bytes: 0,
        }
    }
}

/// An image read back: linear RGB radiance and coverage (alpha 1 where a
/// surface or light shape is drawn, 0 elsewhere), row-major, top row
/// first.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
}

impl Rendered {
    /// The radiance, as the path tracer's images hold it.
    pub fn to_image(&self) -> Image {
        Image {
            width: self.width,
            height: self.height,
            pixels: self.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        }
    }

    /// Pixels a surface covers (more than half of a pixel's samples, once
    /// downsampled).
    pub fn covered(&self) -> usize {
        self.pixels.iter().filter(|p| p[3] > 0.5).count()
    }

    /// The image `k` times smaller a side, each pixel the mean of its
    /// `k x k` block (a box filter: with the supersampled camera each
    /// block's samples are the centres of a `k x k` stratification of the
    /// pixel). The size must be a multiple of `k`; `k <= 1` returns it as
    /// it is.
    pub fn downsample(self, k: u32) -> Rendered {
        if k <= 1 {
            return self;
        }
        let (w, h) = (self.width / k, self.height / k);
        let k = k as usize;
        let scale = 1.0 / (k * k) as f32;
        let mut pixels = Vec::with_capacity(w as usize * h as usize);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let mut sum = [0.0f32; 4];
                for dy in 0..k {
                    let row = (y * k + dy) * self.width as usize;
                    for p in &self.pixels[row + x * k..row + x * k + k] {
                        for (s, v) in sum.iter_mut().zip(p) {
                            *s += v;
                        }
                    }
                }
                pixels.push(sum.map(|s| s * scale));
            }
        }
        Rendered {
            width: w,
            height: h,
            pixels,
        }
    }
}

/// The forward pipeline, compiled for one pair of plugins.
pub struct ForwardPass {
    pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    frame: wgpu::Buffer,
}

impl ForwardPass {
    /// Compiles the forward module from `common.wgsl`, the plugins'
    /// sources and `forward.wgsl`, against `scene`'s object layout.
    pub fn new(
        gpu: &Gpu,
        scene: &GpuScene,
        indirect: &Plugin,
        normals: &Plugin,
    ) -> Result<ForwardPass, GpuError> {
        let device = &gpu.device;
        let scope = ErrorScopes::push(device);
        let source = shaders::forward_source(indirect.wgsl, normals.wgsl);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ivga forward"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ivga frame"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(
                            std::mem::size_of::<FrameUniform>() as u64,
                        ),
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 3,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ivga forward"),
            bind_group_layouts: &[
                Some(&frame_layout),
                Some(&scene.object_layout),
                Some(indirect.layout),
                Some(normals.layout),
            ],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ivga forward"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(Vertex::layout())],
            },
            // Both faces are drawn: a one-sided object's back is black
            // but still hides what is behind it, as in the path tracer.
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: TARGET_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let frame = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ivga frame"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        scope.pop("compiling the forward pass")?;
        Ok(ForwardPass {
            pipeline,
            frame_layout,
            frame,
        })
    }

    /// Draws `scene` from `camera`, its lights shadowed by `shadows`, and
    /// reads the image back.
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        &self,
        gpu: &Gpu,
        scene: &GpuScene,
        shadows: &ShadowMaps,
        camera: &Camera,
        opts: &FrameOptions,
        indirect: &Plugin,
        normals: &Plugin,
    ) -> Result<Rendered, GpuError> {
        let device = &gpu.device;
        let (width, height) = (camera.width(), camera.height());
        let max = device.limits().max_texture_dimension_2d;
        if width > max || height > max {
            return Err(GpuError::TooLarge {
                what: format!("a {width} x {height} image"),
                limit: format!("{max} pixels a side on {}", gpu.info.name),
            });
        }
        let scope = ErrorScopes::push(device);
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("ivga radiance"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TARGET_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
            texture_binding_view_dimension: None,
        });
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("ivga depth"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
            texture_binding_view_dimension: None,
        });
        let target_view = target.create_view(&Default::default());
        let depth_view = depth.create_view(&Default::default());
        let mut encoder = device.create_command_encoder(&Default::default());
        self.record(
            gpu,
            &mut encoder,
            scene,
            shadows,
            camera,
            opts,
            indirect,
            normals,
            &target_view,
            &depth_view,
        );
        let pixels = read_back(gpu, encoder, &target, width, height)?;
        scope.pop("drawing the forward pass")?;
        Ok(Rendered {
            width,
            height,
            pixels,
        })
    }

    /// Records in `encoder` the pass that draws `scene` from `camera`, its
    /// lights shadowed by `shadows`, into
    /// `target` (a [`TARGET_FORMAT`] view the camera's size) and `depth`
    /// (a [`DEPTH_FORMAT`] one, left for passes drawn over it), both
    /// cleared first: what [`ForwardPass::render`] submits once and `ivga
    /// view` every frame.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        scene: &GpuScene,
        shadows: &ShadowMaps,
        camera: &Camera,
        opts: &FrameOptions,
        indirect: &Plugin,
        normals: &Plugin,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
    ) {
        let device = &gpu.device;
        let data = &scene.data;
        let frame = FrameUniform {
            view_proj: camera.view_projection().to_cols_array_2d(),
            eye: camera.eye(),
            light_count: data.lights.len() as u32,
            ambient: data.ambient,
            flags: opts.flags(),
            shadow_texel: 1.0 / shadows.size as f32,
            shadow_bias: BIAS_TEXELS,
            shadow_count: shadows.layers,
            _pad: 0,
        };
        gpu.queue
            .write_buffer(&self.frame, 0, bytemuck::bytes_of(&frame));
        let frame_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ivga frame"),
            layout: &self.frame_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: scene.lights.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: shadows.views.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&shadows.view),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(&shadows.sampler),
                },
            ],
        });
        let background = match opts.light {
            LightMode::Both => data.background,
            LightMode::Direct | LightMode::Indirect => [0.0; 3],
        };
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("ivga forward"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: f64::from(background[0]),
                            g: f64::from(background[1]),
                            b: f64::from(background[2]),
                            a: 0.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        // Kept for the passes a viewer draws over it.
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &frame_group, &[]);
            pass.set_bind_group(2, indirect.group, &[]);
            pass.set_bind_group(3, normals.group, &[]);
            pass.set_vertex_buffer(0, scene.vertices.slice(..));
            let mut first = 0u32;
            for (i, o) in data.objects.iter().enumerate() {
                let count = o.triangles * 3;
                if count > 0 {
                    pass.set_bind_group(1, &scene.object_group, &[scene.object_offset(i)]);
                    pass.draw(first..first + count, 0..1);
                }
                first += count;
            }
        }
    }
}

/// Copies an `Rgba32Float` texture into a mappable buffer (rows padded to
/// wgpu's 256-byte alignment), submits `encoder` with the copy, waits and
/// returns the pixels row-major without the padding.
pub fn read_back(
    gpu: &Gpu,
    mut encoder: wgpu::CommandEncoder,
    texture: &wgpu::Texture,
    width: u32,
    height: u32,
) -> Result<Vec<[f32; 4]>, GpuError> {
    let row = u64::from(width) * 16;
    let align = u64::from(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
    let padded = row.div_ceil(align) * align;
    let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ivga readback"),
        size: padded * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded as u32),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    gpu.queue.submit(Some(encoder.finish()));
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        // The receiver waits below; a send can only fail once it is gone.
        let _ = tx.send(r);
    });
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let view = buffer
        .get_mapped_range(..)
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let mut pixels = Vec::with_capacity(width as usize * height as usize);
    for r in view.chunks_exact(padded as usize) {
        let floats: &[f32] = bytemuck::try_cast_slice(&r[..row as usize])
            .map_err(|e| GpuError::Readback(format!("a mapped row: {e}")))?;
        pixels.extend(floats.chunks_exact(4).map(|p| [p[0], p[1], p[2], p[3]]));
    }
    drop(view);
    buffer.unmap();
    Ok(pixels)
}

/// Validation and out-of-memory error scopes around a piece of work, so
/// that a bad shader or an allocation the device refuses comes back as a
/// [`GpuError`] instead of wgpu's default handler, which panics.
pub struct ErrorScopes {
    memory: wgpu::ErrorScopeGuard,
    validation: wgpu::ErrorScopeGuard,
}

impl ErrorScopes {
    pub fn push(device: &wgpu::Device) -> ErrorScopes {
        let memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        ErrorScopes { memory, validation }
    }

    /// Pops both scopes (innermost first); `doing` names the work.
    pub fn pop(self, doing: &str) -> Result<(), GpuError> {
        let validation = pollster::block_on(self.validation.pop());
        let memory = pollster::block_on(self.memory.pop());
        match validation.or(memory) {
            None => Ok(()),
            Some(e) => Err(GpuError::Wgpu {
                doing: doing.to_string(),
                message: e.to_string(),
            }),
        }
    }
}
