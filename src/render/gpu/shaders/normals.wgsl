// Normal maps from the resident tile pages: `shading_normal` looks up a
// triangle's baked normal exactly as `format::tiles::sample::TileSampler`
// does on the CPU (format spec 7.3), or falls back to the vertex normal
// where the triangle has no tile or its page is not resident.
//
// Bindings (group 3), made by `render::gpu::tiles::TilePool`:
// - `tile_tris[tri]`: the triangle's page (an index into `tile_pages`, not
//   the page id) and slot, or `TILE_NONE` for a triangle without a tile;
// - `tile_pages[page]`: the pool layer holding the page, or `TILE_NONE`
//   while it is not resident, the page's shape (tile resolution, tiles per
//   row, tile count), its codec (`CODEC_*`, `pages::GpuCodec`), its cell
//   and gutter, and where its slots' frames start in `tile_frames`;
// - `tile_texels`: the pool of codes, `Rg16Uint` (OCT16 codes, OCT8 codes
//   widened) or `Rg8Uint` (OCT8 codes), one atlas (`format::tiles::atlas`,
//   one texel of clamp gutter, rows flipped) per layer;
// - `tile_blocks`: the pool of BC5 pages (`Bc5RgUnorm`, the stored image:
//   cells of 4 ceil(R / 4) texels, no gutter, tile row t is cell row t);
//   whichever of the two the pool is not is a one-texel stand-in;
// - `tile_frames`: per slot of a resident page that needs it, its
//   `TileFrame` (three vertex normals, first edge, face normal), from
//   which the local codecs and BC5 rebuild the baker's tangent frame;
// - `tile_objects[object].rotation`: the page's asset's mesh frame to the
//   world frame the forward pass shades in (its scene object's rotation;
//   identity alone).
// Residency changes rewrite one `tile_pages` entry, never the per-triangle
// table. `TileTri`, `TilePageEntry` and `TileObject` are kept in sync with the
// `#[repr(C)]` structs of the same names in tiles.rs (checked by a test).

const TILE_NONE: u32 = 0xffffffffu;

struct TileObject {
    rotation: mat3x3<f32>,
}

struct TileTri {
    page: u32,
    slot: u32,
}

struct TilePageEntry {
    layer: u32,
    resolution: u32,
    cols: u32,
    tiles: u32,
    codec: u32,
    cell: u32,
    gutter: u32,
    frames: u32,
    object: u32,
}

// `pages::GpuCodec`'s discriminants.
const CODEC_OCT16: u32 = 0u;
const CODEC_LOCAL_OCT16: u32 = 1u;
const CODEC_OCT8: u32 = 2u;
const CODEC_LOCAL_OCT8: u32 = 3u;
const CODEC_BC5: u32 = 4u;

// `tiles::FRAME_FLOATS`.
const TILE_FRAME_FLOATS: u32 = 15u;

@group(3) @binding(0) var<storage, read> tile_tris: array<TileTri>;
@group(3) @binding(1) var<storage, read> tile_pages: array<TilePageEntry>;
@group(3) @binding(2) var tile_texels: texture_2d_array<u32>;
// `tiles::MAX_OBJECTS`.
const TILE_OBJECTS: u32 = 64u;

@group(3) @binding(3) var<uniform> tile_objects: array<TileObject, TILE_OBJECTS>;
@group(3) @binding(4) var tile_blocks: texture_2d_array<f32>;
@group(3) @binding(5) var<storage, read> tile_frames: array<f32>;

// `format::oct::decode`, operation for operation (the same order, so that
// a GPU whose division and square root are correctly rounded reproduces
// the CPU's bits; WGSL allows 2.5 ULP for both, which the test's bound
// covers).
fn tile_oct_decode(q: vec2<u32>) -> vec3<f32> {
    let v = tile_oct_unfold(f32(q.x) / 65535.0 * 2.0 - 1.0, f32(q.y) / 65535.0 * 2.0 - 1.0);
    let len = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    return vec3<f32>(v.x / len, v.y / len, v.z / len);
}

