//! The two binary encodings: scalars, record walking, vertex and face spans.
//!
//! Input: the file's bytes and a span (byte range and record count). Output:
//! decoded rows (into [`Rows`]) or index lists (into a callback), or the end
//! offset of a run of records (for cutting spans). Memory: nothing beyond
//! the output and one scratch index list reused across records. Runs on the
//! pipeline's producer (walking) and its workers (parsing), concurrently on
//! disjoint spans.
//!
//! `BE` selects big-endian decoding at compile time, so the per-record
//! loops carry no endianness test. Fixed-size records (no list property)
//! are decoded with precomputed field offsets; records with lists are walked
//! property by property, every list's length checked against the bytes left
//! before it is skipped or read.

use super::header::{Property, PropertyKind, ScalarType};
use super::vertex::{color_of, Rows, VertexLayout, MEASURED, SLOTS, SOURCE};
use crate::error::Location;
use crate::scan::fixed::{Field, FixedLayout};

#[inline(always)]
pub(crate) fn arr<const N: usize>(b: &[u8], off: usize) -> Option<[u8; N]> {
    b.get(off..off.checked_add(N)?)?.try_into().ok()
}

macro_rules! num {
    ($t:ty, $b:expr, $off:expr) => {{
        let a = arr::<{ std::mem::size_of::<$t>() }>($b, $off)?;
        if BE {
            <$t>::from_be_bytes(a)
        } else {
            <$t>::from_le_bytes(a)
        }
    }};
}

/// The scalar of type `ty` at `b[off..]`, or `None` past the end of `b`.
#[inline(always)]
pub fn read<const BE: bool>(ty: ScalarType, b: &[u8], off: usize) -> Option<f64> {
    Some(match ty {
        ScalarType::I8 => num!(i8, b, off) as f64,
        ScalarType::U8 => num!(u8, b, off) as f64,
        ScalarType::I16 => num!(i16, b, off) as f64,
        ScalarType::U16 => num!(u16, b, off) as f64,
        ScalarType::I32 => num!(i32, b, off) as f64,
        ScalarType::U32 => num!(u32, b, off) as f64,
        ScalarType::F32 => num!(f32, b, off) as f64,
        ScalarType::F64 => num!(f64, b, off),
    })
}

/// An integer scalar (list counts, vertex indices). Float types are refused
/// for these when the source is opened; here they read as `None`.
#[inline(always)]
pub fn read_int<const BE: bool>(ty: ScalarType, b: &[u8], off: usize) -> Option<i64> {
    Some(match ty {
        ScalarType::I8 => num!(i8, b, off) as i64,
        ScalarType::U8 => num!(u8, b, off) as i64,
        ScalarType::I16 => num!(i16, b, off) as i64,
        ScalarType::U16 => num!(u16, b, off) as i64,
        ScalarType::I32 => num!(i32, b, off) as i64,
        ScalarType::U32 => num!(u32, b, off) as i64,
        ScalarType::F32 | ScalarType::F64 => return None,
    })
}

/// A structural fault in binary data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// A record needs `needed` bytes at `at`, only `left` remain.
    Past { at: u64, needed: u64, left: u64 },
    /// A list count is negative.
    NegativeCount { at: u64, count: i64 },
}

/// Where the list that starts at `pos` ends, and its item count.
#[inline]
fn list_end<const BE: bool>(
    b: &[u8],
    pos: usize,
    count: ScalarType,
    item: ScalarType,
) -> Result<(usize, usize), Fault> {
    let past = |needed: u64| Fault::Past {
        at: pos as u64,
        needed,
        left: b.len().saturating_sub(pos) as u64,
    };
    let n = read_int::<BE>(count, b, pos).ok_or_else(|| past(count.size() as u64))?;
    if n < 0 {
        return Err(Fault::NegativeCount {
            at: pos as u64,
            count: n,
        });
    }
    // n < 2^32 and item size <= 8: no overflow in u64.
    let needed = count.size() as u64 + n as u64 * item.size() as u64;
    let end = pos as u64 + needed;
    if end > b.len() as u64 {
        return Err(past(needed));
    }
    Ok((end as usize, n as usize))
}

/// The end of the record that starts at `pos` (bytes past `b.len()` are
/// missing).
#[inline]
pub fn record_end<const BE: bool>(
    b: &[u8],
    mut pos: usize,
    props: &[Property],
) -> Result<usize, Fault> {
    for p in props {
        match p.kind {
            PropertyKind::Scalar(t) => {
                let end = pos + t.size();
                if end > b.len() {
                    return Err(Fault::Past {
                        at: pos as u64,
                        needed: t.size() as u64,
                        left: b.len().saturating_sub(pos) as u64,
                    });
                }
                pos = end;
            }
            PropertyKind::List { count, item } => pos = list_end::<BE>(b, pos, count, item)?.0,
        }
    }
    Ok(pos)
}

