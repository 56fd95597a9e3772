//! The tile pool and `shading_normal` against the CPU's `TileSampler`
//! (the helpers are shared with `stream.rs`).
//!
//! A compute pass evaluates `shading_normal` (the forward pass's function,
//! composed from `normals.wgsl` as the forward module is) at many triangles
//! and barycentric coordinates; the test compares each result with
//! `TileSampler::normal` within the angular bound derived below.

use glam::Vec3;
use ivga::format::tiles::atlas::Atlas;
use ivga::format::tiles::sample::{taps, TileSampler};
use ivga::format::{self, example, oct, AssetWriter, Mesh, TilePage, WriteOptions};
use ivga::render::gpu::pages::{PageImage, TileUpload};
use ivga::render::gpu::shaders::{validate, Module, NORMALS};
use ivga::render::gpu::tiles::{
    page_shapes, TileObject, TilePageEntry, TilePool, TileTri, GUTTER, MAX_OBJECTS, TILE_NONE,
};
use ivga::render::gpu::Gpu;
use wgpu::util::DeviceExt;

use super::gpu;

/// The evaluation kernel: one query a thread, `shading_normal` and
/// `tile_residency` written back. `Query` is kept in sync with the
/// struct of the same name below.
const EVAL: &str = r#"
struct Query {
    tri: u32,
    u: f32,
    v: f32,
    pad: u32,
    n_vertex: vec4<f32>,
}
@group(0) @binding(0) var<storage, read> queries: array<Query>;
@group(0) @binding(1) var<storage, read_write> results: array<vec4<f32>>;

@compute @workgroup_size(64)
fn eval(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= arrayLength(&queries) {
        return;
    }
    let q = queries[i];
    let n = shading_normal(q.tri, vec3<f32>(1.0 - q.u - q.v, q.u, q.v), q.n_vertex.xyz);
    results[i] = vec4<f32>(n, f32(tile_residency(q.tri)));
}
"#;

const EVAL_MODULE: Module = Module {
    name: "tiles test eval",
    parts: &[NORMALS, EVAL],
};

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct Query {
    pub tri: u32,
    pub u: f32,
    pub v: f32,
    pub pad: u32,
    pub n_vertex: [f32; 4],
}

/// `shading_normal` and `tile_residency` of every query, on the device.
pub(super) fn evaluate(g: &Gpu, pool: &TilePool, queries: &[Query]) -> Vec<[f32; 4]> {
    let d = &g.device;
    let source = EVAL_MODULE.source();
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("tiles eval"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let io_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[storage(0, true), storage(1, false)],
    });
    let empty = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[],
    });
    let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &[
            Some(&io_layout),
            Some(&empty),
            Some(&empty),
            Some(pool.bind_group_layout()),
        ],
        immediate_size: 0,
    });
    let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: None,
        layout: Some(&layout),
        module: &module,
        entry_point: Some("eval"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(queries),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (queries.len() * 16) as u64;
    let output = d.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = d.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let io = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &io_layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let none = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &empty,
        entries: &[],
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &io, &[]);
        pass.set_bind_group(1, &none, &[]);
        pass.set_bind_group(2, &none, &[]);
        pass.set_bind_group(3, pool.bind_group(), &[]);
        pass.dispatch_workgroups((queries.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &readback, 0, size);
    g.queue.submit([enc.finish()]);
    readback.map_async(wgpu::MapMode::Read, .., |r| r.expect("readback maps"));
    d.poll(wgpu::PollType::wait_indefinitely())
        .expect("the device finishes");
    let bytes = readback.get_mapped_range(..).expect("a mapped range");
    bytemuck::cast_slice::<u8, [f32; 4]>(&bytes).to_vec()
}

/// Unit roundoff of binary32.
pub(super) const EPS: f32 = f32::EPSILON / 2.0;

