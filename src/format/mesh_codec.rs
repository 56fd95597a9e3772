//! The compact mesh (`MSHC`, format 1.2): a [`Mesh`] to and from
//! quantised positions and OCT16 normals in one meshoptimizer vertex
//! stream, meshoptimizer's index codec, and tile addresses as varints
//! (spec section 7.8).
//!
//! Input of [`encode`]: a checked mesh and the quantisation step (file
//! units); output: the payload bytes. The vertices are permuted into the
//! order of their first use (meshoptimizer's vertex-fetch order, unused
//! vertices last, in their old order) but the triangle order is kept,
//! because the tile pages are laid out in it. Input of [`decode`]: one
//! decompressed payload and a cap on the decoded size; output: the same
//! `Mesh` type `MESH` gives, positions dequantised relative to the origin.
//! Memory: the payload plus the decoded arrays, `V x 16` bytes of records,
//! `T x 12` of indices and the mesh itself (`V x 28 + T x 20`, `+ V x 4`
//! with colours); [`decode`] refuses counts whose decoded size exceeds the
//! cap before it allocates. No threads.
//!
//! meshoptimizer's decoders are safe on untrusted input but may give
//! garbage; every decoded index is checked below `V` and every position
//! finite after decoding, as the spec asks.

use super::error::{ChunkRef, FormatError};
use super::oct;
use super::raw::*;
use super::types::{Mesh, TileAddress};

/// The header fields of an `MSHC` payload (spec table 7.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompactHeader {
    pub vertices: u32,
    pub triangles: u32,
    pub flags: u32,
    /// Grid minimum relative to the metadata origin.
    pub minimum: [f32; 3],
    /// Grid step in file units.
    pub step: f32,
    /// Byte lengths of the vertex, colour, index and tile streams.
    pub lengths: [u32; 4],
}

fn unwritable(why: impl Into<String>) -> FormatError {
    FormatError::Unwritable {
        what: "compact mesh".into(),
        why: why.into(),
    }
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn zigzag(d: i64) -> u64 {
    ((d << 1) ^ (d >> 63)) as u64
}

fn unzigzag(z: u64) -> i64 {
    (z >> 1) as i64 ^ -((z & 1) as i64)
}

fn put_varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8 & 0x7f) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

/// The dequantised coordinate: `minimum + f32(q) x step`, each operation
/// rounded to binary32 (the spec's rule, so that readers agree bit for bit).
fn dequantise(minimum: f32, q: u32, step: f32) -> f32 {
    minimum + (q as f32) * step
}

/// The largest position error a step gives: half a step on each axis.
pub fn max_error(step: f32) -> f32 {
    step * 3f32.sqrt() / 2.0
}

