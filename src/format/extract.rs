//! `ivga extract` as a library call: an asset's mesh as binary PLY (in the
//! scan's coordinates, or relative to the asset origin), its tile pages as atlases (16-bit PNG and float EXR), its grids' slices as
//! EXR and PNG, for inspection in other tools.
//!
//! Input: an `.ivga` asset (opened through the range-read reader: the
//! header and table of contents, then only the chunks asked for) and
//! [`ExtractOptions`] naming what to write where. Output: the files, each
//! published atomically ([`OutputFile`]: a complete file or none, never
//! over the asset, even with `force`), and an [`Extracted`] listing them
//! with what was asked for and not there. Memory: one chunk and its decoded
//! form at a time (the mesh, or one tile page and its atlas, at most
//! [`MAX_ATLAS_TEXELS`] texels, or one grid) plus one encoded image.
//! Threads: the caller's only. The asset is noted as the run's input
//! ([`inputs::Session`]), which is process-wide: runs in one process go
//! one at a time.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::format::tiles::atlas::{Atlas, MAX_ATLAS_TEXELS};
use crate::format::{self, oct, FormatError, GridData, Mesh, TilePage};
use crate::pipeline::inputs;
use crate::pipeline::output::{check_target, OutputFile};

/// What to extract, and where.
#[derive(Debug, Clone)]
pub struct ExtractOptions {
    /// The asset.
    pub file: PathBuf,
    /// The mesh as binary PLY, its positions as [`ExtractOptions::coordinates`] says.
    pub mesh: Option<PathBuf>,
    /// Where the mesh's positions are measured from.
    pub coordinates: MeshCoordinates,
    /// The folder for the tile pages' atlases (`page-NNNNN.png`, `.exr`).
    pub tiles: Option<PathBuf>,
    /// Texels of clamp-to-edge gutter around each tile in the atlases.
    pub gutter: u16,
    /// The folder for the grids' slices (`grid3-ID-zNNN`, `grid2-ID`).
    pub grid: Option<PathBuf>,
    /// Replace existing output files.
    pub force: bool,
}

/// Where an extracted mesh's positions are measured from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MeshCoordinates {
    /// The scan's own coordinates, `origin + position` computed in f64, so
    /// that another tool shows the mesh on top of the scan. Stored as PLY
    /// `float` where f32 loses nothing that matters, `double` otherwise
    /// (the rule: [`needs_double`]).
    #[default]
    Scan,
    /// Relative to the asset origin, as stored (`float`), with a comment
    /// line recording the origin: the form of earlier builds, byte for byte.
    Relative,
}

/// f32 may hold absolute positions while its rounding stays within this
/// fraction of the mesh's resolution: a hundredth of a cell moves a vertex
/// far less than the simplification did, and keeps the form small and
/// readable by every tool where it is enough.
pub const F32_ROUNDING_OF_RESOLUTION: f64 = 0.01;

/// What [`extract`] wrote, and what was asked for and not there (said
/// rather than passed over).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extracted {
    pub written: Vec<PathBuf>,
    pub warnings: Vec<String>,
}

