//! The GPU page pool of normal-map tiles, which `shaders/normals.wgsl`'s
//! `shading_normal` reads.
//!
//! How it works: the pool is one 2D texture array of `layers` layers of
//! `width x height` texels in one [`PoolFormat`], the codec the asset
//! stores where the device samples it ([`pages::plan`]): `Bc5RgUnorm` for
//! BC5 pages where [`Gpu::bc`] (the blocks as stored, cells of `4
//! ceil(R / 4)` texels without gutter), `Rg8Uint` for OCT8 and
//! local-OCT8 pages, `Rg16Uint` for OCT16 and local-OCT16 ones (atlases
//! with a [`GUTTER`] of one texel, [`atlas::Atlas::pack`]'s layout); a
//! pool of mixed codecs is `Rg16Uint` with the 8-bit codes widened and BC5
//! decoded on the CPU, as is every page with [`TileUpload::Decoded`].
//! `width x height` is the largest page's image, `layers = min(budget /
//! layer bytes, pages, adapter limits)`. The shader decodes each page's
//! codes as the CPU does (the local codecs and BC5 in the tangent frame of
//! [`TileFrame::basis`], rebuilt from the slot's frame in the `frames`
//! buffer, 60 bytes a slot of a resident page) and filters the decoded
//! vectors by hand, four loads, as [`crate::format::tiles::sample`] does:
//! hardware filtering of the codes would blend codes, not normals. Two
//! storage buffers map a triangle to its tile: `tris` (one [`TileTri`] per
//! triangle, its page's index in the pool's page list and its slot,
//! written once) and `pages` (one [`TilePageEntry`] per page: its layer,
//! or [`TILE_NONE`] while it is not resident, its codec and layout),
//! beside a uniform array of [`TileObject`]s turning each object's mesh
//! frame into the world frame (a pool holds the tiles of up to
//! [`MAX_OBJECTS`] scene objects, [`TilePool::for_objects`]; a page's
//! entry names its object). Making a page resident or evicting it
//! rewrites one entry of `pages`, not the triangles of the page. Input:
//! the meshes' tile addresses and each page's shape (from its 16-byte
//! header), then [`PageImage`]s as they are read. Output: the bind group
//! at `@group(3)` and residency counts. Memory on the device: `layers x
//! (texel bytes of a layer + 60 x the most tiles of a locally coded
//! page)` (at most the budget) plus `8 triangles + 36 pages + 48 x 64`
//! bytes of tables; on the host the page table and 4 bytes a triangle
//! (its page). Called from the render thread only (the reading happens
//! elsewhere, see [`super::stream`]).

use std::collections::HashMap;

use bytemuck::{Pod, Zeroable};
use glam::Mat3;

use crate::format::tiles::atlas;
use crate::format::tiles::codec::{TexelCodec, TileFrame};
use crate::format::Mesh;

use super::pages::{self, GpuCodec, PageImage, PoolFormat, TileUpload};
pub use super::pages::{page_shapes, TileError};
use super::Gpu;

/// The clamp gutter around every tile of an atlas layer, in texels: one
/// is what bilinear filtering inside the texel centres can reach (the
/// shader's own filter reads inside the centres only; the gutter keeps
/// the layout [`atlas::Atlas::pack`]'s). The shader reads it from the page entry.
pub const GUTTER: usize = 1;

/// "No page" in [`TileTri::page`] and "not resident" in
/// [`TilePageEntry::layer`]. Kept in sync with `TILE_NONE` in
/// `shaders/normals.wgsl`.
pub const TILE_NONE: u32 = u32::MAX;

/// Floats of one slot's frame in the `frames` buffer: the three vertex
/// normals, the edge and the face normal ([`TileFrame`]'s fields in
/// order). Kept in sync with `TILE_FRAME_FLOATS` in `shaders/normals.wgsl`.
pub const FRAME_FLOATS: usize = 15;

