//! Issue 22, "Nothing lost, nothing misleading": what the `ivga` binary
//! does to the user's files when it is interrupted, raced, pointed at its
//! own inputs or at things that are not files, and when an input changes
//! under it. Each test is named after the bug it keeps fixed.
//!
//! The interruptions are made deterministic by watching the process: a
//! signal is sent once its temporary output exists, a scan is truncated
//! once `/proc/PID/maps` shows it mapped. Scans are written here directly
//! (random floats behind a PLY header: fast, and as large as needed to
//! keep a debug build busy for a second).

mod common;

use std::io::{Seek, SeekFrom, Write};
use std::os::unix::fs::FileTypeExt;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

use common::{ivga, ok_text};

/// A binary little-endian PLY of `points` float xyz records whose
/// values are deterministic pseudo-random numbers in [-1, 1).
fn write_ply(path: &Path, points: u64) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\nelement vertex {points}\n\
         property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    .unwrap();
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut buf = Vec::with_capacity(1 << 20);
    for _ in 0..points * 3 {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let v = ((s >> 40) as f32) / (1u64 << 23) as f32 - 1.0;
        buf.extend_from_slice(&v.to_le_bytes());
        if buf.len() >= 1 << 20 {
            f.write_all(&buf).unwrap();
            buf.clear();
        }
    }
    f.write_all(&buf).unwrap();
    f.flush().unwrap();
}

/// A generated statue (a real surface, for `build`).
fn statue(dir: &Path, points: u32) -> PathBuf {
    let p = dir.join("statue.ply");
    let n = points.to_string();
    ok_text(&ivga(&[
        "-q",
        "generate",
        "--points",
        &n,
        "--normals",
        "--format",
        "ply-binary-le",
        "-o",
        p.to_str().unwrap(),
    ]));
    p
}

fn spawn(args: &[&str]) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ivga"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    // A signal ignored by whoever started the tests (`nohup` ignores
    // SIGHUP, a shell's background job SIGINT) is ignored by ivga too, by
    // design (src/pipeline/output.rs); the tests send them and expect their
    // default action, so the child starts with it.
    // SAFETY: `signal` is async-signal-safe, and the closure touches
    // nothing else between fork and exec.
    unsafe {
        c.pre_exec(|| {
            for s in [libc::SIGINT, libc::SIGHUP, libc::SIGTERM] {
                libc::signal(s, libc::SIG_DFL);
            }
            Ok(())
        });
    }
    c.spawn().expect("spawn ivga")
}

