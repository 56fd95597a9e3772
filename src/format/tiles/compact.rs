//! The compact tile page (`TILC`, format 1.3, format-spec 7.9): one page's
//! tiles in one of the [`TexelCodec`]s, with its mip levels, coarsest
//! first.
//!
//! Input of [`encode`]: a checked [`TilePage`] (OCT16 texels), the codec,
//! the number of mip levels below level 0, and one [`TileFrame`] per slot
//! ([`TileIndex::frames`] gives them from the mesh as the file stores it).
//! Output: the payload, which the writer compresses as any chunk. Input of
//! the decoders: the payload (its header checked against its length before
//! anything is allocated, [`CompactPageHeader::decode`]) and the frames;
//! output: the normals of one level, or level 0 as a [`TilePage`]. Memory:
//! the encoder holds the page's normals and its levels (`12 x 4/3 N R^2`
//! bytes) and their bytes; a decoder the payload, the level's normals (`12
//! N R^2`) and the frames (60 bytes a tile: `N` is bounded by the payload's
//! length, every tile costing at least 2 bytes). [`TileIndex`] holds the
//! mesh and 12 bytes a triangle. Single-threaded: pages are independent.

use std::ops::Range;

use glam::Vec3;

use super::codec::{self, TexelCodec, TileFrame};
use crate::format::error::{ChunkRef, FormatError};
use crate::format::raw::TILC_HEADER_SIZE;
use crate::format::{oct, Mesh, TileAddress, TilePage};

/// The checked header of a `TILC` payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompactPageHeader {
    pub page: u32,
    /// R of level 0, `>= 1`.
    pub resolution: u16,
    pub codec: TexelCodec,
    /// Levels stored, `1..=max_levels(R)`; level 0 is the full resolution.
    pub levels: u8,
    pub tile_count: u32,
}

/// Levels a tile of `r x r` has down to 1 x 1: `r, ceil(r/2), ..., 1`.
pub fn max_levels(r: u16) -> u8 {
    let mut n = 1;
    let mut r = r.max(1);
    while r > 1 {
        r = r.div_ceil(2);
        n += 1;
    }
    n
}

/// Edge length of level `l` of a tile of `r x r`: `r` halved `l` times,
/// rounding up.
pub fn level_resolution(r: u16, l: u8) -> u16 {
    (0..l).fold(r, |r, _| r.div_ceil(2))
}

impl CompactPageHeader {
    /// Bytes of level `l`'s texels.
    fn level_len(&self, l: u8) -> Option<u64> {
        self.codec.encoded_len_u64(
            level_resolution(self.resolution, l),
            u64::from(self.tile_count),
        )
    }

    /// The payload's length: the header and every level, `None` past 2^64.
    pub fn payload_len(&self) -> Option<u64> {
        (0..self.levels).try_fold(TILC_HEADER_SIZE as u64, |n, l| {
            n.checked_add(self.level_len(l)?)
        })
    }

    /// Where level `l` lies in the payload (levels are stored coarsest
    /// first); `None` if the page has no such level. Valid for a header
    /// that [`CompactPageHeader::decode`] accepted, whose lengths fit.
    pub fn level_range(&self, l: u8) -> Option<Range<usize>> {
        if l >= self.levels {
            return None;
        }
        let mut start = TILC_HEADER_SIZE as u64;
        for coarser in (l + 1..self.levels).rev() {
            start = start.checked_add(self.level_len(coarser)?)?;
        }
        let end = start.checked_add(self.level_len(l)?)?;
        Some(usize::try_from(start).ok()?..usize::try_from(end).ok()?)
    }

    /// The 16-byte header.
    pub fn to_bytes(&self) -> [u8; TILC_HEADER_SIZE] {
        let mut b = [0u8; TILC_HEADER_SIZE];
        b[0..4].copy_from_slice(&self.page.to_le_bytes());
        b[4..6].copy_from_slice(&self.resolution.to_le_bytes());
        b[6] = self.codec.code();
        b[7] = self.levels;
        b[8..12].copy_from_slice(&self.tile_count.to_le_bytes());
        b
    }

