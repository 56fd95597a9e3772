// The viewer's tile-residency overlay (residency.rs): the scene's
// triangles again, each tinted by its tile's state over the shaded frame.

// Kept in sync with `ResidencyView` in residency.rs.
struct ResidencyView {
    view_projection: mat4x4<f32>,
}

@group(0) @binding(0) var<uniform> view: ResidencyView;
// Per triangle (global id): residency.rs's `TileState`.
@group(0) @binding(1) var<storage, read> states: array<u32>;

struct VertexIn {
    // The forward pass's vertex buffer: world-frame position, and the
    // triangle's global id (the normal and corner are not read).
    @location(0) position: vec3<f32>,
    @location(3) triangle: u32,
}

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(flat) state: u32,
}

@vertex
fn vs_main(v: VertexIn) -> Varyings {
    var out: Varyings;
    out.clip = view.view_projection * vec4(v.position, 1.0);
    out.state = states[v.triangle];
    return out;
}

const VERTEX_NORMALS: u32 = 0u;
const RESIDENT: u32 = 1u;
const PENDING: u32 = 2u;

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    switch in.state {
        case RESIDENT: {
            return vec4(0.1, 0.8, 0.1, 0.45);
        }
        case PENDING: {
            return vec4(0.9, 0.8, 0.05, 0.45);
        }
        default: {
            return vec4(0.95, 0.35, 0.0, 0.45);
        }
    }
}
