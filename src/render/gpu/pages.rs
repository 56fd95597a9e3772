//! What a tile page becomes on its way to the GPU pool: a [`PageImage`],
//! the page's level 0 in the codec the pool samples, laid out as the pool's
//! layer holds it.
//!
//! Input: an asset, a page's [`PageShape`] and the [`GpuCodec`] the pool
//! planned for it ([`plan`]: the stored codec where the device samples it,
//! else OCT16 decoded on the CPU). Output: the image's bytes and, for the
//! codecs that decode in the page's tangent frames, one [`TileFrame`] per
//! slot. The stored codes are not decoded: OCT16 and OCT8 codes are copied
//! into an [`Atlas`] (one texel of clamp gutter, rows flipped, 4 or 2 bytes
//! a texel), the local codecs' byte planes are interleaved and their zigzag
//! undone on the way, BC5 blocks are copied as stored (the page is one BC5
//! image already, `format::tiles::codec`'s grid of cells). Memory: the
//! stored level and the image, at most [`Atlas::pack`]'s limit of texels
//! at 4 bytes, plus 60 bytes a tile of frames. Runs on the streamer's
//! decoding threads; nothing here touches the device. Also here: what
//! each page's header declares ([`page_shapes`], read before the pool is
//! made) and the errors of the pool and the streamer ([`TileError`]).

use crate::format::tiles::atlas::{Atlas, MAX_ATLAS_TEXELS};
use crate::format::tiles::codec::{self, TexelCodec, TileFrame};
use crate::format::{Asset, FormatError, RangeSource, TilePage};

use super::tiles::{PageShape, GUTTER};

/// How the shader reads a page's texels. The discriminants are the
/// `CODEC_*` constants of `shaders/normals.wgsl` (kept in sync).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GpuCodec {
    /// OCT16 codes in the mesh frame (also every page decoded on the CPU).
    Oct16 = 0,
    /// OCT16 codes in the tile's local frame.
    LocalOct16 = 1,
    /// OCT8 codes in the mesh frame.
    Oct8 = 2,
    /// OCT8 codes in the local frame.
    LocalOct8 = 3,
    /// BC5 blocks: the local frame's `x` and `y`.
    Bc5 = 4,
}

impl GpuCodec {
    /// Whether the shader needs the slots' tangent frames.
    pub fn needs_frames(self) -> bool {
        matches!(self, Self::LocalOct16 | Self::LocalOct8 | Self::Bc5)
    }

    /// How the shader reads `codec`'s stored codes as they are.
    fn native(codec: TexelCodec) -> Self {
        match codec {
            TexelCodec::Oct16 => Self::Oct16,
            TexelCodec::LocalOct16 => Self::LocalOct16,
            TexelCodec::Oct8 => Self::Oct8,
            TexelCodec::LocalOct8 => Self::LocalOct8,
            TexelCodec::Bc5 => Self::Bc5,
        }
    }
}

/// The texel format of a pool's layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolFormat {
    /// `Rg16Uint`: OCT16 codes, and OCT8 codes widened, 4 bytes a texel.
    Rg16,
    /// `Rg8Uint`: OCT8 codes, 2 bytes a texel.
    Rg8,
    /// `Bc5RgUnorm`: 16 bytes a 4 x 4 block, 1 byte a texel.
    Bc5,
}

impl PoolFormat {
    pub fn texture_format(self) -> wgpu::TextureFormat {
        match self {
            Self::Rg16 => wgpu::TextureFormat::Rg16Uint,
            Self::Rg8 => wgpu::TextureFormat::Rg8Uint,
            Self::Bc5 => wgpu::TextureFormat::Bc5RgUnorm,
        }
    }

    /// Device bytes of `width x height` texels (BC5: both multiples of 4).
    pub fn bytes(self, width: u64, height: u64) -> u64 {
        match self {
            Self::Rg16 => 4 * width * height,
            Self::Rg8 => 2 * width * height,
            Self::Bc5 => width * height,
        }
    }

