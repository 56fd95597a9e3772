//! Issue 28, "Nothing lost": `ivga build` killed with SIGKILL at any moment
//! and started again with the same command ends with the bytes an
//! uninterrupted build writes, resuming from its checkpoint
//! (`OUT.ivga.partial/`) when the simplification had finished; a
//! checkpoint that is damaged, of another build or of changed inputs is
//! reported and ignored, never trusted.
//!
//! The kill moments are seeded pseudo-random fractions of the measured
//! length of an uninterrupted build, one in each of several equal slices
//! of it (so every stage is hit: the sample, pass 1, triangulation, pass
//! 2, the checkpoint's write, the bake, the final write), and again within
//! the resumed runs, which skip the simplification.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{generated_statue as statue, sorted_names as names};

fn build_args<'a>(scan: &'a str, out: &'a str, triangles: &'a str) -> Vec<&'a str> {
    vec!["build", scan, "--triangles", triangles, "-o", out]
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn ivga")
}

/// SIGKILLs the child after `after` (or lets it finish first); the output
/// if it finished on its own.
fn kill_after(mut child: Child, after: Duration) -> Option<Output> {
    let start = Instant::now();
    while start.elapsed() < after {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    // Finished in the instant between the last look and the kill.
    out.status.success().then_some(out)
}

fn run(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Every name in `dir`, sorted.
/// Starts `args` and SIGKILLs it once its checkpoint manifest exists: a
/// build interrupted during the bake, deterministically.
fn kill_once_checkpointed(args: &[&str], out: &Path) {
    let manifest = partial(out).join("manifest.json");
    let mut child = spawn(args);
    let start = Instant::now();
    while !manifest.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the build ended before it wrote its checkpoint"
        );
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

fn partial(out: &Path) -> PathBuf {
    let mut p = out.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}

/// A 64-bit LCG (Knuth's MMIX constants): the kill moments, seeded.
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn sigkilled_builds_resume_to_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 150_000);
    let s = scan.to_str().unwrap();
    let scan_bytes = std::fs::read(&scan).unwrap();
    let scan_mtime = std::fs::metadata(&scan).unwrap().modified().unwrap();
    let reference = dir.path().join("reference.ivga");
    let t = Instant::now();
    run(&build_args(s, reference.to_str().unwrap(), "2000"));
    let full = t.elapsed();
    let expected = std::fs::read(&reference).unwrap();

    let out = dir.path().join("out.ivga");
    let o = out.to_str().unwrap();
    let args = build_args(s, o, "2000");
    let mut rng = Lcg(0x28_28_28);
    let slices = 6;
    let (mut kills, mut resumed) = (0, 0);
    for slice in 0..slices {
        // One moment in each slice of a fresh build; the resumed runs
        // after it are killed at moments of the same spread until one
        // finishes.
        let _ = std::fs::remove_file(&out);
        let first = full.mul_f64((slice as f64 + rng.unit()) / slices as f64);
        let mut after = first;
        let mut attempts = 0;
        let finished = loop {
            attempts += 1;
            assert!(attempts < 20, "slice {slice}: never finished");
            match kill_after(spawn(&args), after) {
                Some(done) => {
                    assert!(
                        done.status.success(),
                        "slice {slice}: {}",
                        String::from_utf8_lossy(&done.stderr)
                    );
                    break done;
                }
                None => kills += 1,
            }
            // Killed after it published the output (while it exited, or
            // in the moment before it removed its checkpoint, which then
            // stays beside the whole output): the same command now
            // refuses to replace it, which is what a user rerunning it
            // should see; the asset is checked below.
            if out.exists() {
                let again = Command::new(env!("CARGO_BIN_EXE_ivga"))
                    .args(&args)
                    .output()
                    .unwrap();
                assert_eq!(again.status.code(), Some(1));
                assert!(String::from_utf8_lossy(&again.stderr).contains("already exists"));
                break again;
            }
            after = full.mul_f64(rng.unit());
        };
        if stdout(&finished).contains("resumed     from") {
            resumed += 1;
        }
        assert!(
            std::fs::read(&out).unwrap() == expected,
            "slice {slice} (killed first after {first:?}): the asset differs from an \
             uninterrupted build's"
        );
        // A SIGKILL cannot be caught: a killed writer's hidden temporary
        // file stays until a later writer of the same output sweeps it
        // (once it is a few seconds old; see `pipeline::output`). Nothing
        // else may be left, and no checkpoint.
        let left: Vec<String> = names(dir.path())
            .into_iter()
            .filter(|n| !(n.starts_with(".out.ivga.") && n.ends_with(".tmp")))
            .collect();
        assert_eq!(
            left,
            ["out.ivga", "reference.ivga", "statue.ply"],
            "slice {slice}: something left beside the output"
        );
    }
    eprintln!("{kills} builds killed; {resumed} of {slices} slices ended in a resumed build");
    // A build that ran faster than the reference may finish before its
    // moment (the machine is shared): most must still have been killed.
    assert!(kills * 2 >= slices, "only {kills} builds were killed");
    assert!(resumed > 0, "no build resumed from a checkpoint");
    // The input was read, never written.
    assert!(
        std::fs::read(&scan).unwrap() == scan_bytes,
        "the scan changed"
    );
    assert_eq!(
        std::fs::metadata(&scan).unwrap().modified().unwrap(),
        scan_mtime
    );
}

