//! Decoders: payload bytes to the checked types, every count, length and
//! reserved field checked against the spec before anything is allocated
//! (see the parent module for the memory bound).

use super::*;

/// What a part of a payload holds, for checks that read the payload as a
/// stream ([`super::Asset::verify`]) and must refuse what the decoders
/// refuse, with the same messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// `f32`s that must be finite, named for the message.
    Finite32(&'static str),
    /// `f16` full irradiance vectors, which must be finite.
    Finite16,
    /// Compact vectors (`f16[3]` colour, `u16[2]` direction): finite colours.
    Compact,
    /// Triangles of three `u32` indices, each below `below`.
    Indices { below: u32 },
    /// Tile addresses (`u32` page, `u32` slot): judged across chunks by
    /// the caller.
    TileAddresses,
    /// The validity bits of `n` vertices: padding bits of the last byte 0.
    Validity { n: u64 },
    /// Bytes with no rule (colours).
    Any,
}

impl Section {
    /// Bytes of one element; blocks of a stream are whole elements.
    pub fn element(self) -> usize {
        match self {
            Section::Finite32(_) => 4,
            Section::Finite16 => 2,
            Section::Compact => COMPACT_VECTOR_SIZE,
            Section::Indices { .. } => 12,
            Section::TileAddresses => 8,
            Section::Validity { .. } | Section::Any => 1,
        }
    }

    /// Checks `b`, whole elements of this section starting at payload
    /// byte `at` and element `first` of the section (`last`: whether `b`
    /// ends the section). Tile addresses are handed to `address` with
    /// their triangle.
    pub fn check(
        self,
        chunk: ChunkRef,
        at: u64,
        first: u64,
        b: &[u8],
        last: bool,
        address: &mut dyn FnMut(u64, TileAddress),
    ) -> Result<(), FormatError> {
        match self {
            Section::Finite32(what) => {
                for (i, c) in b.chunks_exact(4).enumerate() {
                    let x = le_f32(c, 0);
                    if !x.is_finite() {
                        return Err(FormatError::payload(
                            chunk,
                            at + 4 * i as u64,
                            format!("finite {what}"),
                            format!("{x}"),
                        ));
                    }
                }
            }
            Section::Finite16 => {
                for (i, c) in b.chunks_exact(2).enumerate() {
                    let x = f16::from_le_bytes([c[0], c[1]]).to_f32();
                    if !x.is_finite() {
                        return Err(FormatError::payload(
                            chunk,
                            at + 2 * i as u64,
                            "finite irradiance",
                            format!("{x}"),
                        ));
                    }
                }
            }
            Section::Compact => {
                for (i, c) in b.chunks_exact(COMPACT_VECTOR_SIZE).enumerate() {
                    let colour = [0, 2, 4].map(|o| f16::from_le_bytes([c[o], c[o + 1]]).to_f32());
                    if colour.iter().any(|x| !x.is_finite()) {
                        return Err(FormatError::payload(
                            chunk,
                            at + (i * COMPACT_VECTOR_SIZE) as u64,
                            "finite compact colour",
                            format!("{colour:?}"),
                        ));
                    }
                }
            }
            Section::Indices { below } => {
                for (i, c) in b.chunks_exact(12).enumerate() {
                    let tr = [le_u32(c, 0), le_u32(c, 4), le_u32(c, 8)];
                    if tr.iter().any(|&v| v >= below) {
                        let k = first + i as u64;
                        return Err(FormatError::payload(
                            chunk,
                            at + 12 * i as u64,
                            format!("vertex indices below {below} (triangle {k})"),
                            format!("{tr:?}"),
                        ));
                    }
                }
            }
            Section::TileAddresses => {
                for (i, c) in b.chunks_exact(8).enumerate() {
                    let a = TileAddress {
                        page: le_u32(c, 0),
                        slot: le_u32(c, 4),
                    };
                    address(first + i as u64, a);
                }
            }
            Section::Validity { n } => {
                if let (true, Some(&byte)) = (last && !n.is_multiple_of(8), b.last()) {
                    if byte >> (n % 8) != 0 {
                        return Err(FormatError::payload(
                            chunk,
                            at + b.len() as u64 - 1,
                            "validity padding bits = 0",
                            format!("0x{byte:02x}"),
                        ));
                    }
                }
            }
            Section::Any => {}
        }
        Ok(())
    }
}

