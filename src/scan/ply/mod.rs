//! PLY reader, after Greg Turk's PLY specification ("The PLY Polygon File
//! Format"): `ascii`, `binary_little_endian` and `binary_big_endian`.
//!
//! Input: a memory-mapped file (or bytes in memory, for tests and fuzzing).
//! Output: [`PointBatch`]es from the `vertex` element (x y z of any numeric
//! type; optional nx ny nz, made unit length and flagged
//! [`NormalSource::Measured`]; optional red green blue (alpha), also spelt
//! `diffuse_red` ..., as integers or 0..1 floats) and [`FaceBatch`]es from
//! `face` (`vertex_indices` or `vertex_index` lists, polygons fanned) and
//! `tristrips` elements. Every other element and property is walked past
//! and listed in [`ScanInfo::elements`].
//!
//! What ivga's own writer ([`crate::scan::write`], `ivga convert`) puts in
//! files is honoured, so that its output reads back as the points that
//! went in:
//! - `comment ivga origin X Y Z`: positions are stored relative to that
//!   f64 origin (as `float`, rounded once, [`crate::scan::Origin`]). The
//!   reader adds it back in f64, whatever the position type, so batches
//!   hold absolute positions; a `float` position at distance `d` from the
//!   origin reads back within `d x 2^-24` (the f32 rounding) plus
//!   `|p| x 2^-53` (the f64 addition) of the point written. The origin is
//!   added to every row unconditionally (`-0.0`, the additive identity, when
//!   there is none), so no branch is taken per record.
//! - `property uchar normal_source` (read only alongside nx ny nz): each
//!   point's [`NormalSource`] code replaces the default `Measured` flag;
//!   code 0 means the point has no normal (its normal slot is zeroed and
//!   not counted as bad), a value that is no code counts as a bad normal
//!   and is flagged `None`.
//!
//! Both are reported as `ivga:` notes in [`ScanInfo::comments`].
//!
//! Opening reads the header (at most 1 MiB, [`header::MAX_HEADER_BYTES`])
//! and checks, before anything is allocated, that the data can hold what
//! the header declares (`count x smallest record` per element). Spans are
//! cut by [`chunks::Walker`] and parsed independently by [`binary`] or
//! [`ascii`]; a stream holds, per span in flight, its batch (`<= 41` bytes
//! per point, 12 per triangle) and nothing else.
//!
//! Stanford range scans (an `element range_grid`, rows and columns from
//! `obj_info num_rows` / `num_cols`) are loaded whole at open, because their
//! normals are estimated from grid neighbours ([`range_grid`]); a range
//! image is bounded by the scanner's resolution, and such a source holds
//! `rows x cols x 4 + points x 41` bytes (grid and point arrays; `points x
//! 16` more while opening, for neighbour distances), e.g. 0.8 MB + 1.7 MB
//! for a 400 x 512 Cyberware scan of 40,000 points. Its vertex spans are
//! served from those arrays.
//!
//! Rejected rows (NaN or Inf coordinates, damaged ASCII rows) are left out
//! of their batch and counted, as [`PointBatch`] documents; their row
//! numbers still count in [`PointBatch::first_row`]. A batch does not say
//! which of its rows were left out, so in a mesh with rejected rows the face
//! indices after them are off by the number dropped; the reader reports the
//! count and the first location so that a caller can refuse such meshes.
//!
//! Stray bytes rule: header lines end in LF or CRLF. If a binary file's
//! data is exactly one or two bytes longer than its header declares and
//! those bytes are CR or LF right after `end_header` (a header written in
//! text mode, or an extra newline), they are skipped and a `ivga:` note is
//! added to [`ScanInfo::comments`]; any other surplus is an error.
//!
//! Threads: [`ScanSource::chunks`] on one thread, [`ScanSource::parse`] on
//! any number at once; the source is immutable after opening.

pub mod ascii;
pub mod binary;
pub mod chunks;
pub mod faces;
pub mod header;
pub mod range_grid;
pub mod vertex;

use std::path::Path;

use crate::error::{Error, Location, Result};
use crate::pipeline::mmap::MappedFile;
use crate::scan::fixed::{FixedLayout, FixedPoints};
use crate::scan::{Batch, ChunkSpan, ElementInfo, Encoding, FaceBatch, ScanInfo, ScanSource};
#[cfg(doc)]
use crate::scan::{NormalSource, PointBatch};

