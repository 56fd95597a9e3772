//! `ivga inspect` and `ivga generate` as library calls
//! (`ivga::scan::inspect`, `ivga::synth::generate`): the report counts
//! every point of every input, the progress numbers the inputs' files and
//! points across the whole pass, and a generated scan reads back whole.

use std::path::PathBuf;
use std::sync::Mutex;

use ivga::pipeline::pass::{Inputs, Pass};
use ivga::pipeline::{Config, Progress};
use ivga::scan::inspect;
use ivga::synth::generate::{self, Format, GenerateOptions};
use ivga::synth::{Noise, Options, Sampling, ShapeKind};

/// The library's input session is process-wide, so the runs that note
/// inputs go one at a time.
static RUNS: Mutex<()> = Mutex::new(());

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

#[derive(Default)]
struct Heard {
    passes: Mutex<Vec<(&'static str, Pass)>>,
    /// The largest (member, points) reported.
    last: Mutex<(usize, u64)>,
}

impl Progress for Heard {
    fn begin(&self, pass: Pass) {
        self.passes.lock().unwrap().push(("begin", pass));
    }
    fn update(&self, member: usize, _bytes: u64, points: u64) {
        let mut l = self.last.lock().unwrap();
        *l = (l.0.max(member), l.1.max(points));
    }
    fn end(&self, pass: Pass) {
        self.passes.lock().unwrap().push(("end", pass));
    }
}

#[test]
fn inspect_counts_every_point_of_every_input() {
    let _one = RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let paths = vec![fixture("statue-1k-binary-le.ply"), fixture("statue-1k.xyz")];
    let inputs = Inputs {
        paths: paths.clone(),
        options: Default::default(),
    };
    let heard = Heard::default();
    let r = inspect::inspect(&inputs, &Config::default(), &heard).unwrap();
    assert_eq!(r.inputs.len(), 2);
    for (input, path) in r.inputs.iter().zip(&paths) {
        assert_eq!(&input.info.path, path);
        assert_eq!(input.stats.points, 1000, "{input:?}");
        assert!(input.data_bytes > 0 && input.data_bytes <= input.info.file_bytes);
    }
    assert_eq!(r.total.points, 2000);
    let bytes: u64 = paths
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .sum();
    assert_eq!(r.file_bytes, bytes);
    assert_eq!(
        *heard.passes.lock().unwrap(),
        [("begin", Pass::Inspect), ("end", Pass::Inspect)]
    );
    // The second input is member 1, and its points follow the first's.
    assert_eq!(*heard.last.lock().unwrap(), (1, 2000));
}

#[test]
fn generate_writes_a_scan_that_reads_back_whole() {
    let _one = RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.ply");
    let o = GenerateOptions {
        options: Options {
            shape: ShapeKind::BasRelief,
            seed: 7,
            noise: Noise {
                sigma_normal: 0.0,
                sigma_tangent: 0.0,
                normal_angle: 0.0,
            },
            sampling: Sampling {
                stripes: 0.0,
                stripe_period: 0.1,
                holes: 0,
            },
        },
        points: 5000,
        format: Format::PlyBinaryLe,
        normals: true,
        colors: false,
        float: true,
        output: out.clone(),
        force: false,
        // Several chunks, so that progress is heard more than once.
        chunk_points: 1024,
    };
    let mut heard = Vec::new();
    let g = generate::generate(&o, &mut |points, bytes| heard.push((points, bytes))).unwrap();
    assert_eq!(g.points, 5000);
    assert_eq!(g.file_bytes, std::fs::metadata(&out).unwrap().len());
    assert!(
        heard.len() >= 5 && heard.last().unwrap().0 == 5000,
        "{heard:?}"
    );
    // float x, y, z and nx, ny, nz: 24 bytes a point after the header.
    assert!(g.file_bytes > 5000 * 24 && g.file_bytes < 5000 * 24 + 4096);
    let r = inspect::inspect(
        &Inputs {
            paths: vec![out.clone()],
            options: Default::default(),
        },
        &Config::default(),
        &ivga::pipeline::NoProgress,
    )
    .unwrap();
    assert_eq!(r.total.points, 5000);
    // An existing output is kept without force.
    assert!(generate::generate(&o, &mut |_, _| {}).is_err());
}
