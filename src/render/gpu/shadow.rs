//! Shadow maps: the scene's depth seen from each light, for the forward
//! pass's visibility (`shadow.wgsl` draws them, `forward.wgsl`'s
//! `shadow_visibility` reads them).
//!
//! Input: a [`GpuScene`] whose lights [`plan`] gave layers (done by
//! [`GpuScene::upload`]): six cube faces (90 degree perspective views) for
//! a point or spot light and for a rectangle or disk light seen from its
//! centre, one orthographic view along a directional light covering the
//! scene's bounding sphere. Output: [`ShadowMaps`], a `Depth32Float`
//! array of `S x S` layers, its views and a comparison sampler. Memory on
//! the device: `4 S^2` bytes a layer plus 320 bytes a layer of matrices.
//! One thread records and submits.
//!
//! Visibility is 3x3 taps of 2x2 bilinear percentage-closer filtering at
//! the point moved off its surface along the geometric normal by
//! [`BIAS_TEXELS`] texels of the map (normal-offset bias), plus a
//! slope-scaled depth bias while drawing. The approximation for area
//! lights: the irradiance is the closed form of the unoccluded rectangle or
//! disk (exact), times the fraction of the filter footprint that sees the
//! light's centre: right where the whole light is visible or hidden, and a
//! hard shadow edge (blurred over the filter's few texels) in place of the
//! penumbra, whose width grows with the light's size over its distance. Its
//! error against the path tracer is measured in docs/gpu-render.md. Light
//! shapes cast no shadow (the path tracer lets them occlude one another).

use glam::{Mat4, Vec3};

use crate::render::gpu::device::{Gpu, GpuError};
use crate::render::gpu::forward::ErrorScopes;
use crate::render::gpu::scene::{kind, GpuScene, LightUniform, Vertex, NONE};
use crate::render::gpu::shaders;

/// The side of each shadow map, texels.
pub const DEFAULT_SIZE: u32 = 1024;
/// The normal offset, in texels of the map at the shaded point.
pub const BIAS_TEXELS: f32 = 1.5;
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The cube faces' view directions and ups, in `cube_face`'s order
/// (`forward.wgsl`): +x, -x, +y, -y, +z, -z.
const FACES: [(Vec3, Vec3); 6] = [
    (Vec3::X, Vec3::Z),
    (Vec3::NEG_X, Vec3::Z),
    (Vec3::Y, Vec3::Z),
    (Vec3::NEG_Y, Vec3::Z),
    (Vec3::Z, Vec3::Y),
    (Vec3::NEG_Z, Vec3::Y),
];

/// Where a light's maps are seen from (`forward.wgsl`'s `shadow_centre`).
pub fn shadow_centre(l: &LightUniform) -> Vec3 {
    let p = Vec3::from(l.position);
    if l.kind == kind::RECT {
        p + 0.5 * (Vec3::from(l.e1) + Vec3::from(l.e2))
    } else {
        p
    }
}

/// Gives each light its first layer (`shadow`) and a directional light
/// its map's extent, and returns every layer's world-to-clip matrix, for
/// a scene within `bounds` (world frame). Lights past `max_layers` stay
/// unshadowed (`shadow == NONE`).
pub fn plan(lights: &mut [LightUniform], bounds: (Vec3, Vec3), max_layers: u32) -> Vec<Mat4> {
    let (lo, hi) = bounds;
    let centre = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(1e-6);
    let mut views = Vec::new();
    for l in lights.iter_mut() {
        let faces = if l.kind == kind::DIRECTIONAL { 1 } else { 6 };
        if views.len() + faces > max_layers as usize {
            l.shadow = NONE;
            continue;
        }
        l.shadow = views.len() as u32;
        if l.kind == kind::DIRECTIONAL {
            let towards = Vec3::from(l.direction).normalize_or(Vec3::Z);
            let up = if towards.z.abs() < 0.9 {
                Vec3::Z
            } else {
                Vec3::X
            };
            let eye = centre + towards * (2.0 * radius);
            let view = Mat4::look_to_rh(eye, -towards, up);
            let proj =
                Mat4::orthographic_rh(-radius, radius, -radius, radius, radius, 3.0 * radius);
            l.shadow_extent = 2.0 * radius;
            views.push(proj * view);
        } else {
            let c = shadow_centre(l);
            // Everything lies within the farthest corner of the bounds.
            let far = (0..8)
                .map(|k| {
                    let corner = Vec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    );
                    (corner - c).length()
                })
                .fold(0.0f32, f32::max)
                .max(1e-6)
                * 1.01;
            let proj = Mat4::perspective_rh(std::f32::consts::FRAC_PI_2, 1.0, far * 1e-3, far);
            for (dir, up) in FACES {
                views.push(proj * Mat4::look_to_rh(c, dir, up));
            }
        }
    }
    views
}

