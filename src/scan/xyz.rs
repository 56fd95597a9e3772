//! XYZ / PTS / TXT / CSV text rows -> point batches.
//!
//! Input: an ASCII file of one point per row, numbers separated by runs of
//! spaces, tabs or commas; `#` and `//` start a comment (full-line or
//! trailing); blank lines, CRLF line ends and a missing final newline are
//! accepted. A Leica PTS count line (a first data line holding exactly one
//! integer) and a CSV header line (a first data line in which no token is a
//! number) are skipped; a header whose tokens are all [`Column`] names sets
//! the layout. Output: one [`PointBatch`] per span, f64 positions exactly as
//! a correctly rounded decimal parse gives them (`fast_float2`), unit normals
//! where the layout has them, RGBA8 colours where it has them.
//!
//! The column layout is detected from the first [`SAMPLE_ROWS`] data rows
//! (see "Detection" below for the exact rules) unless
//! [`OpenOptions::columns`] names it. Rows that are short, hold a token that
//! is not a number, or a NaN/Inf coordinate are dropped and counted in
//! [`Rejects`](crate::scan::Rejects) with the line of the first one; they
//! are never an error. A file with no readable row at all (empty, only
//! comments, binary) is an error at open.
//!
//! # Rows
//!
//! Tokens after the layout's last column are ignored. A UTF-8 byte order
//! mark is skipped. Colours are rounded and saturate to 0..=255 (a NaN
//! colour gives 0); a missing alpha is 255. A zero or non-finite normal
//! keeps its point, flagged [`NormalSource::None`] and counted in
//! `bad_normals`. Intensities (`i`) must be numbers but are not kept. A
//! later single-integer line (a second scan's count in a multi-scan PTS) is
//! a short row.
//!
//! # Detection
//!
//! The *width* is the most common token count among the sampled rows in
//! which every token is a finite number; the range tests below look at
//! those rows of that width ("every sampled row"), so a few damaged rows do
//! not change the decision.
//!
//! - 3 columns: `x,y,z`.
//! - 4: `x,y,z,i` (PTS without colour).
//! - 6: `x,y,z,nx,ny,nz` if columns 4-6 are unit vectors in every sampled
//!   row (length within [`UNIT_TOLERANCE`] of 1, or exactly zero, at least
//!   one of unit length); otherwise `x,y,z,r,g,b` if they are colours in
//!   every row (all integers 0..=255, or all numbers in 0..=1); otherwise
//!   ambiguous. Unit vectors win a tie: integer unit vectors with no negative
//!   component are only the pure primaries, more likely an axis-aligned
//!   normal than a cloud of pure red, green and blue points.
//! - 7: `x,y,z,i,r,g,b` for a `.pts` file (Leica PTS); otherwise
//!   `x,y,z,r,g,b,a` if columns 4-7 are colours, `x,y,z,i,r,g,b` if only
//!   columns 5-7 are (the 4th then is an intensity: negative, fractional or
//!   beyond 255, as Leica's -2048..2047); otherwise ambiguous. A PTS-style
//!   file named `.xyz` whose intensities all fall in 0..=255 therefore reads
//!   as RGBA: name it `.pts` or pass `--columns`.
//! - 9: `x,y,z,r,g,b,nx,ny,nz` if columns 4-6 are colours and 7-9 unit
//!   vectors; else `x,y,z,nx,ny,nz,r,g,b` if 4-6 are unit vectors and 7-9
//!   colours; otherwise ambiguous.
//! - any other width (including more than 64 tokens): not detected.
//!
//! Colour scale ([`ColorScale`]): `Unit` if every sampled colour value lies
//! in 0..=1 and at least one is fractional, `Byte` otherwise. (A 0..1 file
//! whose sampled colours are all exactly 0 or 1 thus reads as 0..255, i.e.
//! near black: the sample cannot tell.)
//!
//! Memory bound: opening reads at most the first `SAMPLE_ROWS` rows (plus
//! one line, whatever its length) and keeps `O(columns)` bytes of state; the
//! file is mapped, never copied. A span of `c` bytes yields at most `c / 6`
//! rows (the shortest row is `0 0 0\n`), so its batch holds at most
//! `41 * c / 6` bytes (24 position + 12 normal + 1 flag + 4 colour per row)
//! plus vector slack; capacity is reserved from the sampled mean row length,
//! not from any count in the file. Threads: `open` and `chunks` run on the
//! caller's thread (`chunks` counts newlines at memory speed, to give each
//! span its first line number); `parse` is reentrant and runs on any number
//! of pipeline workers at once.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::error::{show_bytes, Error, Location, Result};
use crate::pipeline::mmap::MappedFile;
use crate::scan::{
    Batch, ChunkSpan, ElementInfo, Encoding, NormalSource, OpenOptions, PointBatch, ScanInfo,
    ScanSource,
};

