//! Texel codecs for normal-map tiles: how the normals of one page become
//! bytes, and back, in the forms the compact-assets issue compares.
//!
//! Input: a page's resolution `R`, one [`TileFrame`] per tile (its
//! triangle's vertex normals and first edge, which the mesh holds anyway)
//! and the `N R^2` unit normals in the page's texel order (format-spec 7.3);
//! output: the codec's bytes, which zstd then compresses as any chunk. The
//! decoders give the normals back. Memory: the output plus, for [`Bc5`],
//! one 4x4 block; single-threaded (pages are independent, so callers
//! parallelise over pages).
//!
//! The codecs:
//! - [`TexelCodec::Oct16`]: format 1.x's OCT16, two `u16` in the mesh frame.
//! - [`TexelCodec::Oct8`]: the same octahedral map in two `u8`.
//! - [`TexelCodec::LocalOct16`]: the predictive transform. Each normal is
//!   expressed in the frame of the normal interpolated from the triangle's
//!   vertex normals at the texel centre (the prediction), octahedral-encoded
//!   at 16 bits, centred and zigzagged so that a small deviation is a small
//!   number, and split into byte planes (all high bytes, then all low bytes)
//!   so that zstd sees long runs of near-zero high bytes. As exact as OCT16
//!   up to the frame's rounding.
//! - [`TexelCodec::LocalOct8`]: the same local frame at 8 bits, zigzagged
//!   around the centre code, one byte plane per component.
//! - [`TexelCodec::Bc5`]: the local frame's `x` and `y` in a BC5 (two BC4
//!   channels) 4x4-block texture, one byte a texel, what a GPU samples
//!   without decoding; `z = sqrt(1 - x^2 - y^2)` is rebuilt, so a normal
//!   more than 90 degrees from its prediction is folded onto the equator.
//!   The page is one BC5 image, as a GPU uploads it: tiles in cells of
//!   `C = 4 ceil(R / 4)` texels, `ceil(sqrt(N))` cells a row (the grid of
//!   [`super::atlas`], without gutters and without its row flip: tile row
//!   `t` is cell row `t`), blocks stored row by row across the whole
//!   image. Tiles whose `R` is not a multiple of 4 are padded to `C` by
//!   repeating their last row and column; cells past the last tile hold
//!   the flat normal. Both are counted in the bytes. The encoder is the
//!   `texpresso` crate's (squish's BC4 fit, both interpolation modes tried
//!   per block).
//!
//! The local frame: `N` the normalised interpolated vertex normal at the
//! texel centre `(u, v)` (padding texels, `u + v > 1`, extrapolate the same
//! plane), `T` the triangle's first edge made orthogonal to `N`, `B = N x
//! T`. A renderer rebuilds it from the same three vertex normals and edge.

use glam::Vec3;

use crate::format::{oct, Mesh};

/// One of the tile texel codecs this module implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TexelCodec {
    Oct16,
    Oct8,
    LocalOct16,
    LocalOct8,
    Bc5,
}

impl TexelCodec {
    pub const ALL: [TexelCodec; 5] = [
        Self::Oct16,
        Self::Oct8,
        Self::LocalOct16,
        Self::LocalOct8,
        Self::Bc5,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Oct16 => "oct16",
            Self::Oct8 => "oct8",
            Self::LocalOct16 => "local-oct16",
            Self::LocalOct8 => "local-oct8",
            Self::Bc5 => "bc5",
        }
    }

    /// Bytes this codec stores for one page of `tiles` tiles of `R x R`,
    /// before zstd (`usize::MAX` past it: [`TexelCodec::encoded_len_u64`]
    /// is the checked form).
    pub fn encoded_len(self, resolution: u16, tiles: usize) -> usize {
        self.encoded_len_u64(resolution, tiles as u64)
            .and_then(|n| usize::try_from(n).ok())
            .unwrap_or(usize::MAX)
    }

    /// [`TexelCodec::encoded_len`] in 64 bits, `None` on overflow (a page
    /// header is untrusted: `N < 2^32` and `R < 2^16` can pass `2^64`).
    pub fn encoded_len_u64(self, resolution: u16, tiles: u64) -> Option<u64> {
        let r = u64::from(resolution);
        let texels = tiles.checked_mul(r * r)?;
        match self {
            Self::Oct16 | Self::LocalOct16 => texels.checked_mul(4),
            Self::Oct8 | Self::LocalOct8 => texels.checked_mul(2),
            Self::Bc5 => {
                let (cols, rows) = bc5_grid(tiles);
                let b = r.div_ceil(4);
                16u64
                    .checked_mul(cols.checked_mul(b)?)?
                    .checked_mul(rows.checked_mul(b)?)
            }
        }
    }

    /// Whether decoding needs the tiles' [`TileFrame`]s (the local codecs).
    pub fn needs_frames(self) -> bool {
        matches!(self, Self::LocalOct16 | Self::LocalOct8 | Self::Bc5)
    }

    /// The `codec` byte of a compact tile page (`TILC`, format-spec 7.9).
    pub fn code(self) -> u8 {
        match self {
            Self::Oct16 => 1,
            Self::Oct8 => 2,
            Self::LocalOct16 => 3,
            Self::LocalOct8 => 4,
            Self::Bc5 => 5,
        }
    }

    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.code() == code)
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Cells a row and rows of a BC5 page of `tiles` tiles: the atlas grid,
/// `ceil(sqrt(N))` columns.
pub fn bc5_grid(tiles: u64) -> (u64, u64) {
    if tiles == 0 {
        return (0, 0);
    }
    let cols = super::atlas::columns(tiles);
    (cols, tiles.div_ceil(cols))
}

