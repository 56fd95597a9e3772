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
//! partial file at the final path.
//!
//! PLY follows Turk's specification (<http://paulbourke.net/dataformats/ply/>):
//! the header must give each element's count before the data, which a
//! streaming writer does not know. When the caller cannot give the counts
//! up front, the header reserves a fixed-width count field of
//! [`COUNT_WIDTH`] zero-padded decimal digits (`element vertex
//! 00000000000000001234`) that `finish` overwrites in place. The
//! specification gives the count as an integer in ASCII; readers parse it
//! with `strtol`/`atoi`-like routines (rply, plyfile's `int()`, Rust's
//! `u64::from_str`), for which leading zeros are harmless. Faces written
//! before the vertex element is known to be complete go to a second
//! temporary file (the face spool) and are appended at `finish`.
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

use std::io::{Seek, SeekFrom};
use std::path::Path;

use crate::error::{Error, Result};
use crate::pipeline::output::OutputFile;
use crate::scan::{NormalSource, Origin, PointBatch};

/// Size of each file's write buffer.
pub const BUF_BYTES: usize = 1 << 20;

/// Digits of a count field reserved in a PLY header when the count is not
/// known up front: enough for any `u64` (20 digits).
pub const COUNT_WIDTH: usize = 20;

/// The colour written for points of a batch without colours, when the file
/// has a colour property (e.g. one of several converted inputs had colours):
/// opaque white, the neutral albedo for rendering.
pub const DEFAULT_COLOR: [u8; 4] = [255, 255, 255, 255];

/// PLY data encodings (the `format` line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyEncoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl PlyEncoding {
    /// The keyword of the header's `format` line.
    pub fn keyword(self) -> &'static str {
        match self {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
            PlyEncoding::BinaryBigEndian => "binary_big_endian",
        }
    }
}

/// Scalar type of the position properties.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PositionType {
    /// `property float x`: written relative to [`PlyLayout::origin`].
    Float,
    /// `property double x`: absolute.
    Double,
}

/// What a PLY file holds per vertex, and whether it has faces.
#[derive(Debug, Clone)]
pub struct PlyLayout {
    pub encoding: PlyEncoding,
    pub position: PositionType,
    /// With [`PositionType::Float`], positions are written as
    /// `(p - origin) as f32` and the origin is recorded in a
    /// `comment ivga origin X Y Z` header line (f64, shortest round-trip).
    pub origin: Option<Origin>,
    /// `property float nx ny nz`.
    pub normals: bool,
    /// `property uchar red green blue alpha`.
    pub colors: bool,
    /// `property uchar normal_source` (the [`NormalSource`] code).
    pub normal_source: bool,
    /// `element face` with `property list uchar int vertex_indices`.
    pub faces: bool,
    /// Extra `comment` lines (one line each, no newlines).
    pub comments: Vec<String>,
}

impl PlyLayout {
    /// Binary little-endian, double positions, nothing else.
    pub fn positions_only(encoding: PlyEncoding) -> Self {
        PlyLayout {
            encoding,
            position: PositionType::Double,
            origin: None,
            normals: false,
            colors: false,
            normal_source: false,
            faces: false,
            comments: Vec::new(),
        }
    }

    /// Bytes of one binary vertex record.
    pub fn record_bytes(&self) -> usize {
        let pos = match self.position {
            PositionType::Float => 12,
            PositionType::Double => 24,
        };
        pos + 12 * self.normals as usize + 4 * self.colors as usize + self.normal_source as usize
    }

