// The viewer's probe view (probe.rs): each grid vertex an instanced
// screen-space square in its tone-mapped irradiance with a dark rim, or a
// magenta cross where the vertex is invalid.

// Kept in sync with `ProbeView` in probe.rs.
struct ProbeView {
    view_projection: mat4x4<f32>,
    eye: vec3<f32>,
    pull: f32,
    viewport: vec2<f32>,
    size: f32,
    _pad: f32,
}

// Kept in sync with `Probe` in probe.rs.
struct Probe {
    pos: vec3<f32>,
    valid: u32,
    colour: vec3<f32>,
    _pad: f32,
}

@group(0) @binding(0) var<uniform> view: ProbeView;
@group(0) @binding(1) var<storage, read> probes: array<Probe>;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    // Position inside the square, -1 to 1.
    @location(0) local: vec2<f32>,
    @location(1) @interpolate(flat) valid: u32,
    @location(2) @interpolate(flat) colour: vec3<f32>,
}

@vertex
fn vs_main(@builtin(vertex_index) v: u32, @builtin(instance_index) i: u32) -> Varyings {
    var corners = array<vec2<f32>, 6>(
        vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(-1.0, 1.0),
        vec2(-1.0, 1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
    );
    let p = probes[i];
    // Towards the eye, but never past it: a grid lying in a wall stays
    // in front of the wall's depth.
    let to_eye = view.eye - p.pos;
    let dist = length(to_eye);
    var pos = p.pos;
    if dist > 0.0 {
        pos = p.pos + to_eye * (min(view.pull, 0.5 * dist) / dist);
    }
    let c = corners[v];
    var clip = view.view_projection * vec4(pos, 1.0);
    // Half the edge in pixels is `size / 2`; NDC spans 2 over the viewport.
    clip = vec4(clip.xy + c * view.size / view.viewport * clip.w, clip.zw);
    var out: Varyings;
    out.clip = clip;
    out.local = c;
    out.valid = p.valid;
    out.colour = p.colour;
    return out;
}

const MAGENTA: vec3<f32> = vec3(1.0, 0.0, 1.0);

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    let a = abs(in.local);
    if in.valid == 0u {
        // The two diagonals, a fifth of the edge thick.
        if abs(a.x - a.y) > 0.4 {
            discard;
        }
        return vec4(MAGENTA, 1.0);
    }
    if max(a.x, a.y) > 0.7 {
        return vec4(0.05, 0.05, 0.05, 1.0);
    }
    return vec4(in.colour, 1.0);
}
