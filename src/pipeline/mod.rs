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
//! for faces 12 bytes per triangle. With the defaults (4 MiB spans,
//! `window = 2 x workers + 2`) on 2 workers that is 6 spans, about 24 MiB of
//! mapped pages plus, for a binary PLY with normals (24-byte records), about
//! 45 MiB of batches. Header state and per-source tables (e.g. a range grid)
//! come on top and are documented by each source.
//!
//! Why 4 MiB: measured on a 2-core VM (docs/bench/), 2-4 MiB spans read a
//! binary PLY fastest; 8 MiB and more spend the difference in page faults
//! of freshly allocated batch vectors and in cache misses, 1 MiB in
//! per-span overhead. The bake's pass 2, whose sink copies each span's
//! routed points again, streams 1 MiB spans (`bake::build`'s
//! `PASS2_CHUNK_BYTES`).
//!
//! [`run_with`] takes the caller's parse step instead of
//! [`ScanSource::parse`] (pass 1 of `ivga simplify` decodes binary records
//! straight into its partitioned cell records); the bound then counts its
//! output per span in place of `batch_bytes`.
//!
//! Threads: one producer (spawned here), `workers` rayon threads (the global
//! pool), and the caller's thread as the consumer.
//!
//! Before the consumer uses a span's batch (or its error), and after the
//! last span, it asks the source whether its files are intact
//! ([`ScanSource::check_intact`]): a file truncated under its map reads as
//! zeros ([`mmap`]), which must never reach the sink as points.
//!
//! Beside the pipeline: [`pass`] drives every file of a build through it,
//! one pass at a time; [`mmap`] maps files, [`memory`] accounts
//! for the process's memory and CPU time and tunes the allocator, [`inputs`] opens and tracks a
//! command's inputs, [`output`] writes every output atomically, [`preset`]
//! names the build's knobs.

pub mod asset;
pub mod checkpoint;
pub mod inputs;
pub mod memory;
pub mod mmap;
pub mod output;
pub mod pass;
pub mod preset;

use pass::Pass;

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
            chunk_bytes: 4 << 20,
            window: 2 * workers + 2,
        }
    }
}

/// Receives progress: of the passes over a build's inputs ([`pass`]:
/// `begin`, then updates, then `end`) and, within them, of each run as
/// its spans are consumed. The one progress interface of every streaming
/// stage; a reporter that only follows one run implements `update` alone.
pub trait Progress: Sync {
    /// A pass over the inputs begins.
    fn begin(&self, _pass: Pass) {}
    /// `bytes` of input (file offset reached in member `member`) and
    /// `points` delivered so far, both cumulative. Within one run,
    /// `member` indexes the source's members (a single file is member 0);
    /// within a pass ([`pass::stream`]), the files of all the inputs
    /// flattened in order (see [`pass::member_bytes`]), and `points`
    /// counts every input so far.
    fn update(&self, member: usize, bytes: u64, points: u64);
    /// The pass ends (also when it failed).
    fn end(&self, _pass: Pass) {}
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

/// What a parse step hands the consumer: a [`Batch`], or whatever a
/// caller's own parse ([`run_with`]) makes of a span.
pub trait Parsed: Send {
    /// Points delivered (for [`RunStats`] and progress).
    fn points(&self) -> u64;
    /// Triangles delivered.
    fn triangles(&self) -> u64;
}

impl Parsed for Batch {
    fn points(&self) -> u64 {
        match self {
            Batch::Points(p) => p.len() as u64,
            Batch::Faces(_) => 0,
        }
    }
    fn triangles(&self) -> u64 {
        match self {
            Batch::Points(_) => 0,
            Batch::Faces(f) => f.triangles.len() as u64,
        }
    }
}

/// Streams every span of `source` through `sink`, in file order.
///
/// The first error (from the source's cutting, a parse, or the sink) in file
/// order stops the run and is returned; spans after it are not delivered.
pub fn run<F>(
    source: &dyn ScanSource,
    cfg: &Config,
    progress: &dyn Progress,
    sink: F,
) -> Result<RunStats>
where
    F: FnMut(&ChunkSpan, Batch) -> Result<()>,
{
    run_with(source, cfg, progress, |span| source.parse(span), sink)
}

/// [`run`] with the caller's parse step: `parse` runs on the rayon pool,
/// any number of spans at once, and its outputs reach `sink` in file order,
/// under the same window (the memory bound then counts `parse`'s output
/// per span instead of a batch).
pub fn run_with<T, P, F>(
    source: &dyn ScanSource,
    cfg: &Config,
    progress: &dyn Progress,
    parse: P,
    mut sink: F,
) -> Result<RunStats>
where
    T: Parsed,
    P: Fn(&ChunkSpan) -> Result<T> + Sync,
    F: FnMut(&ChunkSpan, T) -> Result<()>,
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
    let (out_tx, out_rx) = bounded::<(u64, ChunkSpan, Result<T>)>(window);

