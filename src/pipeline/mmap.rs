//! The one place that maps files into memory.
//!
//! A [`MappedFile`] is a read-only shared mapping of a whole file plus a
//! high-water mark of bytes already consumed. [`MappedFile::release`] tells
//! the kernel, with `madvise(MADV_DONTNEED)`, that the pages behind the
//! read cursor will not be needed again, so that the process's resident set
//! stays at the size of the chunks in flight however large the file is. The
//! pages stay in the page cache (the mapping is of a file, not anonymous),
//! so a second pass over the same file is still served from memory.
//!
//! A [`HugeSegments`] is the other direction: scratch memory, anonymous and
//! backed by transparent huge pages where the kernel grants them, carved
//! into fixed-capacity vectors. It holds `segments x capacity x
//! size_of::<T>()` bytes rounded up to whole [`HUGE_PAGE`]s (all of it
//! resident once every huge page has been touched), on whichever thread
//! owns it.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use std::marker::PhantomData;

use memmap2::{Advice, Mmap, MmapMut, MmapOptions};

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

/// The size of a transparent huge page: one page-middle-directory entry,
/// 2 MiB with the 4 KiB base pages of x86-64 and arm64 Linux.
pub const HUGE_PAGE: usize = 2 << 20;

/// `segments` vectors of `T`, each of a fixed capacity, carved from one
/// anonymous mapping that, when it spans at least a [`HUGE_PAGE`], starts
/// on a huge-page boundary and is advised `MADV_HUGEPAGE` before anything
/// touches it.
///
/// Why: scratch buffers of a few MiB that a pass fills once fault in 4 KiB
/// at a time, each fault zeroing one page, charging it to the memory
/// cgroup and, when the buffer is freed, one page-table entry to tear
/// down; in huge pages the same bytes take one fault per 2 MiB. A full
/// segment refuses more ([`HugeSegments::push`] hands the value back), so
/// the caller decides where the overflow goes. Memory: the segments' bytes
/// rounded up to whole huge pages (the capacity grows to fill them); the
/// alignment slack is address space only, never touched. With THP off, or
/// no huge page free, the kernel backs the mapping with base pages.
pub struct HugeSegments<T: Copy> {
    /// None when the segments hold nothing (Linux maps no empty range).
    map: Option<MmapMut>,
    /// Byte offset in `map` of segment 0.
    start: usize,
    /// Capacity of each segment.
    each: usize,
    /// Elements written to each segment, never above `each`.
    lens: Vec<usize>,
    _elements: PhantomData<T>,
}