/// Encodes `m` as an `MSHC` payload on a grid of `step` file units. The
/// caller has checked `m` as [`Mesh::encode`] does (this repeats the
/// checks that guard the codec).
pub fn encode(m: &Mesh, step: f32) -> Result<Vec<u8>, FormatError> {
    // The float layout's checks (counts, lengths, indices) come first.
    m.encode()?;
    if !(step.is_finite() && step > 0.0) {
        return Err(unwritable(format!(
            "quantisation step {step} is not positive and finite"
        )));
    }
    let v = m.positions.len();
    let t = m.triangles.len();
    let mut minimum = [f32::MAX; 3];
    for p in &m.positions {
        for k in 0..3 {
            minimum[k] = minimum[k].min(p[k]);
        }
    }
    if v == 0 {
        minimum = [0.0; 3];
    }
    // Vertex-fetch order: first use by the triangles, in triangle order.
    let mut new_of = vec![u32::MAX; v];
    let mut order = Vec::with_capacity(v);
    for i in m.triangles.iter().flatten() {
        let i = *i as usize;
        if new_of[i] == u32::MAX {
            new_of[i] = order.len() as u32;
            order.push(i);
        }
    }
    for (i, n) in new_of.iter_mut().enumerate() {
        if *n == u32::MAX {
            *n = order.len() as u32;
            order.push(i);
        }
    }
    let mut records = Vec::with_capacity(v);
    for &i in &order {
        let p = m.positions[i];
        let mut r = [0u32; 4];
        for k in 0..3 {
            let q = ((p[k] - minimum[k]) / step).round();
            if !(0.0..=u32::MAX as f32).contains(&q) {
                return Err(unwritable(format!(
                    "vertex {i} is {q} steps from the grid minimum (at most 2^32 - 1)"
                )));
            }
            r[k] = q as u32;
        }
        let n = oct::encode(m.normals[i]);
        r[3] = u32::from(n[0]) | u32::from(n[1]) << 16;
        records.push(r);
    }
    let codec_err = |e: meshopt::Error| unwritable(format!("meshoptimizer: {e}"));
    // Vertex codec version 0: the bitstream EXT_meshopt_compression specifies.
    let vertex_stream =
        meshopt::encode_vertex_buffer_level(&records, 2, Some(MSHC_VERTEX_CODEC_VERSION))
            .map_err(codec_err)?;
    let colour_stream = match &m.colours {
        Some(c) => {
            let c: Vec<[u8; 4]> = order.iter().map(|&i| c[i]).collect();
            meshopt::encode_vertex_buffer_level(&c, 2, Some(MSHC_VERTEX_CODEC_VERSION))
                .map_err(codec_err)?
        }
        None => Vec::new(),
    };
    let indices: Vec<u32> = m
        .triangles
        .iter()
        .flatten()
        .map(|&i| new_of[i as usize])
        .collect();
    let index_stream = meshopt::encode_index_buffer(&indices, v).map_err(codec_err)?;
    if index_stream.first() != Some(&MSHC_INDEX_HEADER) {
        return Err(unwritable(
            "meshoptimizer wrote an index codec other than version 1",
        ));
    }
    // The index codec may rotate a triangle's corners (keeping its
    // winding); the tile's corner order must survive, so each triangle
    // stores the rotation that restores it.
    let decoded: Vec<u32> =
        meshopt::decode_index_buffer(&index_stream, indices.len()).map_err(codec_err)?;
    let mut rotations = Vec::with_capacity(t);
    for (k, (o, d)) in indices
        .chunks_exact(3)
        .zip(decoded.chunks_exact(3))
        .enumerate()
    {
        let r = (0..3)
            .find(|&r| (0..3).all(|j| o[j] == d[(r + j) % 3]))
            .ok_or_else(|| unwritable(format!("triangle {k} did not survive the index codec")))?;
        rotations.push(r as u64);
    }
    let implied = implied_slots(&m.tiles);
    let mut tile_stream = Vec::with_capacity(t);
    let (mut prev_page, mut prev_slot) = (0i64, 0i64);
    for (a, r) in m.tiles.iter().zip(rotations) {
        let (p, s) = (i64::from(a.page), i64::from(a.slot));
        put_varint(&mut tile_stream, 3 * zigzag(p - prev_page) + r);
        if !implied {
            put_varint(&mut tile_stream, zigzag(s - prev_slot));
        }
        (prev_page, prev_slot) = (p, s);
    }
    let mut flags = 0;
    if m.colours.is_some() {
        flags |= MSHC_FLAG_COLOURS;
    }
    if implied {
        flags |= MSHC_FLAG_IMPLIED_SLOTS;
    }
    let mut lengths = [0u32; 4];
    for (l, s) in
        lengths
            .iter_mut()
            .zip([&vertex_stream, &colour_stream, &index_stream, &tile_stream])
    {
        *l = u32::try_from(s.len()).map_err(|_| unwritable("a stream exceeds 2^32 - 1 bytes"))?;
    }
    let mut out =
        Vec::with_capacity(MSHC_HEADER_SIZE + lengths.iter().map(|&l| l as usize).sum::<usize>());
    for x in [v as u32, t as u32, flags, 0] {
        out.extend_from_slice(&x.to_le_bytes());
    }
    for x in minimum.iter().chain([&step]) {
        out.extend_from_slice(&x.to_le_bytes());
    }
    for l in lengths {
        out.extend_from_slice(&l.to_le_bytes());
    }
    for s in [vertex_stream, colour_stream, index_stream, tile_stream] {
        out.extend_from_slice(&s);
    }
    Ok(out)
}

/// Whether every page's slots are given in triangle order (slot = number
/// of earlier triangles on the same page) and every triangle without a
/// tile has slot `0xFFFF_FFFF`: then only pages are stored.
fn implied_slots(tiles: &[TileAddress]) -> bool {
    let mut next = std::collections::HashMap::new();
    tiles.iter().all(|a| {
        if a.page == u32::MAX {
            return a.slot == u32::MAX;
        }
        let n = next.entry(a.page).or_insert(0u32);
        let ok = a.slot == *n;
        *n += 1;
        ok
    })
}

