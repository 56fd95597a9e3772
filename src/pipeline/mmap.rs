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
//! # Files that shrink while mapped
//!
//! A read of a mapped page that lies past the end of a file truncated
//! meanwhile raises SIGBUS, which by default kills the process with no
//! message (and, for `convert`, leaves its temporary output behind). Every
//! mapping is therefore listed in a fixed table of slots that a SIGBUS
//! handler (`sigaction` with `SA_SIGINFO`) reads without locks or
//! allocation. When the fault address `si_addr` lies inside a listed
//! mapping, the handler maps anonymous zero pages over the rest of that
//! mapping, from the faulting page on (`mmap(MAP_FIXED | MAP_ANONYMOUS)`),
//! sets the slot's `truncated` flag and returns: the faulting load runs
//! again and reads zeros. Zeros are never used as data: the pipeline asks
//! every source for [`MappedFile::check_intact`] before it hands a batch or
//! an error to its consumer and after the last one, which sees the flag (or
//! the smaller size, by `fstat`) and returns [`Error::Changed`] naming the
//! file. A fault outside every listed mapping is not ours: the handler
//! reinstates the handler it replaced (Rust's own, which reports stack
//! overflows) and returns, so the fault repeats under it. `mmap` is not on
//! POSIX's list of async-signal-safe functions, but on Linux it is one
//! system call, with no user-space state to corrupt; the handler touches
//! nothing else but atomics.
//!
//! The same check compares the file's size and modification time with
//! those at open, so a scan rewritten in place during a pass is reported
//! too (see also [`super::inputs`] for rewrites between passes).

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, AtomicUsize, Ordering};
use std::sync::Once;

use memmap2::{Advice, Mmap, MmapOptions};

use super::inputs::{self, Stamp};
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
    /// The open file and what it was when mapped; `None` for bytes in
    /// memory.
    file: Option<(File, Stamp)>,
    /// The SIGBUS slot listing the mapping, if one was free.
    slot: Option<usize>,
}

impl MappedFile {
    /// Maps a regular file (anything else is refused without blocking; see
    /// [`inputs::open_regular`]).
    pub fn open(path: &Path) -> Result<Self> {
        let file = inputs::open_regular(path)?;
        let meta = file.metadata().map_err(|e| Error::io(path, e))?;
        let stamp = Stamp::of(&meta);
        let len = meta.len();
        let mut slot = None;
        let map = if len == 0 {
            Backing::Empty
        } else {
            install_sigbus_handler();
            // SAFETY: the mapping is read-only. Another process may change
            // the file while it is mapped: bytes rewritten in place are seen
            // by later reads (caught by `check_intact`'s size and time
            // check), and pages lost to a truncation raise SIGBUS, which the
            // handler of this module turns into zeros and a flag once the
            // mapping is listed below (see the module comment).
            let map = unsafe { MmapOptions::new().map(&file) }.map_err(|e| Error::io(path, e))?;
            slot = list_mapping(map.as_ptr() as usize, map.len());
            // Sequential read-ahead: the data is streamed front to back.
            let _ = map.advise(Advice::Sequential);
            Backing::Map(map)
        };
        let mapped = MappedFile {
            path: path.to_path_buf(),
            map,
            released: AtomicU64::new(0),
            file: Some((file, stamp)),
            slot,
        };
        // The file may have shrunk between the `fstat` and the mapping.
        mapped.check_intact()?;
        Ok(mapped)
    }

