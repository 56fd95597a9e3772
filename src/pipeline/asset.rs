//! Scans to a written asset: the whole runs behind `ivga simplify`,
//! `ivga build` and `ivga bake`, as library calls that the CLI and tests
//! make alike.
//!
//! Input: options naming the scans (and, for [`rebake`], an asset whose
//! mesh to bake), the stages' typed parameters and the output path. Output:
//! the asset on disk, published atomically ([`AssetWriter`]), and a typed
//! outcome: the stages' reports, what was written and how long it took.
//! Each run first notes its inputs ([`inputs::Session`]: none may be the
//! output, none may change before the output is published) and checks the
//! output path, so that a path that cannot be written fails before the
//! passes. Memory and threads: those of the stages
//! ([`crate::simplify::build`], [`crate::bake::build`]) one after the other,
//! plus one chunk's payload while writing; the session is process-wide, so
//! runs in one process go one at a time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::bake::accuracy::{AccuracyMeter, AngleReport};
use crate::bake::build::{self as bake, BakeReport, Baked};
use crate::bake::layout::Resolution as TileResolution;
use crate::error::{Error, Result};
use crate::format::params::MipsParam;
use crate::format::params::{self, BakeParams, TilesParam};
use crate::format::tiles::codec::TexelCodec;
use crate::format::{self, AssetWriter, MeshCodec, TileEncoding, WriteOptions};
use crate::pipeline::checkpoint::{self, Checkpoint, Found};
use crate::pipeline::inputs;
use crate::pipeline::memory::peak_rss_bytes;
use crate::pipeline::pass::{self, Inputs, Pass};
use crate::pipeline::preset;
use crate::pipeline::Progress;
use crate::scan::Batch;
use crate::simplify::build::{self as simplify, SimplifyReport};

/// zstd level of the assets `ivga simplify` writes, and the default of
/// `ivga build`'s and `ivga bake`'s `--zstd-level`. A mesh is float
/// positions and normals, which the higher levels' longer match searches
/// barely shrink: level 19 made `ivga simplify`'s write phase seconds long
/// on one thread for a chunk about as large (measured in
/// docs/bench/simplify.md).
pub const DEFAULT_ZSTD_LEVEL: i32 = 3;

/// The tile codec of `ivga build` and of `ivga bake` on an asset that
/// records none: OCT16 `TILE` pages without mips (format 1.0), until issue
/// 24's sweep picks a default from its measurements.
pub const DEFAULT_TILE_ENCODING: TileEncoding = TileEncoding::PLAIN;

/// Where the asset goes and how.
#[derive(Debug, Clone)]
pub struct Output {
    pub path: PathBuf,
    /// Replace an existing file (`--force`).
    pub force: bool,
    /// zstd level of the chunks; `None` stores them raw.
    pub zstd_level: Option<i32>,
    /// How the mesh is stored (`--mesh-codec`).
    pub mesh: MeshChoice,
    /// How the tile pages are stored (`--tile-codec`, `--tile-mips`); what
    /// is `None` is [`DEFAULT_TILE_ENCODING`]'s for `build` and the
    /// source asset's for `rebake`.
    pub tiles: TileChoice,
}

/// The tile codec and mips as the command line gives them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TileChoice {
    pub codec: Option<TexelCodec>,
    /// Levels below level 0; `u8::MAX` for all of them.
    pub mips: Option<u8>,
}

impl TileChoice {
    /// The encoding, with what is not given taken from `inherited`.
    pub fn resolve(self, inherited: TileEncoding) -> TileEncoding {
        TileEncoding {
            codec: self.codec.unwrap_or(inherited.codec),
            mips: self.mips.unwrap_or(inherited.mips),
        }
    }
}

/// The mesh codec as the command line gives it: the compact mesh's step in
/// cells, which becomes file units once the run knows its cell size.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum MeshChoice {
    /// `MESH`, float positions and normals (today's default).
    #[default]
    Float,
    /// `MSHC` on a grid of `step_cells x cell` (position error at most
    /// `step x sqrt(3) / 2` a vertex).
    Compact { step_cells: f64 },
}

impl MeshChoice {
    /// The writer's codec for a mesh of cell size `cell`.
    pub fn codec(self, cell: f64) -> MeshCodec {
        match self {
            MeshChoice::Float => MeshCodec::Float,
            MeshChoice::Compact { step_cells } => MeshCodec::Compact {
                step: (step_cells * cell) as f32,
            },
        }
    }
}