use chunks::{Data, Walker};
use header::{Format, Header, PropertyKind};
use vertex::{Rows, VertexLayout};

/// What ivga does with an element.
#[derive(Debug, Clone)]
enum Role {
    Vertex(Box<VertexLayout>),
    /// `list`: index of the index-list property; `strips`: a `tristrips`
    /// element.
    Faces {
        list: usize,
        strips: bool,
    },
    /// A Stanford range grid: one list of 0 or 1 vertex index per cell.
    RangeGrid {
        list: usize,
    },
    Other,
}

/// An opened PLY file.
pub struct PlySource {
    file: MappedFile,
    header: Header,
    info: ScanInfo,
    roles: Vec<Role>,
    /// Whether each element yields spans.
    emit: Vec<bool>,
    /// First byte of element data (after any stray CR/LF).
    data_start: usize,
    vertex_count: u64,
    range: Option<range_grid::RangeScan>,
}

impl PlySource {
    pub fn open(path: &Path) -> Result<Self> {
        Self::from_file(MappedFile::open(path)?)
    }

    /// Reads a PLY file held in memory; `name` is used in messages.
    pub fn from_bytes(name: impl Into<std::path::PathBuf>, bytes: Vec<u8>) -> Result<Self> {
        Self::from_file(MappedFile::from_vec(name, bytes))
    }

