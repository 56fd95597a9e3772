//! Pass 1 for point inputs on the rayon pool: [`ParallelClusterer`] takes
//! span parts (see `inbox`) in file order, keeps them until
//! [`FLUSH_RECORDS`] points wait, then flushes: each region is
//! counting-sorted by table and added to its tables (see `table`) by the
//! one task that owns it. Output: a [`Clustering`] bit-identical to one
//! [`Clusterer`](super::Clusterer)'s. Memory: `cells x`
//! [`BYTES_PER_CELL`](super::BYTES_PER_CELL) plus a fixed
//! [`pending_bytes`]`(window, span records, threads)`; the type's
//! documentation says how it works and why. Threads: spans are
//! partitioned on the rayon workers that parse them, a flush runs one
//! rayon task per range of regions, and the representatives one task per
//! table.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::pipeline;
use crate::scan::{Batch, ChunkSpan, PointBatch, Rejects, ScanSource};

use super::cells::{Cells, PointRecord};
use super::grid::{CellKey, Grid, GridLocator};
use super::inbox::SpanPart;
use super::sequential::NO_CELL;
use super::table::{Table, ARENA_RESERVE};
use super::{ClusterStats, Clustering, InputKind, Represented};

/// Regions of the partitioned clusterer (the first partition).
pub const REGIONS: usize = 32;
/// Tables per region (the second partition): `REGIONS x TABLES` = 1024
/// tables, so that a table stays in L2 up to about 10 million occupied
/// cells (`10^7 / 1024 x 152` bytes ~ 1.5 MiB).
pub const TABLES: usize = 32;
pub(super) const REGION_BITS: u32 = REGIONS.trailing_zeros();
pub(super) const TABLE_BITS: u32 = TABLES.trailing_zeros();

/// Points a region collects, on average, before it adds them to its
/// tables: every region is flushed once [`FLUSH_RECORDS`] points wait in
/// all. Each table run then adds `REGIONS x REGION_PENDING / cells` points
/// per cell on average (about 9 at the statue's 225k cells). Each flush
/// also walks every table's cells once (see [`Table::add`]), so fewer,
/// larger flushes walk less per point: 64k measured cheaper than 32k and
/// no dearer than 128k, which holds more parts in memory
/// (docs/bench/simplify.md, "Figures behind the constants").
pub const REGION_PENDING: usize = 64 << 10;

/// Points waiting in all regions that trigger a flush of every region.
pub const FLUSH_RECORDS: usize = REGIONS * REGION_PENDING;

/// The size of a [`PointRecord`] record in bytes.
pub const PENDING_BYTES: usize = std::mem::size_of::<PointRecord>();

/// The capacity of one task's counting-sort buffer: a region's records at
/// its flush, [`REGION_PENDING`] plus the span that crossed the threshold.
const SORTED_RECORDS: usize = REGION_PENDING + REGION_PENDING / 4;

/// Span parts ([`SpanPart`]) that [`ParallelClusterer::stream`] allocates
/// before the pass: `window` in the pipeline, the parts that wait for the
/// next flush (`FLUSH_RECORDS / span_records` of them, rounded up), and
/// the one that crosses the threshold.
pub const fn stream_parts(window: usize, span_records: usize) -> usize {
    window + FLUSH_RECORDS.div_ceil(if span_records == 0 { 1 } else { span_records }) + 1
}

/// The records one [`SpanPart`] holds before a region's vector grows: each
/// region's expected share of `span_records` plus a sixteenth and 256 (a
/// region's share of a 175k-record span is about 5.5k, binomial, with a
/// standard deviation of 74, well inside the margin).
pub const fn part_records(span_records: usize) -> usize {
    REGIONS * (span_records / REGIONS + span_records / REGIONS / 16 + 256)
}

/// Bytes of [`ParallelClusterer::stream`] that do not depend on the
/// number of cells: the span parts ([`stream_parts`] x [`part_records`] x
/// [`PENDING_BYTES`]) and one counting-sort buffer per task. Independent of
/// the number of points: 123 MiB with the pipeline's defaults on 2 tasks
/// (window 6, 4 MiB spans of 24-byte records); coloured inputs add 4 bytes
/// per record (their colours, see [`Inbox`](super::inbox::Inbox)), grown as they come. Outside
/// the pass, this replaces the pipeline's batches, which the fused reader
/// never makes.
pub const fn pending_bytes(window: usize, span_records: usize, tasks: usize) -> usize {
    (stream_parts(window, span_records) * part_records(span_records) + tasks * SORTED_RECORDS)
        * PENDING_BYTES
}

