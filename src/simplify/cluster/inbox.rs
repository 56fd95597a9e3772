//! The first partition of the partitioned clusterer: a [`SpanPart`] holds
//! one span's points (or one slice of a batch), each as a [`PointRecord`]
//! appended to its region's [`Inbox`], on the rayon worker that parsed the
//! span; binary records are partitioned as they are decoded, by columns
//! where the layout allows. Memory: [`part_records`]`(span records) x`
//! [`PENDING_BYTES`](super::PENDING_BYTES) per part, plus 4 bytes a record
//! for coloured inputs; parts are recycled, not freed (see
//! [`ParallelClusterer::stream`](super::ParallelClusterer::stream)).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use crate::error::Result;
use crate::pipeline::Parsed;
use crate::scan::fixed::{Columns, FixedPoints, COLUMN_ROWS};
use crate::scan::{PointBatch, Rejects};

use super::cells::{point_normal, PointRecord};
use super::grid::{axis_bits, floor_in_range, Grid, GridLocator, AXIS_BITS, AXIS_HALF_RANGE};
use super::parallel::{part_records, region_of, table_of, REGIONS, REGION_BITS, TABLES};

/// One region's share of a [`SpanPart`]: its records in input order and
/// how many go to each of the region's tables.
pub(super) struct Inbox {
    pub(super) recs: Vec<PointRecord>,
    /// The records' colours: empty while no record has one (colourless
    /// inputs never fill it), else one per record (zero for the records
    /// without). Kept apart so that the records of colourless points, the
    /// common input, are 32 bytes instead of 36.
    pub(super) colors: Vec<[u8; 4]>,
    pub(super) counts: [u32; TABLES],
}

/// The points of one span (or one slice of a batch), partitioned by
/// region on the thread that parsed them: what
/// [`ParallelClusterer::add_part`](super::ParallelClusterer::add_part) takes, in input order.
pub struct SpanPart {
    pub(super) regions: Vec<Inbox>,
    pub(super) points: u64,
    pub(super) with_normals: u64,
    /// Rows of the span the reader dropped, and where the first is.
    pub(super) rejects: Rejects,
    pub(super) first_reject: Option<crate::error::Location>,
}

impl SpanPart {
    /// An empty part whose region vectors hold `part_records(span_records)`
    /// records in all before they grow.
    pub(super) fn new(span_records: usize) -> Self {
        let each = part_records(span_records) / REGIONS;
        SpanPart {
            regions: (0..REGIONS)
                .map(|_| Inbox {
                    recs: Vec::with_capacity(each),
                    colors: Vec::new(),
                    counts: [0; TABLES],
                })
                .collect(),
            points: 0,
            with_normals: 0,
            rejects: Rejects::default(),
            first_reject: None,
        }
    }

    pub(super) fn clear(&mut self) {
        for r in &mut self.regions {
            r.recs.clear();
            r.colors.clear();
            r.counts = [0; TABLES];
        }
        self.points = 0;
        self.with_normals = 0;
        self.rejects = Rejects::default();
        self.first_reject = None;
    }

    /// Counts a reader's rejections of this part's span.
    pub(super) fn note_rejects(
        &mut self,
        rejects: &Rejects,
        first: Option<crate::error::Location>,
    ) {
        self.rejects.add(rejects);
        self.first_reject = self.first_reject.or(first);
    }

    pub(super) fn records(&self) -> usize {
        self.regions.iter().map(|r| r.recs.len()).sum()
    }

    /// Appends one point's record to its region (a zero normal reads as
    /// none, as [`point_normal`] has it).
    #[inline(always)]
    fn push(
        &mut self,
        loc: &GridLocator,
        p: [f64; 3],
        normal: Option<[f32; 3]>,
        color: Option<[u8; 4]>,
    ) -> Result<()> {
        let (f, rel) = loc.locate(p)?;
        let key = Grid::pack(f.map(|x| x as i64));
        self.points += 1;
        let Some(inbox) = self.regions.get_mut(region_of(key, REGION_BITS)) else {
            return Ok(());
        };
        let normal = normal.filter(|n| *n != [0.0; 3]);
        self.with_normals += normal.is_some() as u64;
        match color {
            Some(c) => {
                inbox.colors.resize(inbox.recs.len(), [0; 4]);
                inbox.colors.push(c);
            }
            None if !inbox.colors.is_empty() => inbox.colors.push([0; 4]),
            None => {}
        }
        inbox.recs.push(PointRecord::new(
            key,
            loc.offset(f, rel),
            normal,
            color.is_some(),
        ));
        if let Some(c) = inbox.counts.get_mut(table_of(key, REGION_BITS)) {
            *c += 1;
        }
        Ok(())
    }

    /// Partitions points `range` of `batch`.
    pub(super) fn fill_batch(
        &mut self,
        loc: &GridLocator,
        batch: &PointBatch,
        range: std::ops::Range<usize>,
    ) -> Result<()> {
        let has_n = batch.normals.len() == batch.len() && batch.normal_source.len() == batch.len();
        let has_c = batch.colors.len() == batch.len();
        // The callers split `0..batch.len()`.
        let points = &batch.positions[range.clone()];
        for (i, &p) in range.zip(points) {
            let color = if has_c {
                batch.colors.get(i).copied()
            } else {
                None
            };
            self.push(loc, p, point_normal(batch, i, has_n), color)?;
        }
        Ok(())
    }

