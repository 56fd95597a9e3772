//! Indirect light from the Irradiance Vector Grids: every grid of a scene
//! packed into one 3D texture atlas, and the WGSL function that reads it.
//!
//! Input: the scene's grids (`light::lit::load_grids`, one per object or
//! none) and an [`IndirectOptions`]. Output: an [`Indirect`]: the atlas
//! texture, a storage buffer of per-grid frames, the bind group and its
//! layout at `@group(2)` that a pipeline composing
//! `shaders/indirect.wgsl` binds, and per object the grid index its draw
//! passes to `indirect_irradiance(grid, p, n)` (scene coordinates in, W/m²
//! out, `0xffffffff` for none). Memory: on the device `8 K` bytes a texel
//! of the atlas (`K` = 7 or 12 slabs, see below; [`Indirect::bytes`]),
//! plus 96 bytes a grid; on the host the same once while uploading. One
//! thread (the caller's); nothing here runs per frame.
//!
//! Why an atlas. The paper binds 12 textures *per grid* (6 directions x
//! colour and direction); wgpu's default limit is 16 sampled textures a
//! shader stage (lavapipe offers 37), so a room of 7 objects, each with
//! its own grid, cannot be bound that way in one draw, and binding per
//! draw would need a bind group per object. Here every grid is a box in
//! one atlas, the boxes stacked in columns along z and the columns on
//! shelves in x and y, and the values of a vertex are spread over `K`
//! slabs of the same texture at the same box: one texture, one sampler,
//! one storage buffer, whatever the number of grids. Each box has a
//! one-texel border repeating its outer vertices, and a lookup clamps its
//! coordinates [`OUTSIDE`] texels beyond the centres of the outer
//! vertices, into the border: the filter then mixes an outer vertex only
//! with its own copy, whatever its weights' rounding (f32 on lavapipe, 8
//! bits of fraction on common hardware). Clamping onto the centres, a
//! coordinate that rounds a hair inwards gives the inner neighbour a
//! weight of some 2^-24 (or 2^-8), which the validity weights amplify by
//! `1/ε` when the outer vertex is invalid and the inner one valid;
//! clamping inside would do worse. A 2D grid is a box one vertex deep,
//! three texels with its border.
//!
//! Two reconstructions ([`IndirectReconstruction`]): `harmonics` (the CPU
//! default: the 9 RGB spherical-harmonic irradiance coefficients a vertex,
//! [`crate::light::grid::harmonic_coefficients`], 27 values and the
//! weight in 7 slabs; filtering the coefficients equals fitting the
//! filtered vectors, the fit being linear) and `paper` (the issue's: per
//! direction one colour and one unit direction of the compact form,
//! 6 + 6 slabs, weights `n_i²`, `max(0, n · E)`; the CPU's
//! `paper-compact`).
//!
//! Validity (the CPU's `Validity::Respect`) costs no fetch: every stored
//! value is premultiplied by a weight `a`, 1 at a valid vertex and
//! `epsilon` at an invalid one (whose values were dilated at precompute
//! time), and the shader divides by the filtered `a`. With valid weight
//! `W_v` and invalid weight `W_i` in a cell this gives `(S_v + ε S_i) /
//! (W_v + ε W_i)`: the renormalised valid corners up to a relative
//! `ε W_i / W_v`, and exactly the dilated values, plainly weighted, when
//! no corner is valid (the CPU's rule). Its effect is measured in
//! docs/render.md.

use std::sync::mpsc;

use glam::DVec3;
use half::f16;
use wgpu::util::DeviceExt;

use crate::light::grid::{self, Grid, Reconstruction};

use super::Gpu;

/// The WGSL of the indirect light: the bindings at `@group(2)` and
/// `fn indirect_irradiance(grid: u32, p: vec3<f32>, n: vec3<f32>) ->
/// vec3<f32>`. A pass composes it before its own source.
pub const WGSL: &str = include_str!("shaders/indirect.wgsl");

