//! Scan writers: point (and face) batches -> PLY or XYZ files, streaming and
//! atomic.
//!
//! Input: [`PointBatch`]es (and, for PLY, triangle lists) in file order.
//! Output: one file at a final path, which appears only when [`PlyWriter::finish`]
//! or [`XyzWriter::finish`] succeeds: bytes go through
//! [`crate::pipeline::output::OutputFile`], the one atomic
//! writer of the crate (a unique temporary file beside the output, flushed,
//! `fsync`ed and published without replacing a file created meanwhile
//! unless overwriting was asked for; removed on error, panic, SIGINT,
//! SIGTERM and SIGHUP, and swept by a later run after SIGKILL). Never a
//! partial file at the final path. `ply` writes PLY (its header's count
//! fields, the face spool), `xyz` writes XYZ text; this file holds what
//! they share and [`ScanWriter`], either of them chosen at run time.
//!
//! Memory bound: one `BufWriter` of [`BUF_BYTES`] per open file (two with a
//! face spool) plus the encoding buffer of one batch,
//! `batch_points x record_bytes` bytes (at most 45 bytes per binary record,
//! about 130 per ASCII line). Nothing grows with the number of points.
//!
//! Threads: a writer is used from one thread. Encoding a batch into bytes is
//! a pure function ([`PlyEncoder`], [`XyzEncoder`]), so callers may encode
//! batches on many threads and hand the bytes to the writer in order
//! ([`PlyWriter::write_encoded`]).

mod ply;
#[cfg(test)]
mod tests;
mod xyz;

pub use ply::{Counts, PlyEncoder, PlyEncoding, PlyLayout, PlyWriter, PositionType, COUNT_WIDTH};
pub use xyz::{XyzEncoder, XyzLayout, XyzPrecision, XyzWriter};

use crate::error::Result;
use crate::scan::{NormalSource, PointBatch};

/// Size of each file's write buffer.
pub const BUF_BYTES: usize = 1 << 20;

/// The colour written for points of a batch without colours, when the file
/// has a colour property (e.g. one of several converted inputs had colours):
/// opaque white, the neutral albedo for rendering.
pub const DEFAULT_COLOR: [u8; 4] = [255, 255, 255, 255];

/// One row of a batch, with defaults filled in.
struct Record {
    p: [f64; 3],
    n: [f32; 3],
    c: [u8; 4],
    s: u8,
}

impl Record {
    #[inline]
    fn of(b: &PointBatch, i: usize) -> Record {
        Record {
            p: b.positions.get(i).copied().unwrap_or_default(),
            n: b.normals.get(i).copied().unwrap_or_default(),
            c: b.colors.get(i).copied().unwrap_or(DEFAULT_COLOR),
            s: b.normal_source
                .get(i)
                .map_or(NormalSource::None as u8, |s| *s as u8),
        }
    }
}

/// Either writer, for code that streams to a format chosen at run time.
pub enum ScanWriter {
    Ply(PlyWriter),
    Xyz(XyzWriter),
}

/// Either encoder (see [`ScanWriter::encoder`]).
#[derive(Debug, Clone)]
pub enum Encoder {
    Ply(PlyEncoder),
    Xyz(XyzEncoder),
}

impl Encoder {
    pub fn encode(&self, batch: &PointBatch, out: &mut Vec<u8>) {
        match self {
            Encoder::Ply(e) => e.encode(batch, out),
            Encoder::Xyz(e) => e.encode(batch, out),
        }
    }
}

impl ScanWriter {
    pub fn encoder(&self) -> Encoder {
        match self {
            ScanWriter::Ply(w) => Encoder::Ply(w.encoder().clone()),
            ScanWriter::Xyz(w) => Encoder::Xyz(w.encoder().clone()),
        }
    }
    pub fn write_encoded(&mut self, bytes: &[u8], points: u64) -> Result<()> {
        match self {
            ScanWriter::Ply(w) => w.write_encoded(bytes, points),
            ScanWriter::Xyz(w) => w.write_encoded(bytes, points),
        }
    }
    pub fn write_points(&mut self, batch: &PointBatch) -> Result<()> {
        match self {
            ScanWriter::Ply(w) => w.write_points(batch),
            ScanWriter::Xyz(w) => w.write_points(batch),
        }
    }
    /// Finishes the file; returns the number of points.
    pub fn finish(self) -> Result<u64> {
        match self {
            ScanWriter::Ply(w) => w.finish().map(|(v, _)| v),
            ScanWriter::Xyz(w) => w.finish(),
        }
    }
}
