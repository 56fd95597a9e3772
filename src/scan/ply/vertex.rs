//! Which `vertex` properties ivga reads, and how a row becomes a point.
//!
//! Input: the `vertex` element of a header. Output: a [`VertexLayout`]
//! naming, for each property, the value it feeds (x y z, nx ny nz, red green
//! blue alpha, normal_source) or that it is skipped, and a [`Rows`]
//! accumulator that turns decoded values into a [`PointBatch`]: positions
//! moved by the file's origin (`comment ivga origin`) and checked finite (NaN
//! or Inf rows are dropped and counted), normals made unit length (zero or
//! non-finite ones flagged [`NormalSource::None`]) and flagged by the
//! `normal_source` code where the file has one, colours brought to 8 bits.
//! Memory: the batch, `<= 41` bytes per row plus vector slack. Runs on the
//! thread that parses the span.

use crate::error::Location;
use crate::scan::{NormalSource, PointBatch};

use super::header::{Element, PropertyKind, ScalarType};
use crate::scan::fixed::{Field, FixedLayout};

/// The values a vertex property can feed, as indices into a row's values.
pub const X: usize = 0;
pub const NX: usize = 3;
pub const RED: usize = 6;
pub const ALPHA: usize = 9;
/// ivga's `property uchar normal_source` ([`NormalSource`] codes), read only
/// alongside normals.
pub const SOURCE: usize = 10;
pub const SLOTS: usize = 11;

/// The `normal_source` code of a file without that property: its normals
/// are measured.
pub const MEASURED: f64 = NormalSource::Measured as u8 as f64;

/// Property names for each slot; the first spelling is the one reported.
const NAMES: [&[&str]; SLOTS] = [
    &["x"],
    &["y"],
    &["z"],
    &["nx"],
    &["ny"],
    &["nz"],
    &["red", "diffuse_red"],
    &["green", "diffuse_green"],
    &["blue", "diffuse_blue"],
    &["alpha", "diffuse_alpha"],
    &["normal_source"],
];

#[derive(Debug, Clone)]
pub struct VertexLayout {
    /// For each property of the element, in order: its kind and the slot it
    /// feeds (`None`: skipped).
    pub props: Vec<(PropertyKind, Option<usize>)>,
    /// The type of each slot's property (only meaningful where present).
    pub slot_types: [ScalarType; SLOTS],
    pub has_normals: bool,
    pub has_colors: bool,
    pub has_alpha: bool,
    /// Normals are flagged by a `normal_source` property.
    pub has_source: bool,
    /// Binary records without lists: record size and the fields read.
    pub fixed: Option<FixedLayout>,
    /// `x,y,z,...` as read, then the skipped names, for reports.
    pub description: String,
}