/// The probe compute pass ([`Indirect::probe`]), composed after [`WGSL`].
pub const PROBE_WGSL: &str = include_str!("shaders/indirect_probe.wgsl");

/// The bind group index `shaders/indirect.wgsl` declares its bindings at.
pub const GROUP: u32 = 2;

/// The grid index meaning "no grid" in `indirect_irradiance`.
pub const NO_GRID: u32 = u32::MAX;

/// How far beyond the centres of its outer vertices a lookup is clamped,
/// in texels (into the border, see the module documentation): above the
/// rounding of the coordinates (`2^-24` of the atlas size, at most 2^-13
/// texels).
pub const OUTSIDE: f32 = 1.0 / 1024.0;

/// The default weight of an invalid vertex: small enough that the valid
/// corners decide within `2^-10 W_i / W_v`, large enough that a dilated
/// value of 1/16 W/m² or more stays a normal `f16` (`2^-14 / 2^-10`).
pub const DEFAULT_EPSILON: f32 = 1.0 / 1024.0;

/// Why the grids could not be uploaded.
#[derive(Debug, thiserror::Error)]
pub enum IndirectError {
    /// A grid does not fit in a 3D texture of the device.
    #[error("grid of {object:?}: {dims:?} vertices do not fit the device's 3D textures ({limit} texels a side, {slabs} slabs of the depth)")]
    TooLarge {
        object: String,
        dims: [u32; 3],
        limit: u32,
        slabs: u32,
    },
    /// A grid's frame or values cannot be stored.
    #[error("grid of {object:?}: {what}")]
    Invalid { object: String, what: String },
    /// Reading results back from the device failed.
    #[error("reading back from the GPU: {0}")]
    Readback(String),
}

/// Which reconstruction the shader computes (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IndirectReconstruction {
    /// Band-0..2 spherical harmonics from all six directions (7 slabs).
    #[default]
    Harmonics,
    /// The paper's: compact colour and direction, weights `n_i²` (12 slabs).
    Paper,
}

impl IndirectReconstruction {
    /// RGBA16F slabs a vertex takes.
    pub fn slabs(self) -> u32 {
        match self {
            IndirectReconstruction::Harmonics => 7,
            IndirectReconstruction::Paper => 12,
        }
    }

    /// The CPU reconstruction that computes the same (`ivga reference
    /// --grids --reconstruction`).
    pub fn cpu(self) -> Reconstruction {
        match self {
            IndirectReconstruction::Harmonics => Reconstruction::Harmonics,
            IndirectReconstruction::Paper => Reconstruction::PaperCompact,
        }
    }

    fn mode(self) -> u32 {
        match self {
            IndirectReconstruction::Harmonics => 0,
            IndirectReconstruction::Paper => 1,
        }
    }
}

impl std::str::FromStr for IndirectReconstruction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "harmonics" => Ok(IndirectReconstruction::Harmonics),
            "paper" => Ok(IndirectReconstruction::Paper),
            _ => Err(format!("expected harmonics or paper, found {s:?}")),
        }
    }
}

/// How the grids are packed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndirectOptions {
    pub reconstruction: IndirectReconstruction,
    /// The weight of an invalid vertex, in `(0, 1]` (1: validity ignored).
    pub epsilon: f32,
}

impl Default for IndirectOptions {
    fn default() -> Self {
        IndirectOptions {
            reconstruction: IndirectReconstruction::default(),
            epsilon: DEFAULT_EPSILON,
        }
    }
}

/// The header of the grids' storage buffer. Kept in sync with
/// `IndirectHeader` in `shaders/indirect.wgsl` (checked against naga's
/// layout in `tests/gpu/indirect.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuHeader {
    pub mode: u32,
    pub count: u32,
    pub slab_depth: u32,
    pub slabs: u32,
    pub inv_size: [f32; 4],
}

/// One grid's frame in the storage buffer. Kept in sync with
/// `IndirectGrid` in `shaders/indirect.wgsl` (checked against naga's
/// layout in `tests/gpu/indirect.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuGrid {
    pub origin: [f32; 4],
    pub axes: [[f32; 4]; 3],
    pub last: [f32; 4],
    pub offset: [f32; 4],
}

