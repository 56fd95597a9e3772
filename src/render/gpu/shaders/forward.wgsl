// The forward pass: every object's de-indexed triangles, depth-tested, to
// linear radiance (W/(m^2 sr)) in an f32 target. Composed after
// common.wgsl, indirect_*.wgsl (fn indirect_irradiance, @group(2)),
// normals_*.wgsl (fn shading_normal, @group(3)); the shadow maps come
// from the shadow pass (shadow.wgsl) in @group(0).
//
// Radiance = emission (with FLAG_EMITTED) + albedo / pi x (direct +
// indirect irradiance), as the path tracer's camera paths estimate it
// (light::integrator::render): back faces of one-sided objects are black,
// two-sided ones are shaded with the normal turned towards the eye.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> lights: array<Light>;
// Per shadow-map layer its world-to-clip matrix, the maps, and a
// comparison sampler (linear: each tap is a 2x2 bilinear PCF).
@group(0) @binding(2) var<storage, read> shadow_views: array<mat4x4<f32>>;
@group(0) @binding(3) var shadow_maps: texture_depth_2d_array;
@group(0) @binding(4) var shadow_sampler: sampler_comparison;
@group(1) @binding(0) var<uniform> object: Object;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // Which corner of its triangle the vertex is (0, 1, 2).
    @location(2) corner: u32,
    // The triangle's global id (Object.first_triangle + its index).
    @location(3) triangle: u32,
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) bary: vec3<f32>,
    @location(3) @interpolate(flat) triangle: u32,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let p = object.model * vec4<f32>(v.position, 1.0);
    out.clip = frame.view_proj * p;
    out.pos = p.xyz;
    // Rotation and uniform scale only: the model matrix is its own normal
    // matrix up to a length, which the fragment stage normalises away.
    out.normal = (object.model * vec4<f32>(v.normal, 0.0)).xyz;
    out.bary = vec3<f32>(f32(v.corner == 0u), f32(v.corner == 1u), f32(v.corner == 2u));
    out.triangle = v.triangle;
    return out;
}

// Room for a light polygon's corners: a disk's ring sector has at most
// 2 (ceil(16 / n) + 1) = 18 for n >= 2 sectors (16 for the whole 16-gon),
// and clipping a non-convex one to the horizon adds at most one corner a
// crossing of it (four for a sector of at most half the disk).
const MAX_CORNERS: u32 = 24u;

// Irradiance of a polygon of unit radiance at a point with unit normal n,
// the polygon's corners q[0..count] relative to the point and already
// clipped to the hemisphere n.q >= 0: Lambert's formula
// E = 1/2 |sum_i angle(q_i, q_i+1) n . unit(q_i x q_i+1)| (Lambert 1760;
// Arvo, "Applications of irradiance tensors", SIGGRAPH 1995, eq. 2). The
// angle as atan2(|a x b|, a . b) keeps the precision of small, far lights.
// A contour integral: it holds for non-convex polygons too, and edges that
// a clip doubles back along the horizon cancel.
fn polygon_irradiance(q: ptr<function, array<vec3<f32>, MAX_CORNERS>>, count: u32, n: vec3<f32>) -> f32 {
    var sum = 0.0;
    for (var i = 0u; i < count; i++) {
        let a = (*q)[i];
        let b = (*q)[(i + 1u) % count];
        let c = cross(a, b);
        let len = length(c);
        if len > 0.0 {
            sum += atan2(len, dot(a, b)) * dot(n, c) / len;
        }
    }
    return 0.5 * abs(sum);
}

