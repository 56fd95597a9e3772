//! The raw layer: structures that map byte for byte onto the tables of
//! `format-spec/ivga.md`, with no meaning attached beyond the field values.
//!
//! Input: the 64 header bytes or one 40-byte table-of-contents entry; output:
//! the plain field values (and back). Memory: the structs themselves. No
//! threads. Checks made here are only those the spec states about a single
//! structure on its own (magic, version, reserved bits, its own checksum);
//! everything that needs the file length or other chunks lives in the
//! reader. Field names follow the spec's tables, as las-rs's `raw` module
//! does for LAS, and every multi-byte field is read and written as
//! `LE::read_u32(&b[12..16])` / `LE::write_u32(&mut b[12..16], x)`
//! (byteorder), so each line shows the byte range of the spec's table; the
//! ranges are constants inside fixed-size arrays, so byteorder's length
//! check cannot fail.

use byteorder::{ByteOrder, LittleEndian as LE};

use super::crc32c::crc32c;
use super::error::FormatError;

/// `89 49 56 47 41 0D 0A 1A`: a high bit (catches 7-bit transfers), the
/// name, CR LF (catches line-ending conversion) and DOS end-of-file, as in
/// the PNG signature.
pub const MAGIC: [u8; 8] = [0x89, b'I', b'V', b'G', b'A', 0x0D, 0x0A, 0x1A];
/// Major version this code reads and writes; a reader refuses any other.
pub const VERSION_MAJOR: u16 = 1;
/// Minor version this code writes in a file without a compact mesh; a
/// reader accepts any minor version. 1.1 (issue 22) adds to 1.0 only
/// guarantees a reader may use: `bounds` holds the mesh (spec change log).
pub const VERSION_MINOR: u16 = 1;
/// Minor version of a file with a compact mesh (`MSHC`, issue 24); a
/// writer sets it only when the file has one, so that readers of 1.1 keep
/// reading float-mesh assets (the lowest version whose features a file uses).
pub const VERSION_MINOR_COMPACT_MESH: u16 = 2;
/// Minor version of a file with a compact tile page (`TILC`, issue 24),
/// set only when the file has one, as 1.2 is.
pub const VERSION_MINOR_COMPACT_TILES: u16 = 3;
/// Size of the fixed header at offset 0.
pub const HEADER_SIZE: usize = 64;
/// Size of one table-of-contents entry.
pub const TOC_ENTRY_SIZE: usize = 40;
/// Header bytes covered by `header_crc32c` (all bytes before it).
pub const HEADER_CRC_SPAN: usize = 60;
/// Start of the header's reserved bytes.
pub const HEADER_RESERVED_START: usize = 40;

/// Chunk flag bit 0: a reader that does not know the chunk type MUST refuse
/// the file rather than skip the chunk.
pub const CHUNK_FLAG_REQUIRED: u16 = 1;
/// Chunk flag bits a 1.x reader knows; any other set bit is rejected.
pub const CHUNK_FLAGS_KNOWN: u16 = CHUNK_FLAG_REQUIRED;

/// Codec 0: payload stored as is (`stored_size == raw_size`).
pub const CODEC_RAW: u8 = 0;
/// Codec 1: payload is exactly one zstd frame (RFC 8878), no dictionary.
pub const CODEC_ZSTD: u8 = 1;

/// Chunk type codes: four ASCII bytes, read as a little-endian `u32`.
pub const KIND_META: [u8; 4] = *b"META";
pub const KIND_MESH: [u8; 4] = *b"MESH";
pub const KIND_MSHC: [u8; 4] = *b"MSHC";
pub const KIND_TILE: [u8; 4] = *b"TILE";
pub const KIND_TILC: [u8; 4] = *b"TILC";
pub const KIND_GRD3: [u8; 4] = *b"GRD3";
pub const KIND_GRD2: [u8; 4] = *b"GRD2";
pub const KIND_PREV: [u8; 4] = *b"PREV";

/// The fixed header at offset 0 (spec section "Header").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawHeader {
    pub magic: [u8; 8],
    pub version_major: u16,
    pub version_minor: u16,
    pub flags: u32,
    pub file_length: u64,
    pub toc_offset: u64,
    pub chunk_count: u32,
    pub toc_crc32c: u32,
    pub reserved: [u8; 20],
    pub header_crc32c: u32,
}

