//! The PLY writer: [`PlyWriter`] streams a [`PlyLayout`]'s header, then
//! vertex records encoded by a [`PlyEncoder`] (ASCII or binary, either
//! byte order), then faces, into one atomic output file.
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
//! temporary file (the face spool) and are appended at `finish`. Memory:
//! one `BufWriter` of [`BUF_BYTES`] per file (two with the spool) and one
//! batch's encoding; one thread per writer, encoders on any.

use std::io::{Seek, SeekFrom};
use std::path::Path;

use crate::error::{Error, Result};
use crate::pipeline::output::OutputFile;
use crate::scan::{Origin, PointBatch};

use super::{Record, BUF_BYTES};

/// Digits of a count field reserved in a PLY header when the count is not
/// known up front: enough for any `u64` (20 digits).
pub const COUNT_WIDTH: usize = 20;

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
    /// `property uchar normal_source` (the [`NormalSource`](crate::scan::NormalSource) code).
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
    /// batch without colours gets [`DEFAULT_COLOR`](super::DEFAULT_COLOR).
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
