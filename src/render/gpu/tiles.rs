//! The GPU page pool of normal-map tiles, which `shaders/normals.wgsl`'s
//! `shading_normal` reads.
//!
//! How it works: the pool is one `Rg16Uint` 2D texture array of
//! `layers` layers of `width x height` texels, `width x height` the
//! largest atlas ([`Atlas::pack`] with a [`GUTTER`] of one texel) among the
//! asset's pages, and `layers = min(budget / (4 width height), pages,
//! adapter limit)`. One layer holds one page's atlas, its OCT16 codes as
//! the file stores them (the shader decodes them as [`crate::format::oct`]
//! does and filters the decoded vectors by hand, four loads, as
//! [`crate::format::tiles::sample`] does: hardware filtering of the codes
//! would blend octahedral coordinates, not normals). Two storage buffers
//! map a triangle to its tile: `tris` (one [`TileTri`] per triangle, its
//! page's index in the pool's page list and its slot, written once) and
//! `pages` (one [`TilePageEntry`] per page: its layer, or [`TILE_NONE`]
//! while it is not resident, and the atlas shape), beside a uniform
//! [`TileObject`] turning the mesh frame into the world frame. Making a page resident
//! or evicting it rewrites one entry of `pages`, not the triangles of the
//! page. Input: the mesh's tile addresses and each page's shape (from its
//! 16-byte header), then atlases as they are decoded. Output: the bind
//! group at `@group(3)` and residency counts. Memory on the device: `4
//! width height layers` bytes of texels (at most the budget) plus `8
//! triangles + 16 pages` bytes of tables; on the host the same tables.
//! Called from the render thread only (the decoding happens elsewhere,
//! see [`super::stream`]).
//!
//! Other codecs: a page that the asset stores in another texel codec is
//! decoded on the CPU into normals and re-encoded as OCT16 into the same
//! [`Atlas`] (exact to OCT16's rounding, below 1e-4 rad); a GPU-native one
//! (BC5 where [`Gpu::bc`]) would get its own `Bc5RgUnorm` array beside this
//! one and a codec field in [`TilePageEntry`], once the format stores it.

use std::collections::HashMap;

use bytemuck::{Pod, Zeroable};
use glam::Mat3;

use crate::format::tiles::atlas::Atlas;
use crate::format::{FormatError, Mesh};

use super::Gpu;

/// The clamp gutter around every tile of a pool layer, in texels: one is
/// what bilinear filtering inside the texel centres can reach. Kept in
/// sync with `TILE_GUTTER` in `shaders/normals.wgsl`.
pub const GUTTER: usize = 1;

/// "No page" in [`TileTri::page`] and "not resident" in
/// [`TilePageEntry::layer`]. Kept in sync with `TILE_NONE` in
/// `shaders/normals.wgsl`.
pub const TILE_NONE: u32 = u32::MAX;

/// The texel format of the pool: OCT16's two codes, unfiltered.
pub const TEXEL_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg16Uint;

/// Bytes of one OCT16 texel in the pool.
const TEXEL_BYTES: u64 = 4;

/// One triangle's tile. Needs to be kept in sync with `TileTri` in
/// `shaders/normals.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct TileTri {
    /// Index of the page in the pool's page list, or [`TILE_NONE`].
    pub page: u32,
    pub slot: u32,
}

/// One page's place in the pool. Needs to be kept in sync with
/// `TilePageEntry` in `shaders/normals.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct TilePageEntry {
    /// The texture layer holding the page, or [`TILE_NONE`].
    pub layer: u32,
    /// Tile edge `R` in texels.
    pub resolution: u32,
    /// Tiles per atlas row ([`Atlas::cols`]).
    pub cols: u32,
    /// Tiles in the page; a slot past them has no tile.
    pub tiles: u32,
}

/// The asset's frame in the world. Needs to be kept in sync with
/// `TileObject` in `shaders/normals.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct TileObject {
    /// Mesh frame to world frame, three columns (WGSL pads each to 16
    /// bytes).
    pub rotation: [[f32; 4]; 3],
}

impl TileObject {
    pub fn new(rotation: Mat3) -> Self {
        let c = |v: glam::Vec3| [v.x, v.y, v.z, 0.0];
        TileObject {
            rotation: [c(rotation.x_axis), c(rotation.y_axis), c(rotation.z_axis)],
        }
    }
}

/// A page as its header declares it: what sizes its atlas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PageShape {
    /// The page id (its `TILE` chunk's ident).
    pub id: u32,
    pub resolution: u16,
    pub tiles: u32,
}

