//! The whole simplification of one scan, streamed: scan files -> the
//! low-resolution mesh, its quality report and the asset metadata.
//!
//! Input: [`Inputs`], one or more scan files (a point cloud may span several
//! files or a `.conf` set; a mesh is simplified on its own, because its face
//! indices refer to its own vertex rows). Each pass opens them afresh: a
//! mapping releases each page once (`MappedFile::release` ignores offsets
//! that go backwards), so a second pass over the same open source would
//! keep every page it reads resident. Output: a [`SimplifyResult`]: the
//! [`Mesh`], the [`format::Metadata`] that describes it, and a
//! [`SimplifyReport`] (counts, quality, timings of each phase).
//!
//! Phases, each timed: (0, only for [`Resolution::Triangles`] and
//! [`Resolution::Density`], which the point count it finds resolves) a streaming
//! pass that keeps every `k`-th point, `k` doubling whenever the sample
//! reaches `2 x` [`Params::sample_points`], so the sample is spread evenly
//! over the whole scan whatever its length; [`cluster::cell_for_triangles`]
//! turns it into a cell size. (1) Pass 1 through [`pipeline::run`] into a
//! [`ParallelClusterer`] (points) or a [`Clusterer`] (a mesh: vertices,
//! then faces). (2) The surface: [`triangulate::triangulate`] for points,
//! Lindstrom's surviving faces for a mesh. (3) The [`Bvh`]. (4) Pass 2:
//! the exact bounds of every point, and a uniform sample of them
//! ([`Params::quality_sample`], or every point) against the tree in a
//! [`QualityAccumulator`]. (5) The xxh3-64 hash of every source file, streamed
//! through its mapping with pages released behind the cursor.
//!
//! Memory: the pipeline's bound (`window x (chunk_bytes + batch bytes)`,
//! see [`pipeline`]) plus, in pass 1, `cells x` [`cluster::BYTES_PER_CELL`]
//! (+16 bytes per vertex and per surviving face for a mesh; for points, the
//! fixed [`cluster::pending_bytes`]`(window, span records, threads)` of
//! partitioned spans waiting for their cells, 123 MiB with the defaults
//! on 2 threads, in place of the pipeline's batches for a binary PLY); then the
//! triangulation's `~300` bytes per representative; then the mesh (`28`
//! bytes per vertex, `12` per triangle), the tree and the quality counters
//! (see [`crate::geom::bvh`] and [`crate::simplify::quality`]). The sample holds at most
//! `2 x sample_points x 24` bytes. Nothing grows with the number of points.
//!
//! Threads: the pipeline's producer and the rayon pool parse; the caller's
//! thread consumes, and fans each batch out to the pool in the parallel
//! clusterer and the quality pass; the triangulation runs on the pool.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::error::{Error, Location, Result};
use crate::format::{self, params, Bounds, Metadata, SourceFile, TileAddress};
use crate::geom::bvh::Bvh;
use crate::pipeline::pass::{each_source, stream, Inputs, Pass};
use crate::pipeline::{self, mmap::MappedFile, Progress};
use crate::scan::{Batch, PointBatch, ScanSource};
use crate::simplify::cluster::{
    self, ClusterStats, Clusterer, Clustering, InputKind, ParallelClusterer,
};
use crate::simplify::quality::{QualityAccumulator, QualityReport, QualitySample};
use crate::simplify::triangulate::{self, TriangulationStats};
use crate::simplify::{quadric, Mesh};

/// How fine the mesh is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resolution {
    /// Cells of this size, in world units.
    Cell(f64),
    /// About this many triangles (the cell size is estimated from a sample).
    Triangles(u64),
    /// About one triangle per so many points of the scan, counted by the
    /// sampling pass: then as [`Resolution::Triangles`].
    Density(Density),
}

/// A triangle count relative to the scan's point count (the presets',
/// [`crate::pipeline::preset`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Density {
    pub points_per_triangle: f64,
    pub min_triangles: u64,
    pub max_triangles: u64,
}

impl Density {
    /// The triangle count for a scan of `points` points.
    pub fn triangles(&self, points: u64) -> u64 {
        let n = (points as f64 / self.points_per_triangle.max(1e-9)).round() as u64;
        // At most one triangle a point: a scan smaller than the floor
        // gets a mesh as fine as it supports, not a refusal.
        n.clamp(
            self.min_triangles,
            self.max_triangles.max(self.min_triangles),
        )
        .min(points.max(1))
    }
}