/// Device bytes of one slot's frame.
pub const FRAME_BYTES: u64 = 4 * FRAME_FLOATS as u64;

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
    /// How the shader decodes the texels: a [`GpuCodec`] discriminant.
    pub codec: u32,
    /// Edge of a tile's cell in the layer, in texels.
    pub cell: u32,
    /// The clamp gutter inside a cell ([`GUTTER`], 0 for BC5, whose rows
    /// are not flipped either).
    pub gutter: u32,
    /// The first slot's frame in the `frames` buffer while the page is
    /// resident and needs frames, else [`TILE_NONE`].
    pub frames: u32,
    /// The scene object whose asset holds the page (its rotation in the
    /// `objects` uniform).
    pub object: u32,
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

/// Scene objects whose tiles one pool holds at most: the size of the
/// `objects` uniform. Kept in sync with `TILE_OBJECTS` in
/// `shaders/normals.wgsl`.
pub const MAX_OBJECTS: usize = 64;

/// One asset's part of a pool: its mesh (the file's, whose triangle `k`
/// is the draw's `first_triangle + k`) and how many of the pool's pages,
/// in order after the previous object's, are its.
#[derive(Debug, Clone, Copy)]
pub struct PoolObject<'a> {
    pub mesh: &'a Mesh,
    pub first_triangle: u32,
    pub pages: usize,
}

/// A page as its header declares it: what sizes its atlas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PageShape {
    /// The page id (its `TILE` chunk's ident).
    pub id: u32,
    pub resolution: u16,
    pub tiles: u32,
    /// The codec the asset stores it in.
    pub codec: TexelCodec,
}

/// The resident tile pages on the device and the tables that find them.
#[derive(Debug)]
pub struct TilePool {
    shapes: Vec<PageShape>,
    /// How each page reaches the pool ([`pages::plan`]).
    codecs: Vec<GpuCodec>,
    format: PoolFormat,
    entries: Vec<TilePageEntry>,
    /// Free layers, the lowest last (taken first).
    free: Vec<u32>,
    width: u32,
    height: u32,
    layers: u32,
    /// Frames a layer has room for: the most tiles of a page that needs
    /// frames, 0 where none does.
    frames_per_layer: u32,
    /// The texture holding the pages (of `format`).
    texture: wgpu::Texture,
    frames: wgpu::Buffer,
    pages: wgpu::Buffer,
    object: wgpu::Buffer,
    /// Device bytes of the triangle and page tables.
    table_bytes: u64,
    /// Per draw triangle, its page's index, or [`TILE_NONE`].
    triangle_pages: Vec<u32>,
    layout: wgpu::BindGroupLayout,
    bind_group: wgpu::BindGroup,
    dirty: bool,
}

fn array_texture(
    device: &wgpu::Device,
    label: &str,
    format: wgpu::TextureFormat,
    (width, height, layers): (u32, u32, u32),
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: layers,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
        // An array even of one layer (compatibility mode infers `D2`).
        texture_binding_view_dimension: Some(wgpu::TextureViewDimension::D2Array),
    })
}

