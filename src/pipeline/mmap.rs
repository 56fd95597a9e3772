//! The one place that maps files into memory.
//!
//! A [`MappedFile`] is a read-only shared mapping of a whole file plus a
//! high-water mark of bytes already consumed. [`MappedFile::release`] tells
//! the kernel, with `madvise(MADV_DONTNEED)`, that the pages behind the
//! read cursor will not be needed again, so that the process's resident set
//! stays at the size of the chunks in flight however large the file is. The
//! pages stay in the page cache (the mapping is of a file, not anonymous),
//! so a second pass over the same file is still served from memory.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use memmap2::{Advice, Mmap, MmapOptions};

use crate::error::{Error, Result};

/// The bytes behind a [`MappedFile`].
enum Backing {
    /// An empty file: mapping zero bytes is an error on Linux.
    Empty,
    Map(Mmap),
    /// Bytes already in memory (tests, fuzzing, small generated inputs).
    Owned(Vec<u8>),
}

/// A read-only memory map of a whole file (or an in-memory stand-in).
pub struct MappedFile {
    path: PathBuf,
    map: Backing,
    /// Bytes before this offset (page aligned) have been released.
    released: AtomicU64,
}

impl MappedFile {
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let map = if len == 0 {
            Backing::Empty
        } else {
            // SAFETY: the mapping is read-only and private to this process.
            // If another process truncates the file while it is mapped,
            // reading the lost pages raises SIGBUS; like ripgrep (whose
            // `MmapChoice::auto` carries the same caveat) we accept that for
            // scan files, which are not edited while being converted.
            let map = unsafe { MmapOptions::new().map(&file) }.map_err(|e| Error::io(path, e))?;
            // Sequential read-ahead: the data is streamed front to back.
            let _ = map.advise(Advice::Sequential);
            Backing::Map(map)
        };
        Ok(MappedFile {
            path: path.to_path_buf(),
            map,
            released: AtomicU64::new(0),
        })
    }

    /// Wraps bytes already in memory; `path` is only used in messages.
    pub fn from_vec(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Self {
        MappedFile {
            path: path.into(),
            map: Backing::Owned(bytes),
            released: AtomicU64::new(0),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn bytes(&self) -> &[u8] {
        match &self.map {
            Backing::Empty => &[],
            Backing::Map(m) => m,
            Backing::Owned(v) => v,
        }
    }

    pub fn len(&self) -> u64 {
        self.bytes().len() as u64
    }

    pub fn is_empty(&self) -> bool {
        self.bytes().is_empty()
    }

    /// Releases the pages that lie wholly before `offset`. Safe to call from
    /// any thread and with offsets that go backwards (those are ignored).
    pub fn release(&self, offset: u64) {
        let Backing::Map(map) = &self.map else { return };
        let page = page_size();
        let end = (offset.min(map.len() as u64) / page) * page;
        let start = self.released.fetch_max(end, Ordering::AcqRel);
        if end <= start {
            return;
        }
        // SAFETY: MADV_DONTNEED on a read-only, file-backed, shared-clean
        // mapping only drops this process's page-table entries; a later read
        // of those bytes faults the same file contents back in from the page
        // cache. No Rust reference observes different bytes, so no slice that
        // may still be alive elsewhere is invalidated.
        unsafe {
            let _ = map.unchecked_advise_range(
                memmap2::UncheckedAdvice::DontNeed,
                start as usize,
                (end - start) as usize,
            );
        }
    }
}

fn page_size() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if p > 0 {
        p as u64
    } else {
        4096
    }
}

/// Reads at most `n` bytes from the start of a file, for sniffing formats.
pub fn read_prefix(path: &Path, n: usize) -> Result<Vec<u8>> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut buf = Vec::with_capacity(n);
    file.take(n as u64)
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, e))?;
    Ok(buf)
}

/// Peak resident set size of this process in bytes (`VmHWM`), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// CPU time this process has used so far (user + system, every thread),
/// in seconds, if known: divided by a phase's wall time it says how many
/// cores the phase kept busy, and per point what it costs.
pub fn process_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: `rusage` is plain data for which all-zero bytes are valid,
        // and `getrusage` only writes the struct it is given.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: a valid, writable `rusage` for the call's duration.
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
            return None;
        }
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Some(secs(u.ru_utime) + secs(u.ru_stime))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Keeps the allocator from returning batch-sized blocks to the kernel.
///
/// Every span in flight owns a batch of a few MiB. glibc serves blocks that
/// large with `mmap` and unmaps them on free, so each new batch would fault
/// in (and the kernel zero) fresh pages: on a binary PLY that doubled the
/// system time of a pass (85,000 minor faults for 20M points, 23,000 with
/// this). Raising the mmap and trim thresholds above the largest batch keeps
/// freed batches in the heap for the next span. The pipeline's memory bound
/// is unchanged: it is set by the window, not by the allocator.
///
/// Call once at start-up, before threads are spawned. Does nothing on
/// allocators other than glibc's.
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        const THRESHOLD: libc::c_int = 64 << 20;
        // SAFETY: mallopt only changes allocator parameters; it is called
        // before any other thread exists, so no allocation races with it.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, THRESHOLD);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 4 * THRESHOLD);
        }
    }
}

/// Hands the free pages of the allocator's heaps back to the kernel.
///
/// With [`tune_allocator`]'s thresholds, blocks below 64 MiB that a phase
/// frees stay resident in the heap, which is what the pipeline wants
/// between spans but not between phases: pass 1 of `ivga simplify` frees
/// about 100 MiB of partitioned records at its end, and the later phases
/// reuse only part of it; pass 2 frees its batches in the pool threads'
/// heaps, where the writer, on the caller's thread, cannot reuse them.
/// Call between phases. Does nothing on allocators other than glibc's.
pub fn release_free_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `malloc_trim` only returns wholly free pages of glibc's own
    // arenas to the kernel, taking each arena's lock; it touches no live
    // allocation.
    unsafe {
        libc::malloc_trim(0);
    }
}