/// The Fibonacci hash of a key (Knuth, TAOCP 6.4): its top bits name the
/// region, the next ones the table, the next ones the slot in the table's
/// index, so that the cells of a surface spread evenly whatever its
/// orientation (a product's top bits depend on every bit of the key).
#[inline(always)]
pub(super) fn spread(key: CellKey) -> u64 {
    key.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

#[inline(always)]
pub(super) fn region_of(key: CellKey, bits: u32) -> usize {
    (spread(key) >> (64 - bits)) as usize
}

#[inline(always)]
pub(super) fn table_of(key: CellKey, bits: u32) -> usize {
    ((spread(key) << bits) >> (64 - TABLE_BITS)) as usize
}

/// The second partition: one region's tables.
struct Region {
    tables: Vec<Table>,
}

/// Adds region `r` of every part (in input order) to the region's tables:
/// a stable counting sort by table into `sorted` (which stays in L2; each
/// record is read once, sequentially), then each table adds its run.
/// `avx2` as for [`SpanPart::fill_fixed`].
fn flush_region(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
    avx2: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller found AVX2 and FMA.
        return unsafe { flush_region_avx2(region, r, parts, sorted, arena) };
    }
    let _ = avx2;
    flush_region_body(region, r, parts, sorted, arena)
}

/// [`flush_region`] compiled for AVX2 (the same sums in the same order,
/// as for [`SpanPart::fill_fixed`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn flush_region_avx2(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
) {
    flush_region_body(region, r, parts, sorted, arena)
}

#[inline(always)]
fn flush_region_body(
    region: &mut Region,
    r: usize,
    parts: &[SpanPart],
    sorted: &mut Sorted,
    arena: &mut Cells,
) {
    let inboxes = || parts.iter().filter_map(|p| p.regions.get(r));
    let mut at = [0usize; TABLES];
    let mut sum = 0;
    for (t, start) in at.iter_mut().enumerate() {
        *start = sum;
        sum += inboxes()
            .map(|b| b.counts.get(t).copied().unwrap_or(0) as usize)
            .sum::<usize>();
    }
    if sum == 0 {
        return;
    }
    // Every slot below `sum` is written below; stale records above it are
    // never read.
    if sorted.recs.len() < sum {
        sorted.recs.resize(sum, PointRecord::default());
    }
    let coloured = inboxes().any(|b| !b.colors.is_empty());
    if coloured && sorted.colors.len() < sum {
        sorted.colors.resize(sum, [0; 4]);
    }
    for b in inboxes() {
        for (j, p) in b.recs.iter().enumerate() {
            if let Some(i) = at.get_mut(table_of(p.key(), REGION_BITS)) {
                if let Some(slot) = sorted.recs.get_mut(*i) {
                    *slot = *p;
                }
                if coloured {
                    if let Some(slot) = sorted.colors.get_mut(*i) {
                        *slot = b.colors.get(j).copied().unwrap_or_default();
                    }
                }
                *i += 1;
            }
        }
    }
    let mut start = 0;
    for (table, &end) in region.tables.iter_mut().zip(&at) {
        // The tables' ends are the prefix sums of the counts, at most
        // `sum`, and both arrays were grown to `sum` above: in bounds.
        let points = &sorted.recs[start..end];
        let colors = match coloured {
            true => &sorted.colors[start..end],
            false => &[],
        };
        table.add(points, colors, arena);
        start = end;
    }
}

/// A flush task's counting-sort buffer: records and, for coloured inputs,
/// their colours (see [`Inbox`]).
#[derive(Default)]
struct Sorted {
    recs: Vec<PointRecord>,
    colors: Vec<[u8; 4]>,
}

/// What one flush task owns: its first region's number, its regions, its
/// sort buffer and its arena.
type Owned<'a> = (usize, &'a mut [Region], &'a mut Sorted, &'a mut Cells);