    /// Checks the header at the start of `p` against a payload of
    /// `payload_len` bytes: page id, resolution, codec, level count,
    /// reserved field, and the length that these give.
    pub fn decode(chunk: ChunkRef, p: &[u8], payload_len: u64) -> Result<Self, FormatError> {
        FormatError::need_header(chunk, p, TILC_HEADER_SIZE)?;
        let u32_at = |at: usize| u32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]]);
        let page = u32_at(0);
        if page != chunk.ident {
            return Err(FormatError::payload(
                chunk,
                0,
                format!("page id {} (the TOC ident)", chunk.ident),
                page.to_string(),
            ));
        }
        let resolution = u16::from_le_bytes([p[4], p[5]]);
        if resolution == 0 {
            return Err(FormatError::payload(chunk, 4, "tile resolution >= 1", "0"));
        }
        let codec = TexelCodec::from_code(p[6]).ok_or_else(|| {
            FormatError::payload(
                chunk,
                6,
                "tile codec 1 to 5 (oct16, oct8, local-oct16, local-oct8, bc5)",
                p[6].to_string(),
            )
        })?;
        let levels = p[7];
        let most = max_levels(resolution);
        if levels == 0 || levels > most {
            return Err(FormatError::payload(
                chunk,
                7,
                format!("1 to {most} levels for tiles of {resolution}x{resolution}"),
                levels.to_string(),
            ));
        }
        let tile_count = u32_at(8);
        let reserved = u32_at(12);
        if reserved != 0 {
            return Err(FormatError::payload(
                chunk,
                12,
                "compact tile page reserved field = 0 (reserved)",
                format!("0x{reserved:x}"),
            ));
        }
        let h = CompactPageHeader {
            page,
            resolution,
            codec,
            levels,
            tile_count,
        };
        let expected = h.payload_len();
        if expected != Some(payload_len) {
            return Err(FormatError::payload(
                chunk,
                0,
                format!(
                    "{} bytes for {tile_count} tiles of {resolution}x{resolution} in {} with {levels} levels",
                    expected.map_or("more than 2^64".to_string(), |n| n.to_string()),
                    codec.name(),
                ),
                format!("{payload_len} bytes"),
            ));
        }
        Ok(h)
    }
}

/// The mip chain of a page: level 0 is `normals`; each next level's texel
/// `(s, t)` is the renormalised sum of texels `(2s + i, 2t + j)`, `i, j` in
/// `{0, 1}`, of the level above, clamped to its last row and column.
pub fn mip_chain(r: u16, tiles: usize, normals: Vec<[f32; 3]>, levels: u8) -> Vec<Vec<[f32; 3]>> {
    let mut chain = vec![normals];
    let mut r = usize::from(r);
    for _ in 1..levels {
        let Some(above) = chain.last() else { break };
        let half = r.div_ceil(2);
        let mut next = Vec::with_capacity(tiles * half * half);
        for k in 0..tiles {
            for t in 0..half {
                for s in 0..half {
                    let mut sum = Vec3::ZERO;
                    for (i, j) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (ss, tt) = ((2 * s + i).min(r - 1), (2 * t + j).min(r - 1));
                        sum += Vec3::from(above[(k * r + tt) * r + ss]);
                    }
                    let first = Vec3::from(above[(k * r + 2 * t) * r + 2 * s]);
                    next.push(sum.normalize_or(first).to_array());
                }
            }
        }
        chain.push(next);
        r = half;
    }
    chain
}

/// Encodes `page` as a `TILC` payload with `mips` levels below level 0
/// (clamped to what R allows). `frames` holds one frame per slot; codecs
/// that need none ignore it.
pub fn encode(page: &TilePage, codec: TexelCodec, mips: u8, frames: &[TileFrame]) -> Vec<u8> {
    let r = page.resolution.max(1);
    let tiles = page.tile_count();
    let levels = mips.saturating_add(1).min(max_levels(r));
    let h = CompactPageHeader {
        page: page.page,
        resolution: r,
        codec,
        levels,
        tile_count: tiles as u32,
    };
    let normals = page.texels.iter().map(|&q| oct::decode(q)).collect();
    let chain = mip_chain(r, tiles, normals, levels);
    // The codecs count tiles by frames, also those that do not read them.
    let frames = slot_frames(&h, frames);
    let mut out = h.to_bytes().to_vec();
    for (l, level) in chain.iter().enumerate().rev() {
        let rl = level_resolution(r, l as u8);
        out.extend(codec::encode_page(codec, rl, &frames, level));
    }
    out
}