impl Output {
    fn options(&self) -> WriteOptions {
        WriteOptions {
            overwrite: self.force,
            zstd_level: self.zstd_level,
        }
    }
}

/// What was written, and the run's time and memory.
#[derive(Debug, Clone, Serialize)]
pub struct Written {
    pub output: PathBuf,
    pub asset_bytes: u64,
    pub write_s: f64,
    pub total_s: f64,
    pub peak_rss_bytes: Option<u64>,
    pub threads: usize,
}

impl Written {
    fn measure(path: &Path, write_s: f64, start: Instant) -> Written {
        Written {
            output: path.to_path_buf(),
            asset_bytes: std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
            write_s,
            total_s: start.elapsed().as_secs_f64(),
            peak_rss_bytes: peak_rss_bytes(),
            threads: rayon::current_num_threads(),
        }
    }
}

/// `ivga simplify`.
#[derive(Debug, Clone)]
pub struct SimplifyOptions {
    pub inputs: Inputs,
    pub params: simplify::Params,
    pub output: Output,
}

/// The outcome of [`simplify`].
#[derive(Debug, Clone)]
pub struct SimplifyOutcome {
    pub report: SimplifyReport,
    pub written: Written,
}

/// Simplifies the scans and writes the mesh as an asset (no tiles).
pub fn simplify(o: &SimplifyOptions, progress: &dyn Progress) -> Result<SimplifyOutcome> {
    let start = Instant::now();
    let _session = inputs::Session::begin(&o.inputs.paths);
    AssetWriter::check_target(&o.output.path, o.output.force)?;
    let result = simplify::simplify_scan(&o.inputs, &o.params, progress)?;
    let t = Instant::now();
    let codec = o.output.mesh.codec(result.report.cell);
    result.write(&o.output.path, o.output.options(), codec)?;
    let write_s = t.elapsed().as_secs_f64();
    Ok(SimplifyOutcome {
        written: Written::measure(&o.output.path, write_s, start),
        report: result.report,
    })
}

/// The bake's settings, shared by [`build`] and [`rebake`].
#[derive(Debug, Clone)]
pub struct BakeOptions {
    /// `resolution` [`TileResolution::Auto`]'s point count is filled in
    /// from the scan (its value here is ignored).
    pub params: bake::Params,
    /// Measure the baked normals against the points' own (one more pass).
    pub measure: bool,
}

/// `ivga build`: simplification, then the bake, in one asset.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    pub inputs: Inputs,
    pub simplify: simplify::Params,
    pub bake: BakeOptions,
    pub output: Output,
    /// Resume from a valid checkpoint of the same build (`OUT.partial/`,
    /// see [`checkpoint`]); `false` (`--no-resume`) removes it and starts
    /// over. Checkpoints are written either way.
    pub resume: bool,
    /// The preset the knobs came from, recorded as `META.params.preset`.
    pub preset: Option<preset::Record>,
}

impl BuildOptions {
    /// Every parameter that shapes the asset, for the checkpoint's key
    /// (the output's path and `--force` do not).
    pub fn key_params(&self) -> String {
        format!(
            "{:?} {:?} {:?} zstd {:?} mesh {:?}",
            self.inputs.options, self.simplify, self.bake, self.output.zstd_level, self.output.mesh
        )
    }
}

/// `ivga bake`: the tiles of an asset's mesh, from scans.
#[derive(Debug, Clone)]
pub struct RebakeOptions {
    /// The asset whose mesh to bake (its metadata gives the cell size).
    pub asset: PathBuf,
    pub scans: Inputs,
    pub bake: BakeOptions,
    pub output: Output,
}

/// The outcome of [`build`] and [`rebake`].
#[derive(Debug, Clone)]
pub struct BakeOutcome {
    /// The simplification ([`build`] only).
    pub simplify: Option<SimplifyReport>,
    pub bake: BakeReport,
    pub accuracy: Option<AngleReport>,
    pub measure_s: Option<f64>,
    /// What the report should warn of (see [`bake_warnings`]; a
    /// checkpoint ignored or not written).
    pub warnings: Vec<String>,
    /// The checkpoint [`build`] resumed from, skipping the simplification
    /// (whose report is then in the asset's metadata, not in `simplify`).
    pub resumed: Option<PathBuf>,
    pub written: Written,
}