/// Pass 1 for point inputs, partitioned so that cell records are updated
/// while they sit in cache.
///
/// How it works: the key space is split by the top bits of a key hash into
/// [`REGIONS`] regions of [`TABLES`] small cell tables each. A point is not
/// added to its cell at once: its [`PointRecord`] record is appended to its
/// region's vector in a [`SpanPart`] (a sequential write to one of a few
/// dozen streams, which the hardware write-combines). When
/// [`FLUSH_RECORDS`] points wait, each region in turn is counting-sorted by
/// table into a buffer that stays in L2, and each table adds its run while
/// its few hundred cells are in cache. Adding each point at once instead
/// touches a random record of a table far larger than the cache: on the
/// generated 20M-point statue (points in random surface order, 225k cells,
/// 46 MB of records) every point missed cache, and sorting each pipeline
/// batch by cell did not help, because a batch of ~170k points touches each
/// cell less than once (docs/bench). Buffering across batches is what
/// gathers several points per cell: each table run adds about `REGIONS x
/// REGION_PENDING / cells` points per cell (9.3 at 225k cells). Two
/// partitions of 32 instead of one of 1024: writing to 1024 streams at once
/// cost more than the whole second partition (measured; the hardware tracks
/// a few dozen write streams).
///
/// Threads: [`ParallelClusterer::stream`] partitions each span on the
/// rayon worker that parses it, straight from the file's records where the
/// source hands them out ([`ScanSource::fixed_points`]: a binary PLY
/// without lists), from the parsed batch otherwise; the parts reach
/// [`ParallelClusterer::add_part`] in file order. [`ParallelClusterer::add_points`]
/// partitions `threads` slices of a batch on as many rayon tasks. A flush
/// runs `threads` rayon tasks, task `t` owning a contiguous range of
/// regions and reading every waiting part's records for them in input
/// order. No two tasks touch one table, nothing is locked or merged, and
/// every cell sees its points in input order: its sums, and the
/// representatives, are bit-identical to one [`Clusterer`](super::Clusterer)'s, for any
/// number of threads and whichever path read the points. The output lists
/// the cells table by table, in first-sight order within a table, also
/// independent of the number of threads.
///
/// Memory: `cells x` [`BYTES_PER_CELL`](super::BYTES_PER_CELL) (the tables) plus, in
/// [`ParallelClusterer::stream`], [`pending_bytes`] of span parts and sort
/// buffers (allocated up front; a part's region vector grows only when a
/// span brings it more than its margin), plus the partly filled arena
/// blocks (`REGIONS x TABLES x (BLOCK - 1) x 128` bytes = 3.9 MiB at most);
/// independent of the number of points. [`ParallelClusterer::add_points`]
/// keeps the parts of at most [`FLUSH_RECORDS`] points plus one batch.
pub struct ParallelClusterer {
    cell: f64,
    grid: Option<Grid>,
    regions: Vec<Region>,
    /// Parts waiting for the next flush, in input order, and their records.
    parts: Vec<SpanPart>,
    waiting: usize,
    /// Emptied parts, for the next spans.
    free: Arc<Mutex<Vec<SpanPart>>>,
    /// One counting-sort buffer per task.
    sorted: Vec<Sorted>,
    /// The cell records of each task's tables (see [`Table`]).
    arenas: Vec<Cells>,
    max_cells: u64,
    stats: ClusterStats,
    first_reject: Option<String>,
    /// The hot loops' AVX2 copies are taken (the CPU has AVX2 and FMA).
    avx2: bool,
}

