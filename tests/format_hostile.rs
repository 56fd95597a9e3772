//! Issue 22, items 9 to 12: small files that demand memory, and chunks a
//! reader must skip, decode, or refuse as a limit rather than as damage.
//! Every hostile file is made here, in code, byte by byte; set
//! `IVGA_KEEP_HOSTILE=DIR` to keep the two memory-hungry ones in `DIR`
//! (to measure `ivga` on them with `/usr/bin/time -v`).

use std::fs::File;
use std::path::Path;
use std::process::{Command, Stdio};

use ivga::format::crc32c::crc32c;
use ivga::format::example::{self, ExampleParams};
use ivga::format::raw::*;
use ivga::format::{Asset, FormatError};

/// One chunk as stored: its TOC fields and stored bytes.
#[derive(Clone)]
struct Chunk {
    kind: [u8; 4],
    ident: u32,
    flags: u16,
    codec: u8,
    stored: Vec<u8>,
    raw_size: u64,
}

impl Chunk {
    fn raw(kind: [u8; 4], ident: u32, payload: Vec<u8>) -> Chunk {
        Chunk {
            kind,
            ident,
            flags: CHUNK_FLAG_REQUIRED,
            codec: CODEC_RAW,
            raw_size: payload.len() as u64,
            stored: payload,
        }
    }

    fn meta() -> Chunk {
        let m = example::metadata(&ExampleParams::GOLDEN).encode().unwrap();
        Chunk::raw(KIND_META, 0, m)
    }
}

/// Header, chunks in order, TOC: a file every structural check accepts.
fn assemble(chunks: &[Chunk]) -> Vec<u8> {
    let mut out = vec![0u8; HEADER_SIZE];
    let mut toc = Vec::new();
    for c in chunks {
        toc.push(RawTocEntry {
            kind: c.kind,
            flags: c.flags,
            codec: c.codec,
            unused: 0,
            ident: c.ident,
            crc32c: crc32c(&c.stored),
            offset: out.len() as u64,
            stored_size: c.stored.len() as u64,
            raw_size: c.raw_size,
        });
        out.extend_from_slice(&c.stored);
    }
    let toc_offset = out.len() as u64;
    let tb: Vec<u8> = toc.iter().flat_map(|e| e.to_bytes()).collect();
    out.extend_from_slice(&tb);
    let h = RawHeader::new(out.len() as u64, toc_offset, toc.len() as u32, crc32c(&tb));
    out[..HEADER_SIZE].copy_from_slice(&h.to_bytes());
    out
}

/// A TILE payload header.
fn tile_header(page: u32, r: u16, count: u32) -> Vec<u8> {
    let mut h = Vec::new();
    h.extend_from_slice(&page.to_le_bytes());
    h.extend_from_slice(&r.to_le_bytes());
    h.extend_from_slice(&TEXEL_OCT16.to_le_bytes());
    h.extend_from_slice(&count.to_le_bytes());
    h.extend_from_slice(&0u32.to_le_bytes());
    h
}

/// A zstd frame (RFC 8878) written by hand: a content size, the window
/// descriptor byte `window` (exponent << 3 | mantissa), `head` as one raw
/// block, then `zeros` zero bytes as RLE blocks of at most `block` bytes.
fn zstd_frame(window: u8, head: &[u8], zeros: u64, block: u64) -> Vec<u8> {
    let mut f = vec![0x28, 0xb5, 0x2f, 0xfd];
    // Frame_Header_Descriptor: an 8-byte Frame_Content_Size, not single
    // segment, no checksum, no dictionary.
    f.push(0xc0);
    f.push(window);
    f.extend_from_slice(&(head.len() as u64 + zeros).to_le_bytes());
    let block_header = |size: u64, kind: u32, last: bool| {
        let v = (size as u32) << 3 | kind << 1 | u32::from(last);
        [v as u8, (v >> 8) as u8, (v >> 16) as u8]
    };
    f.extend_from_slice(&block_header(head.len() as u64, 0, zeros == 0));
    f.extend_from_slice(head);
    let mut left = zeros;
    while left > 0 {
        let n = left.min(block);
        left -= n;
        f.extend_from_slice(&block_header(n, 1, left == 0));
        f.push(0);
    }
    f
}