    /// Bytes of one row of texels, or of 4 x 4 blocks for BC5, and the
    /// number of such rows, for a copy of `width x height` texels.
    pub fn copy_rows(self, width: u32, height: u32) -> (u32, u32) {
        match self {
            Self::Rg16 => (4 * width, height),
            Self::Rg8 => (2 * width, height),
            Self::Bc5 => (16 * width.div_ceil(4), height.div_ceil(4)),
        }
    }

    /// Width and height of the layer that holds a page of `shape`
    /// uploaded as `codec`; `None` past `u64`.
    pub fn page_size(self, shape: &PageShape, codec: GpuCodec) -> Option<(u64, u64)> {
        if codec == GpuCodec::Bc5 {
            let (cols, rows) = codec::bc5_grid(u64::from(shape.tiles));
            let cell = 4 * u64::from(shape.resolution.max(1)).div_ceil(4);
            Some((cols.checked_mul(cell)?, rows.checked_mul(cell)?))
        } else {
            Atlas::size_for(u64::from(shape.tiles), shape.resolution, GUTTER)
        }
    }
}

/// Whether pages go to the GPU in the codec they are stored in where the
/// device samples it, or are all decoded on the CPU to OCT16.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TileUpload {
    #[default]
    AsStored,
    Decoded,
}

impl TileUpload {
    /// `IVGA_TILE_UPLOAD=decoded` forces the CPU decode (to compare the
    /// two paths on one adapter); anything else, or nothing, is
    /// [`TileUpload::AsStored`].
    pub fn from_env() -> Self {
        match std::env::var("IVGA_TILE_UPLOAD") {
            Ok(v) if v.eq_ignore_ascii_case("decoded") => Self::Decoded,
            _ => Self::AsStored,
        }
    }
}

/// The pool's format for `shapes` and each page's codec in it: one format
/// for all, so that a page fits any layer. BC5 where every page is BC5 and
/// the device samples BC (`bc`); `Rg8` where every page is 8-bit; else
/// `Rg16`, where 8-bit codes are widened and BC5 is decoded on the CPU.
pub fn plan(shapes: &[PageShape], upload: TileUpload, bc: bool) -> (PoolFormat, Vec<GpuCodec>) {
    let all = |f: fn(TexelCodec) -> bool| !shapes.is_empty() && shapes.iter().all(|s| f(s.codec));
    if upload == TileUpload::Decoded {
        return (PoolFormat::Rg16, vec![GpuCodec::Oct16; shapes.len()]);
    }
    if bc && all(|c| c == TexelCodec::Bc5) {
        return (PoolFormat::Bc5, vec![GpuCodec::Bc5; shapes.len()]);
    }
    let codecs: Vec<GpuCodec> = shapes
        .iter()
        .map(|s| match s.codec {
            TexelCodec::Bc5 => GpuCodec::Oct16,
            c => GpuCodec::native(c),
        })
        .collect();
    if all(|c| matches!(c, TexelCodec::Oct8 | TexelCodec::LocalOct8)) {
        (PoolFormat::Rg8, codecs)
    } else {
        (PoolFormat::Rg16, codecs)
    }
}

/// A page's level 0 as a pool layer holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PageImage {
    pub codec: GpuCodec,
    pub format: PoolFormat,
    pub width: u32,
    pub height: u32,
    pub resolution: u16,
    pub tiles: u32,
    /// Tiles per row.
    pub cols: u32,
    /// The texels in `format`, rows from the top (BC5: block rows).
    pub bytes: Vec<u8>,
    /// One per slot where `codec.needs_frames()`, else empty.
    pub frames: Vec<TileFrame>,
}

impl PageImage {
    /// The OCT16 atlas of a page of `tiles` tiles as an `Rg16` image (the
    /// CPU-decoded path).
    pub fn oct16(atlas: &Atlas, tiles: u32) -> Self {
        let mut image = Self::codes(atlas, GpuCodec::Oct16, PoolFormat::Rg16, Vec::new());
        image.tiles = tiles;
        image
    }