/// The bound on the angle between the GPU's and the CPU's filtered normal,
/// from the arithmetic (WGSL's accuracy: `+ - *` correctly rounded, `/`
/// within 2.5 ULP, `sqrt` as `1 / inverseSqrt`, 4.5 ULP; contraction into
/// FMA allowed), in units of the unit roundoff `eps`:
/// - decode: `px = q / 65535 * 2 - 1` is within 6 eps, `z = 1 - |px| - |py|`
///   within 14, the fold within 8 + 14 (the two branches meet at `z = 0`),
///   so the unnormalised vector moves by at most `22 sqrt 3` eps while its
///   length is at least `1 / sqrt 3`: a turn of 66 eps, and the division by
///   a length within `(100 / (2 / sqrt 3) + 4.5)` eps relative adds at most
///   160 eps of length: every decoded texel within 230 eps of the CPU's;
/// - taps: `u R - 0.5` differs by at most `R eps` (FMA or not), so a weight
///   moves by `R eps` (a floor that lands on the other texel is
///   continuous: the weight is then 0 or 1 on both sides), and each of
///   the three lerps of components within 2 apart adds `2 R eps` and 3 eps
///   of rounding: the blend is within `sqrt 3 (230 + 4 R + 9)` eps;
/// - renormalisation: the direction of a vector of length `l` moved by `d`
///   turns by at most `asin(d / l) <= pi/2 d / l`, plus 8 eps for the
///   division's rounding.
///
/// `texel` adds a bound on how far each decoded texel may be from the
/// CPU's beyond that arithmetic (a codec decoded on the device against the
/// CPU's decode and OCT16 re-encoding): the blend is a convex combination
/// of the texels, so it moves by at most the largest of the four.
pub(super) fn bound(r: usize, blend_len: f32, texel: f32) -> f32 {
    let d = 3f32.sqrt() * (230.0 + 4.0 * r as f32 + 9.0) * EPS + texel;
    std::f32::consts::FRAC_PI_2 * d / blend_len + 8.0 * EPS
}

/// Length of the CPU's bilinear blend before renormalisation.
pub(super) fn blend_len(tile: &[[u16; 2]], r: usize, u: f32, v: f32) -> f32 {
    let (s0, s1, fs) = taps(u, r);
    let (t0, t1, ft) = taps(v, r);
    let at = |s: usize, t: usize| Vec3::from(oct::decode(tile[t * r + s]));
    let (a, b, c, d) = (at(s0, t0), at(s1, t0), at(s0, t1), at(s1, t1));
    let bottom = a + (b - a) * fs;
    let top = c + (d - c) * fs;
    (bottom + (top - bottom) * ft).length()
}

/// The interpolated, unnormalised vertex normal (as `vertex_normal` sums).
pub(super) fn vertex_sum(mesh: &Mesh, tri: usize, u: f32, v: f32) -> [f32; 4] {
    let w = [1.0 - u - v, u, v];
    let mut n = [0.0f32; 4];
    for (k, &i) in mesh.triangles[tri].iter().enumerate() {
        for (a, c) in n.iter_mut().zip(mesh.normals[i as usize]) {
            *a += w[k] * c;
        }
    }
    n
}

/// Barycentric samples of a tile of `R`: texel centres, their midpoints,
/// the edges and corners, and points outside the tile that clamp.
pub(super) fn samples(r: usize, seed: u32) -> Vec<(f32, f32)> {
    let mut s = vec![
        (0.0, 0.0),
        (1.0, 0.0),
        (0.0, 1.0),
        (0.5, 0.5),
        (-0.2, 0.3),
        (0.4, 1.3),
    ];
    let c = |i: usize| (i as f32 + 0.5) / r as f32;
    s.push((c(seed as usize % r), c((seed as usize / 3) % r)));
    s.push((c(0) + 0.5 / r as f32, c(r / 2)));
    // A few pseudo-random points over the half u + v <= 1 (xorshift).
    let mut x = seed.wrapping_mul(2654435761).max(1);
    for _ in 0..4 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let u = (x & 0xffff) as f32 / 65535.0;
        let v = (x >> 16) as f32 / 65535.0;
        s.push(if u + v <= 1.0 {
            (u, v)
        } else {
            (1.0 - u, 1.0 - v)
        });
    }
    s
}

