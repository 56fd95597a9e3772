//! One small cell table of the partitioned clusterer (see
//! [`ParallelClusterer`](super::ParallelClusterer)): a run of
//! [`PointRecord`]s that all fall in this table goes into their cells
//! through an open-addressing index, the records themselves living in
//! blocks of the flush task's arena. Memory per table: its keys (8 bytes a
//! cell), its index (4 bytes a slot, a quarter to half full) and at most
//! one partly filled block of [`BLOCK`] records. A table is only ever
//! touched by the one flush task that owns its region.

use super::cells::{Cells, PointRecord};
use super::grid::CellKey;
use super::parallel::{spread, REGION_BITS, TABLE_BITS};

/// Cells a table takes from its task's arena at a time.
const BLOCK: usize = 32;

/// Cells each task's arena reserves up front (8 MiB of address space).
pub(super) const ARENA_RESERVE: usize = 1 << 16;

/// One table of cells: their keys in order of first sight, the arena
/// blocks that hold their records, and an open-addressing index over them.
///
/// The records live in one arena per task (a `Vec<Cell>` cut into blocks
/// of [`BLOCK`]), not in a vector per table: a thousand small vectors,
/// grown by doubling on the pool threads, left their old copies in those
/// threads' malloc arenas, resident through the later phases (measured in
/// peak RSS: docs/bench/simplify.md), where one large vector per task
/// grows in place (mremap) and goes back to the system when dropped.
#[derive(Default)]
pub(super) struct Table {
    /// Linear probing on the hash bits below the region and table bits:
    /// `slots[h]` is a cell number plus one, zero when empty; at most half
    /// full, so a look-up probes two slots on average (Knuth, TAOCP 6.4).
    slots: Vec<u32>,
    /// `log2(slots.len())`.
    slot_bits: u32,
    pub(super) keys: Vec<CellKey>,
    /// Arena block of cells `BLOCK k .. BLOCK (k + 1)`.
    blocks: Vec<u32>,
}

impl Table {
    pub(super) fn len(&self) -> usize {
        self.keys.len()
    }

    /// The home slot of `key`: the hash bits just below those that chose
    /// the region and the table (the top bits of a Fibonacci hash depend on
    /// every key bit).
    #[inline(always)]
    fn home(&self, key: CellKey) -> usize {
        ((spread(key) << (REGION_BITS + TABLE_BITS)) >> (64 - self.slot_bits)) as usize
    }

    /// Where cell number `i` of this table sits in the arena.
    #[inline(always)]
    fn at(&self, i: usize) -> usize {
        self.blocks
            .get(i / BLOCK)
            .map_or(usize::MAX, |&b| b as usize * BLOCK + i % BLOCK)
    }

    /// The arena position of `key`'s cell, a new cell when it has none.
    #[inline(always)]
    fn index(&mut self, key: CellKey, arena: &mut Cells) -> usize {
        if 2 * (self.len() + 1) > self.slots.len() {
            self.grow();
        }
        let mask = self.slots.len() - 1;
        let mut h = self.home(key);
        loop {
            match self.slots.get(h).copied() {
                Some(0) | None => break,
                Some(i) => {
                    let i = i as usize - 1;
                    if self.keys.get(i) == Some(&key) {
                        return self.at(i);
                    }
                }
            }
            h = (h + 1) & mask;
        }
        let i = self.len();
        if i.is_multiple_of(BLOCK) {
            self.blocks.push((arena.len() / BLOCK) as u32);
            arena.grow(BLOCK);
        }
        self.keys.push(key);
        if let Some(s) = self.slots.get_mut(h) {
            *s = i as u32 + 1;
        }
        self.at(i)
    }

    /// Doubles the index and re-inserts every key.
    fn grow(&mut self) {
        self.slot_bits = (self.slot_bits + 1).max(4);
        self.slots = vec![0; 1 << self.slot_bits];
        let mask = self.slots.len() - 1;
        for (i, &key) in self.keys.iter().enumerate() {
            let mut h = self.home(key);
            while self.slots.get(h).is_some_and(|&s| s != 0) {
                h = (h + 1) & mask;
            }
            if let Some(s) = self.slots.get_mut(h) {
                *s = i as u32 + 1;
            }
        }
    }

    /// The arena positions of the table's cells, in order of first sight.
    pub(super) fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).map(|i| self.at(i))
    }

    /// Reads the table's records front to back: a walk that the hardware
    /// prefetcher streams, where the points visit them in random order,
    /// one cache miss at a time (measured faster: docs/bench/simplify.md).
    /// Every field read is within 64 bytes of the last, so every cache
    /// line of the records is touched.
    fn touch(&self, arena: &Cells) {
        let touch = self.blocks.iter().fold(0u64, |s, &b| {
            let block = arena.sums.get(b as usize * BLOCK..(b as usize + 1) * BLOCK);
            block
                .unwrap_or_default()
                .iter()
                .fold(s, |s, c| s ^ c.a[0].to_bits() ^ c.normal_sum[1].to_bits())
        });
        std::hint::black_box(touch);
        std::hint::black_box(self.slots.iter().step_by(16).fold(0u32, |s, &i| s ^ i));
        std::hint::black_box(self.keys.iter().step_by(8).fold(0u64, |s, &k| s ^ k));
    }

    /// Adds `points` to their cells, in order; `colors` is empty when no
    /// point has a colour, else parallel to `points`.
    #[inline(always)]
    pub(super) fn add(&mut self, points: &[PointRecord], colors: &[[u8; 4]], arena: &mut Cells) {
        self.touch(arena);
        for (j, p) in points.iter().enumerate() {
            let i = self.index(p.key(), arena);
            arena.add_point(i, p, colors.get(j).copied().unwrap_or_default(), true);
        }
    }
}
