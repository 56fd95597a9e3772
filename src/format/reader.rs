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
//! Threads: none of its own; an `Asset` is `Sync` when its source is, so
//! chunks can be decoded from several threads at once.

use std::io::Read;

use super::error::{ChunkRef, FormatError};
use super::raw::*;
use super::source::RangeSource;
use super::types::*;

/// What a reader accepts from an untrusted file.
#[derive(Debug, Clone, Copy)]
pub struct ReadLimits {
    /// Largest declared uncompressed size of one chunk.
    pub max_chunk_raw: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        ReadLimits {
            max_chunk_raw: 1 << 32,
        }
    }
}

/// What a chunk type code means to a 1.x reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ChunkKind {
    Metadata,
    Mesh,
    TilePage,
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
            KIND_TILE => ChunkKind::TilePage,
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
            ChunkKind::TilePage => KIND_TILE,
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
            ChunkKind::TilePage => "normal-map tiles",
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
#[derive(Debug)]
pub struct Asset<S> {
    source: S,
    header: RawHeader,
    toc: Vec<TocEntry>,
    limits: ReadLimits,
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
            CODEC_ZSTD => inflate(e.chunk_ref(), &stored, e.raw.raw_size, &self.limits),
            codec => Err(FormatError::Codec {
                chunk: e.chunk_ref(),
                codec,
            }),
        }
    }

    fn find(&self, kind: ChunkKind, ident: Option<u32>) -> Option<&TocEntry> {
        self.toc
            .iter()
            .find(|e| e.kind == kind && ident.is_none_or(|i| e.raw.ident == i))
    }

    fn idents(&self, kind: ChunkKind) -> Vec<u32> {
        self.toc
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| e.raw.ident)
            .collect()
    }

    fn typed<T>(
        &self,
        kind: ChunkKind,
        ident: Option<u32>,
        what: &str,
        decode: fn(ChunkRef, &[u8]) -> Result<T, FormatError>,
    ) -> Result<T, FormatError> {
        let e = self.find(kind, ident).ok_or_else(|| FormatError::Missing {
            what: match ident {
                Some(i) => format!("{what} {i}"),
                None => what.to_string(),
            },
        })?;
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
    }

    pub fn mesh(&self) -> Result<Mesh, FormatError> {
        self.typed(ChunkKind::Mesh, None, "mesh chunk", Mesh::decode)
    }

    /// Page ids of the tile pages, in file order.
    pub fn tile_pages(&self) -> Vec<u32> {
        self.idents(ChunkKind::TilePage)
    }

    /// One tile page: exactly one read of the file.
    pub fn tile_page(&self, page: u32) -> Result<TilePage, FormatError> {
        self.typed(
            ChunkKind::TilePage,
            Some(page),
            "tile page",
            TilePage::decode,
        )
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
    /// every fault found, in file order; empty means the file is sound.
    pub fn verify(&self) -> Vec<FormatError> {
        let mut faults = Vec::new();
        let mut tile_counts = std::collections::HashMap::new();
        let mut mesh = None;
        for e in &self.toc {
            let c = e.chunk_ref();
            let payload = match (e.kind, self.payload(e)) {
                (_, Err(err)) => {
                    faults.push(err);
                    continue;
                }
                (ChunkKind::Unknown(_), Ok(_)) => continue,
                (_, Ok(p)) => p,
            };
            let r = match e.kind {
                ChunkKind::Metadata => Metadata::decode(c, &payload).map(drop),
                ChunkKind::Mesh => Mesh::decode(c, &payload).map(|m| mesh = Some((c, m))),
                ChunkKind::TilePage => TilePage::decode(c, &payload).map(|t| {
                    tile_counts.insert(t.page, t.tile_count());
                }),
                ChunkKind::Grid3 => IrradianceGrid3::decode(c, &payload).map(drop),
                ChunkKind::Grid2 => IrradianceGrid2::decode(c, &payload).map(drop),
                ChunkKind::Preview => Preview::decode(c, &payload).map(drop),
                ChunkKind::Unknown(_) => Ok(()),
            };
            if let Err(err) = r {
                faults.push(err);
            }
        }
        if let Some((c, m)) = mesh {
            let bad = m.tiles.iter().position(|a| {
                *a != TileAddress::NONE
                    && tile_counts
                        .get(&a.page)
                        .is_none_or(|&n| a.slot as usize >= n)
            });
            if let Some(t) = bad {
                let a = m.tiles[t];
                faults.push(FormatError::Payload {
                    chunk: c,
                    at: 0,
                    expected: format!(
                        "triangle {t}'s tile address to name an existing page and slot"
                    ),
                    found: format!("page {} slot {}", a.page, a.slot),
                });
            }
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
    let codec_known = matches!(r.codec, CODEC_RAW | CODEC_ZSTD);
    if !codec_known && r.required() {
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
            ChunkKind::Metadata | ChunkKind::Mesh | ChunkKind::Preview
        );
        let key = (e.kind, if singleton { 0 } else { e.raw.ident });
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

/// Decompresses one zstd frame whose content must be exactly `raw_size`
/// bytes. The output buffer grows only as decoded bytes arrive and stops
/// one byte past `raw_size`, so a frame that claims little and expands a
/// lot, or a declared size far above what the frame holds, costs no more
/// than `raw_size + 1` bytes.
fn inflate(
    c: ChunkRef,
    stored: &[u8],
    raw_size: u64,
    limits: &ReadLimits,
) -> Result<Vec<u8>, FormatError> {
    let err = |message: String| FormatError::Decompress { chunk: c, message };
    let frame = zstd::zstd_safe::find_frame_compressed_size(stored).map_err(|code| {
        err(format!(
            "not a zstd frame ({})",
            zstd::zstd_safe::get_error_name(code)
        ))
    })?;
    if frame != stored.len() {
        return Err(err(format!(
            "stored bytes hold a {frame}-byte frame and {} bytes more; one frame is allowed",
            stored.len() - frame.min(stored.len())
        )));
    }
    if let Ok(Some(declared)) = zstd::zstd_safe::get_frame_content_size(stored) {
        if declared != raw_size {
            return Err(err(format!(
                "frame header declares {declared} bytes, the table of contents {raw_size}"
            )));
        }
    }
    debug_assert!(raw_size <= limits.max_chunk_raw);
    let start = raw_size.min(stored.len() as u64 * 8 + 4096) as usize;
    let mut out = Vec::with_capacity(start);
    let mut dec = zstd::stream::read::Decoder::with_buffer(stored)
        .map_err(|e| err(e.to_string()))?
        .single_frame();
    (&mut dec)
        .take(raw_size + 1)
        .read_to_end(&mut out)
        .map_err(|e| err(e.to_string()))?;
    if out.len() as u64 != raw_size {
        return Err(FormatError::Payload {
            chunk: c,
            at: 0,
            expected: format!("{raw_size} decompressed bytes (table of contents)"),
            found: if out.len() as u64 > raw_size {
                "more".to_string()
            } else {
                out.len().to_string()
            },
        });
    }
    Ok(out)
}