/// A payload's header size and its sections in order, which together make
/// its whole length (the header decoders checked that).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub header: usize,
    pub sections: Vec<(Section, u64)>,
}

impl Layout {
    fn new(header: usize) -> Layout {
        Layout {
            header,
            sections: Vec::new(),
        }
    }

    fn push(&mut self, s: Section, bytes: u64) {
        if bytes > 0 {
            self.sections.push((s, bytes));
        }
    }
}

/// Little-endian reads at fixed payload offsets; only called after the
/// payload length has been checked to cover them.
fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn f32s(b: &[u8]) -> impl Iterator<Item = f32> + '_ {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

fn vec3s(b: &[u8]) -> Vec<[f32; 3]> {
    // Chunks of exactly 12 bytes: three f32 each, indexed.
    b.chunks_exact(12)
        .map(|c| std::array::from_fn(|k| le_f32(c, 4 * k)))
        .collect()
}

fn le_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f32x3_at(b: &[u8], at: usize) -> [f32; 3] {
    let mut v = [0.0; 3];
    for (k, x) in v.iter_mut().enumerate() {
        *x = f32::from_bits(le_u32(b, at + 4 * k));
    }
    v
}

/// Refuses a payload of `len` bytes (in memory or read as a stream) whose
/// length differs from what its counts imply.
fn need_len_of(
    chunk: ChunkRef,
    len: u64,
    expected: Option<u64>,
    counts: &str,
) -> Result<(), FormatError> {
    match expected {
        Some(e) if e == len => Ok(()),
        Some(e) => Err(FormatError::payload(
            chunk,
            0,
            format!("{e} payload bytes for {counts}"),
            format!("{len} bytes"),
        )),
        None => Err(FormatError::payload(
            chunk,
            0,
            "counts whose sizes fit in 64 bits",
            counts.to_string(),
        )),
    }
}

fn reserved_zero(chunk: ChunkRef, p: &[u8], at: usize, what: &str) -> Result<(), FormatError> {
    let v = le_u32(p, at);
    if v != 0 {
        return Err(FormatError::payload(
            chunk,
            at as u64,
            format!("{what} = 0 (reserved)"),
            format!("0x{v:x}"),
        ));
    }
    Ok(())
}

fn check_finite(chunk: ChunkRef, base: usize, v: &[f32], what: &str) -> Result<(), FormatError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(FormatError::payload(
            chunk,
            (base + 4 * i) as u64,
            format!("finite {what}"),
            format!("{}", v[i]),
        )),
    }
}

impl Metadata {
    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        serde_json::to_vec_pretty(self).map_err(|e| unwritable("metadata", e.to_string()))
    }

    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        serde_json::from_slice(p).map_err(|e| {
            FormatError::payload(
                chunk,
                0,
                "metadata JSON as in the spec",
                format!("{e} (line {}, column {})", e.line(), e.column()),
            )
        })
    }
}

impl Mesh {
    /// Checks the 16-byte header at the start of `p` against a payload of
    /// `len` bytes: `(V, T, has colours)`.
    fn header(chunk: ChunkRef, p: &[u8], len: u64) -> Result<(u32, u32, bool), FormatError> {
        FormatError::need_header(chunk, p, MESH_HEADER_SIZE)?;
        let nv = le_u32(p, 0);
        let nt = le_u32(p, 4);
        let flags = le_u32(p, 8);
        if flags & !MESH_FLAG_COLOURS != 0 {
            return Err(FormatError::payload(
                chunk,
                8,
                "mesh flags with only bit 0 defined",
                format!("0x{flags:x}"),
            ));
        }
        reserved_zero(chunk, p, 12, "mesh reserved field")?;
        let has_colours = flags & MESH_FLAG_COLOURS != 0;
        let (v, t) = (u64::from(nv), u64::from(nt));
        let per_vertex = 24 + if has_colours { 4 } else { 0 };
        let expected = (MESH_HEADER_SIZE as u64)
            .checked_add(v * per_vertex)
            .and_then(|s| s.checked_add(t * 20));
        need_len_of(
            chunk,
            len,
            expected,
            &format!("{nv} vertices, {nt} triangles"),
        )?;
        Ok((nv, nt, has_colours))
    }