impl<T: Copy> HugeSegments<T> {
    /// Maps `segments` segments of at least `capacity` elements each.
    /// Fails for a zero-sized `T`, one aligned beyond a page, a size that
    /// overflows, or when the kernel refuses the mapping.
    pub fn new(segments: usize, capacity: usize) -> std::io::Result<Self> {
        let size = std::mem::size_of::<T>();
        let invalid = |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidInput, what);
        if size == 0 || std::mem::align_of::<T>() as u64 > page_size() {
            return Err(invalid("element type unfit for a page-aligned buffer"));
        }
        let want = segments
            .checked_mul(capacity)
            .and_then(|n| n.checked_mul(size))
            .ok_or_else(|| invalid("buffer size overflows"))?;
        let huge = want >= HUGE_PAGE;
        let (bytes, slack) = match huge {
            true => (want.div_ceil(HUGE_PAGE) * HUGE_PAGE, HUGE_PAGE),
            false => (want, 0),
        };
        let each = match segments {
            0 => 0,
            _ => bytes / size / segments,
        };
        if each == 0 {
            return Ok(Self::unmapped(segments));
        }
        let map = MmapOptions::new().len(bytes + slack).map_anon()?;
        let start = match huge {
            true => (HUGE_PAGE - map.as_ptr() as usize % HUGE_PAGE) % HUGE_PAGE,
            false => 0,
        };
        if huge {
            // Before the first touch: a page faulted in before the advice
            // stays a base page until khugepaged collapses it. Without THP
            // the advice fails and the mapping keeps base pages.
            let _ = map.advise_range(Advice::HugePage, start, bytes);
        }
        Ok(HugeSegments {
            map: Some(map),
            start,
            each,
            lens: vec![0; segments],
            _elements: PhantomData,
        })
    }

    /// `segments` segments of capacity zero, which map nothing: every
    /// [`HugeSegments::push`] hands its value back.
    pub fn unmapped(segments: usize) -> Self {
        HugeSegments {
            map: None,
            start: 0,
            each: 0,
            lens: vec![0; segments],
            _elements: PhantomData,
        }
    }

    /// The capacity of each segment (at least the one asked for).
    pub fn capacity(&self) -> usize {
        self.each
    }

    pub fn segments(&self) -> usize {
        self.lens.len()
    }

    /// Appends `value` to `segment`, or hands it back when the segment is
    /// full (or there is no such segment).
    #[inline(always)]
    pub fn push(&mut self, segment: usize, value: T) -> std::result::Result<(), T> {
        let each = self.each;
        let Some(len) = self.lens.get_mut(segment) else {
            return Err(value);
        };
        if *len >= each {
            return Err(value);
        }
        let Some(map) = &mut self.map else {
            return Err(value);
        };
        let at = segment * each + *len;
        // SAFETY: `segment < segments` and `len < each`, so element `at` lies
        // below `segments x each`, whose bytes, from `start`, the mapping
        // holds (`new` maps `start + bytes` at least, `bytes >= segments x
        // each x size_of T`). The address is aligned for `T`: `start` is a
        // multiple of the page size, which `new` checked is a multiple of
        // `T`'s alignment, and `at x size_of T` is a multiple of it too.
        // `write` stores without reading or dropping what was there, so an
        // unwritten slot is fine, and `&mut self` excludes every borrow of
        // the segments.
        unsafe {
            map.as_mut_ptr()
                .add(self.start)
                .cast::<T>()
                .add(at)
                .write(value);
        }
        *len += 1;
        Ok(())
    }

    /// The elements pushed to `segment` since the last clear, in order
    /// (empty for a segment that does not exist).
    #[inline(always)]
    pub fn segment(&self, segment: usize) -> &[T] {
        let (Some(&len), Some(map)) = (self.lens.get(segment), &self.map) else {
            return &[];
        };
        // SAFETY: the first `len` elements of the segment were each written
        // by `push` (a length only grows there, one element after its
        // write, and `clear` resets it to zero), so they are initialised
        // `T`s; they lie within the mapping and are aligned (see `push`;
        // `segment < segments`, so the segment's start is within it too).
        // The slice borrows `self`, so the mapping outlives it and no
        // `push` writes while it is alive.
        unsafe {
            std::slice::from_raw_parts(
                map.as_ptr()
                    .add(self.start)
                    .cast::<T>()
                    .add(segment * self.each),
                len,
            )
        }
    }

    /// Empties every segment; the pages stay mapped and resident.
    pub fn clear(&mut self) {
        self.lens.fill(0);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Segments are independent vectors over one mapping: each reads back
    /// exactly what was pushed to it, in order; a full one hands the value
    /// back unchanged; `clear` empties all of them.
    #[test]
    fn huge_segments_carve_and_refuse_when_full() {
        // 3 x 100k x 8 bytes = 2.3 MiB: rounded up to 4 MiB, capacity
        // 174762 a segment.
        let mut s = HugeSegments::<u64>::new(3, 100_000).unwrap();
        assert_eq!(s.capacity(), 2 * HUGE_PAGE / 8 / 3);
        assert_eq!(s.segments(), 3);
        let cap = s.capacity() as u64;
        for i in 0..cap {
            for seg in 0..3 {
                assert_eq!(s.push(seg as usize, i * 3 + seg), Ok(()));
            }
        }
        assert_eq!(s.push(1, 42), Err(42));
        assert_eq!(s.push(3, 7), Err(7), "no fourth segment");
        for seg in 0..3u64 {
            let got = s.segment(seg as usize);
            assert_eq!(got.len() as u64, cap);
            assert!(got.iter().zip(0..).all(|(&v, i)| v == i * 3 + seg));
        }
        assert!(s.segment(3).is_empty());
        s.clear();
        assert!((0..3).all(|seg| s.segment(seg).is_empty()));
        assert_eq!(s.push(2, 9), Ok(()));
        assert_eq!(s.segment(2), &[9]);
    }

    /// Below a huge page the capacity is the one asked for; with nothing
    /// to hold, nothing is mapped and every push is refused.
    #[test]
    fn small_and_empty_huge_segments() {
        let mut small = HugeSegments::<[u8; 3]>::new(4, 10).unwrap();
        assert_eq!(small.capacity(), 10);
        for i in 0..10u8 {
            assert_eq!(small.push(3, [i; 3]), Ok(()));
        }
        assert_eq!(small.push(3, [0; 3]), Err([0; 3]));
        assert_eq!(small.segment(3).len(), 10);
        assert!(small.segment(0).is_empty());
        for mut empty in [
            HugeSegments::<u32>::new(5, 0).unwrap(),
            HugeSegments::unmapped(5),
        ] {
            assert_eq!(empty.capacity(), 0);
            assert_eq!(empty.push(0, 1), Err(1));
            assert!(empty.segment(0).is_empty());
        }
        assert!(
            HugeSegments::<()>::new(1, 1).is_err(),
            "zero-sized elements"
        );
        assert!(HugeSegments::<u64>::new(usize::MAX, 2).is_err(), "overflow");
    }
}