// Clips the polygon p[0..count] (relative to the shading point) to the
// half space n.q >= 0 (Sutherland-Hodgman), into q; returns q's count.
fn clip_to_horizon(
    p: ptr<function, array<vec3<f32>, MAX_CORNERS>>,
    count: u32,
    n: vec3<f32>,
    q: ptr<function, array<vec3<f32>, MAX_CORNERS>>,
) -> u32 {
    var m = 0u;
    for (var i = 0u; i < count; i++) {
        let a = (*p)[i];
        let b = (*p)[(i + 1u) % count];
        let da = dot(n, a);
        let db = dot(n, b);
        if da >= 0.0 && m < MAX_CORNERS {
            (*q)[m] = a;
            m++;
        }
        if (da >= 0.0) != (db >= 0.0) && m < MAX_CORNERS {
            (*q)[m] = a + (b - a) * (da / (da - db));
            m++;
        }
    }
    return m;
}

// Sides of the regular polygon standing in for a disk light (its radius
// enlarged so that the areas agree: see forward.rs's module docs), at
// least 16 and a multiple of the split's sectors, so that each sector's
// edges fall on corners.
const DISK_SIDES: u32 = 16u;
fn disk_sides(side: u32) -> u32 {
    return side * ((DISK_SIDES + side - 1u) / side);
}

// Sub-patch (i, j) of area light l split side x side (shadow.rs's
// patch_centre says which): its corners relative to x, counter-clockwise
// seen from its emitting side, into p; returns their count. Rectangles:
// the sub-rectangle [i/n, (i+1)/n] x [j/n, (j+1)/n] of its edges. Disks:
// sector i of the polygon (its sides i s/n .. (i+1) s/n) between the
// polygon scaled by sqrt(j/n) and by sqrt((j+1)/n), rings of equal area.
// The sub-patches partition the light's polygon, so their irradiances sum
// to the whole light's.
fn patch_polygon(
    l: Light,
    x: vec3<f32>,
    side: u32,
    i: u32,
    j: u32,
    p: ptr<function, array<vec3<f32>, MAX_CORNERS>>,
) -> u32 {
    let c = l.position - x;
    let f = 1.0 / f32(side);
    if l.kind == LIGHT_RECT {
        let a = l.e1 * f;
        let b = l.e2 * f;
        let o = c + f32(i) * a + f32(j) * b;
        (*p)[0] = o;
        (*p)[1] = o + a;
        (*p)[2] = o + a + b;
        (*p)[3] = o + b;
        return 4u;
    }
    let sides = disk_sides(side);
    // 2 pi / N, and the circumradius of the equal-area N-gon.
    let step = 2.0 * PI / f32(sides);
    let r = l.radius * sqrt(step / sin(step));
    if side == 1u {
        for (var k = 0u; k < sides; k++) {
            let t = step * f32(k);
            (*p)[k] = c + r * (cos(t) * l.e1 + sin(t) * l.e2);
        }
        return sides;
    }
    let per = sides / side;
    let outer = r * sqrt(f32(j + 1u) * f);
    let inner = r * sqrt(f32(j) * f);
    var m = 0u;
    for (var k = 0u; k <= per; k++) {
        let t = step * f32(i * per + k);
        (*p)[m] = c + outer * (cos(t) * l.e1 + sin(t) * l.e2);
        m++;
    }
    if j == 0u {
        (*p)[m] = c;
        return m + 1u;
    }
    for (var k = 0u; k <= per; k++) {
        let t = step * f32(i * per + per - k);
        (*p)[m] = c + inner * (cos(t) * l.e1 + sin(t) * l.e2);
        m++;
    }
    return m;
}

// Where sub-patch (i, j) of light l's side x side split sees its shadow
// maps from (shadow.rs's patch_centre): a sub-rectangle's centre; a disk
// sector's mean angle at the radius halving its ring's area.
fn patch_centre(l: Light, side: u32, i: u32, j: u32) -> vec3<f32> {
    let f = 1.0 / f32(side);
    if l.kind == LIGHT_RECT {
        return l.position + (f32(i) + 0.5) * f * l.e1 + (f32(j) + 0.5) * f * l.e2;
    }
    if side == 1u {
        return l.position;
    }
    let t = 2.0 * PI * (f32(i) + 0.5) * f;
    let r = l.radius * sqrt((f32(j) + 0.5) * f);
    return l.position + r * (cos(t) * l.e1 + sin(t) * l.e2);
}