    /// The payload after the header, section by section (for a check that
    /// reads it as a stream).
    pub fn layout(chunk: ChunkRef, p: &[u8], len: u64) -> Result<Layout, FormatError> {
        let (nv, nt, has_colours) = Mesh::header(chunk, p, len)?;
        let (v, t) = (u64::from(nv), u64::from(nt));
        let mut l = Layout::new(MESH_HEADER_SIZE);
        l.push(Section::Finite32("position"), 12 * v);
        l.push(Section::Finite32("normal"), 12 * v);
        if has_colours {
            l.push(Section::Any, 4 * v);
        }
        l.push(Section::Indices { below: nv }, 12 * t);
        l.push(Section::TileAddresses, 8 * t);
        Ok(l)
    }

    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        let (nv, nt, has_colours) = Mesh::header(chunk, p, p.len() as u64)?;
        // From here on, every slice below lies inside `p`: the length check
        // above is the sum of exactly these parts.
        let v = nv as usize;
        let t = nt as usize;
        let mut at = MESH_HEADER_SIZE;
        let positions = vec3s(&p[at..at + 12 * v]);
        check_finite(chunk, at, positions.as_flattened(), "position")?;
        at += 12 * v;
        let normals = vec3s(&p[at..at + 12 * v]);
        check_finite(chunk, at, normals.as_flattened(), "normal")?;
        at += 12 * v;
        let colours = if has_colours {
            let c = p[at..at + 4 * v]
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            at += 4 * v;
            Some(c)
        } else {
            None
        };
        let idx_at = at;
        let triangles: Vec<[u32; 3]> = p[at..at + 12 * t]
            .chunks_exact(12)
            .map(|c| [le_u32(c, 0), le_u32(c, 4), le_u32(c, 8)])
            .collect();
        if let Some(k) = triangles.iter().position(|tr| tr.iter().any(|&i| i >= nv)) {
            return Err(FormatError::payload(
                chunk,
                (idx_at + 12 * k) as u64,
                format!("vertex indices below {nv} (triangle {k})"),
                format!("{:?}", triangles[k]),
            ));
        }
        at += 12 * t;
        let tiles = p[at..at + 8 * t]
            .chunks_exact(8)
            .map(|c| TileAddress {
                page: le_u32(c, 0),
                slot: le_u32(c, 4),
            })
            .collect();
        Ok(Mesh {
            positions,
            normals,
            colours,
            triangles,
            tiles,
        })
    }
}

/// The 16-byte header of a `TILE` payload, checked: what a reader learns
/// about a page before it reads (or allocates) any texel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TilePageHeader {
    pub page: u32,
    /// Tile edge length R in texels (`>= 1`).
    pub resolution: u16,
    pub tile_count: u32,
}

impl TilePageHeader {
    /// Texels of the page, `N R^2`: below 2^64, since `N < 2^32` and
    /// `R^2 < 2^32`.
    pub fn texels(&self) -> u64 {
        u64::from(self.tile_count) * u64::from(self.resolution) * u64::from(self.resolution)
    }

