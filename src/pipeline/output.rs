//! The one way ivga writes an output file: under a unique temporary name
//! beside it, published only when complete, never over what it must not
//! replace, and removed when the process is interrupted.
//!
//! How it works: [`OutputFile::create`] checks the target (not a
//! directory, device, FIFO or socket, even with `--force`; not one of the
//! command's inputs, compared by device and inode, even with `--force`; not
//! existing, without it), then creates `.NAME.XXXXXXXX.tmp` in the same
//! directory with `tempfile` (random name, `O_EXCL`, retried on collision:
//! PIDs repeat across container runs, where ivga is PID 1 every time) and
//! takes an exclusive `flock` on it for as long as the process lives.
//! [`OutputFile::commit`] flushes, `fsync`s, checks the target and the
//! inputs again, and publishes: without `--force` by `renameat2(...,
//! RENAME_NOREPLACE)` (a hard link where that is not supported), which
//! fails if the output appeared meanwhile, so two concurrent runs never
//! both succeed; with `--force` by `rename`, which replaces atomically.
//! Then the directory is `fsync`ed. A file dropped without `commit` (an
//! error, a panic) removes its temporary file.
//!
//! Signals: every temporary file is listed in a process-wide registry.
//! [`remove_temps_on_signals`] (called first thing by `main`) blocks
//! SIGINT, SIGTERM and SIGHUP in every thread and waits for them on one
//! thread of its own with `sigwait`; there, outside signal-handler context,
//! it removes every listed file and then dies of the same signal, so the
//! exit status stays what a shell expects (130 for Ctrl-C, 143 for
//! `timeout`). SIGKILL cannot be caught: what it leaves is swept by the
//! next run ([`remove_stale_temps`]): a temporary file beside the output
//! whose `flock` can be taken belongs to a dead process and is removed.
//!
//! Memory: one `BufWriter` of `buf_bytes` per open file. Threads: a file is
//! written from one thread; the registry is a mutex taken on create, commit
//! and drop.

use std::ffi::OsString;
use std::fs::{File, Permissions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, SystemTime};

use tempfile::TempPath;

use crate::error::{Error, Result};
use crate::pipeline::inputs;

/// Why outputs must be regular files, for [`Error::NotRegular`].
const OUTPUT_WHY: &str = "ivga writes outputs only as regular files, even with --force";

/// Suffix of every temporary output file.
const TEMP_SUFFIX: &str = ".tmp";

/// Random characters in a temporary name (62 symbols each).
const TEMP_RANDOM: usize = 8;

/// A temporary file younger than this is never swept as stale, even when
/// its lock is free: its writer may have created it and not yet locked it.
const STALE_AFTER: Duration = Duration::from_secs(10);

/// Temporary files of this process, removed on SIGINT/SIGTERM/SIGHUP.
static TEMPS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn temps() -> MutexGuard<'static, Vec<PathBuf>> {
    TEMPS.lock().unwrap_or_else(|p| p.into_inner())
}

fn forget(path: &Path) {
    let mut t = temps();
    if let Some(i) = t.iter().position(|p| p == path) {
        t.swap_remove(i);
    }
}

/// A file written under a temporary name and published on
/// [`OutputFile::commit`]; see the module comment.
pub struct OutputFile {
    final_path: PathBuf,
    /// Removes the temporary file when dropped.
    temp: Option<TempPath>,
    /// Where `temp` is, also after it was taken (for messages).
    temp_name: PathBuf,
    out: Option<BufWriter<File>>,
    overwrite: bool,
}

/// Checks that `path` may receive an output: what [`OutputFile::create`]
/// and [`OutputFile::commit`] check, without creating anything.
pub fn check_target(path: &Path, overwrite: bool) -> Result<()> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A dangling symbolic link is an existing name all the same.
            if !overwrite && std::fs::symlink_metadata(path).is_ok() {
                return Err(exists_error(path));
            }
            return Ok(());
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    if meta.is_dir() {
        return Err(Error::Invalid(format!(
            "{}: is a directory, not a file path for the output",
            path.display()
        )));
    }
    if !meta.is_file() {
        return Err(Error::NotRegular {
            path: path.to_path_buf(),
            found: inputs::kind_of(meta.file_type()),
            why: OUTPUT_WHY,
        });
    }
    if let Some(input) = inputs::input_at(&meta) {
        return Err(Error::Invalid(format!(
            "{}: is the input {} of this command; refusing to write over it, even with --force",
            path.display(),
            input.display()
        )));
    }
    if !overwrite {
        return Err(exists_error(path));
    }
    Ok(())
}