    /// The header text; a `None` count is written as [`COUNT_WIDTH`] zeros.
    /// Returns the header and the byte offsets of the vertex and face count
    /// fields.
    fn header(&self, vertices: Option<u64>, faces: Option<u64>) -> (String, usize, usize) {
        let count = |c: Option<u64>| match c {
            Some(c) => c.to_string(),
            None => format!("{:0w$}", 0, w = COUNT_WIDTH),
        };
        let mut h = String::new();
        h.push_str("ply\n");
        h.push_str(&format!("format {} 1.0\n", self.encoding.keyword()));
        for c in &self.comments {
            h.push_str(&format!("comment {}\n", c.replace(['\n', '\r'], " ")));
        }
        if let (PositionType::Float, Some(o)) = (self.position, self.origin) {
            h.push_str(&format!(
                "comment ivga origin {:?} {:?} {:?}\n",
                o.0[0], o.0[1], o.0[2]
            ));
        }
        h.push_str("element vertex ");
        let vertex_at = h.len();
        h.push_str(&count(vertices));
        h.push('\n');
        let ty = match self.position {
            PositionType::Float => "float",
            PositionType::Double => "double",
        };
        for c in ["x", "y", "z"] {
            h.push_str(&format!("property {ty} {c}\n"));
        }
        if self.normals {
            for c in ["nx", "ny", "nz"] {
                h.push_str(&format!("property float {c}\n"));
            }
        }
        if self.colors {
            for c in ["red", "green", "blue", "alpha"] {
                h.push_str(&format!("property uchar {c}\n"));
            }
        }
        if self.normal_source {
            h.push_str("property uchar normal_source\n");
        }
        let mut face_at = 0;
        if self.faces {
            h.push_str("element face ");
            face_at = h.len();
            h.push_str(&count(faces));
            h.push('\n');
            h.push_str("property list uchar int vertex_indices\n");
        }
        h.push_str("end_header\n");
        (h, vertex_at, face_at)
    }
}

/// Encodes vertex batches into a [`PlyLayout`]'s record bytes; pure, so that
/// batches can be encoded on many threads.
#[derive(Debug, Clone)]
pub struct PlyEncoder {
    layout: PlyLayout,
}

impl PlyEncoder {
    pub fn new(layout: PlyLayout) -> Self {
        PlyEncoder { layout }
    }

    /// Appends the records of `batch` to `out`.
    ///
    /// A batch without normals gets zero normals (and `normal_source` 0); a
    /// batch without colours gets [`DEFAULT_COLOR`].
    pub fn encode(&self, batch: &PointBatch, out: &mut Vec<u8>) {
        let l = &self.layout;
        let origin = l.origin.unwrap_or_default();
        match l.encoding {
            PlyEncoding::Ascii => {
                out.reserve(batch.len() * 96);
                for i in 0..batch.len() {
                    let r = Record::of(batch, i);
                    ascii_record(l, &origin, &r, out);
                }
            }
            PlyEncoding::BinaryLittleEndian => {
                out.reserve(batch.len() * l.record_bytes());
                for i in 0..batch.len() {
                    binary_record::<false>(l, &origin, &Record::of(batch, i), out);
                }
            }
            PlyEncoding::BinaryBigEndian => {
                out.reserve(batch.len() * l.record_bytes());
                for i in 0..batch.len() {
                    binary_record::<true>(l, &origin, &Record::of(batch, i), out);
                }
            }
        }
    }

