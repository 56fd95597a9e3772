//! The passes of a build over its scan files: the files ([`Inputs`]), which
//! pass is running ([`Pass`]), and the driver that streams every file of a
//! pass through [`super::run_with`] in turn ([`stream`], [`stream_with`],
//! [`each_source`]), numbering progress across all of them.
//!
//! Input: the open sources of one build. Output: their batches (or the
//! caller's parse of each span), in file order, to the caller's sink, and
//! [`Progress`] reports with `member` counted over the files of every
//! source together (a `.conf` set counts each of its scans; see
//! [`member_bytes`]) and `points` over the whole pass. Memory and threads:
//! those of [`super::run_with`], one source at a time; nothing here holds
//! data.
//!
//! Every streaming stage uses this driver: the simplifier's sample, pass 1
//! and pass 2, the bake, the measuring pass and the renderer's splats, so
//! that none borrows another stage's.

use std::path::PathBuf;

use serde::Serialize;

use super::{Config, Parsed, Progress, RunStats};
use crate::error::Result;
use crate::scan::{self, Batch, ChunkSpan, OpenOptions, ScanSource};

/// The scan files of one build.
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    pub paths: Vec<PathBuf>,
    pub options: OpenOptions,
}

impl Inputs {
    /// Opens every file (headers only; the data is mapped, not read).
    pub fn open(&self) -> Result<Vec<Box<dyn ScanSource>>> {
        self.paths
            .iter()
            .map(|p| scan::open(p, &self.options))
            .collect()
    }

    /// The files' paths, for messages.
    pub fn names(&self) -> String {
        self.paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The streaming passes, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pass {
    /// `ivga inspect`: every point read and counted.
    Inspect,
    /// Drawing the sample for a triangle-count target.
    Sample,
    /// Pass 1: clustering.
    Cluster,
    /// Pass 2: quality against the original points.
    Quality,
    /// The bake's pass: every point splatted into its triangle's tile.
    Bake,
    /// Measuring baked normals against the points' own.
    Measure,
    /// The appearance check's view planner: where the scan is densest.
    Density,
    /// The renderer's first splat pass: the depth of the nearest points.
    Depth,
    /// The renderer's second splat pass: normals within the depth band.
    Normals,
}

impl Pass {
    /// The label of the pass's progress bar.
    pub fn label(self) -> &'static str {
        match self {
            Pass::Inspect => "inspect",
            Pass::Sample => "sample",
            Pass::Cluster => "pass 1",
            Pass::Quality => "pass 2",
            Pass::Bake => "bake",
            Pass::Measure => "measure",
            Pass::Density => "density",
            Pass::Depth => "depth",
            Pass::Normals => "normals",
        }
    }
}

/// The size of each file read by a pass, in the order [`Progress`] numbers
/// them.
pub fn member_bytes(sources: &[Box<dyn ScanSource>]) -> Vec<u64> {
    sources
        .iter()
        .flat_map(|s| source_member_bytes(s.as_ref()))
        .collect()
}

/// The size of each file of one source: its members, or the file itself.
pub fn source_member_bytes(s: &dyn ScanSource) -> Vec<u64> {
    let info = s.info();
    if info.members.is_empty() {
        vec![info.file_bytes]
    } else {
        info.members.iter().map(|m| m.file_bytes).collect()
    }
}

/// Runs `sink` over every batch of every source, reporting `pass`.
pub fn stream(
    sources: &[Box<dyn ScanSource>],
    cfg: &Config,
    pass: Pass,
    progress: &dyn Progress,
    sink: impl FnMut(Batch) -> Result<()>,
) -> Result<()> {
    stream_with(sources, cfg, pass, progress, |s, span| s.parse(span), sink)
}

/// [`stream`] with the caller's parse step (see [`super::run_with`]):
/// `parse` runs on the rayon pool with the span's source, and its outputs
/// reach `sink` in file order.
pub fn stream_with<T: Parsed>(
    sources: &[Box<dyn ScanSource>],
    cfg: &Config,
    pass: Pass,
    progress: &dyn Progress,
    parse: impl Fn(&dyn ScanSource, &ChunkSpan) -> Result<T> + Sync,
    mut sink: impl FnMut(T) -> Result<()>,
) -> Result<()> {
    each_source(
        sources.iter().map(|s| s.as_ref()),
        pass,
        progress,
        |source, p| super::run_with(source, cfg, p, |span| parse(source, span), |_, b| sink(b)),
    )
}

/// The driver under [`stream_with`], for a caller that runs each source
/// itself: `run` is called for each source in turn, with the progress to
/// hand its pipeline run, between `progress.begin(pass)` and
/// `progress.end(pass)` (which is called on an error too). The first
/// error stops the pass and is returned.
pub fn each_source<'a>(
    sources: impl IntoIterator<Item = &'a dyn ScanSource>,
    pass: Pass,
    progress: &dyn Progress,
    mut run: impl FnMut(&'a dyn ScanSource, &dyn Progress) -> Result<RunStats>,
) -> Result<()> {
    progress.begin(pass);
    let mut first_member = 0;
    let mut points_before = 0;
    let result = sources.into_iter().try_for_each(|source| {
        let p = Offset {
            inner: progress,
            first_member,
            points_before,
        };
        let stats = run(source, &p)?;
        first_member += source.info().members.len().max(1);
        points_before += stats.points;
        Ok(())
    });
    progress.end(pass);
    result
}

/// Numbers a pipeline run's progress within all the inputs of a pass.
struct Offset<'a> {
    inner: &'a dyn Progress,
    first_member: usize,
    points_before: u64,
}

impl Progress for Offset<'_> {
    fn update(&self, member: usize, bytes: u64, points: u64) {
        self.inner.update(
            self.first_member + member,
            bytes,
            self.points_before + points,
        );
    }
}
