//! The checked layer: what the chunks mean, as Rust types, with the
//! encoders that turn them into payload bytes and the decoders that turn
//! payload bytes back into them while checking every count and reserved
//! field against the spec.
//!
//! Input of a decoder: one decompressed, checksum-verified payload; output:
//! the typed value. A decoder first computes the exact payload length its
//! header counts imply (in `u64`, overflow-checked) and refuses any other
//! length, so the arrays it then allocates are never larger than the bytes
//! actually present: memory is at most 2 x the payload size (the payload
//! and the decoded arrays, f16 widened to f32 doubling at most). No threads.
//!
//! The simplification, bake, light and render stages produce and consume
//! these types; `format-spec/ivga.md` is the authority on their bytes.

use half::f16;
use serde::{Deserialize, Serialize};

use super::error::{ChunkRef, FormatError};
use super::oct;
use super::raw::*;

/// The metadata chunk (`META`): JSON, UTF-8. Unknown keys are ignored so
/// that a later minor version can add keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Name and version of the writer, e.g. `"ivga 0.1.0"`.
    pub tool_version: String,
    /// Length unit of every coordinate in the file, e.g. `"m"` or `"mm"`.
    pub units: String,
    /// Absolute position that every stored `f32` position is relative to.
    pub origin: [f64; 3],
    /// Absolute axis-aligned bounds of the object.
    pub bounds: Bounds,
    /// The scans this asset was built from.
    #[serde(default)]
    pub sources: Vec<SourceFile>,
    /// Every build parameter, as the build stage recorded it.
    #[serde(default)]
    pub params: serde_json::Value,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Bounds {
    /// Grows the bounds to hold every position (relative to `origin`, as
    /// the mesh stores them): spec section 7.1 has `bounds` contain
    /// everything the asset holds, and a simplified mesh's vertices lie
    /// outside its scan's points by up to a fraction of a cell (0.76 mm on
    /// the statue, 2.0 mm on the bas-relief), where a viewer culling by the
    /// bounds would clip it. `origin + f64(p)` is exact in f64 for the
    /// magnitudes of real scans, and JSON keeps every f64 exactly.
    pub fn include(&mut self, origin: [f64; 3], positions: &[[f32; 3]]) {
        for p in positions {
            for a in 0..3 {
                let x = origin[a] + f64::from(p[a]);
                if x.is_finite() {
                    self.min[a] = self.min[a].min(x);
                    self.max[a] = self.max[a].max(x);
                }
            }
        }
    }

    /// Whether `origin + p` lies inside, for every position.
    pub fn contains_all(&self, origin: [f64; 3], positions: &[[f32; 3]]) -> bool {
        positions.iter().all(|p| {
            (0..3).all(|a| {
                let x = origin[a] + f64::from(p[a]);
                self.min[a] <= x && x <= self.max[a]
            })
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceFile {
    pub path: String,
    pub bytes: u64,
    /// `"xxh3-64:"` followed by 16 lowercase hex digits of the file's bytes.
    pub hash: String,
}

/// Which triangle tile a triangle's normal map lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TileAddress {
    /// Ident of the `TILE` chunk (its page id).
    pub page: u32,
    /// Index of the tile inside that page.
    pub slot: u32,
}

impl TileAddress {
    /// A triangle without a tile (page `0xFFFF_FFFF`).
    pub const NONE: TileAddress = TileAddress {
        page: u32::MAX,
        slot: u32::MAX,
    };
}

/// The low-resolution mesh (`MESH`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Vertex positions relative to [`Metadata::origin`].
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Optional per-vertex RGBA8 colours (sRGB, straight alpha).
    pub colours: Option<Vec<[u8; 4]>>,
    /// Counter-clockwise triangles seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// One address per triangle.
    pub tiles: Vec<TileAddress>,
}

/// One page of triangle normal-map tiles (`TILE`).
///
/// Texel `(s, t)` of tile `k` is `texels[(k * R + t) * R + s]`; its centre
/// lies at tile coordinates `((s + 0.5) / R, (t + 0.5) / R)`. A triangle
/// `(v0, v1, v2)` covers the half `u + v <= 1` of the tile, the point
/// `(u, v)` being `v0 + u (v1 - v0) + v (v2 - v0)`.
#[derive(Debug, Clone, PartialEq)]
pub struct TilePage {
    pub page: u32,
    /// Tile edge length R in texels.
    pub resolution: u16,
    /// Octahedral-encoded unit normals ([`oct`]), `tile_count * R * R` of them.
    pub texels: Vec<[u16; 2]>,
}

impl TilePage {
    pub fn tile_count(&self) -> usize {
        let r = usize::from(self.resolution);
        self.texels.len().checked_div(r * r).unwrap_or(0)
    }

    /// The `R * R` texels of one tile, row by row.
    pub fn tile(&self, slot: usize) -> Option<&[[u16; 2]]> {
        let r2 = usize::from(self.resolution).pow(2);
        let start = slot.checked_mul(r2)?;
        self.texels.get(start..start.checked_add(r2)?)
    }

    /// The decoded normal at texel `(s, t)` of a tile.
    pub fn normal(&self, slot: usize, s: usize, t: usize) -> Option<[f32; 3]> {
        let r = usize::from(self.resolution);
        if s >= r || t >= r {
            return None;
        }
        self.tile(slot)?.get(t * r + s).map(|&q| oct::decode(q))
    }
}

/// Storage precision of the full irradiance vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Precision {
    F16,
    F32,
}

/// The six directions of an irradiance vector grid vertex, in storage order.
pub const DIRECTIONS: [[f32; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

/// One compact irradiance vector: the three colour channels share one
/// direction, `v_c ~= colour[c] * direction` (spec section "Compact form").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompactVector {
    /// Signed magnitudes per channel, exactly representable in `f16`.
    pub colour: [f32; 3],
    /// Octahedral unit direction.
    pub direction: [u16; 2],
}

impl CompactVector {
    /// Compresses the three RGB irradiance vectors of one direction: the
    /// shared direction is that of their sum (the luminance-neutral mean),
    /// and each colour is the projection of its vector on it, which is the
    /// least-squares choice of `colour[c]` for that direction.
    pub fn from_rgb_vectors(v: [[f32; 3]; 3]) -> Self {
        let s = [
            v[0][0] + v[1][0] + v[2][0],
            v[0][1] + v[1][1] + v[2][1],
            v[0][2] + v[1][2] + v[2][2],
        ];
        let direction = oct::encode(s);
        let d = oct::decode(direction);
        let colour = v.map(|c| {
            let p = c[0] * d[0] + c[1] * d[1] + c[2] * d[2];
            f16::from_f32(p).to_f32()
        });
        CompactVector { colour, direction }
    }

    /// The three RGB vectors this compact vector stands for.
    pub fn to_rgb_vectors(&self) -> [[f32; 3]; 3] {
        let d = oct::decode(self.direction);
        self.colour.map(|c| [c * d[0], c * d[1], c * d[2]])
    }
}

/// What a grid stores per vertex: validity and at least one vector form.
#[derive(Debug, Clone, PartialEq)]
pub struct GridData {
    /// Per vertex: whether the light stage computed its vectors (a vertex
    /// inside the object or unreached is invalid and must not be
    /// interpolated from).
    pub valid: Vec<bool>,
    /// Full vectors, `vertex * 54 + direction * 9 + channel * 3 + axis`.
    pub full: Option<(Precision, Vec<f32>)>,
    /// Compact vectors, `vertex * 6 + direction`.
    pub compact: Option<Vec<CompactVector>>,
}

impl GridData {
    /// The full vectors of one vertex and direction, `[channel][axis]`.
    pub fn full_vectors(&self, vertex: usize, direction: usize) -> Option<[[f32; 3]; 3]> {
        let (_, v) = self.full.as_ref()?;
        if direction >= 6 {
            return None;
        }
        let base = vertex.checked_mul(FULL_SCALARS_PER_VERTEX)? + direction * 9;
        let s = v.get(base..base.checked_add(9)?)?;
        Some([[s[0], s[1], s[2]], [s[3], s[4], s[5]], [s[6], s[7], s[8]]])
    }

    /// Fills the compact form from the full one, which must be there with
    /// one vertex's vectors per validity flag (a compact form of zeros in
    /// place of missing vectors would be silently wrong).
    pub fn derive_compact(&mut self) -> Result<(), FormatError> {
        let n = self.valid.len();
        let Some((_, v)) = &self.full else {
            return Err(unwritable(
                "compact vectors",
                "no full vectors to derive them from",
            ));
        };
        if v.len() != n * FULL_SCALARS_PER_VERTEX {
            return Err(unwritable(
                "compact vectors",
                format!("{} full scalars for {n} vertices", v.len()),
            ));
        }
        let compact = v
            .chunks_exact(9)
            .map(|s| {
                CompactVector::from_rgb_vectors([
                    [s[0], s[1], s[2]],
                    [s[3], s[4], s[5]],
                    [s[6], s[7], s[8]],
                ])
            })
            .collect();
        self.compact = Some(compact);
        Ok(())
    }

    fn forms(&self) -> u32 {
        let full = match self.full {
            Some((Precision::F16, _)) => FORM_FULL_F16,
            Some((Precision::F32, _)) => FORM_FULL_F32,
            None => 0,
        };
        full | if self.compact.is_some() {
            FORM_COMPACT
        } else {
            0
        }
    }
}

/// A 3D irradiance vector grid (`GRD3`). Vertex `(i, j, k)` sits at
/// `origin + (i, j, k) * spacing` and has index `i + nx (j + ny k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct IrradianceGrid3 {
    pub id: u32,
    pub dims: [u32; 3],
    /// Relative to [`Metadata::origin`].
    pub origin: [f32; 3],
    pub spacing: [f32; 3],
    pub data: GridData,
}

/// A 2D irradiance vector grid for a quasi-planar object (`GRD2`). Vertex
/// `(i, j)` sits at `origin + i spacing[0] axis_u + j spacing[1] axis_v`
/// and has index `i + nu j`; its six directions are `+u, -u, +v, -v, +n, -n`.
#[derive(Debug, Clone, PartialEq)]
pub struct IrradianceGrid2 {
    pub id: u32,
    pub dims: [u32; 2],
    pub origin: [f32; 3],
    pub axis_u: [f32; 3],
    pub axis_v: [f32; 3],
    pub normal: [f32; 3],
    pub spacing: [f32; 2],
    pub data: GridData,
}

/// An optional preview picture (`PREV`): a complete PNG file.
#[derive(Debug, Clone, PartialEq)]
pub struct Preview {
    pub png: Vec<u8>,
}

// ---------------------------------------------------------------- encoding

fn unwritable(what: &str, why: impl Into<String>) -> FormatError {
    FormatError::Unwritable {
        what: what.into(),
        why: why.into(),
    }
}

fn count_u32(what: &str, n: usize) -> Result<u32, FormatError> {
    u32::try_from(n).map_err(|_| unwritable(what, format!("{n} items exceed 2^32 - 1")))
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

impl Mesh {
    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let v = self.positions.len();
        let nv = count_u32("mesh vertices", v)?;
        let nt = count_u32("mesh triangles", self.triangles.len())?;
        if self.normals.len() != v {
            return Err(unwritable(
                "mesh",
                format!("{} normals for {v} vertices", self.normals.len()),
            ));
        }
        if let Some(c) = &self.colours {
            if c.len() != v {
                return Err(unwritable(
                    "mesh",
                    format!("{} colours for {v} vertices", c.len()),
                ));
            }
        }
        if self.tiles.len() != self.triangles.len() {
            return Err(unwritable(
                "mesh",
                format!("{} tile addresses for {nt} triangles", self.tiles.len()),
            ));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .position(|t| t.iter().any(|&i| i >= nv))
        {
            return Err(unwritable(
                "mesh",
                format!("triangle {t} indexes past {nv} vertices"),
            ));
        }
        let flags = if self.colours.is_some() {
            MESH_FLAG_COLOURS
        } else {
            0
        };
        let mut out = Vec::with_capacity(MESH_HEADER_SIZE + v * 28 + self.triangles.len() * 20);
        out.extend_from_slice(&nv.to_le_bytes());
        out.extend_from_slice(&nt.to_le_bytes());
        out.extend_from_slice(&flags.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        put_f32s(&mut out, self.positions.as_flattened());
        put_f32s(&mut out, self.normals.as_flattened());
        if let Some(c) = &self.colours {
            out.extend_from_slice(c.as_flattened());
        }
        for t in &self.triangles {
            for i in t {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        for a in &self.tiles {
            out.extend_from_slice(&a.page.to_le_bytes());
            out.extend_from_slice(&a.slot.to_le_bytes());
        }
        Ok(out)
    }
}

impl TilePage {
    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let r = usize::from(self.resolution);
        if r == 0 {
            return Err(unwritable("tile page", "resolution 0"));
        }
        if !self.texels.len().is_multiple_of(r * r) {
            return Err(unwritable(
                "tile page",
                format!(
                    "{} texels is not a whole number of {r}x{r} tiles",
                    self.texels.len()
                ),
            ));
        }
        let count = count_u32("tiles", self.tile_count())?;
        let mut out = Vec::with_capacity(TILE_HEADER_SIZE + self.texels.len() * 4);
        out.extend_from_slice(&self.page.to_le_bytes());
        out.extend_from_slice(&self.resolution.to_le_bytes());
        out.extend_from_slice(&TEXEL_OCT16.to_le_bytes());
        out.extend_from_slice(&count.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        for q in &self.texels {
            out.extend_from_slice(&q[0].to_le_bytes());
            out.extend_from_slice(&q[1].to_le_bytes());
        }
        Ok(out)
    }
}

fn encode_grid_body(out: &mut Vec<u8>, d: &GridData, n: u64) -> Result<(), FormatError> {
    let n = usize::try_from(n).map_err(|_| unwritable("grid", "vertex count exceeds memory"))?;
    if d.valid.len() != n {
        return Err(unwritable(
            "grid",
            format!("{} validity flags for {n} vertices", d.valid.len()),
        ));
    }
    if d.full.is_none() && d.compact.is_none() {
        return Err(unwritable("grid", "neither full nor compact vectors"));
    }
    let mut bits = vec![0u8; n.div_ceil(8)];
    for (i, _) in d.valid.iter().enumerate().filter(|(_, v)| **v) {
        bits[i / 8] |= 1 << (i % 8);
    }
    out.extend_from_slice(&bits);
    if let Some((precision, v)) = &d.full {
        if v.len() != n * FULL_SCALARS_PER_VERTEX {
            return Err(unwritable(
                "grid",
                format!("{} full scalars for {n} vertices", v.len()),
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(unwritable("grid", "non-finite irradiance"));
        }
        match precision {
            Precision::F16 => {
                for x in v {
                    out.extend_from_slice(&f16::from_f32(*x).to_le_bytes());
                }
            }
            Precision::F32 => put_f32s(out, v),
        }
    }
    if let Some(c) = &d.compact {
        if c.len() != n * 6 {
            return Err(unwritable(
                "grid",
                format!("{} compact vectors for {n} vertices", c.len()),
            ));
        }
        for cv in c {
            for x in cv.colour {
                out.extend_from_slice(&f16::from_f32(x).to_le_bytes());
            }
            out.extend_from_slice(&cv.direction[0].to_le_bytes());
            out.extend_from_slice(&cv.direction[1].to_le_bytes());
        }
    }
    Ok(())
}

fn body_size(n: u64, forms: u32) -> Option<u64> {
    let mut s = n.div_ceil(8);
    if forms & FORM_FULL_F16 != 0 {
        s = s.checked_add(n.checked_mul(FULL_SCALARS_PER_VERTEX as u64 * 2)?)?;
    }
    if forms & FORM_FULL_F32 != 0 {
        s = s.checked_add(n.checked_mul(FULL_SCALARS_PER_VERTEX as u64 * 4)?)?;
    }
    if forms & FORM_COMPACT != 0 {
        s = s.checked_add(n.checked_mul(6 * COMPACT_VECTOR_SIZE as u64)?)?;
    }
    Some(s)
}

impl IrradianceGrid3 {
    /// `nx ny nz`, saturating at `u64::MAX` (which no payload can hold).
    pub fn vertex_count(&self) -> u64 {
        self.dims
            .iter()
            .fold(1u64, |a, &d| a.saturating_mul(u64::from(d)))
    }

    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let n = self.vertex_count();
        let mut out = Vec::new();
        out.extend_from_slice(&self.id.to_le_bytes());
        for d in self.dims {
            out.extend_from_slice(&d.to_le_bytes());
        }
        out.extend_from_slice(&self.data.forms().to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        put_f32s(&mut out, &self.origin);
        put_f32s(&mut out, &self.spacing);
        encode_grid_body(&mut out, &self.data, n)?;
        Ok(out)
    }
}

impl IrradianceGrid2 {
    pub fn vertex_count(&self) -> u64 {
        u64::from(self.dims[0]) * u64::from(self.dims[1])
    }

    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let mut out = Vec::new();
        out.extend_from_slice(&self.id.to_le_bytes());
        out.extend_from_slice(&self.dims[0].to_le_bytes());
        out.extend_from_slice(&self.dims[1].to_le_bytes());
        out.extend_from_slice(&self.data.forms().to_le_bytes());
        for v in [self.origin, self.axis_u, self.axis_v, self.normal] {
            put_f32s(&mut out, &v);
        }
        put_f32s(&mut out, &self.spacing);
        encode_grid_body(&mut out, &self.data, self.vertex_count())?;
        Ok(out)
    }
}

// ---------------------------------------------------------------- decoding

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
                        return Err(payload_err(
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
                        return Err(payload_err(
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
                        return Err(payload_err(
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
                        return Err(payload_err(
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
                        return Err(payload_err(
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

fn payload_err(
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

/// Refuses a payload shorter than its fixed header.
fn need_header(chunk: ChunkRef, p: &[u8], size: usize) -> Result<(), FormatError> {
    if p.len() < size {
        return Err(payload_err(
            chunk,
            p.len() as u64,
            format!("a {size}-byte payload header"),
            format!("{} bytes", p.len()),
        ));
    }
    Ok(())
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
        Some(e) => Err(payload_err(
            chunk,
            0,
            format!("{e} payload bytes for {counts}"),
            format!("{len} bytes"),
        )),
        None => Err(payload_err(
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
        return Err(payload_err(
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
        Some(i) => Err(payload_err(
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
            payload_err(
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
        need_header(chunk, p, MESH_HEADER_SIZE)?;
        let nv = le_u32(p, 0);
        let nt = le_u32(p, 4);
        let flags = le_u32(p, 8);
        if flags & !MESH_FLAG_COLOURS != 0 {
            return Err(payload_err(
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
            return Err(payload_err(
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
        need_header(chunk, p, TILE_HEADER_SIZE)?;
        let page = le_u32(p, 0);
        if page != chunk.ident {
            return Err(payload_err(
                chunk,
                0,
                format!("page id {} (the TOC ident)", chunk.ident),
                page.to_string(),
            ));
        }
        let r = le_u16(p, 4);
        if r == 0 {
            return Err(payload_err(chunk, 4, "tile resolution >= 1", "0"));
        }
        let format = le_u16(p, 6);
        if format != TEXEL_OCT16 {
            return Err(payload_err(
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
        return Err(payload_err(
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
            return Err(payload_err(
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
            return Err(payload_err(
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
        Some(i) => Err(payload_err(
            chunk,
            (base + 2 * i) as u64,
            "finite irradiance",
            format!("{}", v[i]),
        )),
    }
}

fn check_ident(chunk: ChunkRef, id: u32) -> Result<(), FormatError> {
    if id != chunk.ident {
        return Err(payload_err(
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
        need_header(chunk, p, GRD3_HEADER_SIZE)?;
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
                payload_err(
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
        need_header(chunk, p, GRD2_HEADER_SIZE)?;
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
            return Err(payload_err(
                chunk,
                0,
                "a PNG file (signature 89 50 4e 47 0d 0a 1a 0a)",
                crate::error::show_bytes(p, 8),
            ));
        }
        Ok(Preview { png: p.to_vec() })
    }
}