    /// Appends triangles, adding `offset` to each index. Fails if an index
    /// does not fit the `int` of `list uchar int vertex_indices`.
    pub fn encode_faces(
        &self,
        triangles: &[[u32; 3]],
        offset: u64,
        out: &mut Vec<u8>,
    ) -> Result<()> {
        for t in triangles {
            let mut idx = [0i32; 3];
            for (d, &s) in idx.iter_mut().zip(t) {
                let v = s as u64 + offset;
                *d = i32::try_from(v).map_err(|_| {
                    Error::Invalid(format!(
                        "vertex index {v} does not fit the PLY face list's int (at most {})",
                        i32::MAX
                    ))
                })?;
            }
            match self.layout.encoding {
                PlyEncoding::Ascii => {
                    out.extend_from_slice(
                        format!("3 {} {} {}\n", idx[0], idx[1], idx[2]).as_bytes(),
                    );
                }
                PlyEncoding::BinaryLittleEndian => {
                    out.push(3);
                    for v in idx {
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                }
                PlyEncoding::BinaryBigEndian => {
                    out.push(3);
                    for v in idx {
                        out.extend_from_slice(&v.to_be_bytes());
                    }
                }
            }
        }
        Ok(())
    }
}

/// One row of a batch, with defaults filled in.
struct Record {
    p: [f64; 3],
    n: [f32; 3],
    c: [u8; 4],
    s: u8,
}

impl Record {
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

fn binary_record<const BE: bool>(l: &PlyLayout, origin: &Origin, r: &Record, out: &mut Vec<u8>) {
    macro_rules! put {
        ($v:expr) => {
            if BE {
                out.extend_from_slice(&$v.to_be_bytes())
            } else {
                out.extend_from_slice(&$v.to_le_bytes())
            }
        };
    }
    match l.position {
        PositionType::Double => {
            for v in r.p {
                put!(v);
            }
        }
        PositionType::Float => {
            for v in origin.to_local(r.p) {
                put!(v);
            }
        }
    }
    if l.normals {
        for v in r.n {
            put!(v);
        }
    }
    if l.colors {
        out.extend_from_slice(&r.c);
    }
    if l.normal_source {
        out.push(r.s);
    }
}

/// ASCII rows use Rust's `{:?}` float formatting: the shortest decimal that
/// reads back to the same binary value (exponent form for very large or
/// small magnitudes), so ASCII files round-trip exactly.
fn ascii_record(l: &PlyLayout, origin: &Origin, r: &Record, out: &mut Vec<u8>) {
    let mut s = String::with_capacity(128);
    match l.position {
        PositionType::Double => {
            s.push_str(&format!("{:?} {:?} {:?}", r.p[0], r.p[1], r.p[2]));
        }
        PositionType::Float => {
            let q = origin.to_local(r.p);
            s.push_str(&format!("{:?} {:?} {:?}", q[0], q[1], q[2]));
        }
    }
    if l.normals {
        s.push_str(&format!(" {:?} {:?} {:?}", r.n[0], r.n[1], r.n[2]));
    }
    if l.colors {
        s.push_str(&format!(" {} {} {} {}", r.c[0], r.c[1], r.c[2], r.c[3]));
    }
    if l.normal_source {
        s.push_str(&format!(" {}", r.s));
    }
    s.push('\n');
    out.extend_from_slice(s.as_bytes());
}

/// Counts given to [`PlyWriter::create`]; `None` means "patch at finish".
#[derive(Debug, Clone, Copy, Default)]
pub struct Counts {
    pub vertices: Option<u64>,
    pub faces: Option<u64>,
}

/// A streaming, atomic PLY writer.
pub struct PlyWriter {
    file: OutputFile,
    encoder: PlyEncoder,
    declared: Counts,
    vertex_at: u64,
    face_at: u64,
    vertices: u64,
    faces: u64,
    /// Faces written while the vertex element may still grow.
    /// Boxed: rare, and it would double the writer's size otherwise.
    spool: Option<Box<OutputFile>>,
    buf: Vec<u8>,
}

impl PlyWriter {
    /// Starts a PLY file at `path` (see the module docs for atomicity and
    /// the count fields).
    pub fn create(path: &Path, layout: PlyLayout, counts: Counts, overwrite: bool) -> Result<Self> {
        let mut file = OutputFile::create(path, overwrite, BUF_BYTES)?;
        let (header, vertex_at, face_at) = layout.header(counts.vertices, counts.faces);
        file.write_all(header.as_bytes())?;
        Ok(PlyWriter {
            file,
            encoder: PlyEncoder::new(layout),
            declared: counts,
            vertex_at: vertex_at as u64,
            face_at: face_at as u64,
            vertices: 0,
            faces: 0,
            spool: None,
            buf: Vec::new(),
        })
    }

    /// The encoder for this file's records, for encoding on other threads.
    pub fn encoder(&self) -> &PlyEncoder {
        &self.encoder
    }

    pub fn layout(&self) -> &PlyLayout {
        &self.encoder.layout
    }

    pub fn vertices_written(&self) -> u64 {
        self.vertices
    }

