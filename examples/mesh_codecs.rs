//! Sizes of an asset's mesh under candidate mesh codecs, to choose the
//! format's compact mesh from measurements (issue 24): bytes a triangle
//! after zstd for each stream (positions, normals, indices, tile
//! addresses, colours) and in all, against the asset's `MESH` chunk as
//! stored, and the position error each quantisation step gives.
//!
//! Candidates, each stream zstd-compressed on its own at the writer's level:
//! - `float`: format 1.x's layout (f32 positions and normals, u32 indices
//!   and addresses), as one chunk (the asset's own `MESH` bytes).
//! - `quant`: positions quantised on a grid of step `cell * REL` over the
//!   mesh's bounds (error at most half a step per axis), normals in OCT16,
//!   indices as deltas from the previous triangle's first index, tile
//!   addresses as deltas, byte planes.
//! - `meshopt`: the same quantised vertices through meshoptimizer's vertex
//!   codec and its index codec, after its vertex-fetch reorder (the
//!   triangle order is kept, so that pages stay spatially coherent), and
//!   with the vertex-cache reorder too (triangles permuted; their tile
//!   addresses follow them).
//!
//! Usage: `cargo run --release --example mesh_codecs -- ASSET CELL [REL...]`
//! (REL defaults to 1/16 1/64 1/256). One JSON object a line.

use std::fs::File;

use ivga::format::{oct, Asset, ChunkKind, FileSource};

fn zstd(b: &[u8]) -> usize {
    zstd::bulk::compress(b, 19).map_or(usize::MAX, |c| c.len())
}

/// `u32` columns split into four byte planes, so that zstd sees the
/// near-constant high bytes apart from the noisy low ones.
fn planes(v: &[u32]) -> Vec<u8> {
    let mut out = vec![0u8; 4 * v.len()];
    for (i, x) in v.iter().enumerate() {
        for b in 0..4 {
            out[b * v.len() + i] = (x >> (8 * b)) as u8;
        }
    }
    out
}

fn zigzag(d: i64) -> u32 {
    ((d << 1) ^ (d >> 63)) as u32
}

