//! The one progress display of a command on stderr. Input: the library's
//! [`Progress`] reports (a pass begins, bytes and points so far, the pass
//! ends) and the command's [`Plan`] (which passes it expects, each weighted
//! by its expected cost). Output: on a terminal, one bar for the current
//! stage (`[n/m] name`, bytes, throughput, its ETA, and the whole job's
//! progress and ETA), and a line per finished stage; on anything else
//! (a pipe, a log file, `--json`'s stderr) the lines alone; nothing with
//! `-q`. Memory: a few hundred bytes a stage; reports may come from any
//! thread (one lock, taken per update).
//!
//! A stage line reads, for example,
//! `ivga: [2/3] pass 1: 480.0 MB, 20.00 Mpoints in 12.35 s (38.9 MB/s,
//! 1.62 Mpoints/s); peak resident 300.0 MiB; 0.0 MB read from storage;
//! job 45%`: `tools/bench/scale.sh` parses it, so its shape is kept.

use std::io::{IsTerminal, Write};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use ivga::pipeline::memory::{peak_rss_bytes, storage_read_bytes};
use ivga::pipeline::pass::{member_bytes, Inputs, Pass};
use ivga::pipeline::Progress;

/// Passes under this many bytes get no bar: they end before it would draw.
const MIN_BAR_BYTES: u64 = 4 << 20;

/// The cost of reading one byte of input in `pass`, relative to pass 1's
/// (the clustering). Every pass of a build reads the whole input, so these
/// alone set how the job's progress is split between stages. From the
/// figures of docs/bench/ on this 2-core machine: pass 1 at about 38
/// Mpoints/s (simplify.md), the quality pass parsing everything and
/// measuring a 2^20-point sample at about a third of that (simplify.md,
/// issue 23), the bake's pass at about 10 Mpoints/s (bake.md); the sample
/// only parses; the measuring pass looks up every point as the bake does.
pub fn pass_cost(pass: Pass) -> f64 {
    match pass {
        Pass::Inspect | Pass::Sample => 0.5,
        Pass::Cluster => 1.0,
        Pass::Quality => 2.5,
        Pass::Bake | Pass::Measure => 4.0,
        Pass::Density => 1.0,
        Pass::Depth | Pass::Normals => 3.0,
    }
}

/// How the display shows itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// `-q`: nothing.
    Hidden,
    /// A line per finished stage.
    Lines,
    /// A live bar, and the lines above it.
    Bar,
}

impl Mode {
    /// Bars on a terminal only, and not under `--json` (whose stderr is
    /// then a record of the stages beside the JSON on stdout).
    pub fn detect(quiet: bool, json: bool) -> Mode {
        if quiet {
            Mode::Hidden
        } else if !json && std::io::stderr().is_terminal() {
            Mode::Bar
        } else {
            Mode::Lines
        }
    }
}

/// The passes a command expects, in order. A pass that begins and is not
/// next in the plan is inserted; planned passes it skips over did not run
/// and leave the plan (so that `m` in `[n/m]` stays true).
#[derive(Debug, Clone, Default)]
pub struct Plan {
    passes: Vec<Pass>,
    /// No plan: passes are numbered as they come, without a total.
    open: bool,
}

impl Plan {
    pub fn new(passes: Vec<Pass>) -> Plan {
        Plan {
            passes,
            open: false,
        }
    }

    /// For a command whose passes are not known before it runs.
    pub fn open() -> Plan {
        Plan {
            passes: Vec::new(),
            open: true,
        }
    }

    /// `ivga simplify`: the sample (for `--triangles`), pass 1, pass 2.
    pub fn simplify(sample: bool) -> Plan {
        let mut p = Vec::new();
        if sample {
            p.push(Pass::Sample);
        }
        p.extend([Pass::Cluster, Pass::Quality]);
        Plan::new(p)
    }

    /// `ivga build`: the simplification's passes, the bake, the measure.
    pub fn build(sample: bool, measure: bool) -> Plan {
        let mut p = Plan::simplify(sample);
        p.passes.extend(Plan::rebake(measure).passes);
        p
    }