fn exists_error(path: &Path) -> Error {
    Error::Invalid(format!(
        "{} already exists; not overwriting it (pass --force to replace it)",
        path.display()
    ))
}

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `.NAME.` : the prefix of every temporary file of an output `NAME`.
fn temp_prefix(path: &Path) -> Result<OsString> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::Invalid(format!("{}: not a file path", path.display())))?;
    let mut p = OsString::from(".");
    p.push(name);
    p.push(".");
    Ok(p)
}

impl OutputFile {
    /// Creates the temporary file beside `path`, with a write buffer of
    /// `buf_bytes`. Fails at once where `commit` would fail for the target.
    pub fn create(path: &Path, overwrite: bool, buf_bytes: usize) -> Result<Self> {
        check_target(path, overwrite)?;
        let dir = dir_of(path);
        let prefix = temp_prefix(path)?;
        remove_stale_temps(&dir, &prefix);
        // The registry is held from creation to listing, so a signal's
        // clean-up either waits for the name or never sees the file exist.
        let mut registry = temps();
        let file = tempfile::Builder::new()
            .prefix(&prefix)
            .suffix(TEMP_SUFFIX)
            .rand_bytes(TEMP_RANDOM)
            // What `File::create` gives (0666 less the umask), not
            // tempfile's private 0600: the output keeps these bits.
            .permissions(Permissions::from_mode(0o666))
            .tempfile_in(&dir)
            // The user's path: the temporary name is ours, and tempfile's
            // errors end in "at path <the temporary name>".
            .map_err(|e| {
                let kind = e.kind();
                let what = if kind == std::io::ErrorKind::NotFound && !dir.is_dir() {
                    format!("the folder {} does not exist", dir.display())
                } else {
                    let text = e.to_string();
                    text.split(" at path ").next().unwrap_or(&text).to_string()
                };
                Error::io(path, std::io::Error::new(kind, what))
            })?;
        let (file, temp) = file.into_parts();
        // Marks the file as a live writer's for the sweep of other runs.
        // It cannot be held by anyone else (the name is new); where the
        // file system has no locks the sweep cannot take one either, and
        // removes nothing.
        // SAFETY: `flock` on a descriptor `file` owns for the call's
        // duration; it has no memory effects.
        let _ = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        let temp_name = std::path::absolute(&temp).unwrap_or_else(|_| temp.to_path_buf());
        registry.push(temp_name.clone());
        drop(registry);
        Ok(OutputFile {
            final_path: path.to_path_buf(),
            temp: Some(temp),
            temp_name,
            out: Some(BufWriter::with_capacity(buf_bytes, file)),
            overwrite,
        })
    }

    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// The temporary file's path (errors while writing name it).
    pub fn temp_path(&self) -> &Path {
        &self.temp_name
    }

    /// The buffered writer. Errors name the temporary file.
    pub fn out(&mut self) -> Result<&mut BufWriter<File>> {
        match self.out.as_mut() {
            Some(o) => Ok(o),
            None => Err(Error::Invalid(format!(
                "{}: written after it was committed",
                self.final_path.display()
            ))),
        }
    }

    /// A failed write, naming the output first (a full disk is reported
    /// as `writing OUT (its temporary file .OUT.XXXXXXXX.tmp): No space
    /// left on device`): the temporary name alone reads like someone
    /// else's file.
    pub fn write_error(&self, e: std::io::Error) -> Error {
        Error::step(
            format!(
                "writing {} (its temporary file {})",
                self.final_path.display(),
                self.temp_name.display()
            ),
            e,
        )
    }

    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let r = self.out()?.write_all(bytes);
        r.map_err(|e| self.write_error(e))
    }

    /// Overwrites `bytes.len()` bytes at `offset` (already written), then
    /// returns to the end of the file.
    pub fn patch(&mut self, offset: u64, bytes: &[u8]) -> Result<()> {
        let path = self.temp_name.clone();
        let io = |e| Error::io(&path, e);
        let out = self.out()?;
        out.flush().map_err(io)?;
        let f = out.get_mut();
        f.seek(SeekFrom::Start(offset)).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.seek(SeekFrom::End(0)).map_err(io)?;
        Ok(())
    }

    /// Flushes and hands out the file (e.g. to read a spool back); the
    /// temporary file stays owned, and removed on drop.
    pub fn take_file(&mut self) -> Result<File> {
        let out = self
            .out
            .take()
            .ok_or_else(|| Error::Invalid("output file already closed".into()))?;
        out.into_inner()
            .map_err(|e| self.write_error(e.into_error()))
    }

    /// Flushes, `fsync`s, checks the target and the inputs again, and
    /// publishes the file at its final path (see the module comment).
    pub fn commit(mut self) -> Result<()> {
        let file = self.take_file()?;
        let tmp = self.temp_name.clone();
        file.sync_all().map_err(|e| self.write_error(e))?;
        // `file` stays open until the name is published: its `flock` tells
        // other runs' sweeps that the temporary file is alive.
        // An input rewritten during the run makes the output a mix of two
        // versions: the last moment to refuse it.
        inputs::check_unchanged()?;
        // Existence is the publishing call's to check, atomically.
        check_target(&self.final_path, true)?;
        let temp = self
            .temp
            .take()
            .ok_or_else(|| Error::Invalid("committed twice".into()))?;
        let published = if self.overwrite {
            temp.persist(&self.final_path)
        } else {
            temp.persist_noclobber(&self.final_path)
        };
        forget(&tmp);
        drop(file);
        match published {
            Ok(()) => {}
            Err(e) if e.error.kind() == std::io::ErrorKind::AlreadyExists => {
                // `e.path` drops here and removes the temporary file.
                return Err(Error::Invalid(format!(
                    "{} appeared while this command wrote it; not overwriting it (pass --force to replace it)",
                    self.final_path.display()
                )));
            }
            Err(e) => return Err(Error::io(&self.final_path, e.error)),
        }
        sync_dir(&dir_of(&self.final_path));
        Ok(())
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        drop(self.out.take());
        if let Some(temp) = self.temp.take() {
            // Best effort: the name is hidden and unique, and the error
            // that brought us here is the one worth reporting.
            let _ = temp.close();
            forget(&self.temp_name);
        }
    }
}