// Irradiance (W/m^2) from rectangle or disk light l at point x with
// shading normal n and geometric normal ng (facing the eye): the sum over
// its sub-patches of each one's closed-form irradiance, clipped to n's
// horizon (Lambert's formula: exact without occlusion), times the
// visibility of the sub-patch's centre in its cube of shadow maps. An
// unshadowed light is one patch, fully visible.
fn area_irradiance(l: Light, x: vec3<f32>, n: vec3<f32>, ng: vec3<f32>) -> vec3<f32> {
    // One-sided: only the side the normal points to is lit.
    if dot(x - l.position, l.direction) <= 0.0 {
        return vec3<f32>(0.0);
    }
    let side = select(1u, max(l.shadow_samples, 1u), l.shadow != NONE);
    var e = 0.0;
    for (var i = 0u; i < side; i++) {
        for (var j = 0u; j < side; j++) {
            var p: array<vec3<f32>, MAX_CORNERS>;
            let count = patch_polygon(l, x, side, i, j, &p);
            var q: array<vec3<f32>, MAX_CORNERS>;
            let m = clip_to_horizon(&p, count, n, &q);
            if m < 3u {
                continue;
            }
            let part = polygon_irradiance(&q, m, n);
            if part > 0.0 && l.shadow != NONE {
                let layer = l.shadow + 6u * (i * side + j);
                e += part * cube_visibility(layer, patch_centre(l, side, i, j), x, ng);
            } else {
                e += part;
            }
        }
    }
    return l.color * e;
}

// Irradiance (W/m^2) from light l at point x with shading normal n and
// geometric normal ng (both facing the eye), shadowed. As in the path
// tracer, light arriving below either normal's horizon counts for nothing.
fn light_irradiance(l: Light, x: vec3<f32>, n: vec3<f32>, ng: vec3<f32>) -> vec3<f32> {
    switch l.kind {
        case LIGHT_POINT, LIGHT_SPOT: {
            let d = l.position - x;
            let dist2 = dot(d, d);
            let wi = d * inverseSqrt(dist2);
            if dot(ng, wi) <= 0.0 {
                return vec3<f32>(0.0);
            }
            var falloff = 1.0;
            if l.kind == LIGHT_SPOT {
                let c = dot(-wi, l.direction);
                if l.cos_inner > l.cos_outer {
                    falloff = smoothstep(l.cos_outer, l.cos_inner, c);
                } else {
                    falloff = select(0.0, 1.0, c >= l.cos_inner);
                }
            }
            var v = 1.0;
            if l.shadow != NONE {
                v = cube_visibility(l.shadow, l.position, x, ng);
            }
            return l.color * (v * falloff * max(dot(n, wi), 0.0) / dist2);
        }
        case LIGHT_DIRECTIONAL: {
            if dot(ng, l.direction) <= 0.0 {
                return vec3<f32>(0.0);
            }
            var v = 1.0;
            if l.shadow != NONE {
                let texel = l.shadow_extent * frame.shadow_texel;
                v = map_visibility(l.shadow, x, ng, texel);
            }
            return l.color * (v * max(dot(n, l.direction), 0.0));
        }
        case LIGHT_RECT, LIGHT_DISK: {
            return area_irradiance(l, x, n, ng);
        }
        default: {
            return vec3<f32>(0.0);
        }
    }
}

// The cube face (+x, -x, +y, -y, +z, -z) whose 90 degree frustum holds v.
fn cube_face(v: vec3<f32>) -> u32 {
    let a = abs(v);
    if a.x >= a.y && a.x >= a.z {
        return select(1u, 0u, v.x > 0.0);
    }
    if a.y >= a.z {
        return select(3u, 2u, v.y > 0.0);
    }
    return select(5u, 4u, v.z > 0.0);
}

