//! Layout detection of text point files: where the data rows start (a PTS
//! count line, a CSV header line, comments before them), a sample of the
//! first [`SAMPLE_ROWS`] rows, and the column layout and colour scale
//! decided from it (the rules are in the module documentation of
//! [`super`], "Detection"). Input: the mapped file's bytes; output: a
//! [`Preamble`], a [`Sample`], a [`Layout`] and a [`ColorScale`]. Memory:
//! the sample, at most `SAMPLE_ROWS x MAX_SAMPLE_TOKENS` values. No
//! threads.

use super::*;

/// Where the data rows start, after an optional count or header line.
#[derive(Debug, Clone, Default)]
pub(super) struct Preamble {
    /// Byte offset of the first data row's line.
    pub(super) data_start: u64,
    /// 1-based line number at `data_start`.
    pub(super) data_line: u64,
    /// The PTS count line's value.
    pub(super) pts_count: Option<u64>,
    /// A header line's tokens (none numeric).
    pub(super) header: Option<Vec<String>>,
    /// Full-line comments before the data, verbatim.
    pub(super) comments: Vec<String>,
}

/// What the first rows of a file look like.
#[derive(Debug, Default)]
pub(super) struct Sample {
    /// Every sampled data row's values (at most `MAX_SAMPLE_TOKENS`), NaN
    /// where a token is not a finite number ...
    pub(super) rows: Vec<Vec<f64>>,
    /// ... how many tokens each row had in full ...
    pub(super) widths: Vec<usize>,
    /// ... and whether all its values were finite numbers.
    pub(super) numeric: Vec<bool>,
    /// Bytes spanned by the sampled lines, for capacity estimates.
    pub(super) bytes: u64,
    pub(super) lines: u64,
}

/// Finds the first data line and decides whether it is a PTS count line or
/// a header line; collects the comments before it.
pub(super) fn read_preamble(bytes: &[u8]) -> Preamble {
    let mut pre = Preamble {
        data_start: bytes.len() as u64,
        data_line: 1,
        ..Preamble::default()
    };
    // A UTF-8 byte order mark (Windows editors, Excel's CSV) would make
    // the first number unreadable.
    let start = if bytes.starts_with(UTF8_BOM) {
        UTF8_BOM.len() as u64
    } else {
        0
    };
    for (line, at, text) in lines_from(bytes, start, 1) {
        let toks = tokens(text);
        if toks.is_empty() {
            if pre.comments.len() < 100 {
                let t = String::from_utf8_lossy(text).trim().to_string();
                if !t.is_empty() {
                    pre.comments.push(t);
                }
            }
            pre.data_line = line + 1;
            continue;
        }
        let next = (at + text.len() as u64 + 1).min(bytes.len() as u64);
        let integer = |t: &[u8]| !t.is_empty() && t.len() <= 19 && t.iter().all(u8::is_ascii_digit);
        if let [only] = toks.as_slice() {
            if integer(only) {
                pre.pts_count = std::str::from_utf8(only).ok().and_then(|s| s.parse().ok());
                pre.data_start = next;
                pre.data_line = line + 1;
                return pre;
            }
        }
        let numeric = |t: &[u8]| fast_float2::parse::<f64, _>(t).is_ok();
        if toks.len() <= MAX_SAMPLE_TOKENS && !toks.iter().any(|t| numeric(t)) {
            pre.header = Some(
                toks.iter()
                    .map(|t| String::from_utf8_lossy(t).into_owned())
                    .collect(),
            );
            pre.data_start = next;
            pre.data_line = line + 1;
            return pre;
        }
        pre.data_start = at;
        pre.data_line = line;
        return pre;
    }
    pre
}

/// Parses the first `SAMPLE_ROWS` data rows after the preamble.
pub(super) fn take_sample(bytes: &[u8], pre: &Preamble) -> Sample {
    let mut sample = Sample::default();
    let mut data_rows = 0;
    for (_, _, text) in lines_from(bytes, pre.data_start, pre.data_line) {
        sample.lines += 1;
        sample.bytes += text.len() as u64 + 1;
        let toks = tokens(text);
        if toks.is_empty() {
            continue;
        }
        data_rows += 1;
        let vals: Vec<f64> = toks
            .iter()
            .take(MAX_SAMPLE_TOKENS)
            .map(|t| {
                fast_float2::parse::<f64, _>(t)
                    .ok()
                    .filter(|v| v.is_finite())
                    .unwrap_or(f64::NAN)
            })
            .collect();
        sample.numeric.push(vals.iter().all(|v| v.is_finite()));
        sample.widths.push(toks.len());
        sample.rows.push(vals);
        if data_rows >= SAMPLE_ROWS {
            break;
        }
    }
    sample
}

