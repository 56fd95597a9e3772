//! Bounded, ordered, parallel streaming of a scan's data.
//!
//! How it works: a producer thread asks the [`ScanSource`] to cut its data
//! into [`ChunkSpan`]s of about `chunk_bytes` each (binary data at record
//! boundaries, text at line boundaries). Each span is parsed on the rayon
//! pool; parsed [`Batch`]es go through a bounded crossbeam channel to the
//! consumer, which runs on the calling thread, puts them back in file order
//! and hands them to the caller's sink one at a time. Once a span has been
//! consumed, the file pages behind it are released (`madvise`), so resident
//! memory does not grow with the file.
//!
//! Memory bound: the producer may not issue span `k` before span
//! `k - window` has been consumed (a token ring of `window` slots), so at
//! most `window` spans are in flight anywhere (being parsed, queued, waiting
//! for reordering, or in the sink). The pipeline therefore holds at most
//! `window x (chunk_bytes of mapped input + batch_bytes(chunk_bytes))` bytes,
//! where `batch_bytes` is the size of a span's parsed batch: at most 45 bytes
//! per point (24 of f64 position, 12 of normal, 1 of flag, 4 of colour,
//! plus vector slack), i.e. `batch_bytes(c) <= 45 * c / record_bytes`, and
//! for faces 12 bytes per triangle. With the defaults (8 MiB spans,
//! `window = 2 x workers + 2`) on 2 workers that is 6 spans, about 48 MiB of
//! mapped pages plus, for a binary PLY with normals (24-byte records), about
//! 90 MiB of batches. Header state and per-source tables (e.g. a range grid)
//! come on top and are documented by each source.
//!
//! Threads: one producer (spawned here), `workers` rayon threads (the global
//! pool), and the caller's thread as the consumer.

pub mod mmap;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crossbeam_channel::bounded;

use crate::error::Result;
use crate::scan::{Batch, ChunkSpan, ScanSource};

/// Tuning of a pipeline run.
#[derive(Debug, Clone)]
pub struct Config {
    /// Target size of one span of input, in bytes.
    pub chunk_bytes: usize,
    /// Spans in flight at most (see the module docs for the memory bound).
    pub window: usize,
}

impl Default for Config {
    fn default() -> Self {
        let workers = rayon::current_num_threads().max(1);
        Config {
            chunk_bytes: 8 << 20,
            window: 2 * workers + 2,
        }
    }
}

/// Receives progress as spans are consumed.
pub trait Progress: Sync {
    /// `bytes` of input (file offset reached in the current member) and
    /// `points` delivered so far, both cumulative.
    fn update(&self, member: usize, bytes: u64, points: u64);
}

/// A [`Progress`] that ignores everything.
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&self, _: usize, _: u64, _: u64) {}
}

/// What one run moved.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    pub spans: u64,
    /// Sum of the spans' byte lengths (data only; headers excluded).
    pub data_bytes: u64,
    pub points: u64,
    pub triangles: u64,
    pub elapsed: Duration,
}

/// Streams every span of `source` through `sink`, in file order.
///
/// The first error (from the source's cutting, a parse, or the sink) in file
/// order stops the run and is returned; spans after it are not delivered.
pub fn run<F>(
    source: &dyn ScanSource,
    cfg: &Config,
    progress: &dyn Progress,
    mut sink: F,
) -> Result<RunStats>
where
    F: FnMut(&ChunkSpan, Batch) -> Result<()>,
{
    let start = Instant::now();
    let window = cfg.window.max(1);
    let chunk_bytes = cfg.chunk_bytes.max(4096);
    let cancel = AtomicBool::new(false);

    let (token_tx, token_rx) = bounded::<()>(window);
    for _ in 0..window {
        // Cannot fail: the channel has exactly `window` slots.
        let _ = token_tx.send(());
    }
    let (out_tx, out_rx) = bounded::<(u64, ChunkSpan, Result<Batch>)>(window);

    let mut stats = RunStats::default();
    let result = std::thread::scope(|scope| {
        let cancel = &cancel;
        scope.spawn(move || {
            // In place: the producer loop blocks on tokens, and must not
            // occupy a pool thread that the parse jobs need (with several
            // runs at once on a small pool, that deadlocked).
            rayon::in_place_scope(|pool| {
                for (seq, span) in source.chunks(chunk_bytes).enumerate() {
                    if token_rx.recv().is_err() || cancel.load(Ordering::Relaxed) {
                        return;
                    }
                    let seq = seq as u64;
                    match span {
                        Ok(span) => {
                            let out_tx = out_tx.clone();
                            pool.spawn(move |_| {
                                if cancel.load(Ordering::Relaxed) {
                                    return;
                                }
                                let parsed = source.parse(&span);
                                let _ = out_tx.send((seq, span, parsed));
                            });
                        }
                        Err(e) => {
                            let empty = ChunkSpan {
                                member: 0,
                                element: 0,
                                first_record: 0,
                                records: 0,
                                bytes: 0..0,
                                first_line: 0,
                            };
                            let _ = out_tx.send((seq, empty, Err(e)));
                            return;
                        }
                    }
                }
            });
            drop(out_tx);
        });

        let mut next = 0u64;
        let mut pending: BTreeMap<u64, (ChunkSpan, Result<Batch>)> = BTreeMap::new();
        let outcome: Result<()> = (|| {
            for (seq, span, parsed) in out_rx.iter() {
                pending.insert(seq, (span, parsed));
                while let Some((span, parsed)) = pending.remove(&next) {
                    next += 1;
                    let batch = parsed?;
                    stats.spans += 1;
                    stats.data_bytes += span.bytes.end - span.bytes.start;
                    match &batch {
                        Batch::Points(p) => stats.points += p.len() as u64,
                        Batch::Faces(f) => stats.triangles += f.triangles.len() as u64,
                    }
                    sink(&span, batch)?;
                    source.release(span.member, span.bytes.end);
                    progress.update(span.member, span.bytes.end, stats.points);
                    let _ = token_tx.send(());
                }
            }
            Ok(())
        })();
        if outcome.is_err() {
            cancel.store(true, Ordering::Relaxed);
        }
        // Dropping the receiver and the token sender unblocks the producer
        // and any worker still trying to send.
        drop(out_rx);
        drop(token_tx);
        outcome
    });
    stats.elapsed = start.elapsed();
    result.map(|()| stats)
}