/// Checks the 48-byte header against a payload of `len` bytes and a cap
/// on the decoded size, before anything is allocated.
pub fn header(
    chunk: ChunkRef,
    p: &[u8],
    len: u64,
    max_decoded: u64,
) -> Result<CompactHeader, FormatError> {
    FormatError::need_header(chunk, p, MSHC_HEADER_SIZE)?;
    let h = CompactHeader {
        vertices: le_u32(p, 0),
        triangles: le_u32(p, 4),
        flags: le_u32(p, 8),
        minimum: [16, 20, 24].map(|o| f32::from_bits(le_u32(p, o))),
        step: f32::from_bits(le_u32(p, 28)),
        lengths: [32, 36, 40, 44].map(|o| le_u32(p, o)),
    };
    if h.flags & !(MSHC_FLAG_COLOURS | MSHC_FLAG_IMPLIED_SLOTS) != 0 {
        return Err(FormatError::payload(
            chunk,
            8,
            "compact mesh flags with only bits 0 and 1 defined",
            format!("0x{:x}", h.flags),
        ));
    }
    let reserved = le_u32(p, 12);
    if reserved != 0 {
        return Err(FormatError::payload(
            chunk,
            12,
            "compact mesh reserved field = 0 (reserved)",
            format!("0x{reserved:x}"),
        ));
    }
    if !h.minimum.iter().all(|x| x.is_finite()) {
        return Err(FormatError::payload(
            chunk,
            16,
            "a finite grid minimum",
            format!("{:?}", h.minimum),
        ));
    }
    if !(h.step.is_finite() && h.step > 0.0) {
        return Err(FormatError::payload(
            chunk,
            28,
            "a positive finite grid step",
            h.step.to_string(),
        ));
    }
    let has_colours = h.flags & MSHC_FLAG_COLOURS != 0;
    if !has_colours && h.lengths[1] != 0 {
        return Err(FormatError::payload(
            chunk,
            36,
            "colour stream length 0 without colours",
            h.lengths[1].to_string(),
        ));
    }
    let expected = MSHC_HEADER_SIZE as u64 + h.lengths.iter().map(|&l| u64::from(l)).sum::<u64>();
    if expected != len {
        return Err(FormatError::payload(
            chunk,
            0,
            format!(
                "{expected} payload bytes for a 48-byte header and streams of {:?} bytes",
                h.lengths
            ),
            format!("{len} bytes"),
        ));
    }
    let (v, t) = (u64::from(h.vertices), u64::from(h.triangles));
    // What the decoded mesh and the decoders' buffers take (records of 16
    // bytes, indices, the mesh): refused above the cap, so that a small
    // file cannot make the reader allocate without bound.
    let decoded = v * (16 + 28 + if has_colours { 8 } else { 0 }) + t * (12 + 12 + 8);
    if decoded > max_decoded {
        return Err(FormatError::TooLarge {
            what: format!("{chunk}: decoded compact mesh of {v} vertices and {t} triangles"),
            claimed: decoded,
            limit: max_decoded,
        });
    }
    // Lower bounds of the codecs: the index codec writes one code byte a
    // triangle plus its 1-byte header and 16-byte table; a tile address is
    // at least one varint byte.
    if u64::from(h.lengths[2]) < 17 + t {
        return Err(FormatError::payload(
            chunk,
            40,
            format!(
                "an index stream of at least {} bytes for {t} triangles",
                17 + t
            ),
            h.lengths[2].to_string(),
        ));
    }
    if u64::from(h.lengths[3]) < t {
        return Err(FormatError::payload(
            chunk,
            44,
            format!("a tile stream of at least {t} bytes for {t} triangles"),
            h.lengths[3].to_string(),
        ));
    }
    Ok(h)
}

