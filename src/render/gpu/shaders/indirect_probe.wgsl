// Evaluates indirect_irradiance at a list of points (render/gpu/indirect.rs
// `Indirect::probe`): the same function the forward pass calls, for
// checking it against the CPU reconstruction. Composed after indirect.wgsl.
//
// Layout shared with indirect.rs (`ProbeQuery`): keep in sync.

struct ProbeQuery {
    // xyz: scene point; w: the grid index, bit-cast.
    p: vec4<f32>,
    // xyz: unit normal; w unused.
    n: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> probe_queries: array<ProbeQuery>;
@group(0) @binding(1) var<storage, read_write> probe_results: array<vec4<f32>>;

@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= arrayLength(&probe_queries)) {
        return;
    }
    let q = probe_queries[i];
    probe_results[i] = vec4<f32>(indirect_irradiance(bitcast<u32>(q.p.w), q.p.xyz, q.n.xyz), 1.0);
}
