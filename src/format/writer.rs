//! The streaming writer: chunks go to disk as they are produced, the table
//! of contents goes last, and the header is written at the very end.
//!
//! How it works: [`AssetWriter::create`] opens a temporary file beside the
//! output through [`OutputFile`], the crate's one atomic writer (unique
//! name, removed on error and on SIGINT/SIGTERM/SIGHUP, never published
//! over a file that appeared meanwhile without `--force`, nor over an input
//! or a non-regular file even with it), and writes 64 zero bytes where the
//! header goes. Each `write_*`
//! call compresses one chunk (zstd at the chosen level, or raw when that is
//! not larger) and appends it. [`AssetWriter::finish`] appends the table of
//! contents, seeks back to write the real header, and publishes the file
//! ([`OutputFile::commit`]: `fsync`, `renameat2(RENAME_NOREPLACE)` or, with
//! `--force`, `rename`, then `fsync` of the directory). Until the
//! header is written the file starts with zeros, which no reader accepts, and
//! it is not at the output path at all; a killed build therefore never
//! leaves a file that reads as valid. A writer dropped without `finish`
//! removes its temporary file.
//!
//! Memory: one chunk's payload plus its compressed form at a time, plus 40
//! bytes per chunk for the table of contents; with a local tile codec
//! ([`TileEncoding`]), a copy of the mesh and 12 bytes a triangle
//! ([`TileIndex`]), and the page's normals and mips while one encodes. Threads: zstd runs on the
//! calling thread.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use super::crc32c::crc32c;
use super::error::FormatError;
use super::raw::*;
use super::tiles::codec::TexelCodec;
use super::tiles::compact::{self, TileIndex};
use super::types::*;
use crate::error::Error;
use crate::pipeline::output::OutputFile;

/// Write buffer of an asset file.
const BUF_BYTES: usize = 1 << 20;

/// How to write an asset.
#[derive(Debug, Clone, Copy)]
pub struct WriteOptions {
    /// Replace an existing output file (`--force`).
    pub overwrite: bool,
    /// zstd level (1..=22); `None` stores every chunk raw.
    pub zstd_level: Option<i32>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            overwrite: false,
            zstd_level: Some(19),
        }
    }
}

/// How the writer stores the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum MeshCodec {
    /// `MESH`: `f32` positions and normals (format 1.0), the default until
    /// issue 24's sweep chooses.
    #[default]
    Float,
    /// `MSHC` (format 1.2): positions on a grid of `step` file units (error
    /// at most `step x sqrt(3) / 2` a vertex), OCT16 normals,
    /// meshoptimizer's codecs; vertices reordered, triangles not.
    Compact { step: f32 },
}

/// How the writer stores tile pages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TileEncoding {
    pub codec: TexelCodec,
    /// Mip levels below level 0 (clamped per page to what its R allows).
    pub mips: u8,
}

impl TileEncoding {
    /// `TILE`, OCT16 without mips: format 1.0's page.
    pub const PLAIN: TileEncoding = TileEncoding {
        codec: TexelCodec::Oct16,
        mips: 0,
    };
}

impl Default for TileEncoding {
    fn default() -> Self {
        TileEncoding::PLAIN
    }
}

/// What one written chunk cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrittenChunk {
    pub entry: RawTocEntry,
}

enum Target {
    File(OutputFile),
    Memory(Cursor<Vec<u8>>),
}

/// Writes one `.ivga` asset, streaming. See the module comment.
pub struct AssetWriter {
    target: Option<Target>,
    options: WriteOptions,
    toc: Vec<RawTocEntry>,
    offset: u64,
    mesh_codec: MeshCodec,
    tiles: TileEncoding,
    /// The written mesh's slots, for the codecs that encode against it.
    tile_index: Option<TileIndex>,
}

impl AssetWriter {
    /// Starts writing the asset that will appear at `path` on `finish`.
    pub fn create(path: &Path, options: WriteOptions) -> Result<Self, Error> {
        let file = OutputFile::create(path, options.overwrite, BUF_BYTES)?;
        let mut w = AssetWriter {
            target: Some(Target::File(file)),
            options,
            toc: Vec::new(),
            offset: 0,
            mesh_codec: MeshCodec::Float,
            tiles: TileEncoding::PLAIN,
            tile_index: None,
        };
        w.put(&[0u8; HEADER_SIZE])?;
        Ok(w)
    }

    /// Fails at once where [`AssetWriter::create`] would fail when the
    /// work is done: an output that exists (without `overwrite`), a path
    /// that is a directory, a directory that does not exist or cannot be
    /// written (the temporary file is created there and removed again).
    /// For commands that stream scans for minutes or hours before they
    /// write.
    pub fn check_target(path: &Path, overwrite: bool) -> Result<(), Error> {
        let options = WriteOptions {
            overwrite,
            zstd_level: None,
        };
        // Dropped unfinished: the temporary file is removed.
        AssetWriter::create(path, options).map(drop)
    }