/// Why a pool could not be made or a page not placed.
#[derive(Debug, thiserror::Error)]
pub enum TileError {
    #[error(
        "--gpu-budget of {budget} bytes holds no tile page: one pool layer of {width} x {height} \
         OCT16 texels (the largest page's atlas) takes {layer_bytes} bytes"
    )]
    BudgetTooSmall {
        budget: u64,
        width: u64,
        height: u64,
        layer_bytes: u64,
    },
    #[error(
        "tile page {page}: its atlas of {width} x {height} texels exceeds the adapter's \
         {limit}-texel 2D texture edge"
    )]
    PageTooLarge {
        page: u32,
        width: u64,
        height: u64,
        limit: u32,
    },
    #[error(
        "tile page {page}: its header declared {expected_tiles} tiles of {expected_r}x{expected_r}, \
         its texels are {found_tiles} tiles of {found_r}x{found_r}"
    )]
    ShapeMismatch {
        page: u32,
        expected_r: u16,
        expected_tiles: u32,
        found_r: usize,
        found_tiles: usize,
    },
    #[error("tile page {page}: a resolution of 0 texels")]
    ZeroResolution { page: u32 },
    #[error("the mesh has {triangles} triangles; the GPU tile table holds at most {limit}")]
    TooManyTriangles { triangles: usize, limit: u64 },
    #[error("tile page index {index} is not one of the pool's {pages} pages")]
    UnknownPage { index: u32, pages: usize },
    #[error("the tile pool is full: page {page} needs a layer, all {layers} are taken")]
    PoolFull { page: u32, layers: u32 },
    #[error("reading tile page {page}: {source}")]
    Read {
        page: u32,
        #[source]
        source: FormatError,
    },
    #[error("the tile decoding thread stopped")]
    WorkerStopped,
}

/// The resident tile pages on the device and the tables that find them.
#[derive(Debug)]
pub struct TilePool {
    shapes: Vec<PageShape>,
    entries: Vec<TilePageEntry>,
    /// Free layers, the lowest last (taken first).
    free: Vec<u32>,
    width: u32,
    height: u32,
    layers: u32,
    texture: wgpu::Texture,
    pages: wgpu::Buffer,
    object: wgpu::Buffer,
    /// Device bytes of the triangle and page tables.
    table_bytes: u64,
    layout: wgpu::BindGroupLayout,
    bind_group: wgpu::BindGroup,
    dirty: bool,
}

impl TilePool {
    /// The layout of the pool's bind group (`@group(3)` of
    /// `normals.wgsl`), for pipelines made before the pool.
    pub fn bind_group_layout_for(device: &wgpu::Device) -> wgpu::BindGroupLayout {
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tile pool"),
            entries: &[
                storage(0),
                storage(1),
                wgpu::BindGroupLayoutEntry {
                    binding: 3,
                    visibility: wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        })
    }