    /// `ivga bake`: the bake, and the measuring pass if asked.
    pub fn rebake(measure: bool) -> Plan {
        let mut p = vec![Pass::Bake];
        if measure {
            p.push(Pass::Measure);
        }
        Plan::new(p)
    }

    /// Each stage's share of the whole job, for passes reading
    /// `input_bytes` each: its bytes times [`pass_cost`], over the sum.
    pub fn weights(&self, input_bytes: u64) -> Vec<f64> {
        let w: Vec<f64> = self
            .passes
            .iter()
            .map(|&p| input_bytes as f64 * pass_cost(p))
            .collect();
        let total: f64 = w.iter().sum();
        if total > 0.0 {
            w.iter().map(|x| x / total).collect()
        } else {
            // Empty inputs: the stages count alike.
            vec![1.0 / w.len().max(1) as f64; w.len()]
        }
    }

    /// Makes `pass` the stage at `done` (passes planned before it and not
    /// run are dropped) and returns that index.
    fn enter(&mut self, done: usize, pass: Pass) -> usize {
        match self.passes.iter().skip(done).position(|&p| p == pass) {
            Some(k) => {
                self.passes.drain(done..done + k);
            }
            None => self.passes.insert(done.min(self.passes.len()), pass),
        }
        done
    }
}

/// The stage being run.
struct Current {
    start: Instant,
    /// Bytes of input reached, over all its files.
    bytes: u64,
    points: u64,
    read_before: Option<u64>,
    bar: Option<ProgressBar>,
}

struct State {
    plan: Plan,
    /// Stages finished.
    done: usize,
    current: Option<Current>,
    out: Box<dyn Write + Send>,
}

/// The display of one command's passes over its inputs: implements
/// [`Progress`], so the library reports to it as to any other.
pub struct Stages {
    mode: Mode,
    /// Where the sizes of the inputs' files come from.
    inputs: Option<Inputs>,
    /// The size of each file of the inputs, in the order a pass reads them
    /// ([`ivga::pipeline::pass::member_bytes`]); read at the first pass
    /// when they come from `inputs`: a library call notes its inputs
    /// before anything reads them (see ivga::pipeline::inputs).
    member_bytes: OnceLock<Vec<u64>>,
    job_start: Instant,
    state: Mutex<State>,
}

impl Stages {
    /// The display of `plan` over `inputs`, whose sizes are read when the
    /// first pass begins.
    pub fn new(inputs: &Inputs, plan: Plan, mode: Mode) -> Stages {
        Stages::make(Some(inputs.clone()), OnceLock::new(), plan, mode)
    }

    /// The display of `plan` over files of these sizes.
    pub fn with_sizes(member_bytes: Vec<u64>, plan: Plan, mode: Mode) -> Stages {
        Stages::make(None, OnceLock::from(member_bytes), plan, mode)
    }

    fn make(inputs: Option<Inputs>, sizes: OnceLock<Vec<u64>>, plan: Plan, mode: Mode) -> Stages {
        Stages {
            mode,
            inputs,
            member_bytes: sizes,
            job_start: Instant::now(),
            state: Mutex::new(State {
                plan,
                done: 0,
                current: None,
                out: Box::new(std::io::stderr()),
            }),
        }
    }

    /// Writes the stage lines to `out` instead of stderr.
    #[cfg(test)]
    fn write_lines_to(self, out: Box<dyn Write + Send>) -> Stages {
        if let Ok(mut s) = self.state.lock() {
            s.out = out;
        }
        self
    }

    fn sizes(&self) -> &[u64] {
        // A file that does not open fails the pass itself, with its reason;
        // its display just has no size.
        self.member_bytes.get_or_init(|| {
            self.inputs
                .as_ref()
                .and_then(|i| i.open().ok())
                .map(|s| member_bytes(&s))
                .unwrap_or_default()
        })
    }

    fn total_bytes(&self) -> u64 {
        self.sizes().iter().sum()
    }

    /// `[n/m] name` of the stage at `index`.
    fn stage_name(plan: &Plan, index: usize, pass: Pass) -> String {
        if plan.open {
            format!("[{}] {}", index + 1, pass.label())
        } else {
            format!("[{}/{}] {}", index + 1, plan.passes.len(), pass.label())
        }
    }

