//! The viewer's tile-residency overlay: every triangle of the scene drawn
//! again over the shaded frame, tinted by the state of its normal-map
//! tile (`shaders/residency.wgsl`).
//!
//! Input: the scene's de-indexed vertex buffer (the forward pass's, each
//! vertex carrying its triangle's global id), one [`TileState`] per
//! triangle, and the frame's view-projection. Output: a translucent tint
//! per triangle, depth-tested (equal depths pass) against the forward
//! pass's depth, so only the visible surface is tinted. The viewer sets
//! the streamed object's states each frame from its tile streamer
//! ([`ResidencyPass::update`]); other triangles keep their first state,
//! whether their asset gives them a tile at all ([`asset_states`]).
//! Memory: 4 bytes a triangle on the host and the device, a uniform of 64
//! bytes. One thread records.

use std::path::Path;

use bytemuck::{Pod, Zeroable};
use glam::Mat4;
use wgpu::util::DeviceExt;

use super::pipeline::{blended, screen_pipeline, ScreenPass};
use crate::error::{Error, Result};
use crate::format;

/// A triangle's tile, as the overlay colours it. The values are those
/// `residency.wgsl` switches on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TileState {
    /// No tile (or none loaded): shaded with its vertex normals. Orange.
    VertexNormals = 0,
    /// Its tile is on the device. Green.
    Resident = 1,
    /// Its tile is on its way. Yellow.
    Pending = 2,
}

/// The states of an asset's triangles by whether each has a tile address
/// (a tile page other than none): [`TileState::Resident`] or
/// [`TileState::VertexNormals`].
pub fn asset_states(path: &Path) -> Result<Vec<TileState>> {
    let asset = format::open_file(path)?;
    let mesh = asset.mesh().map_err(|source| Error::Format {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(mesh
        .tiles
        .iter()
        .map(|a| {
            if a.page == u32::MAX {
                TileState::VertexNormals
            } else {
                TileState::Resident
            }
        })
        .collect())
}

/// The overlay's uniform. Kept in sync with `struct ResidencyView` in
/// `shaders/residency.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ResidencyView {
    pub view_projection: [[f32; 4]; 4],
}

/// The residency overlay's pipeline and per-triangle states.
pub struct ResidencyPass {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    view: wgpu::Buffer,
    states: wgpu::Buffer,
}

impl ResidencyPass {
    /// The pass over a colour target of `format` and a depth target of
    /// `depth_format`, reading vertices laid out as `vertex_layout` (the
    /// position at location 0, the triangle id at location 3), for
    /// `states` (one a triangle, by global id).
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        vertex_layout: wgpu::VertexBufferLayout<'_>,
        states: &[TileState],
    ) -> ResidencyPass {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("residency"),
            source: wgpu::ShaderSource::Wgsl(super::shaders::RESIDENCY.source().into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("residency"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
            ],
        });
        let view = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("residency view"),
            size: std::mem::size_of::<ResidencyView>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut words: Vec<u32> = states.iter().map(|&s| s as u32).collect();
        // A binding may not be empty.
        if words.is_empty() {
            words.push(TileState::VertexNormals as u32);
        }
        let states = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("residency states"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("residency"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: view.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: states.as_entire_binding(),
                },
            ],
        });
        let pipeline = screen_pipeline(
            device,
            ScreenPass {
                label: "residency",
                module: &module,
                layout: &layout,
                buffers: &[Some(vertex_layout)],
                depth: Some(wgpu::DepthStencilState {
                    format: depth_format,
                    depth_write_enabled: Some(false),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    // The same triangles through the same matrix, but another
                    // pipeline: nothing makes their depths bit-equal, so pull
                    // them a little towards the eye.
                    bias: wgpu::DepthBiasState {
                        constant: -8,
                        slope_scale: -1.0,
                        clamp: 0.0,
                    },
                }),
                target: blended(format),
            },
        );
        ResidencyPass {
            pipeline,
            bind_group,
            view,
            states,
        }
    }

    /// Replaces the states from triangle `first` on (as tiles arrive).
    pub fn update(&self, queue: &wgpu::Queue, first: u32, states: &[TileState]) {
        let words: Vec<u32> = states.iter().map(|&s| s as u32).collect();
        if !words.is_empty() {
            queue.write_buffer(
                &self.states,
                u64::from(first) * 4,
                bytemuck::cast_slice(&words),
            );
        }
    }

    /// Uploads the frame's view-projection (the forward pass's frame).
    pub fn prepare(&self, queue: &wgpu::Queue, view_projection: Mat4) {
        let v = ResidencyView {
            view_projection: view_projection.to_cols_array_2d(),
        };
        queue.write_buffer(&self.view, 0, bytemuck::bytes_of(&v));
    }

    /// Tints the first `vertices` vertices of `buffer` into `pass`.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, buffer: &wgpu::Buffer, vertices: u32) {
        if vertices == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, buffer.slice(..));
        pass.draw(0..vertices, 0..1);
    }
}