impl RawHeader {
    /// A 1.0 header for a file of the given layout, with its checksum set.
    pub fn new(file_length: u64, toc_offset: u64, chunk_count: u32, toc_crc32c: u32) -> Self {
        let mut h = RawHeader {
            magic: MAGIC,
            version_major: VERSION_MAJOR,
            version_minor: VERSION_MINOR,
            flags: 0,
            file_length,
            toc_offset,
            chunk_count,
            toc_crc32c,
            reserved: [0; 20],
            header_crc32c: 0,
        };
        h.header_crc32c = h.computed_crc();
        h
    }

    /// The 64 bytes of this header, exactly as stored.
    pub fn to_bytes(&self) -> [u8; HEADER_SIZE] {
        let mut b = [0u8; HEADER_SIZE];
        b[0..8].copy_from_slice(&self.magic);
        LE::write_u16(&mut b[8..10], self.version_major);
        LE::write_u16(&mut b[10..12], self.version_minor);
        LE::write_u32(&mut b[12..16], self.flags);
        LE::write_u64(&mut b[16..24], self.file_length);
        LE::write_u64(&mut b[24..32], self.toc_offset);
        LE::write_u32(&mut b[32..36], self.chunk_count);
        LE::write_u32(&mut b[36..40], self.toc_crc32c);
        b[40..60].copy_from_slice(&self.reserved);
        LE::write_u32(&mut b[60..64], self.header_crc32c);
        b
    }

    /// Splits 64 bytes into fields without judging them.
    pub fn from_bytes(b: &[u8; HEADER_SIZE]) -> Self {
        let mut reserved = [0u8; 20];
        reserved.copy_from_slice(&b[40..60]);
        let mut magic = [0u8; 8];
        magic.copy_from_slice(&b[0..8]);
        RawHeader {
            magic,
            version_major: LE::read_u16(&b[8..10]),
            version_minor: LE::read_u16(&b[10..12]),
            flags: LE::read_u32(&b[12..16]),
            file_length: LE::read_u64(&b[16..24]),
            toc_offset: LE::read_u64(&b[24..32]),
            chunk_count: LE::read_u32(&b[32..36]),
            toc_crc32c: LE::read_u32(&b[36..40]),
            reserved,
            header_crc32c: LE::read_u32(&b[60..64]),
        }
    }

    /// CRC-32C of the first 60 bytes as they would be stored.
    pub fn computed_crc(&self) -> u32 {
        crc32c(&self.to_bytes()[..HEADER_CRC_SPAN])
    }

    /// Parses and checks a header in the order the spec's reader notes
    /// prescribe: magic, then major version (so that a future header layout
    /// is refused by version, not by a checksum it cannot know), then the
    /// header checksum, then flags and reserved bytes.
    pub fn parse(b: &[u8; HEADER_SIZE]) -> Result<Self, FormatError> {
        let h = Self::from_bytes(b);
        if h.magic != MAGIC {
            return Err(FormatError::BadMagic { found: h.magic });
        }
        if h.version_major != VERSION_MAJOR {
            return Err(FormatError::Version {
                found_major: h.version_major,
                found_minor: h.version_minor,
                supported_major: VERSION_MAJOR,
                supported_minor: VERSION_MINOR,
            });
        }
        let computed = h.computed_crc();
        if computed != h.header_crc32c {
            return Err(FormatError::Checksum {
                part: "header".into(),
                offset: 0,
                expected: h.header_crc32c,
                found: computed,
            });
        }
        if h.flags != 0 {
            return Err(FormatError::Reserved {
                what: "header flags (no flag is defined in 1.x)".into(),
                offset: 12,
                found: u64::from(h.flags),
            });
        }
        if let Some(i) = h.reserved.iter().position(|&x| x != 0) {
            return Err(FormatError::Reserved {
                what: "header reserved bytes 40..60".into(),
                offset: (HEADER_RESERVED_START + i) as u64,
                found: u64::from(h.reserved[i]),
            });
        }
        Ok(h)
    }
}

/// One entry of the table of contents (spec section "Table of contents").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawTocEntry {
    pub kind: [u8; 4],
    pub flags: u16,
    pub codec: u8,
    /// Unused in 1.x: writers store 0, readers ignore it.
    pub unused: u8,
    pub ident: u32,
    pub crc32c: u32,
    pub offset: u64,
    pub stored_size: u64,
    pub raw_size: u64,
}

