//! A lit scene on disk: the folder `ivga light` writes and `ivga query
//! --irradiance` (and the renderer) opens.
//!
//! Layout: `OUT/scene.toml`, the input scene with every object's source
//! replaced by `asset = "NAME.ivga"`, and one asset per object holding its
//! mesh (in the object's own coordinates, as its source had them), an
//! asset source's other chunks copied as stored (tiles are not decoded)
//! and its grid (`GRD3` or `GRD2`,
//! full f16 and compact forms, format-spec 7.4-7.6). The folder is built
//! beside its final path and renamed into place whole, so a reader never
//! sees half of one; the inputs are only read.
//!
//! Frames. A grid is computed in scene coordinates in its object's frame;
//! the asset stores it in the object's coordinates: for the object's
//! transform `scene = t + s R q`, a grid point `p` is `R^T (p - t) / s`
//! relative to the asset's origin, spacings divide by `s`, and vectors
//! (directions with an irradiance magnitude) rotate by `R^T`. Memory: one
//! object's mesh and tiles at a time, plus the grids.
//!
//! [`light_scene`] is the whole of `ivga light` as a library call: a scene
//! file in, every grid planned, computed ([`crate::light::precompute`],
//! rayon over each grid's vertices, one grid at a time) and written as the
//! lit folder, and a typed [`LightReport`] out. It notes the scene as the
//! run's input ([`crate::pipeline::inputs::Session`], process-wide): runs
//! in one process go one at a time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DMat3, DVec3, Vec3};

use crate::error::{Error, Result};
use crate::format::{
    self, AssetWriter, Bounds, ChunkKind, GridData, IrradianceGrid2, IrradianceGrid3, Metadata,
    Precision, TileAddress, WriteOptions,
};
pub use crate::light::assets::ScanAssets;
use crate::light::assets::{self, ScanAsset};
use crate::light::grid::{Frame, Grid, Vectors};
use crate::light::precompute::{self, GridParams, GridReport, NoGrid};
use crate::light::scene::{GridKind, LightSpec, ObjectSpec, RenderOverrides, Scene, Source};
use crate::light::world::World;

/// The scene file inside a lit folder.
pub const SCENE_FILE: &str = "scene.toml";

/// Largest `f16`: grids with larger values are stored as full `f32`.
const F16_MAX: f32 = 65504.0;

/// An object's asset file name: its name with anything but letters,
/// digits, `-` and `_` replaced, made unique among `taken`.
fn file_name(name: &str, taken: &mut Vec<String>) -> String {
    let mut base: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if base.is_empty() {
        base = "object".into();
    }
    let mut candidate = format!("{base}.ivga");
    let mut k = 2;
    while taken.iter().any(|t| t.eq_ignore_ascii_case(&candidate)) {
        candidate = format!("{base}-{k}.ivga");
        k += 1;
    }
    taken.push(candidate.clone());
    candidate
}

/// Object to scene: `(R, t, s)`.
fn transform(spec: &ObjectSpec) -> (DMat3, DVec3, f64) {
    (
        spec.transform.rotation(),
        DVec3::from(spec.transform.translate),
        spec.transform.scale,
    )
}

/// The grid in the asset's frame (`asset_origin`: its META origin).
pub enum GridChunk {
    Grid3(IrradianceGrid3),
    Grid2(IrradianceGrid2),
}

/// `grid` as an asset chunk of ident `id` (see the module documentation).
pub fn grid_to_asset(
    grid: &Grid,
    spec: &ObjectSpec,
    asset_origin: [f64; 3],
    id: u32,
) -> Result<GridChunk> {
    let (r, t, s) = transform(spec);
    let rt = r.transpose();
    let f = &grid.frame;
    let origin = (rt * (f.origin - t) / s - DVec3::from(asset_origin))
        .as_vec3()
        .to_array();
    let axes = f.axes.map(|a| (rt * a).normalize());
    // Vectors are stored in the asset's axes: local (frame) components
    // times the frame's axes in the asset frame.
    let m = DMat3::from_cols(axes[0], axes[1], axes[2]).as_mat3();
    let mut full = Vec::with_capacity(grid.vectors.len() * 54);
    for v in &grid.vectors {
        for d in v {
            for c in d {
                full.extend_from_slice(&(m * *c).to_array());
            }
        }
    }
    let max = full.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    let precision = if max < F16_MAX {
        Precision::F16
    } else {
        Precision::F32
    };
    let mut data = GridData {
        valid: grid.valid.clone(),
        full: Some((precision, full)),
        compact: None,
    };
    // Full vectors are present: deriving the compact form cannot fail.
    data.derive_compact()
        .map_err(|e| Error::Invalid(format!("grid of {}: {e}", grid.object)))?;
    let spacing = f.spacing.map(|x| (x / s) as f32);
    Ok(if f.is_planar() {
        GridChunk::Grid2(IrradianceGrid2 {
            id,
            dims: [f.dims[0], f.dims[1]],
            origin,
            axis_u: axes[0].as_vec3().to_array(),
            axis_v: axes[1].as_vec3().to_array(),
            normal: axes[2].as_vec3().to_array(),
            spacing: [spacing[0], spacing[1]],
            data,
        })
    } else {
        GridChunk::Grid3(IrradianceGrid3 {
            id,
            dims: f.dims,
            origin,
            spacing,
            data,
        })
    })
}