/// Waits at most `limit` for the child; kills it and fails on a hang.
fn wait_at_most(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("ivga did not finish within {limit:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Every name in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The temporary files in `dir` (hidden names ending in `.tmp`).
fn temps(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
        .collect()
}

/// Polls until `cond` holds, for at most `limit`; false if it never did
/// or the child ended first.
fn until(child: &mut Child, limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if cond() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

/// Whether process `pid` has `path` mapped.
fn maps(pid: u32, path: &Path) -> bool {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    std::fs::read_to_string(format!("/proc/{pid}/maps"))
        .map(|m| m.lines().any(|l| l.ends_with(&format!("/{name}"))))
        .unwrap_or(false)
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: sends a signal to our own child, which has not been waited
    // for, so its PID cannot have been reused.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Sends `sig` once a temporary output exists beside `out` and has been
/// there for two looks 20 ms apart (the early check of a command's target
/// creates and removes one within microseconds); returns the status.
fn interrupt_once_writing(mut child: Child, dir: &Path, sig: libc::c_int) -> ExitStatus {
    let mut seen = None::<Vec<String>>;
    let writing = until(&mut child, Duration::from_secs(60), || {
        let now = temps(dir);
        let stable = matches!(&seen, Some(s) if !now.is_empty() && *s == now);
        seen = Some(now);
        if !stable {
            std::thread::sleep(Duration::from_millis(20));
        }
        stable
    });
    assert!(writing, "the command ended before it wrote anything");
    signal(&child, sig);
    let out = wait_at_most(child, Duration::from_secs(30));
    out.status
}

#[test]
fn sigterm_during_convert_leaves_no_temp() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ply");
    write_ply(&big, 8_000_000);
    let c = dir.path().join("c.ply");
    let child = spawn(&[
        "-q",
        "convert",
        big.to_str().unwrap(),
        "-o",
        c.to_str().unwrap(),
    ]);
    let status = interrupt_once_writing(child, dir.path(), libc::SIGTERM);
    // Killed by the signal itself, as before: 143 in a shell.
    assert_eq!(status.signal(), Some(libc::SIGTERM), "{status:?}");
    assert_eq!(names(dir.path()), ["big.ply"]);
}

#[test]
fn sigint_and_sighup_during_generate_leave_no_temp() {
    for sig in [libc::SIGINT, libc::SIGHUP] {
        let dir = tempfile::tempdir().unwrap();
        let o = dir.path().join("g.ply");
        let child = spawn(&[
            "-q",
            "generate",
            "--points",
            "50000000",
            "-o",
            o.to_str().unwrap(),
        ]);
        let status = interrupt_once_writing(child, dir.path(), sig);
        assert_eq!(status.signal(), Some(sig), "{status:?}");
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
    }
}

#[test]
fn sigterm_during_build_leaves_no_temp() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 300_000);
    let o = dir.path().join("o.ivga");
    // Large tiles at zstd level 19: a write phase of seconds, not
    // milliseconds, to be caught in.
    let child = spawn(&[
        "-q",
        "build",
        scan.to_str().unwrap(),
        "--triangles",
        "5000",
        "--tile-res",
        "32",
        "--zstd-level",
        "19",
        "-o",
        o.to_str().unwrap(),
    ]);
    // The asset's temporary file exists from the write phase on.
    let status = interrupt_once_writing(child, dir.path(), libc::SIGTERM);
    assert_eq!(status.signal(), Some(libc::SIGTERM), "{status:?}");
    // The checkpoint of the finished simplification stays, for the same
    // command to resume from (tests/build_resume.rs); no temporary file.
    assert_eq!(names(dir.path()), ["o.ivga.partial", "statue.ply"]);
    assert_eq!(
        names(&dir.path().join("o.ivga.partial")),
        ["manifest.json", "simplified.ivga"]
    );
}

/// After a run killed with SIGKILL (which nothing can catch), the next
/// run beside the same output neither fails on the leftover (PID-based
/// names collided in containers, where ivga is PID 1 every run: "o.ivga:
/// File exists") nor leaves it: a temporary file whose writer is dead is
/// swept.
#[test]
fn killed_run_neither_blocks_nor_litters_the_next() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ply");
    write_ply(&big, 8_000_000);
    let c = dir.path().join("c.ply");
    let args = [
        "-q",
        "convert",
        big.to_str().unwrap(),
        "-o",
        c.to_str().unwrap(),
    ];
    let status = interrupt_once_writing(spawn(&args), dir.path(), libc::SIGKILL);
    assert_eq!(status.signal(), Some(libc::SIGKILL));
    let left = temps(dir.path());
    assert_eq!(left.len(), 1, "{left:?}");
    // Older than the sweep's grace period (a writer may not have locked a
    // file it has just created).
    let stale = dir.path().join(&left[0]);
    std::fs::File::options()
        .write(true)
        .open(&stale)
        .unwrap()
        .set_modified(SystemTime::now() - Duration::from_secs(60))
        .unwrap();
    let small = dir.path().join("small.ply");
    write_ply(&small, 1000);
    ok_text(&ivga(&[
        "-q",
        "convert",
        small.to_str().unwrap(),
        "-o",
        c.to_str().unwrap(),
    ]));
    assert_eq!(names(dir.path()), ["big.ply", "c.ply", "small.ply"]);
}

/// Two builds of one output without `--force` at the same time: exactly
/// one succeeds, the other says the output appeared (the writer checked,
/// then renamed: both succeeded in 39 of 200 runs).
#[test]
fn concurrent_builds_without_force_never_both_succeed() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 3000);
    let o = dir.path().join("same.ivga");
    let args = [
        "-q",
        "simplify",
        scan.to_str().unwrap(),
        "--triangles",
        "200",
        "-o",
        o.to_str().unwrap(),
    ];
    for round in 0..20 {
        let _ = std::fs::remove_file(&o);
        let a = spawn(&args);
        let b = spawn(&args);
        let a = wait_at_most(a, Duration::from_secs(60));
        let b = wait_at_most(b, Duration::from_secs(60));
        let wins = [&a, &b].iter().filter(|o| o.status.success()).count();
        assert_eq!(wins, 1, "round {round}: {} / {}", stderr(&a), stderr(&b));
        let loser = if a.status.success() { &b } else { &a };
        assert_eq!(loser.status.code(), Some(1));
        let e = stderr(loser);
        assert!(e.contains("exists") || e.contains("appeared"), "{e}");
        assert!(temps(dir.path()).is_empty());
    }
}

