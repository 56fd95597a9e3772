//! Deterministic synthetic assets: a height-field mesh `z = a sin(x) cos(y)`
//! with its exact normal field baked into tiles, and irradiance grids filled
//! with smooth analytic vectors. They stand in for the bake and light stages
//! in tests, benchmarks, fuzz seeds and the golden 1.0 file
//! (`fixtures/golden/v1.1.ivga`, made by `tools/dev/make-golden.sh`).
//!
//! Memory: the whole asset's values once (`~ n^2 x 48 + pages x tiles x R^2
//! x 4 + grid vertices x 276` bytes). Threads: none. Everything is a pure
//! function of [`ExampleParams`]; the golden bytes depend on that and on
//! the zstd version pinned in `Cargo.lock`.

use super::oct;
use super::raw::KIND_TILC;
use super::tiles::codec::TexelCodec;
use super::tiles::compact::{self, TileIndex};
use super::types::*;
use super::writer::{AssetWriter, MeshCodec, WriteOptions};
use crate::error::Error;

/// Shape of a synthetic asset.
#[derive(Debug, Clone, Copy)]
pub struct ExampleParams {
    /// Vertices per side of the height-field mesh (`>= 2`); the mesh has
    /// `2 (n - 1)^2` triangles, each with one tile.
    pub mesh_side: u32,
    pub tile_resolution: u16,
    /// Tiles per page; consecutive triangles (row-major, neighbours) share
    /// a page, which is what makes a page a spatially coherent read.
    pub tiles_per_page: u32,
    pub grid3_dims: [u32; 3],
    pub grid2_dims: [u32; 2],
    /// Precision of the full vectors; `None` stores only the compact form.
    pub full: Option<Precision>,
    pub compact: bool,
    pub preview: bool,
}

impl ExampleParams {
    /// The parameters of the golden 1.0 file: every chunk type, small.
    pub const GOLDEN: ExampleParams = ExampleParams {
        mesh_side: 3,
        tile_resolution: 4,
        tiles_per_page: 4,
        grid3_dims: [2, 2, 2],
        grid2_dims: [2, 3],
        full: Some(Precision::F16),
        compact: true,
        preview: true,
    };
}

/// Amplitude and extent of the height field, in metres.
const AMPLITUDE: f64 = 0.25;
const EXTENT: f64 = 2.0;

/// A 2 x 2 RGB PNG, the preview of every example.
pub const PREVIEW_PNG: [u8; 73] = [
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52,
    0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x02, 0x08, 0x02, 0x00, 0x00, 0x00, 0xfd, 0xd4, 0x9a,
    0x73, 0x00, 0x00, 0x00, 0x10, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x63, 0x38, 0xb1, 0x65, 0x1a,
    0x10, 0x31, 0x40, 0x28, 0x00, 0x3a, 0xce, 0x08, 0x49, 0xdb, 0xfa, 0xf6, 0xc8, 0x00, 0x00, 0x00,
    0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82,
];

fn height(x: f64, y: f64) -> f64 {
    AMPLITUDE * x.sin() * y.cos()
}

/// The exact unit normal of the height field at `(x, y)`.
pub fn surface_normal(x: f64, y: f64) -> [f32; 3] {
    let dx = AMPLITUDE * x.cos() * y.cos();
    let dy = -AMPLITUDE * x.sin() * y.sin();
    let l = (dx * dx + dy * dy + 1.0).sqrt();
    [(-dx / l) as f32, (-dy / l) as f32, (1.0 / l) as f32]
}

pub fn metadata(p: &ExampleParams) -> Metadata {
    Metadata {
        tool_version: "ivga example generator 1".into(),
        units: "m".into(),
        origin: [651_234.5, 6_862_110.25, 120.0],
        bounds: Bounds {
            min: [651_234.5, 6_862_110.25, 120.0 - AMPLITUDE],
            max: [651_234.5 + EXTENT, 6_862_110.25 + EXTENT, 120.0 + AMPLITUDE],
        },
        sources: vec![SourceFile {
            path: "synthetic/height-field.ply".into(),
            bytes: 4096,
            hash: "xxh3-64:0123456789abcdef".into(),
        }],
        params: serde_json::json!({
            "mesh_side": p.mesh_side,
            "tile_resolution": p.tile_resolution,
            "tiles_per_page": p.tiles_per_page,
            "grid3_dims": p.grid3_dims,
            "grid2_dims": p.grid2_dims,
        }),
    }
}