/// What the local frame of a tile's texels is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileFrame {
    /// The triangle's vertex normals, in index order.
    pub normals: [Vec3; 3],
    /// `p1 - p0`: the tangent before it is made orthogonal to the normal.
    pub edge: Vec3,
    /// The geometric normal, used where the interpolated one vanishes.
    pub face: Vec3,
}

impl TileFrame {
    /// The frame of a slot that no triangle names (format-spec 7.9).
    pub const FLAT: TileFrame = TileFrame {
        normals: [Vec3::Z; 3],
        edge: Vec3::X,
        face: Vec3::Z,
    };

    /// The frame of triangle `t` of `mesh`; `None` if an index is out of range.
    pub fn of_triangle(mesh: &Mesh, t: usize) -> Option<Self> {
        let tri = mesh.triangles.get(t)?;
        let mut p = [Vec3::ZERO; 3];
        let mut normals = [Vec3::Z; 3];
        for k in 0..3 {
            let i = tri[k] as usize;
            p[k] = Vec3::from(*mesh.positions.get(i)?);
            normals[k] = Vec3::from(*mesh.normals.get(i)?);
        }
        let edge = p[1] - p[0];
        let face = edge.cross(p[2] - p[0]).normalize_or(Vec3::Z);
        Some(Self {
            normals,
            edge,
            face,
        })
    }

    /// `[T, B, N]` at tile coordinates `(u, v)`.
    pub fn basis(&self, u: f32, v: f32) -> [Vec3; 3] {
        let [n0, n1, n2] = self.normals;
        let n = (n0 + u * (n1 - n0) + v * (n2 - n0)).normalize_or(self.face);
        let t = (self.edge - self.edge.dot(n) * n).normalize_or(n.any_orthonormal_vector());
        [t, n.cross(t), n]
    }

    /// The frames of a page's texels, `R^2` per tile, in texel order.
    pub fn bases(&self, r: usize) -> impl Iterator<Item = [Vec3; 3]> + '_ {
        let inv = 1.0 / r as f32;
        (0..r * r).map(move |i| {
            let (s, t) = (i % r, i / r);
            self.basis((s as f32 + 0.5) * inv, (t as f32 + 0.5) * inv)
        })
    }
}

/// A page's bytes whose length is not what the codec stores for it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{codec} page of {tiles} tiles of {resolution}x{resolution}: expected {expected} bytes, found {found}")]
pub struct LengthError {
    pub codec: &'static str,
    pub resolution: u16,
    pub tiles: usize,
    pub expected: usize,
    pub found: usize,
}