    /// A pool for `mesh`'s tiles, whose pages are `shapes`, within
    /// `budget` bytes of texels; the mesh's triangle `k` is the draw's
    /// triangle `first_triangle + k` (a scene numbers its objects'
    /// triangles one after the other; the ids before it, and past it, have
    /// no tile). No page is resident yet: every triangle shades with its
    /// vertex normal until [`TilePool::upload`].
    pub fn new(
        gpu: &Gpu,
        mesh: &Mesh,
        first_triangle: u32,
        shapes: &[PageShape],
        budget: u64,
    ) -> Result<Self, TileError> {
        let limit = gpu.device.limits();
        let (mut width, mut height) = (1u64, 1u64);
        for s in shapes {
            if s.resolution == 0 {
                return Err(TileError::ZeroResolution { page: s.id });
            }
            let (w, h) =
                Atlas::size_for(u64::from(s.tiles), s.resolution, GUTTER).unwrap_or((u64::MAX, 0));
            let edge = u64::from(limit.max_texture_dimension_2d);
            if w > edge || h > edge {
                return Err(TileError::PageTooLarge {
                    page: s.id,
                    width: w,
                    height: h,
                    limit: limit.max_texture_dimension_2d,
                });
            }
            (width, height) = (width.max(w), height.max(h));
        }
        let layer_bytes = TEXEL_BYTES * width * height;
        let fit = budget / layer_bytes;
        if fit == 0 && !shapes.is_empty() {
            return Err(TileError::BudgetTooSmall {
                budget,
                width,
                height,
                layer_bytes,
            });
        }
        let layers = fit
            .min(shapes.len() as u64)
            .min(u64::from(limit.max_texture_array_layers))
            .max(1) as u32;
        // Both fit in `u32`: checked against the texture edge above.
        let (width, height) = (width as u32, height as u32);
        let limit_tris = u64::from(u32::MAX);
        let triangles = u64::from(first_triangle) + mesh.tiles.len() as u64;
        if triangles > limit_tris {
            return Err(TileError::TooManyTriangles {
                triangles: triangles as usize,
                limit: limit_tris,
            });
        }
        let index: HashMap<u32, u32> = shapes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id, i as u32))
            .collect();
        let none = TileTri {
            page: TILE_NONE,
            slot: TILE_NONE,
        };
        let mut tris: Vec<TileTri> = std::iter::repeat_n(none, first_triangle as usize)
            .chain(mesh.tiles.iter().map(|a| match index.get(&a.page) {
                Some(&page) => TileTri { page, slot: a.slot },
                None => none,
            }))
            .collect();
        // wgpu binds no empty buffer: a mesh without triangles gets one
        // entry that no draw reads.
        if tris.is_empty() {
            tris.push(none);
        }
        let entries: Vec<TilePageEntry> = shapes
            .iter()
            .map(|s| {
                let cols = Atlas::size_for(u64::from(s.tiles), s.resolution, GUTTER)
                    .map_or(1, |(w, _)| {
                        w / (u64::from(s.resolution) + 2 * GUTTER as u64)
                    });
                TilePageEntry {
                    layer: TILE_NONE,
                    resolution: u32::from(s.resolution),
                    cols: cols as u32,
                    tiles: s.tiles,
                }
            })
            .collect();
        let device = &gpu.device;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("tile pool"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: layers,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TEXEL_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
            // An array even of one layer (compatibility mode infers `D2`).
            texture_binding_view_dimension: Some(wgpu::TextureViewDimension::D2Array),
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        use wgpu::util::DeviceExt;
        let tris_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tile triangles"),
            contents: bytemuck::cast_slice(&tris),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let page_rows: &[TilePageEntry] = if entries.is_empty() {
            &[TilePageEntry {
                layer: TILE_NONE,
                resolution: 1,
                cols: 1,
                tiles: 0,
            }]
        } else {
            &entries
        };
        let pages = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tile pages"),
            contents: bytemuck::cast_slice(page_rows),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        });
        let object = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tile object"),
            contents: bytemuck::bytes_of(&TileObject::new(Mat3::IDENTITY)),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let table_bytes =
            (std::mem::size_of_val(tris.as_slice()) + std::mem::size_of_val(page_rows)) as u64;
        let layout = Self::bind_group_layout_for(device);
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tile pool"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: tris_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: pages.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: object.as_entire_binding(),
                },
            ],
        });
        let free = if shapes.is_empty() {
            Vec::new()
        } else {
            (0..layers).rev().collect()
        };
        Ok(TilePool {
            shapes: shapes.to_vec(),
            entries,
            free,
            width,
            height,
            layers,
            texture,
            pages,
            object,
            table_bytes,
            layout,
            bind_group,
            dirty: false,
        })
    }

    /// The layout of [`TilePool::bind_group`].
    pub fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.layout
    }

    /// The bind group `normals.wgsl` reads at `@group(3)`.
    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.bind_group
    }

    /// The forward pass's shading-normal plugin: `normals.wgsl` with this
    /// pool's bind group.
    pub fn plugin(&self) -> super::forward::Plugin<'_> {
        super::forward::Plugin {
            wgsl: super::shaders::NORMALS,
            layout: &self.layout,
            group: &self.bind_group,
            bytes: self.pool_bytes() + self.table_bytes,
        }
    }

    /// Sets the rotation from the asset's mesh frame to the world frame
    /// (a scene object's `rotate_deg`; identity by default).
    pub fn set_rotation(&self, queue: &wgpu::Queue, rotation: Mat3) {
        queue.write_buffer(
            &self.object,
            0,
            bytemuck::bytes_of(&TileObject::new(rotation)),
        );
    }

    /// The pages the pool knows, by index.
    pub fn shapes(&self) -> &[PageShape] {
        &self.shapes
    }

    /// How many pages fit at once.
    pub fn capacity(&self) -> u32 {
        if self.shapes.is_empty() {
            0
        } else {
            self.layers
        }
    }

    /// Device bytes of one layer.
    pub fn layer_bytes(&self) -> u64 {
        TEXEL_BYTES * u64::from(self.width) * u64::from(self.height)
    }

    /// Device bytes of the whole texel array.
    pub fn pool_bytes(&self) -> u64 {
        self.layer_bytes() * u64::from(self.capacity())
    }

    /// Pages resident now.
    pub fn resident(&self) -> u32 {
        self.capacity() - self.free.len() as u32
    }

    /// Whether a layer is free.
    pub fn has_free_layer(&self) -> bool {
        !self.free.is_empty()
    }

    /// The layer holding page `index`, if it is resident.
    pub fn layer_of(&self, index: u32) -> Option<u32> {
        let e = self.entries.get(index as usize)?;
        (e.layer != TILE_NONE).then_some(e.layer)
    }

    fn shape(&self, index: u32) -> Result<PageShape, TileError> {
        self.shapes
            .get(index as usize)
            .copied()
            .ok_or(TileError::UnknownPage {
                index,
                pages: self.shapes.len(),
            })
    }

    /// Checks that `atlas` is page `index`'s as its header declared it.
    pub fn check(&self, index: u32, atlas: &Atlas) -> Result<(), TileError> {
        let s = self.shape(index)?;
        let cols = self
            .entries
            .get(index as usize)
            .map_or(0, |e| e.cols as usize);
        let cell = atlas.resolution + 2 * atlas.gutter;
        let found_tiles = (atlas.width / cell.max(1)) * (atlas.height / cell.max(1));
        let fits = atlas.resolution == usize::from(s.resolution)
            && atlas.gutter == GUTTER
            && (atlas.cols == cols || s.tiles == 0)
            && found_tiles >= s.tiles as usize
            && atlas.width <= self.width as usize
            && atlas.height <= self.height as usize;
        if fits {
            Ok(())
        } else {
            Err(TileError::ShapeMismatch {
                page: s.id,
                expected_r: s.resolution,
                expected_tiles: s.tiles,
                found_r: atlas.resolution,
                found_tiles,
            })
        }
    }

    /// Uploads page `index`'s atlas into a free layer (a page already
    /// resident keeps its layer and is rewritten); the page entry reaches
    /// the device at the next [`TilePool::flush`]. Returns the layer.
    pub fn upload(
        &mut self,
        queue: &wgpu::Queue,
        index: u32,
        atlas: &Atlas,
    ) -> Result<u32, TileError> {
        self.check(index, atlas)?;
        let layer = match self.layer_of(index) {
            Some(l) => l,
            None => self.free.pop().ok_or(TileError::PoolFull {
                page: self.shapes.get(index as usize).map_or(index, |s| s.id),
                layers: self.layers,
            })?,
        };
        if atlas.width > 0 && atlas.height > 0 {
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: 0,
                        y: 0,
                        z: layer,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                bytemuck::cast_slice(&atlas.texels),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(atlas.width as u32 * TEXEL_BYTES as u32),
                    rows_per_image: Some(atlas.height as u32),
                },
                wgpu::Extent3d {
                    width: atlas.width as u32,
                    height: atlas.height as u32,
                    depth_or_array_layers: 1,
                },
            );
        }
        if let Some(e) = self.entries.get_mut(index as usize) {
            e.layer = layer;
        }
        self.dirty = true;
        Ok(layer)
    }

    /// Makes page `index` non-resident (its triangles shade with vertex
    /// normals from the next [`TilePool::flush`]); its layer becomes free.
    pub fn evict(&mut self, index: u32) {
        if let Some(e) = self.entries.get_mut(index as usize) {
            if e.layer != TILE_NONE {
                self.free.push(e.layer);
                // The lowest free layer is taken first, whatever the
                // eviction order: placements depend on residency alone.
                self.free.sort_unstable_by_key(|&l| std::cmp::Reverse(l));
                e.layer = TILE_NONE;
                self.dirty = true;
            }
        }
    }

    /// Writes the page table to the device if residency changed since the
    /// last flush; call once a frame before drawing.
    pub fn flush(&mut self, queue: &wgpu::Queue) {
        if self.dirty && !self.entries.is_empty() {
            queue.write_buffer(&self.pages, 0, bytemuck::cast_slice(&self.entries));
        }
        self.dirty = false;
    }
}

/// The pages of an asset as their headers declare them, in file order;
/// a page whose chunk cannot be read (the header check reads and checks
/// the whole stored chunk) is its error, so that a caller can go on
/// without it.
pub fn page_shapes<S: crate::format::RangeSource>(
    asset: &crate::format::Asset<S>,
) -> Vec<Result<PageShape, TileError>> {
    asset
        .tile_pages()
        .into_iter()
        .map(|id| {
            let h = asset
                .tile_page_header(id)
                .map_err(|source| TileError::Read { page: id, source })?;
            Ok(PageShape {
                id,
                resolution: h.resolution,
                tiles: h.tile_count,
            })
        })
        .collect()
}
