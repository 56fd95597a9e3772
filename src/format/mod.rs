//! The `.ivga` container: one file per asset, a 64-byte header, chunks
//! each compressed on its own, and a table of contents at the end. The
//! format is specified in `format-spec/ivga.md`; this module implements it.
//!
//! Layers, as las-rs has them: [`raw`] mirrors the spec's byte tables;
//! [`types`] holds the checked values (metadata, mesh, tile pages, grids,
//! preview) with their payload encoders and decoders; [`writer`] streams an
//! asset to disk ([`AssetWriter`]); [`reader`] opens one over any
//! [`RangeSource`] ([`Asset`]) with two reads and fetches each chunk with
//! one more; [`tiles`] reads the decoded tile pages (sampling, atlases).
//! [`mesh_codec`] encodes and decodes the compact mesh (`MSHC`).
//! [`params`] types the build parameters that the metadata records.
//! [`info`] says what an asset holds and whether it is intact; [`extract`]
//! writes its parts as files other tools read (PLY, PNG, EXR). [`example`] builds deterministic synthetic assets (golden
//! bytes, tests, benchmarks, fuzz seeds) until the real stages fill them.
//!
//! Memory and threads: see each submodule; nothing here holds more than
//! one chunk's payload (plus its decoded form) at a time, and nothing
//! spawns threads.

pub mod crc32c;
pub mod error;
pub mod example;
pub mod extract;
pub mod info;
pub mod mesh_codec;
pub mod oct;
pub mod params;
pub mod raw;
pub mod reader;
pub mod source;
pub mod tiles;
pub mod types;
pub mod writer;

use std::path::Path;

pub use error::{ChunkRef, FormatError};
pub use reader::{Asset, ChunkKind, ReadLimits, TocEntry};
pub use source::{FileSource, RangeSource};
pub use types::{
    Bounds, CompactVector, GridData, IrradianceGrid2, IrradianceGrid3, Mesh, Metadata, Precision,
    Preview, SourceFile, TileAddress, TilePage, TilePageHeader,
};
pub use writer::{AssetWriter, MeshCodec, TileEncoding, WriteOptions};

use crate::error::Error;

/// Opens an asset file with positioned reads, naming the file in errors.
pub fn open_file(path: &Path) -> Result<Asset<FileSource>, Error> {
    // Regular files only, never blocking on a FIFO (see `pipeline::inputs`).
    let file = crate::pipeline::inputs::open_regular(path)?;
    let source = FileSource::new(file).map_err(|e| Error::io(path, e))?;
    Asset::open(source).map_err(|source| Error::Format {
        path: path.to_path_buf(),
        source,
    })
}
