//! `RangeSource`: the one way the reader touches bytes, "give me `len`
//! bytes at `offset`", so that the same reader serves a file (positioned
//! reads), a memory map, a byte slice in tests, and later an HTTP range
//! source.
//!
//! Memory: none beyond the caller's buffer. Implementations must be usable
//! from several threads at once (`&self`), which `pread` gives for files.

use std::io;

/// Random-access reads of a fixed-length byte source.
pub trait RangeSource {
    /// Total length in bytes.
    fn len(&self) -> u64;

    /// Fills `buf` with the bytes at `offset..offset + buf.len()`; an error
    /// if any of them lies past the end.
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()>;

    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl RangeSource for [u8] {
    fn len(&self) -> u64 {
        <[u8]>::len(self) as u64
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let start = usize::try_from(offset).map_err(|_| past_end(offset, buf.len()))?;
        let end = start
            .checked_add(buf.len())
            .ok_or_else(|| past_end(offset, buf.len()))?;
        let src = self
            .get(start..end)
            .ok_or_else(|| past_end(offset, buf.len()))?;
        buf.copy_from_slice(src);
        Ok(())
    }
}

impl RangeSource for Vec<u8> {
    fn len(&self) -> u64 {
        self.as_slice().len() as u64
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        self.as_slice().read_at(offset, buf)
    }
}

impl<T: RangeSource + ?Sized> RangeSource for &T {
    fn len(&self) -> u64 {
        (**self).len()
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        (**self).read_at(offset, buf)
    }
}

/// Positioned reads (`pread`), which neither move a shared cursor nor need
/// a lock; the length is taken once, when the source is made.
#[derive(Debug)]
pub struct FileSource {
    file: std::fs::File,
    len: u64,
}

impl FileSource {
    pub fn new(file: std::fs::File) -> io::Result<Self> {
        let len = file.metadata()?.len();
        Ok(FileSource { file, len })
    }
}

impl RangeSource for FileSource {
    fn len(&self) -> u64 {
        self.len
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        self.file.read_exact_at(buf, offset)
    }
}

impl RangeSource for crate::pipeline::mmap::MappedFile {
    fn len(&self) -> u64 {
        crate::pipeline::mmap::MappedFile::len(self)
    }

    fn read_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        self.bytes().read_at(offset, buf)
    }
}

fn past_end(offset: u64, len: usize) -> io::Error {
    io::Error::new(
        io::ErrorKind::UnexpectedEof,
        format!("{len} bytes at byte {offset} lie past the end of the source"),
    )
}
