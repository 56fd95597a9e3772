//! Regression: with a one-thread rayon pool the pipeline deadlocked, because
//! its producer loop ran on the only pool worker and blocked there waiting
//! for a window token that only a parse on that worker could free.

use std::sync::mpsc;
use std::time::Duration;

use ivga::pipeline::{self, Config, NoProgress};
use ivga::scan::{xyz::XyzSource, OpenOptions};

#[test]
fn one_worker_thread_does_not_deadlock() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("the global pool is built once, here");
    let rows = 20_000;
    let text: String = (0..rows).map(|k| format!("{k} {k} {k}\n")).collect();
    let src =
        XyzSource::from_bytes("one.xyz", text.into_bytes(), &OpenOptions::default()).expect("open");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        // 4 KiB spans and a window of 2: many more spans than slots.
        let cfg = Config {
            chunk_bytes: 4096,
            window: 2,
        };
        let stats = pipeline::run(&src, &cfg, &NoProgress, |_, _| Ok(())).map(|s| s.points);
        let _ = tx.send(stats);
    });
    let points = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("pipeline finished within 30 s on one worker")
        .expect("pipeline ok");
    assert_eq!(points, rows);
}