/// Encodes a page. `normals.len()` must be `frames.len() * R^2`; missing
/// normals (a shorter slice) are encoded as +Z in the local frame.
pub fn encode_page(
    codec: TexelCodec,
    resolution: u16,
    frames: &[TileFrame],
    normals: &[[f32; 3]],
) -> Vec<u8> {
    let r = usize::from(resolution);
    let r2 = r * r;
    let texel = |k: usize, i: usize| {
        normals
            .get(k * r2 + i)
            .map_or(Vec3::NAN, |&n| Vec3::from(n))
    };
    let mut out = Vec::with_capacity(codec.encoded_len(resolution, frames.len()));
    match codec {
        TexelCodec::Oct16 => {
            for k in 0..frames.len() {
                for i in 0..r2 {
                    let q = oct::encode(texel(k, i).to_array());
                    out.extend_from_slice(&q[0].to_le_bytes());
                    out.extend_from_slice(&q[1].to_le_bytes());
                }
            }
        }
        TexelCodec::Oct8 => {
            for k in 0..frames.len() {
                for i in 0..r2 {
                    out.extend_from_slice(&oct8_encode(texel(k, i)));
                }
            }
        }
        TexelCodec::LocalOct16 => {
            let n = frames.len() * r2;
            out.resize(4 * n, 0);
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, nn]) in f.bases(r).enumerate() {
                    let w = texel(k, i);
                    let q = oct::encode([w.dot(t), w.dot(b), w.dot(nn)]);
                    let j = k * r2 + i;
                    for c in 0..2 {
                        let z = zigzag(q[c]);
                        out[c * n + j] = (z >> 8) as u8;
                        out[(2 + c) * n + j] = z as u8;
                    }
                }
            }
        }
        TexelCodec::LocalOct8 => {
            let n = frames.len() * r2;
            out.resize(2 * n, 0);
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, nn]) in f.bases(r).enumerate() {
                    let w = texel(k, i);
                    let q = oct8_encode(Vec3::new(w.dot(t), w.dot(b), w.dot(nn)));
                    for c in 0..2 {
                        // 127.5 is the centre: 128 for +Z, then zigzag.
                        out[c * n + k * r2 + i] = zigzag8(q[c]);
                    }
                }
            }
        }
        TexelCodec::Bc5 => {
            let mut local = vec![[0u8; 2]; frames.len() * r2];
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, _]) in f.bases(r).enumerate() {
                    let w = texel(k, i);
                    let w = if w.is_finite() {
                        w
                    } else {
                        f.basis(0.0, 0.0)[2]
                    };
                    let (x, y) = (w.dot(t), w.dot(b));
                    // Folded onto the equator when below it: see the module notes.
                    let (x, y) = match (x * x + y * y).sqrt() {
                        l if l > 1.0 => (x / l, y / l),
                        _ => (x, y),
                    };
                    local[k * r2 + i] = [unorm8(x), unorm8(y)];
                }
            }
            let flat = [unorm8(0.0); 2];
            for_each_bc5_block(r, frames.len(), |_, texel| {
                let mut rgba = [[0u8; 4]; 16];
                for (p, px) in rgba.iter_mut().enumerate() {
                    let [x, y] = texel(p).map_or(flat, |(k, i, _)| local[k * r2 + i]);
                    *px = [x, y, 0, 255];
                }
                let mut block = [0u8; 16];
                texpresso::Format::Bc5.compress_block_masked(
                    rgba,
                    u32::MAX,
                    texpresso::Params::default(),
                    &mut block,
                );
                out.extend_from_slice(&block);
            });
        }
    }
    out
}

/// Decodes a page into `frames.len() * R^2` unit normals.
pub fn decode_page(
    codec: TexelCodec,
    resolution: u16,
    frames: &[TileFrame],
    bytes: &[u8],
) -> Result<Vec<[f32; 3]>, LengthError> {
    let r = usize::from(resolution);
    let r2 = r * r;
    let expected = codec.encoded_len(resolution, frames.len());
    if bytes.len() != expected {
        return Err(LengthError {
            codec: codec.name(),
            resolution,
            tiles: frames.len(),
            expected,
            found: bytes.len(),
        });
    }
    let n = frames.len() * r2;
    let mut out = Vec::with_capacity(n);
    match codec {
        TexelCodec::Oct16 => {
            for c in bytes.chunks_exact(4) {
                let q = [
                    u16::from_le_bytes([c[0], c[1]]),
                    u16::from_le_bytes([c[2], c[3]]),
                ];
                out.push(oct::decode(q));
            }
        }
        TexelCodec::Oct8 => {
            for c in bytes.chunks_exact(2) {
                out.push(oct8_decode([c[0], c[1]]).to_array());
            }
        }
        TexelCodec::LocalOct16 => {
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, nn]) in f.bases(r).enumerate() {
                    let j = k * r2 + i;
                    let q: [u16; 2] = std::array::from_fn(|c| {
                        unzigzag(u16::from_be_bytes([
                            bytes[c * n + j],
                            bytes[(2 + c) * n + j],
                        ]))
                    });
                    let l = oct::decode(q);
                    out.push(
                        (l[0] * t + l[1] * b + l[2] * nn)
                            .normalize_or(nn)
                            .to_array(),
                    );
                }
            }
        }
        TexelCodec::LocalOct8 => {
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, nn]) in f.bases(r).enumerate() {
                    let j = k * r2 + i;
                    let l = oct8_decode([unzigzag8(bytes[j]), unzigzag8(bytes[n + j])]);
                    out.push((l.x * t + l.y * b + l.z * nn).normalize_or(nn).to_array());
                }
            }
        }
        TexelCodec::Bc5 => {
            let mut local = vec![[0u8; 2]; n];
            for_each_bc5_block(r, frames.len(), |b, texel| {
                let px = texpresso::Format::Bc5.decompress_block(&bytes[16 * b..16 * b + 16]);
                for (p, c) in px.iter().enumerate() {
                    // Padding repeats a tile's edge texels: only each
                    // texel's own position is read back.
                    if let Some((k, i, true)) = texel(p) {
                        local[k * r2 + i] = [c[0], c[1]];
                    }
                }
            });
            for (k, f) in frames.iter().enumerate() {
                for (i, [t, b, nn]) in f.bases(r).enumerate() {
                    let [qx, qy] = local[k * r2 + i];
                    let (x, y) = (from_unorm8(qx), from_unorm8(qy));
                    let z = (1.0 - x * x - y * y).max(0.0).sqrt();
                    out.push((x * t + y * b + z * nn).normalize_or(nn).to_array());
                }
            }
        }
    }
    Ok(out)
}