/// One query of [`Indirect::probe`]. Kept in sync with `ProbeQuery` in
/// `shaders/indirect_probe.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ProbeQuery {
    pub p: [f32; 4],
    pub n: [f32; 4],
}

/// Where the grids lie in the atlas: its size (one slab) and each grid's
/// box corner, in the order of the grids given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub size: [u32; 3],
    pub offsets: Vec<[u32; 3]>,
}

/// Packs boxes of `dims` into an atlas of at most `limit` texels a side
/// and `depth_limit` deep: boxes stacked along z into columns as deep as
/// the deepest box (2D grids, one texel deep, share a column), the
/// largest footprints first, a box joining the first column whose
/// footprint covers its own and whose depth has room, columns on shelves
/// along x, shelves along y. `None` when they do not fit.
pub fn layout(dims: &[[u32; 3]], limit: u32, depth_limit: u32) -> Option<Layout> {
    let depth = dims.iter().map(|d| d[2]).max().unwrap_or(1).max(1);
    if depth > depth_limit || dims.iter().any(|d| d[0] > limit || d[1] > limit) {
        return None;
    }
    let mut order: Vec<usize> = (0..dims.len()).collect();
    // Largest footprints first, so that they open the columns and the
    // smaller boxes fill them.
    order.sort_by_key(|&i| {
        let d = dims[i];
        std::cmp::Reverse((u64::from(d[0]) * u64::from(d[1]), d[2]))
    });
    // Columns: footprint and the depth used.
    let mut columns: Vec<([u32; 2], u32)> = Vec::new();
    let mut placed = vec![(0usize, 0u32); dims.len()];
    for &i in &order {
        let d = dims[i];
        let found = columns
            .iter()
            .position(|(f, used)| d[0] <= f[0] && d[1] <= f[1] && used + d[2] <= depth);
        let c = match found {
            Some(c) => c,
            None => {
                columns.push(([d[0], d[1]], 0));
                columns.len() - 1
            }
        };
        placed[i] = (c, columns[c].1);
        columns[c].1 += d[2];
    }
    let mut corner = Vec::with_capacity(columns.len());
    let (mut x, mut y, mut shelf, mut width) = (0u32, 0u32, 0u32, 0u32);
    for (f, _) in &columns {
        if x + f[0] > limit {
            y += shelf;
            x = 0;
            shelf = 0;
        }
        corner.push([x, y]);
        x += f[0];
        shelf = shelf.max(f[1]);
        width = width.max(x);
    }
    let height = y + shelf;
    if height > limit {
        return None;
    }
    Some(Layout {
        size: [width.max(1), height.max(1), depth],
        offsets: placed
            .iter()
            .map(|&(c, z)| [corner[c][0], corner[c][1], z])
            .collect(),
    })
}

/// A grid's box in the atlas, texels a side: its vertices and a border
/// of one texel on every side (see the module documentation).
pub fn extent(f: &grid::Frame) -> [u32; 3] {
    f.dims.map(|n| n + 2)
}

/// The values of one vertex for the slabs of `r`, four a slab, not yet
/// weighted.
fn vertex_values(v: &grid::Vectors, r: IndirectReconstruction) -> Vec<f32> {
    match r {
        IndirectReconstruction::Harmonics => {
            let c = grid::harmonic_coefficients(v);
            let mut out: Vec<f32> = c.iter().flatten().copied().collect();
            out.push(1.0);
            out
        }
        IndirectReconstruction::Paper => {
            let c = grid::compact_as_vectors(v);
            let mut out = Vec::with_capacity(48);
            for d in &c {
                out.extend_from_slice(&d[0].to_array());
                out.push(1.0);
            }
            for d in &c {
                out.extend_from_slice(&d[1].to_array());
                out.push(1.0);
            }
            out
        }
    }
}