/// Makes a rename durable (POSIX: the entry lives in the directory). Best
/// effort: some file systems refuse to open directories.
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Removes temporary files `PREFIX*.tmp` in `dir` that no live process
/// holds (their `flock` can be taken) and that are older than a few
/// seconds; returns how many. Never fails: a file it cannot judge is left.
pub fn remove_stale_temps(dir: &Path, prefix: &std::ffi::OsStr) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let prefix = prefix.as_encoded_bytes();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let n = name.as_encoded_bytes();
        let Some(middle) = n
            .strip_prefix(prefix)
            .and_then(|m| m.strip_suffix(TEMP_SUFFIX.as_bytes()))
        else {
            continue;
        };
        // Only names this module makes: exactly the random part between.
        if middle.len() != TEMP_RANDOM || !middle.iter().all(u8::is_ascii_alphanumeric) {
            continue;
        }
        let path = entry.path();
        if is_stale(&path) && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

fn is_stale(path: &Path) -> bool {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return false;
    };
    let old = meta
        .modified()
        .ok()
        .and_then(|t| SystemTime::now().duration_since(t).ok())
        .is_some_and(|age| age >= STALE_AFTER);
    if !meta.is_file() || !old {
        return false;
    }
    let Ok(f) = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
    else {
        return false;
    };
    // SAFETY: `flock` on a descriptor owned by `f` for the call's duration;
    // the lock, if taken, goes with `f` when it is closed below.
    unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

