//! `ivga info`, `ivga verify`, `ivga extract`: look inside an `.ivga` asset.
//!
//! All three open the file through the range-read reader, so they read the
//! header and table of contents (two reads) and then only the chunks they
//! need. Memory: `verify` holds one chunk's stored bytes and a zstd
//! window (it checks payloads as streams, [`ivga::format::Asset::verify`]);
//! `extract` one chunk and its decoded form at a time (the mesh, or one
//! tile page and its atlas, at most [`MAX_ATLAS_TEXELS`] texels, or one
//! grid). Exit codes: `verify` 1 for any fault or limit; `extract` 2 when
//! asked for nothing, 1 when it wrote nothing. Single-threaded.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use ivga::format::tiles::atlas::{Atlas, MAX_ATLAS_TEXELS};
use ivga::format::{
    self, oct, Asset, ChunkKind, FileSource, FormatError, GridData, Mesh, TilePage,
};
use ivga::pipeline::output::OutputFile;

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    /// The .ivga asset.
    pub file: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// The .ivga asset.
    pub file: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct ExtractArgs {
    /// The .ivga asset.
    pub file: PathBuf,
    /// Write the low-resolution mesh as binary PLY (positions relative to
    /// the asset origin, which a comment line records). Like --tiles and
    /// --grid, creates the folders it writes into.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Write each tile page as an atlas: 16-bit PNG (normal * 0.5 + 0.5)
    /// and float EXR (the unit normal). An atlas has at most 2^26 texels
    /// (8192 x 8192), a limit of this tool; a page of no tiles is skipped,
    /// with a warning.
    #[arg(long)]
    pub tiles: Option<PathBuf>,
    /// Texels of clamp-to-edge gutter around each tile in the atlases (1
    /// is what a GPU's bilinear filter needs; 0 packs tiles edge to edge).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(0..=64))]
    pub gutter: u16,
    /// Write each grid slice as EXR (every vector component, and validity)
    /// and a 16-bit PNG of the +Z irradiance magnitudes.
    #[arg(long)]
    pub grid: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
}

fn open(path: &Path) -> anyhow::Result<Asset<FileSource>> {
    Ok(format::open_file(path)?)
}

#[derive(Default)]
struct Part {
    chunks: u64,
    stored: u64,
    raw: u64,
}