pub(super) fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
    let (a, b) = (Vec3::from(a), Vec3::from(b));
    a.cross(b).length().atan2(a.dot(b))
}

/// Builds the 1k-point statue fixture into an asset with 8x8 tiles.
pub(super) fn baked_statue(dir: &std::path::Path) -> std::path::PathBuf {
    let out = dir.join("statue.ivga");
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    );
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args([
            "build",
            fixture,
            "--triangles",
            "1000",
            "--tile-res",
            "8",
            "-q",
            "-o",
        ])
        .arg(&out)
        .status()
        .expect("ivga runs");
    assert!(status.success(), "ivga build failed");
    out
}

/// Compares the device's `shading_normal` with the CPU sampler at every
/// triangle: resident pages within [`bound`], others (and triangles without
/// a tile) the vertex normal within 16 eps (one normalisation: the sum of
/// squares, its root and three divisions); `tile_residency` 2, 1 or 0.
pub(super) fn check_against_cpu(
    g: &Gpu,
    pool: &TilePool,
    mesh: &Mesh,
    first_triangle: u32,
    pages: &[TilePage],
) -> (usize, usize) {
    check_against_cpu_with(g, pool, mesh, first_triangle, pages, &|_, _, _| 0.0)
}

/// [`check_against_cpu`] where texel `(s, t)` of triangle `tri`'s tile may
/// differ from the CPU's by `texel(tri, s, t)` more than the arithmetic
/// allows (see [`bound`]).
pub(super) fn check_against_cpu_with(
    g: &Gpu,
    pool: &TilePool,
    mesh: &Mesh,
    first_triangle: u32,
    pages: &[TilePage],
    texel: &dyn Fn(usize, usize, usize) -> f32,
) -> (usize, usize) {
    let resident: Vec<TilePage> = pages
        .iter()
        .enumerate()
        .filter(|(i, _)| pool.layer_of(*i as u32).is_some())
        .map(|(_, p)| p.clone())
        .collect();
    let sampler = TileSampler::new(mesh, &resident);
    let all = TileSampler::new(mesh, pages);
    let mut queries = Vec::new();
    for tri in 0..mesh.triangles.len() {
        let r = all.resolution(tri).map_or(1, usize::from);
        for (u, v) in samples(r, tri as u32) {
            queries.push(Query {
                tri: first_triangle + tri as u32,
                u,
                v,
                pad: 0,
                n_vertex: vertex_sum(mesh, tri, u, v),
            });
        }
    }
    let got = evaluate(g, pool, &queries);
    let (mut tiled, mut vertex) = (0, 0);
    let (mut worst, mut identical) = (0.0f32, 0usize);
    for (q, n) in queries.iter().zip(&got) {
        let tri = (q.tri - first_triangle) as usize;
        let want = sampler.normal(tri, q.u, q.v).expect("a triangle");
        let gpu_n = [n[0], n[1], n[2]];
        let err = angle(gpu_n, want);
        let address = mesh.tiles[tri];
        match sampler.resolution(tri) {
            Some(r) => {
                let page = resident
                    .iter()
                    .find(|p| p.page == address.page)
                    .expect("resident");
                let tile = page.tile(address.slot as usize).expect("the slot");
                let r = usize::from(r);
                let (s0, s1, _) = taps(q.u, r);
                let (t0, t1, _) = taps(q.v, r);
                let extra = [(s0, t0), (s1, t0), (s0, t1), (s1, t1)]
                    .iter()
                    .map(|&(s, t)| texel(tri, s, t))
                    .fold(0.0, f32::max);
                let b = bound(r, blend_len(tile, r, q.u, q.v), extra);
                assert!(
                    err <= b,
                    "triangle {tri} at ({}, {}): {err:e} rad > {b:e}",
                    q.u,
                    q.v
                );
                assert_eq!(n[3], 2.0, "triangle {tri} resident");
                worst = worst.max(err / b);
                identical += usize::from(gpu_n == want);
                tiled += 1;
            }
            None => {
                assert!(
                    err <= 16.0 * EPS,
                    "triangle {tri}: vertex normal off by {err:e} rad"
                );
                let has_tile = all.tile_normal(address, 0.0, 0.0).is_some();
                assert_eq!(
                    n[3],
                    if has_tile { 1.0 } else { 0.0 },
                    "triangle {tri} residency"
                );
                vertex += 1;
            }
        }
    }
    eprintln!(
        "{tiled} tiled samples ({identical} bit-identical, worst {worst:e} of the bound), {vertex} vertex-normal"
    );
    (tiled, vertex)
}

