//! `ivga inspect` as a library call: every input read through the
//! streaming pipeline, and what it holds, how fast it was read and the
//! peak memory.
//!
//! Input: the scans ([`Inputs`]) and the pipeline's [`Config`]. Output: an
//! [`InspectReport`]: per input its header's [`ScanInfo`] and the
//! [`ScanStats`] of its points, and their total. Memory: the pipeline's
//! window (`window x chunk_bytes` of spans in flight and their batches);
//! the statistics are a fixed size. Threads: the pipeline's (rayon parses
//! spans, the caller's thread sums them). The inputs are noted as the
//! run's ([`crate::pipeline::inputs::Session`], process-wide: runs in one
//! process go one at a time), so a scan rewritten between reads is
//! reported.

use std::time::Instant;

use serde::Serialize;

use crate::error::Result;
use crate::pipeline::memory::peak_rss_bytes;
use crate::pipeline::pass::{self, Inputs, Pass};
use crate::pipeline::{self, Config, Progress};
use crate::scan::stats::ScanStats;
use crate::scan::ScanInfo;

/// One input, as read.
#[derive(Debug, Clone, Serialize)]
pub struct InputReport {
    pub info: ScanInfo,
    pub stats: ScanStats,
    pub seconds: f64,
    /// Bytes of the spans read (data only; headers excluded).
    pub data_bytes: u64,
}

/// What [`inspect`] read.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    pub inputs: Vec<InputReport>,
    pub total: ScanStats,
    pub seconds: f64,
    /// Every file's bytes (a `.conf` set's members included).
    pub file_bytes: u64,
    pub mb_per_s: f64,
    pub mpoints_per_s: f64,
    pub peak_rss_bytes: Option<u64>,
    pub threads: usize,
    pub chunk_bytes: usize,
    pub window: usize,
}

/// Reads every input once, in order, as the pass [`Pass::Inspect`].
pub fn inspect(inputs: &Inputs, cfg: &Config, progress: &dyn Progress) -> Result<InspectReport> {
    let _inputs = crate::pipeline::inputs::Session::begin(&inputs.paths);
    let start = Instant::now();
    let sources = inputs.open()?;
    let file_bytes: u64 = pass::member_bytes(&sources).iter().sum();
    let mut reports = Vec::with_capacity(sources.len());
    let mut total = ScanStats::default();
    pass::each_source(
        sources.iter().map(|s| s.as_ref()),
        Pass::Inspect,
        progress,
        |source, p| {
            let t0 = Instant::now();
            let mut stats = ScanStats::default();
            let run = pipeline::run(source, cfg, p, |_, batch| {
                stats.add(&batch);
                Ok(())
            })?;
            total.merge(&stats);
            reports.push(InputReport {
                info: source.info().clone(),
                stats,
                seconds: t0.elapsed().as_secs_f64(),
                data_bytes: run.data_bytes,
            });
            Ok(run)
        },
    )?;
    let seconds = start.elapsed().as_secs_f64();
    Ok(InspectReport {
        inputs: reports,
        mb_per_s: file_bytes as f64 / 1e6 / seconds.max(1e-9),
        mpoints_per_s: total.points as f64 / 1e6 / seconds.max(1e-9),
        total,
        seconds,
        file_bytes,
        peak_rss_bytes: peak_rss_bytes(),
        threads: rayon::current_num_threads(),
        chunk_bytes: cfg.chunk_bytes,
        window: cfg.window,
    })
}