    /// Appends a batch of vertices.
    pub fn write_points(&mut self, batch: &PointBatch) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        self.encoder.encode(batch, &mut buf);
        let r = self.write_encoded(&buf, batch.len() as u64);
        self.buf = buf;
        r
    }

    /// Appends `points` vertex records already encoded by [`Self::encoder`].
    pub fn write_encoded(&mut self, bytes: &[u8], points: u64) -> Result<()> {
        if self.faces > 0 && self.spool.is_none() {
            return Err(Error::Invalid(format!(
                "{}: vertices written after the face element began",
                self.file.final_path().display()
            )));
        }
        if let Some(n) = self.declared.vertices {
            if self.vertices + points > n {
                return Err(self.count_error("vertices", n, self.vertices + points));
            }
        }
        self.file.write_all(bytes)?;
        self.vertices += points;
        Ok(())
    }

    /// Appends triangles; `offset` is added to every index (for appending
    /// the faces of a second input after its vertices).
    pub fn write_faces(&mut self, triangles: &[[u32; 3]], offset: u64) -> Result<()> {
        if !self.encoder.layout.faces {
            return Err(Error::Invalid(format!(
                "{}: faces written to a layout without a face element",
                self.file.final_path().display()
            )));
        }
        if let Some(n) = self.declared.faces {
            if self.faces + triangles.len() as u64 > n {
                return Err(self.count_error("faces", n, self.faces + triangles.len() as u64));
            }
        }
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let r = self
            .encoder
            .encode_faces(triangles, offset, &mut buf)
            .and_then(|()| {
                // Faces may go straight to the file only once the vertex element
                // is known to be complete.
                let vertices_done = self.declared.vertices == Some(self.vertices);
                if vertices_done && self.spool.is_none() {
                    self.file.write_all(&buf)
                } else {
                    if self.spool.is_none() {
                        // A second temporary file beside the output, never
                        // published: it is appended to the first at finish.
                        self.spool = Some(Box::new(OutputFile::create(
                            self.file.final_path(),
                            true,
                            BUF_BYTES,
                        )?));
                    }
                    match self.spool.as_mut() {
                        Some(s) => s.write_all(&buf),
                        None => Ok(()),
                    }
                }
            });
        self.buf = buf;
        r?;
        self.faces += triangles.len() as u64;
        Ok(())
    }

    fn count_error(&self, what: &str, declared: u64, got: u64) -> Error {
        Error::Invalid(format!(
            "{}: the header declares {declared} {what}, but {got} were written",
            self.file.final_path().display()
        ))
    }

    /// Appends spooled faces, patches the count fields, and moves the file
    /// into place. Returns the vertex and face counts.
    pub fn finish(mut self) -> Result<(u64, u64)> {
        if let Some(n) = self.declared.vertices {
            if n != self.vertices {
                return Err(self.count_error("vertices", n, self.vertices));
            }
        }
        if let Some(n) = self.declared.faces {
            if n != self.faces {
                return Err(self.count_error("faces", n, self.faces));
            }
        }
        if let Some(mut spool) = self.spool.take() {
            let spool_path = spool.temp_path().to_path_buf();
            let io = |e| Error::io(&spool_path, e);
            let mut f = spool.take_file()?;
            f.seek(SeekFrom::Start(0)).map_err(io)?;
            let dest_path = self.file.temp_path().to_path_buf();
            let dest = self.file.out()?;
            std::io::copy(&mut f, dest).map_err(|e| Error::io(dest_path, e))?;
            // `spool` drops here and deletes its temporary file.
        }
        if self.declared.vertices.is_none() {
            let digits = format!("{:0w$}", self.vertices, w = COUNT_WIDTH);
            self.file.patch(self.vertex_at, digits.as_bytes())?;
        }
        if self.encoder.layout.faces && self.declared.faces.is_none() {
            let digits = format!("{:0w$}", self.faces, w = COUNT_WIDTH);
            self.file.patch(self.face_at, digits.as_bytes())?;
        }
        let counts = (self.vertices, self.faces);
        self.file.commit()?;
        Ok(counts)
    }
}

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

/// Encodes batches into XYZ rows; pure, like [`PlyEncoder`].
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

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(n: usize, colors: bool) -> PointBatch {
        let mut b = PointBatch::default();
        for i in 0..n {
            let t = i as f64;
            // Values with long decimal expansions and large magnitudes, so
            // that any loss of precision shows.
            b.positions
                .push([0.1 + t / 3.0, -1e7 - t * 1e-3, 6.02e23 * (t + 1.0)]);
            b.normals
                .push([0.6, -0.8 * (i % 2) as f32, 0.8 * ((i + 1) % 2) as f32]);
            b.normal_source.push(if i % 3 == 0 {
                NormalSource::Estimated
            } else {
                NormalSource::Measured
            });
            if colors {
                b.colors.push([i as u8, 2 * i as u8, 255 - i as u8, 200]);
            }
        }
        b
    }

