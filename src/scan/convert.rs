//! Conversion of any readable scans into one binary little-endian PLY.
//!
//! Input: one or more opened [`ScanSource`]s (PLY, XYZ/PTS/TXT, `.conf`
//! sets), read through [`crate::pipeline::run`]. Output: one PLY at the
//! output path, written by [`PlyWriter`] (atomic: nothing appears at the
//! path unless the whole conversion succeeds) with `double x y z` (or
//! `float x y z` relative to the bounding-box centre, recorded in a
//! `comment ivga origin X Y Z` line), `float nx ny nz` if any input has
//! normals, `uchar red green blue alpha` if any input has colours, and
//! always `uchar normal_source`. Faces of every input are kept, their
//! indices moved past the vertices of the inputs before it.
//!
//! The vertex and face counts are not known until the end (readers drop
//! damaged rows), so the writer patches a fixed-width count field at finish
//! and spools faces to a temporary file (see [`crate::scan::write`]).
//! Positions as `float` need the bounding box before the first vertex is
//! written: that costs a first full streaming pass over the inputs.
//!
//! Face indices refer to the input's rows, and dropped rows shift the rows
//! after them. The converter keeps one `Segment` per vertex batch (about
//! `file_bytes / chunk_bytes` of them, a few hundred bytes per GiB) and maps
//! each index through it; a face that uses a row of a batch where rows were
//! dropped cannot be mapped exactly (batches count drops but do not say
//! which rows) and is dropped and counted.
//!
//! Memory bound: the pipeline's (see [`crate::pipeline`]) plus the writers'
//! buffers (2 MiB) plus 32 bytes per vertex batch; nothing grows with the
//! number of points. Threads: the pipeline's; writing runs on the calling
//! thread.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Location, Result};
use crate::pipeline::{self, Config, NoProgress, Progress};
use crate::scan::write::{Counts, PlyEncoding, PlyLayout, PlyWriter, PositionType};
use crate::scan::{Batch, OpenOptions, Origin, Rejects, ScanSource};

/// How to convert.
#[derive(Debug, Clone, Default)]
pub struct ConvertOptions {
    /// Write `float` positions relative to the bounding-box centre (one
    /// extra streaming pass) instead of absolute `double`s.
    pub f32_positions: bool,
    /// Replace an existing output.
    pub overwrite: bool,
    pub open: OpenOptions,
    pub pipeline: Config,
}

/// What a conversion wrote.
#[derive(Debug, Clone, Serialize)]
pub struct ConvertReport {
    pub output: PathBuf,
    pub inputs: Vec<PathBuf>,
    pub points: u64,
    pub triangles: u64,
    /// Faces dropped because a vertex they use could not be mapped (see the
    /// module docs).
    pub dropped_faces: u64,
    /// Rows the readers rejected, summed over the inputs.
    pub rejects: Rejects,
    pub normals: bool,
    pub colors: bool,
    /// The origin of `float` positions.
    pub origin: Option<[f64; 3]>,
    pub output_bytes: u64,
}

/// Progress sinks, one per input, for each pass (missing ones are silent).
#[derive(Default)]
pub struct ConvertProgress<'a> {
    /// The bounding-box pass (only with `f32_positions`).
    pub bbox: Vec<&'a dyn Progress>,
    pub write: Vec<&'a dyn Progress>,
}

/// Opens `inputs` and converts them into `output`.
pub fn convert(
    inputs: &[PathBuf],
    output: &Path,
    opts: &ConvertOptions,
    progress: &ConvertProgress<'_>,
) -> Result<ConvertReport> {
    let sources = inputs
        .iter()
        .map(|p| crate::scan::open(p, &opts.open))
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&dyn ScanSource> = sources.iter().map(|s| s.as_ref()).collect();
    convert_sources(&refs, output, opts, progress)
}

/// A run of consecutive rows of one vertex batch.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// First source row of the batch, and one past its last (kept or
    /// dropped) row.
    rows: (u64, u64),
    /// Output index (relative to the source's first output vertex) of the
    /// batch's first kept row.
    out_start: u64,
    /// No row of the batch was dropped: rows map one to one.
    exact: bool,
}

/// Maps a source row to its output index (relative to the source's base).
fn map_row(segments: &[Segment], row: u64) -> Option<u64> {
    let i = segments.partition_point(|s| s.rows.1 <= row);
    let s = segments.get(i)?;
    (s.exact && row >= s.rows.0).then(|| s.out_start + (row - s.rows.0))
}