    fn from_file(file: MappedFile) -> Result<Self> {
        let path = file.path().to_path_buf();
        let bytes = file.bytes();
        let header = header::parse(&path, bytes)?;
        let mut comments = header.comments.clone();

        let mut roles = Vec::with_capacity(header.elements.len());
        let mut vertex_count = None;
        for e in &header.elements {
            let index_list = || {
                ["vertex_indices", "vertex_index"]
                    .iter()
                    .find_map(|n| e.property(n))
                    .filter(|&i| {
                        e.properties
                            .get(i)
                            .is_some_and(|p| matches!(p.kind, PropertyKind::List { .. }))
                    })
            };
            let role = match e.name.as_str() {
                "vertex" if vertex_count.is_none() => {
                    let layout = VertexLayout::new(e).map_err(|why| {
                        Error::parse(&path, e.at, "vertex properties x, y and z as scalars", why)
                    })?;
                    vertex_count = Some(e.count);
                    Role::Vertex(Box::new(layout))
                }
                "vertex" => {
                    return Err(Error::Unsupported {
                        path,
                        at: e.at,
                        what: "a second vertex element".into(),
                    })
                }
                "face" | "tristrips" | "range_grid" => match index_list() {
                    Some(list) => {
                        if let Some(p) = e.properties.get(list) {
                            if let PropertyKind::List { item, .. } = p.kind {
                                if !item.is_integer() {
                                    return Err(Error::Unsupported {
                                        path,
                                        at: e.at,
                                        what: format!(
                                            "{} vertex indices of type {}",
                                            e.name,
                                            item.name()
                                        ),
                                    });
                                }
                            }
                        }
                        match e.name.as_str() {
                            "range_grid" => Role::RangeGrid { list },
                            name => Role::Faces {
                                list,
                                strips: name == "tristrips",
                            },
                        }
                    }
                    None => Role::Other,
                },
                _ => Role::Other,
            };
            roles.push(role);
        }
        let vertex_count_declared = vertex_count.unwrap_or(0);

        let has_faces = roles.iter().any(|r| matches!(r, Role::Faces { .. }));
        if has_faces && vertex_count_declared > u32::MAX as u64 {
            return Err(Error::Unsupported {
                path,
                at: Location::File,
                what: format!(
                    "{vertex_count_declared} vertices with faces (triangle indices are 32-bit)"
                ),
            });
        }

        // Before anything is allocated: can the data hold what is declared?
        let available = bytes.len() as u64 - header.data_start;
        // The last ASCII line may lack its newline.
        let slack = (header.format == Format::Ascii) as u64;
        let mut needed: u64 = 0;
        for e in &header.elements {
            let min = e.min_record_bytes(header.format);
            let min = if header.format == Format::Ascii {
                min.max(1)
            } else {
                min
            };
            needed = e
                .count
                .checked_mul(min)
                .and_then(|n| n.checked_add(needed))
                .filter(|&n| n <= available + slack)
                .ok_or_else(|| Error::TooLarge {
                    path: path.clone(),
                    at: e.at,
                    what: format!(
                        "element {}: {} records of at least {min} bytes each, in bytes of data",
                        e.name, e.count
                    ),
                    claimed: e.count.saturating_mul(min).saturating_add(needed),
                    limit: available,
                })?;
        }
        let emit: Vec<bool> = roles
            .iter()
            .map(|r| matches!(r, Role::Vertex(_) | Role::Faces { .. }))
            .collect();
        let mut data_start = header.data_start as usize;
        if header.format != Format::Ascii {
            let fits = |start: usize| {
                let data = Data {
                    path: &path,
                    bytes,
                    format: header.format,
                    elements: &header.elements,
                    start,
                    first_line: 0,
                };
                Walker::new(data, &[], usize::MAX).all(|r| r.is_ok())
            };
            let stray = |k: usize| {
                bytes
                    .get(data_start..data_start + k)
                    .is_some_and(|b| b.iter().all(|&c| c == b'\r' || c == b'\n'))
            };
            if stray(1) && !fits(data_start) {
                if let Some(k) = (1..=2).find(|&k| stray(k) && fits(data_start + k)) {
                    comments.push(format!(
                        "ivga: skipped {k} stray CR/LF byte(s) after end_header at byte {data_start}: \
                         the binary data is exactly that much longer than the header declares"
                    ));
                    data_start += k;
                }
            }
            if header.elements.iter().all(|e| e.fixed_size().is_some()) {
                let exact: u64 = header
                    .elements
                    .iter()
                    .map(|e| e.count * e.fixed_size().unwrap_or(0) as u64)
                    .sum();
                let have = bytes.len() as u64 - data_start as u64;
                if exact != have {
                    return Err(Error::parse(
                        &path,
                        Location::Byte(data_start as u64 + exact.min(have)),
                        format!("{exact} bytes of element data as the header declares"),
                        format!("{have} bytes"),
                    ));
                }
            }
        }

        let mut source = PlySource {
            info: ScanInfo {
                path: path.clone(),
                encoding: match header.format {
                    Format::Ascii => Encoding::PlyAscii,
                    Format::BinaryLittleEndian => Encoding::PlyBinaryLittleEndian,
                    Format::BinaryBigEndian => Encoding::PlyBinaryBigEndian,
                },
                file_bytes: bytes.len() as u64,
                elements: header
                    .elements
                    .iter()
                    .map(|e| ElementInfo {
                        name: e.name.clone(),
                        count: e.count,
                        properties: e.properties.iter().map(|p| p.describe()).collect(),
                    })
                    .collect(),
                declared_points: Some(vertex_count_declared),
                declared_faces: has_faces.then(|| {
                    header
                        .elements
                        .iter()
                        .zip(&roles)
                        .filter(|(_, r)| matches!(r, Role::Faces { .. }))
                        .map(|(e, _)| e.count)
                        .sum()
                }),
                has_normals: false,
                has_colors: false,
                layout: String::new(),
                comments,
                members: Vec::new(),
            },
            roles,
            emit,
            data_start,
            vertex_count: vertex_count_declared,
            range: None,
            header,
            file,
        };
        if let Some((n, c, d, s)) = source.vertex_layout().map(|l| {
            (
                l.has_normals,
                l.has_colors,
                l.description.clone(),
                l.has_source,
            )
        }) {
            source.info.has_normals = n;
            source.info.has_colors = c;
            source.info.layout = d;
            if s {
                source.info.comments.push(
                    "ivga: normal flags read from property normal_source \
                     (0 none, 1 measured, 2 estimated)"
                        .into(),
                );
            }
        }
        if let Some(o) = source.header.origin {
            source.info.comments.push(format!(
                "ivga: positions are stored relative to origin {:?} {:?} {:?} \
                 (comment ivga origin); it was added back in f64",
                o[0], o[1], o[2]
            ));
        }
        if source
            .roles
            .iter()
            .any(|r| matches!(r, Role::RangeGrid { .. }))
        {
            let (range, note) = range_grid::load(&source)?;
            source.info.has_normals = true;
            source
                .info
                .layout
                .push_str(" + normals estimated from range_grid");
            source.info.comments.push(note);
            source.range = Some(range);
        }
        Ok(source)
    }

