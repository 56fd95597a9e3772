//! Every texel codec through the pool: pages read by the streamer's
//! worker path ([`read_page`]) as stored and decoded on the CPU, and
//! `shading_normal` against both the CPU sampler over `Asset::tile_page`
//! and the CPU's filter of the stored codes, each within a bound derived
//! from the codec's quantisation and the arithmetic (see `tiles.rs`).

use glam::Vec3;
use ivga::format::tiles::codec::{TexelCodec, TileFrame};
use ivga::format::tiles::compact::TileIndex;
use ivga::format::tiles::sample::taps;
use ivga::format::{self, example, oct, AssetWriter, Mesh, TileEncoding, TilePage, WriteOptions};
use ivga::render::gpu::pages::{read_page, GpuCodec, PoolFormat, TileUpload};
use ivga::render::gpu::tiles::{page_shapes, TilePool};
use ivga::render::gpu::Gpu;

use super::gpu;
use super::tiles::{
    angle, bound, check_against_cpu_with, evaluate, samples, vertex_sum, Query, EPS,
};

/// The height field with its pages stored in `codec` (one mip level below
/// level 0, which the pool does not read), tiles of `r`.
fn coded_asset(dir: &std::path::Path, codec: TexelCodec, r: u16) -> std::path::PathBuf {
    let p = example::ExampleParams {
        mesh_side: 9,
        tile_resolution: r,
        tiles_per_page: 10,
        grid3_dims: [2, 2, 2],
        grid2_dims: [2, 2],
        full: None,
        compact: true,
        preview: false,
    };
    let path = dir.join(format!("example-{}.ivga", codec.name()));
    let mut w = AssetWriter::create(&path, WriteOptions::default())
        .expect("a writer")
        .with_tile_encoding(TileEncoding { codec, mips: 1 });
    example::write(&mut w, &p).expect("the example");
    w.finish().expect("written");
    path
}

/// OCT16's round-trip bound (`format::oct`): the CPU reference re-encodes
/// every decoded texel as OCT16, the device decodes the stored codes.
const OCT16_BOUND: f32 = 1e-4;

/// How far the device's tangent frame of `f` at the centre of texel
/// `(s, t)` of a tile of `r` may turn a local vector away from the CPU's,
/// from the arithmetic (as [`bound`]: each `+ - *` one rounding, FMA or
/// not, `/` 2.5 ULP, `sqrt` 4.5 ULP), in radians:
/// - `n = n0 + u (n1 - n0) + v (n2 - n0)`: five operations on terms of
///   magnitude at most 2, within 10 eps; normalised (a sum of squares,
///   the root, the reciprocal, three products), it turns by `10 eps / |n|`
///   and its length is within 10 eps: `dn = (10 / |n| + 10) eps`;
/// - `t = e - (e . n) n`: 8 roundings of terms of `|e|`, and `n`'s error
///   twice: within `(8 eps + 2 dn) |e|`, turning the normalised tangent by
///   that over `|t|`, plus 10 eps: `dt`;
/// - `b = n x t`: `dn + dt + 4 eps`; `l.x T + l.y B + l.z N` for a unit
///   `l`: the three errors and 5 roundings, then 10 eps to normalise.
fn frame_bound(f: &TileFrame, r: usize, s: usize, t: usize) -> f32 {
    let (u, v) = ((s as f32 + 0.5) / r as f32, (t as f32 + 0.5) / r as f32);
    let [n0, n1, n2] = f.normals;
    let n_raw = n0 + u * (n1 - n0) + v * (n2 - n0);
    let n = n_raw.normalize_or(f.face);
    let t_raw = f.edge - f.edge.dot(n) * n;
    let dn = (10.0 / n_raw.length().max(EPS) + 10.0) * EPS;
    let dt = (8.0 * EPS + 2.0 * dn) * f.edge.length() / t_raw.length().max(EPS) + 10.0 * EPS;
    let db = dn + dt + 4.0 * EPS;
    dn + dt + db + 15.0 * EPS
}

/// The bound of one texel of `codec` decoded on the device against the
/// CPU's decode re-encoded as OCT16 (`n_cpu`, the reference's texel, and
/// `f` its slot's frame):
/// - OCT16: the same codes, nothing beyond the arithmetic;
/// - OCT8: [`OCT16_BOUND`], the reference's re-encoding;
/// - the local codecs: that and [`frame_bound`];
/// - BC5: those and the block decode: a device may round the 3-bit
///   interpolation between a block's endpoints differently from the CPU's
///   decoder (texpresso's, to 8 bits), by at most one 8-bit step, `2 / 255`
///   in each of `x` and `y`; on the upper hemisphere `z = sqrt(1 - x^2 -
///   y^2)` turns the normal by at most `|dxy| / z`, `z` the local height,
///   which the reference's texel gives to within OCT16's bound and the
///   frame's.
fn codec_bound(codec: GpuCodec, f: &TileFrame, r: usize, s: usize, t: usize, n_cpu: Vec3) -> f32 {
    match codec {
        GpuCodec::Oct16 => 0.0,
        GpuCodec::Oct8 => OCT16_BOUND,
        GpuCodec::LocalOct16 | GpuCodec::LocalOct8 => OCT16_BOUND + frame_bound(f, r, s, t),
        GpuCodec::Bc5 => {
            let frame = frame_bound(f, r, s, t);
            let (u, v) = ((s as f32 + 0.5) / r as f32, (t as f32 + 0.5) / r as f32);
            let z = n_cpu.dot(f.basis(u, v)[2]) - OCT16_BOUND - frame;
            let step = 2.0 * 2f32.sqrt() / 255.0;
            OCT16_BOUND
                + frame
                + if z > 0.0 {
                    step / z
                } else {
                    std::f32::consts::PI
                }
        }
    }
}