/// The grid an asset stores, placed in the scene by `spec`'s transform.
fn grid_from_asset(
    name: &str,
    spec: &ObjectSpec,
    asset_origin: [f64; 3],
    frame_asset: ([f32; 3], [[f32; 3]; 3], [f32; 3], [u32; 3]),
    data: &GridData,
) -> Grid {
    let (r, t, s) = transform(spec);
    let (origin, axes, spacing, dims) = frame_asset;
    let axes_asset = axes.map(|a| DVec3::from(a.map(f64::from)).normalize());
    let frame = Frame {
        origin: t + r * ((DVec3::from(origin.map(f64::from)) + DVec3::from(asset_origin)) * s),
        axes: axes_asset.map(|a| r * a),
        spacing: spacing.map(|x| f64::from(x) * s),
        dims,
    };
    // Asset-frame vectors to frame components.
    let mt = DMat3::from_cols(axes_asset[0], axes_asset[1], axes_asset[2])
        .transpose()
        .as_mat3();
    let n = data.valid.len();
    let vectors: Vec<Vectors> = (0..n)
        .map(|i| {
            std::array::from_fn(|d| {
                let v = data
                    .full_vectors(i, d)
                    .or_else(|| {
                        data.compact
                            .as_ref()
                            .and_then(|c| c.get(i * 6 + d))
                            .map(|c| c.to_rgb_vectors())
                    })
                    .unwrap_or([[0.0; 3]; 3]);
                v.map(|c| mt * Vec3::from(c))
            })
        })
        .collect();
    Grid {
        object: name.to_string(),
        frame,
        valid: data.valid.clone(),
        vectors,
    }
}

/// The grids of every object of a lit scene (objects whose asset holds
/// none get `None`), in the scene's frame.
pub fn load_grids(scene: &Scene) -> Result<Vec<Option<Grid>>> {
    let mut out = Vec::with_capacity(scene.objects.len());
    for spec in &scene.objects {
        let Source::Asset(path) = &spec.source else {
            out.push(None);
            continue;
        };
        let asset = format::open_file(path)?;
        let fmt = |source| Error::Format {
            path: path.clone(),
            source,
        };
        let meta = asset.metadata().map_err(fmt)?;
        let grid = if let Some(&id) = asset.grids3().first() {
            let g = asset.grid3(id).map_err(fmt)?;
            let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            Some(grid_from_asset(
                &spec.name,
                spec,
                meta.origin,
                (g.origin, axes, g.spacing, g.dims),
                &g.data,
            ))
        } else if let Some(&id) = asset.grids2().first() {
            let g = asset.grid2(id).map_err(fmt)?;
            let axes = [g.axis_u, g.axis_v, g.normal];
            let spacing = [g.spacing[0], g.spacing[1], 0.0];
            Some(grid_from_asset(
                &spec.name,
                spec,
                meta.origin,
                (g.origin, axes, spacing, [g.dims[0], g.dims[1], 1]),
                &g.data,
            ))
        } else {
            None
        };
        out.push(grid);
    }
    Ok(out)
}