/// Converts already opened sources (see [`convert`]).
pub fn convert_sources(
    sources: &[&dyn ScanSource],
    output: &Path,
    opts: &ConvertOptions,
    progress: &ConvertProgress<'_>,
) -> Result<ConvertReport> {
    if sources.is_empty() {
        return Err(Error::Invalid("convert needs at least one input".into()));
    }
    let normals = sources.iter().any(|s| s.info().has_normals);
    let colors = sources.iter().any(|s| s.info().has_colors);
    let faces = sources
        .iter()
        .any(|s| s.info().declared_faces.is_some_and(|n| n > 0));
    let silent = NoProgress;

    let origin = if opts.f32_positions {
        let mut min = [f64::INFINITY; 3];
        let mut max = [f64::NEG_INFINITY; 3];
        for (k, src) in sources.iter().enumerate() {
            let p = progress.bbox.get(k).copied().unwrap_or(&silent);
            pipeline::run(*src, &opts.pipeline, p, |_, batch| {
                if let Batch::Points(b) = batch {
                    for q in &b.positions {
                        for a in 0..3 {
                            min[a] = min[a].min(q[a]);
                            max[a] = max[a].max(q[a]);
                        }
                    }
                }
                Ok(())
            })?;
        }
        // No points at all: any origin will do.
        Some(if min[0] <= max[0] {
            Origin::centre_of(min, max)
        } else {
            Origin::default()
        })
    } else {
        None
    };

    let mut comments = vec![format!("converted by ivga {}", env!("CARGO_PKG_VERSION"))];
    for s in sources {
        comments.push(format!("ivga input {}", s.info().path.display()));
    }
    let layout = PlyLayout {
        encoding: PlyEncoding::BinaryLittleEndian,
        position: if origin.is_some() {
            PositionType::Float
        } else {
            PositionType::Double
        },
        origin,
        normals,
        colors,
        normal_source: true,
        faces,
        comments,
    };
    let mut writer = PlyWriter::create(output, layout, Counts::default(), opts.overwrite)?;

    let mut rejects = Rejects::default();
    let mut dropped_faces = 0u64;
    let mut mapped = Vec::new();
    for (k, src) in sources.iter().enumerate() {
        let base = writer.vertices_written();
        let mut segments: Vec<Segment> = Vec::new();
        let mut dropped_rows = 0u64;
        let info = src.info();
        let p = progress.write.get(k).copied().unwrap_or(&silent);
        pipeline::run(*src, &opts.pipeline, p, |span, batch| match batch {
            Batch::Points(b) => {
                let dropped = b.rejects.rows_dropped();
                rejects.add(&b.rejects);
                dropped_rows += dropped;
                segments.push(Segment {
                    rows: (b.first_row, b.first_row + b.len() as u64 + dropped),
                    out_start: writer.vertices_written() - base,
                    exact: dropped == 0,
                });
                writer.write_points(&b)
            }
            Batch::Faces(f) => {
                let covered = segments.last().map_or(0, |s| s.rows.1);
                if info.declared_points.is_some_and(|n| covered < n) {
                    return Err(Error::Unsupported {
                        path: info.path.clone(),
                        at: Location::Byte(span.bytes.start),
                        what: format!(
                            "faces before the end of the vertex element (row {covered} of {})",
                            info.declared_points.unwrap_or(0)
                        ),
                    });
                }
                mapped.clear();
                if dropped_rows == 0 {
                    mapped.extend_from_slice(&f.triangles);
                } else {
                    for t in &f.triangles {
                        let m = [
                            map_row(&segments, t[0] as u64),
                            map_row(&segments, t[1] as u64),
                            map_row(&segments, t[2] as u64),
                        ];
                        match m {
                            // Output indices of one source never exceed its
                            // row indices, which are u32.
                            [Some(a), Some(b), Some(c)] => {
                                mapped.push([a as u32, b as u32, c as u32])
                            }
                            _ => dropped_faces += 1,
                        }
                    }
                }
                writer.write_faces(&mapped, base)
            }
        })?;
    }
    let (points, triangles) = writer.finish()?;
    let output_bytes = std::fs::metadata(output)
        .map_err(|e| Error::io(output, e))?
        .len();
    Ok(ConvertReport {
        output: output.to_path_buf(),
        inputs: sources.iter().map(|s| s.info().path.clone()).collect(),
        points,
        triangles,
        dropped_faces,
        rejects,
        normals,
        colors,
        origin: origin.map(|o| o.0),
        output_bytes,
    })
}
