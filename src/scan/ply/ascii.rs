//! The `ascii` encoding: lines, tokens, vertex and list spans.
//!
//! Input: a span's bytes, which hold exactly its records, one per line
//! (ivga's rule for ASCII PLY: every record is one line, ended by LF or
//! CRLF, the file's last line possibly unterminated; values are separated by
//! runs of spaces or tabs, and leading or trailing blanks are ignored).
//! Output: decoded rows (into [`Rows`]) or index lists (into a callback).
//! Memory: the output plus one reused index list. Runs on pipeline workers,
//! concurrently on disjoint spans.
//!
//! Numbers are read with `fast_float2::parse_partial` (correctly rounded, so
//! text and binary files of the same `float` data agree bit for bit once
//! rounded to the declared type). Damage within a vertex row (too few values,
//! a token that is not a number) drops the row and counts it in
//! [`crate::scan::Rejects`]; a row with more values than the header
//! declares, a blank line inside an element, or any damage in a list element
//! (faces) is an error naming the line, since it means the header does not
//! describe the data.

use super::header::{Property, PropertyKind};
use super::vertex::{as_declared, color_of, Drop, Rows, VertexLayout, MEASURED, SLOTS, SOURCE};
use crate::error::{show_bytes, Location};

/// A structural fault in ASCII data, located by line and byte.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fault {
    pub line: u64,
    pub byte: u64,
    pub expected: String,
    pub found: String,
}

#[inline(always)]
fn is_blank(c: u8) -> bool {
    c == b' ' || c == b'\t' || c == b'\r'
}

#[inline(always)]
fn skip_blanks(b: &[u8], mut i: usize) -> usize {
    while b.get(i).is_some_and(|&c| is_blank(c)) {
        i += 1;
    }
    i
}

#[inline(always)]
fn skip_token(b: &[u8], mut i: usize) -> usize {
    while b.get(i).is_some_and(|&c| !is_blank(c)) {
        i += 1;
    }
    i
}

/// The number at `b[i..]` and the index after it; `Err(())` when the token
/// there is not a number.
#[inline(always)]
fn number(b: &[u8], i: usize) -> Result<(f64, usize), ()> {
    let rest = b.get(i..).unwrap_or_default();
    match fast_float2::parse_partial::<f64, _>(rest) {
        Ok((v, n)) if rest.get(n).is_none_or(|&c| is_blank(c)) => Ok((v, i + n)),
        _ => Err(()),
    }
}

/// A decimal integer at `b[i..]` (optional sign) and the index after it.
#[inline(always)]
fn integer(b: &[u8], mut i: usize) -> Result<(i64, usize), ()> {
    let neg = match b.get(i) {
        Some(b'-') => {
            i += 1;
            true
        }
        Some(b'+') => {
            i += 1;
            false
        }
        _ => false,
    };
    let start = i;
    let mut v: i64 = 0;
    while let Some(&c) = b.get(i) {
        if !c.is_ascii_digit() {
            break;
        }
        v = v
            .checked_mul(10)
            .and_then(|v| v.checked_add((c - b'0') as i64))
            .ok_or(())?;
        i += 1;
    }
    if i == start || b.get(i).is_some_and(|&c| !is_blank(c)) {
        return Err(());
    }
    Ok((if neg { -v } else { v }, i))
}

/// Iterates the lines of a span: (line without its LF, its offset in the
/// span).
fn lines(b: &[u8]) -> impl Iterator<Item = (&[u8], usize)> {
    let mut pos = 0usize;
    std::iter::from_fn(move || {
        if pos >= b.len() {
            return None;
        }
        let rest = b.get(pos..)?;
        let start = pos;
        let line = match memchr::memchr(b'\n', rest) {
            Some(i) => {
                pos += i + 1;
                rest.get(..i)?
            }
            None => {
                pos = b.len();
                rest
            }
        };
        Some((line, start))
    })
}