mod detect;
use detect::{common_width, detect_layout, detect_scale, read_preamble, take_sample, Preamble};

/// Data rows looked at to detect the column layout and colour scale.
pub const SAMPLE_ROWS: usize = 1000;

/// A normal column triple is taken for a unit normal when its length is
/// within this of 1. Normals printed with two decimals are off by at most
/// `0.005 * sqrt(3) = 0.0087` in length, so this accepts them, while a
/// random colour triple in 0..1 has unit length within 0.01 only about 1% of
/// the time, so a sample of many rows is never mistaken for normals.
pub const UNIT_TOLERANCE: f64 = 0.01;

const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// The shortest possible data row, `0 0 0\n`, in bytes.
const MIN_ROW_BYTES: u64 = 6;

/// Tokens looked at per sampled row; a row with more is reported as such.
const MAX_SAMPLE_TOKENS: usize = 64;

/// One column of a text row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Column {
    X,
    Y,
    Z,
    Nx,
    Ny,
    Nz,
    R,
    G,
    B,
    A,
    /// Intensity (e.g. Leica PTS's -2048..2047): read and checked to be a
    /// number, but not kept, since a [`PointBatch`] has no intensity slot.
    I,
    /// Ignored: the token only has to be present.
    Skip,
}

impl Column {
    /// Every column, in the order of their slots in a row buffer.
    const ALL: [Column; 12] = [
        Column::X,
        Column::Y,
        Column::Z,
        Column::Nx,
        Column::Ny,
        Column::Nz,
        Column::R,
        Column::G,
        Column::B,
        Column::A,
        Column::I,
        Column::Skip,
    ];

    /// The name used by `--columns` and in [`ScanInfo::layout`].
    pub fn name(self) -> &'static str {
        match self {
            Column::X => "x",
            Column::Y => "y",
            Column::Z => "z",
            Column::Nx => "nx",
            Column::Ny => "ny",
            Column::Nz => "nz",
            Column::R => "r",
            Column::G => "g",
            Column::B => "b",
            Column::A => "a",
            Column::I => "i",
            Column::Skip => "_",
        }
    }

    /// Case-insensitive; `skip` is another name for `_`.
    pub fn from_name(name: &str) -> Option<Column> {
        let lower = name.to_ascii_lowercase();
        if lower == "skip" {
            return Some(Column::Skip);
        }
        Column::ALL.iter().copied().find(|c| c.name() == lower)
    }

    /// Slot in the per-row value buffer.
    fn slot(self) -> usize {
        self as usize
    }
}

/// The meaning of each column of a text row, e.g. `x,y,z,nx,ny,nz`.
///
/// Valid layouts name `x`, `y` and `z` once each; `nx,ny,nz` all or none;
/// `r,g,b` all or none; `a` only with `r,g,b`; `i` at most once; `_` (or
/// `skip`) any number of times. Columns after the last named one are
/// ignored, so `x,y,z` reads the positions of any row of three or more
/// numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    columns: Vec<Column>,
}

impl Layout {
    /// Builds a layout from columns, checking the rules above.
    pub fn new(columns: Vec<Column>) -> std::result::Result<Layout, String> {
        let count = |c: Column| columns.iter().filter(|&&k| k == c).count();
        for c in Column::ALL {
            if c != Column::Skip && count(c) > 1 {
                return Err(format!("column {:?} is named {} times", c.name(), count(c)));
            }
        }
        for c in [Column::X, Column::Y, Column::Z] {
            if count(c) == 0 {
                return Err(format!(
                    "column {:?} is missing (x, y and z are required)",
                    c.name()
                ));
            }
        }
        let normals = count(Column::Nx) + count(Column::Ny) + count(Column::Nz);
        if normals != 0 && normals != 3 {
            return Err("nx, ny and nz must be named together".into());
        }
        let rgb = count(Column::R) + count(Column::G) + count(Column::B);
        if rgb != 0 && rgb != 3 {
            return Err("r, g and b must be named together".into());
        }
        if count(Column::A) == 1 && rgb == 0 {
            return Err("a (alpha) needs r, g and b".into());
        }
        Ok(Layout { columns })
    }

    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    pub fn has_normals(&self) -> bool {
        self.columns.contains(&Column::Nx)
    }

