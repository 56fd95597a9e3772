//! The progress bar on stderr (indicatif): bytes/s, points/s, ETA.

use std::sync::{Mutex, OnceLock};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use ivga::pipeline::pass::{member_bytes, Inputs, Pass};
use ivga::pipeline::Progress;

/// Passes under this many bytes get no bar: they end before it would draw.
const MIN_BAR_BYTES: u64 = 4 << 20;

/// A bar over the total bytes of a list of files (the members of one run).
pub struct Bar {
    bar: Option<ProgressBar>,
    /// Bytes of the members before the current one.
    base: Vec<u64>,
}

impl Bar {
    /// `member_bytes`: the size of each input in the order they are read.
    pub fn new(member_bytes: &[u64], quiet: bool, label: &str) -> Self {
        let total: u64 = member_bytes.iter().sum();
        let mut base = Vec::with_capacity(member_bytes.len());
        let mut acc = 0;
        for b in member_bytes {
            base.push(acc);
            acc += b;
        }
        let bar = (!quiet && total >= MIN_BAR_BYTES).then(|| {
            let bar =
                ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(4));
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {bytes}/{total_bytes} {bytes_per_sec} {msg} ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_prefix(label.to_string());
            bar
        });
        Bar { bar, base }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }

    /// Progress for the `index`-th input of the list given to [`Bar::new`].
    pub fn for_input(&self, index: usize) -> InputProgress<'_> {
        InputProgress { bar: self, index }
    }
}

/// The [`Progress`] of one input of a [`Bar`]. The pipeline reports
/// offsets per member of a source; a single file is member 0, a `.conf`
/// set's members are its scans and must be listed in [`Bar::new`] in order.
pub struct InputProgress<'a> {
    bar: &'a Bar,
    index: usize,
}

impl Progress for InputProgress<'_> {
    fn update(&self, member: usize, bytes: u64, points: u64) {
        let Some(b) = &self.bar.bar else { return };
        let i = (self.index + member).min(self.bar.base.len().saturating_sub(1));
        let pos = self.bar.base.get(i).copied().unwrap_or(0) + bytes;
        b.set_position(pos);
        // Cumulative over a pass's inputs already (see Progress::update).
        let pts = points;
        let secs = b.elapsed().as_secs_f64().max(1e-3);
        b.set_message(format!(
            "{:.1} Mpts {:.1} Mpts/s",
            pts as f64 / 1e6,
            pts as f64 / 1e6 / secs
        ));
    }
}

/// One progress bar per streaming pass over a build's inputs, labelled
/// after the pass ([`Pass::label`]).
pub struct Bars {
    /// Where the sizes of the inputs' files come from.
    inputs: Option<Inputs>,
    /// The size of each file of the inputs, in the order a pass reads them
    /// ([`ivga::pipeline::pass::member_bytes`]); read at the first pass
    /// when they come from `inputs`: a library call notes its inputs
    /// before anything reads them (see ivga::pipeline::inputs).
    member_bytes: OnceLock<Vec<u64>>,
    quiet: bool,
    current: Mutex<Option<Bar>>,
}

impl Bars {
    /// Bars over `inputs`, whose sizes are read when the first pass begins.
    pub fn new(inputs: &Inputs, quiet: bool) -> Bars {
        Bars {
            inputs: Some(inputs.clone()),
            member_bytes: OnceLock::new(),
            quiet,
            current: Mutex::new(None),
        }
    }

    /// Bars over files of these sizes.
    pub fn with_sizes(member_bytes: Vec<u64>, quiet: bool) -> Bars {
        Bars {
            inputs: None,
            member_bytes: OnceLock::from(member_bytes),
            quiet,
            current: Mutex::new(None),
        }
    }
}

impl Progress for Bars {
    fn begin(&self, pass: Pass) {
        // A file that does not open fails the pass itself, with its reason;
        // its bar just has no size.
        let sizes = self.member_bytes.get_or_init(|| {
            self.inputs
                .as_ref()
                .and_then(|i| i.open().ok())
                .map(|s| member_bytes(&s))
                .unwrap_or_default()
        });
        if let Ok(mut c) = self.current.lock() {
            *c = Some(Bar::new(sizes, self.quiet, pass.label()));
        }
    }

    fn update(&self, member: usize, bytes: u64, points: u64) {
        if let Ok(c) = self.current.lock() {
            if let Some(bar) = c.as_ref() {
                bar.for_input(0).update(member, bytes, points);
            }
        }
    }

    fn end(&self, _: Pass) {
        if let Ok(mut c) = self.current.lock() {
            if let Some(bar) = c.take() {
                bar.finish();
            }
        }
    }
}

/// A bar over `len` items (points, rows, vertices) with ETA, labelled
/// `label` and counting `unit`; hidden when `quiet`.
pub fn count_bar(len: u64, quiet: bool, label: &str, unit: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr_with_hz(4));
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{label} [{{bar:30}}] {{pos}}/{{len}} {unit} ETA {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}