    /// A writer into memory (tests, fuzz seeds, benchmarks).
    pub fn in_memory(options: WriteOptions) -> Self {
        let mut c = Cursor::new(Vec::new());
        // Writing to a Vec cannot fail.
        let _ = c.write_all(&[0u8; HEADER_SIZE]);
        AssetWriter {
            target: Some(Target::Memory(c)),
            options,
            toc: Vec::new(),
            offset: HEADER_SIZE as u64,
            mesh_codec: MeshCodec::Float,
            tiles: TileEncoding::PLAIN,
            tile_index: None,
        }
    }

    /// Chooses how [`AssetWriter::write_mesh`] stores the mesh.
    pub fn with_mesh_codec(mut self, codec: MeshCodec) -> Self {
        self.mesh_codec = codec;
        self
    }

    /// Chooses how [`AssetWriter::write_tile_page`] stores pages: anything
    /// but [`TileEncoding::PLAIN`] writes `TILC` (format 1.3). The local
    /// codecs encode against the mesh, which must be written first.
    pub fn with_tile_encoding(mut self, tiles: TileEncoding) -> Self {
        self.tiles = tiles;
        self
    }

    fn io_err(&self, e: std::io::Error) -> Error {
        match &self.target {
            Some(Target::File(f)) => Error::io(f.temp_path(), e),
            _ => Error::io("<memory>", e),
        }
    }

    fn put(&mut self, b: &[u8]) -> Result<(), Error> {
        match &mut self.target {
            // Errors already name the temporary file.
            Some(Target::File(f)) => f.write_all(b)?,
            Some(Target::Memory(c)) => c.write_all(b).map_err(|e| Error::io("<memory>", e))?,
            None => {}
        }
        self.offset += b.len() as u64;
        Ok(())
    }

    fn format_err(&self, source: FormatError) -> Error {
        let path = match &self.target {
            Some(Target::File(f)) => f.final_path().to_path_buf(),
            _ => PathBuf::from("<memory>"),
        };
        Error::Format { path, source }
    }

    /// Appends one chunk. `required` marks chunks a reader that does not
    /// know `kind` must refuse the file for.
    pub fn add_chunk(
        &mut self,
        kind: [u8; 4],
        ident: u32,
        required: bool,
        payload: &[u8],
    ) -> Result<WrittenChunk, Error> {
        if u32::try_from(self.toc.len() + 1).is_err() {
            return Err(Error::Invalid("more than 2^32 - 1 chunks".into()));
        }
        let compressed = match self.options.zstd_level {
            Some(level) => Some(zstd::bulk::compress(payload, level).map_err(|e| self.io_err(e))?),
            None => None,
        };
        let (codec, stored): (u8, &[u8]) = match &compressed {
            Some(c) if c.len() < payload.len() => (CODEC_ZSTD, c),
            _ => (CODEC_RAW, payload),
        };
        let entry = RawTocEntry {
            kind,
            flags: if required { CHUNK_FLAG_REQUIRED } else { 0 },
            codec,
            unused: 0,
            ident,
            crc32c: crc32c(stored),
            offset: self.offset,
            stored_size: stored.len() as u64,
            raw_size: payload.len() as u64,
        };
        self.put(stored)?;
        self.toc.push(entry);
        Ok(WrittenChunk { entry })
    }

    /// Appends a chunk of another asset as it was stored (same kind,
    /// flags, codec, ident, checksum and raw size), without decoding or
    /// recompressing it: adding grids to an asset with gigabytes of tiles
    /// costs the grids, not the tiles. `stored` must be the chunk's stored
    /// bytes (as [`super::Asset::stored_bytes`] returns them, checked).
    pub fn copy_chunk(
        &mut self,
        entry: &RawTocEntry,
        stored: &[u8],
    ) -> Result<WrittenChunk, Error> {
        if u32::try_from(self.toc.len() + 1).is_err() {
            return Err(Error::Invalid("more than 2^32 - 1 chunks".into()));
        }
        if stored.len() as u64 != entry.stored_size || crc32c(stored) != entry.crc32c {
            return Err(Error::Invalid(format!(
                "chunk {} {}: the bytes to copy are not the stored chunk ({} bytes, CRC {:08x}; expected {} bytes, CRC {:08x})",
                String::from_utf8_lossy(&entry.kind),
                entry.ident,
                stored.len(),
                crc32c(stored),
                entry.stored_size,
                entry.crc32c
            )));
        }
        let copied = RawTocEntry {
            offset: self.offset,
            ..*entry
        };
        self.put(stored)?;
        self.toc.push(copied);
        Ok(WrittenChunk { entry: copied })
    }

    fn typed(
        &mut self,
        kind: [u8; 4],
        ident: u32,
        required: bool,
        p: Result<Vec<u8>, FormatError>,
    ) -> Result<WrittenChunk, Error> {
        let p = p.map_err(|e| self.format_err(e))?;
        self.add_chunk(kind, ident, required, &p)
    }

    pub fn write_metadata(&mut self, m: &Metadata) -> Result<WrittenChunk, Error> {
        self.typed(KIND_META, 0, true, m.encode())
    }