/// Simplifies the scans, bakes their tiles and writes both as one asset;
/// resumes from the simplification of an earlier run killed before it
/// finished (see [`checkpoint`]).
pub fn build(o: &BuildOptions, progress: &dyn Progress) -> Result<BakeOutcome> {
    let start = Instant::now();
    let _session = inputs::Session::begin(&o.inputs.paths);
    if let Err(e) = AssetWriter::check_target(&o.output.path, o.output.force) {
        // A run killed between publishing its output and removing its
        // checkpoint leaves both: the output is whole and the checkpoint
        // of the same inputs and parameters spent, so it goes; the
        // output is still not replaced without `--force`. (The output is
        // checked before the inputs are read, so that an unwritable one
        // fails first.)
        if o.output.path.exists() {
            if let Ok(key) = checkpoint::Key::of_inputs(&o.inputs, o.key_params()) {
                let spent = Checkpoint::new(&o.output.path, key);
                if let Found::Simplified { .. } = spent.find() {
                    let _ = spent.remove();
                }
            }
        }
        return Err(e);
    }
    let ckpt = Checkpoint::new(
        &o.output.path,
        checkpoint::Key::of_inputs(&o.inputs, o.key_params())?,
    );
    let mut warnings = Vec::new();
    let found = if o.resume {
        ckpt.find()
    } else {
        ckpt.remove()?;
        Found::None
    };
    let resumed = match found {
        Found::None => None,
        Found::Ignored(why) => {
            warnings.push(why);
            None
        }
        Found::Simplified { asset, bake_points } => match load_simplified(&asset) {
            Ok((mesh, metadata)) => Some((asset, mesh, metadata, bake_points)),
            Err(e) => {
                warnings.push(format!(
                    "checkpoint {} does not read ({e}); ignoring it and starting over",
                    asset.display()
                ));
                ckpt.remove()?;
                None
            }
        },
    };
    let (mesh, metadata, report, points, resumed) = match resumed {
        Some((asset, mesh, metadata, points)) => (mesh, metadata, None, points, Some(asset)),
        None => {
            let result = simplify::simplify_scan(&o.inputs, &o.simplify, progress)?;
            let c = &result.report.clustering;
            let points = if c.points_with_normals > 0 {
                c.points_with_normals
            } else {
                c.points
            };
            // A checkpoint that cannot be written costs a resume, not the
            // build: the output may still fit where the checkpoint did not.
            if let Err(e) = save_simplified(&ckpt, &result, points) {
                // Nothing half-written stays: the folder would only be
                // reported and ignored by the next run.
                let _ = ckpt.remove();
                warnings.push(format!(
                    "no checkpoint written ({e}); a build killed from here starts over"
                ));
            }
            (
                result.mesh,
                result.metadata,
                Some(result.report),
                points,
                None,
            )
        }
    };
    let mut metadata = metadata;
    if let Some(p) = &o.preset {
        let mut record = metadata.build_params(&o.output.path.display().to_string())?;
        let value = serde_json::to_value(p)
            .map_err(|e| Error::Invalid(format!("the preset record: {e}")))?;
        record.other.insert("preset".into(), value);
        metadata.set_build_params(&record)?;
    }
    let mut outcome = bake_and_write(
        &o.inputs,
        &mesh,
        metadata,
        report,
        points,
        &o.bake,
        &o.output,
        o.output.tiles.resolve(DEFAULT_TILE_ENCODING),
        start,
        progress,
    )?;
    warnings.append(&mut outcome.warnings);
    if let Err(e) = ckpt.remove() {
        warnings.push(format!("the checkpoint was not removed: {e}"));
    }
    outcome.warnings = warnings;
    outcome.resumed = resumed;
    Ok(outcome)
}

/// Writes the simplification as the checkpoint's stage file (float mesh:
/// exact; zstd level 1: the fastest), then the manifest that validates it.
fn save_simplified(
    ckpt: &Checkpoint,
    result: &simplify::SimplifyResult,
    bake_points: u64,
) -> Result<()> {
    ckpt.prepare()?;
    let options = WriteOptions {
        overwrite: true,
        zstd_level: Some(1),
    };
    result.write(&ckpt.simplified_path(), options, MeshCodec::Float)?;
    ckpt.record_simplified(bake_points)
}