/// Every parameter of a build; all of them are recorded in the metadata.
#[derive(Debug, Clone)]
pub struct Params {
    pub resolution: Resolution,
    pub pipeline: pipeline::Config,
    pub triangulation: triangulate::Params,
    /// Tasks of the parallel clusterer (point inputs).
    pub threads: usize,
    /// Refuse to grow past this many cells (memory:
    /// `max_cells x BYTES_PER_CELL` bytes).
    pub max_cells: u64,
    /// Target size of the sample drawn for [`Resolution::Triangles`].
    pub sample_points: usize,
    /// Which points pass 2 measures (see [`crate::simplify::quality`]).
    pub quality_sample: QualitySample,
    /// The length unit of the scan's coordinates, for the metadata.
    pub units: String,
}

impl Params {
    pub fn new(resolution: Resolution) -> Self {
        Params {
            resolution,
            pipeline: pipeline::Config::default(),
            triangulation: triangulate::Params::default(),
            threads: rayon::current_num_threads().max(1),
            // 3.6 GiB of cell table at 192 bytes per cell (2.8 GiB
            // without colours).
            max_cells: 20_000_000,
            sample_points: 1 << 20,
            quality_sample: QualitySample::DEFAULT,
            units: "m".into(),
        }
    }
}

/// Seconds spent in each phase, and pass throughputs.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timings {
    /// The sampling pass (triangle-count targets only).
    pub sample_s: Option<f64>,
    pub pass1_s: f64,
    pub pass1_mpoints_per_s: f64,
    /// Triangulation (point inputs) or face collection (meshes).
    pub triangulation_s: f64,
    pub tree_s: f64,
    pub pass2_s: f64,
    pub pass2_mpoints_per_s: f64,
    pub hash_s: f64,
}

/// Everything a build measured.
#[derive(Debug, Clone, Serialize)]
pub struct SimplifyReport {
    /// `"points"` or `"mesh"`.
    pub input: &'static str,
    pub cell: f64,
    pub target_triangles: Option<u64>,
    /// Points in the sample, and the stride it was drawn at.
    pub sample: Option<(u64, u64)>,
    pub cells: u64,
    pub bytes_per_cell: usize,
    pub clustering: ClusterStats,
    /// Where the first point row the readers dropped is (`FILE: line L` or
    /// `FILE: byte B`; see `clustering.rejects`).
    pub first_reject: Option<String>,
    pub triangulation: Option<TriangulationStats>,
    pub tree_nodes: u64,
    pub quality: QualityReport,
    pub timings: Timings,
}

/// The output of [`simplify_scan`].
#[derive(Debug, Clone)]
pub struct SimplifyResult {
    pub mesh: Mesh,
    pub metadata: Metadata,
    pub report: SimplifyReport,
}

impl SimplifyResult {
    /// The mesh as the container stores it: no tiles yet (the bake stage
    /// assigns them; `TileAddress::NONE` is the spec's "no tile").
    pub fn asset_mesh(&self) -> format::Mesh {
        self.mesh
            .to_asset(vec![TileAddress::NONE; self.mesh.triangles.len()])
    }

    /// Writes the asset (metadata, then mesh) to `path`.
    pub fn write(
        &self,
        path: &Path,
        options: format::WriteOptions,
        mesh: format::MeshCodec,
    ) -> Result<()> {
        let mut w = format::AssetWriter::create(path, options)?.with_mesh_codec(mesh);
        w.write_metadata(&self.metadata)?;
        w.write_mesh(&self.asset_mesh())?;
        w.finish()?;
        Ok(())
    }
}

