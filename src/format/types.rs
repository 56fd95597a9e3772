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
//! these types; `format-spec/ivga.md` is the authority on their bytes. The
//! types are here, their encoders in `types/encode.rs`, their decoders
//! (and the payload layouts `verify` walks) in `types/decode.rs`.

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

// Shared by the encoders and the decoders.

fn unwritable(what: &str, why: impl Into<String>) -> FormatError {
    FormatError::Unwritable {
        what: what.into(),
        why: why.into(),
    }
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

mod decode;
mod encode;

pub use decode::*;