/// The most common width among the sampled rows (ties: the wider), of all
/// rows or of the all-numeric ones.
pub(super) fn common_width(sample: &Sample, numeric_only: bool) -> usize {
    let mut counts: Vec<(usize, usize)> = Vec::new();
    let rows = sample.widths.iter().zip(&sample.numeric);
    for (&w, _) in rows.filter(|(_, &num)| num || !numeric_only) {
        match counts.iter_mut().find(|(k, _)| *k == w) {
            Some((_, c)) => *c += 1,
            None => counts.push((w, 1)),
        }
    }
    counts
        .iter()
        .max_by_key(|&&(w, c)| (c, w))
        .map_or(0, |&(w, _)| w)
}

/// Columns `cols` of every sampled all-numeric row of `width` tokens.
pub(super) fn sampled<'a>(
    sample: &'a Sample,
    width: usize,
    cols: std::ops::Range<usize>,
) -> impl Iterator<Item = &'a [f64]> + 'a {
    sample
        .rows
        .iter()
        .zip(sample.widths.iter().zip(&sample.numeric))
        .filter(move |(_, (&w, &num))| w == width && num)
        .filter_map(move |(r, _)| r.get(cols.clone()))
}

/// Do columns `cols` (three of them) hold unit vectors in every sampled row?
/// A zero triple is allowed (a missing normal), but at least one row must be
/// of unit length.
pub(super) fn unit_columns(sample: &Sample, width: usize, cols: std::ops::Range<usize>) -> bool {
    let mut any_unit = false;
    for v in sampled(sample, width, cols) {
        let len = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (len - 1.0).abs() <= UNIT_TOLERANCE {
            any_unit = true;
        } else if len != 0.0 {
            return false;
        }
    }
    any_unit
}

/// Do columns `cols` hold colours in every sampled row: all integers in
/// 0..=255, or all numbers in 0..=1?
pub(super) fn color_columns(sample: &Sample, width: usize, cols: std::ops::Range<usize>) -> bool {
    let mut bytes = true;
    let mut unit = true;
    for v in sampled(sample, width, cols).flatten() {
        bytes &= (0.0..=255.0).contains(v) && v.fract() == 0.0;
        unit &= (0.0..=1.0).contains(v);
    }
    bytes || unit
}

/// Chooses the layout by the rules of the module docs ("Detection").
///
/// Errors are the reason in words; the caller adds the location.
pub(super) fn detect_layout(
    sample: &Sample,
    width: usize,
    pts: bool,
) -> std::result::Result<Layout, String> {
    let names: &[&str] = match width {
        3 => &["x", "y", "z"],
        4 => &["x", "y", "z", "i"],
        6 if unit_columns(sample, 6, 3..6) => &["x", "y", "z", "nx", "ny", "nz"],
        6 if color_columns(sample, 6, 3..6) => &["x", "y", "z", "r", "g", "b"],
        6 => return Err("6 columns, but columns 4-6 are neither unit normals nor colours (0..255 integers or 0..1) in every sampled row".into()),
        7 if pts => &["x", "y", "z", "i", "r", "g", "b"],
        7 if color_columns(sample, 7, 3..7) => &["x", "y", "z", "r", "g", "b", "a"],
        7 if color_columns(sample, 7, 4..7) => &["x", "y", "z", "i", "r", "g", "b"],
        7 => return Err("7 columns, but neither columns 4-7 (rgba) nor 5-7 (rgb after an intensity) are colours in every sampled row".into()),
        9 if color_columns(sample, 9, 3..6) && unit_columns(sample, 9, 6..9) => {
            &["x", "y", "z", "r", "g", "b", "nx", "ny", "nz"]
        }
        9 if unit_columns(sample, 9, 3..6) && color_columns(sample, 9, 6..9) => {
            &["x", "y", "z", "nx", "ny", "nz", "r", "g", "b"]
        }
        9 => return Err("9 columns, but they are neither xyz+rgb+normal nor xyz+normal+rgb in every sampled row".into()),
        w if w > MAX_SAMPLE_TOKENS => {
            return Err(format!("rows of more than {MAX_SAMPLE_TOKENS} columns have no default layout"))
        }
        w => return Err(format!("rows of {w} columns have no default layout (detected: 3, 4, 6, 7, 9)")),
    };
    Ok(Layout::from_names(names))
}

/// The colour scale by the rule of the module docs ("Detection").
pub(super) fn detect_scale(sample: &Sample, layout: &Layout) -> ColorScale {
    let cols = layout.color_columns();
    let mut all_unit = true;
    let mut fractional = false;
    for row in &sample.rows {
        for v in cols
            .iter()
            .filter_map(|&k| row.get(k))
            .filter(|v| v.is_finite())
        {
            all_unit &= (0.0..=1.0).contains(v);
            fractional |= v.fract() != 0.0;
        }
    }
    if all_unit && fractional {
        ColorScale::Unit
    } else {
        ColorScale::Byte
    }
}
