//! Shadow maps: the scene's depth seen from each light, for the forward
//! pass's visibility (`shadow.wgsl` draws them, `forward.wgsl`'s
//! `shadow_visibility` and `area_irradiance` read them).
//!
//! Input: a [`GpuScene`] whose lights [`plan`] gave layers (done by
//! [`GpuScene::upload`], again by [`replan`] for another split): six cube
//! faces (90 degree perspective views) for a point or spot light; for a
//! rectangle or disk light split into `n x n` sub-patches
//! (`--area-shadow-samples`, [`DEFAULT_AREA_SAMPLES`]), six faces from each
//! sub-patch's centre; one orthographic view along a directional light
//! covering the scene's bounding sphere. The split is lowered until the
//! layers fit the device's array limit (256 layers in wgpu's default
//! limits: at most a 6 x 6 split for one area light). Output:
//! [`ShadowMaps`], a `Depth32Float` array of `S x S` layers, its views and
//! a comparison sampler. Memory on the device: `4 S^2` bytes a layer plus
//! 64 bytes a layer of matrices (and as much again of uniforms while
//! drawing), `S` halved from the size asked for until the array is within
//! [`MAX_SHADOW_BYTES`]. One thread records and submits.
//!
//! Visibility is 3x3 taps of 2x2 bilinear percentage-closer filtering at
//! the point moved off its surface along the geometric normal by
//! [`BIAS_TEXELS`] texels of the map (normal-offset bias), plus a
//! slope-scaled depth bias while drawing. An area light's irradiance is
//! the sum over its sub-patches of each one's closed-form unoccluded
//! irradiance (exact: the sub-patches partition the light) times the
//! visibility of that sub-patch's centre: exact where the light is wholly
//! visible or hidden, and in a penumbra a Riemann sum of the visible part
//! of the light weighted by its irradiance, converging to the penumbra as
//! `n` grows (with `n = 1`, the light's centre alone, a hard edge). Its
//! error against the path tracer is measured in docs/render.md. Light
//! shapes cast no shadow (the path tracer lets them occlude one another).

use glam::{Mat4, Vec3};

use crate::error::Error;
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

/// `--area-shadow-samples`' default: 9 sub-patches (3 x 3) a rectangle
/// or disk light, each with its own cube of shadow maps (docs/render.md
/// measures ΔE and time against the count).
pub const DEFAULT_AREA_SAMPLES: u32 = 9;
/// The most device bytes the shadow maps may take: past it the side is
/// halved until they fit (the penumbra of an area light is the average of
/// its sub-patches' shadows, so it needs fewer texels a map).
pub const MAX_SHADOW_BYTES: u64 = 256 << 20;
/// The smallest side the maps are lowered to.
pub const MIN_SIZE: u32 = 128;

/// Sub-patches a side of the area-light grid that `samples` asks for:
/// `samples` must be a square (1, 4, 9, 16, ...).
pub fn samples_side(samples: u32) -> Result<u32, GpuError> {
    let side = (f64::from(samples).sqrt().round()) as u32;
    if samples == 0 || side * side != samples {
        return Err(Error::Invalid(format!(
            "--area-shadow-samples {samples}: expected a square (1, 4, 9, 16, 25, 36)"
        ))
        .into());
    }
    Ok(side)
}

/// Where sub-patch `(i, j)` of an `n x n` split of area light `l` sees its
/// maps from (`forward.wgsl`'s `patch_centre`): the centre of the
/// sub-rectangle `[i/n, (i+1)/n] x [j/n, (j+1)/n]` of a rectangle; for a
/// disk, sector `i` of `n` (angles `2 pi i/n ..`) and ring `j` of `n`
/// of equal area (radii `R sqrt(j/n) .. R sqrt((j+1)/n)`), at the mean
/// angle and the radius halving the ring's area. `n == 1` is the light's
/// centre.
pub fn patch_centre(l: &LightUniform, n: u32, i: u32, j: u32) -> Vec3 {
    let p = Vec3::from(l.position);
    let (e1, e2) = (Vec3::from(l.e1), Vec3::from(l.e2));
    let n = n.max(1) as f32;
    let (i, j) = (i as f32, j as f32);
    if l.kind == kind::RECT {
        p + (i + 0.5) / n * e1 + (j + 0.5) / n * e2
    } else if n <= 1.0 {
        p
    } else {
        let a = std::f32::consts::TAU * (i + 0.5) / n;
        let r = l.radius * ((j + 0.5) / n).sqrt();
        p + r * (a.cos() * e1 + a.sin() * e2)
    }
}

