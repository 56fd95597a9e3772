//! Scan ingestion: bytes on disk -> point and face batches.
//!
//! A [`ScanSource`] is an opened scan file (PLY, XYZ/PTS/TXT) or a set of
//! registered range scans (a Stanford `.conf`). Opening reads only the header
//! (and, for range scans, the range grid, whose size is bounded by the
//! scanner's resolution, not by the scan campaign). The data itself is cut
//! into [`ChunkSpan`]s that can be parsed independently and in any order;
//! [`crate::pipeline`] parses them in parallel and hands the resulting
//! [`Batch`]es to one consumer in file order.
//!
//! Positions are parsed as `f64` and stay `f64` in a [`PointBatch`]; stages
//! that store `f32` subtract an `f64` [`Origin`] first (see its docs for the
//! precision bound). Every point carries a [`NormalSource`] flag: a measured
//! normal from the file, a normal estimated during ingestion (range grids), or
//! none. Points without a normal are never given a fake one.

pub mod conf;
pub mod convert;
pub mod fixed;
pub mod inspect;
pub mod ply;
pub mod stats;
pub mod write;
pub mod xyz;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// How a point's normal came to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[repr(u8)]
pub enum NormalSource {
    /// The point has no normal; its normal slot holds zeros.
    None = 0,
    /// The normal was read from the file (renormalised to unit length).
    Measured = 1,
    /// The normal was estimated by ivga (e.g. from a range grid).
    Estimated = 2,
}

impl NormalSource {
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(NormalSource::None),
            1 => Some(NormalSource::Measured),
            2 => Some(NormalSource::Estimated),
            _ => None,
        }
    }
}

/// Why rows were rejected, counted per batch and summed by the pipeline.
///
/// Rejection is the documented tolerance for damaged *rows*; damaged
/// *structure* (truncation, bad headers, counts that exceed the data) is an
/// [`Error`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Rejects {
    /// A coordinate was NaN.
    pub nan: u64,
    /// A coordinate was +-Inf (or a finite text number that overflows f64).
    pub inf: u64,
    /// A text row had fewer columns than the layout needs.
    pub short_rows: u64,
    /// A text row had a token that is not a number.
    pub bad_numbers: u64,
    /// A normal was present but zero or non-finite; the point is kept and
    /// flagged [`NormalSource::None`].
    pub bad_normals: u64,
}

impl Rejects {
    pub fn add(&mut self, o: &Rejects) {
        self.nan += o.nan;
        self.inf += o.inf;
        self.short_rows += o.short_rows;
        self.bad_numbers += o.bad_numbers;
        self.bad_normals += o.bad_normals;
    }
    /// Rows dropped (bad normals keep their point and are not counted).
    pub fn rows_dropped(&self) -> u64 {
        self.nan + self.inf + self.short_rows + self.bad_numbers
    }
    /// The dropped rows by kind, for reports: `1 NaN, 0 Inf, 2 short, 0
    /// not a number`.
    pub fn kinds(&self) -> String {
        format!(
            "{} NaN, {} Inf, {} short, {} not a number",
            self.nan, self.inf, self.short_rows, self.bad_numbers
        )
    }
}

/// A batch of points in file order, structure of arrays.
///
/// `normals` and `normal_source` are either both empty (no point of the batch
/// has a normal) or both `positions.len()` long; so is `colors`.
#[derive(Debug, Clone, Default)]
pub struct PointBatch {
    /// Index, in the source's vertex numbering, of this batch's first row
    /// (rejected rows keep their index slot: face indices refer to rows).
    pub first_row: u64,
    /// Absolute positions, f64, as in the file (after the `.conf` transform
    /// for registered scans).
    pub positions: Vec<[f64; 3]>,
    /// Unit normals; zero where `normal_source` is `None`.
    pub normals: Vec<[f32; 3]>,
    pub normal_source: Vec<NormalSource>,
    /// RGBA colours, 8 bits per channel (float colours are scaled from 0..1).
    pub colors: Vec<[u8; 4]>,
    /// Row-level rejections within this batch.
    pub rejects: Rejects,
    /// Where the first rejected row of this batch is, for the report.
    pub first_reject: Option<crate::error::Location>,
}