    /// Wraps bytes already in memory; `path` is only used in messages.
    pub fn from_vec(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Self {
        MappedFile {
            path: path.into(),
            map: Backing::Owned(bytes),
            released: AtomicU64::new(0),
            file: None,
            slot: None,
        }
    }

    /// Fails with [`Error::Changed`] if the file was truncated under the
    /// mapping (bytes read past its new end were zeros) or rewritten since
    /// it was mapped (other size or modification time). Cheap: one atomic
    /// load and one `fstat`; call it before using what was read.
    pub fn check_intact(&self) -> Result<()> {
        let Some((file, stamp)) = &self.file else {
            return Ok(());
        };
        let truncated = self
            .slot
            .and_then(|i| SLOTS.get(i))
            .is_some_and(|s| s.truncated.load(Ordering::Acquire));
        let now = file.metadata().map(|m| Stamp::of(&m));
        let changed = |what: String| {
            Err(Error::Changed {
                path: self.path.clone(),
                what,
            })
        };
        match now {
            Ok(now) if truncated || now.len < stamp.len => changed(format!(
                "it was truncated from {} to {} bytes while mapped; \
                 the bytes past its new end read as zeros and were not used",
                stamp.len, now.len
            )),
            Ok(now) => match stamp.difference(&now) {
                Some(what) => changed(format!("while it was read, {what}")),
                None => Ok(()),
            },
            Err(_) if truncated => changed(format!(
                "it was truncated while mapped (it had {} bytes); \
                 the bytes past its new end read as zeros and were not used",
                stamp.len
            )),
            Err(e) => Err(Error::io(&self.path, e)),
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

impl Drop for MappedFile {
    fn drop(&mut self) {
        // Unlisted before `map` drops and is unmapped: the handler must not
        // map pages into an address range that may be reused.
        if let Some(s) = self.slot.and_then(|i| SLOTS.get(i)) {
            s.state.store(FREE, Ordering::Release);
        }
    }
}

/// Mappings listed for the SIGBUS handler at once, at most; a mapping
/// beyond them is not guarded (a truncation then kills as SIGBUS does).
/// A `.conf` set maps each member; 1024 slots are 24 KiB.
const SLOT_COUNT: usize = 1024;

const FREE: u8 = 0;
const CLAIMED: u8 = 1;
const LISTED: u8 = 2;

/// One listed mapping, read by the handler with atomic loads only.
struct Slot {
    state: AtomicU8,
    start: AtomicUsize,
    end: AtomicUsize,
    truncated: AtomicBool,
}

#[allow(clippy::declare_interior_mutable_const)]
const EMPTY_SLOT: Slot = Slot {
    state: AtomicU8::new(FREE),
    start: AtomicUsize::new(0),
    end: AtomicUsize::new(0),
    truncated: AtomicBool::new(false),
};

static SLOTS: [Slot; SLOT_COUNT] = [EMPTY_SLOT; SLOT_COUNT];

/// The page size, for the handler (which must not call `sysconf`).
static PAGE: AtomicUsize = AtomicUsize::new(4096);

/// The SIGBUS action before ours, reinstated for faults that are not ours.
static mut PREVIOUS: Option<libc::sigaction> = None;

static INSTALL: Once = Once::new();

/// Lists `[start, start + len)`; returns its slot, or `None` when every
/// slot is taken.
fn list_mapping(start: usize, len: usize) -> Option<usize> {
    for (i, s) in SLOTS.iter().enumerate() {
        if s.state
            .compare_exchange(FREE, CLAIMED, Ordering::AcqRel, Ordering::Relaxed)
            .is_ok()
        {
            s.start.store(start, Ordering::Relaxed);
            s.end.store(start.saturating_add(len), Ordering::Relaxed);
            s.truncated.store(false, Ordering::Relaxed);
            s.state.store(LISTED, Ordering::Release);
            return Some(i);
        }
    }
    None
}

fn install_sigbus_handler() {
    INSTALL.call_once(|| {
        PAGE.store(page_size() as usize, Ordering::Relaxed);
        // SAFETY: `sigaction` structs are plain data, valid when zeroed;
        // `on_sigbus` has the signature SA_SIGINFO requires. PREVIOUS is
        // written once here, inside `call_once`, before the handler that
        // reads it is installed, and never again.
        unsafe {
            let mut act: libc::sigaction = std::mem::zeroed();
            act.sa_sigaction = on_sigbus as *const () as usize;
            act.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK;
            libc::sigemptyset(&mut act.sa_mask);
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(libc::SIGBUS, std::ptr::null(), &mut old) == 0 {
                *std::ptr::addr_of_mut!(PREVIOUS) = Some(old);
                libc::sigaction(libc::SIGBUS, &act, std::ptr::null_mut());
            }
        }
    });
}

/// The SIGBUS handler; see the module comment. Async-signal-safe: atomic
/// loads and stores, `mmap` and `sigaction` system calls, nothing else.
extern "C" fn on_sigbus(_sig: libc::c_int, info: *mut libc::siginfo_t, _ctx: *mut libc::c_void) {
    // SAFETY: the kernel passes a valid `siginfo_t` to an SA_SIGINFO
    // handler; `si_addr` is the faulting address for SIGBUS.
    let addr = unsafe { (*info).si_addr() } as usize;
    let page = PAGE.load(Ordering::Relaxed);
    for s in SLOTS.iter() {
        if s.state.load(Ordering::Acquire) != LISTED {
            continue;
        }
        let (start, end) = (
            s.start.load(Ordering::Relaxed),
            s.end.load(Ordering::Relaxed),
        );
        if addr < start || addr >= end {
            continue;
        }
        let from = addr & !(page - 1);
        // SAFETY: `[from, end)` lies inside a live mapping of ours (it is
        // listed, and a MappedFile unlists itself before it unmaps), whose
        // bytes are only ever read through shared slices: replacing its
        // pages by zero pages changes what they read, not whether the
        // memory is valid. MAP_FIXED over our own range cannot clobber
        // anything else.
        let r = unsafe {
            libc::mmap(
                from as *mut libc::c_void,
                end - from,
                libc::PROT_READ,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS | libc::MAP_FIXED,
                -1,
                0,
            )
        };
        if r != libc::MAP_FAILED {
            s.truncated.store(true, Ordering::Release);
            return;
        }
        break;
    }
    // Not ours (or the zero pages could not be mapped): the fault repeats
    // under the action we replaced, which reports it and ends the process.
    // SAFETY: PREVIOUS was written before this handler was installed and
    // is only read since; `sigaction` is async-signal-safe.
    unsafe {
        let previous = *std::ptr::addr_of!(PREVIOUS);
        match previous {
            Some(old) => libc::sigaction(libc::SIGBUS, &old, std::ptr::null_mut()),
            None => {
                let mut dfl: libc::sigaction = std::mem::zeroed();
                dfl.sa_sigaction = libc::SIG_DFL;
                libc::sigaction(libc::SIGBUS, &dfl, std::ptr::null_mut())
            }
        };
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
    let file = inputs::open_regular(path)?;
    let mut buf = Vec::with_capacity(n);
    file.take(n as u64)
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, e))?;
    Ok(buf)
}