/// Decodes the vertex rows of a span (`base`: file offset of `b[0]`,
/// `first_line`: its line number) into `rows`.
pub fn vertices(
    b: &[u8],
    base: u64,
    first_line: u64,
    records: u64,
    layout: &VertexLayout,
    rows: &mut Rows,
) -> Result<(), Fault> {
    let mut vals = [0.0f64; SLOTS];
    vals[SOURCE] = MEASURED;
    let first = rows.batch.first_row;
    let mut line_no = first_line;
    let mut seen = 0u64;
    for (line, off) in lines(b) {
        let row = first + seen;
        let at = || Location::LineAt {
            line: line_no,
            byte: base + off as u64,
        };
        let fault = |expected: &str, found: String| Fault {
            line: line_no,
            byte: base + off as u64,
            expected: expected.into(),
            found,
        };
        let mut i = skip_blanks(line, 0);
        if i == line.len() {
            return Err(fault(
                "a vertex record (ivga reads one record per line)",
                "a blank line".into(),
            ));
        }
        let mut bad = None;
        'props: for &(kind, slot) in &layout.props {
            i = skip_blanks(line, i);
            if i >= line.len() {
                bad = Some(Drop::ShortRow);
                break;
            }
            match kind {
                PropertyKind::Scalar(t) => match slot {
                    Some(s) => match number(line, i) {
                        Ok((v, next)) => {
                            if let Some(d) = vals.get_mut(s) {
                                *d = as_declared(v, t);
                            }
                            i = next;
                        }
                        Err(()) => {
                            bad = Some(Drop::BadNumber);
                            break;
                        }
                    },
                    None => i = skip_token(line, i),
                },
                PropertyKind::List { .. } => {
                    let Ok((n, next)) = integer(line, i) else {
                        bad = Some(Drop::BadNumber);
                        break;
                    };
                    i = next;
                    for _ in 0..n.max(0) {
                        i = skip_blanks(line, i);
                        if i >= line.len() {
                            bad = Some(Drop::ShortRow);
                            break 'props;
                        }
                        i = skip_token(line, i);
                    }
                }
            }
        }
        if bad.is_none() {
            let rest = skip_blanks(line, i);
            if rest < line.len() {
                return Err(fault(
                    &format!("{} values (one vertex record per line)", layout.props.len()),
                    format!(
                        "more: {}",
                        show_bytes(line.get(rest..).unwrap_or_default(), 24)
                    ),
                ));
            }
        }
        match bad {
            None => {
                rows.push(
                    [vals[0], vals[1], vals[2]],
                    [vals[3], vals[4], vals[5]],
                    vals[SOURCE],
                    color_of(&vals, layout),
                    row,
                    at,
                );
            }
            Some(why) => rows.drop_row(why, row, at()),
        }
        line_no += 1;
        seen += 1;
    }
    if seen != records {
        return Err(Fault {
            line: line_no,
            byte: base + b.len() as u64,
            expected: format!("{records} vertex records in this span"),
            found: format!("{seen} lines"),
        });
    }
    Ok(())
}

/// Reads the records of a list element (faces, range grids) from a span,
/// handing the items of list property `list` of each record to
/// `each(record, location, items)`.
pub fn lists(
    b: &[u8],
    base: u64,
    first_line: u64,
    records: u64,
    props: &[Property],
    list: usize,
    mut each: impl FnMut(u64, Location, &[i64]),
) -> Result<(), Fault> {
    let mut items: Vec<i64> = Vec::new();
    let mut line_no = first_line;
    let mut seen = 0u64;
    for (line, off) in lines(b) {
        let fault = |expected: String, found: String| Fault {
            line: line_no,
            byte: base + off as u64,
            expected,
            found,
        };
        let mut i = skip_blanks(line, 0);
        if i == line.len() {
            return Err(fault(
                "a record (ivga reads one record per line)".into(),
                "a blank line".into(),
            ));
        }
        for (k, p) in props.iter().enumerate() {
            i = skip_blanks(line, i);
            let end_of_line = || {
                fault(
                    format!("property {} of the record", p.name),
                    "end of line".into(),
                )
            };
            if i >= line.len() {
                return Err(end_of_line());
            }
            match p.kind {
                PropertyKind::Scalar(t) => {
                    // Any number is accepted for a skipped scalar, whatever
                    // its declared type: only the index list is used.
                    i = number(line, i).map(|x| x.1).map_err(|()| {
                        fault(
                            format!("a {} for property {}", t.name(), p.name),
                            show_bytes(token(line, i), 24),
                        )
                    })?;
                }
                PropertyKind::List { count, item } => {
                    let (n, next) =
                        integer(line, i)
                            .ok()
                            .filter(|&(n, _)| n >= 0)
                            .ok_or_else(|| {
                                fault(
                                    format!(
                                        "a {} list count for property {}",
                                        count.name(),
                                        p.name
                                    ),
                                    show_bytes(token(line, i), 24),
                                )
                            })?;
                    i = next;
                    if k == list {
                        items.clear();
                    }
                    for _ in 0..n {
                        i = skip_blanks(line, i);
                        if i >= line.len() {
                            return Err(fault(
                                format!("{n} items in list {}", p.name),
                                "end of line".into(),
                            ));
                        }
                        if k == list {
                            let (v, next) = integer(line, i).map_err(|()| {
                                fault(
                                    format!("an integer ({}) in list {}", item.name(), p.name),
                                    show_bytes(token(line, i), 24),
                                )
                            })?;
                            items.push(v);
                            i = next;
                        } else {
                            i = skip_token(line, i);
                        }
                    }
                }
            }
        }
        let rest = skip_blanks(line, i);
        if rest < line.len() {
            return Err(fault(
                format!("{} properties (one record per line)", props.len()),
                format!(
                    "more: {}",
                    show_bytes(line.get(rest..).unwrap_or_default(), 24)
                ),
            ));
        }
        each(
            seen,
            Location::LineAt {
                line: line_no,
                byte: base + off as u64,
            },
            &items,
        );
        line_no += 1;
        seen += 1;
    }
    if seen != records {
        return Err(Fault {
            line: line_no,
            byte: base + b.len() as u64,
            expected: format!("{records} records in this span"),
            found: format!("{seen} lines"),
        });
    }
    Ok(())
}

fn token(b: &[u8], i: usize) -> &[u8] {
    b.get(i..skip_token(b, i)).unwrap_or_default()
}
