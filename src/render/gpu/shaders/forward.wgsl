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

// Irradiance of a polygon of unit radiance at a point with unit normal n,
// the polygon's corners q[0..count] relative to the point and already
// clipped to the hemisphere n.q >= 0: Lambert's formula
// E = 1/2 |sum_i angle(q_i, q_i+1) n . unit(q_i x q_i+1)| (Lambert 1760;
// Arvo, "Applications of irradiance tensors", SIGGRAPH 1995, eq. 2). The
// angle as atan2(|a x b|, a . b) keeps the precision of small, far lights.
fn polygon_irradiance(q: ptr<function, array<vec3<f32>, 20>>, count: u32, n: vec3<f32>) -> f32 {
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

// Clips the convex polygon p[0..count] (relative to the shading point) to
// the half space n.q >= 0 (Sutherland-Hodgman), into q; returns q's count.
fn clip_to_horizon(
    p: ptr<function, array<vec3<f32>, 20>>,
    count: u32,
    n: vec3<f32>,
    q: ptr<function, array<vec3<f32>, 20>>,
) -> u32 {
    var m = 0u;
    for (var i = 0u; i < count; i++) {
        let a = (*p)[i];
        let b = (*p)[(i + 1u) % count];
        let da = dot(n, a);
        let db = dot(n, b);
        if da >= 0.0 {
            (*q)[m] = a;
            m++;
        }
        if (da >= 0.0) != (db >= 0.0) {
            (*q)[m] = a + (b - a) * (da / (da - db));
            m++;
        }
    }
    return m;
}

// Sides of the regular polygon standing in for a disk light (its radius
// enlarged so that the areas agree: see forward.rs's module docs).
const DISK_SIDES: u32 = 16u;

// Irradiance (W/m^2) from light l at point x with shading normal n and
// geometric normal ng (both facing the eye), unshadowed (shadow_visibility
// below says how much of it arrives). As in the path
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
            return l.color * (falloff * max(dot(n, wi), 0.0) / dist2);
        }
        case LIGHT_DIRECTIONAL: {
            if dot(ng, l.direction) <= 0.0 {
                return vec3<f32>(0.0);
            }
            return l.color * max(dot(n, l.direction), 0.0);
        }
        case LIGHT_RECT, LIGHT_DISK: {
            // One-sided: only the side the normal points to is lit.
            if dot(x - l.position, l.direction) <= 0.0 {
                return vec3<f32>(0.0);
            }
            var p: array<vec3<f32>, 20>;
            var count = 4u;
            if l.kind == LIGHT_RECT {
                let c = l.position - x;
                p[0] = c;
                p[1] = c + l.e1;
                p[2] = c + l.e1 + l.e2;
                p[3] = c + l.e2;
            } else {
                // 2 pi / N, and the circumradius of the equal-area N-gon.
                let step = 2.0 * PI / f32(DISK_SIDES);
                let r = l.radius * sqrt(step / sin(step));
                count = DISK_SIDES;
                for (var k = 0u; k < DISK_SIDES; k++) {
                    let a = step * f32(k);
                    p[k] = l.position - x + r * (cos(a) * l.e1 + sin(a) * l.e2);
                }
            }
            var q: array<vec3<f32>, 20>;
            let m = clip_to_horizon(&p, count, n, &q);
            if m < 3u {
                return vec3<f32>(0.0);
            }
            return l.color * polygon_irradiance(&q, m, n);
        }
        default: {
            return vec3<f32>(0.0);
        }
    }
}

// Where a light's shadow maps are seen from: its position, a rectangle's
// or disk's centre (shadow.rs's shadow_centre).
fn shadow_centre(l: Light) -> vec3<f32> {
    if l.kind == LIGHT_RECT {
        return l.position + 0.5 * (l.e1 + l.e2);
    }
    return l.position;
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

// The fraction of light l reaching x (geometric normal ng, facing the
// eye and, where the light counts at all, the light): 3x3 taps of 2x2
// bilinear PCF in l's shadow map, at x moved off its surface along ng by
// frame.shadow_bias texels of the map at x's distance (normal-offset
// bias), so that a lit surface does not shadow itself.
fn shadow_visibility(l: Light, x: vec3<f32>, ng: vec3<f32>) -> f32 {
    if l.shadow == NONE {
        return 1.0;
    }
    var layer = l.shadow;
    var texel = l.shadow_extent * frame.shadow_texel;
    if l.kind != LIGHT_DIRECTIONAL {
        let v = x - shadow_centre(l);
        layer += cube_face(v);
        // A face spans 90 degrees: 2 d across at distance d on its axis.
        texel = 2.0 * max(abs(v.x), max(abs(v.y), abs(v.z))) * frame.shadow_texel;
    }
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
    let n_vertex = normalize(in.normal);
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
            e += light_irradiance(l, in.pos, n, ng) * shadow_visibility(l, in.pos, ng);
        }
    }
    if (frame.flags & FLAG_INDIRECT) != 0u && object.grid != NONE {
        e += e_indirect;
    }
    radiance += object.albedo / PI * e;
    return vec4<f32>(radiance, 1.0);
}