#[test]
fn shading_normal_matches_the_cpu_sampler_on_a_baked_statue() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = baked_statue(dir.path());
    let asset = format::open_file(&path).expect("the asset opens");
    let mesh = asset.mesh().expect("a mesh");
    let shapes: Vec<_> = page_shapes(&asset)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("headers");
    let pages: Vec<TilePage> = shapes
        .iter()
        .map(|s| asset.tile_page(s.id).expect("a page"))
        .collect();
    let budget = 1 << 30;
    let mut pool =
        TilePool::new(g, &mesh, 0, &shapes, budget, TileUpload::Decoded).expect("a pool");
    for (i, p) in pages.iter().enumerate() {
        let atlas = Atlas::pack(p, GUTTER).expect("an atlas");
        let image = PageImage::oct16(&atlas, shapes[i].tiles);
        pool.upload(&g.queue, i as u32, &image).expect("room");
    }
    pool.flush(&g.queue);
    let (tiled, vertex) = check_against_cpu(g, &pool, &mesh, 0, &pages);
    assert!(tiled > 1000 && vertex == 0, "{tiled} {vertex}");
    // Evicted, every triangle falls back to its vertex normal.
    for i in 0..pages.len() {
        pool.evict(i as u32);
    }
    pool.flush(&g.queue);
    let (tiled, vertex) = check_against_cpu(g, &pool, &mesh, 0, &pages);
    assert!(tiled == 0 && vertex > 1000, "{tiled} {vertex}");
}

/// The synthetic height field, 2 (n - 1)^2 triangles in pages of
/// `per_page` tiles of 4 x 4, written to `dir`.
pub(super) fn example_asset(dir: &std::path::Path, side: u32, per_page: u32) -> std::path::PathBuf {
    let p = example::ExampleParams {
        mesh_side: side,
        tile_resolution: 4,
        tiles_per_page: per_page,
        grid3_dims: [2, 2, 2],
        grid2_dims: [2, 2],
        full: None,
        compact: true,
        preview: false,
    };
    let path = dir.join("example.ivga");
    let mut w = AssetWriter::create(&path, WriteOptions::default()).expect("a writer");
    example::write(&mut w, &p).expect("the example");
    w.finish().expect("written");
    path
}

