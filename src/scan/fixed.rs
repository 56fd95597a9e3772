//! Fixed-size binary point records, undecoded: the fast path that a
//! reader may offer besides [`ScanSource::parse`] through
//! [`ScanSource::fixed_points`]. A consumer with its own structures to
//! fill (pass 1 of the simplifier, the bake's router) decodes each record
//! straight into them, row by row ([`FixedPoints::decode`]) or by blocks
//! of [`COLUMN_ROWS`] rows in columns ([`FixedPoints::decode_columns`]),
//! instead of through a [`PointBatch`](crate::scan::PointBatch).
//!
//! Input: a span of the mapped file, its record layout ([`FixedLayout`]:
//! record size, field types and offsets), its byte order and the origin
//! added to every position. Output: the same kept rows with the same bits,
//! and the same rejects, as the reader's `parse` of that span: a reader
//! offers the path only for spans whose records this decoder reads exactly
//! as its `parse` would (today the binary PLY reader, for a `vertex`
//! element without list properties). Scalars and the row rules (positions
//! that overflow, bad normals, `normal_source` codes) are decoded by the
//! functions the PLY reader uses, so that the two paths cannot drift.
//! Memory: one [`Columns`] block and its raw fields on the caller's stack
//! (under 5 KiB); the span is borrowed. Runs on the thread that holds the
//! span.
//!
//! [`ScanSource::parse`]: crate::scan::ScanSource::parse
//! [`ScanSource::fixed_points`]: crate::scan::ScanSource::fixed_points

use crate::error::Location;
use crate::scan::ply::binary::{arr, read};
use crate::scan::ply::header::ScalarType;
use crate::scan::ply::vertex::{channel, checked_position, flagged_normal, Drop, MEASURED};
use crate::scan::{NormalSource, Rejects};

/// One property of a fixed-size binary record that ivga reads.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    pub ty: ScalarType,
    /// Byte offset within the record.
    pub offset: usize,
}

/// Where the fields of a fixed-size record lie: its size, and the
/// position, normal, colour and `normal_source` fields read.
#[derive(Debug, Clone, Copy)]
pub struct FixedLayout {
    pub size: usize,
    pub pos: [Field; 3],
    pub normal: Option<[Field; 3]>,
    /// red green blue, and alpha if present.
    pub color: Option<([Field; 3], Option<Field>)>,
    /// `normal_source` (only with `normal`).
    pub source: Option<Field>,
}

/// A span of fixed-size binary vertex records, undecoded, for a consumer
/// that decodes each record straight into its own structures (pass 1 of
/// `ivga simplify` partitions the points into its cell records) instead of
/// through a [`crate::scan::PointBatch`]: the batch's 37 to 41 bytes per
/// point are then never written and read back. [`FixedPoints::decode`]
/// keeps and drops the same rows, with the same bits, as the span's
/// `parse` (the PLY reader's
/// [`vertices_fixed`](crate::scan::ply::binary::vertices_fixed)): both go through
/// [`checked_position`] and [`flagged_normal`].
///
/// Memory: none; it borrows the mapped span. Built by
/// [`crate::scan::ScanSource::fixed_points`], decoded on the thread that
/// holds it.
#[derive(Debug, Clone, Copy)]
pub struct FixedPoints<'a> {
    data: &'a [u8],
    /// File offset of `data[0]`, for the location of a dropped row.
    base: u64,
    layout: FixedLayout,
    big_endian: bool,
    /// The file's `ivga origin`, or `-0.0` (see [`crate::scan::ply::vertex::Rows`]).
    origin: [f64; 3],
}

impl<'a> FixedPoints<'a> {
    /// The records of `data`, which starts at file offset `base`, laid out
    /// as `layout` says (every field inside the record), with `origin`
    /// added to every position (`-0.0` for none: it is the identity of
    /// IEEE addition, where `+0.0` would turn `-0.0` into `+0.0`).
    pub fn new(
        data: &'a [u8],
        base: u64,
        layout: FixedLayout,
        big_endian: bool,
        origin: [f64; 3],
    ) -> Self {
        FixedPoints {
            data,
            base,
            layout,
            big_endian,
            origin,
        }
    }
}

/// One kept row of a [`FixedPoints`] span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPoint {
    /// Absolute position (the file's origin added).
    pub position: [f64; 3],
    /// The unit normal, `None` when the layout has no normals or the row's
    /// normal is flagged [`NormalSource::None`] (no normal, or a bad one).
    pub normal: Option<[f32; 3]>,
    /// RGBA, `None` when the layout has no colours.
    pub color: Option<[u8; 4]>,
}