/// Writes what `o` asks for (see the module documentation); creates the
/// folders it writes into (`tiles` and `grid` name a folder, `mesh` a file
/// in one). Asking for a part the asset lacks is a warning, not an error:
/// the caller decides what an empty [`Extracted::written`] means.
pub fn extract(o: &ExtractOptions) -> Result<Extracted> {
    // The asset is an input: no output may be written over it, even with
    // --force (`extract a.ivga --mesh a.ivga --force` would destroy it).
    let _inputs = inputs::Session::begin([&o.file]);
    let asset = format::open_file(&o.file)?;
    // Chunk errors name the asset, as opening it does.
    let named = |source: FormatError| Error::Format {
        path: o.file.clone(),
        source,
    };
    let mut written = Vec::new();
    // What was asked for and not there, said rather than passed over.
    let mut notes: Vec<String> = Vec::new();
    if let Some(path) = &o.mesh {
        if !asset.has_mesh() {
            notes.push(format!("{}: the asset holds no mesh", o.file.display()));
        } else {
            let m = asset.mesh().map_err(named)?;
            let meta = asset.metadata().map_err(named)?;
            let origin = meta.origin;
            let positions = match o.coordinates {
                MeshCoordinates::Relative => Positions::Relative,
                MeshCoordinates::Scan => {
                    // An asset whose params do not read as this build's (a
                    // foreign writer's) still has a mesh to measure.
                    let cell = meta
                        .build_params(&o.file.display().to_string())
                        .ok()
                        .and_then(|p| p.simplify)
                        .map(|s| s.report.cell);
                    let resolution = match cell {
                        Some(c) => Resolution::Cell(c),
                        None => Resolution::MeanEdge(mean_edge_length(&m)),
                    };
                    Positions::Scan {
                        double: needs_double(origin, &m.positions, resolution.length()),
                        resolution,
                    }
                }
            };
            // One rule for every output: extract creates the folders it
            // writes into (--tiles and --grid name a folder, --mesh a file
            // in one).
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                create_dir(parent)?;
            }
            let mut f = OutputFile::create(path, o.force, 1 << 20)?;
            let tmp = f.temp_path().to_path_buf();
            write_ply(f.out()?, &m, origin, positions)
                .map_err(|e| Error::step(format!("writing {}", tmp.display()), e))?;
            f.commit()?;
            written.push(path.clone());
        }
    }
    if let Some(dir) = &o.tiles {
        let pages = asset.tile_pages();
        if pages.is_empty() {
            notes.push(format!(
                "{}: the asset holds no tile pages",
                o.file.display()
            ));
        }
        let gutter = usize::from(o.gutter);
        for id in pages {
            // The header first: the atlas is sized from counts the file
            // declares, so its size is judged before the texels are read.
            let h = asset.tile_page_header(id).map_err(named)?;
            if h.tile_count == 0 {
                notes.push(format!(
                    "{}: tile page {id} holds no tiles; nothing written for it",
                    o.file.display()
                ));
                continue;
            }
            let texels = Atlas::texels_for(u64::from(h.tile_count), h.resolution, gutter);
            if texels > MAX_ATLAS_TEXELS {
                return Err(Error::Invalid(format!(
                    "{}: tile page {id} ({} tile{} of {r}x{r}) makes an atlas of {} texels with \
                     --gutter {gutter}; this tool's limit is {} (2^26) texels per atlas \
                     (a limit of ivga extract, not damage in the file)",
                    o.file.display(),
                    h.tile_count,
                    if h.tile_count == 1 { "" } else { "s" },
                    if texels == u64::MAX {
                        "more than 2^64".to_string()
                    } else {
                        texels.to_string()
                    },
                    MAX_ATLAS_TEXELS,
                    r = h.resolution,
                )));
            }
            create_dir(dir)?;
            let page = asset.tile_page(id).map_err(named)?;
            written.extend(write_tile_page(dir, &page, gutter, o.force)?);
        }
    }
    if let Some(dir) = &o.grid {
        let (g3, g2) = (asset.grids3(), asset.grids2());
        if g3.is_empty() && g2.is_empty() {
            notes.push(format!("{}: the asset holds no grids", o.file.display()));
        } else {
            create_dir(dir)?;
        }
        for id in g3 {
            let grid = asset.grid3(id).map_err(named)?;
            let [nx, ny, nz] = grid.dims;
            for z in 0..nz {
                let base = (z as usize) * (nx as usize) * (ny as usize);
                let stem = format!("grid3-{id}-z{z:03}");
                written.extend(write_grid_slice(
                    dir, &stem, &grid.data, base, nx, ny, o.force,
                )?);
            }
        }
        for id in g2 {
            let grid = asset.grid2(id).map_err(named)?;
            let stem = format!("grid2-{id}");
            written.extend(write_grid_slice(
                dir,
                &stem,
                &grid.data,
                0,
                grid.dims[0],
                grid.dims[1],
                o.force,
            )?);
        }
    }
    Ok(Extracted {
        written,
        warnings: notes,
    })
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::step(format!("creating {}", dir.display()), e))
}

/// Fails before any work where publishing `path` would fail (see
/// [`check_target`]).
fn check_new(path: &Path, force: bool) -> Result<()> {
    check_target(path, force)
}

