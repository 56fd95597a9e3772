//! The validating reader: an [`Asset`] over any [`RangeSource`].
//!
//! How it works: [`Asset::open`] makes exactly two reads, the 64-byte
//! header and then the table of contents it points to, and checks them
//! completely (checksums, reserved fields, every chunk's offset and size
//! against the file length and against each other) before anything else is
//! allocated. Each chunk is then fetched lazily with exactly one read of its
//! stored bytes, its CRC-32C checked, and decompressed into a buffer that
//! never grows past its declared raw size.
//!
//! Memory: the table of contents (`40 x chunk_count` bytes, and
//! `chunk_count` is bounded by the file length) plus, per chunk being
//! decoded, its stored bytes, its raw bytes and the decoded value (at most
//! `stored + 3 x raw`); `raw` is capped by [`ReadLimits::max_chunk_raw`].
//! Tile pages, which hold the bulk of an asset, are decoded as a stream
//! instead: [`Asset::tile_page`] holds the stored bytes and the texels
//! (`stored + raw`), [`Asset::tile_page_header`] the stored bytes and the
//! zstd window only (`stored + min(window, raw)`, the window capped by
//! [`ReadLimits::max_window`]). [`Asset::verify`] holds no more than that
//! for every chunk but the metadata (JSON, decoded whole).
//! Threads: none of its own; an `Asset` is `Sync` when its source is, so
//! chunks can be decoded from several threads at once.

use std::io::Read;
use std::sync::OnceLock;

use super::error::{ChunkRef, FormatError};
use super::raw::*;
use super::source::RangeSource;
use super::tiles::compact::{self, CompactPageHeader, LevelImage, TileIndex};
use super::types::*;

mod stream;
use stream::{PayloadStream, STREAM_BLOCK};

/// What a reader accepts from an untrusted file. A file beyond one of
/// these is refused with [`FormatError::TooLarge`], which says it met a
/// limit of this reader, not that the file is damaged (spec section 1).
#[derive(Debug, Clone, Copy)]
pub struct ReadLimits {
    /// Largest declared uncompressed size of one chunk (default 4 GiB).
    pub max_chunk_raw: u64,
    /// Largest zstd `Window_Size` a chunk's frame may ask for (default
    /// 2 GiB, `2^31`, the most libzstd decodes on 64-bit targets). The
    /// decoder's buffer is `min(Window_Size, Frame_Content_Size)` and fills
    /// only as decoded bytes arrive, which stop at `raw_size + 1`.
    pub max_window: u64,
}

/// log2 of the largest window libzstd decodes on 64-bit targets
/// (`ZSTD_WINDOWLOG_MAX_64`); the decoder is opened with it so that every
/// frame within [`ReadLimits::max_window`] decodes, instead of failing with
/// "Frame requires too much memory" above libzstd's default of 2^27.
const ZSTD_WINDOW_LOG_MAX: u32 = 31;

impl Default for ReadLimits {
    fn default() -> Self {
        ReadLimits {
            max_chunk_raw: 1 << 32,
            max_window: 1 << ZSTD_WINDOW_LOG_MAX,
        }
    }
}

/// What a chunk type code means to a 1.x reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ChunkKind {
    Metadata,
    Mesh,
    /// The compact mesh (`MSHC`, format 1.2).
    CompactMesh,
    TilePage,
    /// The compact tile page (`TILC`, format 1.3).
    CompactTilePage,
    Grid3,
    Grid2,
    Preview,
    Unknown([u8; 4]),
}

impl ChunkKind {
    pub fn from_code(code: [u8; 4]) -> Self {
        match code {
            KIND_META => ChunkKind::Metadata,
            KIND_MESH => ChunkKind::Mesh,
            KIND_MSHC => ChunkKind::CompactMesh,
            KIND_TILE => ChunkKind::TilePage,
            KIND_TILC => ChunkKind::CompactTilePage,
            KIND_GRD3 => ChunkKind::Grid3,
            KIND_GRD2 => ChunkKind::Grid2,
            KIND_PREV => ChunkKind::Preview,
            other => ChunkKind::Unknown(other),
        }
    }

