//! The viewer's probe view: every vertex of every irradiance grid drawn
//! as a small screen-space square coloured by its irradiance, invalid
//! vertices as magenta crosses (`shaders/probe.wgsl`).
//!
//! Input: the scene's grids ([`crate::light::grid::Grid`], scene
//! coordinates) and the frame's camera. Output: [`Probe`] instances, one a
//! vertex, drawn as instanced quads depth-tested against the scene's depth
//! (each pulled towards the eye by a hundredth of the scene's radius, so
//! that a 2D grid lying in its wall is not hidden in it). A vertex's colour
//! is the mean over its six directions `d` of `d · E_d` (the irradiance of
//! the six faces of a small cube there), tone mapped by
//! `1 - exp(-k E)` with `k` putting the median valid vertex at one half.
//! Memory: `32 V` bytes for `V` grid vertices on the host and the device,
//! plus a uniform of 96 bytes. One thread records.

use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Mat4, Vec3};
use wgpu::util::DeviceExt;

use super::pipeline::{screen_pipeline, ScreenPass};
use crate::light::grid::{direction, Grid};

/// One grid vertex as the probe pass draws it. Kept in sync with `struct
/// Probe` in `shaders/probe.wgsl` (checked by `tests/gpu/view.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Probe {
    /// Position relative to the pass's origin (scene coordinates minus
    /// the origin the scene pass draws in).
    pub pos: [f32; 3],
    /// 1 where the vertex is valid, 0 where it is not.
    pub valid: u32,
    /// Linear RGB in 0..1, tone mapped.
    pub colour: [f32; 3],
    pub _pad: f32,
}

/// The probe pass's uniform. Kept in sync with `struct ProbeView` in
/// `shaders/probe.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ProbeView {
    pub view_projection: [[f32; 4]; 4],
    pub eye: [f32; 3],
    /// Scene units each probe moves towards the eye.
    pub pull: f32,
    /// Target size in pixels.
    pub viewport: [f32; 2],
    /// Probe edge in pixels.
    pub size: f32,
    pub _pad: f32,
}

/// Probe edge in window pixels.
pub const PROBE_PIXELS: f32 = 7.0;

/// The mean over the six directions of `d · E_d`, per channel (W/m²).
pub fn mean_irradiance(v: &crate::light::grid::Vectors) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for (d, channels) in v.iter().enumerate() {
        let axis = direction(d);
        sum += Vec3::new(
            channels[0].dot(axis),
            channels[1].dot(axis),
            channels[2].dot(axis),
        );
    }
    sum / 6.0
}

/// The tone-mapping scale `k` of `1 - exp(-k E)`: the median of the valid
/// vertices' mean luminance maps to one half. Without a valid vertex of
/// positive luminance, `1`.
pub fn tone_scale(grids: &[&Grid]) -> f32 {
    let mut lum: Vec<f32> = grids
        .iter()
        .flat_map(|g| {
            g.vectors
                .iter()
                .zip(&g.valid)
                .filter(|(_, &ok)| ok)
                .map(|(v, _)| luminance(mean_irradiance(v)))
        })
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if lum.is_empty() {
        return 1.0;
    }
    let mid = lum.len() / 2;
    let (_, median, _) = lum.select_nth_unstable_by(mid, f32::total_cmp);
    std::f32::consts::LN_2 / *median
}

/// Rec. 709 luminance of linear RGB.
fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// One [`Probe`] per vertex of `grids`, in the grids' order and each
/// grid's vertex order, positions relative to `origin`.
pub fn probes(grids: &[&Grid], origin: DVec3) -> Vec<Probe> {
    let k = tone_scale(grids);
    let mut out = Vec::with_capacity(grids.iter().map(|g| g.frame.vertex_count()).sum());
    for g in grids {
        for (i, (v, &valid)) in g.vectors.iter().zip(&g.valid).enumerate() {
            let p = g.frame.position(g.frame.coords(i)) - origin;
            let e = mean_irradiance(v).max(Vec3::ZERO);
            let colour = Vec3::ONE - (-k * e).exp();
            out.push(Probe {
                pos: p.as_vec3().to_array(),
                valid: u32::from(valid),
                colour: colour.to_array(),
                _pad: 0.0,
            });
        }
    }
    out
}

/// The probe pass: its pipeline and instance buffer.
pub struct ProbePass {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    view: wgpu::Buffer,
    count: u32,
}

impl ProbePass {
    /// The pass for `probes` drawn into a colour target of `format`,
    /// depth-tested (not written) against a depth target of
    /// `depth_format` where there is one.
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        depth_format: Option<wgpu::TextureFormat>,
        probes: &[Probe],
    ) -> ProbePass {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("probe"),
            source: wgpu::ShaderSource::Wgsl(super::shaders::PROBE.source().into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("probe"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let view = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("probe view"),
            size: std::mem::size_of::<ProbeView>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // A binding may not be empty: a scene without grids gets one
        // probe that is never drawn.
        let placeholder = [Probe::zeroed()];
        let contents = if probes.is_empty() {
            &placeholder[..]
        } else {
            probes
        };
        let instances = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("probes"),
            contents: bytemuck::cast_slice(contents),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("probe"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: view.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: instances.as_entire_binding(),
                },
            ],
        });
        let pipeline = screen_pipeline(
            device,
            ScreenPass {
                label: "probe",
                module: &module,
                layout: &layout,
                buffers: &[],
                depth: depth_format.map(|format| wgpu::DepthStencilState {
                    format,
                    depth_write_enabled: Some(false),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                target: format.into(),
            },
        );
        ProbePass {
            pipeline,
            bind_group,
            view,
            count: probes.len() as u32,
        }
    }

    /// How many probes the pass draws.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Uploads the frame's camera: `view_projection` maps the pass's
    /// coordinates (see [`Probe::pos`]) to clip space, `eye` in the same
    /// coordinates, `radius` the scene's bounding radius.
    pub fn prepare(
        &self,
        queue: &wgpu::Queue,
        view_projection: Mat4,
        eye: Vec3,
        radius: f32,
        width: u32,
        height: u32,
    ) {
        let v = ProbeView {
            view_projection: view_projection.to_cols_array_2d(),
            eye: eye.to_array(),
            pull: 0.01 * radius,
            viewport: [width as f32, height as f32],
            size: PROBE_PIXELS,
            _pad: 0.0,
        };
        queue.write_buffer(&self.view, 0, bytemuck::bytes_of(&v));
    }

    /// Draws every probe into `pass` (six vertices a probe).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.count == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.draw(0..6, 0..self.count);
    }
}