/// Where a light's maps are seen from, for lights with one set of maps:
/// its position, or an area light's centre.
pub fn shadow_centre(l: &LightUniform) -> Vec3 {
    if l.kind == kind::RECT || l.kind == kind::DISK {
        patch_centre(l, 1, 0, 0)
    } else {
        Vec3::from(l.position)
    }
}

/// What [`plan`] gave the lights.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Every layer's world-to-clip matrix.
    pub views: Vec<Mat4>,
    /// Sub-patches a side of each area light's split, as asked or lowered
    /// so that the layers fit.
    pub area_side: u32,
}

/// Layers a light of kind `k` takes with area lights split `side x side`.
fn layers_of(k: u32, side: u32) -> usize {
    match k {
        kind::DIRECTIONAL => 1,
        kind::RECT | kind::DISK => 6 * (side * side) as usize,
        _ => 6,
    }
}

/// Gives each light its first layer (`shadow`), an area light its split
/// (`shadow_samples`, sub-patches a side, each with six cube faces from
/// its centre) and a directional light its map's extent, and returns every
/// layer's world-to-clip matrix, for a scene within `bounds` (world
/// frame). The split is lowered from `area_side` until every light's
/// layers fit in `max_layers`; lights past that (more lights than layers
/// even unsplit) stay unshadowed (`shadow == NONE`).
pub fn plan(
    lights: &mut [LightUniform],
    bounds: (Vec3, Vec3),
    max_layers: u32,
    area_side: u32,
) -> Plan {
    let mut side = area_side.max(1);
    let need = |side: u32| -> usize { lights.iter().map(|l| layers_of(l.kind, side)).sum() };
    while side > 1 && need(side) > max_layers as usize {
        side -= 1;
    }
    let (lo, hi) = bounds;
    let centre = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(1e-6);
    let mut views = Vec::new();
    for l in lights.iter_mut() {
        let area = l.kind == kind::RECT || l.kind == kind::DISK;
        l.shadow_samples = if area { side } else { 0 };
        if views.len() + layers_of(l.kind, side) > max_layers as usize {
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
            continue;
        }
        let centres: Vec<Vec3> = if area {
            (0..side)
                .flat_map(|i| (0..side).map(move |j| (i, j)))
                .map(|(i, j)| patch_centre(l, side, i, j))
                .collect()
        } else {
            vec![Vec3::from(l.position)]
        };
        for c in centres {
            views.extend(cube_views(c, bounds));
        }
    }
    Plan {
        views,
        area_side: side,
    }
}

/// The six 90 degree views from `c` (in `FACES`' order) reaching the
/// farthest corner of `bounds`.
fn cube_views(c: Vec3, (lo, hi): (Vec3, Vec3)) -> [Mat4; 6] {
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
    FACES.map(|(dir, up)| proj * Mat4::look_to_rh(c, dir, up))
}

/// The side of `layers` maps: `size`, halved while they would take more
/// than [`MAX_SHADOW_BYTES`] (down to [`MIN_SIZE`]).
pub fn fit_size(size: u32, layers: u32) -> u32 {
    let mut s = size;
    while s > MIN_SIZE && u64::from(s) * u64::from(s) * 4 * u64::from(layers) > MAX_SHADOW_BYTES {
        s /= 2;
    }
    s
}

/// Gives `scene`'s lights their layers for area lights split into
/// `samples` sub-patches (a square), and writes the lights again: what
/// [`GpuScene::upload`] did with [`DEFAULT_AREA_SAMPLES`], for another
/// count. Returns the sub-patches a light got (fewer where the layers do
/// not fit the device's limit).
pub fn replan(gpu: &Gpu, scene: &mut GpuScene, samples: u32) -> Result<u32, GpuError> {
    let side = samples_side(samples)?;
    let data = &mut scene.data;
    let p = plan(
        &mut data.lights,
        data.bounds,
        gpu.device.limits().max_texture_array_layers,
        side,
    );
    data.shadow_views = p.views;
    if !data.lights.is_empty() {
        gpu.queue
            .write_buffer(&scene.lights, 0, bytemuck::cast_slice(&data.lights));
    }
    Ok(p.area_side * p.area_side)
}