    /// The job's progress: the finished stages' weights and the current
    /// one's share of its bytes.
    fn job_fraction(&self, s: &State, stage_fraction: f64) -> f64 {
        if s.plan.open {
            return f64::NAN;
        }
        let w = s.plan.weights(self.total_bytes());
        let before: f64 = w.iter().take(s.done).sum();
        let now = w.get(s.done).copied().unwrap_or(0.0) * stage_fraction.clamp(0.0, 1.0);
        (before + now).min(1.0)
    }
}

/// `12.3 s`, `4m05s`, `1h02m`.
fn duration(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    if secs < 60.0 {
        format!("{secs:.1} s")
    } else if s < 3600 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{}h{:02}m", s / 3600, s / 60 % 60)
    }
}

impl Progress for Stages {
    fn begin(&self, pass: Pass) {
        if self.mode == Mode::Hidden {
            return;
        }
        let total = self.total_bytes();
        let Ok(mut s) = self.state.lock() else { return };
        let done = s.done;
        let index = s.plan.enter(done, pass);
        let bar = (self.mode == Mode::Bar && total >= MIN_BAR_BYTES).then(|| {
            let bar =
                ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(4));
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix} [{bar:25}] {bytes}/{total_bytes} {bytes_per_sec} ETA {eta} | {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_prefix(Stages::stage_name(&s.plan, index, pass));
            bar
        });
        s.current = Some(Current {
            start: Instant::now(),
            bytes: 0,
            points: 0,
            read_before: storage_read_bytes(),
            bar,
        });
    }

    fn update(&self, member: usize, bytes: u64, points: u64) {
        if self.mode == Mode::Hidden {
            return;
        }
        let sizes = self.sizes();
        let i = member.min(sizes.len().saturating_sub(1));
        let pos = sizes.iter().take(i).sum::<u64>() + bytes;
        let total = self.total_bytes();
        let Ok(mut s) = self.state.lock() else { return };
        let Some(c) = s.current.as_mut() else { return };
        c.bytes = pos;
        c.points = points;
        let Some(bar) = c.bar.clone() else { return };
        let secs = c.start.elapsed().as_secs_f64().max(1e-3);
        let rate = points as f64 / 1e6 / secs;
        let job = self.job_fraction(&s, pos as f64 / total.max(1) as f64);
        bar.set_position(pos);
        let elapsed = self.job_start.elapsed().as_secs_f64();
        bar.set_message(if job > 0.0 {
            format!(
                "{rate:.1} Mpts/s | job {:.0}%, ETA {}",
                100.0 * job,
                duration(elapsed * (1.0 - job) / job)
            )
        } else {
            format!("{rate:.1} Mpts/s")
        });
    }

    fn end(&self, pass: Pass) {
        if self.mode == Mode::Hidden {
            return;
        }
        let Ok(mut s) = self.state.lock() else { return };
        let Some(c) = s.current.take() else { return };
        if let Some(b) = &c.bar {
            b.finish_and_clear();
        }
        let name = Stages::stage_name(&s.plan, s.done, pass);
        s.done += 1;
        let job = self.job_fraction(&s, 0.0);
        let secs = c.start.elapsed().as_secs_f64();
        let mib = |b: Option<u64>| b.map_or(f64::NAN, |b| b as f64 / (1u64 << 20) as f64);
        let read = match (c.read_before, storage_read_bytes()) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e6,
            _ => f64::NAN,
        };
        let mut line = format!(
            "ivga: {name}: {:.1} MB, {:.2} Mpoints in {secs:.2} s ({:.1} MB/s, {:.2} Mpoints/s); \
             peak resident {:.1} MiB; {read:.1} MB read from storage",
            c.bytes as f64 / 1e6,
            c.points as f64 / 1e6,
            c.bytes as f64 / 1e6 / secs.max(1e-9),
            c.points as f64 / 1e6 / secs.max(1e-9),
            mib(peak_rss_bytes()),
        );
        if job.is_finite() {
            line += &format!("; job {:.0}%", 100.0 * job);
        }
        // A closed stderr must not fail the build.
        let _ = writeln!(s.out, "{line}");
    }
}