// The visibility of x (geometric normal ng) in the cube of six maps from
// `centre` whose first layer is `first`.
fn cube_visibility(first: u32, centre: vec3<f32>, x: vec3<f32>, ng: vec3<f32>) -> f32 {
    let v = x - centre;
    // A face spans 90 degrees: 2 d across at distance d on its axis.
    let texel = 2.0 * max(abs(v.x), max(abs(v.y), abs(v.z))) * frame.shadow_texel;
    return map_visibility(first + cube_face(v), x, ng, texel);
}

// The fraction of shadow-map layer `layer` that x (geometric normal ng,
// facing the eye and, where the light counts at all, the light) sees lit:
// 3x3 taps of 2x2 bilinear PCF, at x moved off its surface along ng by
// frame.shadow_bias texels of the map (`texel` world units at x: the
// normal-offset bias), so that a lit surface does not shadow itself.
fn map_visibility(layer: u32, x: vec3<f32>, ng: vec3<f32>, texel: f32) -> f32 {
    let clip = shadow_views[layer] * vec4<f32>(x + ng * (frame.shadow_bias * texel), 1.0);
    let ndc = clip.xyz / clip.w;
    let uv = vec2<f32>(0.5 + 0.5 * ndc.x, 0.5 - 0.5 * ndc.y);
    if clip.w <= 0.0 || ndc.z > 1.0 {
        return 1.0;
    }
    var lit = 0.0;
    for (var dy = -1; dy <= 1; dy++) {
        for (var dx = -1; dx <= 1; dx++) {
            let at = uv + vec2<f32>(f32(dx), f32(dy)) * frame.shadow_texel;
            lit += textureSampleCompareLevel(shadow_maps, shadow_sampler, at, i32(layer), ndc.z);
        }
    }
    return lit / 9.0;
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Everything that needs derivatives or samples textures comes first,
    // in uniform control flow: the geometric normal from the position's
    // screen derivatives, and the two plugged-in functions (called for
    // every fragment, with grid == NONE where the object has no grid).
    let to_eye = frame.eye - in.pos;
    var ng = cross(dpdx(in.pos), dpdy(in.pos));
    // A degenerate triangle's zero normal would make the pixel NaN: look
    // back at the eye instead.
    let n_vertex = select(
        normalize(to_eye),
        normalize(in.normal),
        dot(in.normal, in.normal) > 1e-30,
    );
    let n_mapped = shading_normal(in.triangle, in.bary, n_vertex);
    var n = select(n_vertex, n_mapped, (frame.flags & FLAG_NORMAL_MAPS) != 0u);
    if !front {
        n = -n;
    }
    let e_indirect = indirect_irradiance(object.grid, in.pos, n);

    if !front && object.two_sided == 0u {
        return vec4<f32>(0.0, 0.0, 0.0, 1.0);
    }
    // Silhouette fragments can have degenerate derivatives: fall back on
    // the shading normal there.
    ng = select(n, normalize(ng), dot(ng, ng) > 1e-30);
    if dot(ng, to_eye) < 0.0 {
        ng = -ng;
    }
    var radiance = vec3<f32>(0.0);
    if (frame.flags & FLAG_EMITTED) != 0u {
        radiance += object.emission;
    }
    var e = vec3<f32>(0.0);
    if (frame.flags & FLAG_DIRECT) != 0u {
        e += frame.ambient;
        for (var i = 0u; i < frame.light_count; i++) {
            let l = lights[i];
            e += light_irradiance(l, in.pos, n, ng);
        }
    }
    if (frame.flags & FLAG_INDIRECT) != 0u && object.grid != NONE {
        e += e_indirect;
    }
    radiance += object.albedo / PI * e;
    return vec4<f32>(radiance, 1.0);
}