/// Writes `bytes` to `path` through the atomic writer: a complete file or
/// none, never over an input, a device or (without --force) a file.
fn publish(path: &Path, force: bool, bytes: &[u8]) -> Result<()> {
    let mut f = OutputFile::create(path, force, 1 << 16)?;
    f.write_all(bytes)?;
    f.commit()
}

/// The length an extracted mesh's f32 rounding is judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Resolution {
    /// `params.simplify.report.cell`: the clustering cell.
    Cell(f64),
    /// The mean edge length, for an asset that records no cell.
    MeanEdge(f64),
}

impl Resolution {
    fn length(self) -> f64 {
        match self {
            Resolution::Cell(l) | Resolution::MeanEdge(l) => l,
        }
    }
}

/// How [`write_ply`] stores positions.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Positions {
    Relative,
    Scan {
        double: bool,
        resolution: Resolution,
    },
}

/// Whether absolute positions `origin + p` need PLY `double`: true when
/// half the spacing of f32 values at the largest absolute coordinate (the
/// worst rounding f32 can make of any of them) passes
/// [`F32_ROUNDING_OF_RESOLUTION`] of `resolution`, and when `resolution`
/// is not a positive length (nothing to judge against: keep every digit).
/// Map coordinates (1e5..1e7 m, where f32 values lie 1/128..1 m apart)
/// with centimetre cells need double; an object modelled near its origin
/// does not.
pub fn needs_double(origin: [f64; 3], positions: &[[f32; 3]], resolution: f64) -> bool {
    if !(resolution.is_finite() && resolution > 0.0) {
        return true;
    }
    let largest = positions
        .iter()
        .flat_map(|p| (0..3).map(move |a| (origin[a] + f64::from(p[a])).abs()))
        .fold(0f64, f64::max);
    let x = largest as f32;
    if !x.is_finite() {
        return true;
    }
    // The next f32 up from `x` (positive and finite): its bits plus one.
    let spacing = f64::from(f32::from_bits(x.to_bits() + 1)) - f64::from(x);
    spacing / 2.0 > F32_ROUNDING_OF_RESOLUTION * resolution
}