/// Runs `ivga args...` and returns its exit code, stdout, stderr and the
/// peak resident memory of that one process (from `wait4`).
fn ivga_measured(dir: &Path, args: &[&str]) -> (i32, String, String, u64) {
    let (out, err) = (dir.join("stdout"), dir.join("stderr"));
    // Reaped by `wait4` below rather than `Child::wait`, which gives no
    // resource usage.
    #[allow(clippy::zombie_processes)]
    let child = Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .stdout(Stdio::from(File::create(&out).unwrap()))
        .stderr(Stdio::from(File::create(&err).unwrap()))
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: an all-zero `rusage` is a valid value of that plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `child` is our own unreaped child; `status` and `usage` are
    // valid for writes.
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32, "wait4");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    (
        code,
        std::fs::read_to_string(out).unwrap(),
        std::fs::read_to_string(err).unwrap(),
        // Linux reports kilobytes.
        usage.ru_maxrss as u64 * 1024,
    )
}

/// What a small file may make ivga hold, whatever it declares: the binary,
/// its allocator's arenas and buffers of the size of the file.
const SMALL_RSS: u64 = 256 << 20;

/// Item 9: a 3 KB asset `verify` accepts, with a TILE page of no tiles at
/// resolution 65535, made `extract --tiles` allocate 17 GB and abort.
#[test]
fn empty_tile_page_at_resolution_65535_extracts_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = assemble(&[
        Chunk::meta(),
        Chunk::raw(KIND_TILE, 0, tile_header(0, u16::MAX, 0)),
    ]);
    assert!(bytes.len() < 3000, "{} bytes", bytes.len());
    let path = dir.path().join("empty-page.ivga");
    std::fs::write(&path, &bytes).unwrap();
    if let Some(keep) = std::env::var_os("IVGA_KEEP_HOSTILE") {
        std::fs::write(Path::new(&keep).join("empty-page.ivga"), &bytes).unwrap();
    }
    let p = path.to_str().unwrap();

    let (code, out, err, _) = ivga_measured(dir.path(), &["verify", p]);
    assert_eq!(code, 0, "{out}{err}");

    let tiles = dir.path().join("tiles");
    let (code, out, err, rss) = ivga_measured(
        dir.path(),
        &["extract", p, "--tiles", tiles.to_str().unwrap()],
    );
    eprintln!("extract --tiles on a page of no tiles at 65535: peak RSS {rss} bytes");
    assert_eq!(code, 1, "nothing was written, so not success: {out}{err}");
    assert!(err.contains("tile page 0 holds no tiles"), "{err}");
    assert!(err.contains("nothing written"), "{err}");
    assert!(rss < SMALL_RSS, "peak RSS {rss}");
}

/// The 4.29 GB page: one tile of 32767 x 32767, stored as a 131 KB zstd
/// frame of RLE blocks.
fn huge_tile_page() -> (Vec<u8>, u64) {
    let r = 32767u16;
    let zeros = 4 * u64::from(r) * u64::from(r);
    let raw = TILE_HEADER_SIZE as u64 + zeros;
    // Window 2^17 (exponent 7), RLE blocks of the 128 KiB maximum.
    let frame = zstd_frame(7 << 3, &tile_header(0, r, 1), zeros, 1 << 17);
    let bytes = assemble(&[
        Chunk::meta(),
        Chunk {
            kind: KIND_TILE,
            ident: 0,
            flags: CHUNK_FLAG_REQUIRED,
            codec: CODEC_ZSTD,
            stored: frame,
            raw_size: raw,
        },
    ]);
    (bytes, raw)
}