pub fn info(a: InfoArgs, g: &Global) -> CmdResult {
    let asset = open(&a.file)?;
    let h = asset.header();
    let file_len = h.file_length;
    let mut parts: BTreeMap<ChunkKind, Part> = BTreeMap::new();
    for e in asset.toc() {
        let p = parts.entry(e.kind).or_default();
        p.chunks += 1;
        p.stored += e.raw.stored_size;
        p.raw += e.raw.raw_size;
    }
    let overhead = format::raw::HEADER_SIZE as u64
        + format::raw::TOC_ENTRY_SIZE as u64 * u64::from(h.chunk_count);
    let frac = |b: u64| b as f64 / file_len.max(1) as f64;
    if g.json {
        let chunks: Vec<_> = asset
            .toc()
            .iter()
            .map(|e| {
                serde_json::json!({
                    "index": e.index,
                    "type": format::raw::kind_name(e.raw.kind),
                    "ident": e.raw.ident,
                    "required": e.raw.required(),
                    "codec": if e.raw.codec == format::raw::CODEC_ZSTD { "zstd" } else { "raw" },
                    "offset": e.raw.offset,
                    "stored_bytes": e.raw.stored_size,
                    "raw_bytes": e.raw.raw_size,
                    "crc32c": format!("{:08x}", e.raw.crc32c),
                })
            })
            .collect();
        let parts: Vec<_> = parts
            .iter()
            .map(|(k, p)| {
                serde_json::json!({
                    "part": k.describe(),
                    "type": format::raw::kind_name(k.code()),
                    "chunks": p.chunks,
                    "stored_bytes": p.stored,
                    "raw_bytes": p.raw,
                    "fraction_of_file": frac(p.stored),
                })
            })
            .collect();
        let out = serde_json::json!({
            "file": a.file,
            "version": format!("{}.{}", h.version_major, h.version_minor),
            "file_bytes": file_len,
            "header_and_toc_bytes": overhead,
            "parts": parts,
            "chunks": chunks,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    if g.quiet {
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: .ivga {}.{}, {} bytes, {} chunks",
        a.file.display(),
        h.version_major,
        h.version_minor,
        file_len,
        h.chunk_count
    );
    if let Ok(m) = asset.metadata() {
        println!(
            "  written by {}, units {}, origin {:?}",
            m.tool_version, m.units, m.origin
        );
    }
    println!(
        "  {:<22} {:>6} {:>12} {:>12} {:>7} {:>7}",
        "part", "chunks", "stored", "raw", "ratio", "share"
    );
    for (k, p) in &parts {
        println!(
            "  {:<22} {:>6} {:>12} {:>12} {:>6.2}x {:>6.1}%",
            k.describe(),
            p.chunks,
            p.stored,
            p.raw,
            p.raw as f64 / p.stored.max(1) as f64,
            100.0 * frac(p.stored)
        );
    }
    println!(
        "  {:<22} {:>6} {:>12} {:>12} {:>7} {:>6.1}%",
        "header + toc",
        "",
        overhead,
        overhead,
        "",
        100.0 * frac(overhead)
    );
    Ok(ExitCode::SUCCESS)
}

pub fn verify(a: VerifyArgs, g: &Global) -> CmdResult {
    let (found, chunks) = match format::open_file(&a.file) {
        Ok(asset) => (asset.verify(), asset.toc().len()),
        Err(ivga::Error::Format { source, .. }) => (vec![source], 0),
        Err(e) => return Err(e.into()),
    };
    // A refusal by one of the reader's limits is not damage (spec section
    // 1): it is reported apart, and the file is not called faulty for it.
    let (limits, faults): (Vec<_>, Vec<_>) = found.iter().partition(|f| f.is_limit());
    let line = |f: &FormatError| format!("{}: {f}", a.file.display());
    let faults: Vec<String> = faults.into_iter().map(line).collect();
    let limits: Vec<String> = limits.into_iter().map(line).collect();
    report_faults(&a.file, &faults, &limits, chunks, g)?;
    Ok(if faults.is_empty() && limits.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn report_faults(
    file: &Path,
    faults: &[String],
    limits: &[String],
    chunks: usize,
    g: &Global,
) -> anyhow::Result<()> {
    let ok = faults.is_empty() && limits.is_empty();
    if g.json {
        let out = serde_json::json!({
            "file": file,
            "ok": ok,
            "chunks": chunks,
            "faults": faults,
            "limits": limits,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for f in faults {
        eprintln!("ivga: fault: {f}");
    }
    for l in limits {
        eprintln!("ivga: limit: {l}");
    }
    if ok && !g.quiet {
        println!(
            "{}: ok ({chunks} chunks, structure and every CRC-32C checked)",
            file.display()
        );
    }
    Ok(())
}

pub fn extract(a: ExtractArgs, g: &Global) -> CmdResult {
    if a.mesh.is_none() && a.tiles.is_none() && a.grid.is_none() {
        return Err(super::Usage(
            "nothing to extract: give --mesh FILE.ply, --tiles DIR and/or --grid DIR".into(),
        )
        .into());
    }
    // The asset is an input: no output may be written over it, even with
    // --force (`extract a.ivga --mesh a.ivga --force` would destroy it).
    let _inputs = ivga::pipeline::inputs::Session::begin([&a.file]);
    let asset = open(&a.file)?;
    // Chunk errors name the asset, as opening it does.
    let named = |source: FormatError| ivga::Error::Format {
        path: a.file.clone(),
        source,
    };
    let mut written = Vec::new();
    // What was asked for and not there, said rather than passed over.
    let mut notes: Vec<String> = Vec::new();
    if let Some(path) = &a.mesh {
        if !asset.has_mesh() {
            notes.push(format!("{}: the asset holds no mesh", a.file.display()));
        } else {
            let m = asset.mesh().map_err(named)?;
            let origin = asset.metadata().map_err(named)?.origin;
            // One rule for every output: extract creates the folders it
            // writes into (--tiles and --grid name a folder, --mesh a file
            // in one).
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("creating {}", parent.display()))?;
            }
            let mut f = OutputFile::create(path, a.force, 1 << 20)?;
            let tmp = f.temp_path().to_path_buf();
            write_ply(f.out()?, &m, origin)
                .with_context(|| format!("writing {}", tmp.display()))?;
            f.commit()?;
            written.push(path.clone());
        }
    }
    if let Some(dir) = &a.tiles {
        let pages = asset.tile_pages();
        if pages.is_empty() {
            notes.push(format!(
                "{}: the asset holds no tile pages",
                a.file.display()
            ));
        }
        let gutter = usize::from(a.gutter);
        for id in pages {
            // The header first: the atlas is sized from counts the file
            // declares, so its size is judged before the texels are read.
            let h = asset.tile_page_header(id).map_err(named)?;
            if h.tile_count == 0 {
                notes.push(format!(
                    "{}: tile page {id} holds no tiles; nothing written for it",
                    a.file.display()
                ));
                continue;
            }
            let texels = Atlas::texels_for(u64::from(h.tile_count), h.resolution, gutter);
            if texels > MAX_ATLAS_TEXELS {
                anyhow::bail!(
                    "{}: tile page {id} ({} tile{} of {r}x{r}) makes an atlas of {} texels with \
                     --gutter {gutter}; this tool's limit is {} (2^26) texels per atlas \
                     (a limit of ivga extract, not damage in the file)",
                    a.file.display(),
                    h.tile_count,
                    if h.tile_count == 1 { "" } else { "s" },
                    if texels == u64::MAX {
                        "more than 2^64".to_string()
                    } else {
                        texels.to_string()
                    },
                    MAX_ATLAS_TEXELS,
                    r = h.resolution,
                );
            }
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let page = asset.tile_page(id).map_err(named)?;
            written.extend(write_tile_page(dir, &page, gutter, a.force)?);
        }
    }
    if let Some(dir) = &a.grid {
        let (g3, g2) = (asset.grids3(), asset.grids2());
        if g3.is_empty() && g2.is_empty() {
            notes.push(format!("{}: the asset holds no grids", a.file.display()));
        } else {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        for id in g3 {
            let grid = asset.grid3(id).map_err(named)?;
            let [nx, ny, nz] = grid.dims;
            for z in 0..nz {
                let base = (z as usize) * (nx as usize) * (ny as usize);
                let stem = format!("grid3-{id}-z{z:03}");
                written.extend(write_grid_slice(
                    dir, &stem, &grid.data, base, nx, ny, a.force,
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
                a.force,
            )?);
        }
    }
    if written.is_empty() {
        // Exit 1: a run that wrote nothing did not do what it was asked.
        anyhow::bail!("nothing written: {}", notes.join("; "));
    }
    if g.json {
        let out = serde_json::json!({ "written": written, "warnings": notes });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for n in &notes {
            eprintln!("ivga: warning: {n}");
        }
        if !g.quiet {
            for w in &written {
                println!("wrote {}", w.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Fails before any work where publishing `path` would fail (see
/// [`ivga::pipeline::output::check_target`]).
fn check_new(path: &Path, force: bool) -> anyhow::Result<()> {
    Ok(ivga::pipeline::output::check_target(path, force)?)
}

/// Writes `bytes` to `path` through the atomic writer: a complete file or
/// none, never over an input, a device or (without --force) a file.
fn publish(path: &Path, force: bool, bytes: &[u8]) -> anyhow::Result<()> {
    let mut f = OutputFile::create(path, force, 1 << 16)?;
    f.write_all(bytes)?;
    f.commit()?;
    Ok(())
}

/// Binary little-endian PLY: vertices with normals (and colours), faces
/// with their tile page and slot.
fn write_ply(f: &mut BufWriter<File>, m: &Mesh, origin: [f64; 3]) -> std::io::Result<()> {
    writeln!(f, "ply\nformat binary_little_endian 1.0")?;
    writeln!(
        f,
        "comment ivga origin {} {} {} (positions are relative to it)",
        origin[0], origin[1], origin[2]
    )?;
    writeln!(f, "element vertex {}", m.positions.len())?;
    for p in ["x", "y", "z", "nx", "ny", "nz"] {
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
        for x in p.iter().chain(n) {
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
) -> anyhow::Result<Vec<PathBuf>> {
    let atlas = Atlas::pack(page, gutter).with_context(|| {
        format!(
            "tile page {}: its atlas would pass the limit of {MAX_ATLAS_TEXELS} texels",
            page.page
        )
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

fn save_png16(path: &Path, w: usize, h: usize, px: Vec<u16>, force: bool) -> anyhow::Result<()> {
    let img = image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_raw(w as u32, h as u32, px)
        .context("image buffer size")?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .with_context(|| format!("encoding {}", path.display()))?;
    publish(path, force, png.get_ref())
}

fn save_exr(
    path: &Path,
    w: usize,
    h: usize,
    chans: Vec<(String, Vec<f32>)>,
    force: bool,
) -> anyhow::Result<()> {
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
        .with_context(|| format!("encoding {}", path.display()))?;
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
) -> anyhow::Result<Vec<PathBuf>> {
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
