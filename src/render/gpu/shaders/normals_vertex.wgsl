// Vertex normals only: the stand-in for normals.wgsl (the tile pages) with
// the same signature, and an empty bind group at @group(3).

// The unit shading normal of global triangle `tri` at barycentric `bary`
// (weights of its corners 0, 1, 2), given the interpolated vertex normal.
fn shading_normal(tri: u32, bary: vec3<f32>, n_vertex: vec3<f32>) -> vec3<f32> {
    return n_vertex;
}