    /// Checks the header at the start of `p` (at least its first 16 bytes)
    /// against a payload of `payload_len` bytes, the length the TOC
    /// declares: page id, resolution, texel format, reserved field, and
    /// `payload_len = 16 + 4 N R^2`.
    pub fn decode(chunk: ChunkRef, p: &[u8], payload_len: u64) -> Result<Self, FormatError> {
        FormatError::need_header(chunk, p, TILE_HEADER_SIZE)?;
        let page = le_u32(p, 0);
        if page != chunk.ident {
            return Err(FormatError::payload(
                chunk,
                0,
                format!("page id {} (the TOC ident)", chunk.ident),
                page.to_string(),
            ));
        }
        let r = le_u16(p, 4);
        if r == 0 {
            return Err(FormatError::payload(chunk, 4, "tile resolution >= 1", "0"));
        }
        let format = le_u16(p, 6);
        if format != TEXEL_OCT16 {
            return Err(FormatError::payload(
                chunk,
                6,
                "texel format 1 (octahedral 2 x u16)",
                format.to_string(),
            ));
        }
        let count = le_u32(p, 8);
        reserved_zero(chunk, p, 12, "tile page reserved field")?;
        let h = TilePageHeader {
            page,
            resolution: r,
            tile_count: count,
        };
        let expected = h
            .texels()
            .checked_mul(4)
            .and_then(|b| b.checked_add(TILE_HEADER_SIZE as u64));
        need_len_of(
            chunk,
            payload_len,
            expected,
            &format!("{count} tiles of {r}x{r}"),
        )?;
        Ok(h)
    }
}

impl TilePage {
    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        let h = TilePageHeader::decode(chunk, p, p.len() as u64)?;
        let texels = p[TILE_HEADER_SIZE..]
            .chunks_exact(4)
            .map(|c| [le_u16(c, 0), le_u16(c, 2)])
            .collect();
        Ok(TilePage {
            page: h.page,
            resolution: h.resolution,
            texels,
        })
    }
}

fn decode_forms(chunk: ChunkRef, p: &[u8], at: usize) -> Result<u32, FormatError> {
    let forms = le_u32(p, at);
    if forms & !FORMS_KNOWN != 0
        || forms == 0
        || forms & (FORM_FULL_F16 | FORM_FULL_F32) == (FORM_FULL_F16 | FORM_FULL_F32)
    {
        return Err(FormatError::payload(
            chunk,
            at as u64,
            "grid forms: bit 0 (f16) or bit 1 (f32), and/or bit 2 (compact), nothing else",
            format!("0x{forms:x}"),
        ));
    }
    Ok(forms)
}

/// The sections of a grid body of `n` vertices with `forms` (section 7.4).
fn grid_body_layout(l: &mut Layout, n: u64, forms: u32) {
    l.push(Section::Validity { n }, n.div_ceil(8));
    let scalars = n * FULL_SCALARS_PER_VERTEX as u64;
    if forms & FORM_FULL_F16 != 0 {
        l.push(Section::Finite16, 2 * scalars);
    } else if forms & FORM_FULL_F32 != 0 {
        l.push(Section::Finite32("irradiance"), 4 * scalars);
    }
    if forms & FORM_COMPACT != 0 {
        l.push(Section::Compact, n * 6 * COMPACT_VECTOR_SIZE as u64);
    }
}