/// `extract a.ivga --mesh a.ivga --force` destroyed the asset; `build
/// --force` with the scan as output replaced the scan. Refused even with
/// `--force`, by file identity, not spelling (another spelling of the
/// path, a hard link).
#[test]
fn output_that_is_an_input_is_refused_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 3000);
    let s = scan.to_str().unwrap();
    let asset = dir.path().join("a.ivga");
    let a = asset.to_str().unwrap();
    ok_text(&ivga(&["-q", "simplify", s, "--triangles", "200", "-o", a]));
    let scan_bytes = std::fs::read(&scan).unwrap();
    let asset_bytes = std::fs::read(&asset).unwrap();
    let link = dir.path().join("link.ply");
    std::fs::hard_link(&scan, &link).unwrap();
    // `build` names its output *.ivga (anything else is a usage error),
    // so the scan that is the output is a PLY named .ivga (sniffed by its
    // magic line).
    let scan_ivga = dir.path().join("scan.ivga");
    std::fs::copy(&scan, &scan_ivga).unwrap();
    let si = scan_ivga.to_str().unwrap();
    let scan_ivga_bytes = std::fs::read(&scan_ivga).unwrap();
    let respelled = dir.path().join("sub/../scan.ivga");
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["extract", a, "--mesh", a, "--force"],
        vec!["build", si, "--triangles", "200", "-o", si, "--force"],
        vec![
            "build",
            si,
            "--triangles",
            "200",
            "-o",
            respelled.to_str().unwrap(),
            "--force",
        ],
        vec!["convert", s, "-o", link.to_str().unwrap(), "--force"],
        vec!["bake", a, "--scan", s, "-o", a, "--force"],
    ];
    for args in cases {
        let out = ivga(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("is the input"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
    assert_eq!(std::fs::read(&scan).unwrap(), scan_bytes);
    assert_eq!(std::fs::read(&scan_ivga).unwrap(), scan_ivga_bytes);
    assert_eq!(std::fs::read(&asset).unwrap(), asset_bytes);
    assert!(temps(dir.path()).is_empty());
}

/// `extract` wrote in place with `File::create`: a full disk left a
/// truncated PLY, and `--force` destroyed the old file before the new one
/// was complete. A full disk is simulated with RLIMIT_FSIZE (writes past it
/// fail with EFBIG, SIGXFSZ ignored).
#[test]
fn extract_on_a_full_disk_keeps_the_old_file_and_leaves_no_partial() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 20_000);
    let asset = dir.path().join("a.ivga");
    let a = asset.to_str().unwrap();
    ok_text(&ivga(&[
        "-q",
        "simplify",
        scan.to_str().unwrap(),
        "--triangles",
        "2000",
        "-o",
        a,
    ]));
    let old = dir.path().join("mesh.ply");
    std::fs::write(&old, b"the user's previous mesh").unwrap();
    let fresh = dir.path().join("fresh.ply");
    for (target, force) in [(&old, true), (&fresh, false)] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_ivga"));
        cmd.args(["extract", a, "--mesh", target.to_str().unwrap()]);
        if force {
            cmd.arg("--force");
        }
        // SAFETY: between fork and exec, only async-signal-safe calls
        // (signal, setrlimit) on the child's own state.
        unsafe {
            cmd.pre_exec(|| {
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
                let lim = libc::rlimit {
                    rlim_cur: 4096,
                    rlim_max: 4096,
                };
                if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    }
    assert_eq!(std::fs::read(&old).unwrap(), b"the user's previous mesh");
    assert!(!fresh.exists());
    assert!(temps(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

/// `--force` replaced device nodes and FIFOs (`-o /dev/null --force` as
/// root would have replaced it). A FIFO stands in for both here; the unit
/// test `fifos_and_devices_are_refused_even_with_force` checks /dev/null
/// without writing anywhere.
#[test]
fn force_never_replaces_a_fifo() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 3000);
    let fifo = dir.path().join("out.ply");
    let fifo_ivga = dir.path().join("out.ivga");
    for p in [&fifo, &fifo_ivga] {
        let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    }
    let f = fifo.to_str().unwrap();
    let fi = fifo_ivga.to_str().unwrap();
    let s = scan.to_str().unwrap();
    for args in [
        vec!["convert", s, "-o", f, "--force"],
        vec!["build", s, "--triangles", "200", "-o", fi, "--force"],
    ] {
        let out = wait_at_most(spawn(&args), Duration::from_secs(60));
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains("is a FIFO"), "{}", stderr(&out));
    }
    for p in [&fifo, &fifo_ivga] {
        assert!(std::fs::symlink_metadata(p).unwrap().file_type().is_fifo());
    }
    assert!(temps(dir.path()).is_empty());
}

/// A FIFO with no writer hung in `open()`; FIFOs and character devices
/// were read as empty files.
#[test]
fn fifo_and_device_inputs_are_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("scan.ply");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let f = fifo.to_str().unwrap();
    // A `.conf` is read whole before its members are mapped.
    let set = dir.path().join("set.conf");
    let c = std::ffi::CString::new(set.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let o = dir.path().join("o.ply");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["inspect", f], "is a FIFO"),
        (vec!["inspect", set.to_str().unwrap()], "is a FIFO"),
        (vec!["convert", f, "-o", o.to_str().unwrap()], "is a FIFO"),
        (vec!["info", f], "is a FIFO"),
        (vec!["inspect", "/dev/null"], "is a character device"),
    ];
    for (args, what) in cases {
        let out = wait_at_most(spawn(&args), Duration::from_secs(20));
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(what), "{args:?}: {}", stderr(&out));
    }
    assert!(!o.exists());
}

