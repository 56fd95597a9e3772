//! The reader against damaged, hostile and future files: every cut of a
//! valid file is refused, every single-bit flip is detected (checksum or
//! structure), reserved bits are rejected, a higher major version is
//! refused naming both versions, a higher minor version is read, unknown
//! optional chunks are skipped and unknown required ones refused. Also the
//! read counts behind "two reads to open, one per tile page".

use std::cell::Cell;
use std::io;

use ivga::format::crc32c::crc32c;
use ivga::format::example::{self, ExampleParams};
use ivga::format::raw::*;
use ivga::format::{Asset, FormatError, RangeSource};

fn golden() -> Vec<u8> {
    example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap()
}

/// Opens and fully verifies; `Err` with the first fault.
fn check(bytes: &[u8]) -> Result<(), FormatError> {
    let a = Asset::open(bytes)?;
    match a.verify().into_iter().next() {
        Some(f) => Err(f),
        None => Ok(()),
    }
}

fn header_of(b: &[u8]) -> RawHeader {
    let mut h = [0u8; HEADER_SIZE];
    h.copy_from_slice(&b[..HEADER_SIZE]);
    RawHeader::from_bytes(&h)
}

/// Rewrites the header with a fresh checksum after `edit`.
fn with_header(b: &[u8], edit: impl Fn(&mut RawHeader)) -> Vec<u8> {
    let mut h = header_of(b);
    edit(&mut h);
    h.header_crc32c = h.computed_crc();
    let mut out = b.to_vec();
    out[..HEADER_SIZE].copy_from_slice(&h.to_bytes());
    out
}

/// Rewrites the TOC (and the header's TOC checksum) after `edit`, which may
/// also append chunk bytes before the TOC (returned entries must say where).
fn with_toc(b: &[u8], edit: impl Fn(&mut Vec<RawTocEntry>, &mut Vec<u8>)) -> Vec<u8> {
    let h = header_of(b);
    let mut chunks = b[..h.toc_offset as usize].to_vec();
    let mut toc: Vec<RawTocEntry> = b[h.toc_offset as usize..]
        .chunks_exact(TOC_ENTRY_SIZE)
        .map(|c| RawTocEntry::from_bytes(c.try_into().unwrap()))
        .collect();
    edit(&mut toc, &mut chunks);
    let toc_offset = chunks.len() as u64;
    let tb: Vec<u8> = toc.iter().flat_map(|e| e.to_bytes()).collect();
    chunks.extend_from_slice(&tb);
    let nh = RawHeader::new(
        chunks.len() as u64,
        toc_offset,
        toc.len() as u32,
        crc32c(&tb),
    );
    chunks[..HEADER_SIZE].copy_from_slice(&nh.to_bytes());
    chunks
}

#[test]
fn golden_is_sound() {
    check(&golden()).unwrap();
}

#[test]
fn every_cut_is_refused() {
    let g = golden();
    for len in 0..g.len() {
        assert!(
            Asset::open(&g[..len]).is_err(),
            "cut at {len} of {} opened",
            g.len()
        );
    }
}

/// A cut whose header was "repaired" to the new length (a hostile or
/// buggy writer) must still fail on structure, not read past the end.
#[test]
fn every_cut_with_repaired_length_is_refused() {
    let g = golden();
    for len in HEADER_SIZE..g.len() {
        let cut = with_header(&g[..len], |h| h.file_length = len as u64);
        assert!(check(&cut).is_err(), "repaired cut at {len} passed");
    }
}

#[test]
fn every_single_bit_flip_is_detected() {
    let g = golden();
    let mut by_kind = std::collections::BTreeMap::new();
    for byte in 0..g.len() {
        for bit in 0..8 {
            let mut d = g.clone();
            d[byte] ^= 1 << bit;
            let e = check(&d).expect_err(&format!("flip of bit {bit} of byte {byte} undetected"));
            let kind = format!("{e:?}");
            *by_kind
                .entry(kind.split([' ', '{', '(']).next().unwrap_or("").to_string())
                .or_insert(0) += 1;
        }
    }
    // CRC-32C detects every single-bit error, so each flip inside a
    // checksummed span must be reported as a checksum mismatch, apart from
    // the magic and the major version (bytes 0..10), which are judged
    // before the checksum (a newer major may lay the header out anew).
    let checksum = by_kind.get("Checksum").copied().unwrap_or(0);
    let early = by_kind.get("BadMagic").copied().unwrap_or(0)
        + by_kind.get("Version").copied().unwrap_or(0);
    assert_eq!(checksum + early, g.len() * 8, "{by_kind:?}");
    assert_eq!(early, 10 * 8, "{by_kind:?}");
}