fn decode_grid_body(
    chunk: ChunkRef,
    p: &[u8],
    start: usize,
    n: usize,
    forms: u32,
) -> Result<GridData, FormatError> {
    let mut at = start;
    let vbytes = n.div_ceil(8);
    let bits = &p[at..at + vbytes];
    let valid: Vec<bool> = (0..n).map(|i| bits[i / 8] & (1 << (i % 8)) != 0).collect();
    if !n.is_multiple_of(8) {
        let last = bits[vbytes - 1];
        if last >> (n % 8) != 0 {
            return Err(FormatError::payload(
                chunk,
                (at + vbytes - 1) as u64,
                "validity padding bits = 0",
                format!("0x{last:02x}"),
            ));
        }
    }
    at += vbytes;
    let scalars = n * FULL_SCALARS_PER_VERTEX;
    let full = if forms & FORM_FULL_F16 != 0 {
        let v: Vec<f32> = p[at..at + 2 * scalars]
            .chunks_exact(2)
            .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect();
        check_finite_f16(chunk, at, &v)?;
        at += 2 * scalars;
        Some((Precision::F16, v))
    } else if forms & FORM_FULL_F32 != 0 {
        let v: Vec<f32> = f32s(&p[at..at + 4 * scalars]).collect();
        check_finite(chunk, at, &v, "irradiance")?;
        at += 4 * scalars;
        Some((Precision::F32, v))
    } else {
        None
    };
    let compact = if forms & FORM_COMPACT != 0 {
        let c: Vec<CompactVector> = p[at..at + n * 6 * COMPACT_VECTOR_SIZE]
            .chunks_exact(COMPACT_VECTOR_SIZE)
            .map(|c| CompactVector {
                colour: [0, 2, 4].map(|o| f16::from_le_bytes([c[o], c[o + 1]]).to_f32()),
                direction: [le_u16(c, 6), le_u16(c, 8)],
            })
            .collect();
        if let Some(i) = c
            .iter()
            .position(|v| v.colour.iter().any(|x| !x.is_finite()))
        {
            return Err(FormatError::payload(
                chunk,
                (at + i * COMPACT_VECTOR_SIZE) as u64,
                "finite compact colour",
                format!("{:?}", c[i].colour),
            ));
        }
        Some(c)
    } else {
        None
    };
    Ok(GridData {
        valid,
        full,
        compact,
    })
}

fn check_finite_f16(chunk: ChunkRef, base: usize, v: &[f32]) -> Result<(), FormatError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(FormatError::payload(
            chunk,
            (base + 2 * i) as u64,
            "finite irradiance",
            format!("{}", v[i]),
        )),
    }
}

fn check_ident(chunk: ChunkRef, id: u32) -> Result<(), FormatError> {
    if id != chunk.ident {
        return Err(FormatError::payload(
            chunk,
            0,
            format!("grid id {} (the TOC ident)", chunk.ident),
            id.to_string(),
        ));
    }
    Ok(())
}

impl IrradianceGrid3 {
    /// The payload after the header, section by section (for a check that
    /// reads it as a stream); `p` holds at least the header, `len` is the
    /// payload's length.
    pub fn layout(chunk: ChunkRef, p: &[u8], len: u64) -> Result<Layout, FormatError> {
        let (_, n, forms) = IrradianceGrid3::header(chunk, p, len)?;
        let mut l = Layout::new(GRD3_HEADER_SIZE);
        grid_body_layout(&mut l, n, forms);
        Ok(l)
    }

    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        let (dims, n, forms) = IrradianceGrid3::header(chunk, p, p.len() as u64)?;
        let id = le_u32(p, 0);
        let origin = f32x3_at(p, 24);
        let spacing = f32x3_at(p, 36);
        // The payload holds `108 n` bytes or more for it (checked by the
        // header), so `n` fits in `usize`.
        let data = decode_grid_body(chunk, p, GRD3_HEADER_SIZE, n as usize, forms)?;
        Ok(IrradianceGrid3 {
            id,
            dims,
            origin,
            spacing,
            data,
        })
    }

    /// Checks the 48-byte header against a payload of `len` bytes:
    /// `(dims, n, forms)`.
    fn header(chunk: ChunkRef, p: &[u8], len: u64) -> Result<([u32; 3], u64, u32), FormatError> {
        FormatError::need_header(chunk, p, GRD3_HEADER_SIZE)?;
        let id = le_u32(p, 0);
        check_ident(chunk, id)?;
        let dims = [le_u32(p, 4), le_u32(p, 8), le_u32(p, 12)];
        let forms = decode_forms(chunk, p, 16)?;
        reserved_zero(chunk, p, 20, "grid reserved field")?;
        let origin = f32x3_at(p, 24);
        let spacing = f32x3_at(p, 36);
        check_finite(
            chunk,
            24,
            &[origin, spacing].concat(),
            "grid origin and spacing",
        )?;
        // `nx ny nz` can pass 2^64 (spec section 7.5): refused for that.
        let n = dims
            .iter()
            .try_fold(1u64, |a, &d| a.checked_mul(u64::from(d)))
            .ok_or_else(|| {
                FormatError::payload(
                    chunk,
                    4,
                    "grid dimensions whose vertex count fits in 64 bits",
                    format!("{} x {} x {}", dims[0], dims[1], dims[2]),
                )
            })?;
        let expected = Some(n)
            .and_then(|n| body_size(n, forms))
            .and_then(|b| b.checked_add(GRD3_HEADER_SIZE as u64));
        need_len_of(
            chunk,
            len,
            expected,
            &format!(
                "a {}x{}x{} grid, forms 0x{forms:x}",
                dims[0], dims[1], dims[2]
            ),
        )?;
        Ok((dims, n, forms))
    }
}