/// The mean length of the triangles' edges (each edge counted once per
/// triangle that has it), in f64; 0 for a mesh without triangles.
fn mean_edge_length(m: &Mesh) -> f64 {
    let at = |i: u32| m.positions.get(i as usize).map(|p| p.map(f64::from));
    let (mut sum, mut n) = (0.0, 0u64);
    for t in &m.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            if let (Some(a), Some(b)) = (at(a), at(b)) {
                sum +=
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                n += 1;
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// Binary little-endian PLY: vertices with normals (and colours), faces
/// with their tile page and slot; positions as `positions` says, the rest
/// as stored.
fn write_ply(
    f: &mut BufWriter<File>,
    m: &Mesh,
    origin: [f64; 3],
    positions: Positions,
) -> std::io::Result<()> {
    writeln!(f, "ply\nformat binary_little_endian 1.0")?;
    let position_type = match positions {
        Positions::Relative => {
            writeln!(
                f,
                "comment ivga origin {} {} {} (positions are relative to it)",
                origin[0], origin[1], origin[2]
            )?;
            "float"
        }
        Positions::Scan { double, resolution } => {
            let (kind, r) = match resolution {
                Resolution::Cell(r) => ("cell", r),
                Resolution::MeanEdge(r) => ("mean edge", r),
            };
            writeln!(
                f,
                "comment ivga positions in the scan's coordinates (asset origin {} {} {} added in f64)",
                origin[0], origin[1], origin[2]
            )?;
            writeln!(
                f,
                "comment ivga positions as {}: f32 rounding {} 1/100 of the {kind} {r}",
                if double { "double" } else { "float" },
                if double { "would pass" } else { "stays within" },
            )?;
            if double {
                "double"
            } else {
                "float"
            }
        }
    };
    writeln!(f, "element vertex {}", m.positions.len())?;
    for p in ["x", "y", "z"] {
        writeln!(f, "property {position_type} {p}")?;
    }
    for p in ["nx", "ny", "nz"] {
        writeln!(f, "property float {p}")?;
    }
    if m.colours.is_some() {
        for p in ["red", "green", "blue", "alpha"] {
            writeln!(f, "property uchar {p}")?;
        }
    }
    writeln!(f, "element face {}", m.triangles.len())?;
    writeln!(f, "property list uchar uint vertex_indices\nproperty uint tile_page\nproperty uint tile_slot\nend_header")?;
    for (i, (p, n)) in m.positions.iter().zip(&m.normals).enumerate() {
        match positions {
            Positions::Relative => {
                for x in p {
                    f.write_all(&x.to_le_bytes())?;
                }
            }
            Positions::Scan { double, .. } => {
                for (o, &x) in origin.iter().zip(p) {
                    let a = o + f64::from(x);
                    if double {
                        f.write_all(&a.to_le_bytes())?;
                    } else {
                        f.write_all(&(a as f32).to_le_bytes())?;
                    }
                }
            }
        }
        for x in n {
            f.write_all(&x.to_le_bytes())?;
        }
        if let Some(c) = m.colours.as_ref().and_then(|c| c.get(i)) {
            f.write_all(c)?;
        }
    }
    for (t, a) in m.triangles.iter().zip(&m.tiles) {
        f.write_all(&[3])?;
        for i in t.iter().chain([&a.page, &a.slot]) {
            f.write_all(&i.to_le_bytes())?;
        }
    }
    f.flush()
}

/// One page as a square-ish atlas: `cols = ceil(sqrt(count))` tiles per row.
fn write_tile_page(
    dir: &Path,
    page: &TilePage,
    gutter: usize,
    force: bool,
) -> Result<Vec<PathBuf>> {
    let atlas = Atlas::pack(page, gutter).ok_or_else(|| {
        Error::Invalid(format!(
            "tile page {}: its atlas would pass the limit of {MAX_ATLAS_TEXELS} texels",
            page.page
        ))
    })?;
    let (w, h) = (atlas.width, atlas.height);
    let normals: Vec<[f32; 3]> = atlas.texels.iter().map(|&q| oct::decode(q)).collect();
    let stem = format!("page-{:05}", page.page);
    let png = dir.join(format!("{stem}.png"));
    let exr = dir.join(format!("{stem}.exr"));
    check_new(&png, force)?;
    check_new(&exr, force)?;
    let px: Vec<u16> = normals
        .iter()
        .flat_map(|n| n.map(|x| ((x * 0.5 + 0.5).clamp(0.0, 1.0) * 65535.0).round() as u16))
        .collect();
    save_png16(&png, w, h, px, force)?;
    let chans = ["R", "G", "B"]
        .iter()
        .enumerate()
        .map(|(c, name)| (name.to_string(), normals.iter().map(|n| n[c]).collect()))
        .collect();
    save_exr(&exr, w, h, chans, force)?;
    Ok(vec![png, exr])
}

fn save_png16(path: &Path, w: usize, h: usize, px: Vec<u16>, force: bool) -> Result<()> {
    let img = image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_raw(w as u32, h as u32, px)
        .ok_or_else(|| Error::Invalid("image buffer size".into()))?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| Error::step(format!("encoding {}", path.display()), e))?;
    publish(path, force, png.get_ref())
}

fn save_exr(
    path: &Path,
    w: usize,
    h: usize,
    chans: Vec<(String, Vec<f32>)>,
    force: bool,
) -> Result<()> {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> = chans
        .into_iter()
        .map(|(name, v)| AnyChannel::new(name.as_str(), FlatSamples::F32(v)))
        .collect();
    let layer = Layer::new(
        (w, h),
        LayerAttributes::named("ivga"),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(list.into()),
    );
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| crate::error::Error::step(format!("encoding {}", path.display()), e))?;
    publish(path, force, bytes.get_ref())
}