/// What [`light_scene`] takes: `ivga light`'s arguments.
#[derive(Debug, Clone)]
pub struct LightOptions {
    /// The scene file (TOML; see docs/scene.md).
    pub scene: PathBuf,
    /// The lit folder to write.
    pub output: PathBuf,
    /// Paths per grid vertex (with `target_error`: the most a vertex takes).
    pub samples: u32,
    /// Stop each vertex once its relative standard error is this small.
    pub target_error: Option<f64>,
    /// The most memory one grid may take, bytes.
    pub budget_bytes: u64,
    /// The path tracer's settings in place of the scene's.
    pub trace: RenderOverrides,
    /// Fill invalid vertices from their valid neighbours (see
    /// [`GridParams::dilate`]).
    pub dilate: bool,
    /// Replace an existing output folder.
    pub force: bool,
}

/// Told of each grid's progress while [`light_scene`] computes it; the
/// vertex counts come from rayon's workers, hence `Sync`.
pub trait GridProgress: Sync {
    /// Object `object`'s grid of `vertices` vertices begins.
    fn begin(&self, _object: &str, _vertices: u64) {}
    /// `vertices` more vertices are done.
    fn advance(&self, vertices: u64);
    /// The grid begun last is done (also when it failed).
    fn end(&self) {}
}

impl GridProgress for crate::pipeline::NoProgress {
    fn advance(&self, _: u64) {}
}

/// What [`light_scene`] did: the grids' reports, the objects left without
/// one and why, and the time of each phase.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LightReport {
    pub scene: PathBuf,
    pub output: PathBuf,
    pub grids: Vec<GridReport>,
    pub without_grid: Vec<(String, NoGrid)>,
    /// The scan objects' assets, built or reused ([`light_scene_with`]).
    pub scan_assets: Vec<ScanAsset>,
    pub load_s: f64,
    pub light_s: f64,
    pub write_s: f64,
}

/// Precomputes every object's irradiance grid on the scene as given (the
/// simplified meshes with their normal maps) and writes the lit folder
/// `o.output` (see the module documentation). Fails before any work when
/// the output exists without `force` or is the scene's own folder, and
/// before any grid is computed when one is over the budget.
pub fn light_scene(o: &LightOptions, progress: &dyn GridProgress) -> Result<LightReport> {
    light_scene_with(o, progress, None)
}

/// [`light_scene`], where `scan_assets` given, with the scan objects'
/// assets built (or reused) first and lit with their normal maps; without
/// it, their scans are simplified in memory on load.
pub fn light_scene_with(
    o: &LightOptions,
    progress: &dyn GridProgress,
    scan_assets: Option<ScanAssets>,
) -> Result<LightReport> {
    if o.output.exists() && !o.force {
        return Err(Error::Invalid(format!(
            "{} exists; pass --force to replace it",
            o.output.display()
        )));
    }
    // The builds come first: each is a command of its own, with its own
    // session of inputs (process-wide), before the lighting's.
    let (built, scene) = match scan_assets {
        Some(a) => {
            let mut scene = Scene::load(&o.scene)?;
            let built = assets::prepare(&mut scene, &a)?;
            (built, Some(scene))
        }
        None => (Vec::new(), None),
    };
    let _inputs = crate::pipeline::inputs::Session::begin([&o.scene]);
    let scene = match scene {
        Some(s) => s,
        None => Scene::load(&o.scene)?,
    };
    let dir = match o.scene.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let (Ok(out), Ok(dir)) = (std::fs::canonicalize(&o.output), std::fs::canonicalize(dir)) {
        if out == dir {
            return Err(Error::Invalid(format!(
                "{}: is the scene's own folder; refusing to replace it",
                o.output.display()
            )));
        }
    }
    let render = o.trace.apply(scene.render);
    let params = GridParams {
        samples: o.samples,
        target_error: o.target_error,
        budget_bytes: o.budget_bytes,
        render,
        dilate: o.dilate,
    };
    let t = Instant::now();
    let world = World::load(&scene)?;
    let load_s = t.elapsed().as_secs_f64();
    // Every grid is planned (and refused beyond the budget) before any
    // is computed.
    let plans = precompute::plan(&world, &scene, &params)?;
    let t = Instant::now();
    let mut grids = vec![None; scene.objects.len()];
    let mut reports = Vec::new();
    let mut without = Vec::new();
    for (i, p) in plans.iter().enumerate() {
        let name = &scene.objects[i].name;
        match p {
            Err(why) => without.push((name.clone(), why.clone())),
            Ok(plan) => {
                progress.begin(name, plan.frame.vertex_count() as u64);
                let done = precompute::compute(&world, &scene, plan, &params, i as u32, &|k| {
                    progress.advance(k)
                });
                progress.end();
                let (grid, report) = done?;
                if precompute::is_dark(&grid) {
                    without.push((name.clone(), NoGrid::Dark));
                } else {
                    grids[i] = Some(grid);
                    reports.push(report);
                }
            }
        }
    }
    let light_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let record = serde_json::json!({
        "scene": o.scene.display().to_string(),
        "samples": params.samples,
        "target_error": params.target_error,
        "max_bounces": render.max_bounces,
        "seed": render.seed,
        "sampler": render.sampler,
        "dilate": params.dilate,
    });
    write(&o.output, &scene, &world, &grids, record, o.force)?;
    let write_s = t.elapsed().as_secs_f64();
    Ok(LightReport {
        scene: o.scene.clone(),
        output: o.output.clone(),
        grids: reports,
        without_grid: without,
        scan_assets: built,
        load_s,
        light_s,
        write_s,
    })
}