/// Every page of `path` read as the pool plans it (the streamer's worker
/// path) and uploaded; the pool is then checked against the CPU sampler
/// over the pages as `Asset::tile_page` decodes them, each texel within
/// [`codec_bound`] of its codec beyond the arithmetic. Returns the pool's
/// format and the tiled samples.
fn upload_all_and_check(
    g: &Gpu,
    path: &std::path::Path,
    upload: TileUpload,
) -> (PoolFormat, usize) {
    let asset = format::open_file(path).expect("opens");
    let mesh = asset.mesh().expect("a mesh");
    let shapes: Vec<_> = page_shapes(&asset)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("headers");
    let pages: Vec<TilePage> = shapes
        .iter()
        .map(|s| asset.tile_page(s.id).expect("page"))
        .collect();
    let mut pool = TilePool::new(g, &mesh, 0, &shapes, 1 << 30, upload).expect("a pool");
    for (i, s) in shapes.iter().enumerate() {
        let codec = pool.codec_of(i as u32).expect("a planned codec");
        let image = read_page(&asset, *s, codec, pool.format()).expect("the page reads");
        pool.upload(&g.queue, i as u32, &image).expect("room");
    }
    pool.flush(&g.queue);
    let index = TileIndex::new(mesh.clone());
    let frames: Vec<Vec<TileFrame>> = shapes
        .iter()
        .map(|s| index.frames(s.id, s.tiles as usize))
        .collect();
    let texel = |tri: usize, s: usize, t: usize| {
        let a = mesh.tiles[tri];
        let Some(i) = shapes.iter().position(|p| p.id == a.page) else {
            return 0.0;
        };
        let r = usize::from(shapes[i].resolution);
        let n_cpu = Vec3::from(oct::decode(
            pages[i].texels[(a.slot as usize * r + t) * r + s],
        ));
        let codec = pool.codec_of(i as u32).expect("a planned codec");
        codec_bound(codec, &frames[i][a.slot as usize], r, s, t, n_cpu)
    };
    let (tiled, vertex) = check_against_cpu_with(g, &pool, &mesh, 0, &pages, &texel);
    assert_eq!(vertex, 0, "every page is resident");
    check_against_stored_decode(g, &pool, &asset, &mesh, &shapes);
    (pool.format(), tiled)
}

