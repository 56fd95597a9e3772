//! The raw PLY header, as Greg Turk's PLY specification defines it.
//!
//! Input: the first bytes of a file. Output: a [`Header`] (format, elements
//! with their properties, comment and `obj_info` lines verbatim, and the
//! offset where the data begins). Memory: proportional to the header, which
//! is at most [`MAX_HEADER_BYTES`]; the scan for `end_header` never looks
//! further, so a huge binary file without a header fails at once. Runs on
//! the opening thread.
//!
//! Header lines end in `\n` or `\r\n`; words are separated by runs of spaces
//! or tabs, and leading or trailing blanks are ignored. Every byte of the
//! header must be printable ASCII, a tab, CR or LF (the spec's header is
//! ASCII text); anything else is an error naming its byte offset.
//!
//! One comment has a meaning: `comment ivga origin X Y Z`, which ivga's own
//! writers put in files whose positions are stored relative to an f64
//! origin ([`crate::scan::write::PlyLayout::origin`]). It is parsed here,
//! where its line is known, into [`Header::origin`]: three finite numbers,
//! then optional free words (the `.ivga` mesh export adds a note); a
//! malformed or second origin line is an error, since guessing would move
//! every point.

use std::path::Path;

use crate::error::{show_bytes, Error, Location, Result};

/// The longest header ivga reads before giving up on finding `end_header`.
pub const MAX_HEADER_BYTES: usize = 1 << 20;

/// The `format` line's first word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

/// The spec's scalar types, under either spelling (`uchar` / `uint8`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl ScalarType {
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => ScalarType::I8,
            "uchar" | "uint8" => ScalarType::U8,
            "short" | "int16" => ScalarType::I16,
            "ushort" | "uint16" => ScalarType::U16,
            "int" | "int32" => ScalarType::I32,
            "uint" | "uint32" => ScalarType::U32,
            "float" | "float32" => ScalarType::F32,
            "double" | "float64" => ScalarType::F64,
            _ => return None,
        })
    }

    /// Size in bytes in the binary encodings.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    pub fn is_integer(self) -> bool {
        !matches!(self, ScalarType::F32 | ScalarType::F64)
    }

    /// The spec's original spelling, for reports.
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::I8 => "char",
            ScalarType::U8 => "uchar",
            ScalarType::I16 => "short",
            ScalarType::U16 => "ushort",
            ScalarType::I32 => "int",
            ScalarType::U32 => "uint",
            ScalarType::F32 => "float",
            ScalarType::F64 => "double",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropertyKind {
    Scalar(ScalarType),
    /// `property list COUNT_TYPE ITEM_TYPE name`; the count type is an
    /// integer type (checked when the header is read).
    List {
        count: ScalarType,
        item: ScalarType,
    },
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Property {
    pub name: String,
    pub kind: PropertyKind,
}

impl Property {
    /// `type name` or `list count_type item_type name`, for reports.
    pub fn describe(&self) -> String {
        match self.kind {
            PropertyKind::Scalar(t) => format!("{} {}", t.name(), self.name),
            PropertyKind::List { count, item } => {
                format!("list {} {} {}", count.name(), item.name(), self.name)
            }
        }
    }
}

#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub count: u64,
    pub properties: Vec<Property>,
    /// Where the `element` line is, for errors about the element as a whole.
    pub at: Location,
}

impl Element {
    /// Bytes per record in the binary encodings when the element has no list
    /// property.
    pub fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .try_fold(0usize, |acc, p| match p.kind {
                PropertyKind::Scalar(t) => Some(acc + t.size()),
                PropertyKind::List { .. } => None,
            })
    }

    /// The fewest bytes one record can take: empty lists in binary, one
    /// digit and one separator per scalar or list count in ASCII.
    pub fn min_record_bytes(&self, format: Format) -> u64 {
        self.properties
            .iter()
            .map(|p| match (format, p.kind) {
                (Format::Ascii, _) => 2,
                (_, PropertyKind::Scalar(t)) => t.size() as u64,
                (_, PropertyKind::List { count, .. }) => count.size() as u64,
            })
            .sum()
    }

    pub fn property(&self, name: &str) -> Option<usize> {
        self.properties.iter().position(|p| p.name == name)
    }
}