/// Item 10: a 149 KB asset holding one zstd TILE page of 4.29 GB raw made
/// `verify` peak at 8.4 GB and `extract --tiles` need more than 21 GB.
/// `verify` now streams the page through the decoder; `extract` reads its
/// 16-byte header and refuses the atlas by its documented limit, as a
/// limit.
#[test]
fn zstd_tile_page_of_4_gb_verifies_and_extracts_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, raw) = huge_tile_page();
    assert!(raw > 4_290_000_000 && raw <= 1 << 32, "{raw}");
    assert!(bytes.len() < 150_000, "{} bytes", bytes.len());
    let path = dir.path().join("huge-page.ivga");
    std::fs::write(&path, &bytes).unwrap();
    if let Some(keep) = std::env::var_os("IVGA_KEEP_HOSTILE") {
        std::fs::write(Path::new(&keep).join("huge-page.ivga"), &bytes).unwrap();
    }
    let p = path.to_str().unwrap();

    let asset = Asset::open(bytes.as_slice()).unwrap();
    let h = asset.tile_page_header(0).unwrap();
    assert_eq!((h.resolution, h.tile_count), (32767, 1));

    let (code, out, err, rss) = ivga_measured(dir.path(), &["verify", p]);
    eprintln!("verify on a 4.29 GB zstd tile page: peak RSS {rss} bytes");
    assert_eq!(code, 0, "{out}{err}");
    assert!(rss < SMALL_RSS, "verify peak RSS {rss}");

    let tiles = dir.path().join("tiles");
    let (code, out, err, rss) = ivga_measured(
        dir.path(),
        &["extract", p, "--tiles", tiles.to_str().unwrap()],
    );
    eprintln!("extract --tiles on it: peak RSS {rss} bytes; {err}");
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains("limit") && err.contains("not damage") && err.contains("67108864"),
        "{err}"
    );
    assert!(rss < SMALL_RSS, "extract peak RSS {rss}");
}

/// A damaged variant of the same page (its frame one RLE block short) is
/// still found damaged by the streaming verify: the length is exact.
#[test]
fn streamed_tile_page_shorter_than_declared_is_a_fault() {
    let head = tile_header(0, 4, 2);
    let frame = zstd_frame(7 << 3, &head, 4 * 4 * 4 * 2 - 4, 1 << 17);
    let mut c = Chunk {
        kind: KIND_TILE,
        ident: 0,
        flags: CHUNK_FLAG_REQUIRED,
        codec: CODEC_ZSTD,
        stored: frame,
        raw_size: 16 + 4 * 4 * 4 * 2,
    };
    // The frame's content size says what the frame holds; the TOC lies.
    let e = Asset::open(assemble(&[Chunk::meta(), c]).as_slice())
        .unwrap()
        .verify();
    assert!(
        matches!(e.as_slice(), [FormatError::Decompress { .. }]),
        "{e:?}"
    );
    // Without a content size in the frame, the short length is found by
    // counting.
    let mut f = vec![0x28, 0xb5, 0x2f, 0xfd, 0x00, 7 << 3];
    f.extend_from_slice(&zstd_frame(7 << 3, &head, 4 * 4 * 4 * 2 - 4, 1 << 17)[14..]);
    c = Chunk {
        kind: KIND_TILE,
        ident: 0,
        flags: CHUNK_FLAG_REQUIRED,
        codec: CODEC_ZSTD,
        stored: f,
        raw_size: 16 + 4 * 4 * 4 * 2,
    };
    let a = assemble(&[Chunk::meta(), c]);
    let e = Asset::open(a.as_slice()).unwrap().verify();
    assert!(
        matches!(e.as_slice(), [FormatError::Payload { .. }]),
        "{e:?}"
    );
    assert!(Asset::open(a.as_slice()).unwrap().tile_page(0).is_err());
}