    /// An atlas of codes (OCT16's, or OCT8's in the low byte of each) as
    /// `format`'s bytes.
    fn codes(atlas: &Atlas, codec: GpuCodec, format: PoolFormat, frames: Vec<TileFrame>) -> Self {
        let bytes = match format {
            PoolFormat::Rg8 => atlas
                .texels
                .iter()
                // The codes are below 256, except the filler of cells past
                // the last tile, which no lookup reads.
                .flat_map(|q| [q[0] as u8, q[1] as u8])
                .collect(),
            _ => atlas
                .texels
                .iter()
                .flat_map(|q| {
                    let (a, b) = (q[0].to_le_bytes(), q[1].to_le_bytes());
                    [a[0], a[1], b[0], b[1]]
                })
                .collect(),
        };
        PageImage {
            codec,
            format,
            width: atlas.width as u32,
            height: atlas.height as u32,
            resolution: atlas.resolution as u16,
            tiles: 0,
            cols: atlas.cols as u32,
            bytes,
            frames,
        }
    }

    /// Device bytes of the texels (the frames are counted by the pool).
    pub fn texel_bytes(&self) -> u64 {
        self.bytes.len() as u64
    }
}

/// A worker's job: page `shape.id` read from `asset` as `codec` in a pool
/// of `format`.
pub fn read_page<S: RangeSource>(
    asset: &Asset<S>,
    shape: PageShape,
    codec: GpuCodec,
    format: PoolFormat,
) -> Result<PageImage, TileError> {
    let read = |source| TileError::Read {
        page: shape.id,
        source,
    };
    let stored = if codec == GpuCodec::Oct16 && shape.codec != TexelCodec::Oct16 {
        None
    } else {
        asset.compact_tile_level0(shape.id).map_err(read)?
    };
    let Some(stored) = stored else {
        // A `TILE` page, or one decoded on the CPU.
        let page = asset.tile_page(shape.id).map_err(read)?;
        check_shape(shape, page.resolution, page.tile_count())?;
        let atlas = pack(&page, shape)?;
        return Ok(PageImage::oct16(&atlas, shape.tiles));
    };
    let h = stored.header;
    check_shape(shape, h.resolution, h.tile_count as usize)?;
    if GpuCodec::native(h.codec) != codec {
        return Err(TileError::CodecMismatch {
            page: shape.id,
            planned: shape.codec.name(),
            found: h.codec.name(),
        });
    }
    let frames = if codec.needs_frames() {
        stored.frames
    } else {
        Vec::new()
    };
    let expected = h.codec.encoded_len(h.resolution, h.tile_count as usize);
    if stored.bytes.len() != expected {
        return Err(TileError::LevelLength {
            page: shape.id,
            expected,
            found: stored.bytes.len(),
        });
    }
    if codec == GpuCodec::Bc5 {
        let cell = 4 * u32::from(h.resolution).div_ceil(4);
        let (cols, rows) = codec::bc5_grid(u64::from(h.tile_count));
        return Ok(PageImage {
            codec,
            format,
            width: cols as u32 * cell,
            height: rows as u32 * cell,
            resolution: h.resolution,
            tiles: h.tile_count,
            cols: cols as u32,
            bytes: stored.bytes,
            frames,
        });
    }
    let b = &stored.bytes;
    let n = h.tile_count as usize * usize::from(h.resolution).pow(2);
    // The length is the codec's for the header (checked above).
    let texels: Vec<[u16; 2]> = match codec {
        GpuCodec::Oct16 => b
            .chunks_exact(4)
            .map(|c| {
                [
                    u16::from_le_bytes([c[0], c[1]]),
                    u16::from_le_bytes([c[2], c[3]]),
                ]
            })
            .collect(),
        GpuCodec::Oct8 => b
            .chunks_exact(2)
            .map(|c| [u16::from(c[0]), u16::from(c[1])])
            .collect(),
        GpuCodec::LocalOct16 => (0..n)
            .map(|j| {
                std::array::from_fn(|c| {
                    codec::unzigzag(u16::from_be_bytes([b[c * n + j], b[(2 + c) * n + j]]))
                })
            })
            .collect(),
        GpuCodec::LocalOct8 => (0..n)
            .map(|j| std::array::from_fn(|c| u16::from(codec::unzigzag8(b[c * n + j]))))
            .collect(),
        GpuCodec::Bc5 => Vec::new(),
    };
    let page = TilePage {
        page: shape.id,
        resolution: h.resolution,
        texels,
    };
    let atlas = pack(&page, shape)?;
    let mut image = PageImage::codes(&atlas, codec, format, frames);
    image.tiles = shape.tiles;
    Ok(image)
}