impl ParallelClusterer {
    pub fn new(cell: f64, origin: Option<[f64; 3]>, threads: usize) -> Result<Self> {
        let grid = match origin {
            Some(o) => Some(Grid::new(o, cell)?),
            None => {
                Grid::new([0.0; 3], cell)?;
                None
            }
        };
        let tasks = threads.clamp(1, REGIONS);
        Ok(ParallelClusterer {
            cell,
            grid,
            regions: (0..REGIONS)
                .map(|_| Region {
                    tables: (0..TABLES).map(|_| Table::default()).collect(),
                })
                .collect(),
            parts: Vec::new(),
            waiting: 0,
            free: Arc::new(Mutex::new(Vec::new())),
            // Allocated here, on the caller's thread, before any batch: a
            // buffer that a pool thread allocates mid-pass comes from that
            // thread's malloc arena and stays resident after the pass
            // (measured in peak RSS: docs/bench/simplify.md), where
            // these, allocated before the first large free, are mappings
            // of their own that go back to the system when dropped.
            sorted: (0..tasks)
                .map(|_| Sorted {
                    recs: Vec::with_capacity(SORTED_RECORDS),
                    colors: Vec::new(),
                })
                .collect(),
            // Reserved (not touched: no resident pages until used) for the
            // same reason: a mapping from the start grows by mremap, where
            // growing from empty leaves the copies below the malloc mmap
            // threshold (several MiB by then) in the pool threads' arenas.
            arenas: (0..tasks)
                .map(|_| Cells::with_capacity(ARENA_RESERVE))
                .collect(),
            max_cells: NO_CELL as u64 - 1,
            stats: ClusterStats::default(),
            first_reject: None,
            avx2: crate::cpu::avx2_fma(),
        })
    }

    /// Refuses to grow past `max` cells (see [`Clusterer::with_max_cells`](super::Clusterer::with_max_cells)).
    pub fn with_max_cells(mut self, max: u64) -> Self {
        self.max_cells = max.min(NO_CELL as u64 - 1);
        self
    }

    /// Occupied cells so far (points still pending may add more).
    pub fn cells(&self) -> usize {
        self.tables().map(Table::len).sum()
    }

    fn tables(&self) -> impl Iterator<Item = &Table> {
        self.regions.iter().flat_map(|r| &r.tables)
    }

    fn check_cells(&self) -> Result<()> {
        let cells = self.cells() as u64;
        if cells > self.max_cells {
            return Err(Error::TooLarge {
                path: Default::default(),
                at: crate::error::Location::File,
                what: format!("occupied cells at cell size {}", self.cell),
                claimed: cells,
                limit: self.max_cells,
            });
        }
        Ok(())
    }

    /// Partitions one batch on `threads` rayon tasks (a slice each), then
    /// adds the parts in order (see the type's documentation).
    pub fn add_points(&mut self, batch: &PointBatch) -> Result<()> {
        use rayon::prelude::*;
        let Some(first) = batch.positions.first() else {
            return Ok(());
        };
        let grid = *self.grid.get_or_insert(Grid::new(*first, self.cell)?);
        let loc = GridLocator::new(grid);
        let tasks = self.sorted.len();
        let len = batch.len();
        let parts = (0..tasks)
            .into_par_iter()
            .map(|t| -> Result<SpanPart> {
                let mut part = SpanPart::new(len / tasks);
                part.fill_batch(&loc, batch, t * len / tasks..(t + 1) * len / tasks)?;
                Ok(part)
            })
            .collect::<Result<Vec<SpanPart>>>()?;
        self.stats.rejects.add(&batch.rejects);
        for part in parts {
            self.add_part(part)?;
        }
        Ok(())
    }

    /// Takes the next part in input order; flushes every region when
    /// [`FLUSH_RECORDS`] points wait.
    pub fn add_part(&mut self, part: SpanPart) -> Result<()> {
        self.stats.points += part.points;
        self.stats.points_with_normals += part.with_normals;
        self.stats.rejects.add(&part.rejects);
        self.waiting += part.records();
        self.parts.push(part);
        if self.waiting >= FLUSH_RECORDS {
            self.flush();
        }
        self.check_cells()
    }

