//! `FormatError`: everything that can be wrong with an `.ivga` file, split
//! by cause, each with the place (which chunk, which byte offset) and what
//! was expected against what was found.
//!
//! The library-wide [`crate::Error`] wraps it as `Error::Format { path,
//! source }`, adding the file name; `FormatError` itself does not know the
//! path, because a range source (an HTTP range, a byte slice) may have none.

use std::fmt;

/// Names one chunk in a message: its index in the table of contents, its
/// type and ident, and where its stored bytes start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkRef {
    pub index: u32,
    pub kind: [u8; 4],
    pub ident: u32,
    pub offset: u64,
}

impl fmt::Display for ChunkRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "chunk {} ({} {}, stored at byte {})",
            self.index,
            super::raw::kind_name(self.kind),
            self.ident,
            self.offset
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The range source failed to deliver bytes that lie inside the file.
    #[error("reading {len} bytes at byte {offset}: {source}")]
    Io {
        offset: u64,
        len: u64,
        #[source]
        source: std::io::Error,
    },

    #[error(
        "byte 0: expected the .ivga signature 89 49 56 47 41 0d 0a 1a, found {}",
        hex(found)
    )]
    BadMagic { found: [u8; 8] },

    #[error(
        "byte 8: file is .ivga version {found_major}.{found_minor}, this reader reads version \
         {supported_major}.x (up to {supported_major}.{supported_minor} fully); a newer ivga is needed"
    )]
    Version {
        found_major: u16,
        found_minor: u16,
        supported_major: u16,
        supported_minor: u16,
    },

    #[error(
        "{part} (byte {offset}): CRC-32C mismatch: stored 0x{expected:08x}, computed 0x{found:08x}"
    )]
    Checksum {
        part: String,
        offset: u64,
        expected: u32,
        found: u32,
    },

    #[error("byte {offset}: {what}: expected 0, found 0x{found:x}")]
    Reserved {
        what: String,
        offset: u64,
        found: u64,
    },

    #[error("file length: header (byte 16) says {expected} bytes, the source has {found} (truncated or extended)")]
    Length { expected: u64, found: u64 },

    #[error("{what}: bytes {offset}..{end} do not lie within {limit_what} (bytes {lo}..{hi})",
        end = offset.saturating_add(*size))]
    Bounds {
        what: String,
        offset: u64,
        size: u64,
        limit_what: &'static str,
        lo: u64,
        hi: u64,
    },

    #[error("{a} and {b} overlap")]
    Overlap { a: ChunkRef, b: ChunkRef },

    /// A size within the format that this reader refuses by its own
    /// limits ([`super::ReadLimits`]): a limit, not damage (spec section 1).
    #[error("{what}: {claimed} exceeds this reader's limit of {limit} (a limit of the reader, not damage in the file)")]
    TooLarge {
        what: String,
        claimed: u64,
        limit: u64,
    },

    #[error("{chunk}: unknown codec {codec} (1.x defines 0 = raw, 1 = zstd)")]
    Codec { chunk: ChunkRef, codec: u8 },

    #[error("{chunk}: zstd: {message}")]
    Decompress { chunk: ChunkRef, message: String },

    #[error("{chunk}: payload byte {at}: expected {expected}, found {found}")]
    Payload {
        chunk: ChunkRef,
        at: u64,
        expected: String,
        found: String,
    },

    #[error("{chunk}: unknown chunk type marked required; a newer reader is needed")]
    RequiredUnknown { chunk: ChunkRef },

    #[error("{chunk}: a second {what}; the spec allows one")]
    Duplicate { chunk: ChunkRef, what: String },

    #[error("no {what} in the file")]
    Missing { what: String },

    /// A writer was handed values the format cannot represent.
    #[error("cannot write {what}: {why}")]
    Unwritable { what: String, why: String },
}

impl FormatError {
    /// Refuses a payload shorter than its fixed header of `size` bytes.
    pub(crate) fn need_header(chunk: ChunkRef, p: &[u8], size: usize) -> Result<(), FormatError> {
        if p.len() < size {
            return Err(FormatError::payload(
                chunk,
                p.len() as u64,
                format!("a {size}-byte payload header"),
                format!("{} bytes", p.len()),
            ));
        }
        Ok(())
    }

    /// A payload that breaks its layout: at byte `at` of `chunk`'s
    /// payload, `expected` was expected and `found` found.
    pub(crate) fn payload(
        chunk: ChunkRef,
        at: u64,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> FormatError {
        FormatError::Payload {
            chunk,
            at,
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// Whether this is a refusal by a limit of the reader rather than a
    /// fault of the file (spec section 1: such refusals MUST be reported
    /// as limits).
    pub fn is_limit(&self) -> bool {
        matches!(self, FormatError::TooLarge { .. })
    }
}

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}