    fn full_layout(encoding: PlyEncoding) -> PlyLayout {
        PlyLayout {
            normals: true,
            colors: true,
            normal_source: true,
            ..PlyLayout::positions_only(encoding)
        }
    }

    /// The header text and the data after `end_header\n`.
    fn split(bytes: &[u8]) -> (String, &[u8]) {
        let marker = b"end_header\n";
        let at = bytes
            .windows(marker.len())
            .position(|w| w == marker)
            .map(|p| p + marker.len());
        let at = at
            .unwrap_or_else(|| panic!("no end_header in {}", crate::error::show_bytes(bytes, 200)));
        (
            String::from_utf8_lossy(&bytes[..at]).into_owned(),
            &bytes[at..],
        )
    }

    fn count_of(header: &str, element: &str) -> u64 {
        let line = header
            .lines()
            .find(|l| l.starts_with(&format!("element {element} ")));
        let n = line
            .and_then(|l| l.rsplit(' ').next())
            .map(|c| c.parse::<u64>());
        match n {
            Some(Ok(n)) => n,
            other => panic!("no count for {element} in {header:?}: {other:?}"),
        }
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }

    fn tempdir() -> tempfile::TempDir {
        tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"))
    }

    #[test]
    fn binary_records_hold_every_field_exactly() {
        for encoding in [
            PlyEncoding::BinaryLittleEndian,
            PlyEncoding::BinaryBigEndian,
        ] {
            let dir = tempdir();
            let path = dir.path().join("a.ply");
            let b = batch(5, true);
            let counts = Counts {
                vertices: Some(5),
                faces: None,
            };
            let mut w = PlyWriter::create(&path, full_layout(encoding), counts, false).unwrap();
            w.write_points(&b).unwrap();
            assert_eq!(w.finish().unwrap(), (5, 0));
            let bytes = std::fs::read(&path).unwrap();
            let (header, data) = split(&bytes);
            assert_eq!(
                header,
                format!(
                    "ply\nformat {} 1.0\nelement vertex 5\nproperty double x\nproperty double y\n\
                     property double z\nproperty float nx\nproperty float ny\nproperty float nz\n\
                     property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n\
                     property uchar normal_source\nend_header\n",
                    encoding.keyword()
                )
            );
            let rec = 24 + 12 + 4 + 1;
            assert_eq!(data.len(), 5 * rec);
            let be = encoding == PlyEncoding::BinaryBigEndian;
            for (i, r) in data.chunks(rec).enumerate() {
                let f64_at = |o: usize| {
                    let a: [u8; 8] = r[o..o + 8].try_into().unwrap();
                    if be {
                        f64::from_be_bytes(a)
                    } else {
                        f64::from_le_bytes(a)
                    }
                };
                let f32_at = |o: usize| {
                    let a: [u8; 4] = r[o..o + 4].try_into().unwrap();
                    if be {
                        f32::from_be_bytes(a)
                    } else {
                        f32::from_le_bytes(a)
                    }
                };
                assert_eq!([f64_at(0), f64_at(8), f64_at(16)], b.positions[i]);
                assert_eq!([f32_at(24), f32_at(28), f32_at(32)], b.normals[i]);
                assert_eq!(r[36..40], b.colors[i]);
                assert_eq!(r[40], b.normal_source[i] as u8);
            }
            assert_eq!(names(dir.path()), ["a.ply"]);
        }
    }