/// Truncates `scan` to 1,000,000 bytes once the child has it mapped.
fn truncate_once_mapped(child: &mut Child, scan: &Path) {
    let pid = child.id();
    assert!(
        until(child, Duration::from_secs(30), || maps(pid, scan)),
        "the scan was never mapped"
    );
    std::fs::File::options()
        .write(true)
        .open(scan)
        .unwrap()
        .set_len(1_000_000)
        .unwrap();
}

/// A scan truncated while mapped killed `inspect`, `build` and `convert`
/// with SIGBUS and no message (rc 135); convert also left its temp.
#[test]
fn scan_truncated_while_mapped_is_an_error_not_sigbus() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ply");
    write_ply(&big, 8_000_000);
    // `build` needs a surface: a statue, built slowly enough in a debug
    // build to be caught mapped.
    let sub = dir.path().join("statue");
    std::fs::create_dir(&sub).unwrap();
    let statue = statue(&sub, 300_000);
    let scan = dir.path().join("c.ply");
    let o = dir.path().join("out.ply");
    let oi = dir.path().join("out.ivga");
    let s = scan.to_str().unwrap();
    for (original, args) in [
        (&big, vec!["-q", "inspect", s]),
        (&big, vec!["-q", "convert", s, "-o", o.to_str().unwrap()]),
        (
            &statue,
            vec![
                "-q",
                "build",
                s,
                "--triangles",
                "2000",
                "-o",
                oi.to_str().unwrap(),
            ],
        ),
    ] {
        std::fs::copy(original, &scan).unwrap();
        let mut child = spawn(&args);
        truncate_once_mapped(&mut child, &scan);
        let out = wait_at_most(child, Duration::from_secs(120));
        assert_eq!(out.status.signal(), None, "{args:?}: killed by a signal");
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        let e = stderr(&out);
        // Truncated under the map, or found smaller when a later pass
        // opened it again: either way named, with the sizes.
        assert!(
            e.contains("c.ply: changed while it was being read") && e.contains("to 1000000 bytes"),
            "{args:?}: {e}"
        );
        assert_eq!(
            names(dir.path()),
            ["big.ply", "c.ply", "statue"],
            "{args:?}"
        );
    }
}

/// A scan overwritten in place during a build went unnoticed: rc 0, an
/// asset built from two versions, the source hash of the second.
#[test]
fn scan_overwritten_in_place_during_build_fails() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 300_000);
    let o = dir.path().join("o.ivga");
    let mut child = spawn(&[
        "-q",
        "build",
        scan.to_str().unwrap(),
        "--triangles",
        "2000",
        "-o",
        o.to_str().unwrap(),
    ]);
    let pid = child.id();
    assert!(until(&mut child, Duration::from_secs(30), || maps(
        pid, &scan
    )));
    // Same size, other bytes, as a tool rewriting the file in place would
    // leave it: the last 4 KiB of records, reversed.
    let mut f = std::fs::File::options()
        .read(true)
        .write(true)
        .open(&scan)
        .unwrap();
    let len = f.metadata().unwrap().len();
    let mut tail = vec![0u8; 4096];
    f.seek(SeekFrom::Start(len - 4096)).unwrap();
    std::io::Read::read_exact(&mut f, &mut tail).unwrap();
    tail.reverse();
    f.seek(SeekFrom::Start(len - 4096)).unwrap();
    f.write_all(&tail).unwrap();
    f.sync_all().unwrap();
    drop(f);
    let out = wait_at_most(child, Duration::from_secs(300));
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("statue.ply: changed while it was being read"),
        "{}",
        stderr(&out)
    );
    assert!(!o.exists());
    assert_eq!(names(dir.path()), ["statue.ply"]);
}