    /// Partitions a span of fixed-size binary records as it decodes them:
    /// the same points as [`SpanPart::fill_batch`] of the span's parsed
    /// batch, without the batch; by columns where the layout has them
    /// ([`FixedPoints::decode_columns`]).
    /// `avx2`: the CPU has AVX2 and FMA ([`crate::cpu::avx2_fma`]).
    pub(super) fn fill_fixed(
        &mut self,
        loc: &GridLocator,
        span: &FixedPoints,
        avx2: bool,
    ) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the caller found AVX2 and FMA.
            return unsafe { self.fill_fixed_avx2(loc, span) };
        }
        let _ = avx2;
        self.fill_fixed_body(loc, span)
    }

    /// [`SpanPart::fill_fixed`] compiled for AVX2: the column loops
    /// (selects, compares, `f64` rounding) then run four rows an
    /// instruction instead of two, or one. No fused multiply-adds are
    /// made (Rust does not contract `a * b + c`), so the records are the
    /// same bits (test `avx2_span_parts_are_the_plain_ones`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_fixed_avx2(&mut self, loc: &GridLocator, span: &FixedPoints) -> Result<()> {
        self.fill_fixed_body(loc, span)
    }

    #[inline(always)]
    fn fill_fixed_body(&mut self, loc: &GridLocator, span: &FixedPoints) -> Result<()> {
        let (mut rejects, mut first) = (Rejects::default(), None);
        let by_columns = span.decode_columns(
            &mut rejects,
            &mut first,
            #[inline(always)]
            |c| self.push_columns(loc, c),
        )?;
        if !by_columns {
            // Inlined into each of the decoder's four loops: called through
            // a record on the stack instead, the load of the record stalled
            // on its stores (the pass's largest cost in `perf`:
            // docs/bench/simplify.md).
            span.decode(
                &mut rejects,
                &mut first,
                #[inline(always)]
                |q| self.push(loc, q.position, q.normal, q.color),
            )?;
        }
        self.note_rejects(&rejects, first);
        Ok(())
    }

    /// [`SpanPart::push`] of each row of `c`, in order: the cell
    /// coordinates, keys and offsets computed first as loops over the
    /// columns (packed SSE2, see [`floor_in_range`] and [`axis_bits`]),
    /// then the records appended. The same arithmetic as
    /// [`GridLocator::locate`] and [`GridLocator::offset`], so the same records.
    #[inline(always)]
    fn push_columns(&mut self, loc: &GridLocator, c: &Columns) -> Result<()> {
        let n = c.len.min(COLUMN_ROWS);
        let (o, inv, h, half) = (loc.grid.origin, loc.inv, loc.grid.cell, loc.half);
        let range = AXIS_HALF_RANGE as f64;
        let mut key = [0u64; COLUMN_ROWS];
        let mut d = [[0.0f32; COLUMN_ROWS]; 3];
        let mut outside = 0usize;
        for a in 0..3 {
            let shift = (2 - a as u32) * AXIS_BITS;
            let (p, d) = (&c.position[a][..n], &mut d[a][..n]);
            for ((&p, d), key) in p.iter().zip(d).zip(&mut key[..n]) {
                let rel = p - o[a];
                let s = rel * inv;
                outside += !(s >= -range && s < range) as usize;
                let f = floor_in_range(s);
                *d = (rel - (f + 0.5) * h).clamp(-half, half) as f32;
                *key |= axis_bits(f) << shift;
            }
        }
        if outside > 0 {
            // Let `push` name the first point outside the key range.
            for k in 0..n {
                let p = [0, 1, 2].map(|a| c.position[a][k]);
                let normal = [0, 1, 2].map(|a| c.normal[a][k]);
                self.push(loc, p, Some(normal), None)?;
            }
            return Ok(());
        }
        let mut with_normals = 0;
        for k in 0..n {
            let key = key[k];
            let normal = [c.normal[0][k], c.normal[1][k], c.normal[2][k]];
            let has_normal = normal != [0.0; 3];
            with_normals += has_normal as u64;
            let Some(inbox) = self.regions.get_mut(region_of(key, REGION_BITS)) else {
                continue;
            };
            inbox.recs.push(PointRecord {
                key: [key as u32, (key >> 32) as u32],
                d: [d[0][k], d[1][k], d[2][k]],
                normal: if has_normal { normal } else { [0.0; 3] },
            });
            if !inbox.colors.is_empty() {
                inbox.colors.push([0; 4]);
            }
            if let Some(c) = inbox.counts.get_mut(table_of(key, REGION_BITS)) {
                *c += 1;
            }
        }
        self.with_normals += with_normals;
        self.points += n as u64;
        Ok(())
    }
}

impl Parsed for SpanPart {
    fn points(&self) -> u64 {
        self.points
    }
    fn triangles(&self) -> u64 {
        0
    }
}