    #[test]
    fn ascii_numbers_round_trip() {
        let dir = tempdir();
        let path = dir.path().join("a.ply");
        let b = batch(7, false);
        let mut w = PlyWriter::create(
            &path,
            full_layout(PlyEncoding::Ascii),
            Counts::default(),
            false,
        )
        .unwrap();
        w.write_points(&b).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (header, data) = split(&bytes);
        assert_eq!(count_of(&header, "vertex"), 7);
        let text = String::from_utf8(data.to_vec()).unwrap();
        for (i, line) in text.lines().enumerate() {
            let t: Vec<&str> = line.split(' ').collect();
            assert_eq!(t.len(), 11, "{line}");
            let p: Vec<f64> = t[..3].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(p, b.positions[i]);
            let n: Vec<f32> = t[3..6].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(n, b.normals[i]);
            // No colours in the batch: the documented default.
            assert_eq!(t[6..10], ["255", "255", "255", "255"]);
            assert_eq!(t[10], (b.normal_source[i] as u8).to_string());
        }
        assert_eq!(text.lines().count(), 7);
    }

    /// Unknown counts: the padded fields are patched, faces written between
    /// vertex batches are spooled and land after the vertices with their
    /// offset, and the spool leaves no file behind.
    #[test]
    fn unknown_counts_are_patched_and_faces_spooled() {
        let dir = tempdir();
        let path = dir.path().join("m.ply");
        let layout = PlyLayout {
            faces: true,
            ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
        };
        let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
        w.write_points(&batch(3, false)).unwrap();
        w.write_faces(&[[0, 1, 2]], 0).unwrap();
        w.write_points(&batch(4, false)).unwrap();
        w.write_faces(&[[0, 1, 2], [1, 2, 3]], 3).unwrap();
        assert_eq!(w.finish().unwrap(), (7, 3));
        let bytes = std::fs::read(&path).unwrap();
        let (header, data) = split(&bytes);
        assert!(
            header.contains(&format!("element vertex {:020}\n", 7)),
            "{header}"
        );
        assert_eq!(count_of(&header, "vertex"), 7);
        assert_eq!(count_of(&header, "face"), 3);
        assert_eq!(data.len(), 7 * 24 + 3 * 13);
        let faces: Vec<[i32; 3]> = data[7 * 24..]
            .chunks(13)
            .map(|f| {
                assert_eq!(f[0], 3);
                let i = |o: usize| i32::from_le_bytes(f[o..o + 4].try_into().unwrap());
                [i(1), i(5), i(9)]
            })
            .collect();
        assert_eq!(faces, [[0, 1, 2], [3, 4, 5], [4, 5, 6]]);
        assert_eq!(names(dir.path()), ["m.ply"]);
    }

    #[test]
    fn f32_positions_are_relative_to_the_recorded_origin() {
        let dir = tempdir();
        let path = dir.path().join("f.ply");
        let origin = Origin([0.5, -1e7, 6e23]);
        let layout = PlyLayout {
            position: PositionType::Float,
            origin: Some(origin),
            ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
        };
        let b = batch(3, false);
        let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
        w.write_points(&b).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (header, data) = split(&bytes);
        assert!(
            header.contains("comment ivga origin 0.5 -10000000.0 6e23\n"),
            "{header}"
        );
        assert!(header.contains("property float x\n"));
        for (i, r) in data.chunks(12).enumerate() {
            let v = |o: usize| f32::from_le_bytes(r[o..o + 4].try_into().unwrap());
            assert_eq!([v(0), v(4), v(8)], origin.to_local(b.positions[i]));
        }
    }