impl TilePool {
    /// The layout of the pool's bind group (`@group(3)` of
    /// `normals.wgsl`), for pipelines made before the pool: whatever the
    /// pool's format, binding 2 is an unsigned-integer texture array (the
    /// `Rg16Uint` or `Rg8Uint` pool, or a 1-texel stand-in) and binding 4
    /// a float one (the `Bc5RgUnorm` pool, or a stand-in).
    pub fn bind_group_layout_for(device: &wgpu::Device) -> wgpu::BindGroupLayout {
        let visibility = wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE;
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let texture = |binding, sample_type| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Texture {
                sample_type,
                view_dimension: wgpu::TextureViewDimension::D2Array,
                multisampled: false,
            },
            count: None,
        };
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tile pool"),
            entries: &[
                storage(0),
                storage(1),
                texture(2, wgpu::TextureSampleType::Uint),
                wgpu::BindGroupLayoutEntry {
                    binding: 3,
                    visibility,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                // Loaded, never filtered: a filterable BC5 texture binds
                // to an unfilterable slot.
                texture(4, wgpu::TextureSampleType::Float { filterable: false }),
                storage(5),
            ],
        })
    }

    /// A pool for `mesh`'s tiles, whose pages are `shapes`, within
    /// `budget` bytes of texels and frames; the mesh's triangle `k` is the
    /// draw's triangle `first_triangle + k` (a scene numbers its objects'
    /// triangles one after the other; the ids before it, and past it, have
    /// no tile). `upload` chooses between the stored codecs and the CPU
    /// decode ([`pages::plan`]). No page is resident yet: every triangle
    /// shades with its vertex normal until [`TilePool::upload`].
    pub fn new(
        gpu: &Gpu,
        mesh: &Mesh,
        first_triangle: u32,
        shapes: &[PageShape],
        budget: u64,
        upload: TileUpload,
    ) -> Result<Self, TileError> {
        let object = PoolObject {
            mesh,
            first_triangle,
            pages: shapes.len(),
        };
        Self::for_objects(gpu, &[object], shapes, budget, upload)
    }

    /// A pool shared by several assets' tiles (a scene's), within one
    /// budget: `shapes` holds every object's pages, the first
    /// `objects[0].pages` of them the first object's, and so on. Each
    /// object's rotation is [`TilePool::set_object_rotation`]'s.
    pub fn for_objects(
        gpu: &Gpu,
        objects: &[PoolObject<'_>],
        shapes: &[PageShape],
        budget: u64,
        upload: TileUpload,
    ) -> Result<Self, TileError> {
        if objects.len() > MAX_OBJECTS {
            return Err(TileError::TooManyObjects {
                objects: objects.len(),
                limit: MAX_OBJECTS,
            });
        }
        let limit = gpu.device.limits();
        let (format, codecs) = pages::plan(shapes, upload, gpu.bc);
        let (mut width, mut height) = (1u64, 1u64);
        let mut frames_per_layer = 0u32;
        for (s, &codec) in shapes.iter().zip(&codecs) {
            if s.resolution == 0 {
                return Err(TileError::ZeroResolution { page: s.id });
            }
            let (w, h) = format.page_size(s, codec).unwrap_or((u64::MAX, 0));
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
            if codec.needs_frames() {
                frames_per_layer = frames_per_layer.max(s.tiles);
            }
        }
        if format == PoolFormat::Bc5 {
            // Whole blocks (every BC5 page is, a pool of none is 1 x 1).
            (width, height) = (width.next_multiple_of(4), height.next_multiple_of(4));
        }
        let frame_layer_bytes = FRAME_BYTES * u64::from(frames_per_layer);
        let layer_bytes = format.bytes(width, height) + frame_layer_bytes;
        let fit = budget / layer_bytes;
        if fit == 0 && !shapes.is_empty() {
            return Err(TileError::BudgetTooSmall {
                budget,
                width,
                height,
                format,
                layer_bytes,
            });
        }
        let frame_fit = limit
            .max_storage_buffer_binding_size
            .checked_div(frame_layer_bytes)
            .unwrap_or(u64::MAX);
        let layers = fit
            .min(shapes.len() as u64)
            .min(u64::from(limit.max_texture_array_layers))
            .min(frame_fit)
            .max(1) as u32;
        // Both fit in `u32`: checked against the texture edge above.
        let (width, height) = (width as u32, height as u32);
        let limit_tris = u64::from(u32::MAX);
        let triangles = objects
            .iter()
            .map(|o| u64::from(o.first_triangle) + o.mesh.tiles.len() as u64)
            .max()
            .unwrap_or(0);
        if triangles > limit_tris {
            return Err(TileError::TooManyTriangles {
                triangles: triangles as usize,
                limit: limit_tris,
            });
        }
        let none = TileTri {
            page: TILE_NONE,
            slot: TILE_NONE,
        };
        let mut tris = vec![none; triangles as usize];
        let mut owner = vec![0u32; shapes.len()];
        let mut first_page = 0usize;
        for (k, o) in objects.iter().enumerate() {
            let end = (first_page + o.pages).min(shapes.len());
            // Page ids are the asset's own: an object finds its pages
            // among its range of the pool's list.
            let index: HashMap<u32, u32> = (first_page..end)
                .map(|i| (shapes[i].id, i as u32))
                .collect();
            owner[first_page..end].fill(k as u32);
            let at = o.first_triangle as usize;
            for (t, a) in tris[at..at + o.mesh.tiles.len()]
                .iter_mut()
                .zip(&o.mesh.tiles)
            {
                if let Some(&page) = index.get(&a.page) {
                    *t = TileTri { page, slot: a.slot };
                }
            }
            first_page = end;
        }
        let triangle_pages: Vec<u32> = tris.iter().map(|t| t.page).collect();
        // wgpu binds no empty buffer: a mesh without triangles gets one
        // entry that no draw reads.
        if tris.is_empty() {
            tris.push(none);
        }
        let entries: Vec<TilePageEntry> = shapes
            .iter()
            .zip(&codecs)
            .zip(&owner)
            .map(|((s, &codec), &object)| {
                let r = u32::from(s.resolution);
                let (cell, gutter) = match codec {
                    GpuCodec::Bc5 => (4 * r.div_ceil(4), 0),
                    _ => (r + 2 * GUTTER as u32, GUTTER as u32),
                };
                TilePageEntry {
                    layer: TILE_NONE,
                    resolution: r,
                    cols: atlas::columns(u64::from(s.tiles)).max(1) as u32,
                    tiles: s.tiles,
                    codec: codec as u32,
                    cell,
                    gutter,
                    frames: TILE_NONE,
                    object,
                }
            })
            .collect();
        let device = &gpu.device;
        let texture = array_texture(
            device,
            "tile pool",
            format.texture_format(),
            (width, height, layers),
        );
        // The binding the pool's format does not fill gets one texel.
        let stand_in_format = match format {
            PoolFormat::Bc5 => wgpu::TextureFormat::Rg16Uint,
            _ => wgpu::TextureFormat::Rg8Unorm,
        };
        let stand_in = array_texture(device, "tile pool stand-in", stand_in_format, (1, 1, 1));
        let view = |t: &wgpu::Texture| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            })
        };
        let (uint_view, float_view) = match format {
            PoolFormat::Bc5 => (view(&stand_in), view(&texture)),
            _ => (view(&texture), view(&stand_in)),
        };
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
                codec: 0,
                cell: 1,
                gutter: 0,
                frames: TILE_NONE,
                object: 0,
            }]
        } else {
            &entries
        };
        let pages = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tile pages"),
            contents: bytemuck::cast_slice(page_rows),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        });
        let frames = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tile frames"),
            // wgpu binds no empty buffer: one frame that no lookup reads.
            size: (frame_layer_bytes * u64::from(layers)).max(FRAME_BYTES),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let object = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tile object"),
            contents: bytemuck::cast_slice(&[TileObject::new(Mat3::IDENTITY); MAX_OBJECTS]),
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
                    resource: wgpu::BindingResource::TextureView(&uint_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: object.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&float_view),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: frames.as_entire_binding(),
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
            codecs,
            format,
            entries,
            free,
            width,
            height,
            layers,
            frames_per_layer,
            texture,
            frames,
            pages,
            object,
            table_bytes,
            triangle_pages,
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
    /// (a scene object's `rotate_deg`; identity by default) of the pool's
    /// only (or first) object.
    pub fn set_rotation(&self, queue: &wgpu::Queue, rotation: Mat3) {
        self.set_object_rotation(queue, 0, rotation);
    }

    /// [`TilePool::set_rotation`] of object `object` (as
    /// [`TilePool::for_objects`] numbers them); one past them is ignored.
    pub fn set_object_rotation(&self, queue: &wgpu::Queue, object: usize, rotation: Mat3) {
        if object < MAX_OBJECTS {
            queue.write_buffer(
                &self.object,
                (object * std::mem::size_of::<TileObject>()) as u64,
                bytemuck::bytes_of(&TileObject::new(rotation)),
            );
        }
    }

    /// Per draw triangle (from 0 to the last tiled object's end), its
    /// page's index in [`TilePool::shapes`], or [`TILE_NONE`]: what the
    /// viewer's residency overlay colours by.
    pub fn triangle_pages(&self) -> &[u32] {
        &self.triangle_pages
    }

    /// The pages the pool knows, by index.
    pub fn shapes(&self) -> &[PageShape] {
        &self.shapes
    }

    /// The pool's texel format.
    pub fn format(&self) -> PoolFormat {
        self.format
    }

    /// How page `index` is uploaded (what [`pages::read_page`] makes).
    pub fn codec_of(&self, index: u32) -> Option<GpuCodec> {
        self.codecs.get(index as usize).copied()
    }

    /// How many pages fit at once.
    pub fn capacity(&self) -> u32 {
        if self.shapes.is_empty() {
            0
        } else {
            self.layers
        }
    }

    /// Device bytes of one layer's texels.
    pub fn layer_texel_bytes(&self) -> u64 {
        self.format
            .bytes(u64::from(self.width), u64::from(self.height))
    }

    /// Device bytes of one layer: its texels and its slots' frames.
    pub fn layer_bytes(&self) -> u64 {
        self.layer_texel_bytes() + FRAME_BYTES * u64::from(self.frames_per_layer)
    }

    /// Device bytes of the whole texel array and frame buffer.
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

    /// Checks that `image` is page `index`'s as its header declared it and
    /// as the pool planned it: shape, codec, format, size and frames.
    pub fn check(&self, index: u32, image: &PageImage) -> Result<(), TileError> {
        let s = self.shape(index)?;
        if image.resolution != s.resolution || image.tiles != s.tiles {
            return Err(TileError::ShapeMismatch {
                page: s.id,
                expected_r: s.resolution,
                expected_tiles: s.tiles,
                found_r: usize::from(image.resolution),
                found_tiles: image.tiles as usize,
            });
        }
        let cols = self.entries.get(index as usize).map_or(0, |e| e.cols);
        let frames = if image.codec.needs_frames() {
            s.tiles as usize
        } else {
            0
        };
        let fits = self.codec_of(index) == Some(image.codec)
            && image.format == self.format
            && (image.cols == cols || s.tiles == 0)
            && image.width <= self.width
            && image.height <= self.height
            && image.frames.len() == frames
            && image.texel_bytes()
                == self
                    .format
                    .bytes(u64::from(image.width), u64::from(image.height));
        if fits {
            Ok(())
        } else {
            Err(TileError::ImageMismatch {
                page: s.id,
                width: image.width,
                height: image.height,
                format: image.format,
                codec: image.codec,
                frames: image.frames.len(),
            })
        }
    }

    /// Uploads page `index`'s image into a free layer (a page already
    /// resident keeps its layer and is rewritten), and its frames beside
    /// it; the page entry reaches the device at the next
    /// [`TilePool::flush`]. Returns the layer.
    pub fn upload(
        &mut self,
        queue: &wgpu::Queue,
        index: u32,
        image: &PageImage,
    ) -> Result<u32, TileError> {
        self.check(index, image)?;
        let layer = match self.layer_of(index) {
            Some(l) => l,
            None => self.free.pop().ok_or(TileError::PoolFull {
                page: self.shapes.get(index as usize).map_or(index, |s| s.id),
                layers: self.layers,
            })?,
        };
        if image.width > 0 && image.height > 0 {
            let (row_bytes, rows) = self.format.copy_rows(image.width, image.height);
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
                &image.bytes,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row_bytes),
                    rows_per_image: Some(rows),
                },
                wgpu::Extent3d {
                    width: image.width,
                    height: image.height,
                    depth_or_array_layers: 1,
                },
            );
        }
        let first_frame = layer * self.frames_per_layer;
        if !image.frames.is_empty() {
            let floats: Vec<f32> = image.frames.iter().flat_map(frame_floats).collect();
            queue.write_buffer(
                &self.frames,
                u64::from(first_frame) * FRAME_BYTES,
                bytemuck::cast_slice(&floats),
            );
        }
        if let Some(e) = self.entries.get_mut(index as usize) {
            e.layer = layer;
            e.frames = if image.codec.needs_frames() {
                first_frame
            } else {
                TILE_NONE
            };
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
                e.frames = TILE_NONE;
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

/// A frame as the shader reads it: [`FRAME_FLOATS`] floats.
fn frame_floats(f: &TileFrame) -> [f32; FRAME_FLOATS] {
    let mut out = [0.0; FRAME_FLOATS];
    let vectors = [f.normals[0], f.normals[1], f.normals[2], f.edge, f.face];
    for (k, v) in vectors.iter().enumerate() {
        out[3 * k..3 * k + 3].copy_from_slice(&v.to_array());
    }
    out
}