    pub fn has_colors(&self) -> bool {
        self.columns.contains(&Column::R)
    }

    fn has_alpha(&self) -> bool {
        self.columns.contains(&Column::A)
    }

    /// Index of each colour column present, for the scale detection.
    fn color_columns(&self) -> Vec<usize> {
        let is_color = |c: &Column| matches!(c, Column::R | Column::G | Column::B | Column::A);
        (0..self.columns.len())
            .filter(|&k| self.columns.get(k).is_some_and(is_color))
            .collect()
    }

    fn from_names(names: &[&str]) -> Layout {
        Layout {
            columns: names.iter().filter_map(|n| Column::from_name(n)).collect(),
        }
    }
}

impl FromStr for Layout {
    type Err = Error;

    /// Parses `--columns` syntax: names separated by commas (spaces around
    /// them are ignored).
    fn from_str(s: &str) -> Result<Layout> {
        let bad = |why: String| {
            Error::Invalid(format!(
                "--columns {s:?}: {why}; expected comma-separated names from \
                 x,y,z,nx,ny,nz,r,g,b,a,i and _ (or skip) to ignore a column"
            ))
        };
        let mut columns = Vec::new();
        for (k, name) in s.split(',').map(str::trim).enumerate() {
            match Column::from_name(name) {
                Some(c) => columns.push(c),
                None if name.is_empty() => return Err(bad(format!("column {} is empty", k + 1))),
                None => {
                    return Err(bad(format!(
                        "unknown column name {name:?} at position {}",
                        k + 1
                    )))
                }
            }
        }
        Layout::new(columns).map_err(bad)
    }
}

impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.columns.iter().map(|c| c.name()).collect();
        f.write_str(&names.join(","))
    }
}

/// How colour numbers map to 8 bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorScale {
    /// 0..255 (integers or floats such as CloudCompare's `117.0`), rounded.
    Byte,
    /// 0..1 floats, multiplied by 255 and rounded.
    Unit,
}

/// An opened text point file.
pub struct XyzSource {
    map: MappedFile,
    info: ScanInfo,
    layout: Layout,
    scale: ColorScale,
    pre: Preamble,
    /// Row-buffer slot of each column, in column order.
    slots: Vec<usize>,
    /// Mean bytes per line in the sample, for reserving batch capacity.
    mean_line_bytes: u64,
}

impl XyzSource {
    pub fn open(path: &Path, opts: &OpenOptions) -> Result<Self> {
        Self::from_map(MappedFile::open(path)?, opts)
    }

    /// Reads text rows held in memory; `name` is used in messages and, by
    /// its extension, in detection (`.pts`).
    pub fn from_bytes(
        name: impl Into<PathBuf>,
        bytes: Vec<u8>,
        opts: &OpenOptions,
    ) -> Result<Self> {
        Self::from_map(MappedFile::from_vec(name, bytes), opts)
    }