impl IrradianceGrid2 {
    /// The payload after the header, section by section (for a check that
    /// reads it as a stream).
    pub fn layout(chunk: ChunkRef, p: &[u8], len: u64) -> Result<Layout, FormatError> {
        let (_, n, forms) = IrradianceGrid2::header(chunk, p, len)?;
        let mut l = Layout::new(GRD2_HEADER_SIZE);
        grid_body_layout(&mut l, n, forms);
        Ok(l)
    }

    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        let (dims, n, forms) = IrradianceGrid2::header(chunk, p, p.len() as u64)?;
        let id = le_u32(p, 0);
        let origin = f32x3_at(p, 16);
        let axis_u = f32x3_at(p, 28);
        let axis_v = f32x3_at(p, 40);
        let normal = f32x3_at(p, 52);
        let spacing = [f32::from_bits(le_u32(p, 64)), f32::from_bits(le_u32(p, 68))];
        let data = decode_grid_body(chunk, p, GRD2_HEADER_SIZE, n as usize, forms)?;
        Ok(IrradianceGrid2 {
            id,
            dims,
            origin,
            axis_u,
            axis_v,
            normal,
            spacing,
            data,
        })
    }

    /// Checks the 72-byte header against a payload of `len` bytes:
    /// `(dims, n, forms)`.
    fn header(chunk: ChunkRef, p: &[u8], len: u64) -> Result<([u32; 2], u64, u32), FormatError> {
        FormatError::need_header(chunk, p, GRD2_HEADER_SIZE)?;
        let id = le_u32(p, 0);
        check_ident(chunk, id)?;
        let dims = [le_u32(p, 4), le_u32(p, 8)];
        let forms = decode_forms(chunk, p, 12)?;
        let origin = f32x3_at(p, 16);
        let axis_u = f32x3_at(p, 28);
        let axis_v = f32x3_at(p, 40);
        let normal = f32x3_at(p, 52);
        let spacing = [f32::from_bits(le_u32(p, 64)), f32::from_bits(le_u32(p, 68))];
        check_finite(
            chunk,
            16,
            &[origin, axis_u, axis_v, normal].concat(),
            "plane frame",
        )?;
        check_finite(chunk, 64, &spacing, "grid spacing")?;
        let n = u64::from(dims[0]) * u64::from(dims[1]);
        let expected = body_size(n, forms).and_then(|b| b.checked_add(GRD2_HEADER_SIZE as u64));
        need_len_of(
            chunk,
            len,
            expected,
            &format!("a {}x{} grid, forms 0x{forms:x}", dims[0], dims[1]),
        )?;
        Ok((dims, n, forms))
    }
}

impl Preview {
    pub fn decode(chunk: ChunkRef, p: &[u8]) -> Result<Self, FormatError> {
        if !p.starts_with(&PNG_SIGNATURE) {
            return Err(FormatError::payload(
                chunk,
                0,
                "a PNG file (signature 89 50 4e 47 0d 0a 1a 0a)",
                crate::error::show_bytes(p, 8),
            ));
        }
        Ok(Preview { png: p.to_vec() })
    }
}