/// Simplifies `sources` (see the module documentation).
pub fn simplify_scan(
    inputs: &Inputs,
    params: &Params,
    progress: &dyn Progress,
) -> Result<SimplifyResult> {
    let sources = &inputs.open()?;
    let kind = input_kind(sources)?;
    let mut timings = Timings::default();

    let (cell, origin, sample, target) = match params.resolution {
        Resolution::Cell(h) => (h, None, None, None),
        Resolution::Triangles(n) => sampled_cell(sources, params, progress, &mut timings, |_| n)?,
        Resolution::Density(d) => sampled_cell(sources, params, progress, &mut timings, |seen| {
            d.triangles(seen)
        })?,
    };

    let t = Instant::now();
    let (clustering, first_reject) =
        cluster_pass(&inputs.open()?, params, kind, cell, origin, progress)?;
    // Pass 1's records are freed; the later phases need less than they held.
    pipeline::memory::release_free_heap();
    timings.pass1_s = t.elapsed().as_secs_f64();
    timings.pass1_mpoints_per_s = mpts(clustering.stats.points, timings.pass1_s);
    if clustering.stats.points == 0 {
        return Err(Error::Invalid(format!(
            "{}: no points to simplify",
            source_names(sources)
        )));
    }

    let points = clustering.stats.points;
    if let Some(n) = target {
        if n > TRIANGLES_PER_POINT * points {
            return Err(too_many_triangles(sources, n, points, true, None));
        }
    }
    let t = Instant::now();
    let (mesh, triangulation) = match kind {
        InputKind::Mesh => (Mesh::from_mesh_clustering(&clustering), None),
        InputKind::Points => match triangulate::triangulate(&clustering, &params.triangulation) {
            Ok((m, s)) => (m, Some(s)),
            Err(Error::Invalid(m)) => {
                let cells = clustering.stats.cells;
                let what = format!("{cells} representatives, which span no surface");
                return Err(match (target, params.resolution) {
                    // A handful of cells makes no surface however good
                    // the scan: the request is what is too small.
                    (Some(n), _) if n < FEW_TRIANGLES => too_few_triangles(sources, n, cell, &what),
                    (None, Resolution::Cell(h)) if cells < FEW_CELLS => Error::Invalid(format!(
                        "{}: --cell {} is too coarse for this scan: its {points} points fall \
                         into {what}; give a smaller --cell, or --triangles N",
                        source_names(sources),
                        crate::error::short_number(h),
                    )),
                    _ => naming(sources, Error::Invalid(m)),
                });
            }
            Err(e) => return Err(naming(sources, e)),
        },
    };
    timings.triangulation_s = t.elapsed().as_secs_f64();
    if mesh.triangles.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: {} points in {} cells of size {cell} make no triangle: they span no \
             surface at this cell size (all points on a line, or at one point?){}",
            source_names(sources),
            clustering.stats.points,
            clustering.stats.cells,
            if kind == InputKind::Mesh {
                "; a smaller --cell keeps more faces"
            } else {
                ""
            }
        )));
    }
    if let Some(n) = target {
        // The estimate of the cell size is good to a factor of about 2
        // (tests/simplify_cli.rs); a mesh four times short of the request
        // is not what was asked for. Beyond the points' spacing the cells
        // hold one point each and the triangulation falls apart (10M
        // triangles asked of 200k points gave 17k, 10^9 gave 2).
        let got = mesh.triangles.len() as u64;
        if got.saturating_mul(4) < n {
            return Err(if n < FEW_TRIANGLES {
                too_few_triangles(sources, n, cell, &format!("only {got} triangles"))
            } else {
                too_many_triangles(sources, n, points, true, Some((got, cell)))
            });
        }
    }
    let cells = clustering.stats.cells;
    let cstats = clustering.stats;
    drop(clustering);

    let t = Instant::now();
    let tree = Bvh::build(&mesh.positions, &mesh.triangles)?;
    timings.tree_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let (quality, bounds) = quality_pass(&inputs.open()?, params, &mesh, &tree, points, progress)?;
    // Pass 2's batches were freed in the pool threads' heaps, which the
    // writer (on this thread) cannot reuse.
    pipeline::memory::release_free_heap();
    timings.pass2_s = t.elapsed().as_secs_f64();
    // Points streamed, measured or not: the pass reads them all.
    timings.pass2_mpoints_per_s = mpts(quality.sample.points_total, timings.pass2_s);

    let t = Instant::now();
    let files = hash_sources(sources)?;
    timings.hash_s = t.elapsed().as_secs_f64();

    let report = SimplifyReport {
        input: match kind {
            InputKind::Points => "points",
            InputKind::Mesh => "mesh",
        },
        cell,
        target_triangles: target,
        sample,
        cells,
        bytes_per_cell: cluster::BYTES_PER_CELL,
        clustering: cstats,
        first_reject,
        triangulation,
        tree_nodes: tree.nodes() as u64,
        quality,
        timings,
    };
    // The scan's bounds, grown to hold the mesh (spec section 7.1).
    let mut bounds = bounds;
    bounds.include(mesh.origin, &mesh.positions);
    let mut metadata = Metadata {
        tool_version: format!("ivga {}", env!("CARGO_PKG_VERSION")),
        units: params.units.clone(),
        origin: mesh.origin,
        bounds,
        sources: files,
        params: serde_json::Value::Null,
    };
    metadata.set_build_params(&params::BuildParams {
        simplify: Some(build_params(params, &report)?),
        ..params::BuildParams::default()
    })?;
    Ok(SimplifyResult {
        mesh,
        metadata,
        report,
    })
}