/// The scene's shadow maps, drawn.
pub struct ShadowMaps {
    pub size: u32,
    pub layers: u32,
    pub texture: wgpu::Texture,
    /// The whole array, as `forward.wgsl` samples it.
    pub view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    /// Per layer its matrix (`array<mat4x4<f32>>`).
    pub views: wgpu::Buffer,
}

impl ShadowMaps {
    /// Draws every layer [`plan`] gave `scene`'s lights, `size` texels a
    /// side.
    pub fn render(gpu: &Gpu, scene: &GpuScene, size: u32) -> Result<ShadowMaps, GpuError> {
        let device = &gpu.device;
        let views = &scene.data.shadow_views;
        let max = device.limits().max_texture_dimension_2d;
        if size > max {
            return Err(GpuError::TooLarge {
                what: format!("a {size} x {size} shadow map"),
                limit: format!("{max} texels a side on {}", gpu.info.name),
            });
        }
        let scope = ErrorScopes::push(device);
        // An empty array cannot be bound: one unused layer then.
        let layers = (views.len() as u32).max(1);
        let side = if views.is_empty() { 1 } else { size };
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("ivga shadow maps"),
            size: wgpu::Extent3d {
                width: side,
                height: side,
                depth_or_array_layers: layers,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
            texture_binding_view_dimension: Some(wgpu::TextureViewDimension::D2Array),
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("ivga shadow"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let matrices: Vec<[[f32; 4]; 4]> = if views.is_empty() {
            vec![Mat4::IDENTITY.to_cols_array_2d()]
        } else {
            views.iter().map(|m| m.to_cols_array_2d()).collect()
        };
        let views_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ivga shadow views"),
            size: (matrices.len() * 64) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        gpu.queue
            .write_buffer(&views_buffer, 0, bytemuck::cast_slice(&matrices));
        if !views.is_empty() {
            draw_layers(gpu, scene, &texture, &matrices)?;
        }
        scope.pop("drawing the shadow maps")?;
        Ok(ShadowMaps {
            size: side,
            layers,
            texture,
            view,
            sampler,
            views: views_buffer,
        })
    }

    /// Device bytes of the maps and their matrices.
    pub fn bytes(&self) -> u64 {
        u64::from(self.size) * u64::from(self.size) * 4 * u64::from(self.layers) + self.views.size()
    }
}

/// Draws each layer: every shadow-casting object, depth only.
fn draw_layers(
    gpu: &Gpu,
    scene: &GpuScene,
    texture: &wgpu::Texture,
    matrices: &[[[f32; 4]; 4]],
) -> Result<(), GpuError> {
    let device = &gpu.device;
    let align = u64::from(device.limits().min_uniform_buffer_offset_alignment).max(64);
    let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ivga shadow view"),
        size: align * matrices.len() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    for (i, m) in matrices.iter().enumerate() {
        gpu.queue
            .write_buffer(&uniforms, align * i as u64, bytemuck::bytes_of(m));
    }
    let view_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("ivga shadow view"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(64),
            },
            count: None,
        }],
    });
    let view_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("ivga shadow view"),
        layout: &view_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &uniforms,
                offset: 0,
                size: wgpu::BufferSize::new(64),
            }),
        }],
    });
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("ivga shadow"),
        source: wgpu::ShaderSource::Wgsl(shaders::SHADOW.source().into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("ivga shadow"),
        bind_group_layouts: &[Some(&view_layout), Some(&scene.object_layout)],
        immediate_size: 0,
    });
    let position_only = [wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        shader_location: 0,
    }];
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("ivga shadow"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_shadow"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &position_only,
            })],
        },
        // Both faces: a room's walls are seen from inside by the camera
        // but may face away from a light outside them.
        primitive: wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: wgpu::DepthBiasState {
                constant: 2,
                slope_scale: 2.0,
                clamp: 0.0,
            },
        }),
        multisample: Default::default(),
        fragment: None,
        multiview_mask: None,
        cache: None,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    for layer in 0..matrices.len() as u32 {
        let target = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2),
            base_array_layer: layer,
            array_layer_count: Some(1),
            ..Default::default()
        });
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("ivga shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &view_group, &[(align * u64::from(layer)) as u32]);
        pass.set_vertex_buffer(0, scene.vertices.slice(..));
        let mut first = 0u32;
        for (i, o) in scene.data.objects.iter().enumerate() {
            let count = o.triangles * 3;
            if o.casts_shadow && count > 0 {
                pass.set_bind_group(1, &scene.object_group, &[scene.object_offset(i)]);
                pass.draw(first..first + count, 0..1);
            }
            first += count;
        }
    }
    gpu.queue.submit(Some(encoder.finish()));
    Ok(())
}