    /// Pass 1 over one source: every span partitioned on the worker that
    /// parses it (from the undecoded records where
    /// [`ScanSource::fixed_points`] has them), the parts added in file
    /// order. The grid origin, when none was given, is the source's first
    /// point, as for [`ParallelClusterer::add_points`].
    pub fn stream(
        &mut self,
        source: &dyn ScanSource,
        cfg: &pipeline::Config,
        progress: &dyn pipeline::Progress,
    ) -> Result<pipeline::RunStats> {
        let grid = match self.grid {
            Some(g) => g,
            None => match first_point(source, cfg)? {
                Some(p) => *self.grid.insert(Grid::new(p, self.cell)?),
                None => return pipeline::run(source, cfg, progress, |_, _| Ok(())),
            },
        };
        let loc = GridLocator::new(grid);
        // A span of the common input (binary PLY, float positions and
        // normals: 24-byte records); other inputs' parts grow or stay
        // part empty.
        let span_records = cfg.chunk_bytes / 24;
        {
            let mut free = self.free.lock().map_err(|_| poisoned())?;
            let want = stream_parts(cfg.window, span_records);
            while free.len() + self.parts.len() < want {
                free.push(SpanPart::new(span_records));
            }
        }
        let free = Arc::clone(&self.free);
        let avx2 = self.avx2;
        let parse = |span: &ChunkSpan| -> Result<SpanPart> {
            let part = free.lock().map_err(|_| poisoned())?.pop();
            let mut part = part.unwrap_or_else(|| SpanPart::new(span_records));
            match source.fixed_points(span)? {
                Some(records) => part.fill_fixed(&loc, &records, avx2)?,
                None => {
                    if let Batch::Points(b) = source.parse(span)? {
                        part.fill_batch(&loc, &b, 0..b.len())?;
                        part.note_rejects(&b.rejects, b.first_reject);
                    }
                }
            }
            Ok(part)
        };
        pipeline::run_with(source, cfg, progress, parse, |span, part| {
            if let (None, Some(at)) = (&self.first_reject, part.first_reject) {
                self.first_reject = Some(source.info().place(span.member, at));
            }
            self.add_part(part)
        })
    }

    /// Where the first row that the readers dropped is (`FILE: line L` or
    /// `FILE: byte B`), over every source streamed so far.
    pub fn first_reject(&self) -> Option<&str> {
        self.first_reject.as_deref()
    }

    /// Adds every waiting part to its tables, each region by its owning
    /// task, and returns the parts, emptied, to the free list.
    fn flush(&mut self) {
        use rayon::prelude::*;
        let n = self.regions.len();
        let tasks = self.sorted.len();
        // Owner `t` gets regions `t n / tasks ..`.
        let mut owned: Vec<Owned> = Vec::with_capacity(tasks);
        let mut regions = &mut self.regions[..];
        for (t, (sorted, arena)) in self.sorted.iter_mut().zip(&mut self.arenas).enumerate() {
            let size = (t + 1) * n / tasks - t * n / tasks;
            let (mine, rest) = std::mem::take(&mut regions).split_at_mut(size);
            regions = rest;
            owned.push((t * n / tasks, mine, sorted, arena));
        }
        let (parts, avx2) = (&self.parts[..], self.avx2);
        owned
            .into_par_iter()
            .for_each(|(first, mine, sorted, arena)| {
                for (j, region) in mine.iter_mut().enumerate() {
                    flush_region(region, first + j, parts, sorted, arena, avx2);
                }
            });
        self.waiting = 0;
        let mut done = std::mem::take(&mut self.parts);
        done.iter_mut().for_each(SpanPart::clear);
        // A poisoned list only loses the parts for reuse.
        if let Ok(mut free) = self.free.lock() {
            free.append(&mut done);
        }
    }