    fn from_map(map: MappedFile, opts: &OpenOptions) -> Result<Self> {
        let path = map.path().to_path_buf();
        let bytes = map.bytes();
        let pre = read_preamble(bytes);
        let sample = take_sample(bytes, &pre);
        let override_layout = match &opts.columns {
            Some(c) => Some(c.parse::<Layout>()?),
            None => None,
        };
        let header_layout = pre
            .header
            .as_ref()
            .and_then(|h| h.join(",").parse::<Layout>().ok());
        let layout_given = override_layout.or(header_layout);
        // Rows that can be read: all tokens numbers for detection, the
        // named columns numbers for a given layout.
        let readable = |row: &Vec<f64>| match &layout_given {
            Some(l) => l
                .columns
                .iter()
                .zip(row)
                .all(|(c, v)| *c == Column::Skip || v.is_finite()),
            None => row.len() >= 3 && row.iter().all(|v| v.is_finite()),
        };
        let width = common_width(&sample, layout_given.is_none());
        if !sample.rows.iter().any(readable) || width == 0 {
            let found = if bytes.is_empty() {
                "an empty file".to_string()
            } else if pre.data_start >= bytes.len() as u64 {
                "only comments, blank lines and at most a count or header line".to_string()
            } else {
                let line = first_data_line(bytes, pre.data_start);
                format!(
                    "no row of numbers in the first {} lines; first row {}",
                    sample.lines,
                    show_bytes(line, 60)
                )
            };
            return Err(Error::parse(
                &path,
                Location::Line(pre.data_line.max(1)),
                "rows of at least three numbers (x y z ...)",
                found,
            ));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        // CR-only line endings (classic Mac OS) make the whole file one
        // line of many columns, which detection then misjudges ("more than
        // 64 columns"): say what it is. A CR anywhere but at the end of
        // the first data line is one.
        if let Some((line, at, text)) = lines_from(bytes, pre.data_start, pre.data_line).next() {
            let text = text.strip_suffix(b"\r").unwrap_or(text);
            if let Some(i) = memchr::memchr(b'\r', text) {
                return Err(Error::parse(
                    &path,
                    Location::LineAt {
                        line,
                        byte: at + i as u64,
                    },
                    "lines ending in LF or CRLF",
                    "a CR alone (classic Mac OS line endings): convert them, e.g. \
                     tr '\\r' '\\n' < in > out"
                        .to_string(),
                ));
            }
        }
        let layout = match layout_given {
            Some(l) => {
                if l.columns.len() > width {
                    return Err(Error::parse(
                        &path,
                        Location::Line(pre.data_line),
                        format!("rows of {} columns for layout {l}", l.columns.len()),
                        format!("rows of {width} columns"),
                    ));
                }
                l
            }
            None => {
                detect_layout(&sample, width, ext == "pts").map_err(|why| Error::Unsupported {
                    path: path.clone(),
                    at: Location::Line(pre.data_line),
                    what: format!("{why}; name the columns with --columns (e.g. x,y,z,r,g,b)"),
                })?
            }
        };
        let scale = detect_scale(&sample, &layout);
        let slots = layout.columns.iter().map(|c| c.slot()).collect();
        let mut comments = pre.comments.clone();
        if let Some(n) = pre.pts_count {
            comments.push(format!("PTS count line: {n}"));
        }
        if let Some(h) = &pre.header {
            comments.push(format!("header line: {}", h.join(" ")));
        }
        let data_bytes = (bytes.len() as u64).saturating_sub(pre.data_start);
        // A count is only reported where the data could hold that many rows.
        let declared_points = pre.pts_count.filter(|&n| n <= data_bytes / MIN_ROW_BYTES);
        let info = ScanInfo {
            path: path.clone(),
            encoding: Encoding::Text,
            file_bytes: bytes.len() as u64,
            elements: vec![ElementInfo {
                name: "vertex".into(),
                // Text rows are not counted before reading: 0 unless a
                // PTS count line declared them.
                count: declared_points.unwrap_or(0),
                properties: layout
                    .columns
                    .iter()
                    .map(|c| match c {
                        Column::Skip => "skip _".to_string(),
                        c => format!("double {}", c.name()),
                    })
                    .collect(),
            }],
            declared_points,
            declared_faces: None,
            has_normals: layout.has_normals(),
            has_colors: layout.has_colors(),
            layout: layout.to_string(),
            comments,
            members: Vec::new(),
        };
        let mean_line_bytes = (sample.bytes / sample.lines.max(1)).max(MIN_ROW_BYTES);
        Ok(XyzSource {
            map,
            info,
            layout,
            scale,
            pre,
            slots,
            mean_line_bytes,
        })
    }

    /// The column layout in use (detected or given).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The colour scale detected from the sample (see the module docs).
    pub fn color_scale(&self) -> ColorScale {
        self.scale
    }

    /// Parses the rows of `bytes`, whose first line is line `first_line`
    /// at file offset `base`.
    fn parse_rows(&self, bytes: &[u8], base: u64, first_line: u64, first_row: u64) -> PointBatch {
        let reserve = (bytes.len() as u64 / self.mean_line_bytes + 16) as usize;
        let normals = self.layout.has_normals();
        let colors = self.layout.has_colors();
        let alpha = self.layout.has_alpha();
        let color_mul = match self.scale {
            ColorScale::Byte => 1.0,
            ColorScale::Unit => 255.0,
        };
        let mut out = PointBatch {
            first_row,
            positions: Vec::with_capacity(reserve),
            ..PointBatch::default()
        };
        if normals {
            out.normals.reserve(reserve);
            out.normal_source.reserve(reserve);
        }
        if colors {
            out.colors.reserve(reserve);
        }
        let n = bytes.len();
        let mut p = 0usize;
        let mut line = first_line;
        let mut vals = [0f64; Column::ALL.len()];
        while p < n {
            let line_start = p;
            let outcome = parse_row(bytes, &mut p, &self.slots, &mut vals);
            // `p` is now at the '\n' ending the row, or at the end.
            let reject = match outcome {
                Row::Empty => None,
                Row::Short => Some(&mut out.rejects.short_rows),
                Row::BadNumber => Some(&mut out.rejects.bad_numbers),
                Row::Values => {
                    let pos = [vals[0], vals[1], vals[2]];
                    if pos.iter().any(|v| v.is_nan()) {
                        Some(&mut out.rejects.nan)
                    } else if pos.iter().any(|v| v.is_infinite()) {
                        Some(&mut out.rejects.inf)
                    } else {
                        out.positions.push(pos);
                        if normals {
                            let nrm = [vals[3] as f32, vals[4] as f32, vals[5] as f32];
                            let len = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
                            if len.is_finite() && len > 0.0 {
                                out.normals.push([nrm[0] / len, nrm[1] / len, nrm[2] / len]);
                                out.normal_source.push(NormalSource::Measured);
                            } else {
                                out.rejects.bad_normals += 1;
                                out.normals.push([0.0; 3]);
                                out.normal_source.push(NormalSource::None);
                            }
                        }
                        if colors {
                            // `as u8` saturates, and maps NaN to 0.
                            let c = |v: f64| (v * color_mul).round() as u8;
                            let a = if alpha { c(vals[9]) } else { 255 };
                            out.colors.push([c(vals[6]), c(vals[7]), c(vals[8]), a]);
                        }
                        None
                    }
                }
            };
            if let Some(counter) = reject {
                *counter += 1;
                if out.first_reject.is_none() {
                    out.first_reject = Some(Location::LineAt {
                        line,
                        byte: base + line_start as u64,
                    });
                }
            }
            p += 1;
            line += 1;
        }
        out
    }
}

/// What one row turned out to be.
enum Row {
    /// Blank or comment only: not a data row.
    Empty,
    Short,
    BadNumber,
    /// Every column of the layout was read into the value buffer.
    Values,
}

/// Separators between tokens. `\r` counts as one so that CRLF needs no
/// special case.
#[inline(always)]
fn is_sep(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b',' | b'\r')
}