/// The mesh, in row-major triangle order, with tile addresses.
pub fn mesh(p: &ExampleParams) -> Mesh {
    let n = p.mesh_side.max(2);
    let step = EXTENT / f64::from(n - 1);
    let mut m = Mesh::default();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (f64::from(i) * step, f64::from(j) * step);
            m.positions.push([x as f32, y as f32, height(x, y) as f32]);
            m.normals.push(surface_normal(x, y));
        }
    }
    m.colours = Some(
        (0..n * n)
            .map(|k| [(k * 37 % 256) as u8, (k * 91 % 256) as u8, 128, 255])
            .collect(),
    );
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            m.triangles.push([a, a + 1, a + n]);
            m.triangles.push([a + 1, a + n + 1, a + n]);
        }
    }
    let per = p.tiles_per_page.max(1);
    m.tiles = (0..m.triangles.len() as u32)
        .map(|t| TileAddress {
            page: t / per,
            slot: t % per,
        })
        .collect();
    m
}

/// The tile pages of `mesh`: each texel holds the exact surface normal at
/// the point of its triangle that the spec's half-tile mapping gives it
/// (texels past the diagonal extrapolate the same affine map).
pub fn tile_pages(p: &ExampleParams, mesh: &Mesh) -> Vec<TilePage> {
    let r = usize::from(p.tile_resolution.max(1));
    let per = p.tiles_per_page.max(1) as usize;
    let mut pages: Vec<TilePage> = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if t % per == 0 {
            pages.push(TilePage {
                page: (t / per) as u32,
                resolution: r as u16,
                texels: Vec::with_capacity(per * r * r),
            });
        }
        let v = tri.map(|i| mesh.positions[i as usize]);
        let Some(page) = pages.last_mut() else {
            continue;
        };
        for ti in 0..r {
            for si in 0..r {
                let (u, w) = ((si as f64 + 0.5) / r as f64, (ti as f64 + 0.5) / r as f64);
                let x = f64::from(v[0][0])
                    + u * f64::from(v[1][0] - v[0][0])
                    + w * f64::from(v[2][0] - v[0][0]);
                let y = f64::from(v[0][1])
                    + u * f64::from(v[1][1] - v[0][1])
                    + w * f64::from(v[2][1] - v[0][1]);
                page.texels.push(oct::encode(surface_normal(x, y)));
            }
        }
    }
    pages
}

/// The analytic irradiance vector of channel `c` for direction `d` at `x`:
/// smooth, direction-dependent and different per channel.
pub fn analytic_vector(x: [f32; 3], d: usize, c: usize) -> [f32; 3] {
    let dir = DIRECTIONS[d];
    let w = 0.5 + 0.25 * c as f32;
    let s = 1.0 + 0.3 * (x[0] + 0.5 * x[1] - 0.25 * x[2]).sin();
    [
        w * s * (dir[0] + 0.1 * x[1]),
        w * s * (dir[1] + 0.1 * x[2]),
        w * s * (dir[2] + 0.1 * x[0]),
    ]
}

fn grid_data(p: &ExampleParams, positions: &[[f32; 3]]) -> GridData {
    let mut full = Vec::with_capacity(positions.len() * 54);
    for x in positions {
        for d in 0..6 {
            for c in 0..3 {
                full.extend_from_slice(&analytic_vector(*x, d, c));
            }
        }
    }
    let valid = (0..positions.len()).map(|i| i % 7 != 3).collect();
    let mut g = GridData {
        valid,
        full: Some((p.full.unwrap_or(Precision::F32), full)),
        compact: None,
    };
    if p.compact || p.full.is_none() {
        // The full vectors were made just above, one set per vertex.
        g.derive_compact()
            .unwrap_or_else(|e| unreachable!("example grid: {e}"));
    }
    if p.full.is_none() {
        g.full = None;
    } else if let Some((Precision::F16, v)) = &mut g.full {
        // Store what an f16 reader will see, so equality tests are exact.
        for x in v.iter_mut() {
            *x = half::f16::from_f32(*x).to_f32();
        }
    }
    g
}