/// The display of `ivga light`'s grids, one stage each, in the form of
/// [`Stages`]: a bar over the grid's vertices on a terminal, a line per
/// grid (`ivga: [k] grid NAME: V vertices in S s (R vertices/s); peak
/// resident M MiB`) otherwise, nothing with `-q`. The number of grids is
/// known only as they come (objects without one are skipped), hence no
/// total.
pub struct Grids {
    mode: Mode,
    state: Mutex<GridState>,
}

struct GridState {
    done: usize,
    current: Option<(String, u64, Instant, ProgressBar)>,
    out: Box<dyn Write + Send>,
}

impl Grids {
    pub fn new(mode: Mode) -> Grids {
        Grids {
            mode,
            state: Mutex::new(GridState {
                done: 0,
                current: None,
                out: Box::new(std::io::stderr()),
            }),
        }
    }

    #[cfg(test)]
    fn write_lines_to(self, out: Box<dyn Write + Send>) -> Grids {
        if let Ok(mut s) = self.state.lock() {
            s.out = out;
        }
        self
    }
}

impl ivga::light::lit::GridProgress for Grids {
    fn begin(&self, object: &str, vertices: u64) {
        if self.mode == Mode::Hidden {
            return;
        }
        let Ok(mut s) = self.state.lock() else { return };
        let label = format!("[{}] grid {object}", s.done + 1);
        let bar = count_bar(vertices, self.mode != Mode::Bar, &label, "vertices");
        s.current = Some((object.to_string(), vertices, Instant::now(), bar));
    }

    fn advance(&self, vertices: u64) {
        if let Ok(s) = self.state.lock() {
            if let Some((_, _, _, bar)) = &s.current {
                bar.inc(vertices);
            }
        }
    }

    fn end(&self) {
        let Ok(mut s) = self.state.lock() else { return };
        let Some((object, vertices, start, bar)) = s.current.take() else {
            return;
        };
        bar.finish_and_clear();
        s.done += 1;
        let secs = start.elapsed().as_secs_f64();
        let line = format!(
            "ivga: [{}] grid {object}: {vertices} vertices in {secs:.2} s ({:.0} vertices/s); \
             peak resident {:.1} MiB",
            s.done,
            vertices as f64 / secs.max(1e-9),
            peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / (1u64 << 20) as f64),
        );
        let _ = writeln!(s.out, "{line}");
    }
}