#[test]
fn higher_major_version_is_refused_naming_both() {
    let d = with_header(&golden(), |h| {
        h.version_major = 2;
        h.version_minor = 3;
    });
    let e = Asset::open(d.as_slice()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, FormatError::Version { found_major: 2, .. }));
    assert!(msg.contains("2.3") && msg.contains("1.x"), "{msg}");
}

#[test]
fn higher_minor_version_is_read() {
    let d = with_header(&golden(), |h| h.version_minor = 7);
    check(&d).unwrap();
}

#[test]
fn reserved_header_fields_are_rejected() {
    let g = golden();
    for bit in 0..32 {
        let d = with_header(&g, |h| h.flags = 1 << bit);
        assert!(
            matches!(
                Asset::open(d.as_slice()),
                Err(FormatError::Reserved { offset: 12, .. })
            ),
            "flag bit {bit}"
        );
    }
    for i in 0..20 {
        let d = with_header(&g, |h| h.reserved[i] = 0x40);
        let e = Asset::open(d.as_slice()).unwrap_err();
        assert!(
            matches!(e, FormatError::Reserved { offset, .. } if offset == 40 + i as u64),
            "{e}"
        );
    }
}

#[test]
fn reserved_chunk_flags_are_rejected() {
    for bit in 1..16 {
        let d = with_toc(&golden(), |t, _| t[2].flags |= 1 << bit);
        assert!(
            matches!(Asset::open(d.as_slice()), Err(FormatError::Reserved { .. })),
            "bit {bit}"
        );
    }
}

#[test]
fn unused_toc_byte_is_ignored() {
    let d = with_toc(&golden(), |t, _| t.iter_mut().for_each(|e| e.unused = 0xA5));
    check(&d).unwrap();
}

/// Rewrites one chunk's payload (stored raw), keeping the file consistent.
fn with_payload(b: &[u8], index: usize, edit: impl Fn(&mut Vec<u8>)) -> Vec<u8> {
    let a = Asset::open(b).unwrap();
    let e = a.toc()[index];
    let mut p = a.payload(&e).unwrap();
    edit(&mut p);
    with_toc(b, |t, chunks| {
        t[index].offset = chunks.len() as u64;
        t[index].codec = CODEC_RAW;
        t[index].stored_size = p.len() as u64;
        t[index].raw_size = p.len() as u64;
        t[index].crc32c = crc32c(&p);
        chunks.extend_from_slice(&p);
    })
}

#[test]
fn reserved_payload_fields_are_rejected() {
    let g = golden();
    // Mesh flags bit 1, mesh reserved word, tile reserved word, grid forms
    // bit 3, grid reserved word, validity padding bits (8 vertices in the
    // 3D grid: no padding; 6 in the 2D grid: bits 6 and 7 of its byte 72).
    let cases: [(usize, usize, u8); 6] = [
        (1, 8, 2),
        (1, 12, 1),
        (2, 12, 1),
        (4, 16, 8),
        (4, 20, 1),
        (5, 72, 0x40),
    ];
    for (chunk, at, bits) in cases {
        let d = with_payload(&g, chunk, |p| p[at] |= bits);
        let e = check(&d).expect_err(&format!("chunk {chunk} byte {at} |= {bits:#x} accepted"));
        assert!(
            matches!(e, FormatError::Payload { at: a, .. } if a == at as u64),
            "chunk {chunk}: {e}"
        );
    }
}

#[test]
fn unknown_optional_chunk_is_skipped_and_required_refused() {
    let add = |flags: u16| {
        with_toc(&golden(), |t, chunks| {
            let p = b"from a later minor version";
            t.push(RawTocEntry {
                kind: *b"XTRA",
                flags,
                codec: CODEC_RAW,
                unused: 0,
                ident: 0,
                crc32c: crc32c(p),
                offset: chunks.len() as u64,
                stored_size: p.len() as u64,
                raw_size: p.len() as u64,
            });
            chunks.extend_from_slice(p);
        })
    };
    check(&with_header(&add(0), |h| h.version_minor = 1)).unwrap();
    let e = Asset::open(add(CHUNK_FLAG_REQUIRED).as_slice()).unwrap_err();
    assert!(matches!(e, FormatError::RequiredUnknown { .. }), "{e}");
}