    /// Adds the pending points and computes the representatives, table by
    /// table on the rayon pool, straight into the output's vectors.
    pub fn finish(mut self) -> Result<Clustering> {
        use rayon::prelude::*;
        let Some(grid) = self.grid else {
            return Err(Error::Invalid(
                "the scan holds no points to simplify".into(),
            ));
        };
        self.flush();
        self.check_cells()?;
        // Unmapping the span parts (~100 MiB) is kernel work on one
        // thread: done beside the representatives, not before them.
        let spare = (
            std::mem::take(&mut self.free),
            std::mem::take(&mut self.sorted),
        );
        let any_color = self.arenas.iter().any(Cells::any_color);
        // Region `r` belongs to task `r tasks / n` (see `flush`).
        let (n, tasks) = (self.regions.len(), self.arenas.len());
        let tables: Vec<(usize, Table)> = self
            .regions
            .into_iter()
            .enumerate()
            .flat_map(|(r, region)| {
                let owner = (0..tasks).rfind(|&t| t * n / tasks <= r).unwrap_or(0);
                region.tables.into_iter().map(move |t| (owner, t))
            })
            .collect();
        let cells: usize = tables.iter().map(|(_, t)| t.len()).sum();
        let mut out = Clustering::zeroed(
            grid,
            InputKind::Points,
            Vec::with_capacity(cells),
            cells,
            any_color,
            self.stats,
        );
        let mut rest = Represented {
            positions: &mut out.positions,
            normals: &mut out.normals,
            colors: &mut out.colors,
            counts: &mut out.counts,
        };
        let mut jobs = Vec::with_capacity(tables.len());
        for (owner, t) in &tables {
            let (mine, others) = rest.split(t.len());
            rest = others;
            jobs.push((*owner, t, mine));
        }
        let arenas = &self.arenas;
        let none = Cells::default();
        rayon::join(
            move || drop(spare),
            || {
                jobs.into_par_iter().for_each(|(owner, t, to)| {
                    let arena = arenas.get(owner).unwrap_or(&none);
                    to.fill(InputKind::Points, grid, arena, t.cells(), &t.keys);
                })
            },
        );
        for (_, t) in tables {
            out.keys.extend(t.keys);
        }
        Ok(out)
    }
}

/// The first point a source delivers (its first kept row), or `None` when
/// it has none; decodes no more than it must.
fn first_point(source: &dyn ScanSource, cfg: &pipeline::Config) -> Result<Option<[f64; 3]>> {
    for span in source.chunks(cfg.chunk_bytes.max(4096)) {
        let span = span?;
        if let Some(records) = source.fixed_points(&span)? {
            let (mut rejects, mut at) = (Rejects::default(), None);
            let mut first = None;
            // `Err` stops the decoding at the first kept row.
            let _ = records.decode(&mut rejects, &mut at, |q| {
                first = Some(q.position);
                Err(())
            });
            if first.is_some() {
                return Ok(first);
            }
        } else if let Batch::Points(b) = source.parse(&span)? {
            if let Some(&p) = b.positions.first() {
                return Ok(Some(p));
            }
        }
    }
    Ok(None)
}

