// Declarations every pass of the renderer shares: the per-frame, per-object
// and per-light uniform structs (each kept in sync with its #[repr(C)] twin
// in src/render/gpu/scene.rs or forward.rs, checked by tests/gpu/layout.rs),
// the frame's flags and the light kinds. Positions are in the world frame:
// scene coordinates minus the scene's origin (GpuScene::origin), in f32.

const PI: f32 = 3.14159265358979;

// Frame.flags bits: which terms the forward pass adds.
const FLAG_DIRECT: u32 = 1u;
const FLAG_INDIRECT: u32 = 2u;
const FLAG_NORMAL_MAPS: u32 = 4u;
// Emitters seen straight through a pixel (light shapes, emitting objects)
// are drawn with their radiance, as `ivga reference --quantity total` does.
const FLAG_EMITTED: u32 = 8u;

// Light.kind values (light::lights::Light's variants shaded directly).
const LIGHT_POINT: u32 = 0u;
const LIGHT_SPOT: u32 = 1u;
const LIGHT_DIRECTIONAL: u32 = 2u;
const LIGHT_RECT: u32 = 3u;
const LIGHT_DISK: u32 = 4u;

// No grid, no shadow map.
const NONE: u32 = 0xffffffffu;

// Kept in sync with forward.rs's FrameUniform.
struct Frame {
    view_proj: mat4x4<f32>,
    eye: vec3<f32>,
    light_count: u32,
    // Irradiance (W/m^2) added to the direct light everywhere: pi times an
    // asset rig's ambient radiance, zero for scenes.
    ambient: vec3<f32>,
    flags: u32,
    // Shadow-map texel size (1 / side) and the depth bias in texels.
    shadow_texel: f32,
    shadow_bias: f32,
    shadow_count: u32,
    _pad0: u32,
}

// Kept in sync with scene.rs's ObjectUniform.
struct Object {
    // Object to world. Scene loads place vertices in the world frame
    // already (identity here); a viewer moves an object by this alone.
    model: mat4x4<f32>,
    albedo: vec3<f32>,
    // Index into the grid atlas (indirect.wgsl), NONE without a grid.
    grid: u32,
    // Emitted radiance, W/(m^2 sr).
    emission: vec3<f32>,
    // The object's first triangle in the scene's global numbering.
    first_triangle: u32,
    two_sided: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Kept in sync with scene.rs's LightUniform. Fields by kind:
// point: position, color = intensity (W/sr);
// spot: position, direction = cone axis, cos_inner, cos_outer, intensity;
// directional: direction = towards the light, color = irradiance (W/m^2);
// rect: position = corner, e1, e2, direction = emitting normal, radiance;
// disk: position = centre, direction = normal, e1 e2 = unit tangents,
//       radius, color = radiance (W/(m^2 sr)).
struct Light {
    kind: u32,
    // First of the light's shadow-map layers (6 for a point or spot
    // light, 6 n^2 for an area light, 1 for a directional one), NONE for
    // an unshadowed light.
    shadow: u32,
    // A directional light's map: its side in world units.
    shadow_extent: f32,
    // A rectangle's or disk's split for its shadows: n sub-patches a side
    // (n x n in all, six cube faces each from its centre: shadow.rs's
    // plan), 0 for other lights.
    shadow_samples: u32,
    position: vec3<f32>,
    cos_inner: f32,
    direction: vec3<f32>,
    cos_outer: f32,
    color: vec3<f32>,
    radius: f32,
    e1: vec3<f32>,
    _pad2: f32,
    e2: vec3<f32>,
    _pad3: f32,
}
