//! The process's memory and CPU accounting, and the allocator settings
//! that keep the pipeline's memory bound honest: peak resident set
//! (`VmHWM`), bytes read from storage (`/proc/self/io`), CPU time
//! (`getrusage`), glibc's `mallopt` thresholds and
//! `malloc_trim` between phases.
//!
//! Input: the process itself (`/proc/self/status`, `getrusage`). Output:
//! figures for the reports, or allocator settings. Memory: none held;
//! any thread (but [`tune_allocator`] before threads are spawned).

/// Peak resident set size of this process in bytes (`VmHWM`), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Bytes this process has caused to be read from storage so far
/// (`read_bytes` of `/proc/self/io`: page faults on the mapped scans
/// included, pages already in the page cache not), if known.
pub fn storage_read_bytes() -> Option<u64> {
    let io = std::fs::read_to_string("/proc/self/io").ok()?;
    let line = io.lines().find(|l| l.starts_with("read_bytes:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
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