/// Item 11: a chunk that is not REQUIRED and has an unknown codec MUST be
/// skipped (spec section 8); `verify` refused it.
#[test]
fn verify_skips_an_optional_chunk_of_unknown_codec() {
    let golden = example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap();
    let asset = Asset::open(golden.as_slice()).unwrap();
    let mut chunks: Vec<Chunk> = asset
        .toc()
        .iter()
        .map(|e| Chunk {
            kind: e.raw.kind,
            ident: e.raw.ident,
            flags: e.raw.flags,
            codec: e.raw.codec,
            stored: asset.stored_bytes(e).unwrap(),
            raw_size: e.raw.raw_size,
        })
        .collect();
    for (kind, ident) in [(*b"XTRA", 0), (KIND_TILE, 99)] {
        chunks.push(Chunk {
            kind,
            ident,
            flags: 0,
            codec: 9,
            stored: b"a codec of a later version".to_vec(),
            raw_size: 1000,
        });
    }
    let bytes = assemble(&chunks);
    let a = Asset::open(bytes.as_slice()).unwrap();
    let faults = a.verify();
    assert!(faults.is_empty(), "{faults:?}");
    assert!(!a.tile_pages().contains(&99), "{:?}", a.tile_pages());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("later-codec.ivga");
    std::fs::write(&path, &bytes).unwrap();
    let (code, out, err, _) = ivga_measured(dir.path(), &["verify", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    // Marked REQUIRED, the same chunk is refused.
    if let Some(c) = chunks.last_mut() {
        c.flags = CHUNK_FLAG_REQUIRED;
    }
    let e = Asset::open(assemble(&chunks).as_slice()).unwrap_err();
    assert!(matches!(e, FormatError::Codec { codec: 9, .. }), "{e}");
}

/// Item 12: a legal zstd frame with a large `Window_Size` was reported as
/// damage ("Frame requires too much memory"). Windows up to the reader's
/// limit (2^31) decode; a larger one is refused as a limit.
#[test]
fn zstd_frame_with_a_large_window_decodes_or_meets_a_limit() {
    let m = example::metadata(&ExampleParams::GOLDEN).encode().unwrap();
    let meta = |window: u8| Chunk {
        kind: KIND_META,
        ident: 0,
        flags: CHUNK_FLAG_REQUIRED,
        codec: CODEC_ZSTD,
        stored: zstd_frame(window, &m, 0, 1),
        raw_size: m.len() as u64,
    };
    // 2^30 (exponent 20): above libzstd's default 2^27, within ours.
    let a = assemble(&[meta(20 << 3)]);
    let asset = Asset::open(a.as_slice()).unwrap();
    assert!(asset.verify().is_empty(), "{:?}", asset.verify());
    assert_eq!(
        asset.metadata().unwrap(),
        example::metadata(&ExampleParams::GOLDEN)
    );
    // 2^31 + 2^28 (exponent 21, mantissa 1): beyond what libzstd decodes.
    let b = assemble(&[meta(21 << 3 | 1)]);
    let faults = Asset::open(b.as_slice()).unwrap().verify();
    assert!(
        matches!(faults.as_slice(), [f] if f.is_limit()),
        "{faults:?}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wide-window.ivga");
    std::fs::write(&path, &b).unwrap();
    let (code, out, err, _) = ivga_measured(dir.path(), &["verify", path.to_str().unwrap()]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains("ivga: limit:") && !err.contains("fault"),
        "{err}"
    );
    assert!(
        err.contains("Window_Size") && err.contains("2147483648"),
        "{err}"
    );
}

/// The streaming verify (item 10: it holds no mesh, grid or preview)
/// refuses exactly what the decoders refuse, with their messages: every
/// byte of every such payload of the golden asset, stored raw, set to two
/// other values, the CRCs repaired so that the payload rules are what is
/// judged.
#[test]
fn streamed_verify_refuses_what_the_decoders_refuse_with_their_messages() {
    use ivga::format::ChunkKind;
    let raw = example::bytes(&ExampleParams::GOLDEN, None).unwrap();
    let asset = Asset::open(raw.as_slice()).unwrap();
    let chunks: Vec<Chunk> = asset
        .toc()
        .iter()
        .map(|e| Chunk {
            kind: e.raw.kind,
            ident: e.raw.ident,
            flags: e.raw.flags,
            codec: e.raw.codec,
            stored: asset.stored_bytes(e).unwrap(),
            raw_size: e.raw.raw_size,
        })
        .collect();
    let (mut judged, mut refused) = (0, 0);
    for (k, e) in asset.toc().iter().enumerate() {
        if !matches!(
            e.kind,
            ChunkKind::Mesh | ChunkKind::Grid3 | ChunkKind::Grid2 | ChunkKind::Preview
        ) {
            continue;
        }
        assert_eq!(e.raw.codec, CODEC_RAW);
        for at in 0..chunks[k].stored.len() {
            for value in [0xff, 0x7c ^ chunks[k].stored[at]] {
                let mut edited = chunks.clone();
                edited[k].stored[at] = value;
                let bytes = assemble(&edited);
                let a = Asset::open(bytes.as_slice()).unwrap();
                let faults = a.verify();
                let decoded = match e.kind {
                    ChunkKind::Mesh => a.mesh().map(drop),
                    ChunkKind::Grid3 => a.grid3(e.raw.ident).map(drop),
                    ChunkKind::Grid2 => a.grid2(e.raw.ident).map(drop),
                    _ => a.preview().map(drop),
                };
                judged += 1;
                match decoded {
                    Err(d) => {
                        refused += 1;
                        assert_eq!(
                            faults.first().map(|f| f.to_string()),
                            Some(d.to_string()),
                            "chunk {k} byte {at} = {value:#x}"
                        );
                    }
                    // A changed tile address is the cross-chunk check's.
                    Ok(()) => assert!(
                        faults
                            .iter()
                            .all(|f| f.to_string().contains("tile address")),
                        "chunk {k} byte {at} = {value:#x}: {faults:?}"
                    ),
                }
            }
        }
    }
    eprintln!("{judged} edited payloads, {refused} refused by the decoders");
    assert!(refused > 100 && judged > 2000, "{refused} of {judged}");
}

/// Item 10's sibling: one zstd MESH of 4.29 GB raw in a 131 KB file (every
/// vertex at the origin, every triangle (0, 0, 0) without a tile, as RLE
/// blocks) is verified in little memory too: the mesh is checked as a
/// stream and never held.
#[test]
fn zstd_mesh_of_4_gb_verifies_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    // V vertices of 24 bytes and T triangles of 20: 24 V + 20 T + 16 just
    // under 2^32, all zero but the tile addresses, which must be
    // 0xFFFFFFFF (no tile) or name a page; with no page, 0xFF bytes.
    let (v, t) = (1u64 << 26, 133_000_000u64);
    let raw = 16 + 24 * v + 20 * t;
    assert!(raw <= 1 << 32 && raw > 4_000_000_000, "{raw}");
    let mut head = Vec::new();
    for x in [v as u32, t as u32, 0, 0] {
        head.extend_from_slice(&x.to_le_bytes());
    }
    // Zeros for positions, normals and indices, then 0xFF addresses.
    let zeros = 24 * v + 12 * t;
    let mut frame = zstd_frame(7 << 3, &head, zeros, 1 << 17);
    // Turn the last block into a non-last one and append RLE 0xFF blocks;
    // the content size then counts them too.
    let last = frame.len() - 4;
    frame[last] &= !1;
    let mut left = 8 * t;
    while left > 0 {
        let n = left.min(1 << 17);
        left -= n;
        let h = (n as u32) << 3 | 1 << 1 | u32::from(left == 0);
        frame.extend_from_slice(&[h as u8, (h >> 8) as u8, (h >> 16) as u8, 0xff]);
    }
    frame[6..14].copy_from_slice(&raw.to_le_bytes());
    let bytes = assemble(&[
        Chunk::meta(),
        Chunk {
            kind: KIND_MESH,
            ident: 0,
            flags: CHUNK_FLAG_REQUIRED,
            codec: CODEC_ZSTD,
            stored: frame,
            raw_size: raw,
        },
    ]);
    assert!(bytes.len() < 200_000, "{} bytes", bytes.len());
    let path = dir.path().join("huge-mesh.ivga");
    std::fs::write(&path, &bytes).unwrap();
    let (code, out, err, rss) = ivga_measured(dir.path(), &["verify", path.to_str().unwrap()]);
    eprintln!("verify on a 4.29 GB zstd mesh: peak RSS {rss} bytes");
    assert_eq!(code, 0, "{out}{err}");
    assert!(rss < SMALL_RSS, "verify peak RSS {rss}");
}
