// Indirect light from the Irradiance Vector Grids (render/gpu/indirect.rs).
//
// Every grid of the scene lives in one 3D atlas texture of RGBA16F texels:
// `header.slabs` slabs stacked along z, each `header.slab_depth` texels
// deep, each holding every grid's box at the same place (the grid's
// `offset`, inside a one-texel border repeating its outer vertices).
// Slab `s` holds the s-th group of four values of each vertex,
// premultiplied by the vertex's weight `a` (1 valid, epsilon invalid);
// dividing by the filtered `a` renormalises the trilinear weights over the
// valid corners (docs/render.md). Coordinates are clamped `last.w`
// (indirect.rs OUTSIDE) texels beyond the centres of the outer vertices,
// into the border that repeats them, so that neither neighbouring grids
// or slabs nor, through rounding, inner neighbours are mixed in.
//
// Layout shared with indirect.rs (`GpuHeader`, `GpuGrid`): keep in sync.

struct IndirectHeader {
    // 0: harmonics (7 slabs), 1: paper on the compact form (12 slabs).
    mode: u32,
    count: u32,
    slab_depth: u32,
    slabs: u32,
    // 1 / atlas size in texels (x, y, z over all slabs), w unused.
    inv_size: vec4<f32>,
}

struct IndirectGrid {
    // Scene position of vertex (0, 0, 0); w unused.
    origin: vec4<f32>,
    // Unit axes of the grid's frame (scene coordinates), w: 1 / spacing
    // (0 along a one-vertex axis).
    axis0: vec4<f32>,
    axis1: vec4<f32>,
    axis2: vec4<f32>,
    // xyz: vertices per axis minus one; w: how far beyond them to clamp.
    last: vec4<f32>,
    // xyz: the atlas texel of vertex (0, 0, 0) in slab 0 (inside the
    // border); w unused.
    offset: vec4<f32>,
}

struct IndirectGrids {
    header: IndirectHeader,
    grids: array<IndirectGrid>,
}

@group(2) @binding(0) var<storage, read> indirect_grids: IndirectGrids;
@group(2) @binding(1) var indirect_atlas: texture_3d<f32>;
@group(2) @binding(2) var indirect_sampler: sampler;

fn indirect_fetch(base: vec3<f32>, slab: u32) -> vec4<f32> {
    let h = indirect_grids.header;
    let z = f32(slab * h.slab_depth) * h.inv_size.z;
    return textureSampleLevel(indirect_atlas, indirect_sampler, base + vec3<f32>(0.0, 0.0, z), 0.0);
}

// Irradiance (W/m², RGB) at scene point `p` for unit normal `n` from grid
// `grid` (0xffffffffu or any index past the last grid: none, zero).
fn indirect_irradiance(grid: u32, p: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let h = indirect_grids.header;
    if (grid >= h.count) {
        return vec3<f32>(0.0);
    }
    let g = indirect_grids.grids[grid];
    let d = p - g.origin.xyz;
    let t = clamp(
        vec3<f32>(dot(d, g.axis0.xyz) * g.axis0.w, dot(d, g.axis1.xyz) * g.axis1.w, dot(d, g.axis2.xyz) * g.axis2.w),
        vec3<f32>(-g.last.w),
        g.last.xyz + g.last.w,
    );
    let base = (g.offset.xyz + t + 0.5) * h.inv_size.xyz;
    let nl = normalize(vec3<f32>(dot(n, g.axis0.xyz), dot(n, g.axis1.xyz), dot(n, g.axis2.xyz)));
    if (h.mode == 0u) {
        return indirect_harmonics(base, nl);
    }
    return indirect_paper(base, nl);
}

// Nine RGB coefficients (already scaled by the clamped cosine's band
// factors, light/grid.rs `harmonic_coefficients`), coefficient k's channel
// c at value 3 k + c; value 27 is the weight.
fn indirect_harmonics(base: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let s0 = indirect_fetch(base, 0u);
    let s1 = indirect_fetch(base, 1u);
    let s2 = indirect_fetch(base, 2u);
    let s3 = indirect_fetch(base, 3u);
    let s4 = indirect_fetch(base, 4u);
    let s5 = indirect_fetch(base, 5u);
    let s6 = indirect_fetch(base, 6u);
    let c0 = s0.xyz;
    let c1 = vec3<f32>(s0.w, s1.xy);
    let c2 = vec3<f32>(s1.zw, s2.x);
    let c3 = s2.yzw;
    let c4 = s3.xyz;
    let c5 = vec3<f32>(s3.w, s4.xy);
    let c6 = vec3<f32>(s4.zw, s5.x);
    let c7 = s5.yzw;
    let c8 = s6.xyz;
    // The real spherical harmonics of bands 0-2 (light/grid.rs sh_basis).
    let e = 0.2820947917738781 * c0
        + 0.4886025119029199 * (n.y * c1 + n.z * c2 + n.x * c3)
        + 1.092548430592079 * (n.x * n.y * c4 + n.y * n.z * c5 + n.x * n.z * c7)
        + 0.31539156525252005 * (3.0 * n.z * n.z - 1.0) * c6
        + 0.5462742152960395 * (n.x * n.x - n.y * n.y) * c8;
    return max(e / s6.w, vec3<f32>(0.0));
}

// Paper: per direction d a colour (slab d: rgb, weight) and a direction
// (slab 6 + d: xyz, weight); the three directions the normal's signs pick,
// weights n_i², irradiance max(0, n . E) per channel.
fn indirect_paper(base: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    var e = vec3<f32>(0.0);
    for (var i = 0u; i < 3u; i++) {
        let d = 2u * i + select(0u, 1u, n[i] < 0.0);
        let colour = indirect_fetch(base, d);
        let u = indirect_fetch(base, 6u + d).xyz;
        let len = length(u);
        let along = select(0.0, dot(n, u) / len, len > 0.0);
        e += (n[i] * n[i] * along / colour.w) * colour.rgb;
    }
    return max(e, vec3<f32>(0.0));
}