/// Removes every temporary file of this process when SIGINT, SIGTERM or
/// SIGHUP arrives, then lets the signal end the process as it would have
/// (see the module comment). Call first thing in `main`, before any thread
/// exists: threads inherit the blocked mask from their creator.
///
/// A signal the process was started with ignored (`nohup` ignores SIGHUP,
/// a shell's background job SIGINT) stays ignored. Each other one gets a
/// handler that never runs (the signal is blocked everywhere and taken by
/// `sigwait`): as PID 1 of a container, the kernel drops every signal
/// whose action is the default, so without it `docker stop`'s SIGTERM
/// would never reach the listener. For the same reason, when re-raising
/// the signal does not end the process (PID 1 again), it exits with
/// `128 + signal`, the status a shell reports for a death by that signal.
pub fn remove_temps_on_signals() {
    const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];
    // SAFETY: `sigset_t` and `sigaction` are plain data, initialised by
    // `sigemptyset` or read back by `sigaction` before use; `listed` has
    // the signature a plain (not SA_SIGINFO) handler needs;
    // `pthread_sigmask` only changes this thread's mask, and this runs
    // before any other thread exists, so every later thread inherits it.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in SIGNALS {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(s, std::ptr::null(), &mut old) != 0
                || old.sa_sigaction == libc::SIG_IGN
            {
                continue;
            }
            let mut act: libc::sigaction = std::mem::zeroed();
            act.sa_sigaction = listed as *const () as usize;
            act.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut act.sa_mask);
            if libc::sigaction(s, &act, std::ptr::null_mut()) == 0 {
                libc::sigaddset(&mut set, s);
            }
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        set
    };
    let spawned = std::thread::Builder::new()
        .name("ivga-signals".into())
        .spawn(move || loop {
            let mut sig: libc::c_int = 0;
            // SAFETY: `set` is a valid, initialised signal set and `sig` a
            // writable int, both alive for the call.
            if unsafe { libc::sigwait(&set, &mut sig) } != 0 {
                continue;
            }
            // Held until the process is gone: no new temporary file can be
            // created (or published) after the sweep.
            let list = temps();
            for p in list.iter() {
                let _ = std::fs::remove_file(p);
            }
            // SAFETY: restores the default action of a signal this thread
            // has blocked, unblocks it for this thread only and raises it
            // at this thread, whose default action ends the process; where
            // it does not (PID 1), `_exit` does, without running anything
            // of the process's that another thread may be in the middle of.
            unsafe {
                libc::signal(sig, libc::SIG_DFL);
                let mut one: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut one);
                libc::sigaddset(&mut one, sig);
                libc::pthread_sigmask(libc::SIG_UNBLOCK, &one, std::ptr::null_mut());
                libc::raise(sig);
                libc::_exit(128 + sig);
            }
        });
    if spawned.is_err() {
        // No listener: let the signals end the process as before (leaving
        // temporary files for the next run's sweep).
        // SAFETY: as above, on this thread's own mask and these signals'
        // actions.
        unsafe {
            for s in SIGNALS {
                if libc::sigismember(&set, s) == 1 {
                    libc::signal(s, libc::SIG_DFL);
                }
            }
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

/// The handler of the signals [`remove_temps_on_signals`] takes with
/// `sigwait`; it never runs (they are blocked in every thread), it only
/// makes the kernel deliver them to PID 1.
extern "C" fn listed(_sig: libc::c_int) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_unique_and_removed_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.ivga");
        let a = OutputFile::create(&out, false, 64).unwrap();
        let b = OutputFile::create(&out, false, 64).unwrap();
        assert_ne!(a.temp_path(), b.temp_path());
        assert!(a.temp_path().exists() && b.temp_path().exists());
        let (pa, pb) = (a.temp_path().to_path_buf(), b.temp_path().to_path_buf());
        drop(a);
        drop(b);
        assert!(!pa.exists() && !pb.exists());
        assert!(temps().iter().all(|p| p != &pa && p != &pb));
    }

    #[test]
    fn second_of_two_concurrent_commits_without_force_fails() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.ply");
        let mut a = OutputFile::create(&out, false, 64).unwrap();
        let mut b = OutputFile::create(&out, false, 64).unwrap();
        a.write_all(b"first").unwrap();
        b.write_all(b"second").unwrap();
        a.commit().unwrap();
        let e = b.commit().unwrap_err().to_string();
        assert!(e.contains("appeared while"), "{e}");
        assert_eq!(std::fs::read(&out).unwrap(), b"first");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "{left:?}");
    }

    #[test]
    fn stale_temps_of_dead_writers_are_swept_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.ply");
        let prefix = temp_prefix(&out).unwrap();
        let old = SystemTime::now() - Duration::from_secs(60);
        // A live writer's file, made old: its lock keeps it.
        let live = OutputFile::create(&out, false, 64).unwrap();
        File::options()
            .write(true)
            .open(live.temp_path())
            .unwrap()
            .set_modified(old)
            .unwrap();
        // A dead writer's file: no lock, old.
        let stale = dir.path().join(".o.ply.AbCd1234.tmp");
        std::fs::write(&stale, b"half").unwrap();
        File::options()
            .write(true)
            .open(&stale)
            .unwrap()
            .set_modified(old)
            .unwrap();
        // A dead writer's file that is too young to judge.
        let young = dir.path().join(".o.ply.Young123.tmp");
        std::fs::write(&young, b"half").unwrap();
        // Someone else's file with a similar name is not ours to remove.
        let other = dir.path().join(".o.ply.notours.tmp");
        std::fs::write(&other, b"x").unwrap();
        assert_eq!(remove_stale_temps(dir.path(), &prefix), 1);
        assert!(!stale.exists());
        assert!(live.temp_path().exists());
        assert!(other.exists() && young.exists());
        // The next writer of the same output sweeps on its own.
        File::options()
            .write(true)
            .open(&young)
            .unwrap()
            .set_modified(old)
            .unwrap();
        let next = OutputFile::create(&out, false, 64).unwrap();
        assert!(!young.exists() && live.temp_path().exists());
        drop(next);
    }

    #[test]
    fn fifos_and_devices_are_refused_even_with_force() {
        let e = check_target(Path::new("/dev/null"), true).unwrap_err();
        assert!(
            matches!(e, Error::NotRegular { .. }),
            "{e}: a device must never be replaced"
        );
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("f");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = check_target(&fifo, true).unwrap_err();
        assert!(e.to_string().contains("a FIFO"), "{e}");
    }
}