/// The grids of the lit folder `lit_dir`, one per object of `scene` of
/// the same name (none where the lit scene has no such object or grid).
/// (`ivga reference --grids`: another scene's objects shaded from a lit
/// folder's grids.)
pub fn grids_by_name(lit_dir: &Path, scene: &Scene) -> Result<Vec<Option<Grid>>> {
    let lit_scene = Scene::load(&scene_path(lit_dir))?;
    let mut grids = load_grids(&lit_scene)?;
    Ok(scene
        .objects
        .iter()
        .map(|o| {
            lit_scene
                .objects
                .iter()
                .position(|l| l.name == o.name)
                .and_then(|i| grids.get_mut(i).and_then(Option::take))
        })
        .collect())
}

/// The scene file of a lit folder, or the file itself.
pub fn scene_path(out: &Path) -> PathBuf {
    if out.is_dir() {
        out.join(SCENE_FILE)
    } else {
        out.to_path_buf()
    }
}

/// Writes the lit folder `out` (see the module documentation): every
/// object's asset with its grid (`grids[i]` for object `i`), and the
/// scene rewritten to name them. `params` goes into each asset's META
/// `params.light`. Fails without touching `out` when it exists and
/// `overwrite` is false.
pub fn write(
    out: &Path,
    scene: &Scene,
    world: &World,
    grids: &[Option<Grid>],
    params: serde_json::Value,
    overwrite: bool,
) -> Result<()> {
    if out.exists() && !overwrite {
        return Err(Error::Invalid(format!(
            "{} exists; pass --force to replace it",
            out.display()
        )));
    }
    if out.exists() && !out.is_dir() {
        return Err(Error::Invalid(format!(
            "{}: exists and is not a folder",
            out.display()
        )));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = out
        .file_name()
        .ok_or_else(|| Error::Invalid(format!("{}: not a folder name", out.display())))?
        .to_string_lossy()
        .to_string();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.partial-"))
        .tempdir_in(&parent)
        .map_err(|e| Error::io(&parent, e))?;
    let mut taken = vec![SCENE_FILE.to_string()];
    let mut files = Vec::with_capacity(scene.objects.len());
    for (i, spec) in scene.objects.iter().enumerate() {
        let file = file_name(&spec.name, &mut taken);
        write_object(
            &tmp.path().join(&file),
            spec,
            world,
            i,
            grids.get(i).and_then(|g| g.as_ref()),
            &params,
        )?;
        files.push(file);
    }
    let text = scene_text(scene, &files);
    std::fs::write(tmp.path().join(SCENE_FILE), text)
        .map_err(|e| Error::io(tmp.path().join(SCENE_FILE), e))?;
    // Publish: the new folder takes the name; an old one (with --force)
    // is moved aside first and removed once the new one is in place.
    let staged = tmp.keep();
    let old = if out.exists() {
        let aside = parent.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(out, &aside).map_err(|e| Error::io(out, e))?;
        Some(aside)
    } else {
        None
    };
    if let Err(e) = std::fs::rename(&staged, out) {
        if let Some(a) = &old {
            let _ = std::fs::rename(a, out);
        }
        let _ = std::fs::remove_dir_all(&staged);
        return Err(Error::io(out, e));
    }
    if let Some(a) = old {
        let _ = std::fs::remove_dir_all(a);
    }
    Ok(())
}

/// One object's asset: its source's mesh and tiles (asset sources) or its
/// mesh from the world put back in object coordinates, and its grid.
fn write_object(
    path: &Path,
    spec: &ObjectSpec,
    world: &World,
    index: usize,
    grid: Option<&Grid>,
    params: &serde_json::Value,
) -> Result<()> {
    let mut w = AssetWriter::create(
        path,
        WriteOptions {
            overwrite: false,
            zstd_level: None,
        },
    )?;
    let meta = match &spec.source {
        Source::Asset(src) => {
            let asset = format::open_file(src)?;
            let fmt = |source| Error::Format {
                path: src.clone(),
                source,
            };
            let mut meta = asset.metadata().map_err(fmt)?;
            set_light_params(&mut meta, params);
            w.write_metadata(&meta)?;
            // Every other chunk (the mesh, the tile pages, a preview,
            // optional chunks of later versions) as stored: one chunk in
            // memory at a time, nothing decoded; the old grids give way to
            // the new one.
            for e in asset.toc() {
                if matches!(
                    e.kind,
                    ChunkKind::Metadata | ChunkKind::Grid3 | ChunkKind::Grid2
                ) {
                    continue;
                }
                w.copy_chunk(&e.raw, &asset.stored_bytes(e).map_err(fmt)?)?;
            }
            meta
        }
        Source::Mesh(_) | Source::Scan { .. } => {
            let sources = match &spec.source {
                Source::Scan { paths, .. } => paths.clone(),
                Source::Mesh(p) | Source::Asset(p) => vec![p.clone()],
            };
            let (mesh, origin, bounds) = object_mesh(world, index, spec);
            let mut meta = Metadata {
                tool_version: format!("ivga {}", env!("CARGO_PKG_VERSION")),
                units: "m".into(),
                origin,
                bounds,
                sources: sources
                    .iter()
                    .map(|p| crate::simplify::build::hash_file(p))
                    .collect::<Result<Vec<_>>>()?,
                params: serde_json::json!({}),
            };
            set_light_params(&mut meta, params);
            w.write_metadata(&meta)?;
            w.write_mesh(&mesh)?;
            meta
        }
    };
    if let Some(g) = grid {
        match grid_to_asset(g, spec, meta.origin, 0)? {
            GridChunk::Grid3(g) => w.write_grid3(&g)?,
            GridChunk::Grid2(g) => w.write_grid2(&g)?,
        };
    }
    w.finish()?;
    Ok(())
}

fn set_light_params(meta: &mut Metadata, params: &serde_json::Value) {
    if !meta.params.is_object() {
        meta.params = serde_json::json!({});
    }
    if let Some(m) = meta.params.as_object_mut() {
        m.insert("light".into(), params.clone());
    }
}

/// Object `index`'s triangles from the world, in its own coordinates
/// (`R^T (p - t) / s`), relative to the centre of their bounds, with
/// area-weighted vertex normals.
fn object_mesh(world: &World, index: usize, spec: &ObjectSpec) -> (format::Mesh, [f64; 3], Bounds) {
    let (r, t, s) = transform(spec);
    let rt = r.transpose();
    let (positions, tris) = world.object_mesh(index);
    let origin = DVec3::from(world.origin);
    let local: Vec<DVec3> = positions
        .iter()
        .map(|p| rt * (origin + Vec3::from(*p).as_dvec3() - t) / s)
        .collect();
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &local {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let centre = 0.5 * (lo + hi);
    let mut normals = vec![DVec3::ZERO; local.len()];
    for tri in &tris {
        let [a, b, c] = tri.map(|v| local[v as usize]);
        let n = (b - a).cross(c - a);
        for v in tri {
            normals[*v as usize] += n;
        }
    }
    let mesh = format::Mesh {
        positions: local
            .iter()
            .map(|p| (*p - centre).as_vec3().to_array())
            .collect(),
        normals: normals
            .iter()
            .map(|n| {
                let n = n.normalize_or_zero();
                if n == DVec3::ZERO {
                    [0.0, 0.0, 1.0]
                } else {
                    n.as_vec3().to_array()
                }
            })
            .collect(),
        colours: None,
        tiles: vec![TileAddress::NONE; tris.len()],
        triangles: tris,
    };
    (
        mesh,
        centre.to_array(),
        Bounds {
            min: lo.to_array(),
            max: hi.to_array(),
        },
    )
}

/// A TOML string literal.
fn quoted(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn v3<T: std::fmt::Debug>(v: [T; 3]) -> String {
    format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2])
}

/// The scene with object `i` read from `files[i]` (relative to the lit
/// folder); lights, cameras and render settings as given, with absolute
/// paths.
fn scene_text(scene: &Scene, files: &[String]) -> String {
    let mut s = String::from(
        "# Written by `ivga light`: the objects' assets hold their irradiance grids.\n",
    );
    s.push_str(&format!("units = {}\n\n", quoted(&scene.units)));
    for (spec, file) in scene.objects.iter().zip(files) {
        s.push_str("[[object]]\n");
        s.push_str(&format!("name = {}\n", quoted(&spec.name)));
        s.push_str(&format!("asset = {}\n", quoted(file)));
        let t = &spec.transform;
        s.push_str(&format!(
            "translate = {}\nrotate = {}\nscale = {:?}\n",
            v3(t.translate),
            v3(t.rotate_deg),
            t.scale
        ));
        s.push_str(&format!("albedo = {}\n", v3(spec.albedo)));
        if spec.emission.iter().any(|&e| e > 0.0) {
            s.push_str(&format!("emission = {}\n", v3(spec.emission)));
        }
        s.push_str(&format!("two_sided = {}\n", spec.two_sided));
        let kind = match spec.grid.kind {
            GridKind::Auto => "auto",
            GridKind::Grid3 => "3d",
            GridKind::Grid2 => "2d",
            GridKind::None => "none",
        };
        s.push_str(&format!("grid = {{ kind = {} }}\n\n", quoted(kind)));
    }
    for l in &scene.lights {
        s.push_str("[[light]]\n");
        match l {
            LightSpec::Point { position, intensity } => {
                s.push_str(&format!("type = \"point\"\nposition = {}\nintensity = {}\n", v3(*position), v3(*intensity)))
            }
            LightSpec::Spot {
                position,
                direction,
                intensity,
                inner_deg,
                outer_deg,
            } => s.push_str(&format!(
                "type = \"spot\"\nposition = {}\ndirection = {}\nintensity = {}\ninner = {inner_deg:?}\nouter = {outer_deg:?}\n",
                v3(*position),
                v3(*direction),
                v3(*intensity)
            )),
            LightSpec::Directional { direction, irradiance } => s.push_str(&format!(
                "type = \"directional\"\ndirection = {}\nirradiance = {}\n",
                v3(*direction),
                v3(*irradiance)
            )),
            LightSpec::Rect {
                centre,
                edge1,
                edge2,
                radiance,
            } => s.push_str(&format!(
                "type = \"rect\"\ncentre = {}\nedge1 = {}\nedge2 = {}\nradiance = {}\n",
                v3(*centre),
                v3(*edge1),
                v3(*edge2),
                v3(*radiance)
            )),
            LightSpec::Disk {
                centre,
                normal,
                radius,
                radiance,
            } => s.push_str(&format!(
                "type = \"disk\"\ncentre = {}\nnormal = {}\nradius = {radius:?}\nradiance = {}\n",
                v3(*centre),
                v3(*normal),
                v3(*radiance)
            )),
            LightSpec::Sky { radiance } => s.push_str(&format!("type = \"sky\"\nradiance = {}\n", v3(*radiance))),
            LightSpec::Environment {
                path,
                scale,
                up,
                rotate_deg,
            } => {
                let abs = std::fs::canonicalize(path).unwrap_or_else(|_| path.clone());
                s.push_str(&format!(
                    "type = \"environment\"\nfile = {}\nscale = {}\nup = {}\nrotate = {rotate_deg:?}\n",
                    quoted(&abs.display().to_string()),
                    v3(*scale),
                    v3(*up)
                ))
            }
        }
        s.push('\n');
    }
    for c in &scene.cameras {
        s.push_str(&format!(
            "[[camera]]\nname = {}\nposition = {}\ntarget = {}\nup = {}\nfov = {:?}\nwidth = {}\nheight = {}\n\n",
            quoted(&c.name),
            v3(c.position),
            v3(c.target),
            v3(c.up),
            c.fov_deg,
            c.width,
            c.height
        ));
    }
    let r = &scene.render;
    s.push_str(&format!(
        "[render]\nsamples = {}\nmax_bounces = {}\nrr_bounces = {}\nseed = {}\nsampler = {}\n",
        r.samples,
        r.max_bounces,
        r.rr_bounces,
        r.seed,
        quoted(match r.sampler {
            crate::light::sampler::SamplerKind::Sobol => "sobol",
            crate::light::sampler::SamplerKind::Random => "random",
        })
    ));
    s
}