/// Half the pages resident (every other one), with triangles whose address
/// names a page the file lacks or a slot past its page, and the mesh drawn
/// after 40 triangles of another object: each triangle shades with its
/// tile or its vertex normal exactly as the CPU does, and the ids before
/// the mesh and past it have no tile.
#[test]
fn pages_not_resident_and_missing_tiles_give_the_vertex_normal() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let asset = format::open_file(&example_asset(dir.path(), 9, 10)).expect("opens");
    let mut mesh = asset.mesh().expect("a mesh");
    mesh.tiles[0] = format::TileAddress { page: 999, slot: 0 };
    mesh.tiles[1] = format::TileAddress::NONE;
    mesh.tiles[2].slot = 77;
    let shapes: Vec<_> = page_shapes(&asset)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("headers");
    assert!(shapes.len() >= 12, "{} pages", shapes.len());
    let pages: Vec<TilePage> = shapes
        .iter()
        .map(|s| asset.tile_page(s.id).expect("page"))
        .collect();
    let mut pool =
        TilePool::new(g, &mesh, 40, &shapes, 1 << 30, TileUpload::Decoded).expect("a pool");
    for (i, p) in pages.iter().enumerate().filter(|(i, _)| i % 2 == 1) {
        let image = PageImage::oct16(&Atlas::pack(p, GUTTER).expect("atlas"), shapes[i].tiles);
        pool.upload(&g.queue, i as u32, &image).expect("room");
    }
    pool.flush(&g.queue);
    let (tiled, vertex) = check_against_cpu(g, &pool, &mesh, 40, &pages);
    assert!(tiled > 500 && vertex > 500, "{tiled} {vertex}");
    let past = 40 + mesh.triangles.len() as u32;
    let others: Vec<Query> = [0, 39, past, past + 1000]
        .iter()
        .map(|&tri| Query {
            tri,
            u: 0.25,
            v: 0.25,
            pad: 0,
            n_vertex: [0.0, 3.0, 4.0, 0.0],
        })
        .collect();
    for (q, n) in others.iter().zip(evaluate(g, &pool, &others)) {
        let err = angle([n[0], n[1], n[2]], [0.0, 0.6, 0.8]);
        assert!(
            err <= 16.0 * EPS,
            "triangle {} of another object: {n:?}",
            q.tri
        );
        assert_eq!(
            n[3], 0.0,
            "triangle {} of another object has no tile",
            q.tri
        );
    }
}

/// The shared structs of `normals.wgsl` have the Rust layout: naga's sizes
/// and member offsets against `size_of` and the fields' order.
#[test]
fn tile_tables_match_the_shader_layout() {
    let module = validate(&EVAL_MODULE).expect("valid WGSL");
    let layouter = {
        let mut l = naga::proc::Layouter::default();
        l.update(module.to_ctx()).expect("a layout");
        l
    };
    let check = |name: &str, size: usize, members: &[&str]| {
        let (h, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not in the shader"));
        assert_eq!(layouter[h].size as usize, size, "{name}'s size");
        let naga::TypeInner::Struct { members: m, .. } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        let got: Vec<(&str, u32)> = m
            .iter()
            .map(|m| (m.name.as_deref().unwrap_or(""), m.offset))
            .collect();
        let want: Vec<(&str, u32)> = members
            .iter()
            .enumerate()
            .map(|(i, &n)| (n, 4 * i as u32))
            .collect();
        assert_eq!(got, want, "{name}'s members");
    };
    check("TileTri", std::mem::size_of::<TileTri>(), &["page", "slot"]);
    check(
        "TileObject",
        std::mem::size_of::<TileObject>(),
        &["rotation"],
    );
    // The uniform array of objects: `MAX_OBJECTS` of them, 48 bytes each.
    let objects = module
        .global_variables
        .iter()
        .find(|(_, v)| v.name.as_deref() == Some("tile_objects"))
        .map(|(_, v)| v.ty)
        .expect("tile_objects in the shader");
    assert_eq!(
        layouter[objects].size as usize,
        MAX_OBJECTS * std::mem::size_of::<TileObject>()
    );
    check(
        "TilePageEntry",
        std::mem::size_of::<TilePageEntry>(),
        &[
            "layer",
            "resolution",
            "cols",
            "tiles",
            "codec",
            "cell",
            "gutter",
            "frames",
            "object",
        ],
    );
    assert_eq!(std::mem::size_of::<Query>(), 32);
    assert!(module
        .constants
        .iter()
        .any(|(_, c)| c.name.as_deref() == Some("TILE_NONE")));
    assert_eq!(TILE_NONE, u32::MAX);
}