// The octahedron's point for the square's `(px, py)` in [-1, 1]^2, not
// normalised: the lower half folded over the diagonals.
fn tile_oct_unfold(px: f32, py: f32) -> vec3<f32> {
    let z = 1.0 - abs(px) - abs(py);
    var x = px;
    var y = py;
    if z < 0.0 {
        x = (1.0 - abs(py)) * select(-1.0, 1.0, px >= 0.0);
        y = (1.0 - abs(px)) * select(-1.0, 1.0, py >= 0.0);
    }
    return vec3<f32>(x, y, z);
}

// `sample::normalize_or`.
fn tile_normalize_or(n: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let l = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    // `l == l` and `l < inf` reject NaN and infinity, as `is_finite` does.
    if l > 1e-20 && l < 3.4028235e38 {
        return n / l;
    }
    return fallback;
}

// `codec::oct8_decode`: 255 levels, normalised by the reciprocal of the
// length as glam's `normalize` does.
fn tile_oct8_decode(q: vec2<u32>) -> vec3<f32> {
    let v = tile_oct_unfold(f32(q.x) / 255.0 * 2.0 - 1.0, f32(q.y) / 255.0 * 2.0 - 1.0);
    let rcp = 1.0 / sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    return vec3<f32>(v.x * rcp, v.y * rcp, v.z * rcp);
}

