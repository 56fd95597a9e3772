// No indirect light: the stand-in for indirect.wgsl (the grid atlas) with
// the same signature, and an empty bind group at @group(2).

// Irradiance (W/m^2) at world-frame point `p` with unit normal `n` from
// grid `grid` of the atlas.
fn indirect_irradiance(grid: u32, p: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(0.0);
}