/// The child processes of `pid` (from `/proc`).
fn children(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

/// As PID 1 of a PID namespace (a container), every run had the same PID:
/// after one killed run, every later one failed with "o.ivga: File
/// exists". And the kernel drops a signal whose action is the default for
/// a namespace's init, so SIGTERM (`docker stop`) must find a handler.
/// Needs `unshare --pid` (root, or CAP_SYS_ADMIN); where the sandbox
/// refuses it, the test says so and checks nothing.
#[test]
fn pid1_in_a_container_cleans_up_on_sigterm_and_reruns_after_sigkill() {
    let probe = Command::new("unshare")
        .args(["--pid", "--fork", "--mount-proc", "true"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("unshare --pid is not permitted here; PID 1 not checked");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ply");
    write_ply(&big, 8_000_000);
    let c = dir.path().join("c.ply");
    let in_container = |sig: libc::c_int| {
        let mut u = Command::new("unshare")
            .args(["--pid", "--fork", "--mount-proc", "--kill-child"])
            .arg(env!("CARGO_BIN_EXE_ivga"))
            .args([
                "-q",
                "convert",
                big.to_str().unwrap(),
                "-o",
                c.to_str().unwrap(),
            ])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let upid = u.id();
        let mut inner = 0;
        let writing = until(&mut u, Duration::from_secs(60), || {
            inner = children(upid).first().copied().unwrap_or(0);
            inner != 0 && !temps(dir.path()).is_empty()
        });
        assert!(writing, "the command ended before it wrote anything");
        let status = std::fs::read_to_string(format!("/proc/{inner}/status")).unwrap();
        assert!(
            status
                .lines()
                .any(|l| l.starts_with("NSpid:") && l.ends_with("\t1")),
            "not PID 1 in its namespace: {status}"
        );
        // SAFETY: a signal to a live grandchild, found just above.
        assert_eq!(unsafe { libc::kill(inner as libc::pid_t, sig) }, 0);
        wait_at_most(u, Duration::from_secs(30))
    };
    let out = in_container(libc::SIGTERM);
    // unshare passes on its child's status: exit 143, as a shell reports
    // a death by SIGTERM.
    assert_eq!(
        out.status.code(),
        Some(128 + libc::SIGTERM),
        "{}",
        stderr(&out)
    );
    assert_eq!(names(dir.path()), ["big.ply"]);
    in_container(libc::SIGKILL);
    assert_eq!(temps(dir.path()).len(), 1);
    let small = dir.path().join("small.ply");
    write_ply(&small, 1000);
    let again = Command::new("unshare")
        .args(["--pid", "--fork", "--mount-proc"])
        .arg(env!("CARGO_BIN_EXE_ivga"))
        .args([
            "-q",
            "convert",
            small.to_str().unwrap(),
            "-o",
            c.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(c.exists());
}

/// `convert -o nodir/x.ply` said `nodir/.conv.ply.5459.0.tmp: No such
/// file`: the temporary name leaked into the message. The message names
/// the output the user gave and the folder that is missing.
#[test]
fn output_in_a_missing_folder_names_the_folder_not_a_temp() {
    let dir = tempfile::tempdir().unwrap();
    let scan = statue(dir.path(), 500);
    let s = scan.to_str().unwrap();
    let missing = dir.path().join("nodir");
    for (cmd, name) in [("convert", "x.ply"), ("build", "x.ivga")] {
        let out_path = missing.join(name);
        let o = out_path.to_str().unwrap();
        let args: Vec<&str> = match cmd {
            "convert" => vec!["convert", s, "-o", o],
            _ => vec!["build", s, "--triangles", "100", "-o", o],
        };
        let out = ivga(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(o) && e.contains("does not exist"), "{e}");
        // Temporary names are dotfiles beside the output.
        let temp_prefix = format!("{}/.", missing.display());
        assert!(!e.contains(&temp_prefix), "the temporary name leaked: {e}");
    }
}