/// Does a comment start at `p`?
#[inline(always)]
fn comment_at(s: &[u8], p: usize) -> bool {
    match s.get(p) {
        Some(b'#') => true,
        Some(b'/') => s.get(p + 1) == Some(&b'/'),
        _ => false,
    }
}

/// Does a token end at `p` (end of data, a separator, a newline or a
/// comment)?
#[inline(always)]
fn token_ends_at(s: &[u8], p: usize) -> bool {
    match s.get(p) {
        None => true,
        Some(&b) => is_sep(b) || b == b'\n' || comment_at(s, p),
    }
}

/// Moves `p` to the '\n' that ends its line, or to the end of `s`.
#[inline(always)]
fn skip_line(s: &[u8], p: &mut usize) {
    let rest = s.get(*p..).unwrap_or_default();
    *p += memchr::memchr(b'\n', rest).unwrap_or(rest.len());
}

/// Reads one row starting at `*p` into `vals` (by column slot), leaving `*p`
/// at the row's '\n' (or the end of `s`). This is the hot loop: no
/// allocation, one pass over the bytes, numbers parsed in place.
#[inline]
fn parse_row(s: &[u8], p: &mut usize, slots: &[usize], vals: &mut [f64; 12]) -> Row {
    let n = s.len();
    let mut first = true;
    for &slot in slots {
        while *p < n && is_sep(s[*p]) {
            *p += 1;
        }
        if *p >= n || s[*p] == b'\n' || comment_at(s, *p) {
            skip_line(s, p);
            return if first { Row::Empty } else { Row::Short };
        }
        first = false;
        if slot == Column::Skip.slot() {
            while !token_ends_at(s, *p) {
                *p += 1;
            }
            continue;
        }
        match fast_float2::parse_partial::<f64, _>(&s[*p..]) {
            Ok((v, used)) if token_ends_at(s, *p + used) => {
                *p += used;
                if let Some(dst) = vals.get_mut(slot) {
                    *dst = v;
                }
            }
            _ => {
                skip_line(s, p);
                return Row::BadNumber;
            }
        }
    }
    // Extra columns and trailing comments are ignored; the common case is
    // an immediate "\n" or "\r\n".
    while *p < n && is_sep(s[*p]) {
        *p += 1;
    }
    if *p < n && s[*p] != b'\n' {
        skip_line(s, p);
    }
    Row::Values
}