/// The mesh and metadata of a checkpoint's simplified asset, as
/// [`simplify::simplify_scan`] returned them.
fn load_simplified(path: &Path) -> Result<(crate::simplify::Mesh, format::Metadata)> {
    let in_asset = |source| Error::Format {
        path: path.to_path_buf(),
        source,
    };
    let asset = format::open_file(path)?;
    let metadata = asset.metadata().map_err(in_asset)?;
    let m = asset.mesh().map_err(in_asset)?;
    let name = path.display().to_string();
    let cell = metadata
        .build_params(&name)?
        .simplify
        .map(|s| s.report.cell)
        .ok_or_else(|| Error::Invalid(format!("{name}: no params.simplify.report.cell")))?;
    Ok((
        crate::simplify::Mesh::from_asset(m, metadata.origin, cell),
        metadata,
    ))
}

/// Bakes the mesh of `o.asset` from `o.scans` into a new asset.
pub fn rebake(o: &RebakeOptions, progress: &dyn Progress) -> Result<BakeOutcome> {
    let start = Instant::now();
    let _session = inputs::Session::begin(std::iter::once(&o.asset).chain(o.scans.paths.iter()));
    AssetWriter::check_target(&o.output.path, o.output.force)?;
    let name = o.asset.display().to_string();
    let asset = format::open_file(&o.asset)?;
    if !asset.has_mesh() {
        return Err(Error::Invalid(format!(
            "{name}: the asset holds no mesh to bake"
        )));
    }
    // The reader's errors name the chunk; the path is added here.
    let in_asset = |source| Error::Format {
        path: o.asset.clone(),
        source,
    };
    let metadata = asset.metadata().map_err(in_asset)?;
    let m = asset.mesh().map_err(in_asset)?;
    let params = metadata.build_params(&name)?;
    let tiles = o.output.tiles.resolve(had_tiles(&asset, &params, &name)?);
    let record = params.simplify.map(|s| s.report);
    let cell = record.as_ref().map(|r| r.cell).ok_or_else(|| {
        Error::Invalid(format!(
            "{name}: its metadata has no params.simplify.report.cell (the clustering cell size), \
             which the bake's reach is measured in; was it written by `ivga simplify`?"
        ))
    })?;
    let points = match o.bake.params.resolution {
        TileResolution::Auto(_) => record
            .as_ref()
            .map(|r| r.clustering.points)
            .filter(|&n| n > 0)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "{name}: its metadata has no params.simplify.report.clustering.points, which \
                     the default texel size is derived from; give --tile-res or --texel-size"
                ))
            })?,
        _ => 0,
    };
    let mesh = crate::simplify::Mesh::from_asset(m, metadata.origin, cell);
    bake_and_write(
        &o.scans, &mesh, metadata, None, points, &o.bake, &o.output, tiles, start, progress,
    )
}

/// The tile encoding an asset had: the one its bake recorded, else that of
/// its first compact page, else [`DEFAULT_TILE_ENCODING`].
fn had_tiles<S: format::RangeSource>(
    asset: &format::Asset<S>,
    params: &params::BuildParams,
    name: &str,
) -> Result<TileEncoding> {
    if let Some(b) = &params.bake {
        return b.tile_encoding().ok_or_else(|| {
            Error::Invalid(format!(
                "{name}: its metadata's params.bake.tile_codec {:?} is not a codec this build knows; give --tile-codec",
                b.tile_codec
            ))
        });
    }
    for page in asset.tile_pages() {
        if let Ok(Some(h)) = asset.compact_tile_header(page) {
            return Ok(TileEncoding {
                codec: h.codec,
                mips: h.levels - 1,
            });
        }
    }
    Ok(DEFAULT_TILE_ENCODING)
}

/// The bake's warnings, for the text report and the JSON one alike.
pub fn bake_warnings(b: &BakeReport) -> Vec<String> {
    let s = &b.splat;
    let pct = |a: u64, b: u64| 100.0 * a as f64 / b.max(1) as f64;
    let mut w = Vec::new();
    // Real scans put more than 99% of their points within one cell of
    // their mesh (docs/bake.md): a tenth beyond it is a scan that does
    // not match the mesh, or a reach too short.
    let missed = s.too_far + s.facing_away;
    if missed * 10 > s.points {
        w.push(format!(
            "{:.1}% of the points were not splatted (too far from the mesh, or \
             facing away from it): is the mesh made from these scans, in the same units? \
             (--max-distance widens the reach)",
            pct(missed, s.points)
        ));
    }
    w
}