impl PointBatch {
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    pub fn has_normals(&self) -> bool {
        !self.normals.is_empty()
    }
    pub fn has_colors(&self) -> bool {
        !self.colors.is_empty()
    }
}

/// A batch of triangles in file order. Polygons are fan-triangulated and
/// triangle strips unrolled by the reader; indices refer to the source's
/// vertex rows (see [`PointBatch::first_row`]).
#[derive(Debug, Clone, Default)]
pub struct FaceBatch {
    /// Index of this batch's first face record in the file.
    pub first_face: u64,
    pub triangles: Vec<[u32; 3]>,
    /// Faces with fewer than three vertices, or with an index outside the
    /// vertex range, dropped and counted.
    pub rejected_faces: u64,
    pub first_reject: Option<crate::error::Location>,
}

/// What the pipeline delivers, in file order.
#[derive(Debug, Clone)]
pub enum Batch {
    Points(PointBatch),
    Faces(FaceBatch),
}

/// The encoding of a scan file, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    PlyAscii,
    PlyBinaryLittleEndian,
    PlyBinaryBigEndian,
    /// XYZ / PTS / TXT text rows.
    Text,
    /// A `.conf` set of registered range scans.
    RegisteredSet,
}

/// One element of a file's header, for reports.
#[derive(Debug, Clone, Serialize)]
pub struct ElementInfo {
    pub name: String,
    pub count: u64,
    /// `type name` for scalars, `list count_type item_type name` for lists.
    pub properties: Vec<String>,
}

/// What opening a scan learnt from its header.
#[derive(Debug, Clone, Serialize)]
pub struct ScanInfo {
    pub path: PathBuf,
    pub encoding: Encoding,
    pub file_bytes: u64,
    /// Header elements (PLY), or one pseudo-element `vertex` for text.
    pub elements: Vec<ElementInfo>,
    /// Number of vertex rows the file declares (text: not known before
    /// reading, `None`).
    pub declared_points: Option<u64>,
    pub declared_faces: Option<u64>,
    pub has_normals: bool,
    pub has_colors: bool,
    /// The column layout in use, e.g. `x,y,z,nx,ny,nz` (text formats), or
    /// the vertex properties read (PLY).
    pub layout: String,
    /// Header comments and obj_info lines, verbatim, then the reader's
    /// `ivga:` notes on how it read the file (e.g. a PLY's `comment ivga
    /// origin` added back to every position, or normal flags taken from a
    /// `normal_source` property; see [`ply`]).
    pub comments: Vec<String>,
    /// The members of a registered set.
    pub members: Vec<ScanInfo>,
}

impl ScanInfo {
    /// Where a span of member `member` ([`ChunkSpan::member`]) is read
    /// from, with its `location` in that file, for messages: `FILE: line
    /// L` or `FILE: byte B`.
    pub fn place(&self, member: usize, location: impl std::fmt::Display) -> String {
        let file = self.members.get(member).unwrap_or(self);
        format!("{}: {location}", file.path.display())
    }
}

/// An independently parsable piece of a source's data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkSpan {
    /// Which member of a registered set (0 for single files).
    pub member: usize,
    /// Index of the header element the span belongs to.
    pub element: usize,
    /// Index, within the element, of the first record.
    pub first_record: u64,
    /// Number of records in the span.
    pub records: u64,
    /// Byte range in the member's file; records in the span lie wholly
    /// inside it.
    pub bytes: std::ops::Range<u64>,
    /// 1-based line number of the span's first byte (text data only; 0 for
    /// binary).
    pub first_line: u64,
}

/// An opened scan: header parsed, data ready to be cut and parsed.
///
/// Implementations hold the file memory-mapped; `chunks` and `parse` never
/// copy the file. `chunks` runs on one thread (the pipeline's producer) and
/// may scan the data sequentially (e.g. to find line or variable-length
/// record boundaries) at memchr speed; `parse` runs on many threads at once.
pub trait ScanSource: Send + Sync {
    fn info(&self) -> &ScanInfo;

