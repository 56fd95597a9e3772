//! Cutting a PLY file's data into spans, element by element.
//!
//! Input: the header and the file's bytes. Output: [`ChunkSpan`]s in file
//! order, each inside one element and holding whole records: fixed-size
//! binary records are cut arithmetically; binary elements with list
//! properties are walked record by record (reading only the list counts);
//! ASCII data is cut at line boundaries found with `memchr`, one record per
//! line (see [`super::ascii`]), so each span knows its first record and
//! first line. Elements whose spans are not wanted are walked past in one
//! step. After the last element, binary data must end exactly at the end of
//! the file and ASCII data may be followed only by blanks and blank lines.
//! Memory: constant. Runs on the pipeline's producer thread, concurrently
//! with workers parsing earlier spans.

use std::path::Path;

use super::binary::{self, Fault};
use super::header::{Element, Format};
use crate::error::{show_bytes, Error, Location, Result};
use crate::scan::ChunkSpan;

/// What the walker needs to know about a file.
#[derive(Clone, Copy)]
pub struct Data<'a> {
    pub path: &'a Path,
    pub bytes: &'a [u8],
    pub format: Format,
    pub elements: &'a [Element],
    /// Where the first element's data begins.
    pub start: usize,
    /// Line number of the data's first line (ASCII).
    pub first_line: u64,
}

/// Iterates the spans of the elements marked in `emit`.
pub struct Walker<'a> {
    data: Data<'a>,
    emit: &'a [bool],
    target: usize,
    element: usize,
    record: u64,
    pos: usize,
    line: u64,
    done: bool,
}

impl<'a> Walker<'a> {
    pub fn new(data: Data<'a>, emit: &'a [bool], target: usize) -> Self {
        Walker {
            data,
            emit,
            target: target.max(1),
            element: 0,
            record: 0,
            pos: data.start,
            line: data.first_line,
            done: false,
        }
    }

    fn binary_error(&self, e: &Element, fault: Fault) -> Error {
        match fault {
            Fault::Past { at, needed, left } => Error::parse(
                self.data.path,
                Location::Byte(at),
                format!(
                    "{needed} more bytes for element {} record {}",
                    e.name, self.record
                ),
                format!("{left} bytes before the end of the file (truncated?)"),
            ),
            Fault::NegativeCount { at, count } => Error::parse(
                self.data.path,
                Location::Byte(at),
                format!(
                    "a non-negative list count in element {} record {}",
                    e.name, self.record
                ),
                count.to_string(),
            ),
        }
    }

    /// The next run of records of element `e`, as (records, end offset).
    fn step(&mut self, e: &Element, target: usize) -> Result<(u64, usize)> {
        let left = e.count - self.record;
        let bytes = self.data.bytes;
        match (self.data.format, e.fixed_size()) {
            (Format::Ascii, _) => self.step_ascii(e, left, target),
            (_, Some(size)) => {
                let n = target
                    .checked_div(size)
                    .map_or(left, |per| left.min(per.max(1) as u64));
                let end = n as u128 * size as u128 + self.pos as u128;
                if end > bytes.len() as u128 {
                    return Err(self.binary_error(
                        e,
                        Fault::Past {
                            at: self.pos as u64,
                            needed: (end - self.pos as u128) as u64,
                            left: (bytes.len() - self.pos) as u64,
                        },
                    ));
                }
                Ok((n, end as usize))
            }
            (format, None) => {
                let big = format == Format::BinaryBigEndian;
                let mut pos = self.pos;
                let mut n = 0u64;
                while n < left && pos - self.pos < target {
                    let end = if big {
                        binary::record_end::<true>(bytes, pos, &e.properties)
                    } else {
                        binary::record_end::<false>(bytes, pos, &e.properties)
                    };
                    pos = end.map_err(|f| {
                        self.record += n;
                        self.binary_error(e, f)
                    })?;
                    n += 1;
                }
                Ok((n, pos))
            }
        }
    }