/// Calls `f(b, texel)` for every block `b` of a BC5 page of `tiles` tiles
/// of `r x r`, in stored order (block rows of the whole image, top to
/// bottom); `texel(p)` says which texel pixel `p` (row-major in the 4 x 4
/// block) shows: `(tile, index in the tile, whether it is the texel's own
/// position rather than padding)`, or `None` past the last tile.
fn for_each_bc5_block(
    r: usize,
    tiles: usize,
    mut f: impl FnMut(usize, &dyn Fn(usize) -> Option<(usize, usize, bool)>),
) {
    let (cols, rows) = bc5_grid(tiles as u64);
    let (cols, rows) = (cols as usize, rows as usize);
    let per_cell = r.div_ceil(4);
    let (wide, high) = (cols * per_cell, rows * per_cell);
    for by in 0..high {
        for bx in 0..wide {
            let k = (by / per_cell) * cols + bx / per_cell;
            let (s0, t0) = (4 * (bx % per_cell), 4 * (by % per_cell));
            let texel = |p: usize| {
                let (s, t) = (s0 + p % 4, t0 + p / 4);
                (k < tiles).then(|| (k, t.min(r - 1) * r + s.min(r - 1), s < r && t < r))
            };
            f(by * wide + bx, &texel);
        }
    }
}

/// Octahedral map into two bytes: format 7.3's OCT16 with 255 levels.
fn oct8_encode(n: Vec3) -> [u8; 2] {
    let l1 = n.x.abs() + n.y.abs() + n.z.abs();
    if !(l1 > 0.0 && l1.is_finite()) {
        return oct8_encode(Vec3::Z);
    }
    let (mut px, mut py) = (n.x / l1, n.y / l1);
    if n.z < 0.0 {
        (px, py) = (
            (1.0 - py.abs()) * px.signum(),
            (1.0 - px.abs()) * py.signum(),
        );
    }
    [unorm8(px), unorm8(py)]
}

fn oct8_decode(q: [u8; 2]) -> Vec3 {
    let (px, py) = (from_unorm8(q[0]), from_unorm8(q[1]));
    let z = 1.0 - px.abs() - py.abs();
    let (x, y) = if z < 0.0 {
        (
            (1.0 - py.abs()) * px.signum(),
            (1.0 - px.abs()) * py.signum(),
        )
    } else {
        (px, py)
    };
    Vec3::new(x, y, z).normalize()
}

/// `[-1, 1]` to `0..=255`, rounded to nearest.
fn unorm8(x: f32) -> u8 {
    ((x.clamp(-1.0, 1.0) * 0.5 + 0.5) * 255.0).round() as u8
}

fn from_unorm8(q: u8) -> f32 {
    f32::from(q) / 255.0 * 2.0 - 1.0
}

/// OCT16's code of `p = 0` is 32768 (32767.5 rounded up): centred there,
/// zigzagged (0, -1, 1, -2, ...) so that small deviations have a zero high byte.
fn zigzag(q: u16) -> u16 {
    let d = i32::from(q) - 32768;
    (if d >= 0 { 2 * d } else { -2 * d - 1 }) as u16
}

fn zigzag8(q: u8) -> u8 {
    let d = i16::from(q) - 128;
    (if d >= 0 { 2 * d } else { -2 * d - 1 }) as u8
}