impl FixedPoints<'_> {
    /// Records in the span.
    pub fn records(&self) -> usize {
        self.data.len() / self.layout.size.max(1)
    }

    /// Hands every kept row to `each`, in file order, counting the dropped
    /// rows and bad normals into `rejects` (and the first drop's location
    /// into `first_reject`) as a batch's [`Rejects`] would; stops at the
    /// first error of `each`.
    pub fn decode<E>(
        &self,
        rejects: &mut Rejects,
        first_reject: &mut Option<Location>,
        each: impl FnMut(FixedPoint) -> Result<(), E>,
    ) -> Result<(), E> {
        let fl = &self.layout;
        let f32s = |f: &[Field]| f.iter().all(|f| f.ty == ScalarType::F32);
        // The common layout (float positions and normals) reads its fields
        // without the per-field type dispatch; the values are the same,
        // `f32 as f64` being exact.
        let fast = f32s(&fl.pos) && fl.normal.as_ref().is_none_or(|n| f32s(n));
        // And a layout without colours or `normal_source` (ivga's own files
        // and most scanners' exports) tests neither per record.
        let plain = fl.color.is_none() && fl.source.is_none();
        match (self.big_endian, fast, plain) {
            (false, true, true) => {
                self.decode_as::<false, true, true, E>(rejects, first_reject, each)
            }
            (false, true, false) => {
                self.decode_as::<false, true, false, E>(rejects, first_reject, each)
            }
            (false, false, _) => {
                self.decode_as::<false, false, false, E>(rejects, first_reject, each)
            }
            (true, true, _) => self.decode_as::<true, true, false, E>(rejects, first_reject, each),
            (true, false, _) => {
                self.decode_as::<true, false, false, E>(rejects, first_reject, each)
            }
        }
    }

    #[inline(always)]
    fn decode_as<const BE: bool, const F32: bool, const PLAIN: bool, E>(
        &self,
        rejects: &mut Rejects,
        first_reject: &mut Option<Location>,
        mut each: impl FnMut(FixedPoint) -> Result<(), E>,
    ) -> Result<(), E> {
        let fl = &self.layout;
        // Fields were placed inside the record when the layout was built,
        // so neither reader falls back to 0.
        let field = |f: &Field, rec: &[u8]| {
            if F32 {
                arr::<4>(rec, f.offset).map_or(0.0, |a| {
                    if BE {
                        f32::from_be_bytes(a) as f64
                    } else {
                        f32::from_le_bytes(a) as f64
                    }
                })
            } else {
                read::<BE>(f.ty, rec, f.offset).unwrap_or(0.0)
            }
        };
        let any = |f: &Field, rec: &[u8]| read::<BE>(f.ty, rec, f.offset).unwrap_or(0.0);
        for (k, rec) in self.data.chunks_exact(fl.size.max(1)).enumerate() {
            let p = [
                field(&fl.pos[0], rec),
                field(&fl.pos[1], rec),
                field(&fl.pos[2], rec),
            ];
            let position = match checked_position(p, self.origin) {
                Ok(p) => p,
                Err(why) => {
                    match why {
                        Drop::Nan => rejects.nan += 1,
                        _ => rejects.inf += 1,
                    }
                    first_reject.get_or_insert(Location::Byte(self.base + (k * fl.size) as u64));
                    continue;
                }
            };
            let normal = match &fl.normal {
                Some(nf) => {
                    let n = [field(&nf[0], rec), field(&nf[1], rec), field(&nf[2], rec)];
                    let code = match &fl.source {
                        Some(f) if !PLAIN => any(f, rec),
                        _ => MEASURED,
                    };
                    let (u, source, bad) = flagged_normal(n, code);
                    rejects.bad_normals += bad as u64;
                    (source != NormalSource::None).then_some(u)
                }
                None => None,
            };
            let color = fl.color.as_ref().filter(|_| !PLAIN).map(|(cf, alpha)| {
                let t = |f: &Field| channel(any(f, rec), f.ty);
                [
                    t(&cf[0]),
                    t(&cf[1]),
                    t(&cf[2]),
                    alpha.as_ref().map_or(255, t),
                ]
            });
            each(FixedPoint {
                position,
                normal,
                color,
            })?;
        }
        Ok(())
    }
}

/// Rows per [`Columns`] block.
pub const COLUMN_ROWS: usize = 64;

/// Up to [`COLUMN_ROWS`] kept rows of a [`FixedPoints`] span, by column
/// (see [`FixedPoints::decode_columns`]). Rows `len..` hold stale values.
#[derive(Debug, Clone)]
pub struct Columns {
    /// Kept rows in this block.
    pub len: usize,
    /// Absolute positions (the file's origin added), one array per axis.
    pub position: [[f64; COLUMN_ROWS]; 3],
    /// Unit normals, one array per axis; zero where the row has no normal
    /// (the layout has none, or the row's is bad: zero or not finite).
    pub normal: [[f32; COLUMN_ROWS]; 3],
}

impl Default for Columns {
    fn default() -> Self {
        Columns {
            len: 0,
            position: [[0.0; COLUMN_ROWS]; 3],
            normal: [[0.0; COLUMN_ROWS]; 3],
        }
    }
}