/// Decodes `data` (whole fixed-size records starting at file offset `base`)
/// into `rows`.
pub fn vertices_fixed<const BE: bool>(data: &[u8], base: u64, fl: &FixedLayout, rows: &mut Rows) {
    let field = |f: &Field, rec: &[u8]| read::<BE>(f.ty, rec, f.offset).unwrap_or(0.0);
    let first = rows.batch.first_row;
    // Fields were placed inside the record when the layout was built, so
    // `field` never falls back to 0.
    for (k, rec) in data.chunks_exact(fl.size).enumerate() {
        let p = [
            field(&fl.pos[0], rec),
            field(&fl.pos[1], rec),
            field(&fl.pos[2], rec),
        ];
        let n = match &fl.normal {
            Some(nf) => [field(&nf[0], rec), field(&nf[1], rec), field(&nf[2], rec)],
            None => [0.0; 3],
        };
        let c = match &fl.color {
            Some((cf, alpha)) => {
                let t = |f: &Field| super::vertex::channel(field(f, rec), f.ty);
                [
                    t(&cf[0]),
                    t(&cf[1]),
                    t(&cf[2]),
                    alpha.as_ref().map_or(255, t),
                ]
            }
            None => [0; 4],
        };
        let code = fl.source.as_ref().map_or(MEASURED, |f| field(f, rec));
        rows.push(p, n, code, c, first + k as u64, || {
            Location::Byte(base + (k * fl.size) as u64)
        });
    }
}

/// Decodes `records` records with list properties from `b[pos..]` into
/// `rows`; returns the end offset.
pub fn vertices_walked<const BE: bool>(
    b: &[u8],
    mut pos: usize,
    records: u64,
    layout: &VertexLayout,
    rows: &mut Rows,
) -> Result<usize, Fault> {
    let mut vals = [0.0f64; SLOTS];
    vals[SOURCE] = MEASURED;
    for r in 0..records {
        let start = pos;
        for &(kind, slot) in &layout.props {
            match kind {
                PropertyKind::Scalar(t) => {
                    let v = read::<BE>(t, b, pos).ok_or(Fault::Past {
                        at: pos as u64,
                        needed: t.size() as u64,
                        left: b.len().saturating_sub(pos) as u64,
                    })?;
                    if let Some(dst) = slot.and_then(|s| vals.get_mut(s)) {
                        *dst = v;
                    }
                    pos += t.size();
                }
                PropertyKind::List { count, item } => pos = list_end::<BE>(b, pos, count, item)?.0,
            }
        }
        let row = rows.batch.first_row + r;
        rows.push(
            [vals[0], vals[1], vals[2]],
            [vals[3], vals[4], vals[5]],
            vals[SOURCE],
            color_of(&vals, layout),
            row,
            || Location::Byte(start as u64),
        );
    }
    Ok(pos)
}

/// Reads `records` records from `b[pos..]`, handing the items of list
/// property `list` of each (as integers) to `each(record, offset, items)`;
/// returns the end offset.
pub fn lists<const BE: bool>(
    b: &[u8],
    mut pos: usize,
    records: u64,
    props: &[Property],
    list: usize,
    mut each: impl FnMut(u64, u64, &[i64]),
) -> Result<usize, Fault> {
    let mut items: Vec<i64> = Vec::new();
    for r in 0..records {
        let start = pos;
        for (i, p) in props.iter().enumerate() {
            match p.kind {
                PropertyKind::Scalar(t) => {
                    if pos + t.size() > b.len() {
                        return Err(Fault::Past {
                            at: pos as u64,
                            needed: t.size() as u64,
                            left: b.len().saturating_sub(pos) as u64,
                        });
                    }
                    pos += t.size();
                }
                PropertyKind::List { count, item } => {
                    let (end, n) = list_end::<BE>(b, pos, count, item)?;
                    if i == list {
                        items.clear();
                        let mut at = pos + count.size();
                        for _ in 0..n {
                            items.push(read_int::<BE>(item, b, at).unwrap_or(-1));
                            at += item.size();
                        }
                    }
                    pos = end;
                }
            }
        }
        each(r, start as u64, &items);
    }
    Ok(pos)
}