/// Tile addresses in triangle order: when every page's slots are given in
/// triangle order (as the reference writer gives them), only the page of
/// each triangle is stored (as a delta) and the slot is implied by a
/// counter per page; otherwise `(page, slot)` deltas. The first element
/// says which.
fn tile_stream(tiles: &[ivga::format::TileAddress], order: &[usize]) -> Vec<u32> {
    let mut next: std::collections::HashMap<u32, u32> = Default::default();
    let implicit = order.iter().all(|&i| {
        let a = tiles[i];
        let n = next.entry(a.page).or_insert(0);
        let ok = a.page == u32::MAX || a.slot == *n;
        *n += 1;
        ok
    });
    let (mut pp, mut ps) = (0i64, 0i64);
    let mut out = vec![u32::from(implicit)];
    for &i in order {
        let a = tiles[i];
        let (p, s) = (i64::from(a.page), i64::from(a.slot));
        out.push(zigzag(p - pp));
        if !implicit {
            out.push(zigzag(s - ps - 1));
        }
        (pp, ps) = (p, s);
    }
    out
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = || anyhow::anyhow!("usage: mesh_codecs ASSET CELL [REL...]");
    let path = args.next().ok_or_else(usage)?;
    let cell: f32 = args.next().ok_or_else(usage)?.parse()?;
    let mut rels: Vec<f32> = args.map(|s| s.parse()).collect::<Result<_, _>>()?;
    if rels.is_empty() {
        rels = vec![1.0 / 16.0, 1.0 / 64.0, 1.0 / 256.0];
    }
    let asset = Asset::open(FileSource::new(File::open(&path)?)?)?;
    let mesh = asset.mesh()?;
    let t = mesh.triangles.len();
    let v = mesh.positions.len();
    let stored = asset
        .toc()
        .iter()
        .find(|e| e.kind == ChunkKind::Mesh)
        .map_or(0, |e| e.raw.stored_size as usize);
    println!(
        "{{\"codec\":\"float\",\"triangles\":{t},\"vertices\":{v},\"bytes\":{stored},\"bytes_per_triangle\":{:.3}}}",
        stored as f64 / t as f64
    );

    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in &mesh.positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let normals: Vec<u32> = mesh
        .normals
        .iter()
        .map(|&n| {
            let q = oct::encode(n);
            u32::from(q[0]) | u32::from(q[1]) << 16
        })
        .collect();
    let tiles = tile_stream(&mesh.tiles, &(0..t).collect::<Vec<_>>());
    let colour_bytes = mesh.colours.as_ref().map_or(0, |c| zstd(&c.concat()));

    for &rel in &rels {
        let step = cell * rel;
        let quant: Vec<[u32; 3]> = mesh
            .positions
            .iter()
            .map(|p| std::array::from_fn(|k| ((p[k] - lo[k]) / step).round() as u32))
            .collect();
        let max_err = mesh
            .positions
            .iter()
            .zip(&quant)
            .map(|(p, q)| {
                (0..3)
                    .map(|k| (lo[k] + q[k] as f32 * step - p[k]).powi(2))
                    .sum::<f32>()
                    .sqrt()
            })
            .fold(0.0f32, f32::max);
        let bits = (0..3)
            .map(|k| (((hi[k] - lo[k]) / step).round() + 1.0).log2().ceil() as u32)
            .max()
            .unwrap_or(0);

        // quant: delta-coded columns in byte planes.
        let pos_delta: Vec<u32> = (0..3)
            .flat_map(|k| {
                let quant = &quant;
                (0..v).map(move |i| {
                    let prev = if i == 0 { 0 } else { quant[i - 1][k] };
                    zigzag(i64::from(quant[i][k]) - i64::from(prev))
                })
            })
            .collect();
        let idx_delta: Vec<u32> = {
            let mut prev = 0i64;
            let mut out = Vec::with_capacity(3 * t);
            for tri in &mesh.triangles {
                let a = i64::from(tri[0]);
                out.push(zigzag(a - prev));
                out.push(zigzag(i64::from(tri[1]) - a));
                out.push(zigzag(i64::from(tri[2]) - a));
                prev = a;
            }
            out
        };
        let q_pos = zstd(&planes(&pos_delta));
        let q_nrm = zstd(&planes(&normals));
        let q_idx = zstd(&planes(&idx_delta));
        let q_til = zstd(&planes(&tiles));
        report(
            "quant",
            rel,
            step,
            bits,
            max_err,
            t,
            [q_pos, q_nrm, q_idx, q_til, colour_bytes],
        );

        // meshopt: one vertex stream [x, y, z, normal] of u32.
        for cache in [false, true] {
            let mut indices: Vec<u32> = mesh.triangles.concat();
            let mut tile_order: Vec<usize> = (0..t).collect();
            if cache {
                // Keep the permutation: reorder the triangles, then find
                // where each one went by its (sorted) index triple.
                let reordered = meshopt::optimize_vertex_cache(&indices, v);
                let mut key: std::collections::HashMap<[u32; 3], Vec<usize>> = Default::default();
                for (i, tri) in mesh.triangles.iter().enumerate() {
                    key.entry(rotate(*tri)).or_default().push(i);
                }
                tile_order = reordered
                    .chunks_exact(3)
                    .map(|c| {
                        key.get_mut(&rotate([c[0], c[1], c[2]]))
                            .and_then(Vec::pop)
                            .unwrap_or(0)
                    })
                    .collect();
                indices = reordered;
            }
            let verts: Vec<[u32; 4]> = quant
                .iter()
                .zip(&normals)
                .map(|(q, &n)| [q[0], q[1], q[2], n])
                .collect();
            let verts = meshopt::optimize_vertex_fetch(&mut indices, &verts);
            let vb = meshopt::encode_vertex_buffer(&verts)?;
            let ib = meshopt::encode_index_buffer(&indices, verts.len())?;
            let tiles_perm = tile_stream(&mesh.tiles, &tile_order);
            let name = if cache { "meshopt-cache" } else { "meshopt" };
            report(
                name,
                rel,
                step,
                bits,
                max_err,
                t,
                [
                    zstd(&vb),
                    0,
                    zstd(&ib),
                    zstd(&planes(&tiles_perm)),
                    colour_bytes,
                ],
            );
        }
    }
    Ok(())
}

/// A triangle's indices rotated to start at the smallest (the same
/// triangle after a cache reorder, which keeps the winding).
fn rotate(t: [u32; 3]) -> [u32; 3] {
    let m = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

fn report(name: &str, rel: f32, step: f32, bits: u32, max_err: f32, t: usize, b: [usize; 5]) {
    let total: usize = b.iter().sum();
    println!(
        "{{\"codec\":\"{name}\",\"rel_step\":{rel},\"step\":{step:e},\"bits\":{bits},\"max_position_error\":{max_err:e},\"max_error_over_cell\":{:.5},\"vertices\":{},\"normals\":{},\"indices\":{},\"tiles\":{},\"colours\":{},\"bytes\":{total},\"bytes_per_triangle\":{:.3}}}",
        max_err / (step / rel),
        b[0],
        b[1],
        b[2],
        b[3],
        b[4],
        total as f64 / t as f64
    );
}