    fn vertex_layout(&self) -> Option<&VertexLayout> {
        self.roles.iter().find_map(|r| match r {
            Role::Vertex(l) => Some(&**l),
            _ => None,
        })
    }

    fn data(&self) -> Data<'_> {
        Data {
            path: self.file.path(),
            bytes: self.file.bytes(),
            format: self.header.format,
            elements: &self.header.elements,
            start: self.data_start,
            first_line: self.header.lines + 1,
        }
    }

    /// The span's bytes, checked against the file.
    fn span_bytes(&self, span: &ChunkSpan) -> Result<(&[u8], usize)> {
        let start = usize::try_from(span.bytes.start).ok();
        let end = usize::try_from(span.bytes.end).ok();
        start
            .zip(end)
            .and_then(|(s, e)| Some((self.file.bytes().get(s..e)?, s)))
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "span {:?} is outside {}",
                    span.bytes,
                    self.file.path().display()
                ))
            })
    }

    fn ascii_error(&self, f: ascii::Fault) -> Error {
        Error::parse(
            self.file.path(),
            Location::LineAt {
                line: f.line,
                byte: f.byte,
            },
            f.expected,
            f.found,
        )
    }

    fn binary_error(&self, f: binary::Fault, element: &str, first_record: u64) -> Error {
        match f {
            binary::Fault::Past { at, needed, left } => Error::parse(
                self.file.path(),
                Location::Byte(at),
                format!(
                    "{needed} more bytes for element {element} (span from record {first_record})"
                ),
                format!("{left} bytes left"),
            ),
            binary::Fault::NegativeCount { at, count } => Error::parse(
                self.file.path(),
                Location::Byte(at),
                format!("a non-negative list count in element {element}"),
                count.to_string(),
            ),
        }
    }

    /// Decodes a vertex span from the file; `dropped` asks for the list of
    /// dropped rows.
    fn read_vertices(
        &self,
        span: &ChunkSpan,
        layout: &VertexLayout,
        dropped: bool,
    ) -> Result<Rows> {
        let (b, start) = self.span_bytes(span)?;
        let capacity = usize::try_from(span.records)
            .unwrap_or(usize::MAX)
            .min(b.len() / 2 + 1);
        let mut rows = Rows::new(
            span.first_record,
            capacity,
            layout.has_normals,
            layout.has_colors,
            self.header.origin,
        );
        if dropped {
            rows.dropped = Some(Vec::new());
        }
        let mismatch = || self.mismatch(span);
        let end = start + b.len();
        match (self.header.format, &layout.fixed) {
            (Format::Ascii, _) => ascii::vertices(
                b,
                start as u64,
                span.first_line,
                span.records,
                layout,
                &mut rows,
            )
            .map_err(|f| self.ascii_error(f))?,
            (format, Some(fl)) => {
                self.check_fixed(span, b, fl)?;
                if format == Format::BinaryBigEndian {
                    binary::vertices_fixed::<true>(b, start as u64, fl, &mut rows);
                } else {
                    binary::vertices_fixed::<false>(b, start as u64, fl, &mut rows);
                }
            }
            (format, None) => {
                let bytes = self.file.bytes().get(..end).unwrap_or_default();
                let got = if format == Format::BinaryBigEndian {
                    binary::vertices_walked::<true>(bytes, start, span.records, layout, &mut rows)
                } else {
                    binary::vertices_walked::<false>(bytes, start, span.records, layout, &mut rows)
                }
                .map_err(|f| self.binary_error(f, "vertex", span.first_record))?;
                if got != end {
                    return Err(mismatch());
                }
            }
        }
        Ok(rows)
    }

    fn mismatch(&self, span: &ChunkSpan) -> Error {
        Error::Invalid(format!(
            "span {:?} of {} does not hold {} whole vertex records",
            span.bytes,
            self.file.path().display(),
            span.records
        ))
    }

    /// A fixed-layout span must hold exactly its records.
    fn check_fixed(&self, span: &ChunkSpan, b: &[u8], fl: &FixedLayout) -> Result<()> {
        if (b.len() as u64) != span.records.saturating_mul(fl.size as u64) {
            return Err(self.mismatch(span));
        }
        Ok(())
    }

    /// Hands the items of list property `list` of every record of `span` to
    /// `each(record within span, location, items)`.
    fn read_lists(
        &self,
        span: &ChunkSpan,
        list: usize,
        mut each: impl FnMut(u64, Location, &[i64]),
    ) -> Result<()> {
        let (b, start) = self.span_bytes(span)?;
        let element = self.header.elements.get(span.element).ok_or_else(|| {
            Error::Invalid(format!(
                "no element {} in {}",
                span.element,
                self.file.path().display()
            ))
        })?;
        match self.header.format {
            Format::Ascii => ascii::lists(
                b,
                start as u64,
                span.first_line,
                span.records,
                &element.properties,
                list,
                each,
            )
            .map_err(|f| self.ascii_error(f)),
            format => {
                let end = start + b.len();
                let bytes = self.file.bytes().get(..end).unwrap_or_default();
                let mut at_byte =
                    |r: u64, at: u64, items: &[i64]| each(r, Location::Byte(at), items);
                let got = if format == Format::BinaryBigEndian {
                    binary::lists::<true>(
                        bytes,
                        start,
                        span.records,
                        &element.properties,
                        list,
                        &mut at_byte,
                    )
                } else {
                    binary::lists::<false>(
                        bytes,
                        start,
                        span.records,
                        &element.properties,
                        list,
                        &mut at_byte,
                    )
                }
                .map_err(|f| self.binary_error(f, &element.name, span.first_record))?;
                if got != end {
                    return Err(Error::Invalid(format!(
                        "span {:?} of {} does not hold {} whole {} records",
                        span.bytes,
                        self.file.path().display(),
                        span.records,
                        element.name
                    )));
                }
                Ok(())
            }
        }
    }
}