fn tile_dot(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

// glam's `normalize_or`: `n` times the reciprocal of its length, or
// `fallback` where that reciprocal is not finite and positive.
fn tile_normalize_rcp_or(n: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / sqrt(tile_dot(n, n));
    if rcp > 0.0 && rcp < 3.4028235e38 {
        return n * rcp;
    }
    return fallback;
}

// glam's `any_orthonormal_vector` (Duff et al. 2017); its sign is
// `f32::signum`, -1 for -0.
fn tile_any_orthonormal(n: vec3<f32>) -> vec3<f32> {
    let sign = select(1.0, -1.0, (bitcast<u32>(n.z) & 0x80000000u) != 0u);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(b, sign + n.y * n.y * a, -n.y);
}

fn tile_frame_vec(at: u32) -> vec3<f32> {
    return vec3<f32>(tile_frames[at], tile_frames[at + 1u], tile_frames[at + 2u]);
}

// `TileFrame::basis` of frame `frame` at the centre of texel (s, t) of a
// tile of `r` (`TileFrame::bases`): columns T, B, N, operation for
// operation as glam computes them.
fn tile_basis(frame: u32, r: u32, s: u32, t: u32) -> mat3x3<f32> {
    let at = frame * TILE_FRAME_FLOATS;
    let n0 = tile_frame_vec(at);
    let n1 = tile_frame_vec(at + 3u);
    let n2 = tile_frame_vec(at + 6u);
    let edge = tile_frame_vec(at + 9u);
    let face = tile_frame_vec(at + 12u);
    let inv = 1.0 / f32(r);
    let u = (f32(s) + 0.5) * inv;
    let v = (f32(t) + 0.5) * inv;
    let n = tile_normalize_rcp_or(n0 + u * (n1 - n0) + v * (n2 - n0), face);
    let tangent = tile_normalize_rcp_or(edge - tile_dot(edge, n) * n, tile_any_orthonormal(n));
    let b = vec3<f32>(
        n.y * tangent.z - tangent.y * n.z,
        n.z * tangent.x - tangent.z * n.x,
        n.x * tangent.y - tangent.x * n.y,
    );
    return mat3x3<f32>(tangent, b, n);
}

// A local-frame vector `l` of texel (s, t) of `slot` in the mesh frame,
// as `codec::decode_page` turns it: `l.x T + l.y B + l.z N`, normalised
// (N where it vanishes).
fn tile_from_local(e: TilePageEntry, slot: u32, s: u32, t: u32, l: vec3<f32>) -> vec3<f32> {
    let f = tile_basis(e.frames + slot, e.resolution, s, t);
    return tile_normalize_rcp_or(l.x * f[0] + l.y * f[1] + l.z * f[2], f[2]);
}

// `sample::taps`: the two texel indices along one axis and the weight of
// the second, the position clamped to the texel centres (NaN to 0).
fn tile_taps(x: f32, r: u32) -> vec3<f32> {
    let last = f32(r - 1u);
    var p = clamp(x * f32(r) - 0.5, 0.0, last);
    if !(p == p) {
        p = 0.0;
    }
    let i0 = floor(p);
    let i1 = min(i0 + 1.0, last);
    return vec3<f32>(i0, i1, p - i0);
}

// The mesh-frame normal of texel (s, t) of `slot`'s tile, decoded from the
// page's codec as the CPU decodes it. In an atlas (`Atlas::position`)
// image rows run downwards, tile rows upwards; a BC5 image's do not flip.
fn tile_texel(e: TilePageEntry, slot: u32, s: u32, t: u32) -> vec3<f32> {
    let x = (slot % e.cols) * e.cell + e.gutter + s;
    let row = (slot / e.cols) * e.cell + e.gutter;
    if e.codec == CODEC_BC5 {
        // `codec::decode_page`'s BC5 branch: `z = sqrt(1 - x^2 - y^2)`.
        let c = textureLoad(tile_blocks, vec2<u32>(x, row + t), e.layer, 0).xy;
        let lx = c.x * 2.0 - 1.0;
        let ly = c.y * 2.0 - 1.0;
        let lz = sqrt(max(1.0 - lx * lx - ly * ly, 0.0));
        return tile_from_local(e, slot, s, t, vec3<f32>(lx, ly, lz));
    }
    let q = textureLoad(tile_texels, vec2<u32>(x, row + (e.resolution - 1u - t)), e.layer, 0).xy;
    switch e.codec {
        case CODEC_LOCAL_OCT16: {
            return tile_from_local(e, slot, s, t, tile_oct_decode(q));
        }
        case CODEC_OCT8: {
            return tile_oct8_decode(q);
        }
        case CODEC_LOCAL_OCT8: {
            return tile_from_local(e, slot, s, t, tile_oct8_decode(q));
        }
        default: {
            return tile_oct_decode(q);
        }
    }
}

// The baked normal of a resident tile at tile coordinates (u, v):
// `sample::bilinear`, four loads blended in f32 then renormalised (the
// blend of the decoded vectors, not of the codes, so no hardware filter).
fn tile_bilinear(e: TilePageEntry, slot: u32, u: f32, v: f32) -> vec3<f32> {
    let ts = tile_taps(u, e.resolution);
    let tt = tile_taps(v, e.resolution);
    let s0 = u32(ts.x);
    let s1 = u32(ts.y);
    let t0 = u32(tt.x);
    let t1 = u32(tt.y);
    let a = tile_texel(e, slot, s0, t0);
    let b = tile_texel(e, slot, s1, t0);
    let c = tile_texel(e, slot, s0, t1);
    let d = tile_texel(e, slot, s1, t1);
    let bottom = a + (b - a) * ts.z;
    let top = c + (d - c) * ts.z;
    return tile_normalize_or(bottom + (top - bottom) * tt.z, a);
}

// 0: the triangle has no tile; 1: its page is not resident (shaded with
// the vertex normal); 2: resident. For the viewer's residency overlay.
fn tile_residency(tri: u32) -> u32 {
    if tri >= arrayLength(&tile_tris) {
        return 0u;
    }
    let a = tile_tris[tri];
    if a.page == TILE_NONE || a.page >= arrayLength(&tile_pages) {
        return 0u;
    }
    let e = tile_pages[a.page];
    // A slot past the page's tiles is a triangle without a tile, as the
    // CPU's `TilePage::tile` answers `None` for it.
    if a.slot >= e.tiles {
        return 0u;
    }
    if e.layer == TILE_NONE {
        return 1u;
    }
    return 2u;
}

// The world-frame shading normal of triangle `tri` at barycentric weights
// `bary` of its three vertices, `n_vertex` the interpolated vertex normal
// (world frame): the baked normal where the triangle's page is resident,
// turned by its object's rotation (a rotation keeps it unit to rounding),
// else `n_vertex` normalised (+Z if it vanishes), as `TileSampler::normal`
// falls back.
fn shading_normal(tri: u32, bary: vec3<f32>, n_vertex: vec3<f32>) -> vec3<f32> {
    let vertex = tile_normalize_or(n_vertex, vec3<f32>(0.0, 0.0, 1.0));
    if tile_residency(tri) != 2u {
        return vertex;
    }
    let a = tile_tris[tri];
    let e = tile_pages[a.page];
    return tile_objects[min(e.object, TILE_OBJECTS - 1u)].rotation
        * tile_bilinear(e, a.slot, bary.y, bary.z);
}