    fn step_ascii(&mut self, e: &Element, left: u64, target: usize) -> Result<(u64, usize)> {
        let bytes = self.data.bytes;
        let pos = self.pos;
        let window_end = pos.saturating_add(target).min(bytes.len());
        let window = bytes.get(pos..window_end).unwrap_or_default();
        let mut lines = 0u64;
        let mut after_last = pos;
        for i in memchr::memchr_iter(b'\n', window) {
            lines += 1;
            after_last = pos + i + 1;
            if lines == left {
                return Ok((left, after_last));
            }
        }
        let non_blank = |b: &[u8]| b.iter().any(|&c| !matches!(c, b' ' | b'\t' | b'\r'));
        if window_end == bytes.len() {
            // The file ends inside this window: an unterminated last line
            // counts as a record.
            let partial = non_blank(bytes.get(after_last..).unwrap_or_default());
            let found = lines + partial as u64;
            if found == left {
                return Ok((left, bytes.len()));
            }
            return Err(Error::parse(
                self.data.path,
                Location::LineAt {
                    line: self.line + found,
                    byte: bytes.len() as u64,
                },
                format!("{} records of element {} (one per line)", e.count, e.name),
                format!("end of file after {} (truncated?)", self.record + found),
            ));
        }
        // Extend to the end of the line that the window cuts.
        match memchr::memchr(b'\n', bytes.get(window_end..).unwrap_or_default()) {
            Some(i) => Ok((lines + 1, window_end + i + 1)),
            None if non_blank(bytes.get(after_last..).unwrap_or_default()) => {
                Ok((lines + 1, bytes.len()))
            }
            None if lines > 0 => Ok((lines, after_last)),
            None => Err(Error::parse(
                self.data.path,
                Location::LineAt {
                    line: self.line,
                    byte: bytes.len() as u64,
                },
                format!("{} records of element {} (one per line)", e.count, e.name),
                format!("end of file after {} (truncated?)", self.record),
            )),
        }
    }

    /// Checks what follows the last element.
    fn tail(&self) -> Result<()> {
        let bytes = self.data.bytes;
        let rest = bytes.get(self.pos..).unwrap_or_default();
        if self.data.format == Format::Ascii {
            if let Some(i) = rest.iter().position(|c| !c.is_ascii_whitespace()) {
                let line = self.line
                    + memchr::memchr_iter(b'\n', rest.get(..i).unwrap_or_default()).count() as u64;
                return Err(Error::parse(
                    self.data.path,
                    Location::LineAt {
                        line,
                        byte: (self.pos + i) as u64,
                    },
                    "the end of the data (every element declared in the header has been read)",
                    show_bytes(rest.get(i..).unwrap_or_default(), 32),
                ));
            }
        } else if !rest.is_empty() {
            return Err(Error::parse(
                self.data.path,
                Location::Byte(self.pos as u64),
                "the end of the file after the last element's data",
                format!("{} more bytes", rest.len()),
            ));
        }
        Ok(())
    }
}

impl Iterator for Walker<'_> {
    type Item = Result<ChunkSpan>;

    fn next(&mut self) -> Option<Self::Item> {
        let elements = self.data.elements;
        loop {
            if self.done {
                return None;
            }
            let Some(e) = elements.get(self.element) else {
                self.done = true;
                return self.tail().err().map(Err);
            };
            if self.record >= e.count {
                self.element += 1;
                self.record = 0;
                continue;
            }
            let emit = self.emit.get(self.element).copied().unwrap_or(false);
            let target = if emit { self.target } else { usize::MAX };
            match self.step(e, target) {
                Ok((records, end)) => {
                    let span = ChunkSpan {
                        member: 0,
                        element: self.element,
                        first_record: self.record,
                        records,
                        bytes: self.pos as u64..end as u64,
                        first_line: if self.data.format == Format::Ascii {
                            self.line
                        } else {
                            0
                        },
                    };
                    self.record += records;
                    self.pos = end;
                    if self.data.format == Format::Ascii {
                        self.line += records;
                    }
                    if emit {
                        return Some(Ok(span));
                    }
                }
                Err(err) => {
                    self.done = true;
                    return Some(Err(err));
                }
            }
        }
    }
}