fn poisoned() -> Error {
    Error::Invalid("a pass-1 worker panicked".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::NormalSource;
    use crate::simplify::cluster::{CellMap, Clusterer};
    use crate::simplify::quadric::dot;

    /// A batch of `n` points on a wavy surface in the unit square, with
    /// unit normals (every seventh point without one) and, when `colored`,
    /// colours that vary from point to point.
    fn batch(n: usize, seed: u64, colored: bool) -> PointBatch {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut b = PointBatch::default();
        for i in 0..n {
            let (u, v) = (next(), next());
            b.positions.push([u, v, 0.1 * (6.0 * u).sin() * v]);
            let n = [next() - 0.5, next() - 0.5, 1.0];
            let len = dot(n, n).sqrt();
            let none = i % 7 == 3;
            b.normals.push(match none {
                true => [0.0; 3],
                false => n.map(|c| (c / len) as f32),
            });
            b.normal_source.push(match none {
                true => NormalSource::None,
                false => NormalSource::Measured,
            });
            if colored {
                b.colors
                    .push([(i * 37) as u8, (i * 11) as u8, 200, (i % 256) as u8]);
            }
        }
        b
    }

    /// The AVX2 copies of the span fill and of the region flush give the
    /// plain ones' clustering bit for bit (same representatives, normals
    /// and counts), bad and unnormalised normals and a NaN row included,
    /// on one thread and on three.
    #[test]
    fn avx2_span_parts_are_the_plain_ones() {
        if !crate::cpu::avx2_fma() {
            eprintln!(
                "kernels compared: none (no AVX2+FMA on this CPU: the plain span fill alone runs)"
            );
            return;
        }
        eprintln!("kernels compared: span fill and region flush, AVX2 against plain");
        let b = batch(60_000, 11, false);
        let mut body = Vec::new();
        for (i, (p, n)) in b.positions.iter().zip(&b.normals).enumerate() {
            let mut n = *n;
            match i % 997 {
                1 => n = [f32::NAN, 0.0, 1.0],
                2 => n = [f32::INFINITY, 0.0, 0.0],
                3 => n = [3.0, 4.0, 0.0],
                4 => n = [1e-30, 0.0, 0.0],
                _ => {}
            }
            let x = if i == 30_001 { f32::NAN } else { p[0] as f32 };
            for v in [x, p[1] as f32, p[2] as f32, n[0], n[1], n[2]] {
                body.extend_from_slice(&v.to_le_bytes());
            }
        }
        let mut bytes = format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\nend_header\n",
            b.len()
        )
        .into_bytes();
        bytes.extend_from_slice(&body);
        let src = crate::scan::ply::PlySource::from_bytes("avx2.ply", bytes).unwrap();
        let cfg = pipeline::Config {
            chunk_bytes: 64 << 10,
            window: 3,
        };
        for threads in [1, 3] {
            let run = |avx2: bool| {
                let mut c = ParallelClusterer::new(0.02, None, threads).unwrap();
                c.avx2 = avx2;
                c.stream(&src, &cfg, &pipeline::NoProgress).unwrap();
                c.finish().unwrap()
            };
            let (a, p) = (run(true), run(false));
            assert!(a.stats.cells > 1000, "{:?}", a.stats);
            assert_eq!(a.stats, p.stats);
            assert_eq!(a.keys, p.keys);
            let bits = |v: &[[f32; 3]]| v.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>();
            assert_eq!(bits(&a.positions), bits(&p.positions));
            assert_eq!(bits(&a.normals), bits(&p.normals));
            assert_eq!(a.counts, p.counts);
        }
    }

    /// Colours live beside the cell records: a cell's colour is the rounded
    /// mean of its coloured points only (colourless points in the same
    /// cell leave it alone), the same from one clusterer as from the
    /// partitioned one on any number of tasks; an input without colours
    /// allocates no colour sums and reports no colours.
    #[test]
    fn colours_beside_the_cells() {
        let cell = 0.05;
        let (coloured, plain) = (batch(30_000, 1, true), batch(30_000, 2, false));
        let grid = Grid::new(coloured.positions[0], cell).unwrap();
        let mut want: CellMap<([u64; 4], u64)> = CellMap::default();
        for (p, c) in coloured.positions.iter().zip(&coloured.colors) {
            let e = want
                .entry(Grid::pack(grid.coords(*p).unwrap()))
                .or_default();
            for a in 0..4 {
                e.0[a] += c[a] as u64;
            }
            e.1 += 1;
        }
        let mut one = Clusterer::new(InputKind::Points, cell, None).unwrap();
        one.add_points(&coloured).unwrap();
        one.add_points(&plain).unwrap();
        let one = one.finish().unwrap();
        let of = |c: &Clustering| -> CellMap<[u8; 4]> {
            c.keys
                .iter()
                .copied()
                .zip(c.colors.iter().copied())
                .collect()
        };
        let serial = of(&one);
        assert_eq!(serial.len(), one.keys.len());
        for (key, colour) in &serial {
            let expected = want
                .get(key)
                .map_or([0; 4], |&(sum, n)| sum.map(|s| ((s + n / 2) / n) as u8));
            assert_eq!(*colour, expected, "cell {key:x}");
        }
        assert!(
            serial.values().any(|c| *c == [0; 4]),
            "some cells hold only colourless points"
        );
        for threads in [1, 3] {
            let mut par = ParallelClusterer::new(cell, None, threads).unwrap();
            par.add_points(&coloured).unwrap();
            par.add_points(&plain).unwrap();
            let par = par.finish().unwrap();
            assert_eq!(of(&par), serial);
            let counts: CellMap<u64> = one
                .keys
                .iter()
                .copied()
                .zip(one.counts.iter().copied())
                .collect();
            let par_counts: CellMap<u64> = par
                .keys
                .iter()
                .copied()
                .zip(par.counts.iter().copied())
                .collect();
            assert_eq!(par_counts, counts);
        }
        let mut par = ParallelClusterer::new(cell, None, 2).unwrap();
        par.add_points(&plain).unwrap();
        par.flush();
        assert!(par.arenas.iter().all(|a| a.colors.is_empty()));
        let plain_out = par.finish().unwrap();
        assert!(plain_out.colors.is_empty());
        assert_eq!(plain_out.stats.points, 30_000);
    }
}