    pub fn code(self) -> [u8; 4] {
        match self {
            ChunkKind::Metadata => KIND_META,
            ChunkKind::Mesh => KIND_MESH,
            ChunkKind::CompactMesh => KIND_MSHC,
            ChunkKind::TilePage => KIND_TILE,
            ChunkKind::CompactTilePage => KIND_TILC,
            ChunkKind::Grid3 => KIND_GRD3,
            ChunkKind::Grid2 => KIND_GRD2,
            ChunkKind::Preview => KIND_PREV,
            ChunkKind::Unknown(c) => c,
        }
    }

    /// Human name, for `ivga info`.
    pub fn describe(self) -> &'static str {
        match self {
            ChunkKind::Metadata => "metadata",
            ChunkKind::Mesh => "mesh",
            ChunkKind::CompactMesh => "compact mesh",
            ChunkKind::TilePage => "normal-map tiles",
            ChunkKind::CompactTilePage => "compact normal-map tiles",
            ChunkKind::Grid3 => "3D irradiance grids",
            ChunkKind::Grid2 => "2D irradiance grids",
            ChunkKind::Preview => "preview",
            ChunkKind::Unknown(_) => "unknown (skipped)",
        }
    }
}

/// One checked table-of-contents entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TocEntry {
    pub index: u32,
    pub kind: ChunkKind,
    pub raw: RawTocEntry,
}

impl TocEntry {
    pub fn chunk_ref(&self) -> ChunkRef {
        ChunkRef {
            index: self.index,
            kind: self.raw.kind,
            ident: self.raw.ident,
            offset: self.raw.offset,
        }
    }
}

/// An open `.ivga` asset.
/// Level 0 of a compact tile page as stored: [`Asset::compact_tile_level0`].
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTileLevel {
    pub header: CompactPageHeader,
    /// The level's bytes in `header.codec` (format-spec 7.9).
    pub bytes: Vec<u8>,
    /// One frame per slot for the local codecs and BC5, else empty.
    pub frames: Vec<super::tiles::codec::TileFrame>,
}

#[derive(Debug)]
pub struct Asset<S> {
    source: S,
    header: RawHeader,
    toc: Vec<TocEntry>,
    limits: ReadLimits,
    /// The mesh's slots, built on the first decode of a `TILC` page whose
    /// codec needs the tiles' frames.
    tile_index: OnceLock<TileIndex>,
}

fn read(source: &impl RangeSource, offset: u64, len: u64) -> Result<Vec<u8>, FormatError> {
    // Callers have checked `offset + len <= source.len()`; `len` therefore
    // fits in memory terms only if the file itself does, and is bounded by
    // `ReadLimits` for chunks.
    let n = usize::try_from(len).map_err(|_| FormatError::TooLarge {
        what: "read".into(),
        claimed: len,
        limit: usize::MAX as u64,
    })?;
    let mut buf = vec![0u8; n];
    source
        .read_at(offset, &mut buf)
        .map_err(|source| FormatError::Io {
            offset,
            len,
            source,
        })?;
    Ok(buf)
}

impl<S: RangeSource> Asset<S> {
    pub fn open(source: S) -> Result<Self, FormatError> {
        Self::open_with(source, ReadLimits::default())
    }