/// Decodes an `MSHC` payload into a [`Mesh`], refusing decoded sizes above
/// `max_decoded` bytes before it allocates.
pub fn decode(chunk: ChunkRef, p: &[u8], max_decoded: u64) -> Result<Mesh, FormatError> {
    let h = header(chunk, p, p.len() as u64, max_decoded)?;
    let v = h.vertices as usize;
    let t = h.triangles as usize;
    let mut at = MSHC_HEADER_SIZE;
    let mut starts = [0usize; 4];
    for (s, &l) in starts.iter_mut().zip(&h.lengths) {
        *s = at;
        at += l as usize;
    }
    let stream = |k: usize| &p[starts[k]..starts[k] + h.lengths[k] as usize];
    let codec = |k: usize, what: &'static str| {
        let s = starts[k] as u64;
        move |e: meshopt::Error| {
            FormatError::payload(
                chunk,
                s,
                format!("a {what} meshoptimizer can decode"),
                e.to_string(),
            )
        }
    };
    let vertex_header = |k: usize| -> Result<(), FormatError> {
        match stream(k).first() {
            Some(&b) if b == MSHC_VERTEX_HEADER => Ok(()),
            b => Err(FormatError::payload(
                chunk,
                starts[k] as u64,
                format!("vertex codec version 0 (header byte 0x{MSHC_VERTEX_HEADER:02x})"),
                format!("{b:?}"),
            )),
        }
    };
    vertex_header(0)?;
    let records: Vec<[u32; 4]> =
        meshopt::decode_vertex_buffer(stream(0), v).map_err(codec(0, "vertex stream"))?;
    let colours = if h.flags & MSHC_FLAG_COLOURS != 0 {
        vertex_header(1)?;
        Some(
            meshopt::decode_vertex_buffer::<[u8; 4]>(stream(1), v)
                .map_err(codec(1, "colour stream"))?,
        )
    } else {
        None
    };
    if stream(2).first() != Some(&MSHC_INDEX_HEADER) {
        return Err(FormatError::payload(
            chunk,
            starts[2] as u64,
            format!("index codec version 1 (header byte 0x{MSHC_INDEX_HEADER:02x})"),
            format!("{:?}", stream(2).first()),
        ));
    }
    let indices: Vec<u32> =
        meshopt::decode_index_buffer(stream(2), 3 * t).map_err(codec(2, "index stream"))?;
    let mut positions = Vec::with_capacity(v);
    let mut normals = Vec::with_capacity(v);
    for (i, r) in records.iter().enumerate() {
        let pos: [f32; 3] = std::array::from_fn(|k| dequantise(h.minimum[k], r[k], h.step));
        if !pos.iter().all(|x| x.is_finite()) {
            return Err(FormatError::payload(
                chunk,
                starts[0] as u64,
                format!("finite position (vertex {i})"),
                format!("{pos:?}"),
            ));
        }
        positions.push(pos);
        normals.push(oct::decode([r[3] as u16, (r[3] >> 16) as u16]));
    }
    // The tile stream: per triangle a varint 3 x zigzag(page delta) +
    // rotation, and without implied slots a varint zigzag(slot delta).
    let tiles_at = starts[3];
    let ts = stream(3);
    let mut pos = 0usize;
    let implied = h.flags & MSHC_FLAG_IMPLIED_SLOTS != 0;
    let mut triangles = Vec::with_capacity(t);
    let mut tiles = Vec::with_capacity(t);
    let mut next_slot = std::collections::HashMap::new();
    let (mut page, mut slot) = (0i64, 0i64);
    for (k, d) in indices.chunks_exact(3).enumerate() {
        let at = (tiles_at + pos) as u64;
        let x = varint(chunk, ts, tiles_at, &mut pos, "page")?;
        let r = (x % 3) as usize;
        page += unzigzag(x / 3);
        if implied {
            slot = if page == i64::from(u32::MAX) {
                i64::from(u32::MAX)
            } else {
                let n = next_slot.entry(page).or_insert(0i64);
                *n += 1;
                *n - 1
            };
        } else {
            slot += unzigzag(varint(chunk, ts, tiles_at, &mut pos, "slot")?);
        }
        let (Ok(pg), Ok(sl)) = (u32::try_from(page), u32::try_from(slot)) else {
            return Err(FormatError::payload(
                chunk,
                at,
                format!("triangle {k}'s page and slot in 0..2^32"),
                format!("page {page} slot {slot}"),
            ));
        };
        let tr = [d[r], d[(r + 1) % 3], d[(r + 2) % 3]];
        if tr.iter().any(|&i| i >= h.vertices) {
            return Err(FormatError::payload(
                chunk,
                starts[2] as u64,
                format!("vertex indices below {} (triangle {k})", h.vertices),
                format!("{tr:?}"),
            ));
        }
        triangles.push(tr);
        tiles.push(TileAddress { page: pg, slot: sl });
    }
    if pos != ts.len() {
        return Err(FormatError::payload(
            chunk,
            (tiles_at + pos) as u64,
            format!("the tile stream to end after {t} triangles"),
            format!("{} more bytes", ts.len() - pos),
        ));
    }
    Ok(Mesh {
        positions,
        normals,
        colours,
        triangles,
        tiles,
    })
}

/// One LEB128 varint of the tile stream `ts` (at payload offset `base`)
/// at `*pos`, at most [`MSHC_VARINT_MAX_BYTES`] long.
fn varint(
    chunk: ChunkRef,
    ts: &[u8],
    base: usize,
    pos: &mut usize,
    what: &str,
) -> Result<u64, FormatError> {
    let mut x = 0u64;
    for k in 0..MSHC_VARINT_MAX_BYTES {
        let Some(&b) = ts.get(*pos) else {
            return Err(FormatError::payload(
                chunk,
                (base + *pos) as u64,
                format!("a varint ({what})"),
                "the end of the tile stream",
            ));
        };
        *pos += 1;
        x |= u64::from(b & 0x7f) << (7 * k);
        if b & 0x80 == 0 {
            return Ok(x);
        }
    }
    Err(FormatError::payload(
        chunk,
        (base + *pos) as u64,
        format!("a varint of at most {MSHC_VARINT_MAX_BYTES} bytes ({what})"),
        "a longer one",
    ))
}
