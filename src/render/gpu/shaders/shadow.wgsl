// The shadow pass: every shadow-casting object's triangles, depth only,
// into one layer of the shadow-map array seen from a light (a cube face of
// a point, spot, rectangle or disk light; an orthographic view along a
// directional light). Composed after common.wgsl. The forward pass reads
// the maps back in shadow_visibility (forward.wgsl).

// The layer's world-to-clip matrix (shadow.rs's ShadowMaps::views), at a
// dynamic offset per layer.
@group(0) @binding(0) var<uniform> shadow_view: mat4x4<f32>;
@group(1) @binding(0) var<uniform> object: Object;

@vertex
fn vs_shadow(@location(0) position: vec3<f32>) -> @builtin(position) vec4<f32> {
    return shadow_view * (object.model * vec4<f32>(position, 1.0));
}