    pub fn open_with(source: S, limits: ReadLimits) -> Result<Self, FormatError> {
        let len = source.len();
        if len < HEADER_SIZE as u64 {
            return Err(FormatError::Bounds {
                what: "the 64-byte header".into(),
                offset: 0,
                size: HEADER_SIZE as u64,
                limit_what: "the file",
                lo: 0,
                hi: len,
            });
        }
        let mut hb = [0u8; HEADER_SIZE];
        source
            .read_at(0, &mut hb)
            .map_err(|source| FormatError::Io {
                offset: 0,
                len: HEADER_SIZE as u64,
                source,
            })?;
        let header = RawHeader::parse(&hb)?;
        if header.file_length != len {
            return Err(FormatError::Length {
                expected: header.file_length,
                found: len,
            });
        }
        let toc_len = u64::from(header.chunk_count) * TOC_ENTRY_SIZE as u64;
        let toc_end = header.toc_offset.checked_add(toc_len);
        if header.toc_offset < HEADER_SIZE as u64 || toc_end != Some(len) {
            return Err(FormatError::Bounds {
                what: format!(
                    "table of contents ({} entries of 40 bytes, must end the file)",
                    header.chunk_count
                ),
                offset: header.toc_offset,
                size: toc_len,
                limit_what: "the file after the header",
                lo: HEADER_SIZE as u64,
                hi: len,
            });
        }
        let toc_bytes = read(&source, header.toc_offset, toc_len)?;
        let crc = super::crc32c::crc32c(&toc_bytes);
        if crc != header.toc_crc32c {
            return Err(FormatError::Checksum {
                part: "table of contents".into(),
                offset: header.toc_offset,
                expected: header.toc_crc32c,
                found: crc,
            });
        }
        let mut toc = Vec::with_capacity(header.chunk_count as usize);
        for (i, b) in toc_bytes.chunks_exact(TOC_ENTRY_SIZE).enumerate() {
            let mut a = [0u8; TOC_ENTRY_SIZE];
            a.copy_from_slice(b);
            let raw = RawTocEntry::from_bytes(&a);
            let e = TocEntry {
                index: i as u32,
                kind: ChunkKind::from_code(raw.kind),
                raw,
            };
            check_entry(
                &e,
                header.toc_offset + (i * TOC_ENTRY_SIZE) as u64,
                header.toc_offset,
                &limits,
            )?;
            toc.push(e);
        }
        check_layout(&toc)?;
        Ok(Asset {
            source,
            header,
            toc,
            limits,
            tile_index: OnceLock::new(),
        })
    }

    pub fn header(&self) -> &RawHeader {
        &self.header
    }

    pub fn toc(&self) -> &[TocEntry] {
        &self.toc
    }

    pub fn source(&self) -> &S {
        &self.source
    }

    /// The stored bytes of a chunk, CRC-checked (one read).
    pub fn stored_bytes(&self, e: &TocEntry) -> Result<Vec<u8>, FormatError> {
        let b = read(&self.source, e.raw.offset, e.raw.stored_size)?;
        let crc = super::crc32c::crc32c(&b);
        if crc != e.raw.crc32c {
            return Err(FormatError::Checksum {
                part: e.chunk_ref().to_string(),
                offset: e.raw.offset,
                expected: e.raw.crc32c,
                found: crc,
            });
        }
        Ok(b)
    }

    /// The raw (decompressed) payload of a chunk: one read, CRC check,
    /// bounded decompression, length check.
    pub fn payload(&self, e: &TocEntry) -> Result<Vec<u8>, FormatError> {
        let stored = self.stored_bytes(e)?;
        match e.raw.codec {
            CODEC_RAW => Ok(stored),
            _ => PayloadStream::new(e, &stored, &self.limits)?.read_all(),
        }
    }