/// Bakes `mesh`, measures if asked, writes the asset.
#[allow(clippy::too_many_arguments)]
fn bake_and_write(
    inputs: &Inputs,
    mesh: &crate::simplify::Mesh,
    mut metadata: format::Metadata,
    simplify_report: Option<SimplifyReport>,
    points: u64,
    o: &BakeOptions,
    out: &Output,
    tiles: TileEncoding,
    start: Instant,
    progress: &dyn Progress,
) -> Result<BakeOutcome> {
    let mut bparams = o.params.clone();
    if let TileResolution::Auto(_) = bparams.resolution {
        bparams.resolution = TileResolution::Auto(points);
    }
    let baked = bake::bake(inputs, mesh, &bparams, progress)?;
    let asset_mesh = baked.asset_mesh();

    let (accuracy, measure_s) = if o.measure {
        let t = Instant::now();
        let r = measure(inputs, &bparams, &baked, &asset_mesh, progress)?;
        (Some(r), Some(t.elapsed().as_secs_f64()))
    } else {
        (None, None)
    };

    // `bounds` holds everything the asset holds (spec section 7.1): an
    // asset of an older ivga re-baked here gets bounds that hold its mesh.
    metadata
        .bounds
        .include(metadata.origin, &asset_mesh.positions);
    let mut record = metadata.build_params(&out.path.display().to_string())?;
    record.bake = Some(BakeParams {
        tiles: match bparams.resolution {
            TileResolution::Fixed(r) => TilesParam::Fixed { tile_res: r },
            TileResolution::TexelSize(t) => TilesParam::TexelSize { texel_size: t },
            TileResolution::Auto(points) => TilesParam::Auto {
                texel_size: params::AutoTag::Auto,
                points,
                resolved: baked.report.texel_size,
            },
        },
        memory_budget: bparams.memory_budget,
        max_distance_cells: bparams.max_distance_cells,
        locator_cell: baked.mesh.cell,
        max_distance: bparams.max_distance_cells * baked.mesh.cell,
        page_texels: bparams.page_texels,
        stitch: bparams.stitch,
        report: params::stage_report(&baked.report)?,
        accuracy: accuracy.as_ref().map(params::stage_report).transpose()?,
        tile_codec: Some(tiles.codec.name().to_string()),
        tile_mips: Some(MipsParam::from_levels_below_zero(tiles.mips)),
    });
    metadata.set_build_params(&record)?;

    let t = Instant::now();
    let mut w = AssetWriter::create(&out.path, out.options())?
        .with_mesh_codec(out.mesh.codec(baked.mesh.cell))
        .with_tile_encoding(tiles);
    w.write_metadata(&metadata)?;
    w.write_mesh(&asset_mesh)?;
    for p in &baked.pages {
        w.write_tile_page(p)?;
    }
    w.finish()?;
    let write_s = t.elapsed().as_secs_f64();
    Ok(BakeOutcome {
        simplify: simplify_report,
        warnings: bake_warnings(&baked.report),
        bake: baked.report,
        accuracy,
        measure_s,
        resumed: None,
        written: Written::measure(&out.path, write_s, start),
    })
}

/// The measuring pass over the inputs, against the baked asset.
fn measure(
    inputs: &Inputs,
    params: &bake::Params,
    baked: &Baked,
    mesh: &format::Mesh,
    progress: &dyn Progress,
) -> Result<AngleReport> {
    let locator = bake::locator_for(
        mesh,
        &baked.pages,
        baked.mesh.cell,
        params.max_distance_cells,
    )?;
    let mut meter = AccuracyMeter::new(mesh, baked.mesh.origin, &baked.pages, &locator);
    let sources = inputs.open()?;
    pass::stream(&sources, &params.pipeline, Pass::Measure, progress, |b| {
        if let Batch::Points(p) = b {
            meter.add(&p);
        }
        Ok(())
    })?;
    Ok(meter.finish())
}
