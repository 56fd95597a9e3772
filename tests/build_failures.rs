//! Issue 28, "Nothing lost": `ivga build` on a full disk, and with its scan
//! truncated between two passes. Each ends with exit 1 and a message
//! naming the file; the previous output is left as it was, no file that
//! looks like the output is left, and the scan is never written. (A scan
//! truncated or rewritten during a pass: `tests/files_safety.rs`.)
//!
//! The full disk is a 2 MiB tmpfs (`mount -t tmpfs`, which needs root, as
//! CI runs): where mounting is not permitted the test prints why and
//! passes, unless `CI` is set. The truncation is timed by the build's
//! checkpoint: once its manifest exists, the simplification's passes are
//! done and the bake's has not read the scan yet (or has just begun).

mod common;

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{generated_statue as statue, ivga, sorted_names as names};

/// A mounted tmpfs, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Result<Tmpfs, String> {
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if out.status.success() {
            Ok(Tmpfs(dir.to_path_buf()))
        } else {
            Err(String::from_utf8_lossy(&out.stderr).trim().to_owned())
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// (size, mtime, xxh3 of the bytes): what "never modified" compares.
fn fingerprint(p: &Path) -> (u64, (i64, i64), u64) {
    let m = std::fs::metadata(p).unwrap();
    let bytes = std::fs::read(p).unwrap();
    (
        m.len(),
        (m.mtime(), m.mtime_nsec()),
        xxhash_rust::xxh3::xxh3_64(&bytes),
    )
}

#[test]
fn full_disk_keeps_the_previous_output_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 200_000);
    let before = fingerprint(&scan);
    let disk = dir.path().join("disk");
    std::fs::create_dir(&disk).unwrap();
    let _mounted = match Tmpfs::mount(&disk, "2m") {
        Ok(m) => m,
        Err(why) if std::env::var_os("CI").is_none() => {
            eprintln!("skipped: a tmpfs cannot be mounted here ({why}); CI runs it as root");
            return;
        }
        Err(why) => panic!("CI is set but a tmpfs cannot be mounted: {why}"),
    };
    // The asset of this scan is about 4 MB: the checkpoint fits, the
    // asset does not.
    let previous = disk.join("out.ivga");
    std::fs::write(&previous, b"the user's previous asset").unwrap();
    let s = scan.to_str().unwrap();
    for (target, force) in [(&previous, true), (&disk.join("new.ivga"), false)] {
        let t = target.to_str().unwrap();
        let mut args = vec!["-q", "build", s, "--triangles", "2000", "-o", t];
        if force {
            args.push("--force");
        }
        let out = ivga(&args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains(&format!("writing {t} (its temporary file"))
                && e.contains("No space left on device"),
            "{args:?}: {e}"
        );
    }
    assert_eq!(
        std::fs::read(&previous).unwrap(),
        b"the user's previous asset"
    );
    // No temporary file, no `new.ivga`: only the checkpoints of the
    // simplification each build completed, for a rerun with more room.
    assert_eq!(
        names(&disk),
        ["new.ivga.partial", "out.ivga", "out.ivga.partial"]
    );
    assert_eq!(
        names(&disk.join("out.ivga.partial")),
        ["manifest.json", "simplified.ivga"]
    );
    assert_eq!(fingerprint(&scan), before, "the scan was modified");
}

#[test]
fn scan_truncated_between_passes_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 300_000);
    let out = dir.path().join("o.ivga");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(["-q", "build", scan.to_str().unwrap(), "--triangles", "2000"])
        .arg("-o")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let manifest = dir.path().join("o.ivga.partial/manifest.json");
    let start = Instant::now();
    while !manifest.exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before its checkpoint"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let len = std::fs::metadata(&scan).unwrap().len();
    std::fs::File::options()
        .write(true)
        .open(&scan)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let done = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{e}");
    assert!(
        e.contains("statue.ply: changed while it was being read")
            && e.contains(&format!("from {len} to {} bytes", len / 2)),
        "{e}"
    );
    assert!(!out.exists());
    // The simplification stays as a checkpoint (of the scan as it was: a
    // rerun finds its key stale); nothing else.
    let left: Vec<String> = names(dir.path())
        .into_iter()
        .filter(|n| n != "o.ivga.partial")
        .collect();
    assert_eq!(left, ["statue.ply"]);
}