    /// Runs `f` over the decoded payload of `e` as a stream: one read of
    /// the stored bytes, their CRC checked, then decoded only as `f` reads,
    /// never past `raw_size + 1` bytes.
    fn stream<T>(
        &self,
        e: &TocEntry,
        f: impl FnOnce(&mut PayloadStream<'_>) -> Result<T, FormatError>,
    ) -> Result<T, FormatError> {
        let stored = self.stored_bytes(e)?;
        let mut s = PayloadStream::new(e, &stored, &self.limits)?;
        f(&mut s)
    }

    /// The header of one tile page (its resolution and tile count),
    /// checked against the page's declared length, having decoded only its
    /// first 16 bytes: what a caller needs to size anything it will build
    /// from the page before it pays for the texels.
    pub fn tile_page_header(&self, page: u32) -> Result<TilePageHeader, FormatError> {
        if let Some(e) = self.find(ChunkKind::CompactTilePage, Some(page)) {
            let h = self.compact_header(e)?;
            return Ok(TilePageHeader {
                page: h.page,
                resolution: h.resolution,
                tile_count: h.tile_count,
            });
        }
        let e = self.entry(ChunkKind::TilePage, Some(page), "tile page")?;
        self.stream(e, |s| s.tile_header())
    }

    /// The header of a `TILC` page, having decoded its first 16 bytes.
    fn compact_header(&self, e: &TocEntry) -> Result<CompactPageHeader, FormatError> {
        self.stream(e, |s| s.compact_tile_header())
    }

    /// The codec and levels of compact tile page `page`; `None` when the
    /// page is a `TILE` (OCT16, level 0 only) or absent.
    pub fn compact_tile_header(&self, page: u32) -> Result<Option<CompactPageHeader>, FormatError> {
        self.find(ChunkKind::CompactTilePage, Some(page))
            .map(|e| self.compact_header(e))
            .transpose()
    }

    /// The chunk of `kind` (and `ident`), among those this reader can
    /// decode: one of an unknown codec is not `REQUIRED` (open refused it
    /// otherwise) and is skipped, as spec section 8 says.
    fn find(&self, kind: ChunkKind, ident: Option<u32>) -> Option<&TocEntry> {
        self.toc.iter().find(|e| {
            e.kind == kind && codec_known(e.raw.codec) && ident.is_none_or(|i| e.raw.ident == i)
        })
    }

    fn idents(&self, kind: ChunkKind) -> Vec<u32> {
        self.toc
            .iter()
            .filter(|e| e.kind == kind && codec_known(e.raw.codec))
            .map(|e| e.raw.ident)
            .collect()
    }

    fn entry(
        &self,
        kind: ChunkKind,
        ident: Option<u32>,
        what: &str,
    ) -> Result<&TocEntry, FormatError> {
        self.find(kind, ident).ok_or_else(|| FormatError::Missing {
            what: match ident {
                Some(i) => format!("{what} {i}"),
                None => what.to_string(),
            },
        })
    }

    fn typed<T>(
        &self,
        kind: ChunkKind,
        ident: Option<u32>,
        what: &str,
        decode: fn(ChunkRef, &[u8]) -> Result<T, FormatError>,
    ) -> Result<T, FormatError> {
        let e = self.entry(kind, ident, what)?;
        decode(e.chunk_ref(), &self.payload(e)?)
    }

    pub fn metadata(&self) -> Result<Metadata, FormatError> {
        self.typed(
            ChunkKind::Metadata,
            None,
            "metadata chunk",
            Metadata::decode,
        )
    }

    pub fn has_mesh(&self) -> bool {
        self.find(ChunkKind::Mesh, None).is_some()
            || self.find(ChunkKind::CompactMesh, None).is_some()
    }

    /// The mesh, from whichever of `MESH` and `MSHC` the file has (at most
    /// one, open checked).
    pub fn mesh(&self) -> Result<Mesh, FormatError> {
        match self.find(ChunkKind::CompactMesh, None) {
            Some(e) => self.compact_mesh(e),
            None => self.typed(ChunkKind::Mesh, None, "mesh chunk", Mesh::decode),
        }
    }

    /// Decodes an `MSHC` chunk; its decoded arrays are capped by
    /// [`ReadLimits::max_chunk_raw`], as a float mesh's payload is.
    fn compact_mesh(&self, e: &TocEntry) -> Result<Mesh, FormatError> {
        super::mesh_codec::decode(e.chunk_ref(), &self.payload(e)?, self.limits.max_chunk_raw)
    }

    /// Page ids of the tile pages (`TILE` and `TILC`), in file order.
    pub fn tile_pages(&self) -> Vec<u32> {
        self.toc
            .iter()
            .filter(|e| {
                matches!(e.kind, ChunkKind::TilePage | ChunkKind::CompactTilePage)
                    && codec_known(e.raw.codec)
            })
            .map(|e| e.raw.ident)
            .collect()
    }

    /// The slots of the mesh, for the codecs that decode against it.
    fn tile_index(&self) -> Result<&TileIndex, FormatError> {
        if let Some(i) = self.tile_index.get() {
            return Ok(i);
        }
        // Without a mesh no triangle names a slot: every frame is flat
        // (format-spec 7.9).
        let mesh = if self.has_mesh() {
            self.mesh()?
        } else {
            Mesh {
                positions: Vec::new(),
                normals: Vec::new(),
                colours: None,
                triangles: Vec::new(),
                tiles: Vec::new(),
            }
        };
        let index = TileIndex::new(mesh);
        Ok(self.tile_index.get_or_init(|| index))
    }

    /// The payload of `TILC` chunk `e`, its header checked, and the frames
    /// of its slots (empty for the codecs that need none).
    fn compact_page(
        &self,
        e: &TocEntry,
    ) -> Result<
        (
            CompactPageHeader,
            Vec<u8>,
            Vec<super::tiles::codec::TileFrame>,
        ),
        FormatError,
    > {
        // The header first: a page that cannot be decoded costs no mesh.
        let h = self.compact_header(e)?;
        let p = self.payload(e)?;
        let frames = if h.codec.needs_frames() {
            self.tile_index()?.frames(h.page, h.tile_count as usize)
        } else {
            Vec::new()
        };
        Ok((h, p, frames))
    }

    /// Level 0 of `TILC` page `page` as the file stores it, undecoded:
    /// its checked header, the level's bytes in the page's codec, and the
    /// frames of its slots (empty for the codecs that need none), what a
    /// GPU that samples the codec uploads. `None` for a `TILE` page (OCT16
    /// as [`Asset::tile_page`] reads it).
    pub fn compact_tile_level0(&self, page: u32) -> Result<Option<StoredTileLevel>, FormatError> {
        let Some(e) = self.find(ChunkKind::CompactTilePage, Some(page)) else {
            return Ok(None);
        };
        let (header, mut p, frames) = self.compact_page(e)?;
        let range = header.level_range(0).ok_or_else(|| {
            FormatError::payload(e.chunk_ref(), 7, "a level 0", header.levels.to_string())
        })?;
        if range.end > p.len() {
            return Err(FormatError::payload(
                e.chunk_ref(),
                range.start as u64,
                format!("level 0 at bytes {}..{}", range.start, range.end),
                format!("{} bytes", p.len()),
            ));
        }
        p.truncate(range.end);
        let bytes = p.split_off(range.start);
        Ok(Some(StoredTileLevel {
            header,
            bytes,
            frames,
        }))
    }

    /// Level `level` of tile page `page` as an image a GPU uploads: a BC5
    /// page's blocks as stored, any other page decoded to OCT16 texels in
    /// the same grid of cells (see [`LevelImage`]). A `TILE` page has
    /// level 0 only.
    pub fn tile_level_image(&self, page: u32, level: u8) -> Result<LevelImage, FormatError> {
        if let Some(e) = self.find(ChunkKind::CompactTilePage, Some(page)) {
            let (h, p, frames) = self.compact_page(e)?;
            return compact::level_image(e.chunk_ref(), &h, &p, level, &frames);
        }
        let e = self.entry(ChunkKind::TilePage, Some(page), "tile page")?;
        let t = self.tile_page(page)?;
        let h = CompactPageHeader {
            page,
            resolution: t.resolution,
            codec: super::tiles::codec::TexelCodec::Oct16,
            levels: 1,
            tile_count: t.tile_count() as u32,
        };
        let p = compact::encode(&t, h.codec, 0, &[]);
        compact::level_image(e.chunk_ref(), &h, &p, level, &[])
    }

    /// One tile page: exactly one read of the file, decoded as a stream
    /// into the texels (memory: the stored bytes and the texels, not the
    /// payload besides).
    ///
    /// A compact page (`TILC`) decodes its level 0 into OCT16 texels
    /// (adding OCT16's rounding, at most 1e-4 rad, to the codec's error);
    /// the local codecs first read the mesh, once per `Asset`.
    pub fn tile_page(&self, page: u32) -> Result<TilePage, FormatError> {
        if let Some(e) = self.find(ChunkKind::CompactTilePage, Some(page)) {
            let (_, p, frames) = self.compact_page(e)?;
            return compact::decode_page(e.chunk_ref(), &p, &frames);
        }
        let e = self.entry(ChunkKind::TilePage, Some(page), "tile page")?;
        self.stream(e, |s| {
            let h = s.tile_header()?;
            // `texels` is `(raw_size - 16) / 4`, checked against the TOC's
            // raw size, which the limits bound.
            let n = usize::try_from(h.texels()).map_err(|_| FormatError::TooLarge {
                what: format!("{}: texels", e.chunk_ref()),
                claimed: h.texels(),
                limit: usize::MAX as u64,
            })?;
            // Grown as texels arrive, from what the stored bytes make
            // plausible, not from what the header claims.
            let mut texels = Vec::with_capacity(n.min(s.hint / 4));
            let mut block = vec![0u8; STREAM_BLOCK];
            while texels.len() < n {
                let take = (n - texels.len()).min(STREAM_BLOCK / 4) * 4;
                s.read_exact(&mut block[..take])?;
                texels.extend(block[..take].chunks_exact(4).map(|c| {
                    [
                        u16::from_le_bytes([c[0], c[1]]),
                        u16::from_le_bytes([c[2], c[3]]),
                    ]
                }));
            }
            s.finish()?;
            Ok(TilePage {
                page: h.page,
                resolution: h.resolution,
                texels,
            })
        })
    }

    pub fn grids3(&self) -> Vec<u32> {
        self.idents(ChunkKind::Grid3)
    }

    pub fn grid3(&self, id: u32) -> Result<IrradianceGrid3, FormatError> {
        self.typed(
            ChunkKind::Grid3,
            Some(id),
            "3D grid",
            IrradianceGrid3::decode,
        )
    }

    pub fn grids2(&self) -> Vec<u32> {
        self.idents(ChunkKind::Grid2)
    }

    pub fn grid2(&self, id: u32) -> Result<IrradianceGrid2, FormatError> {
        self.typed(
            ChunkKind::Grid2,
            Some(id),
            "2D grid",
            IrradianceGrid2::decode,
        )
    }

    pub fn preview(&self) -> Result<Option<Preview>, FormatError> {
        match self.find(ChunkKind::Preview, None) {
            None => Ok(None),
            Some(e) => Preview::decode(e.chunk_ref(), &self.payload(e)?).map(Some),
        }
    }

    /// Reads and decodes every chunk and checks what ties chunks together
    /// (every mesh tile address names an existing page and slot). Returns
    /// every fault found, in file order (the cross-chunk one last); empty
    /// means the file is sound.
    ///
    /// Memory: tile pages, the mesh, grids and the preview are checked as
    /// streams ([`Section::check`] applies the decoders' rules block by
    /// block, with their messages) and never held, so a small file that
    /// declares gigabytes costs its stored bytes and a zstd window; the
    /// metadata, JSON, is decoded whole (bounded by
    /// [`ReadLimits::max_chunk_raw`]).
    pub fn verify(&self) -> Vec<FormatError> {
        let mut faults: Vec<(u32, FormatError)> = Vec::new();
        let mut tile_counts = std::collections::HashMap::new();
        let mut meshes = Vec::new();
        for e in &self.toc {
            let c = e.chunk_ref();
            if !codec_known(e.raw.codec) {
                // Not REQUIRED (open refused it otherwise): skipped, as
                // spec section 8 says; its stored bytes' CRC is checked all
                // the same, since that needs no codec.
                if let Err(err) = self.stored_bytes(e) {
                    faults.push((e.index, err));
                }
                continue;
            }
            let r = match e.kind {
                // Texels have no rule beyond their count, which the header
                // and the decoded length settle.
                ChunkKind::TilePage => self
                    .stream(e, |s| {
                        let h = s.tile_header()?;
                        s.finish()?;
                        Ok(h)
                    })
                    .map(|h| {
                        tile_counts.insert(h.page, h.tile_count as usize);
                    }),
                // Any bytes are texels of every codec (BC5 blocks
                // included): the header and the length it implies are the
                // rule.
                ChunkKind::CompactTilePage => self
                    .stream(e, |s| {
                        let h = s.compact_tile_header()?;
                        s.finish()?;
                        Ok(h)
                    })
                    .map(|h| {
                        tile_counts.insert(h.page, h.tile_count as usize);
                    }),
                // After every tile page, which its addresses name.
                ChunkKind::Mesh | ChunkKind::CompactMesh => {
                    meshes.push(e);
                    Ok(())
                }
                ChunkKind::Grid3 => self.stream(e, |s| {
                    s.sections(GRD3_HEADER_SIZE, IrradianceGrid3::layout, &mut |_, _| {})
                }),
                ChunkKind::Grid2 => self.stream(e, |s| {
                    s.sections(GRD2_HEADER_SIZE, IrradianceGrid2::layout, &mut |_, _| {})
                }),
                ChunkKind::Preview => self.stream(e, |s| {
                    // The rule is the signature, the first 8 bytes; a 9th
                    // lets the message say that more follow, as the
                    // decoder's does.
                    let mut b = [0u8; 9];
                    let n = (b.len() as u64).min(s.raw_size) as usize;
                    s.read_exact(&mut b[..n])?;
                    Preview::decode(c, &b[..n])?;
                    s.finish()
                }),
                ChunkKind::Metadata => self
                    .payload(e)
                    .and_then(|p| Metadata::decode(c, &p).map(drop)),
                ChunkKind::Unknown(_) => self.payload(e).map(drop),
            };
            if let Err(err) = r {
                faults.push((e.index, err));
            }
        }
        let mut bad_address = None;
        for e in meshes {
            let c = e.chunk_ref();
            let mut first_bad = None;
            let mut address = |t: u64, a: TileAddress| {
                let bad = a != TileAddress::NONE
                    && tile_counts
                        .get(&a.page)
                        .is_none_or(|&n| a.slot as usize >= n);
                if bad && first_bad.is_none() {
                    first_bad = Some((t, a));
                }
            };
            let r = if e.kind == ChunkKind::CompactMesh {
                // Decoded whole: its streams are not sections of fixed
                // size; the decoded size is capped as `mesh` caps it.
                self.compact_mesh(e).map(|m| {
                    for (t, &a) in m.tiles.iter().enumerate() {
                        address(t as u64, a);
                    }
                })
            } else {
                self.stream(e, |s| {
                    s.sections(MESH_HEADER_SIZE, Mesh::layout, &mut address)
                })
            };
            match r {
                Err(err) => faults.push((e.index, err)),
                Ok(()) => bad_address = first_bad.map(|(t, a)| (c, t, a)),
            }
        }
        // File order; the sort is stable, so a chunk's faults keep theirs.
        faults.sort_by_key(|(i, _)| *i);
        let mut faults: Vec<FormatError> = faults.into_iter().map(|(_, f)| f).collect();
        if let Some((c, t, a)) = bad_address {
            faults.push(FormatError::Payload {
                chunk: c,
                at: 0,
                expected: format!("triangle {t}'s tile address to name an existing page and slot"),
                found: format!("page {} slot {}", a.page, a.slot),
            });
        }
        faults
    }
}

/// Checks one entry on its own: flags, codec, position within the chunk
/// area `64..toc_offset`, size limits.
fn check_entry(
    e: &TocEntry,
    entry_at: u64,
    toc_offset: u64,
    limits: &ReadLimits,
) -> Result<(), FormatError> {
    let r = &e.raw;
    if r.flags & !CHUNK_FLAGS_KNOWN != 0 {
        return Err(FormatError::Reserved {
            what: format!("{} flags (only bit 0, required, is defined)", e.chunk_ref()),
            offset: entry_at + 4,
            found: u64::from(r.flags),
        });
    }
    if matches!(e.kind, ChunkKind::Unknown(_)) && r.required() {
        return Err(FormatError::RequiredUnknown {
            chunk: e.chunk_ref(),
        });
    }
    if !codec_known(r.codec) && r.required() {
        return Err(FormatError::Codec {
            chunk: e.chunk_ref(),
            codec: r.codec,
        });
    }
    if r.offset < HEADER_SIZE as u64
        || r.offset
            .checked_add(r.stored_size)
            .is_none_or(|end| end > toc_offset)
    {
        return Err(FormatError::Bounds {
            what: e.chunk_ref().to_string(),
            offset: r.offset,
            size: r.stored_size,
            limit_what: "the chunk area between header and table of contents",
            lo: HEADER_SIZE as u64,
            hi: toc_offset,
        });
    }
    if r.raw_size > limits.max_chunk_raw {
        return Err(FormatError::TooLarge {
            what: format!("{}: declared raw size", e.chunk_ref()),
            claimed: r.raw_size,
            limit: limits.max_chunk_raw,
        });
    }
    if r.codec == CODEC_RAW && r.stored_size != r.raw_size {
        return Err(FormatError::Payload {
            chunk: e.chunk_ref(),
            at: 0,
            expected: format!("raw size = stored size {} for codec 0", r.stored_size),
            found: r.raw_size.to_string(),
        });
    }
    Ok(())
}

/// Checks what ties entries together: no two chunks overlap, and the
/// singleton chunk types appear at most once, ids at most once per type,
/// and the metadata chunk exactly once.
fn check_layout(toc: &[TocEntry]) -> Result<(), FormatError> {
    let mut by_offset: Vec<&TocEntry> = toc.iter().filter(|e| e.raw.stored_size > 0).collect();
    by_offset.sort_by_key(|e| e.raw.offset);
    for w in by_offset.windows(2) {
        if w[0].raw.offset + w[0].raw.stored_size > w[1].raw.offset {
            return Err(FormatError::Overlap {
                a: w[0].chunk_ref(),
                b: w[1].chunk_ref(),
            });
        }
    }
    let mut seen = std::collections::HashSet::new();
    for e in toc {
        let singleton = matches!(
            e.kind,
            ChunkKind::Metadata | ChunkKind::Mesh | ChunkKind::CompactMesh | ChunkKind::Preview
        );
        // `MESH` and `MSHC` count as one kind: an asset has one mesh;
        // `TILE` and `TILC` share the page ids.
        let kind = match e.kind {
            ChunkKind::CompactMesh => ChunkKind::Mesh,
            ChunkKind::CompactTilePage => ChunkKind::TilePage,
            k => k,
        };
        let key = (kind, if singleton { 0 } else { e.raw.ident });
        if !matches!(e.kind, ChunkKind::Unknown(_)) && !seen.insert(key) {
            return Err(FormatError::Duplicate {
                chunk: e.chunk_ref(),
                what: if singleton {
                    format!("{} chunk", e.kind.describe())
                } else {
                    format!(
                        "{} chunk with ident {}",
                        super::raw::kind_name(e.raw.kind),
                        e.raw.ident
                    )
                },
            });
        }
    }
    if !toc.iter().any(|e| e.kind == ChunkKind::Metadata) {
        return Err(FormatError::Missing {
            what: "metadata chunk (META), which every file must have".into(),
        });
    }
    Ok(())
}

fn codec_known(codec: u8) -> bool {
    matches!(codec, CODEC_RAW | CODEC_ZSTD)
}