/// Every build parameter and the report, as the metadata records them.
fn build_params(p: &Params, report: &SimplifyReport) -> Result<params::SimplifyParams> {
    let t = &p.triangulation;
    // A density is recorded as the triangle count it resolved to:
    // `--triangles N` with that count gives the same cell size.
    let resolution = match (p.resolution, report.target_triangles) {
        (Resolution::Cell(h), _) => params::ResolutionParam::Cell { cell: h },
        (_, Some(n)) => params::ResolutionParam::Triangles { triangles: n },
        (_, None) => params::ResolutionParam::Cell { cell: report.cell },
    };
    let mut report = params::stage_report(report)?;
    let mut take = |key: &str| report.remove(key).unwrap_or(serde_json::Value::Null);
    let (cell, clustering) = (take("cell"), take("clustering"));
    let invalid = |e: serde_json::Error| Error::Invalid(format!("the build report: {e}"));
    Ok(params::SimplifyParams {
        resolution,
        chunk_bytes: p.pipeline.chunk_bytes,
        max_cells: p.max_cells,
        sample_points: p.sample_points,
        pseudo_inverse_eps: params::PseudoInverseEps {
            points: quadric::PSEUDO_INVERSE_EPS,
            mesh: quadric::MESH_PSEUDO_INVERSE_EPS,
        },
        triangulation: params::TriangulationParams {
            radius_cells: t.radius_cells,
            max_edge_cells: t.max_edge_cells,
            cone_deg: t.cone_deg,
            weld_cells: t.weld_cells,
        },
        quality_sample: Some(match p.quality_sample {
            QualitySample::All => params::QualitySampleParam::All(params::AllTag::All),
            QualitySample::Points(n) => params::QualitySampleParam::Points(n),
        }),
        report: params::SimplifyRecord {
            cell: serde_json::from_value(cell).map_err(invalid)?,
            clustering: serde_json::from_value(clustering).map_err(invalid)?,
            rest: report,
        },
    })
}

fn mpts(points: u64, seconds: f64) -> f64 {
    points as f64 / 1e6 / seconds.max(1e-9)
}

/// Puts the inputs' names in front of a message that has no path.
/// The most triangles a scan of `P` points supports: a closed surface
/// triangulated with every point as a vertex has `2 P` triangles (Euler).
pub const TRIANGLES_PER_POINT: u64 = 2;

/// Below this many triangles a request names too few cells for any
/// surface (a closed one of 1, 4 or 10 triangles leaves some 8 to 16
/// clustering cells, which triangulate into nothing).
const FEW_TRIANGLES: u64 = 100;

/// Fewer clustering cells than this that triangulate into nothing mean a
/// cell too coarse for the scan, not a scan without a surface.
const FEW_CELLS: u64 = 32;

/// `--triangles n` beyond what `points` support (`exact`: counted, not
/// estimated from the sample).
fn too_many_triangles(
    sources: &[Box<dyn ScanSource>],
    n: u64,
    points: u64,
    exact: bool,
    got: Option<(u64, f64)>,
) -> Error {
    let most = TRIANGLES_PER_POINT * points;
    Error::Invalid(format!(
        "{}: --triangles {n} asks for more than these {}{points} points support (at most about \
         {most}, {TRIANGLES_PER_POINT} per point){}; ask for fewer (a quarter of that, \
         --triangles {}, keeps cells coarser than the points' spacing), or give --cell",
        source_names(sources),
        if exact { "" } else { "some " },
        match got {
            Some((got, cell)) => format!(
                ": cells of {} hold about one point each and the mesh came out with only {got} \
                 triangles",
                crate::error::short_number(cell)
            ),
            None => String::new(),
        },
        (most / 4).max(1),
    ))
}

/// `--triangles n` too small for any surface: `what` is what came of it.
fn too_few_triangles(sources: &[Box<dyn ScanSource>], n: u64, cell: f64, what: &str) -> Error {
    Error::Invalid(format!(
        "{}: --triangles {n} is too few to make a surface: cells of {} give {what}; ask \
         for at least {FEW_TRIANGLES} triangles, or give --cell",
        source_names(sources),
        crate::error::short_number(cell),
    ))
}