pub fn grid3(p: &ExampleParams) -> IrradianceGrid3 {
    let [nx, ny, nz] = p.grid3_dims;
    let origin = [-0.25f32, -0.25, -0.5];
    let spacing = [
        2.5 / nx.max(2) as f32,
        2.5 / ny.max(2) as f32,
        1.0 / nz.max(2) as f32,
    ];
    let mut pos = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                pos.push([
                    origin[0] + i as f32 * spacing[0],
                    origin[1] + j as f32 * spacing[1],
                    origin[2] + k as f32 * spacing[2],
                ]);
            }
        }
    }
    IrradianceGrid3 {
        id: 0,
        dims: p.grid3_dims,
        origin,
        spacing,
        data: grid_data(p, &pos),
    }
}

pub fn grid2(p: &ExampleParams) -> IrradianceGrid2 {
    let [nu, nv] = p.grid2_dims;
    let origin = [0.0f32, 0.0, 0.3];
    let spacing = [2.0 / nu.max(2) as f32, 2.0 / nv.max(2) as f32];
    let mut pos = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            pos.push([i as f32 * spacing[0], j as f32 * spacing[1], 0.3]);
        }
    }
    IrradianceGrid2 {
        id: 0,
        dims: p.grid2_dims,
        origin,
        axis_u: [1.0, 0.0, 0.0],
        axis_v: [0.0, 1.0, 0.0],
        normal: [0.0, 0.0, 1.0],
        spacing,
        data: grid_data(p, &pos),
    }
}

/// Writes a whole example asset through `w`, in the order a build would:
/// metadata, mesh, tile pages, grids, preview.
pub fn write(w: &mut AssetWriter, p: &ExampleParams) -> Result<(), Error> {
    w.write_metadata(&metadata(p))?;
    let m = mesh(p);
    w.write_mesh(&m)?;
    for page in tile_pages(p, &m) {
        w.write_tile_page(&page)?;
    }
    w.write_grid3(&grid3(p))?;
    w.write_grid2(&grid2(p))?;
    if p.preview {
        w.write_preview(&Preview {
            png: PREVIEW_PNG.to_vec(),
        })?;
    }
    Ok(())
}

/// Step of the golden compact mesh: a 256th of the example's extent.
pub const GOLDEN_MESH_STEP: f32 = (EXTENT / 256.0) as f32;

/// The golden 1.2 file: metadata, the mesh as `MSHC` on a grid of
/// [`GOLDEN_MESH_STEP`], and its tile pages, every chunk stored raw so that
/// its bytes are the spec's worked example (section 10.3).
pub fn compact_mesh_bytes(p: &ExampleParams) -> Result<Vec<u8>, Error> {
    let mut w = AssetWriter::in_memory(WriteOptions {
        overwrite: false,
        zstd_level: None,
    })
    .with_mesh_codec(MeshCodec::Compact {
        step: GOLDEN_MESH_STEP,
    });
    w.write_metadata(&metadata(p))?;
    let m = mesh(p);
    w.write_mesh(&m)?;
    for page in tile_pages(p, &m) {
        w.write_tile_page(&page)?;
    }
    w.finish_to_vec()
}

/// The golden 1.3 file: metadata, the float mesh, and its tile pages as
/// `TILC`, page 0 in LOCAL8 with every mip level, page 1 in BC5 with one
/// (any further page in OCT8 without), every chunk stored raw so that its
/// bytes are the spec's worked example (section 10.4).
pub fn compact_tiles_bytes(p: &ExampleParams) -> Result<Vec<u8>, Error> {
    let mut w = AssetWriter::in_memory(WriteOptions {
        overwrite: false,
        zstd_level: None,
    });
    w.write_metadata(&metadata(p))?;
    let m = mesh(p);
    w.write_mesh(&m)?;
    let index = TileIndex::new(m.clone());
    let codecs = [(TexelCodec::LocalOct8, u8::MAX), (TexelCodec::Bc5, 1)];
    for (i, page) in tile_pages(p, &m).iter().enumerate() {
        let (codec, mips) = codecs.get(i).copied().unwrap_or((TexelCodec::Oct8, 0));
        let frames = index.frames(page.page, page.tile_count());
        let payload = compact::encode(page, codec, mips, &frames);
        w.add_chunk(KIND_TILC, page.page, true, &payload)?;
    }
    w.finish_to_vec()
}

/// An example asset as bytes.
pub fn bytes(p: &ExampleParams, zstd_level: Option<i32>) -> Result<Vec<u8>, Error> {
    let mut w = AssetWriter::in_memory(WriteOptions {
        overwrite: false,
        zstd_level,
    });
    write(&mut w, p)?;
    w.finish_to_vec()
}
