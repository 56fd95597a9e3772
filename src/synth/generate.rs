//! `ivga generate` as a library call: a procedural scan of any size written
//! as one PLY or XYZ file.
//!
//! Input: [`GenerateOptions`] (the shape's [`Options`], the point count,
//! the file's format and columns, the output path). Output: the file,
//! written atomically, and a [`Generated`] report. Chunks of samples are
//! generated and encoded on the rayon pool and streamed to the writer in
//! order ([`write_scan`]), so memory is at most
//! `(2 x window + 1) x chunk x (45 + record)` bytes whatever the point
//! count: `window` = 2 x threads chunks of `chunk_points` points, 45 bytes
//! per point of batch and `record` bytes of encoded output (36 for binary
//! with normals).

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::scan::write::{
    Counts, PlyEncoding, PlyLayout, PlyWriter, PositionType, ScanWriter, XyzLayout, XyzPrecision,
    XyzWriter,
};
use crate::scan::Origin;
use crate::synth::{write_scan, Generator, Options, ShapeKind, WritePlan};

/// The file's encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    PlyBinaryLe,
    PlyBinaryBe,
    PlyAscii,
    Xyz,
}

/// What [`generate`] writes.
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    pub options: Options,
    /// Samples `0..points` are written.
    pub points: u64,
    pub format: Format,
    pub normals: bool,
    pub colors: bool,
    /// PLY: positions as `float` instead of `double` (the shapes are
    /// centred on the origin, so nothing is lost beyond f32 rounding).
    pub float: bool,
    pub output: PathBuf,
    /// Replace the output if it exists.
    pub force: bool,
    /// Samples per parallel chunk.
    pub chunk_points: u64,
}

/// What [`generate`] wrote, and how fast.
#[derive(Debug, Clone, Serialize)]
pub struct Generated {
    pub output: PathBuf,
    pub points: u64,
    pub file_bytes: u64,
    pub seconds: f64,
    pub mb_per_s: f64,
    pub points_per_s: f64,
}

/// Writes the scan `o` describes; `progress(points, bytes)` hears the
/// samples and bytes written so far, after each chunk.
pub fn generate(o: &GenerateOptions, progress: &mut dyn FnMut(u64, u64)) -> Result<Generated> {
    let opts = o.options;
    let generator = Generator::new(opts)?;
    let shape = match opts.shape {
        ShapeKind::Statue => "statue",
        ShapeKind::BasRelief => "bas-relief",
    };
    let writer = match o.format {
        Format::Xyz => ScanWriter::Xyz(XyzWriter::create(
            &o.output,
            XyzLayout {
                normals: o.normals,
                colors: o.colors,
                precision: XyzPrecision::RoundTrip,
            },
            o.force,
        )?),
        f => {
            let encoding = match f {
                Format::PlyBinaryBe => PlyEncoding::BinaryBigEndian,
                Format::PlyAscii => PlyEncoding::Ascii,
                _ => PlyEncoding::BinaryLittleEndian,
            };
            // The command line that makes these bytes again.
            let layout = PlyLayout {
                normals: o.normals,
                colors: o.colors,
                comments: vec![format!(
                    "ivga generate --shape {shape} --points {} --seed {} --noise {:?} --tangential-noise {:?} \
                     --normal-noise {:?} --stripes {:?} --stripe-period {:?} --holes {}",
                    o.points,
                    opts.seed,
                    opts.noise.sigma_normal,
                    opts.noise.sigma_tangent,
                    opts.noise.normal_angle,
                    opts.sampling.stripes,
                    opts.sampling.stripe_period,
                    opts.sampling.holes
                )],
                ..PlyLayout::positions_only(encoding)
            };
            let layout = if o.float {
                PlyLayout {
                    position: PositionType::Float,
                    origin: Some(Origin::default()),
                    ..layout
                }
            } else {
                layout
            };
            let counts = Counts {
                vertices: Some(o.points),
                faces: None,
            };
            ScanWriter::Ply(PlyWriter::create(&o.output, layout, counts, o.force)?)
        }
    };
    let plan = WritePlan {
        points: o.points,
        normals: o.normals,
        colors: o.colors,
        chunk_points: o.chunk_points.max(1),
        window: 2 * rayon::current_num_threads().max(1),
    };
    let start = Instant::now();
    let stats = write_scan(&generator, &plan, writer, progress)
        .map_err(|e| Error::step(format!("generating {}", o.output.display()), e))?;
    let seconds = start.elapsed().as_secs_f64();
    let file_bytes = std::fs::metadata(&o.output)
        .map(|m| m.len())
        .unwrap_or(stats.data_bytes);
    Ok(Generated {
        output: o.output.clone(),
        points: stats.points,
        file_bytes,
        seconds,
        mb_per_s: file_bytes as f64 / 1e6 / seconds.max(1e-9),
        points_per_s: stats.points as f64 / seconds.max(1e-9),
    })
}