impl ScanSource for PlySource {
    fn info(&self) -> &ScanInfo {
        &self.info
    }

    fn chunks(
        &self,
        target_bytes: usize,
    ) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
        Box::new(Walker::new(self.data(), &self.emit, target_bytes))
    }

    fn parse(&self, span: &ChunkSpan) -> Result<Batch> {
        let role = self.roles.get(span.element).ok_or_else(|| {
            Error::Invalid(format!(
                "no element {} in {}",
                span.element,
                self.file.path().display()
            ))
        })?;
        match role {
            Role::Vertex(layout) => match &self.range {
                Some(range) => Ok(Batch::Points(range.serve(span))),
                None => Ok(Batch::Points(
                    self.read_vertices(span, layout, false)?.batch,
                )),
            },
            &Role::Faces { list, strips } => {
                // A record takes at least one byte, so the span's length
                // bounds its record count even for a forged span.
                let capacity = span
                    .records
                    .min(span.bytes.end.saturating_sub(span.bytes.start));
                let mut out = FaceBatch {
                    first_face: span.first_record,
                    triangles: Vec::with_capacity(usize::try_from(capacity).unwrap_or(0)),
                    rejected_faces: 0,
                    first_reject: None,
                };
                let n = self.vertex_count;
                self.read_lists(span, list, |_, at, idx| {
                    if strips {
                        faces::strip(idx, n, &mut out, || at);
                    } else {
                        faces::polygon(idx, n, &mut out, || at);
                    }
                })?;
                Ok(Batch::Faces(out))
            }
            Role::RangeGrid { .. } | Role::Other => Err(Error::Invalid(format!(
                "element {} of {} yields no batches",
                span.element,
                self.file.path().display()
            ))),
        }
    }

    fn fixed_points(&self, span: &ChunkSpan) -> Result<Option<FixedPoints<'_>>> {
        let Some(Role::Vertex(layout)) = self.roles.get(span.element) else {
            return Ok(None);
        };
        let fl = match (&self.range, self.header.format, &layout.fixed) {
            (None, Format::BinaryLittleEndian | Format::BinaryBigEndian, Some(fl)) => fl,
            _ => return Ok(None),
        };
        let (b, start) = self.span_bytes(span)?;
        self.check_fixed(span, b, fl)?;
        Ok(Some(FixedPoints::new(
            b,
            start as u64,
            *fl,
            self.header.format == Format::BinaryBigEndian,
            self.header.origin.unwrap_or([-0.0; 3]),
        )))
    }

    fn release(&self, _member: usize, offset: u64) {
        self.file.release(offset);
    }

    fn check_intact(&self) -> Result<()> {
        self.file.check_intact()
    }
}