    pub fn write_mesh(&mut self, m: &Mesh) -> Result<WrittenChunk, Error> {
        let local = self.tiles.codec.needs_frames();
        match self.mesh_codec {
            MeshCodec::Float => {
                if local {
                    self.tile_index = Some(TileIndex::new(m.clone()));
                }
                self.typed(KIND_MESH, 0, true, m.encode())
            }
            // REQUIRED: a reader that cannot decode it has no mesh.
            MeshCodec::Compact { step } => {
                let p = super::mesh_codec::encode(m, step);
                if local {
                    // The frames are those of the mesh as a reader
                    // decodes it: quantised, its vertices reordered.
                    if let Ok(p) = &p {
                        let chunk = super::ChunkRef {
                            index: self.toc.len() as u32,
                            kind: KIND_MSHC,
                            ident: 0,
                            offset: self.offset,
                        };
                        let stored = super::mesh_codec::decode(chunk, p, u64::MAX)
                            .map_err(|e| self.format_err(e))?;
                        self.tile_index = Some(TileIndex::new(stored));
                    }
                }
                self.typed(KIND_MSHC, 0, true, p)
            }
        }
    }

    /// Writes a page as `TILE`, or as `TILC` in the codec and with the mips
    /// of [`AssetWriter::with_tile_encoding`].
    pub fn write_tile_page(&mut self, t: &TilePage) -> Result<WrittenChunk, Error> {
        if self.tiles == TileEncoding::PLAIN {
            return self.typed(KIND_TILE, t.page, true, t.encode());
        }
        if u32::try_from(t.tile_count()).is_err() || t.resolution == 0 {
            return Err(Error::Invalid(format!(
                "tile page {}: {} tiles of {}x{} do not fit a TILC header",
                t.page,
                t.tile_count(),
                t.resolution,
                t.resolution
            )));
        }
        let frames = match (&self.tile_index, self.tiles.codec.needs_frames()) {
            (_, false) => Vec::new(),
            (Some(index), true) => index.frames(t.page, t.tile_count()),
            (None, true) => {
                return Err(Error::Invalid(format!(
                    "tile page {}: the {} codec encodes against the mesh, which must be written before the tile pages",
                    t.page,
                    self.tiles.codec.name()
                )))
            }
        };
        let p = compact::encode(t, self.tiles.codec, self.tiles.mips, &frames);
        self.add_chunk(KIND_TILC, t.page, true, &p)
    }

    pub fn write_grid3(&mut self, g: &IrradianceGrid3) -> Result<WrittenChunk, Error> {
        self.typed(KIND_GRD3, g.id, true, g.encode())
    }

    pub fn write_grid2(&mut self, g: &IrradianceGrid2) -> Result<WrittenChunk, Error> {
        self.typed(KIND_GRD2, g.id, true, g.encode())
    }

    /// The preview is optional: readers that do not know it may skip it.
    pub fn write_preview(&mut self, p: &Preview) -> Result<WrittenChunk, Error> {
        if !p.png.starts_with(&PNG_SIGNATURE) {
            return Err(Error::Invalid("preview is not a PNG file".into()));
        }
        self.add_chunk(KIND_PREV, 0, false, &p.png)
    }

    fn finish_layout(&mut self) -> Result<RawHeader, Error> {
        if !self.toc.iter().any(|e| e.kind == KIND_META) {
            return Err(Error::Invalid(
                "an .ivga asset needs a metadata chunk; none was written".into(),
            ));
        }
        let toc_offset = self.offset;
        let toc: Vec<u8> = self.toc.iter().flat_map(|e| e.to_bytes()).collect();
        self.put(&toc)?;
        let mut header =
            RawHeader::new(self.offset, toc_offset, self.toc.len() as u32, crc32c(&toc));
        // The lowest version whose features the file uses.
        if self.toc.iter().any(|e| e.kind == KIND_TILC) {
            header.version_minor = VERSION_MINOR_COMPACT_TILES;
        } else if self.toc.iter().any(|e| e.kind == KIND_MSHC) {
            header.version_minor = VERSION_MINOR_COMPACT_MESH;
        }
        header.header_crc32c = header.computed_crc();
        Ok(header)
    }

    /// Writes the table of contents and header, makes the file durable and
    /// moves it to its final path. Returns the table of contents.
    pub fn finish(mut self) -> Result<Vec<RawTocEntry>, Error> {
        let header = self.finish_layout()?;
        match self.target.take() {
            Some(Target::File(mut f)) => {
                f.patch(0, &header.to_bytes())?;
                f.commit()?;
            }
            Some(Target::Memory(_)) | None => {}
        }
        Ok(std::mem::take(&mut self.toc))
    }

    /// Finishes an in-memory writer and returns the file's bytes.
    pub fn finish_to_vec(mut self) -> Result<Vec<u8>, Error> {
        let header = self.finish_layout()?;
        match self.target.take() {
            Some(Target::Memory(c)) => {
                let mut v = c.into_inner();
                v[..HEADER_SIZE].copy_from_slice(&header.to_bytes());
                Ok(v)
            }
            _ => Err(Error::Invalid("finish_to_vec on a writer to a file".into())),
        }
    }
}

// Dropping an unfinished writer drops its `OutputFile`, which removes the
// temporary file.
