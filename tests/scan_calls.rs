//! `ivga inspect` as a library call (`ivga::scan::inspect`): the report
//! counts every point of every input, and the progress numbers the inputs'
//! files and points across the whole pass.

use std::path::PathBuf;
use std::sync::Mutex;

use ivga::pipeline::pass::{Inputs, Pass};
use ivga::pipeline::{Config, Progress};
use ivga::scan::inspect;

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