    #[test]
    fn dropped_writer_leaves_nothing() {
        let dir = tempdir();
        let path = dir.path().join("gone.ply");
        let layout = PlyLayout {
            faces: true,
            ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
        };
        let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
        w.write_points(&batch(3, false)).unwrap();
        w.write_faces(&[[0, 1, 2]], 0).unwrap();
        assert_eq!(
            names(dir.path()).len(),
            2,
            "the file and its face spool exist while writing"
        );
        drop(w);
        assert!(
            names(dir.path()).is_empty(),
            "left behind: {:?}",
            names(dir.path())
        );
        let mut x = XyzWriter::create(
            &dir.path().join("gone.xyz"),
            XyzLayout {
                normals: false,
                colors: false,
                precision: XyzPrecision::RoundTrip,
            },
            false,
        )
        .unwrap();
        x.write_points(&batch(3, false)).unwrap();
        drop(x);
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn wrong_declared_count_fails_and_leaves_nothing() {
        let dir = tempdir();
        let path = dir.path().join("c.ply");
        let counts = Counts {
            vertices: Some(4),
            faces: None,
        };
        let layout = PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian);
        let mut w = PlyWriter::create(&path, layout.clone(), counts, false).unwrap();
        w.write_points(&batch(3, false)).unwrap();
        let e = w.finish().map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("declares 4 vertices, but 3"), "{e}");
        let mut w = PlyWriter::create(&path, layout, counts, false).unwrap();
        assert!(w.write_points(&batch(5, false)).is_err());
        drop(w);
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn existing_output_is_kept_without_overwrite() {
        let dir = tempdir();
        let path = dir.path().join("keep.ply");
        std::fs::write(&path, b"precious").unwrap();
        let layout = PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian);
        let e = PlyWriter::create(&path, layout.clone(), Counts::default(), false)
            .map(|_| ())
            .unwrap_err();
        assert!(
            e.to_string().contains("already exists") && e.to_string().contains("--force"),
            "{e}"
        );
        // A file that appears while writing is not clobbered either.
        let other = dir.path().join("late.ply");
        let w = PlyWriter::create(&other, layout.clone(), Counts::default(), false).unwrap();
        std::fs::write(&other, b"first").unwrap();
        assert!(w.finish().is_err());
        assert_eq!(std::fs::read(&other).unwrap(), b"first");
        let mut w = PlyWriter::create(&path, layout, Counts::default(), true).unwrap();
        w.write_points(&batch(1, false)).unwrap();
        w.finish().unwrap();
        assert!(std::fs::read(&path).unwrap().starts_with(b"ply\n"));
        assert_eq!(names(dir.path()), ["keep.ply", "late.ply"]);
    }

    #[test]
    fn xyz_rows_round_trip() {
        let dir = tempdir();
        let path = dir.path().join("p.xyz");
        let layout = XyzLayout {
            normals: true,
            colors: true,
            precision: XyzPrecision::RoundTrip,
        };
        assert_eq!(layout.columns(), "x,y,z,nx,ny,nz,r,g,b");
        let b = batch(6, true);
        let mut w = XyzWriter::create(&path, layout, false).unwrap();
        w.write_points(&b).unwrap();
        assert_eq!(w.finish().unwrap(), 6);
        let text = std::fs::read_to_string(&path).unwrap();
        for (i, line) in text.lines().enumerate() {
            let t: Vec<&str> = line.split(' ').collect();
            let p: Vec<f64> = t[..3].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(p, b.positions[i]);
            let n: Vec<f32> = t[3..6].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(n, b.normals[i]);
            let c: Vec<u8> = t[6..].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(c, b.colors[i][..3]);
        }
    }

    #[test]
    fn face_index_beyond_int_is_an_error() {
        let enc = PlyEncoder::new(PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian));
        let mut out = Vec::new();
        assert!(enc
            .encode_faces(&[[0, 1, 2]], i32::MAX as u64 - 2, &mut out)
            .is_ok());
        let e = enc
            .encode_faces(&[[0, 1, 2]], i32::MAX as u64 - 1, &mut out)
            .unwrap_err();
        assert!(e.to_string().contains("2147483648"), "{e}");
    }
}