/// Splits one line (no '\n') into tokens, stopping at a comment.
/// At most `MAX_SAMPLE_TOKENS + 1` tokens are returned, so that a hostile
/// megabyte-long line costs no more memory than a normal one.
fn tokens(line: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut p = 0;
    while out.len() <= MAX_SAMPLE_TOKENS {
        while p < line.len() && is_sep(line[p]) {
            p += 1;
        }
        if p >= line.len() || comment_at(line, p) {
            return out;
        }
        let start = p;
        while !token_ends_at(line, p) {
            p += 1;
        }
        out.push(line.get(start..p).unwrap_or_default());
    }
    out
}

/// Iterates `(line_number, byte_offset, line)` from `start`, lines without
/// their '\n'.
fn lines_from(
    bytes: &[u8],
    start: u64,
    first_line: u64,
) -> impl Iterator<Item = (u64, u64, &[u8])> {
    let mut p = start as usize;
    let mut line = first_line;
    std::iter::from_fn(move || {
        let rest = bytes.get(p..).filter(|r| !r.is_empty())?;
        let len = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        let item = (line, p as u64, rest.get(..len).unwrap_or_default());
        p += len + 1;
        line += 1;
        Some(item)
    })
}

fn first_data_line(bytes: &[u8], start: u64) -> &[u8] {
    lines_from(bytes, start, 1)
        .map(|(_, _, l)| l)
        .find(|l| !tokens(l).is_empty())
        .unwrap_or_default()
}

/// Cuts `bytes[start..]` at line ends into spans of about `target` bytes.
struct LineChunks<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: u64,
    /// Lines before `pos` since the data start: the span's `first_record`.
    record: u64,
    target: usize,
}

impl Iterator for LineChunks<'_> {
    type Item = Result<ChunkSpan>;

    fn next(&mut self) -> Option<Result<ChunkSpan>> {
        let rest = self.bytes.get(self.pos..).filter(|r| !r.is_empty())?;
        // Cut after the first '\n' at or after `target - 1`, so that a span
        // ending exactly on a line end does not swallow the next line.
        let from = self.target.max(1) - 1;
        let len = match rest.get(from..) {
            Some(tail) => memchr::memchr(b'\n', tail).map_or(rest.len(), |i| from + i + 1),
            None => rest.len(),
        };
        let piece = rest.get(..len).unwrap_or_default();
        // Auto-vectorises; this is the producer's whole per-byte work.
        let newlines = piece.iter().filter(|&&b| b == b'\n').count() as u64;
        let lines = newlines + u64::from(piece.last() != Some(&b'\n'));
        let span = ChunkSpan {
            member: 0,
            element: 0,
            first_record: self.record,
            records: lines,
            bytes: self.pos as u64..(self.pos + len) as u64,
            first_line: self.line,
        };
        self.pos += len;
        self.line += lines;
        self.record += lines;
        Some(Ok(span))
    }
}

impl ScanSource for XyzSource {
    fn info(&self) -> &ScanInfo {
        &self.info
    }

    /// Spans of whole lines. For text a span's records are its *lines*
    /// (blank and comment lines included): the number of data rows before a
    /// span is not known until the rows before it are parsed, and spans are
    /// parsed out of order. [`PointBatch::first_row`] is accordingly the
    /// 0-based data-line index of the span's first line; text has no faces
    /// that refer to rows.
    fn chunks(
        &self,
        target_bytes: usize,
    ) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
        Box::new(LineChunks {
            bytes: self.map.bytes(),
            pos: self.pre.data_start as usize,
            line: self.pre.data_line,
            record: 0,
            target: target_bytes,
        })
    }

    fn parse(&self, span: &ChunkSpan) -> Result<Batch> {
        let bytes = self.map.bytes();
        let piece = usize::try_from(span.bytes.start)
            .ok()
            .zip(usize::try_from(span.bytes.end).ok())
            .and_then(|(a, b)| bytes.get(a..b))
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: span {:?} lies outside the file's {} bytes",
                    self.info.path.display(),
                    span.bytes,
                    bytes.len()
                ))
            })?;
        Ok(Batch::Points(self.parse_rows(
            piece,
            span.bytes.start,
            span.first_line,
            span.first_record,
        )))
    }

    fn release(&self, _member: usize, offset: u64) {
        self.map.release(offset);
    }

    fn check_intact(&self) -> Result<()> {
        self.map.check_intact()
    }
}

#[cfg(test)]
mod tests;