/// The device's lookups against the CPU's bilinear filter of the stored
/// codes decoded by `codec::decode_page` in f32, without the OCT16
/// re-encoding `Asset::tile_page` adds: within the arithmetic's [`bound`]
/// plus, per texel, [`frame_bound`] for the local codecs and the block
/// decode's step for BC5 (as [`codec_bound`], without OCT16's term).
fn check_against_stored_decode<S: format::RangeSource>(
    g: &Gpu,
    pool: &TilePool,
    asset: &format::Asset<S>,
    mesh: &Mesh,
    shapes: &[ivga::render::gpu::tiles::PageShape],
) {
    let decoded: Vec<(Vec<[f32; 3]>, Vec<TileFrame>)> = shapes
        .iter()
        .map(|s| match asset.compact_tile_level0(s.id).expect("a page") {
            Some(l) => {
                // The codecs count tiles by frames, also those that read none.
                let mut frames = l.frames.clone();
                frames.resize(l.header.tile_count as usize, TileFrame::FLAT);
                let n = ivga::format::tiles::codec::decode_page(
                    l.header.codec,
                    l.header.resolution,
                    &frames,
                    &l.bytes,
                )
                .expect("decodes");
                (n, l.frames)
            }
            None => {
                let p = asset.tile_page(s.id).expect("a page");
                (
                    p.texels.iter().map(|&q| oct::decode(q)).collect(),
                    Vec::new(),
                )
            }
        })
        .collect();
    let mut queries = Vec::new();
    let mut wanted = Vec::new();
    for (tri, a) in mesh.tiles.iter().enumerate() {
        let Some(i) = shapes.iter().position(|p| p.id == a.page) else {
            continue;
        };
        let codec = pool.codec_of(i as u32).expect("a planned codec");
        if codec == GpuCodec::Oct16 && shapes[i].codec != TexelCodec::Oct16 {
            // Decoded on the CPU: `check_against_cpu` covers it.
            continue;
        }
        let r = usize::from(shapes[i].resolution);
        let (normals, frames) = &decoded[i];
        let slot = a.slot as usize;
        let at = |s: usize, t: usize| normals[(slot * r + t) * r + s];
        for (u, v) in samples(r, tri as u32) {
            let (s0, s1, fs) = taps(u, r);
            let (t0, t1, ft) = taps(v, r);
            let extra = [(s0, t0), (s1, t0), (s0, t1), (s1, t1)]
                .iter()
                .map(|&(s, t)| match codec {
                    GpuCodec::Oct16 | GpuCodec::Oct8 => 0.0,
                    _ => {
                        let f = &frames[slot];
                        let frame = frame_bound(f, r, s, t);
                        let n = Vec3::from(at(s, t));
                        let (cu, cv) = ((s as f32 + 0.5) / r as f32, (t as f32 + 0.5) / r as f32);
                        let z = n.dot(f.basis(cu, cv)[2]) - frame;
                        let step = if codec == GpuCodec::Bc5 {
                            2.0 * 2f32.sqrt() / 255.0 / z.max(EPS)
                        } else {
                            0.0
                        };
                        frame + step
                    }
                })
                .fold(0.0, f32::max);
            let c = |s, t| Vec3::from(at(s, t));
            let bottom = c(s0, t0) + (c(s1, t0) - c(s0, t0)) * fs;
            let top = c(s0, t1) + (c(s1, t1) - c(s0, t1)) * fs;
            let len = (bottom + (top - bottom) * ft).length();
            let want = ivga::format::tiles::sample::bilinear_with(r, u, v, at);
            wanted.push((tri, want, bound(r, len, extra)));
            queries.push(Query {
                tri: tri as u32,
                u,
                v,
                pad: 0,
                n_vertex: vertex_sum(mesh, tri, u, v),
            });
        }
    }
    if queries.is_empty() {
        // Every page decoded on the CPU.
        return;
    }
    let got = evaluate(g, pool, &queries);
    let (mut identical, mut worst) = (0usize, 0.0f32);
    for ((q, n), (tri, want, b)) in queries.iter().zip(&got).zip(&wanted) {
        let n = [n[0], n[1], n[2]];
        let err = angle(n, *want);
        assert!(
            err <= *b,
            "triangle {tri} at ({}, {}): {err:e} rad > {b:e} against the stored codes",
            q.u,
            q.v
        );
        identical += usize::from(n == *want);
        worst = worst.max(err / b);
    }
    eprintln!(
        "against the stored codes: {} samples ({identical} bit-identical, worst {worst:e} of the bound)",
        queries.len()
    );
}

/// For every codec the file stores, on both paths (as stored where the
/// device samples it, and decoded on the CPU): each lookup is the CPU
/// sampler's within the codec's bound, and the pool has the format the
/// codec asks for (8-bit codes in `Rg8Uint`, BC5 in `Bc5RgUnorm` where
/// the device has BC, else `Rg16Uint`). Tiles of 6 texels: BC5 cells of 8
/// with two padding rows and columns.
#[test]
fn every_codec_matches_the_cpu_sampler_as_stored_and_decoded() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    for codec in TexelCodec::ALL {
        let path = coded_asset(dir.path(), codec, 6);
        for upload in [TileUpload::AsStored, TileUpload::Decoded] {
            let (format, tiled) = upload_all_and_check(g, &path, upload);
            let want = match (upload, codec) {
                (TileUpload::Decoded, _) => PoolFormat::Rg16,
                (_, TexelCodec::Bc5) if g.bc => PoolFormat::Bc5,
                (_, TexelCodec::Oct8 | TexelCodec::LocalOct8) => PoolFormat::Rg8,
                _ => PoolFormat::Rg16,
            };
            assert_eq!(format, want, "{} {upload:?}", codec.name());
            assert!(tiled > 1000, "{} {upload:?}: {tiled} samples", codec.name());
            eprintln!("{} {upload:?}: {format:?}", codec.name());
        }
    }
}

/// A file of mixed codecs (the spec's golden 1.3 example: local-oct8,
/// BC5, then OCT8 pages) gets one `Rg16Uint` pool: the 8-bit codes
/// widened, BC5 decoded on the CPU; every lookup within its codec's bound.
#[test]
fn mixed_codecs_share_one_rg16_pool() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let p = example::ExampleParams {
        mesh_side: 9,
        tile_resolution: 6,
        tiles_per_page: 10,
        ..example::ExampleParams::GOLDEN
    };
    let path = dir.path().join("mixed.ivga");
    std::fs::write(&path, example::compact_tiles_bytes(&p).expect("bytes")).expect("written");
    let (format, tiled) = upload_all_and_check(g, &path, TileUpload::AsStored);
    assert_eq!(format, PoolFormat::Rg16);
    assert!(tiled > 1000, "{tiled} samples");
}