/// The normals of level `l` of a page whose header `h` was checked
/// against `p`'s length; `frames` one per slot (only the local codecs
/// read them).
pub fn decode_level(
    chunk: ChunkRef,
    h: &CompactPageHeader,
    p: &[u8],
    l: u8,
    frames: &[TileFrame],
) -> Result<Vec<[f32; 3]>, FormatError> {
    let range = h.level_range(l).ok_or_else(|| {
        FormatError::payload(
            chunk,
            7,
            format!("a level {l} (levels 0 to {} are stored)", h.levels - 1),
            h.levels.to_string(),
        )
    })?;
    let bytes = p.get(range.clone()).ok_or_else(|| {
        FormatError::payload(
            chunk,
            range.start as u64,
            format!("level {l} at bytes {}..{}", range.start, range.end),
            format!("{} bytes", p.len()),
        )
    })?;
    let frames = slot_frames(h, frames);
    let r = level_resolution(h.resolution, l);
    codec::decode_page(h.codec, r, &frames, bytes)
        .map_err(|e| FormatError::payload(chunk, range.start as u64, e.to_string(), "other"))
}

/// `frames` cut or padded with [`TileFrame::FLAT`] to one a slot.
fn slot_frames<'a>(
    h: &CompactPageHeader,
    frames: &'a [TileFrame],
) -> std::borrow::Cow<'a, [TileFrame]> {
    let n = h.tile_count as usize;
    if frames.len() == n {
        std::borrow::Cow::Borrowed(frames)
    } else {
        let mut v: Vec<TileFrame> = frames.iter().take(n).copied().collect();
        v.resize(n, TileFrame::FLAT);
        std::borrow::Cow::Owned(v)
    }
}

/// Level 0 of a `TILC` payload as a [`TilePage`] (OCT16 texels, what
/// every tile reader of format 1.0 takes).
pub fn decode_page(
    chunk: ChunkRef,
    p: &[u8],
    frames: &[TileFrame],
) -> Result<TilePage, FormatError> {
    let h = CompactPageHeader::decode(chunk, p, p.len() as u64)?;
    let normals = decode_level(chunk, &h, p, 0, frames)?;
    Ok(TilePage {
        page: h.page,
        resolution: h.resolution,
        texels: normals.into_iter().map(oct::encode).collect(),
    })
}

/// Which triangle sits in each slot of each page, and the mesh their
/// frames come from: what the local codecs decode against. The frame of a
/// slot is that of the lowest-numbered triangle whose address names it,
/// [`TileFrame::FLAT`] where none does (format-spec 7.9).
#[derive(Debug, Clone)]
pub struct TileIndex {
    mesh: Mesh,
    /// `(page, slot, triangle)`, sorted.
    slots: Vec<(u32, u32, u32)>,
}

impl TileIndex {
    /// The index of `mesh`, which must be the mesh as the file stores it
    /// (after `MSHC`'s quantisation, if it is compact).
    pub fn new(mesh: Mesh) -> Self {
        let mut slots: Vec<(u32, u32, u32)> = mesh
            .tiles
            .iter()
            .enumerate()
            .filter(|(_, a)| **a != TileAddress::NONE)
            .map(|(t, a)| (a.page, a.slot, t as u32))
            .collect();
        slots.sort_unstable();
        slots.dedup_by_key(|s| (s.0, s.1));
        TileIndex { mesh, slots }
    }

    /// One frame per slot of page `page` of `tiles` tiles.
    pub fn frames(&self, page: u32, tiles: usize) -> Vec<TileFrame> {
        let mut frames = vec![TileFrame::FLAT; tiles];
        let start = self.slots.partition_point(|s| s.0 < page);
        for &(p, slot, t) in &self.slots[start..] {
            if p != page {
                break;
            }
            if let Some(f) = frames.get_mut(slot as usize) {
                *f = TileFrame::of_triangle(&self.mesh, t as usize).unwrap_or(TileFrame::FLAT);
            }
        }
        frames
    }
}

/// One level of a page as an image a GPU uploads: [`LevelFormat::Bc5Local`]
/// is the stored BC5 blocks as they are; the other codecs are decoded and
/// given as [`LevelFormat::Oct16`] texels in the same grid of cells.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelImage {
    pub format: LevelFormat,
    /// Texels; for BC5 a multiple of 4.
    pub width: u32,
    pub height: u32,
    /// Cells a row (`ceil(sqrt(N))`); tile `k` is cell `(k % cols, k / cols)`.
    pub cols: u32,
    /// Edge of a cell in texels (BC5: `4 ceil(R_l / 4)`, else `R_l`).
    pub cell: u32,
    /// The level's tile edge `R_l`.
    pub resolution: u16,
    pub bytes: Vec<u8>,
}