/// The scene's shadow maps, drawn.
pub struct ShadowMaps {
    /// Texels a side (the size asked for, or lowered by [`fit_size`]).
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
    /// side or fewer ([`fit_size`]: [`ShadowMaps::size`] says).
    pub fn render(gpu: &Gpu, scene: &GpuScene, size: u32) -> Result<ShadowMaps, GpuError> {
        let device = &gpu.device;
        let views = &scene.data.shadow_views;
        let size = fit_size(size, views.len() as u32);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn rect() -> LightUniform {
        LightUniform {
            kind: kind::RECT,
            shadow: NONE,
            shadow_extent: 0.0,
            shadow_samples: 0,
            position: [0.0, 0.0, 1.0],
            cos_inner: 0.0,
            direction: [0.0, 0.0, -1.0],
            cos_outer: 0.0,
            color: [1.0; 3],
            radius: 0.0,
            e1: [0.5, 0.0, 0.0],
            _pad1: 0.0,
            e2: [0.0, 0.5, 0.0],
            _pad2: 0.0,
        }
    }

    #[test]
    fn the_sample_count_must_be_a_square() {
        assert_eq!(samples_side(1).unwrap(), 1);
        assert_eq!(samples_side(16).unwrap(), 4);
        for bad in [0, 2, 8, 15] {
            let e = samples_side(bad).unwrap_err().to_string();
            assert!(e.contains("expected a square"), "{bad}: {e}");
        }
    }

    /// 6 n^2 layers an area light: a 7 x 7 split (294) does not fit in 256,
    /// a 6 x 6 one (216) does; a point light's 6 come on top.
    #[test]
    fn the_split_is_lowered_until_the_layers_fit() {
        let bounds = (Vec3::ZERO, Vec3::ONE);
        let mut lights = vec![rect()];
        let p = plan(&mut lights, bounds, 256, 7);
        assert_eq!((p.area_side, p.views.len()), (6, 216));
        assert_eq!((lights[0].shadow, lights[0].shadow_samples), (0, 6));

        let mut point = rect();
        point.kind = kind::POINT;
        let mut lights = vec![point, rect()];
        let p = plan(&mut lights, bounds, 256, 7);
        assert_eq!((p.area_side, p.views.len()), (6, 222));
        assert_eq!(lights[1].shadow, 6);
        assert_eq!(lights[0].shadow_samples, 0);
    }

    /// The sub-patches' centres are the sub-rectangles' and cover the light
    /// symmetrically: their mean is the light's centre.
    #[test]
    fn patch_centres_average_to_the_lights_centre() {
        for l in [
            rect(),
            LightUniform {
                kind: kind::DISK,
                radius: 0.3,
                e1: [1.0, 0.0, 0.0],
                e2: [0.0, 1.0, 0.0],
                ..rect()
            },
        ] {
            let n = 4;
            let sum: Vec3 = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| patch_centre(&l, n, i, j))
                .sum();
            let mean = sum / (n * n) as f32;
            assert!(
                (mean - shadow_centre(&l)).length() < 1e-6,
                "{mean} for kind {}",
                l.kind
            );
        }
        assert_eq!(patch_centre(&rect(), 2, 1, 0), Vec3::new(0.375, 0.125, 1.0));
    }

    /// 4 S^2 bytes a layer within MAX_SHADOW_BYTES (256 MiB): 96 layers of
    /// 1024^2 take 384 MiB, of 512^2 96 MiB.
    #[test]
    fn the_maps_side_is_halved_to_fit_the_memory_bound() {
        assert_eq!(fit_size(1024, 6), 1024);
        assert_eq!(fit_size(1024, 64), 1024);
        assert_eq!(fit_size(1024, 96), 512);
        assert_eq!(fit_size(1024, 216), 512);
        assert_eq!(fit_size(256, 100_000), MIN_SIZE);
    }
}