    let mut stats = RunStats::default();
    let result = std::thread::scope(|scope| {
        let cancel = &cancel;
        let parse = &parse;
        scope.spawn(move || {
            // `in_place_scope` runs this loop on the producer thread itself:
            // `rayon::scope` would run it on a pool worker, which then blocks
            // in `token_rx.recv()`, leaving one worker fewer for parsing (and
            // none, a deadlock, on a one-thread pool).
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
                                let parsed = parse(&span);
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
        let mut pending: BTreeMap<u64, (ChunkSpan, Result<T>)> = BTreeMap::new();
        let outcome: Result<()> = (|| {
            for (seq, span, parsed) in out_rx.iter() {
                pending.insert(seq, (span, parsed));
                while let Some((span, parsed)) = pending.remove(&next) {
                    next += 1;
                    // A file truncated under its mapping reads as zeros
                    // past its new end: neither the batch nor a parse error
                    // from those zeros is what the file holds.
                    source.check_intact()?;
                    let batch = parsed?;
                    stats.spans += 1;
                    stats.data_bytes += span.bytes.end - span.bytes.start;
                    stats.points += batch.points();
                    stats.triangles += batch.triangles();
                    sink(&span, batch)?;
                    source.release(span.member, span.bytes.end);
                    progress.update(span.member, span.bytes.end, stats.points);
                    let _ = token_tx.send(());
                }
            }
            source.check_intact()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::{Error, Location};
    use crate::scan::{PointBatch, ScanInfo};
    use std::sync::atomic::AtomicUsize;
    use std::sync::Mutex;

    /// A source of `n` one-record spans whose parse takes a pseudo-random
    /// time, so that spans finish out of order.
    struct Fake {
        info: ScanInfo,
        n: u64,
        fail_cut_at: Option<u64>,
        fail_parse_at: Option<u64>,
        in_flight: AtomicUsize,
        max_in_flight: AtomicUsize,
        released: Mutex<Vec<u64>>,
    }

    impl Fake {
        fn new(n: u64) -> Self {
            Fake {
                info: ScanInfo {
                    path: "fake".into(),
                    encoding: crate::scan::Encoding::Text,
                    file_bytes: n * 10,
                    elements: vec![],
                    declared_points: Some(n),
                    declared_faces: None,
                    has_normals: false,
                    has_colors: false,
                    layout: String::new(),
                    comments: vec![],
                    members: vec![],
                },
                n,
                fail_cut_at: None,
                fail_parse_at: None,
                in_flight: AtomicUsize::new(0),
                max_in_flight: AtomicUsize::new(0),
                released: Mutex::new(vec![]),
            }
        }
    }

    impl ScanSource for Fake {
        fn info(&self) -> &ScanInfo {
            &self.info
        }
        fn chunks(&self, _: usize) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
            Box::new((0..self.n).map(move |i| {
                if Some(i) == self.fail_cut_at {
                    return Err(Error::parse(
                        "fake",
                        Location::Byte(i * 10),
                        "a record",
                        "garbage",
                    ));
                }
                Ok(ChunkSpan {
                    member: 0,
                    element: 0,
                    first_record: i,
                    records: 1,
                    bytes: i * 10..(i + 1) * 10,
                    first_line: 0,
                })
            }))
        }
        fn parse(&self, span: &ChunkSpan) -> Result<Batch> {
            let now = self.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
            self.max_in_flight.fetch_max(now, Ordering::SeqCst);
            let i = span.first_record;
            // xorshift of the index: 0..2 ms, so later spans often finish first.
            let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5555;
            x ^= x >> 29;
            std::thread::sleep(Duration::from_micros(x % 2000));
            if Some(i) == self.fail_parse_at {
                return Err(Error::parse(
                    "fake",
                    Location::Byte(i * 10),
                    "a number",
                    "x",
                ));
            }
            Ok(Batch::Points(PointBatch {
                first_row: i,
                positions: vec![[i as f64, 0.0, 0.0]],
                ..PointBatch::default()
            }))
        }
        fn release(&self, _: usize, offset: u64) {
            self.released.lock().unwrap().push(offset);
        }
    }

    fn collect(src: &Fake, window: usize) -> (Result<RunStats>, Vec<u64>) {
        let mut seen = vec![];
        let cfg = Config {
            chunk_bytes: 4096,
            window,
        };
        let r = run(src, &cfg, &NoProgress, |_, b| {
            // The sink counts as "in flight" until it returns.
            if let Batch::Points(p) = b {
                seen.push(p.first_row);
            }
            src.in_flight.fetch_sub(1, Ordering::SeqCst);
            Ok(())
        });
        (r, seen)
    }

    #[test]
    fn delivers_every_span_in_file_order() {
        let src = Fake::new(200);
        let (r, seen) = collect(&src, 5);
        let stats = r.unwrap();
        assert_eq!(seen, (0..200).collect::<Vec<_>>());
        assert_eq!(stats.points, 200);
        assert_eq!(stats.data_bytes, 2000);
        // Pages are released in order, up to the end of the last span.
        let rel = src.released.lock().unwrap();
        assert!(rel.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(rel.last(), Some(&2000));
    }

    #[test]
    fn never_has_more_than_window_spans_in_flight() {
        for window in [1, 2, 3, 8] {
            let src = Fake::new(100);
            let (r, _) = collect(&src, window);
            r.unwrap();
            let max = src.max_in_flight.load(Ordering::SeqCst);
            assert!(max <= window, "window {window}: {max} spans in flight");
        }
    }

    #[test]
    fn a_cut_error_arrives_after_the_spans_before_it() {
        let mut src = Fake::new(50);
        src.fail_cut_at = Some(20);
        let (r, seen) = collect(&src, 4);
        let e = r.unwrap_err();
        assert!(e.to_string().contains("byte 200"), "{e}");
        assert_eq!(seen, (0..20).collect::<Vec<_>>());
    }

    #[test]
    fn a_parse_error_stops_the_run_in_file_order() {
        let mut src = Fake::new(50);
        src.fail_parse_at = Some(7);
        let (r, seen) = collect(&src, 6);
        assert!(r.unwrap_err().to_string().contains("byte 70"));
        assert_eq!(seen, (0..7).collect::<Vec<_>>());
    }

    #[test]
    fn a_sink_error_stops_the_run() {
        let src = Fake::new(1000);
        let cfg = Config {
            chunk_bytes: 4096,
            window: 4,
        };
        let mut n = 0;
        let r = run(&src, &cfg, &NoProgress, |_, _| {
            n += 1;
            if n == 3 {
                Err(Error::Invalid("sink full".into()))
            } else {
                Ok(())
            }
        });
        assert!(matches!(r, Err(Error::Invalid(_))));
        assert_eq!(n, 3);
    }
}