impl RawTocEntry {
    pub fn to_bytes(&self) -> [u8; TOC_ENTRY_SIZE] {
        let mut b = [0u8; TOC_ENTRY_SIZE];
        b[0..4].copy_from_slice(&self.kind);
        LE::write_u16(&mut b[4..6], self.flags);
        b[6] = self.codec;
        b[7] = self.unused;
        LE::write_u32(&mut b[8..12], self.ident);
        LE::write_u32(&mut b[12..16], self.crc32c);
        LE::write_u64(&mut b[16..24], self.offset);
        LE::write_u64(&mut b[24..32], self.stored_size);
        LE::write_u64(&mut b[32..40], self.raw_size);
        b
    }

    pub fn from_bytes(b: &[u8; TOC_ENTRY_SIZE]) -> Self {
        RawTocEntry {
            kind: [b[0], b[1], b[2], b[3]],
            flags: LE::read_u16(&b[4..6]),
            codec: b[6],
            unused: b[7],
            ident: LE::read_u32(&b[8..12]),
            crc32c: LE::read_u32(&b[12..16]),
            offset: LE::read_u64(&b[16..24]),
            stored_size: LE::read_u64(&b[24..32]),
            raw_size: LE::read_u64(&b[32..40]),
        }
    }

    /// Whether a reader that does not know this type must refuse the file.
    pub fn required(&self) -> bool {
        self.flags & CHUNK_FLAG_REQUIRED != 0
    }
}

/// A chunk type code shown for messages: ASCII if printable, hex otherwise.
pub fn kind_name(kind: [u8; 4]) -> String {
    if kind.iter().all(|b| b.is_ascii_graphic()) {
        kind.iter().map(|&b| b as char).collect()
    } else {
        format!("0x{:08x}", LE::read_u32(&kind))
    }
}

/// Payload constants (spec section "Chunk payloads").
pub const MESH_HEADER_SIZE: usize = 16;
/// Mesh flag bit 0: per-vertex RGBA8 colours follow the normals.
pub const MESH_FLAG_COLOURS: u32 = 1;
/// Compact mesh (`MSHC`, section 7.8): header size, flags, codecs.
pub const MSHC_HEADER_SIZE: usize = 48;
/// Compact mesh flag bit 0: a colour stream follows the vertex stream.
pub const MSHC_FLAG_COLOURS: u32 = 1;
/// Compact mesh flag bit 1: the tile stream holds pages only, slots implied.
pub const MSHC_FLAG_IMPLIED_SLOTS: u32 = 2;
/// meshoptimizer vertex codec version written and read: 0, the bitstream
/// that EXT_meshopt_compression specifies.
pub const MSHC_VERTEX_CODEC_VERSION: i32 = 0;
/// First byte of a version-0 vertex stream.
pub const MSHC_VERTEX_HEADER: u8 = 0xa0;
/// First byte of a version-1 index stream (EXT_meshopt_compression).
pub const MSHC_INDEX_HEADER: u8 = 0xe1;
/// Longest varint of the tile stream: `3 x zigzag(delta) + 2 < 2^35`.
pub const MSHC_VARINT_MAX_BYTES: usize = 5;
pub const TILE_HEADER_SIZE: usize = 16;
/// Compact tile page (`TILC`, section 7.9): header size.
pub const TILC_HEADER_SIZE: usize = 16;
/// Texel format 1: octahedral unit normal, two `u16` per texel.
pub const TEXEL_OCT16: u16 = 1;
pub const GRD3_HEADER_SIZE: usize = 48;
pub const GRD2_HEADER_SIZE: usize = 72;
/// Grid form bit 0: full vectors, 6 x 3 x 3 `f16` per vertex (108 bytes).
pub const FORM_FULL_F16: u32 = 1;
/// Grid form bit 1: full vectors, 6 x 3 x 3 `f32` per vertex (216 bytes).
pub const FORM_FULL_F32: u32 = 2;
/// Grid form bit 2: compact vectors, 6 x (3 `f16` + 2 `u16`) per vertex (60 bytes).
pub const FORM_COMPACT: u32 = 4;
pub const FORMS_KNOWN: u32 = FORM_FULL_F16 | FORM_FULL_F32 | FORM_COMPACT;
/// Scalars per vertex in the full form: 6 directions x 3 channels x 3 components.
pub const FULL_SCALARS_PER_VERTEX: usize = 54;
/// Bytes of one compact vector: colour 3 x `f16`, direction 2 x `u16`.
pub const COMPACT_VECTOR_SIZE: usize = 10;
/// The PNG signature, which a preview payload must start with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