/// The inverse of the 8-bit zigzag (also for a GPU pool's repacking).
pub(crate) fn unzigzag8(z: u8) -> u8 {
    let z = i16::from(z);
    let d = if z % 2 == 0 { z / 2 } else { -(z + 1) / 2 };
    (d + 128) as u8
}

/// The inverse of [`zigzag`] (also for a GPU pool's repacking).
pub(crate) fn unzigzag(z: u16) -> u16 {
    let z = i32::from(z);
    let d = if z % 2 == 0 { z / 2 } else { -(z + 1) / 2 };
    (d + 32768) as u16
}

/// Angle between two unit vectors in radians, exact near zero.
pub fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
    let (a, b) = (Vec3::from(a), Vec3::from(b));
    a.cross(b).length().atan2(a.dot(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tilted triangle and a page of normals that wander up to `spread`
    /// radians from its interpolated normal, as baked tiles do.
    fn page(r: usize, tiles: usize, spread: f32) -> (Vec<TileFrame>, Vec<[f32; 3]>) {
        let mut frames = Vec::new();
        let mut normals = Vec::new();
        let mut seed = 0x9E37_79B9u32;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
        for _ in 0..tiles {
            let n0 = Vec3::new(rnd(), rnd(), rnd() + 2.0).normalize();
            let f = TileFrame {
                normals: [
                    n0,
                    (n0 + 0.2 * Vec3::X).normalize(),
                    (n0 - 0.2 * Vec3::Y).normalize(),
                ],
                edge: Vec3::new(1.0, 0.3, -0.2),
                face: n0,
            };
            for [t, b, n] in f.bases(r) {
                let d = (rnd() * t + rnd() * b) * spread;
                normals.push((n + d).normalize().to_array());
            }
            frames.push(f);
        }
        (frames, normals)
    }

    fn worst(codec: TexelCodec, r: usize, spread: f32) -> f32 {
        let (frames, normals) = page(r, 7, spread);
        let bytes = encode_page(codec, r as u16, &frames, &normals);
        assert_eq!(bytes.len(), codec.encoded_len(r as u16, frames.len()));
        let back = decode_page(codec, r as u16, &frames, &bytes).unwrap();
        assert_eq!(back.len(), normals.len());
        normals
            .iter()
            .zip(&back)
            .map(|(&a, &b)| angle(a, b))
            .fold(0.0, f32::max)
    }

    #[test]
    fn sixteen_bit_codecs_are_exact_to_the_octahedral_bound() {
        // OCT16's bound is 1e-4 rad (module oct); the local frame adds only
        // its f32 rounding.
        for r in [1, 3, 8] {
            assert!(worst(TexelCodec::Oct16, r, 0.3) < 1e-4);
            assert!(worst(TexelCodec::LocalOct16, r, 0.3) < 2e-4);
        }
    }

    #[test]
    fn eight_bit_codecs_stay_within_their_quantisation() {
        // One step of 2/255 on the octahedron moves a normal by at most
        // about 3 * sqrt(2) / 255 = 0.017 rad; BC5 adds the block fit's
        // error (eight levels between two endpoints per 4x4 block).
        for r in [2, 4, 5, 16] {
            assert!(worst(TexelCodec::Oct8, r, 0.3) < 0.02, "oct8 r={r}");
            assert!(
                worst(TexelCodec::LocalOct8, r, 0.3) < 0.02,
                "local-oct8 r={r}"
            );
            assert!(worst(TexelCodec::Bc5, r, 0.3) < 0.06, "bc5 r={r}");
        }
    }

    #[test]
    fn local_frame_bytes_are_small_where_the_prediction_is_good() {
        // Normals on their prediction: every high byte is zero.
        let (frames, normals) = page(8, 3, 0.0);
        let bytes = encode_page(TexelCodec::LocalOct16, 8, &frames, &normals);
        let n = normals.len();
        assert!(bytes[..2 * n].iter().all(|&b| b == 0));
    }

    #[test]
    fn zigzag_round_trips_every_code() {
        for q in 0..=u16::MAX {
            assert_eq!(unzigzag(zigzag(q)), q);
        }
        assert_eq!(zigzag(32768), 0);
        for q in 0..=u8::MAX {
            assert_eq!(unzigzag8(zigzag8(q)), q);
        }
    }

    #[test]
    fn wrong_length_is_an_error_naming_both_lengths() {
        let (frames, _) = page(4, 2, 0.1);
        let e = decode_page(TexelCodec::Bc5, 4, &frames, &[0; 31]).unwrap_err();
        assert_eq!((e.expected, e.found), (32, 31));
    }
}