#[test]
fn hostile_sizes_fail_before_allocating() {
    let g = golden();
    // 2^40 chunks claimed by a 3 KB file.
    let d = with_header(&g, |h| h.chunk_count = u32::MAX);
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::Bounds { .. })
    ));
    // A chunk claiming 2^40 raw bytes.
    let d = with_toc(&g, |t, _| t[1].raw_size = 1 << 40);
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::TooLarge { .. })
    ));
    // A chunk reaching into the TOC, and one overlapping its neighbour.
    let d = with_toc(&g, |t, _| t[6].stored_size += 1);
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::Bounds { .. })
    ));
    let d = with_toc(&g, |t, _| t[2].offset -= 1);
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::Overlap { .. })
    ));
    // A zstd chunk whose TOC raw size is larger than its frame's content.
    let d = with_toc(&g, |t, _| t[1].raw_size += 1);
    let e = check(&d).unwrap_err();
    assert!(
        matches!(
            e,
            FormatError::Decompress { .. } | FormatError::Payload { .. }
        ),
        "{e}"
    );
    // Mesh counts that claim more than the payload holds.
    let d = with_payload(&g, 1, |p| p[0..4].copy_from_slice(&u32::MAX.to_le_bytes()));
    assert!(matches!(check(&d), Err(FormatError::Payload { .. })));
    // A 3D grid of 2^96 vertices.
    let d = with_payload(&g, 4, |p| p[4..16].fill(0xFF));
    assert!(matches!(check(&d), Err(FormatError::Payload { .. })));
}

#[test]
fn duplicate_and_missing_chunks_are_refused() {
    let d = with_toc(&golden(), |t, _| t[3].ident = 0);
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::Duplicate { .. })
    ));
    let d = with_toc(&golden(), |t, _| {
        t.remove(0);
    });
    assert!(matches!(
        Asset::open(d.as_slice()),
        Err(FormatError::Missing { .. })
    ));
}

#[test]
fn damage_reports_chunk_offset_expected_and_found() {
    let g = golden();
    let a = Asset::open(g.as_slice()).unwrap();
    let e = a.toc()[3];
    let mut d = g.clone();
    d[e.raw.offset as usize + 5] ^= 0x10;
    let msg = Asset::open(d.as_slice())
        .unwrap()
        .tile_page(1)
        .unwrap_err()
        .to_string();
    let want = format!("chunk 3 (TILE 1, stored at byte {})", e.raw.offset);
    assert!(
        msg.contains(&want) && msg.contains(&format!("stored 0x{:08x}", e.raw.crc32c)),
        "{msg}"
    );
}

/// Counts `read_at` calls.
struct Counting<'a> {
    bytes: &'a [u8],
    reads: Cell<u32>,
}

impl RangeSource for Counting<'_> {
    fn len(&self) -> u64 {
        self.bytes.len() as u64
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        self.reads.set(self.reads.get() + 1);
        self.bytes.read_at(offset, buf)
    }
}

#[test]
fn open_takes_two_reads_and_a_tile_page_one() {
    let p = ExampleParams {
        mesh_side: 9,
        tiles_per_page: 16,
        ..ExampleParams::GOLDEN
    };
    let b = example::bytes(&p, Some(3)).unwrap();
    let src = Counting {
        bytes: &b,
        reads: Cell::new(0),
    };
    let a = Asset::open(&src).unwrap();
    assert_eq!(src.reads.get(), 2);
    let pages = a.tile_pages();
    assert_eq!(pages.len(), 8);
    for (k, id) in pages.into_iter().enumerate() {
        a.tile_page(id).unwrap();
        assert_eq!(src.reads.get(), 3 + k as u32);
    }
}

#[test]
fn reads_through_a_memory_map() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.ivga");
    std::fs::write(&path, golden()).unwrap();
    let map = ivga::pipeline::mmap::MappedFile::open(&path).unwrap();
    let a = Asset::open(&map).unwrap();
    assert!(a.verify().is_empty());
    assert_eq!(a.tile_page(1).unwrap().tile_count(), 4);
}