    /// Cuts the data into spans of about `target_bytes` each, in file order.
    /// Structural errors (e.g. a list that runs past the end of the file) are
    /// reported by the iterator when it reaches them.
    fn chunks(
        &self,
        target_bytes: usize,
    ) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_>;

    /// Parses one span.
    fn parse(&self, span: &ChunkSpan) -> Result<Batch>;

    /// The span's vertex records undecoded, where they are fixed-size
    /// binary records that [`fixed::FixedPoints::decode`] turns into the
    /// same points as `parse` (a binary PLY whose `vertex` element has no
    /// list property; any reader may offer its own); `None` for every
    /// other span, which `parse` serves. For consumers that decode straight into their own
    /// structures. The same checks as `parse` come first, with the same
    /// errors.
    fn fixed_points(&self, _span: &ChunkSpan) -> Result<Option<fixed::FixedPoints<'_>>> {
        Ok(None)
    }

    /// Tells the source that every byte of `member` before `offset` has been
    /// consumed, so that the pages behind the cursor can be released.
    fn release(&self, member: usize, offset: u64);

    /// Fails with [`Error::Changed`] if a file behind the source was
    /// truncated or rewritten since it was opened
    /// ([`crate::pipeline::mmap::MappedFile::check_intact`]). The pipeline
    /// asks before it uses each span's batch or error, and at the end.
    fn check_intact(&self) -> Result<()> {
        Ok(())
    }
}

/// Options that apply to opening any scan.
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// Text formats: the column layout, overriding detection
    /// (e.g. `x,y,z,nx,ny,nz`; see [`xyz::Layout`]).
    pub columns: Option<String>,
}

/// Opens a scan by its extension (`.ply`, `.xyz`/`.pts`/`.txt`/`.csv`,
/// `.conf`); unknown extensions are sniffed (a `ply` magic line means PLY).
pub fn open(path: &Path, opts: &OpenOptions) -> Result<Box<dyn ScanSource>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "ply" => Ok(Box::new(ply::PlySource::open(path)?)),
        "conf" => Ok(Box::new(conf::ConfSet::open(path, opts)?)),
        "xyz" | "pts" | "txt" | "csv" | "asc" => Ok(Box::new(xyz::XyzSource::open(path, opts)?)),
        _ => {
            let head = crate::pipeline::mmap::read_prefix(path, 4)?;
            if head.starts_with(b"ply") {
                Ok(Box::new(ply::PlySource::open(path)?))
            } else {
                Err(Error::Unsupported {
                    path: path.to_path_buf(),
                    at: crate::error::Location::File,
                    what: format!(
                        "unknown scan extension {ext:?} (expected .ply, .xyz, .pts, .txt, .csv or .conf)"
                    ),
                })
            }
        }
    }
}

/// The f64 point about which positions are re-centred before any `f32` is
/// used.
///
/// Precision bound: a position stored as `f32` relative to the origin, at
/// distance `d` from it, is off by at most `d * 2^-24` (half an ulp; the f64
/// subtraction is exact to `|p| * 2^-53`). With the origin at the bounding
/// box centre, `d` is at most half the box diagonal: a 10 m statue keeps
/// 0.3 um, a 1 km site 30 um, whatever its map coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Origin(pub [f64; 3]);

impl Origin {
    /// The centre of an f64 bounding box.
    pub fn centre_of(min: [f64; 3], max: [f64; 3]) -> Self {
        Origin([
            0.5 * (min[0] + max[0]),
            0.5 * (min[1] + max[1]),
            0.5 * (min[2] + max[2]),
        ])
    }
    /// `p - origin`, rounded to f32 once.
    pub fn to_local(&self, p: [f64; 3]) -> [f32; 3] {
        [
            (p[0] - self.0[0]) as f32,
            (p[1] - self.0[1]) as f32,
            (p[2] - self.0[2]) as f32,
        ]
    }
    pub fn to_world(&self, p: [f32; 3]) -> [f64; 3] {
        [
            p[0] as f64 + self.0[0],
            p[1] as f64 + self.0[1],
            p[2] as f64 + self.0[2],
        ]
    }
}
