// Normal maps from the resident tile pages: `shading_normal` looks up a
// triangle's baked normal exactly as `format::tiles::sample::TileSampler`
// does on the CPU (format spec 7.3), or falls back to the vertex normal
// where the triangle has no tile or its page is not resident.
//
// Bindings (group 3), made by `render::gpu::tiles::TilePool`:
// - `tile_tris[tri]`: the triangle's page (an index into `tile_pages`, not
//   the page id) and slot, or `TILE_NONE` for a triangle without a tile;
// - `tile_pages[page]`: the pool layer holding the page's atlas, or
//   `TILE_NONE` while it is not resident, and the atlas' shape (tile
//   resolution, tiles per atlas row, tile count);
// - `tile_texels`: the pool, one OCT16 atlas (`format::tiles::atlas`, one
//   texel of clamp gutter) per layer, as `Rg16Uint`;
// - `tile_object.rotation`: the asset's mesh frame to the world frame the
//   forward pass shades in (a scene object's rotation; identity alone).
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
}

// The atlas gutter: `tiles::GUTTER`.
const TILE_GUTTER: u32 = 1u;

@group(3) @binding(0) var<storage, read> tile_tris: array<TileTri>;
@group(3) @binding(1) var<storage, read> tile_pages: array<TilePageEntry>;
@group(3) @binding(2) var tile_texels: texture_2d_array<u32>;
@group(3) @binding(3) var<uniform> tile_object: TileObject;

// `format::oct::decode`, operation for operation (the same order, so that
// a GPU whose division and square root are correctly rounded reproduces
// the CPU's bits; WGSL allows 2.5 ULP for both, which the test's bound
// covers).
fn tile_oct_decode(q: vec2<u32>) -> vec3<f32> {
    let px = f32(q.x) / 65535.0 * 2.0 - 1.0;
    let py = f32(q.y) / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - abs(px) - abs(py);
    var x = px;
    var y = py;
    if z < 0.0 {
        x = (1.0 - abs(py)) * select(-1.0, 1.0, px >= 0.0);
        y = (1.0 - abs(px)) * select(-1.0, 1.0, py >= 0.0);
    }
    let len = sqrt(x * x + y * y + z * z);
    return vec3<f32>(x / len, y / len, z / len);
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

// Texel (s, t) of `slot`'s tile, as `Atlas::position` places it: image
// rows run downwards, tile rows upwards.
fn tile_texel(e: TilePageEntry, slot: u32, s: u32, t: u32) -> vec3<f32> {
    let c = e.resolution + 2u * TILE_GUTTER;
    let x = (slot % e.cols) * c + TILE_GUTTER + s;
    let y = (slot / e.cols) * c + TILE_GUTTER + (e.resolution - 1u - t);
    let q = textureLoad(tile_texels, vec2<u32>(x, y), e.layer, 0).xy;
    return tile_oct_decode(q);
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
// turned by `tile_object.rotation` (a rotation keeps it unit to rounding),
// else `n_vertex` normalised (+Z if it vanishes), as `TileSampler::normal`
// falls back.
fn shading_normal(tri: u32, bary: vec3<f32>, n_vertex: vec3<f32>) -> vec3<f32> {
    let vertex = tile_normalize_or(n_vertex, vec3<f32>(0.0, 0.0, 1.0));
    if tile_residency(tri) != 2u {
        return vertex;
    }
    let a = tile_tris[tri];
    let e = tile_pages[a.page];
    return tile_object.rotation * tile_bilinear(e, a.slot, bary.y, bary.z);
}
