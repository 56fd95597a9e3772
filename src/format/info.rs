//! `ivga info` and `ivga verify` as library calls: what an asset holds,
//! part by part, and whether it is intact.
//!
//! Input: an `.ivga` file, opened through the range-read reader. Output:
//! [`AssetInfo`] (the header, the table of contents, its entries summed
//! per part, and the metadata when it reads), or [`Verification`] (every
//! fault, and apart from them every refusal by one of the reader's limits).
//! Memory: `info` the table of contents and the metadata; `verify` one
//! chunk's stored bytes and a zstd window ([`super::Asset::verify`] checks
//! payloads as streams). Threads: the caller's only.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::format::raw::{RawHeader, HEADER_SIZE, TOC_ENTRY_SIZE};
use crate::format::{ChunkKind, FormatError, Metadata, TocEntry};

/// What an asset holds.
#[derive(Debug, Clone)]
pub struct AssetInfo {
    pub file: PathBuf,
    pub header: RawHeader,
    pub toc: Vec<TocEntry>,
    /// The table of contents summed per part, in [`ChunkKind`] order.
    pub parts: Vec<Part>,
    /// The header's and the table of contents' bytes.
    pub header_and_toc_bytes: u64,
    /// `None` when the metadata chunk does not read.
    pub metadata: Option<Metadata>,
}

/// The chunks of one kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Part {
    pub kind: ChunkKind,
    pub chunks: u64,
    pub stored_bytes: u64,
    pub raw_bytes: u64,
}

/// Reads `path`'s header, table of contents and metadata.
pub fn info(path: &Path) -> Result<AssetInfo> {
    let asset = super::open_file(path)?;
    let header = *asset.header();
    let mut parts: BTreeMap<ChunkKind, Part> = BTreeMap::new();
    for e in asset.toc() {
        let p = parts.entry(e.kind).or_insert(Part {
            kind: e.kind,
            chunks: 0,
            stored_bytes: 0,
            raw_bytes: 0,
        });
        p.chunks += 1;
        p.stored_bytes += e.raw.stored_size;
        p.raw_bytes += e.raw.raw_size;
    }
    Ok(AssetInfo {
        file: path.to_path_buf(),
        header,
        toc: asset.toc().to_vec(),
        parts: parts.into_values().collect(),
        header_and_toc_bytes: HEADER_SIZE as u64
            + TOC_ENTRY_SIZE as u64 * u64::from(header.chunk_count),
        metadata: asset.metadata().ok(),
    })
}

/// What [`verify`] found.
#[derive(Debug)]
pub struct Verification {
    /// Chunks in the table of contents (0 when the file did not open).
    pub chunks: usize,
    /// Damage: structure, CRC-32C, payloads.
    pub faults: Vec<FormatError>,
    /// Refusals by one of the reader's limits, which are not damage (spec
    /// section 1): reported apart, and the file is not called faulty for
    /// them.
    pub limits: Vec<FormatError>,
}

impl Verification {
    pub fn ok(&self) -> bool {
        self.faults.is_empty() && self.limits.is_empty()
    }
}

/// Checks `path`'s structure and every chunk's CRC-32C and payload. A file
/// that does not open as an asset is a fault of the verification, not an
/// error; an error is a file that cannot be read at all.
pub fn verify(path: &Path) -> Result<Verification> {
    let (found, chunks) = match super::open_file(path) {
        Ok(asset) => (asset.verify(), asset.toc().len()),
        Err(Error::Format { source, .. }) => (vec![source], 0),
        Err(e) => return Err(e),
    };
    let (limits, faults) = found.into_iter().partition(|f| f.is_limit());
    Ok(Verification {
        chunks,
        faults,
        limits,
    })
}