fn check_shape(shape: PageShape, resolution: u16, tiles: usize) -> Result<(), TileError> {
    if resolution != shape.resolution || tiles != shape.tiles as usize {
        return Err(TileError::ShapeMismatch {
            page: shape.id,
            expected_r: shape.resolution,
            expected_tiles: shape.tiles,
            found_r: usize::from(resolution),
            found_tiles: tiles,
        });
    }
    Ok(())
}

fn pack(page: &TilePage, shape: PageShape) -> Result<Atlas, TileError> {
    Atlas::pack(page, GUTTER).ok_or(TileError::AtlasTooLarge {
        page: shape.id,
        texels: Atlas::texels_for(u64::from(shape.tiles), shape.resolution, GUTTER),
        limit: MAX_ATLAS_TEXELS,
    })
}

/// Why a pool could not be made or a page not placed.
#[derive(Debug, thiserror::Error)]
pub enum TileError {
    #[error(
        "--gpu-budget of {budget} bytes holds no tile page: one pool layer of {width} x {height} \
         {format:?} texels (the largest page's image) takes {layer_bytes} bytes"
    )]
    BudgetTooSmall {
        budget: u64,
        width: u64,
        height: u64,
        format: PoolFormat,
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
    #[error("tile page {page}: an atlas of {texels} texels exceeds the reader's limit of {limit}")]
    AtlasTooLarge { page: u32, texels: u64, limit: u64 },
    #[error("tile page {page}: planned as {planned}, the page stores {found}")]
    CodecMismatch {
        page: u32,
        planned: &'static str,
        found: &'static str,
    },
    #[error("tile page {page}: level 0 holds {found} bytes, its header gives {expected}")]
    LevelLength {
        page: u32,
        expected: usize,
        found: usize,
    },
    #[error(
        "tile page {page}: an image of {width} x {height} {format:?} texels as {codec:?} with \
         {frames} frames does not fit its pool entry"
    )]
    ImageMismatch {
        page: u32,
        width: u32,
        height: u32,
        format: PoolFormat,
        codec: GpuCodec,
        frames: usize,
    },
    #[error("tile page {page}: a resolution of 0 texels")]
    ZeroResolution { page: u32 },
    #[error("{objects} tiled objects; one tile pool holds at most {limit}")]
    TooManyObjects { objects: usize, limit: usize },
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

/// The pages of an asset as their headers declare them, in file order;
/// a page whose chunk cannot be read (the header check reads and checks
/// the whole stored chunk) is its error, so that a caller can go on
/// without it.
pub fn page_shapes<S: RangeSource>(asset: &Asset<S>) -> Vec<Result<PageShape, TileError>> {
    asset
        .tile_pages()
        .into_iter()
        .map(|id| {
            let read = |source| TileError::Read { page: id, source };
            if let Some(h) = asset.compact_tile_header(id).map_err(read)? {
                return Ok(PageShape {
                    id,
                    resolution: h.resolution,
                    tiles: h.tile_count,
                    codec: h.codec,
                });
            }
            let h = asset.tile_page_header(id).map_err(read)?;
            Ok(PageShape {
                id,
                resolution: h.resolution,
                tiles: h.tile_count,
                codec: TexelCodec::Oct16,
            })
        })
        .collect()
}