/// The atlas texels (RGBA16F bits, x fastest, then y, then z over every
/// slab) and the grids' frames, for grids `grids` at `layout`;
/// `origin` is subtracted from the grids' positions (the forward pass's
/// world frame is the scene's minus the world's origin), in `f64`.
pub fn pack(
    grids: &[&Grid],
    origin: DVec3,
    layout: &Layout,
    options: IndirectOptions,
) -> Result<(Vec<u16>, Vec<GpuGrid>), IndirectError> {
    let r = options.reconstruction;
    let slabs = r.slabs() as usize;
    let [w, h, d] = layout.size.map(|x| x as usize);
    let mut texels = vec![0u16; w * h * d * slabs * 4];
    let mut frames = Vec::with_capacity(grids.len());
    for (g, offset) in grids.iter().zip(&layout.offsets) {
        let f = &g.frame;
        let invalid = |what: String| IndirectError::Invalid {
            object: g.object.clone(),
            what,
        };
        let n = f.vertex_count();
        if g.vectors.len() != n || g.valid.len() != n {
            return Err(invalid(format!(
                "{} vectors and {} validity flags for {n} vertices",
                g.vectors.len(),
                g.valid.len()
            )));
        }
        for (i, v) in g.vectors.iter().enumerate() {
            let values = vertex_values(v, r);
            let a = if g.valid[i] { 1.0 } else { options.epsilon };
            let ijk = f.coords(i);
            let mut bits = [0u16; 48];
            for (b, value) in bits.iter_mut().zip(&values) {
                let stored = value * a;
                if !stored.is_finite() || stored.abs() > f16::MAX.to_f32() {
                    return Err(invalid(format!(
                        "vertex {i} {ijk:?}: value {value} does not fit a 16-bit float"
                    )));
                }
                *b = f16::from_f32(stored).to_bits();
            }
            // The vertex at its texel, and an outer vertex in the border
            // beside it too: per axis the box texels it fills.
            let spans = std::array::from_fn::<_, 3, _>(|a| {
                let (i, n) = (ijk[a], f.dims[a]);
                let lo = if i == 0 { i } else { i + 1 };
                let hi = if i + 1 == n { i + 2 } else { i + 1 };
                (offset[a] + lo) as usize..=(offset[a] + hi) as usize
            });
            for z in spans[2].clone() {
                for y in spans[1].clone() {
                    for x in spans[0].clone() {
                        for (s, four) in bits[..values.len()].chunks_exact(4).enumerate() {
                            let at = ((((s * d + z) * h) + y) * w + x) * 4;
                            texels[at..at + 4].copy_from_slice(four);
                        }
                    }
                }
            }
        }
        let axis = |a: usize| -> [f32; 4] {
            let inv = if f.dims[a] < 2 || f.spacing[a] <= 0.0 {
                0.0
            } else {
                1.0 / f.spacing[a]
            };
            let u = f.axes[a].as_vec3();
            [u.x, u.y, u.z, inv as f32]
        };
        let o = (f.origin - origin).as_vec3();
        frames.push(GpuGrid {
            origin: [o.x, o.y, o.z, 0.0],
            axes: [axis(0), axis(1), axis(2)],
            last: [
                f.dims[0].saturating_sub(1) as f32,
                f.dims[1].saturating_sub(1) as f32,
                f.dims[2].saturating_sub(1) as f32,
                OUTSIDE,
            ],
            // Vertex (0, 0, 0) is inside the border.
            offset: [
                (offset[0] + 1) as f32,
                (offset[1] + 1) as f32,
                (offset[2] + 1) as f32,
                0.0,
            ],
        });
    }
    Ok((texels, frames))
}

/// The scene's grids on the device (see the module documentation).
pub struct Indirect {
    pub layout: wgpu::BindGroupLayout,
    pub bind_group: wgpu::BindGroup,
    pub texture: wgpu::Texture,
    pub buffer: wgpu::Buffer,
    /// Per object of the scene: its grid's index, or [`NO_GRID`].
    pub grid_of_object: Vec<u32>,
    /// Where the grids lie in the atlas (one slab).
    pub atlas: Layout,
    pub options: IndirectOptions,
}