#[test]
fn damaged_foreign_and_refused_checkpoints_are_not_trusted() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 60_000);
    let s = scan.to_str().unwrap();
    let reference = dir.path().join("reference.ivga");
    run(&build_args(s, reference.to_str().unwrap(), "1500"));
    let expected = std::fs::read(&reference).unwrap();
    let out = dir.path().join("out.ivga");
    let o = out.to_str().unwrap();
    let args = build_args(s, o, "1500");
    let stage = partial(&out).join("simplified.ivga");

    // A byte of the stage file flipped: its CRC no longer matches.
    kill_once_checkpointed(&args, &out);
    let mut bytes = std::fs::read(&stage).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&stage, &bytes).unwrap();
    let done = stdout(&run(&args));
    assert!(
        done.contains("simplified.ivga is ") && done.contains("ignoring it and starting over"),
        "{done}"
    );
    assert!(!done.contains("resumed     from"), "{done}");
    assert!(std::fs::read(&out).unwrap() == expected);
    assert!(!partial(&out).exists());

    // A checkpoint of other parameters (another --triangles) is foreign.
    std::fs::remove_file(&out).unwrap();
    kill_once_checkpointed(&build_args(s, o, "1200"), &out);
    let done = stdout(&run(&args));
    assert!(
        done.contains("is for another build: its parameters differ"),
        "{done}"
    );
    assert!(std::fs::read(&out).unwrap() == expected);

    // The same build, but the scan touched since: its key differs.
    std::fs::remove_file(&out).unwrap();
    kill_once_checkpointed(&args, &out);
    let f = std::fs::File::options().write(true).open(&scan).unwrap();
    f.set_modified(std::time::SystemTime::now() + Duration::from_secs(5))
        .unwrap();
    drop(f);
    let done = stdout(&run(&args));
    assert!(done.contains("statue.ply changed since"), "{done}");
    assert!(std::fs::read(&out).unwrap() == expected);

    // --no-resume starts over and removes a valid checkpoint.
    std::fs::remove_file(&out).unwrap();
    kill_once_checkpointed(&args, &out);
    let mut no_resume = args.clone();
    no_resume.push("--no-resume");
    let done = stdout(&run(&no_resume));
    assert!(
        !done.contains("resumed") && !done.contains("warning"),
        "{done}"
    );
    assert!(std::fs::read(&out).unwrap() == expected);
    assert_eq!(
        names(dir.path()),
        ["out.ivga", "reference.ivga", "statue.ply"]
    );
}

/// A `.conf` set's checkpoint was keyed by the set file alone: a member
/// rewritten since would have been resumed from its old simplification.
#[test]
fn a_conf_member_changed_since_makes_its_checkpoint_stale() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 60_000);
    let set = dir.path().join("set.conf");
    std::fs::write(&set, "bmesh statue.ply 0 0 0 0 0 0 1\n").unwrap();
    let out = dir.path().join("out.ivga");
    let args = build_args(set.to_str().unwrap(), out.to_str().unwrap(), "1500");
    kill_once_checkpointed(&args, &out);
    let f = std::fs::File::options().write(true).open(&scan).unwrap();
    f.set_modified(std::time::SystemTime::now() + Duration::from_secs(5))
        .unwrap();
    drop(f);
    let done = stdout(&run(&args));
    assert!(done.contains("statue.ply changed since"), "{done}");
    assert!(!done.contains("resumed     from"), "{done}");
    assert!(!partial(&out).exists());
}