impl FixedPoints<'_> {
    /// [`FixedPoints::decode`] by blocks of [`COLUMN_ROWS`] rows, for the
    /// common layout: little-endian `float` positions and normals (or no
    /// normals), no colours, no `normal_source`. Returns `Ok(false)`,
    /// having decoded nothing, for any other layout. The same rows are kept
    /// with the same bits, and the same rejects counted, as by `decode`
    /// (both go through [`checked_position`] semantics and [`unit`]'s
    /// arithmetic, operation for operation); what changes is the order of
    /// the work: each block's fields are gathered into columns first, so
    /// that the arithmetic runs as loops over arrays without branches,
    /// which the compiler turns into packed SSE2 (two rows per `sqrtpd` and
    /// `divpd`: the normal's square root and division were a third of the
    /// per-row decode in `perf`).
    ///
    /// [`unit`]: crate::scan::ply::vertex::unit
    // Column arithmetic reads clearest indexed by axis and row, and loops
    // over the whole block are what the compiler vectorises.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn decode_columns<E>(
        &self,
        rejects: &mut Rejects,
        first_reject: &mut Option<Location>,
        mut each: impl FnMut(&Columns) -> Result<(), E>,
    ) -> Result<bool, E> {
        const N: usize = COLUMN_ROWS;
        let fl = &self.layout;
        let f32s = |f: &[Field]| f.iter().all(|f| f.ty == ScalarType::F32);
        let columnar = !self.big_endian
            && fl.color.is_none()
            && fl.source.is_none()
            && f32s(&fl.pos)
            && fl.normal.as_ref().is_none_or(|n| f32s(n));
        if !columnar {
            return Ok(false);
        }
        let size = fl.size.max(1);
        let pos = fl.pos.map(|f| f.offset);
        let nrm = fl.normal.map(|n| n.map(|f| f.offset));
        // Fields were placed inside the record when the layout was built,
        // so the reader never falls back to 0.
        let f32_at = |rec: &[u8], off: usize| arr::<4>(rec, off).map_or(0.0, f32::from_le_bytes);
        let mut raw = [[0.0f32; N]; 6];
        let mut cols = Columns::default();
        for (b, block) in self.data.chunks(N * size).enumerate() {
            let n = block.len() / size;
            for (k, rec) in block.chunks_exact(size).enumerate() {
                for a in 0..3 {
                    raw[a][k] = f32_at(rec, pos[a]);
                }
                if let Some(nrm) = nrm {
                    for a in 0..3 {
                        raw[3 + a][k] = f32_at(rec, nrm[a]);
                    }
                }
            }
            // `f32 as f64` is exact, as in `decode`.
            for a in 0..3 {
                for k in 0..N {
                    cols.position[a][k] = raw[a][k] as f64 + self.origin[a];
                }
            }
            let mut bad_normal = [false; N];
            if nrm.is_some() {
                // `unit`, row by row, in loops without branches (the test
                // as a select, `&` for `&&`) so that they vectorise.
                let n = |a: usize, k: usize| raw[3 + a][k] as f64;
                let mut l2 = [0.0f64; N];
                for (k, l2) in l2.iter_mut().enumerate() {
                    *l2 = n(0, k) * n(0, k) + n(1, k) * n(1, k) + n(2, k) * n(2, k);
                }
                let mut inv = [0.0f64; N];
                for (inv, &l2) in inv.iter_mut().zip(&l2) {
                    *inv = 1.0 / l2.sqrt();
                }
                for (bad, &l2) in bad_normal.iter_mut().zip(&l2) {
                    *bad = !((l2 > 0.0) & l2.is_finite());
                }
                for a in 0..3 {
                    for k in 0..N {
                        let u = (n(a, k) * inv[k]) as f32;
                        cols.normal[a][k] = if bad_normal[k] { 0.0 } else { u };
                    }
                }
            }
            let finite = |k: usize| (0..3).all(|a| cols.position[a][k].is_finite());
            let dropped = (0..n).filter(|&k| !finite(k)).count();
            if dropped == 0 {
                cols.len = n;
                rejects.bad_normals += bad_normal[..n].iter().filter(|&&b| b).count() as u64;
            } else {
                // Rare: compact the kept rows in order, counting the
                // dropped ones as `decode` does.
                let mut kept = 0;
                for k in 0..n {
                    let p = [0, 1, 2].map(|a| cols.position[a][k]);
                    match checked_position(p, [-0.0; 3]) {
                        Ok(_) => {
                            for a in 0..3 {
                                cols.position[a][kept] = cols.position[a][k];
                                cols.normal[a][kept] = cols.normal[a][k];
                            }
                            rejects.bad_normals += bad_normal[k] as u64;
                            kept += 1;
                        }
                        Err(why) => {
                            match why {
                                Drop::Nan => rejects.nan += 1,
                                _ => rejects.inf += 1,
                            }
                            let at = self.base + ((b * N + k) * size) as u64;
                            first_reject.get_or_insert(Location::Byte(at));
                        }
                    }
                }
                cols.len = kept;
            }
            each(&cols)?;
        }
        Ok(true)
    }
}
