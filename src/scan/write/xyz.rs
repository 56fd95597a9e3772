//! The XYZ writer: [`XyzWriter`] streams [`PointBatch`]es as
//! space-separated text rows (position, then normal and colour where the
//! [`XyzLayout`] has them; no header), encoded by an [`XyzEncoder`], into
//! one atomic output file. Memory: one `BufWriter` of [`BUF_BYTES`] and one
//! batch's encoding; one thread per writer, encoders on any.

use std::path::Path;

use crate::error::Result;
use crate::pipeline::output::OutputFile;
use crate::scan::PointBatch;

use super::{Record, BUF_BYTES};

/// How XYZ numbers are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XyzPrecision {
    /// Shortest decimal that round-trips the f64 (or f32 normal) exactly.
    RoundTrip,
    /// A fixed number of decimals (smaller files, lossy).
    Fixed(u8),
}

/// Columns of an XYZ row: always `x y z`, then optionally `nx ny nz`, then
/// optionally `r g b` (0..255 integers, alpha dropped).
#[derive(Debug, Clone, Copy)]
pub struct XyzLayout {
    pub normals: bool,
    pub colors: bool,
    pub precision: XyzPrecision,
}

impl XyzLayout {
    /// The column names, as `ivga::scan::OpenOptions::columns` spells them.
    pub fn columns(&self) -> String {
        let mut c = String::from("x,y,z");
        if self.normals {
            c.push_str(",nx,ny,nz");
        }
        if self.colors {
            c.push_str(",r,g,b");
        }
        c
    }
}

/// Encodes batches into XYZ rows; pure, like [`PlyEncoder`](super::PlyEncoder).
#[derive(Debug, Clone)]
pub struct XyzEncoder {
    layout: XyzLayout,
}

impl XyzEncoder {
    pub fn new(layout: XyzLayout) -> Self {
        XyzEncoder { layout }
    }

    pub fn encode(&self, batch: &PointBatch, out: &mut Vec<u8>) {
        let l = &self.layout;
        let mut s = String::with_capacity(128);
        for i in 0..batch.len() {
            let r = Record::of(batch, i);
            s.clear();
            match l.precision {
                XyzPrecision::RoundTrip => {
                    s.push_str(&format!("{:?} {:?} {:?}", r.p[0], r.p[1], r.p[2]))
                }
                XyzPrecision::Fixed(d) => {
                    let d = d as usize;
                    s.push_str(&format!("{:.d$} {:.d$} {:.d$}", r.p[0], r.p[1], r.p[2]))
                }
            }
            if l.normals {
                match l.precision {
                    XyzPrecision::RoundTrip => {
                        s.push_str(&format!(" {:?} {:?} {:?}", r.n[0], r.n[1], r.n[2]))
                    }
                    XyzPrecision::Fixed(_) => {
                        s.push_str(&format!(" {:.6} {:.6} {:.6}", r.n[0], r.n[1], r.n[2]))
                    }
                }
            }
            if l.colors {
                s.push_str(&format!(" {} {} {}", r.c[0], r.c[1], r.c[2]));
            }
            s.push('\n');
            out.extend_from_slice(s.as_bytes());
        }
    }
}

/// A streaming, atomic XYZ writer (space-separated text, no header).
pub struct XyzWriter {
    file: OutputFile,
    encoder: XyzEncoder,
    points: u64,
    buf: Vec<u8>,
}

impl XyzWriter {
    pub fn create(path: &Path, layout: XyzLayout, overwrite: bool) -> Result<Self> {
        Ok(XyzWriter {
            file: OutputFile::create(path, overwrite, BUF_BYTES)?,
            encoder: XyzEncoder::new(layout),
            points: 0,
            buf: Vec::new(),
        })
    }

    pub fn encoder(&self) -> &XyzEncoder {
        &self.encoder
    }

    pub fn write_points(&mut self, batch: &PointBatch) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        self.encoder.encode(batch, &mut buf);
        let r = self.write_encoded(&buf, batch.len() as u64);
        self.buf = buf;
        r
    }

    pub fn write_encoded(&mut self, bytes: &[u8], points: u64) -> Result<()> {
        self.file.write_all(bytes)?;
        self.points += points;
        Ok(())
    }

    /// Moves the file into place; returns the number of rows.
    pub fn finish(self) -> Result<u64> {
        let n = self.points;
        self.file.commit()?;
        Ok(n)
    }
}