/// One `nx x ny` slice of a grid starting at vertex `base`: EXR channels
/// `d<dir>.<R|G|B>.<x|y|z>` for the full vectors, `c<dir>.<R|G|B>` and
/// `c<dir>.dir.<x|y|z>` for the compact form, and `valid`; PNG: the
/// magnitude of the +Z RGB vectors, scaled by the slice maximum.
fn write_grid_slice(
    dir: &Path,
    stem: &str,
    g: &GridData,
    base: usize,
    nx: u32,
    ny: u32,
    force: bool,
) -> Result<Vec<PathBuf>> {
    let (w, h) = (nx as usize, ny as usize);
    let n = w * h;
    if n == 0 {
        return Ok(Vec::new());
    }
    let exr = dir.join(format!("{stem}.exr"));
    let png = dir.join(format!("{stem}.png"));
    check_new(&exr, force)?;
    check_new(&png, force)?;
    // Image row 0 is the top; grid row j = ny - 1 goes there so that +y is up.
    let vertex = |px: usize| base + (h - 1 - px / w) * w + px % w;
    let mut chans = vec![(
        "valid".to_string(),
        (0..n)
            .map(|p| f32::from(u8::from(g.valid.get(vertex(p)) == Some(&true))))
            .collect(),
    )];
    const RGB: [&str; 3] = ["R", "G", "B"];
    const XYZ: [&str; 3] = ["x", "y", "z"];
    let mut mags = vec![[0f32; 3]; n];
    for d in 0..6 {
        if g.full.is_some() {
            let vs: Vec<[[f32; 3]; 3]> = (0..n)
                .map(|p| g.full_vectors(vertex(p), d).unwrap_or_default())
                .collect();
            for (c, cn) in RGB.iter().enumerate() {
                for (k, kn) in XYZ.iter().enumerate() {
                    chans.push((
                        format!("d{d}.{cn}.{kn}"),
                        vs.iter().map(|v| v[c][k]).collect(),
                    ));
                }
            }
            if d == 4 {
                for (m, v) in mags.iter_mut().zip(&vs) {
                    *m = v.map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt());
                }
            }
        }
        if let Some(cv) = &g.compact {
            let vs: Vec<_> = (0..n).map(|p| cv.get(vertex(p) * 6 + d).copied()).collect();
            for (c, cn) in RGB.iter().enumerate() {
                chans.push((
                    format!("c{d}.{cn}"),
                    vs.iter().map(|v| v.map_or(0.0, |v| v.colour[c])).collect(),
                ));
            }
            let dirs: Vec<[f32; 3]> = vs
                .iter()
                .map(|v| v.map_or([0.0; 3], |v| oct::decode(v.direction)))
                .collect();
            for (k, kn) in XYZ.iter().enumerate() {
                chans.push((
                    format!("c{d}.dir.{kn}"),
                    dirs.iter().map(|v| v[k]).collect(),
                ));
            }
            if d == 4 && g.full.is_none() {
                for (m, v) in mags.iter_mut().zip(&vs) {
                    *m = v.map_or([0.0; 3], |v| v.colour.map(f32::abs));
                }
            }
        }
    }
    save_exr(&exr, w, h, chans, force)?;
    let max = mags
        .iter()
        .flatten()
        .fold(0f32, |a, &b| a.max(b))
        .max(f32::MIN_POSITIVE);
    let px = mags
        .iter()
        .flat_map(|m| m.map(|x| (x / max * 65535.0).round() as u16))
        .collect();
    save_png16(&png, w, h, px, force)?;
    Ok(vec![exr, png])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Between 2^22 and 2^23 f32 values lie 0.5 apart, so a coordinate of
    /// 5e6 rounds by up to 0.25: float passes 1/100 of a cell from 25 up.
    #[test]
    fn double_exactly_when_half_the_f32_spacing_passes_a_hundredth_of_the_cell() {
        let origin = [5.0e6, 0.0, 0.0];
        let p = [[0.0f32, 1.0, 2.0]];
        assert!(needs_double(origin, &p, 24.9));
        assert!(!needs_double(origin, &p, 25.1));
        // A metre-sized object near its origin: 2^-24 m spacing at 1 m.
        assert!(!needs_double([0.0; 3], &[[0.7, -1.0, 0.2]], 0.001));
        // Nothing to judge against: every digit is kept.
        assert!(needs_double([0.0; 3], &p, 0.0));
        assert!(needs_double([0.0; 3], &p, f64::NAN));
    }

    #[test]
    fn mean_edge_length_counts_each_triangles_edges() {
        let m = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Mesh::default()
        };
        assert_eq!(mean_edge_length(&m), (3.0 + 4.0 + 5.0) / 3.0);
        assert_eq!(mean_edge_length(&Mesh::default()), 0.0);
    }
}
