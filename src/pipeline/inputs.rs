//! The inputs of one command: regular files only, one version of each from
//! the first read to the last, and never the command's own output.
//!
//! Input: the paths a command reads (scans, `.conf` members, assets).
//! Output: open [`File`]s, and a process-wide record of what each input was
//! when the command started ([`Session`]). Memory: one entry of about 100
//! bytes per input. Threads: any; the record sits behind one mutex, taken
//! once per file opened and once per check, never on a per-point path.
//!
//! Why regular files only: a scan is memory-mapped and read more than once
//! (pass 1, pass 2, the source hash). A FIFO without a writer blocks
//! `open(2)` forever, and a FIFO or a character device maps as zero bytes,
//! which would read as an empty scan. [`open_regular`] therefore `stat`s
//! the path before opening it (a FIFO is never opened), and opens with
//! `O_NONBLOCK` and `fstat`s the result, so that a path swapped for a FIFO
//! between the two calls cannot block either.
//!
//! Why a session: `ivga build` maps each scan several times, minutes
//! apart. A scan rewritten in place in between (`cp new.ply scan.ply`)
//! would give an asset built from two versions, labelled with the hash of
//! the second. A [`Session`] notes the device, inode, size and modification
//! time of every input when the command starts or first opens it; every
//! later open compares ([`note_opened`]), and so does the atomic writer
//! just before it publishes an output ([`check_unchanged`]). The same
//! record lets the writer refuse an output that is one of the inputs,
//! compared by (device, inode), not by spelling ([`input_at`]). Without a
//! session (library callers, unit tests) none of this is checked, so tests
//! that rewrite one path between opens in one process keep working.

use std::fs::{File, FileType, Metadata};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::error::{Error, Result};

/// Why inputs must be regular files, for [`Error::NotRegular`].
const INPUT_WHY: &str =
    "ivga reads only regular files (it maps them into memory and reads them more than once)";

/// What a file type is, in words, for messages.
pub fn kind_of(t: FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// Opens an input for reading; refuses anything but a regular file
/// without blocking (see the module comment), and notes it in the session.
pub fn open_regular(path: &Path) -> Result<File> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, &meta));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, &meta));
    }
    note_opened(path, &meta)?;
    Ok(file)
}

fn not_regular(path: &Path, meta: &Metadata) -> Error {
    Error::NotRegular {
        path: path.to_path_buf(),
        found: kind_of(meta.file_type()),
        why: INPUT_WHY,
    }
}

/// What identifies one version of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub dev: u64,
    pub ino: u64,
    pub len: u64,
    /// Modification time, seconds and nanoseconds.
    pub mtime: (i64, i64),
}

impl Stamp {
    pub fn of(m: &Metadata) -> Self {
        Stamp {
            dev: m.dev(),
            ino: m.ino(),
            len: m.len(),
            mtime: (m.mtime(), m.mtime_nsec()),
        }
    }

    fn same_file(&self, other: &Stamp) -> bool {
        self.dev == other.dev && self.ino == other.ino
    }

    /// How `now` differs from `self`, in words; `None` when it does not.
    pub fn difference(&self, now: &Stamp) -> Option<String> {
        if !self.same_file(now) {
            return Some("the path now names another file (replaced, e.g. by a rename)".into());
        }
        if self.len != now.len {
            return Some(format!(
                "its size went from {} to {} bytes",
                self.len, now.len
            ));
        }
        if self.mtime != now.mtime {
            return Some(format!(
                "it was modified (same size, {} bytes, new modification time)",
                self.len
            ));
        }
        None
    }
}

struct Entry {
    path: PathBuf,
    stamp: Stamp,
}

static SESSION: Mutex<Option<Vec<Entry>>> = Mutex::new(None);

fn session() -> MutexGuard<'static, Option<Vec<Entry>>> {
    // A panic elsewhere while holding the lock leaves a usable list.
    SESSION.lock().unwrap_or_else(|p| p.into_inner())
}

/// The inputs of the running command; see the module comment. Ends (and
/// forgets every input) when dropped.
pub struct Session(());

impl Session {
    /// Starts a session with the inputs named on the command line. Paths
    /// that cannot be `stat`ed yet are skipped: opening them reports why.
    pub fn begin<P: AsRef<Path>>(paths: impl IntoIterator<Item = P>) -> Session {
        let mut list = Vec::new();
        for p in paths {
            let p = p.as_ref();
            if let Ok(m) = std::fs::metadata(p) {
                list.push(Entry {
                    path: p.to_path_buf(),
                    stamp: Stamp::of(&m),
                });
            }
        }
        *session() = Some(list);
        Session(())
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        *session() = None;
    }
}

/// Compares a file just opened with what the session knew of it (same path
/// or same inode), and adds it when new. Without a session, does nothing.
pub fn note_opened(path: &Path, meta: &Metadata) -> Result<()> {
    let mut guard = session();
    let Some(list) = guard.as_mut() else {
        return Ok(());
    };
    let now = Stamp::of(meta);
    let known = list
        .iter()
        .find(|e| e.path == path)
        .or_else(|| list.iter().find(|e| e.stamp.same_file(&now)));
    match known {
        Some(e) => match e.stamp.difference(&now) {
            Some(what) => Err(Error::Changed {
                path: path.to_path_buf(),
                what: format!("since an earlier read by this command, {what}"),
            }),
            None => Ok(()),
        },
        None => {
            list.push(Entry {
                path: path.to_path_buf(),
                stamp: now,
            });
            Ok(())
        }
    }
}

/// Checks that every input of the session is still the version first
/// read. An input that was deleted meanwhile is not an error: its inode,
/// which is what was read, could not change after that. Without a session,
/// does nothing.
pub fn check_unchanged() -> Result<()> {
    let guard = session();
    let Some(list) = guard.as_ref() else {
        return Ok(());
    };
    for e in list {
        let now = match std::fs::metadata(&e.path) {
            Ok(m) => Stamp::of(&m),
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => continue,
            Err(err) => return Err(Error::io(&e.path, err)),
        };
        if let Some(what) = e.stamp.difference(&now) {
            return Err(Error::Changed {
                path: e.path.clone(),
                what: format!("since this command first read it, {what}"),
            });
        }
    }
    Ok(())
}

/// The input of the session that `meta` (an output path's metadata) is
/// the same file as, compared by device and inode.
pub fn input_at(meta: &Metadata) -> Option<PathBuf> {
    let guard = session();
    let now = Stamp::of(meta);
    guard
        .as_ref()?
        .iter()
        .find(|e| e.stamp.same_file(&now))
        .map(|e| e.path.clone())
}
