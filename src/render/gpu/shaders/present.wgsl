// The viewer's present pass (present.rs): the forward pass's linear
// radiance copied pixel for pixel into the swapchain, whose sRGB format
// encodes it as `ivga render` encodes its PNG (clamped to [0, 1]).

@group(0) @binding(0) var radiance: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    // One triangle covering the viewport: (-1,-1), (3,-1), (-1,3).
    let x = f32((v & 1u) << 2u) - 1.0;
    let y = f32((v & 2u) << 1u) - 1.0;
    return vec4(x, y, 0.0, 1.0);
}

@fragment
fn fs_main(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let c = textureLoad(radiance, vec2<i32>(p.xy), 0).rgb;
    return vec4(clamp(c, vec3(0.0), vec3(1.0)), 1.0);
}