impl VertexLayout {
    /// Fails (with the reason) when the element lacks one of x, y, z as a
    /// scalar.
    pub fn new(element: &Element) -> Result<Self, String> {
        let mut slot_of = [None::<usize>; SLOTS];
        for (slot, names) in NAMES.iter().enumerate() {
            slot_of[slot] = names.iter().find_map(|n| element.property(n));
        }
        for (slot, axis) in ["x", "y", "z"].iter().enumerate() {
            match slot_of[slot].and_then(|i| element.properties.get(i)) {
                Some(p) if matches!(p.kind, PropertyKind::Scalar(_)) => {}
                Some(_) => return Err(format!("vertex property {axis} is a list")),
                None => return Err(format!("no vertex property {axis}")),
            }
        }
        let is_scalar = |slot: usize| {
            slot_of[slot]
                .and_then(|i| element.properties.get(i))
                .is_some_and(|p| matches!(p.kind, PropertyKind::Scalar(_)))
        };
        let has_normals = (NX..NX + 3).all(is_scalar);
        let has_colors = (RED..RED + 3).all(is_scalar);
        let has_alpha = has_colors && is_scalar(ALPHA);
        let has_source = has_normals && is_scalar(SOURCE);
        let used = |slot: usize| match slot {
            0..=2 => true,
            3..=5 => has_normals,
            6..=8 => has_colors,
            ALPHA => has_alpha,
            _ => has_source,
        };

        let mut props: Vec<(PropertyKind, Option<usize>)> =
            element.properties.iter().map(|p| (p.kind, None)).collect();
        let mut slot_types = [ScalarType::F32; SLOTS];
        let mut read = Vec::new();
        for slot in 0..SLOTS {
            if let Some(i) = slot_of[slot].filter(|_| used(slot)) {
                if let (Some(entry), Some(p)) = (props.get_mut(i), element.properties.get(i)) {
                    entry.1 = Some(slot);
                    if let PropertyKind::Scalar(t) = p.kind {
                        slot_types[slot] = t;
                    }
                    read.push(p.name.clone());
                }
            }
        }
        let skipped: Vec<&str> = element
            .properties
            .iter()
            .zip(&props)
            .filter(|(_, (_, s))| s.is_none())
            .map(|(p, _)| p.name.as_str())
            .collect();
        let mut description = read.join(",");
        if !skipped.is_empty() {
            description.push_str(&format!(" (ignored: {})", skipped.join(",")));
        }

        let fixed = element.fixed_size().map(|size| {
            let mut offsets = [0usize; SLOTS];
            let mut off = 0;
            for (i, (kind, _)) in props.iter().enumerate() {
                for (slot, s) in slot_of.iter().enumerate() {
                    if *s == Some(i) {
                        offsets[slot] = off;
                    }
                }
                if let PropertyKind::Scalar(t) = kind {
                    off += t.size();
                }
            }
            let field = |slot: usize| Field {
                ty: slot_types[slot],
                offset: offsets[slot],
            };
            FixedLayout {
                size,
                pos: [field(0), field(1), field(2)],
                normal: has_normals.then(|| [field(NX), field(NX + 1), field(NX + 2)]),
                color: has_colors.then(|| {
                    (
                        [field(RED), field(RED + 1), field(RED + 2)],
                        has_alpha.then(|| field(ALPHA)),
                    )
                }),
                source: has_source.then(|| field(SOURCE)),
            }
        });

        Ok(VertexLayout {
            props,
            slot_types,
            has_normals,
            has_colors,
            has_alpha,
            has_source,
            fixed,
            description,
        })
    }
}

/// A row's value as its declared type holds it: text values of `float`
/// properties are rounded to f32, so that an ASCII file and a binary file of
/// the same data give the same bits.
#[inline]
pub fn as_declared(v: f64, ty: ScalarType) -> f64 {
    if ty == ScalarType::F32 {
        v as f32 as f64
    } else {
        v
    }
}

/// One colour channel in 8 bits: floats are scaled from 0..1, `ushort` is
/// taken as 16-bit colour, other integers are clamped to 0..255 (NaN -> 0).
#[inline]
pub fn channel(v: f64, ty: ScalarType) -> u8 {
    let v = match ty {
        ScalarType::F32 | ScalarType::F64 => (v * 255.0).round(),
        ScalarType::U16 => (v / 257.0).round(),
        _ => v,
    };
    // `as` saturates and maps NaN to 0.
    v.clamp(0.0, 255.0) as u8
}

/// `n / |n|`, or `None` when `n` is zero or not finite.
#[inline]
pub fn unit(n: [f64; 3]) -> Option<[f32; 3]> {
    let l2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if l2 > 0.0 && l2.is_finite() {
        let inv = 1.0 / l2.sqrt();
        Some([
            (n[0] * inv) as f32,
            (n[1] * inv) as f32,
            (n[2] * inv) as f32,
        ])
    } else {
        None
    }
}

/// Why a row was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drop {
    Nan,
    Inf,
    ShortRow,
    BadNumber,
}

/// A dropped row, remembered when a caller needs to map rows to slots
/// (range grids).
#[derive(Debug, Clone, Copy)]
pub struct Dropped {
    pub row: u64,
    pub why: Drop,
    pub at: Location,
}

/// The flag a `normal_source` code gives a normal: `Some(None)` for code 0
/// (the point has no normal), `None` for a value that is no code.
#[inline]
fn flag(code: f64) -> Option<NormalSource> {
    if code == MEASURED {
        return Some(NormalSource::Measured);
    }
    // `as` would saturate: only exact small integers are codes.
    if (0.0..=255.0).contains(&code) && code.fract() == 0.0 {
        NormalSource::from_u8(code as u8)
    } else {
        None
    }
}

/// `p + origin`, or why the row is dropped when the sum is not finite
/// (the origin is added first, so a sum that overflows, only possible for
/// `double` positions, is an Inf row). Shared by [`Rows::push`] and the
/// fused binary decoder ([`crate::scan::fixed::FixedPoints`]), so that both
/// keep and drop the same rows.
#[inline(always)]
pub fn checked_position(p: [f64; 3], origin: [f64; 3]) -> Result<[f64; 3], Drop> {
    let p = [p[0] + origin[0], p[1] + origin[1], p[2] + origin[2]];
    if p[0].is_finite() && p[1].is_finite() && p[2].is_finite() {
        Ok(p)
    } else if p.iter().any(|v| v.is_nan()) {
        Err(Drop::Nan)
    } else {
        Err(Drop::Inf)
    }
}