#[derive(Debug, Clone)]
pub struct Header {
    pub format: Format,
    pub elements: Vec<Element>,
    /// `comment` and `obj_info` lines from their keyword to the end of the
    /// line, without the line terminator.
    pub comments: Vec<String>,
    /// The origin of a `comment ivga origin X Y Z` line, if any.
    pub origin: Option<[f64; 3]>,
    /// Offset of the first byte after the `end_header` line.
    pub data_start: u64,
    /// Number of header lines, `end_header` included; the data's first line
    /// is line `lines + 1`.
    pub lines: u64,
}

impl Header {
    /// The value of an `obj_info KEY VALUE` line.
    pub fn obj_info(&self, key: &str) -> Option<&str> {
        self.comments.iter().find_map(|c| {
            let mut w = c.split_ascii_whitespace();
            (w.next() == Some("obj_info") && w.next() == Some(key))
                .then(|| w.next())
                .flatten()
        })
    }
}

/// Reads the header at the start of `bytes`; `path` names the file in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Header> {
    let limit = bytes.len().min(MAX_HEADER_BYTES);
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut comments = Vec::new();
    let mut origin: Option<[f64; 3]> = None;
    let err = |line: u64, byte: usize, expected: &str, found: String| {
        Error::parse(
            path,
            Location::LineAt {
                line,
                byte: byte as u64,
            },
            expected,
            found,
        )
    };

    loop {
        if pos >= limit {
            let expected = if limit == MAX_HEADER_BYTES {
                "an end_header line within the first 1 MiB"
            } else {
                "an end_header line"
            };
            return Err(err(line_no + 1, pos, expected, "end of file".into()));
        }
        line_no += 1;
        let rest = &bytes[pos..limit];
        let (raw, next) = match memchr::memchr(b'\n', rest) {
            Some(i) => (&rest[..i], pos + i + 1),
            // A line cut by the limit is not a line to judge ("found
            // pro"): the header is too long for this reader.
            None if limit == MAX_HEADER_BYTES && bytes.len() > limit => {
                return Err(err(
                    line_no,
                    pos,
                    "an end_header line within the first 1 MiB (this reader's limit on PLY \
                     headers)",
                    format!("a header longer than {MAX_HEADER_BYTES} bytes"),
                ));
            }
            None => (rest, limit),
        };
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if let Some(bad) = raw
            .iter()
            .position(|&b| !(b == b'\t' || (0x20..0x7f).contains(&b)))
        {
            let what = if raw.get(bad) == Some(&b'\r') {
                "a header line ending in LF or CRLF (CR-only line endings are not PLY)"
            } else {
                "printable ASCII in the header"
            };
            return Err(Error::parse(
                path,
                Location::LineAt {
                    line: line_no,
                    byte: (pos + bad) as u64,
                },
                what,
                show_bytes(&raw[bad..], 16),
            ));
        }
        // Checked above: the line is ASCII, hence UTF-8.
        let text = std::str::from_utf8(raw)
            .unwrap_or_default()
            .trim_matches([' ', '\t']);
        let line_start = pos;
        pos = next;
        let mut words = text.split_ascii_whitespace();
        let keyword = words.next().unwrap_or("");

        if line_no == 1 {
            if text != "ply" {
                return Err(err(1, 0, "the magic line \"ply\"", show_bytes(raw, 32)));
            }
            continue;
        }
        if format.is_none() && !matches!(keyword, "format" | "comment" | "obj_info" | "") {
            return Err(err(
                line_no,
                line_start,
                "a format line",
                show_bytes(raw, 48),
            ));
        }
        match keyword {
            "" => {}
            "comment" | "obj_info" => {
                let mut rest = words.clone();
                if keyword == "comment"
                    && rest.next() == Some("ivga")
                    && rest.next() == Some("origin")
                {
                    let expected = "comment ivga origin X Y Z (three finite numbers)";
                    if origin.is_some() {
                        return Err(err(
                            line_no,
                            line_start,
                            "one ivga origin line",
                            "a second one".into(),
                        ));
                    }
                    let mut o = [0.0f64; 3];
                    for v in &mut o {
                        *v = rest
                            .next()
                            .and_then(|w| w.parse::<f64>().ok())
                            .filter(|v| v.is_finite())
                            .ok_or_else(|| {
                                err(line_no, line_start, expected, show_bytes(raw, 64))
                            })?;
                    }
                    origin = Some(o);
                }
                comments.push(text.to_string());
            }
            "format" => {
                if format.is_some() {
                    return Err(err(
                        line_no,
                        line_start,
                        "one format line",
                        "a second one".into(),
                    ));
                }
                let f = match words.next() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::BinaryLittleEndian,
                    Some("binary_big_endian") => Format::BinaryBigEndian,
                    other => {
                        return Err(err(
                            line_no,
                            line_start,
                            "format ascii, binary_little_endian or binary_big_endian",
                            format!("{:?}", other.unwrap_or("")),
                        ))
                    }
                };
                match words.next() {
                    Some("1.0") | Some("1") => {}
                    other => {
                        return Err(Error::Unsupported {
                            path: path.into(),
                            at: Location::Line(line_no),
                            what: format!("PLY version {:?} (ivga reads 1.0)", other.unwrap_or("")),
                        })
                    }
                }
                format = Some(f);
            }
            "element" => {
                let (Some(name), Some(count), None) = (words.next(), words.next(), words.next())
                else {
                    return Err(err(
                        line_no,
                        line_start,
                        "element NAME COUNT",
                        show_bytes(raw, 64),
                    ));
                };
                let Ok(count) = count.parse::<u64>() else {
                    return Err(err(
                        line_no,
                        line_start,
                        "an element count (a non-negative integer)",
                        format!("{count:?}"),
                    ));
                };
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                    at: Location::LineAt {
                        line: line_no,
                        byte: line_start as u64,
                    },
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(err(
                        line_no,
                        line_start,
                        "an element line before the first property",
                        show_bytes(raw, 64),
                    ));
                };
                let ty = |w: Option<&str>| -> Result<ScalarType> {
                    w.and_then(ScalarType::from_name).ok_or_else(|| {
                        err(
                            line_no,
                            line_start,
                            "a property type (char uchar short ushort int uint float double, \
                             or int8 .. float64)",
                            format!("{:?}", w.unwrap_or("")),
                        )
                    })
                };
                let first = words.next();
                let kind = if first == Some("list") {
                    let count = ty(words.next())?;
                    let item = ty(words.next())?;
                    if !count.is_integer() {
                        return Err(err(
                            line_no,
                            line_start,
                            "an integer list count type",
                            count.name().into(),
                        ));
                    }
                    PropertyKind::List { count, item }
                } else {
                    PropertyKind::Scalar(ty(first)?)
                };
                let (Some(name), None) = (words.next(), words.next()) else {
                    return Err(err(
                        line_no,
                        line_start,
                        "property TYPE NAME",
                        show_bytes(raw, 64),
                    ));
                };
                if element.property(name).is_some() {
                    return Err(err(
                        line_no,
                        line_start,
                        "property names unique within an element",
                        format!("a second {name:?}"),
                    ));
                }
                element.properties.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            "end_header" => {
                return Ok(Header {
                    // Checked before the loop ended: a format line precedes
                    // any other keyword.
                    format: format.unwrap_or(Format::Ascii),
                    elements,
                    comments,
                    origin,
                    data_start: pos as u64,
                    lines: line_no,
                });
            }
            _ => {
                return Err(err(
                    line_no,
                    line_start,
                    "a header keyword (format, comment, obj_info, element, property, end_header)",
                    show_bytes(raw, 48),
                ))
            }
        }
    }
}