impl Indirect {
    /// The bind group layout of `shaders/indirect.wgsl` (group [`GROUP`]),
    /// for fragment and compute stages.
    pub fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
        let visibility = wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE;
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("indirect"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D3,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        })
    }

    /// Uploads `grids` (one per object of the scene, `None` where an
    /// object has none), in scene coordinates.
    pub fn upload(
        gpu: &Gpu,
        grids: &[Option<Grid>],
        options: IndirectOptions,
    ) -> Result<Indirect, IndirectError> {
        let present: Vec<&Grid> = grids.iter().flatten().collect();
        let mut next = 0u32;
        let grid_of_object = grids
            .iter()
            .map(|g| match g {
                Some(_) => {
                    next += 1;
                    next - 1
                }
                None => NO_GRID,
            })
            .collect();
        Self::build(gpu, &present, DVec3::ZERO, options, grid_of_object)
    }

    /// Uploads `grids` (grid `i` is index `i` in the shader), looked up at
    /// positions relative to `origin` (the forward pass's world frame:
    /// scene coordinates minus the world's origin).
    pub fn from_grids(
        gpu: &Gpu,
        grids: &[Grid],
        origin: DVec3,
        options: IndirectOptions,
    ) -> Result<Indirect, IndirectError> {
        let present: Vec<&Grid> = grids.iter().collect();
        let index = (0..grids.len() as u32).collect();
        Self::build(gpu, &present, origin, options, index)
    }

    fn build(
        gpu: &Gpu,
        present: &[&Grid],
        origin: DVec3,
        options: IndirectOptions,
        grid_of_object: Vec<u32>,
    ) -> Result<Indirect, IndirectError> {
        let limit = gpu.device.limits().max_texture_dimension_3d;
        let slabs = options.reconstruction.slabs();
        let dims: Vec<[u32; 3]> = present.iter().map(|g| extent(&g.frame)).collect();
        let atlas = layout(&dims, limit, limit / slabs).ok_or_else(|| {
            let worst = present
                .iter()
                .max_by_key(|g| g.frame.dims.iter().max().copied().unwrap_or(0))
                .map(|g| (g.object.clone(), g.frame.dims))
                .unwrap_or_default();
            IndirectError::TooLarge {
                object: worst.0,
                dims: worst.1,
                limit,
                slabs,
            }
        })?;
        if !(options.epsilon > 0.0 && options.epsilon <= 1.0) {
            return Err(IndirectError::Invalid {
                object: String::new(),
                what: format!("epsilon {} outside (0, 1]", options.epsilon),
            });
        }
        let (texels, mut frames) = pack(present, origin, &atlas, options)?;
        let size = wgpu::Extent3d {
            width: atlas.size[0],
            height: atlas.size[1],
            depth_or_array_layers: atlas.size[2] * slabs,
        };
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("indirect atlas"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D3,
            format: wgpu::TextureFormat::Rgba16Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
            texture_binding_view_dimension: Some(wgpu::TextureViewDimension::D3),
        });
        gpu.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&texels),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(atlas.size[0] * 8),
                rows_per_image: Some(atlas.size[1]),
            },
            size,
        );
        let header = GpuHeader {
            mode: options.reconstruction.mode(),
            count: frames.len() as u32,
            slab_depth: atlas.size[2],
            slabs,
            inv_size: [
                1.0 / size.width as f32,
                1.0 / size.height as f32,
                1.0 / size.depth_or_array_layers as f32,
                0.0,
            ],
        };
        // A runtime-sized array binds with at least one element.
        if frames.is_empty() {
            frames.push(bytemuck::Zeroable::zeroed());
        }
        let mut bytes = bytemuck::bytes_of(&header).to_vec();
        bytes.extend_from_slice(bytemuck::cast_slice(&frames));
        let buffer = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("indirect grids"),
                contents: &bytes,
                usage: wgpu::BufferUsages::STORAGE,
            });
        let sampler = gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("indirect"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let layout = Self::bind_group_layout(&gpu.device);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("indirect"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        Ok(Indirect {
            layout,
            bind_group,
            texture,
            buffer,
            grid_of_object,
            atlas,
            options,
        })
    }

    /// No grids at all: every lookup gives zero (a scene without grids,
    /// or `--light direct`).
    pub fn none(gpu: &Gpu) -> Result<Indirect, IndirectError> {
        Self::upload(gpu, &[], IndirectOptions::default())
    }

    /// The forward pass's indirect-light part: this module's WGSL with its
    /// bind group.
    pub fn plugin(&self) -> super::forward::Plugin<'_> {
        super::forward::Plugin {
            wgsl: WGSL,
            layout: &self.layout,
            group: &self.bind_group,
            bytes: self.bytes(),
        }
    }

    /// Device memory of the grids: the atlas and the frames, bytes.
    pub fn bytes(&self) -> u64 {
        let s = self.texture.size();
        u64::from(s.width) * u64::from(s.height) * u64::from(s.depth_or_array_layers) * 8
            + self.buffer.size()
    }

    /// Evaluates `indirect_irradiance` on the device at each `(grid, p,
    /// n)` (scene coordinates), by a compute pass over the queries: the
    /// function the forward pass calls, for checking it against the CPU.
    pub fn probe(
        &self,
        gpu: &Gpu,
        queries: &[(u32, DVec3, DVec3)],
    ) -> Result<Vec<[f32; 3]>, IndirectError> {
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        let device = &gpu.device;
        let source = [WGSL, PROBE_WGSL].concat();
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("indirect probe"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let storage = |read_only: bool| wgpu::BindGroupLayoutEntry {
            binding: u32::from(!read_only),
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let probe_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("indirect probe"),
            entries: &[storage(true), storage(false)],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("indirect probe"),
            bind_group_layouts: &[Some(&probe_layout), None, Some(&self.layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("indirect probe"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("probe"),
            compilation_options: Default::default(),
            cache: None,
        });
        let q: Vec<ProbeQuery> = queries
            .iter()
            .map(|&(g, p, n)| {
                let (p, n) = (p.as_vec3(), n.as_vec3());
                ProbeQuery {
                    p: [p.x, p.y, p.z, f32::from_bits(g)],
                    n: [n.x, n.y, n.z, 0.0],
                }
            })
            .collect();
        let queries_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("probe queries"),
            contents: bytemuck::cast_slice(&q),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let out_bytes = (q.len() * 16) as u64;
        let results = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("probe results"),
            size: out_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("probe readback"),
            size: out_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("indirect probe"),
            layout: &probe_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: queries_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: results.as_entire_binding(),
                },
            ],
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.set_bind_group(GROUP, &self.bind_group, &[]);
            // Workgroups of 64, at most 65535 of them in x (wgpu's
            // default limit): the shader indexes by x alone.
            let groups = q.len().div_ceil(64);
            if groups > 65535 {
                return Err(IndirectError::Readback(format!(
                    "{} queries: at most {} a probe",
                    q.len(),
                    65535 * 64
                )));
            }
            pass.dispatch_workgroups(groups as u32, 1, 1);
        }
        encoder.copy_buffer_to_buffer(&results, 0, &readback, 0, out_bytes);
        gpu.queue.submit([encoder.finish()]);
        let (tx, rx) = mpsc::channel();
        readback.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| IndirectError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| IndirectError::Readback(e.to_string()))?
            .map_err(|e| IndirectError::Readback(e.to_string()))?;
        let view = readback
            .get_mapped_range(..)
            .map_err(|e| IndirectError::Readback(e.to_string()))?;
        let values: &[[f32; 4]] = bytemuck::cast_slice(&view);
        let out = values.iter().map(|v| [v[0], v[1], v[2]]).collect();
        drop(view);
        readback.unmap();
        Ok(out)
    }
}