/// A row's normal as a batch holds it: the unit normal and its flag, or
/// zero flagged [`NormalSource::None`] when the `normal_source` code says
/// the point has none, or, counted as bad (`true`), when the normal is
/// zero, not finite or its code is no code.
#[inline(always)]
pub fn flagged_normal(n: [f64; 3], code: f64) -> ([f32; 3], NormalSource, bool) {
    match (flag(code), unit(n)) {
        // The file says the point has no normal: not a bad one.
        (Some(NormalSource::None), _) => ([0.0; 3], NormalSource::None, false),
        (Some(s), Some(u)) => (u, s, false),
        _ => ([0.0; 3], NormalSource::None, true),
    }
}

/// Builds a [`PointBatch`] row by row.
pub struct Rows {
    pub batch: PointBatch,
    /// Added to every position. `-0.0` is the identity of IEEE addition
    /// (`x + -0.0 == x` bit for bit, `-0.0` included; `+0.0` would turn
    /// `-0.0` into `+0.0`), so a file without an origin needs no branch.
    origin: [f64; 3],
    normals: bool,
    colors: bool,
    /// Filled only when asked for (`Some`).
    pub dropped: Option<Vec<Dropped>>,
}

impl Rows {
    /// `origin`: the file's `ivga origin`, added to each position in f64.
    pub fn new(
        first_row: u64,
        capacity: usize,
        normals: bool,
        colors: bool,
        origin: Option<[f64; 3]>,
    ) -> Self {
        let mut batch = PointBatch {
            first_row,
            positions: Vec::with_capacity(capacity),
            ..PointBatch::default()
        };
        if normals {
            batch.normals = Vec::with_capacity(capacity);
            batch.normal_source = Vec::with_capacity(capacity);
        }
        if colors {
            batch.colors = Vec::with_capacity(capacity);
        }
        Rows {
            batch,
            origin: origin.unwrap_or([-0.0; 3]),
            normals,
            colors,
            dropped: None,
        }
    }

    /// Adds a row; `code` is its `normal_source` value ([`MEASURED`] for
    /// files without one); `at` locates it should it be rejected. Returns
    /// whether it was kept.
    ///
    /// See [`checked_position`] and [`flagged_normal`].
    #[inline]
    pub fn push(
        &mut self,
        p: [f64; 3],
        n: [f64; 3],
        code: f64,
        c: [u8; 4],
        row: u64,
        at: impl FnOnce() -> Location,
    ) -> bool {
        let p = match checked_position(p, self.origin) {
            Ok(p) => p,
            Err(why) => {
                self.drop_row(why, row, at());
                return false;
            }
        };
        self.batch.positions.push(p);
        if self.normals {
            let (n, source, bad) = flagged_normal(n, code);
            self.batch.rejects.bad_normals += bad as u64;
            self.batch.normals.push(n);
            self.batch.normal_source.push(source);
        }
        if self.colors {
            self.batch.colors.push(c);
        }
        true
    }

    #[cold]
    pub fn drop_row(&mut self, why: Drop, row: u64, at: Location) {
        let r = &mut self.batch.rejects;
        match why {
            Drop::Nan => r.nan += 1,
            Drop::Inf => r.inf += 1,
            Drop::ShortRow => r.short_rows += 1,
            Drop::BadNumber => r.bad_numbers += 1,
        }
        self.batch.first_reject.get_or_insert(at);
        if let Some(d) = &mut self.dropped {
            d.push(Dropped { row, why, at });
        }
    }
}

/// A row's colour from its decoded values (alpha 255 when absent).
#[inline]
pub fn color_of(vals: &[f64; SLOTS], layout: &VertexLayout) -> [u8; 4] {
    if !layout.has_colors {
        return [0; 4];
    }
    let t = &layout.slot_types;
    [
        channel(vals[RED], t[RED]),
        channel(vals[RED + 1], t[RED + 1]),
        channel(vals[RED + 2], t[RED + 2]),
        if layout.has_alpha {
            channel(vals[ALPHA], t[ALPHA])
        } else {
            255
        },
    ]
}