/// A bar over the total bytes of a list of files: `ivga generate` and
/// `ivga convert`, which run one pass of their own.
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
        let secs = b.elapsed().as_secs_f64().max(1e-3);
        b.set_message(format!(
            "{:.1} Mpts {:.1} Mpts/s",
            points as f64 / 1e6,
            points as f64 / 1e6 / secs
        ));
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A `Write` whose bytes the test reads back.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);

    impl Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Sink {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    #[test]
    fn weights_are_each_pass_cost_over_the_sum() {
        let w = Plan::build(false, false).weights(1000);
        let costs = [
            pass_cost(Pass::Cluster),
            pass_cost(Pass::Quality),
            pass_cost(Pass::Bake),
        ];
        let sum: f64 = costs.iter().sum();
        assert_eq!(w.len(), 3);
        for (w, c) in w.iter().zip(costs) {
            assert!((w - c / sum).abs() < 1e-12, "{w} vs {}", c / sum);
        }
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn weights_of_empty_inputs_count_the_stages_alike() {
        assert_eq!(Plan::rebake(true).weights(0), vec![0.5, 0.5]);
    }

    #[test]
    fn plans_list_the_optional_passes_only_when_asked() {
        assert_eq!(
            Plan::build(true, true).passes,
            [
                Pass::Sample,
                Pass::Cluster,
                Pass::Quality,
                Pass::Bake,
                Pass::Measure
            ]
        );
        assert_eq!(Plan::simplify(false).passes, [Pass::Cluster, Pass::Quality]);
    }

    #[test]
    fn a_pass_that_skips_planned_ones_drops_them_and_an_unplanned_one_is_inserted() {
        let mut p = Plan::build(true, false);
        // A mesh input: no sample, straight to pass 1.
        assert_eq!(p.enter(0, Pass::Cluster), 0);
        assert_eq!(p.passes, [Pass::Cluster, Pass::Quality, Pass::Bake]);
        assert_eq!(p.enter(1, Pass::Measure), 1);
        assert_eq!(
            p.passes,
            [Pass::Cluster, Pass::Measure, Pass::Quality, Pass::Bake]
        );
    }

    /// Runs `passes` through a Lines display over 2 files of 1 MB and
    /// 3 MB, reporting the end of each.
    fn lines_of(plan: Plan, passes: &[Pass]) -> String {
        let sink = Sink::default();
        let d = Stages::with_sizes(vec![1_000_000, 3_000_000], plan, Mode::Lines)
            .write_lines_to(Box::new(sink.clone()));
        for &p in passes {
            d.begin(p);
            d.update(0, 1_000_000, 10_000);
            d.update(1, 3_000_000, 40_000);
            d.end(p);
        }
        sink.text()
    }

    #[test]
    fn off_a_terminal_each_stage_ends_with_one_line_of_its_figures() {
        let text = lines_of(
            Plan::build(false, false),
            &[Pass::Cluster, Pass::Quality, Pass::Bake],
        );
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert!(
            lines[0].starts_with("ivga: [1/3] pass 1: 4.0 MB, 0.04 Mpoints in "),
            "{text}"
        );
        assert!(
            lines[1].starts_with("ivga: [2/3] pass 2: 4.0 MB, 0.04 Mpoints in "),
            "{text}"
        );
        assert!(
            lines[2].starts_with("ivga: [3/3] bake: 4.0 MB, 0.04 Mpoints in "),
            "{text}"
        );
        for l in &lines {
            assert!(l.contains(" MB/s, ") && l.contains("peak resident "), "{l}");
            assert!(l.contains(" MB read from storage"), "{l}");
        }
        // After stage k of costs 1, 2.5, 4 the job is at their sums' share.
        let sum = 1.0 + 2.5 + 4.0;
        for (l, done) in lines.iter().zip([1.0, 3.5, 7.5]) {
            let want = format!("; job {:.0}%", 100.0 * done / sum);
            assert!(l.ends_with(&want), "{l} should end with {want}");
        }
    }

    #[test]
    fn an_open_plan_numbers_stages_without_a_total() {
        let text = lines_of(Plan::open(), &[Pass::Depth, Pass::Normals]);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("ivga: [1] depth: "), "{text}");
        assert!(lines[1].starts_with("ivga: [2] normals: "), "{text}");
        assert!(!text.contains("job "), "{text}");
    }

    #[test]
    fn quiet_prints_nothing() {
        let sink = Sink::default();
        let d = Stages::with_sizes(vec![10], Plan::rebake(false), Mode::Hidden)
            .write_lines_to(Box::new(sink.clone()));
        d.begin(Pass::Bake);
        d.update(0, 10, 1);
        d.end(Pass::Bake);
        assert_eq!(sink.text(), "");
    }

    #[test]
    fn each_grid_ends_with_one_line_numbered_as_they_come() {
        use ivga::light::lit::GridProgress;
        let sink = Sink::default();
        let g = Grids::new(Mode::Lines).write_lines_to(Box::new(sink.clone()));
        for (name, n) in [("floor", 16), ("statue", 27)] {
            g.begin(name, n);
            g.advance(n);
            g.end();
        }
        let text = sink.text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(
            lines[0].starts_with("ivga: [1] grid floor: 16 vertices in "),
            "{text}"
        );
        assert!(
            lines[1].starts_with("ivga: [2] grid statue: 27 vertices in "),
            "{text}"
        );
    }

    #[test]
    fn durations_read_as_seconds_minutes_or_hours() {
        assert_eq!(duration(12.34), "12.3 s");
        assert_eq!(duration(245.0), "4m05s");
        assert_eq!(duration(3720.0), "1h02m");
    }
}