/// What a [`LevelImage`]'s bytes are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelFormat {
    /// BC5 (`Bc5RgUnorm`), 16 bytes a 4 x 4 block, blocks row by row:
    /// red and green are the normal's `x` and `y` in its texel's local
    /// frame ([`TileFrame::basis`]), `z = sqrt(1 - x^2 - y^2)`.
    Bc5Local,
    /// `Rg16Unorm`: OCT16 object-space normals, 4 bytes a texel, rows top
    /// (tile row 0) to bottom.
    Oct16,
}

/// Level `l` of a checked page as a [`LevelImage`].
pub fn level_image(
    chunk: ChunkRef,
    h: &CompactPageHeader,
    p: &[u8],
    l: u8,
    frames: &[TileFrame],
) -> Result<LevelImage, FormatError> {
    let rl = level_resolution(h.resolution, l);
    let n = h.tile_count as usize;
    let (cols, rows) = codec::bc5_grid(n as u64);
    let (cols, rows) = (cols as usize, rows as usize);
    if h.codec == TexelCodec::Bc5 {
        let range = h.level_range(l).ok_or_else(|| {
            FormatError::payload(chunk, 7, format!("a level {l}"), h.levels.to_string())
        })?;
        let cell = 4 * usize::from(rl).div_ceil(4);
        let bytes = p.get(range).map(<[u8]>::to_vec).ok_or_else(|| {
            FormatError::payload(
                chunk,
                0,
                format!("level {l}'s bytes"),
                format!("{} bytes", p.len()),
            )
        })?;
        return Ok(LevelImage {
            format: LevelFormat::Bc5Local,
            width: (cols * cell) as u32,
            height: (rows * cell) as u32,
            cols: cols as u32,
            cell: cell as u32,
            resolution: rl,
            bytes,
        });
    }
    let normals = decode_level(chunk, h, p, l, frames)?;
    let r = usize::from(rl);
    let width = cols * r;
    let mut bytes = vec![0u8; 4 * width * rows * r];
    for (i, n) in normals.into_iter().enumerate() {
        let (k, t, s) = (i / (r * r), (i / r) % r, i % r);
        let (x, y) = ((k % cols) * r + s, (k / cols) * r + t);
        let q = oct::encode(n);
        let at = 4 * (y * width + x);
        bytes[at..at + 2].copy_from_slice(&q[0].to_le_bytes());
        bytes[at + 2..at + 4].copy_from_slice(&q[1].to_le_bytes());
    }
    Ok(LevelImage {
        format: LevelFormat::Oct16,
        width: width as u32,
        height: (rows * r) as u32,
        cols: cols as u32,
        cell: r as u32,
        resolution: rl,
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::raw::KIND_TILC;

    fn chunk(ident: u32) -> ChunkRef {
        ChunkRef {
            index: 1,
            kind: KIND_TILC,
            ident,
            offset: 64,
        }
    }

    /// A mesh of `n` triangles, one tile each on page 3 (slots reversed, so
    /// that the slot order is not the triangle order), and a page of
    /// normals within 0.3 rad of each triangle's vertex normals.
    fn mesh_and_page(r: u16, n: usize) -> (Mesh, TilePage) {
        let mut mesh = Mesh {
            positions: Vec::new(),
            normals: Vec::new(),
            colours: None,
            triangles: Vec::new(),
            tiles: Vec::new(),
        };
        for t in 0..n {
            let a = t as f32 * 0.37;
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend([[a, 0.0, 0.0], [a + 1.0, 0.1, 0.0], [a, 1.0, 0.2]]);
            let n0 = Vec3::new(a.sin() * 0.5, 0.2, 1.0).normalize();
            mesh.normals.extend([
                n0.to_array(),
                (n0 + 0.2 * Vec3::X).normalize().to_array(),
                (n0 - 0.2 * Vec3::Y).normalize().to_array(),
            ]);
            mesh.triangles.push([base, base + 1, base + 2]);
            mesh.tiles.push(TileAddress {
                page: 3,
                slot: (n - 1 - t) as u32,
            });
        }
        let index = TileIndex::new(mesh.clone());
        let frames = index.frames(3, n);
        let r_ = usize::from(r);
        let mut texels = Vec::new();
        for f in &frames {
            for (i, [t, b, nn]) in f.bases(r_).enumerate() {
                let w = ((i * 7919) % 13) as f32 / 13.0 - 0.5;
                texels.push(oct::encode(
                    (nn + 0.6 * w * t + 0.3 * w * b).normalize().to_array(),
                ));
            }
        }
        let page = TilePage {
            page: 3,
            resolution: r,
            texels,
        };
        (mesh, page)
    }

    /// Every codec and level count round-trips level 0 within the codec's
    /// bound (module `codec`'s tests: 1e-4 rad for 16 bits, one step of
    /// 2/255 on the octahedron, 0.017 rad, for 8 bits, and the BC4 block
    /// fit on top for BC5), plus OCT16's rounding of the decoded page.
    #[test]
    fn every_codec_round_trips_level_zero_within_its_bound() {
        for r in [1u16, 3, 4, 6, 16] {
            let (mesh, page) = mesh_and_page(r, 5);
            let frames = TileIndex::new(mesh).frames(3, 5);
            for codec in TexelCodec::ALL {
                let bound = match codec {
                    TexelCodec::Oct16 | TexelCodec::LocalOct16 => 3e-4,
                    TexelCodec::Oct8 | TexelCodec::LocalOct8 => 0.02,
                    TexelCodec::Bc5 => 0.06,
                };
                for mips in [0, 1, 9] {
                    let p = encode(&page, codec, mips, &frames);
                    let back = decode_page(chunk(3), &p, &frames).unwrap();
                    assert_eq!((back.resolution, back.texels.len()), (r, page.texels.len()));
                    for (a, b) in page.texels.iter().zip(&back.texels) {
                        let e = codec::angle(oct::decode(*a), oct::decode(*b));
                        assert!(e < bound, "{} r={r} mips={mips}: {e}", codec.name());
                    }
                    let h = CompactPageHeader::decode(chunk(3), &p, p.len() as u64).unwrap();
                    assert_eq!(h.levels, (mips + 1).min(max_levels(r)));
                }
            }
        }
    }

    /// Levels are stored coarsest first; each is the renormalised box
    /// filter of the one above, within the codec's bound.
    #[test]
    fn levels_are_coarsest_first_and_box_filtered() {
        let (mesh, page) = mesh_and_page(6, 3);
        let frames = TileIndex::new(mesh).frames(3, 3);
        let p = encode(&page, TexelCodec::Oct16, 9, &frames);
        let h = CompactPageHeader::decode(chunk(3), &p, p.len() as u64).unwrap();
        // 6, 3, 2, 1.
        assert_eq!(h.levels, 4);
        assert_eq!(h.level_range(3), Some(16..16 + 4 * 3));
        assert_eq!(h.level_range(0).map(|r| r.end), Some(p.len()));
        let normals: Vec<[f32; 3]> = page.texels.iter().map(|&q| oct::decode(q)).collect();
        let chain = mip_chain(6, 3, normals, 4);
        for l in 0..4u8 {
            let got = decode_level(chunk(3), &h, &p, l, &frames).unwrap();
            let rl = usize::from(level_resolution(6, l));
            assert_eq!(got.len(), 3 * rl * rl);
            for (a, b) in chain[l as usize].iter().zip(&got) {
                assert!(codec::angle(*a, *b) < 1e-4);
            }
        }
        // Level 1 texel (1, 1) of tile 0 is the mean of texels (2..4, 2..4).
        let n = |s: usize, t: usize| Vec3::from(chain[0][t * 6 + s]);
        let mean = (n(2, 2) + n(3, 2) + n(2, 3) + n(3, 3)).normalize();
        assert!(codec::angle(mean.to_array(), chain[1][3 + 1]) < 1e-6);
    }

    /// The hostile-input rules: every cut of a valid payload is refused,
    /// and so are a flipped header byte that makes it inconsistent, an
    /// absurd tile count and a non-zero reserved field, all before any
    /// allocation sized from the header.
    #[test]
    fn cuts_flips_and_absurd_counts_are_refused() {
        let (mesh, page) = mesh_and_page(4, 3);
        let frames = TileIndex::new(mesh).frames(3, 3);
        for codec in TexelCodec::ALL {
            let p = encode(&page, codec, 2, &frames);
            for cut in 0..p.len() {
                assert!(
                    decode_page(chunk(3), &p[..cut], &frames).is_err(),
                    "cut {cut}"
                );
            }
            for at in 0..TILC_HEADER_SIZE {
                for bit in 0..8 {
                    let mut q = p.clone();
                    q[at] ^= 1 << bit;
                    // A flip that still describes `q` (a codec of the
                    // same length) may decode; none may panic.
                    let _ = decode_page(chunk(3), &q, &frames);
                    let h = CompactPageHeader::decode(chunk(3), &q, q.len() as u64);
                    if let Ok(h) = h {
                        assert_eq!(h.payload_len(), Some(q.len() as u64));
                    }
                }
            }
        }
        let mut absurd = CompactPageHeader {
            page: 3,
            resolution: u16::MAX,
            codec: TexelCodec::Bc5,
            levels: max_levels(u16::MAX),
            tile_count: u32::MAX,
        }
        .to_bytes()
        .to_vec();
        let e = CompactPageHeader::decode(chunk(3), &absurd, 16).unwrap_err();
        assert!(e.to_string().contains("4294967295 tiles"), "{e}");
        assert!(decode_page(chunk(3), &absurd, &[]).is_err());
        absurd[12] = 1;
        assert!(CompactPageHeader::decode(chunk(3), &absurd, 16).is_err());
        for (at, v) in [(4, 0u8), (6, 0), (6, 6), (7, 0), (7, 40), (12, 1)] {
            let mut q = encode(&page, TexelCodec::Oct8, 0, &frames);
            q[at] = v;
            if at == 4 {
                q[5] = 0;
            }
            let e = decode_page(chunk(3), &q, &frames).unwrap_err();
            assert!(
                e.to_string().contains(&format!("payload byte {at}:")),
                "{e}"
            );
        }
        // The page id must be the TOC ident.
        let q = encode(&page, TexelCodec::Oct8, 0, &frames);
        assert!(decode_page(chunk(4), &q, &frames).is_err());
    }

    /// A slot no triangle names has the flat frame; of two triangles that
    /// name one slot, the lower-numbered one gives it.
    #[test]
    fn slot_frames_follow_the_lowest_triangle() {
        let (mut mesh, _) = mesh_and_page(2, 3);
        mesh.tiles[2] = mesh.tiles[0];
        let index = TileIndex::new(mesh.clone());
        let frames = index.frames(3, 4);
        assert_eq!(frames[2], TileFrame::of_triangle(&mesh, 0).unwrap());
        assert_eq!(frames[0], TileFrame::FLAT);
        assert_eq!(frames[3], TileFrame::FLAT);
        assert!(index.frames(9, 2).iter().all(|f| *f == TileFrame::FLAT));
    }

    /// A BC5 level image is the stored blocks of a grid of cells; an
    /// OCT16 one holds each tile's texel at its cell position.
    #[test]
    fn level_images_lay_tiles_in_cells() {
        let (mesh, page) = mesh_and_page(6, 5);
        let frames = TileIndex::new(mesh).frames(3, 5);
        let p = encode(&page, TexelCodec::Bc5, 1, &frames);
        let h = CompactPageHeader::decode(chunk(3), &p, p.len() as u64).unwrap();
        let img = level_image(chunk(3), &h, &p, 0, &frames).unwrap();
        // 5 tiles: 3 cells a row, 2 rows, cells of 8.
        assert_eq!((img.width, img.height, img.cols, img.cell), (24, 16, 3, 8));
        assert_eq!(img.bytes.len(), 16 * (24 / 4) * (16 / 4));
        assert_eq!(&img.bytes[..], &p[h.level_range(0).unwrap()]);
        let p = encode(&page, TexelCodec::Oct8, 0, &frames);
        let h = CompactPageHeader::decode(chunk(3), &p, p.len() as u64).unwrap();
        let img = level_image(chunk(3), &h, &p, 0, &frames).unwrap();
        assert_eq!(
            (img.width, img.height, img.format),
            (18, 12, LevelFormat::Oct16)
        );
        let back = decode_level(chunk(3), &h, &p, 0, &frames).unwrap();
        // Tile 4, texel (s, t) = (5, 2): cell (1, 1).
        let (x, y) = (6 + 5, 6 + 2);
        let at = 4 * (y * 18 + x);
        let q = [
            u16::from_le_bytes([img.bytes[at], img.bytes[at + 1]]),
            u16::from_le_bytes([img.bytes[at + 2], img.bytes[at + 3]]),
        ];
        assert!(codec::angle(oct::decode(q), back[4 * 36 + 2 * 6 + 5]) < 1e-4);
        assert!(level_image(chunk(3), &h, &p, 1, &frames).is_err());
    }
}