fn naming(sources: &[Box<dyn ScanSource>], e: Error) -> Error {
    match e {
        Error::Invalid(m) => Error::Invalid(format!("{}: {m}", source_names(sources))),
        e => e,
    }
}

fn source_names(sources: &[Box<dyn ScanSource>]) -> String {
    sources
        .iter()
        .map(|s| s.info().path.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A single file with faces is a mesh; anything else is a point cloud (a
/// `.conf` set's faces index each member's rows and are not joined).
fn input_kind(sources: &[Box<dyn ScanSource>]) -> Result<InputKind> {
    let is_mesh = |s: &dyn ScanSource| {
        let i = s.info();
        i.members.is_empty() && i.declared_faces.unwrap_or(0) > 0
    };
    match sources {
        [] => Err(Error::Invalid("no input to simplify".into())),
        [s] if is_mesh(s.as_ref()) => Ok(InputKind::Mesh),
        _ => match sources.iter().find(|s| is_mesh(s.as_ref())) {
            Some(s) => Err(Error::Unsupported {
                path: s.info().path.clone(),
                at: Location::File,
                what: "a mesh together with other inputs (its face indices refer to its own \
                       vertex rows); simplify it on its own"
                    .into(),
            }),
            None => Ok(InputKind::Points),
        },
    }
}

/// Phase 0: the cell size for `triangles(points the scan holds)`
/// triangles, from an even sample; with the grid origin at the sample's
/// centre, the sample's size and stride, and the triangle count.
type Sampled = (f64, Option<[f64; 3]>, Option<(u64, u64)>, Option<u64>);

fn sampled_cell(
    sources: &[Box<dyn ScanSource>],
    params: &Params,
    progress: &dyn Progress,
    timings: &mut Timings,
    triangles: impl Fn(u64) -> u64,
) -> Result<Sampled> {
    let t = Instant::now();
    let (pts, stride, seen) = draw_sample(sources, params, progress)?;
    let n = triangles(seen);
    let h = cluster::cell_for_triangles(&pts, n).map_err(|e| naming(sources, e))?;
    // Fail before the passes when the request is plainly beyond
    // the scan (the sample holds every `stride`-th point).
    let estimate = pts.len() as u64 * stride;
    if n > TRIANGLES_PER_POINT * estimate {
        return Err(too_many_triangles(sources, n, estimate, stride == 1, None));
    }
    timings.sample_s = Some(t.elapsed().as_secs_f64());
    Ok((
        h,
        sample_centre(&pts),
        Some((pts.len() as u64, stride)),
        Some(n),
    ))
}

/// Every `stride`-th point of the scan, the stride starting at
/// `declared / sample_points` and doubling (every other kept point
/// dropped) whenever the sample reaches twice its target, so that the
/// sample stays evenly spread however many points the scan really holds;
/// and the number of points it holds.
fn draw_sample(
    sources: &[Box<dyn ScanSource>],
    params: &Params,
    progress: &dyn Progress,
) -> Result<(Vec<[f64; 3]>, u64, u64)> {
    let target = params.sample_points.max(1024) as u64;
    let declared: u64 = sources
        .iter()
        .map(|s| {
            let i = s.info();
            if i.members.is_empty() {
                i.declared_points.unwrap_or(0)
            } else {
                i.members.iter().filter_map(|m| m.declared_points).sum()
            }
        })
        .sum();
    let mut stride = (declared / target).max(1);
    let mut sample: Vec<[f64; 3]> = Vec::new();
    let mut seen = 0u64;
    stream(sources, &params.pipeline, Pass::Sample, progress, |b| {
        let Batch::Points(p) = b else { return Ok(()) };
        for &q in &p.positions {
            if seen.is_multiple_of(stride) {
                sample.push(q);
                if sample.len() as u64 >= 2 * target {
                    // Kept points are the multiples of `stride`; keeping
                    // every other one leaves the multiples of `2 stride`.
                    let mut i = 0;
                    sample.retain(|_| {
                        i += 1;
                        i % 2 == 1
                    });
                    stride *= 2;
                }
            }
            seen += 1;
        }
        Ok(())
    })?;
    Ok((sample, stride, seen))
}

/// The centre of the sample's bounding box (the grid origin: positions
/// relative to it lose the least precision; see [`crate::scan::Origin`]).
fn sample_centre(pts: &[[f64; 3]]) -> Option<[f64; 3]> {
    let b = bounds_of(pts)?;
    Some(crate::scan::Origin::centre_of(b.min, b.max).0)
}

fn bounds_of(pts: &[[f64; 3]]) -> Option<Bounds> {
    let first = *pts.first()?;
    let mut b = Bounds {
        min: first,
        max: first,
    };
    for p in pts {
        for ((lo, hi), x) in b.min.iter_mut().zip(&mut b.max).zip(p) {
            *lo = lo.min(*x);
            *hi = hi.max(*x);
        }
    }
    Some(b)
}

fn cluster_pass(
    sources: &[Box<dyn ScanSource>],
    params: &Params,
    kind: InputKind,
    cell: f64,
    origin: Option<[f64; 3]>,
    progress: &dyn Progress,
) -> Result<(Clustering, Option<String>)> {
    match kind {
        InputKind::Mesh => {
            let mut c = Clusterer::new(kind, cell, origin)?.with_max_cells(params.max_cells);
            stream(
                sources,
                &params.pipeline,
                Pass::Cluster,
                progress,
                |b| match b {
                    Batch::Points(p) => c.add_points(&p),
                    Batch::Faces(f) => c.add_faces(&f),
                },
            )?;
            // A mesh's rows are refused when any is dropped (see
            // `Clusterer::add_points`).
            Ok((c.finish()?, None))
        }
        InputKind::Points => {
            let mut c = ParallelClusterer::new(cell, origin, params.threads)?
                .with_max_cells(params.max_cells);
            each_source(
                sources.iter().map(|s| s.as_ref()),
                Pass::Cluster,
                progress,
                |s, p| c.stream(s, &params.pipeline, p),
            )?;
            let first_reject = c.first_reject().map(str::to_owned);
            Ok((c.finish()?, first_reject))
        }
    }
}

/// Pass 2: the quality report and the exact bounds of the points.
fn quality_pass(
    sources: &[Box<dyn ScanSource>],
    params: &Params,
    mesh: &Mesh,
    tree: &Bvh,
    points: u64,
    progress: &dyn Progress,
) -> Result<(QualityReport, Bounds)> {
    // Pass 1 counted the points this pass will stream (the same readers
    // drop the same rows), so the sampling rate is known before it starts.
    let mut q = QualityAccumulator::new(mesh, tree).sampled(params.quality_sample, points);
    let mut bounds: Option<Bounds> = None;
    stream(sources, &params.pipeline, Pass::Quality, progress, |b| {
        if let Batch::Points(p) = b {
            q.add(&p);
            merge_bounds(&mut bounds, &p);
        }
        Ok(())
    })?;
    let report = q.finish();
    let bounds = bounds.ok_or_else(|| Error::Invalid("the scan holds no points".into()))?;
    Ok((report, bounds))
}

fn merge_bounds(acc: &mut Option<Bounds>, p: &PointBatch) {
    let Some(b) = bounds_of(&p.positions) else {
        return;
    };
    match acc {
        None => *acc = Some(b),
        Some(a) => {
            for i in 0..3 {
                a.min[i] = a.min[i].min(b.min[i]);
                a.max[i] = a.max[i].max(b.max[i]);
            }
        }
    }
}

/// Sizes and xxh3-64 hashes of every file the sources read (a `.conf` set:
/// the `.conf` and each member).
fn hash_sources(sources: &[Box<dyn ScanSource>]) -> Result<Vec<SourceFile>> {
    let mut out = Vec::new();
    for s in sources {
        let info = s.info();
        out.push(hash_file(&info.path)?);
        for m in &info.members {
            out.push(hash_file(&m.path)?);
        }
    }
    Ok(out)
}

/// Hashes `path` through its mapping, 16 MiB at a time, releasing the pages
/// behind (memory: 16 MiB of mapped pages, whatever the file's size).
pub fn hash_file(path: &Path) -> Result<SourceFile> {
    const STEP: usize = 16 << 20;
    let map = MappedFile::open(path)?;
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    let bytes = map.bytes();
    let mut at = 0;
    for piece in bytes.chunks(STEP) {
        h.update(piece);
        at += piece.len();
        map.release(at as u64);
    }
    // A hash of zeros read past a truncation is no file's hash.
    map.check_intact()?;
    Ok(SourceFile {
        path: path.display().to_string(),
        bytes: map.len(),
        hash: format!("xxh3-64:{:016x}", h.digest()),
    })
}
