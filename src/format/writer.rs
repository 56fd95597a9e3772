//! The streaming writer: chunks go to disk as they are produced, the table
//! of contents goes last, and the header is written at the very end.
//!
//! How it works: [`AssetWriter::create`] opens a temporary file beside the
//! output (same directory, so the final `rename` is atomic on POSIX file
//! systems) and writes 64 zero bytes where the header goes. Each `write_*`
//! call compresses one chunk (zstd at the chosen level, or raw when that is
//! not larger) and appends it. [`AssetWriter::finish`] appends the table of
//! contents, seeks back to write the real header, `fsync`s, renames the
//! temporary file onto the output and `fsync`s the directory. Until the
//! header is written the file starts with zeros, which no reader accepts, and
//! it is not at the output path at all; a killed build therefore never
//! leaves a file that reads as valid. A writer dropped without `finish`
//! removes its temporary file.
//!
//! Memory: one chunk's payload plus its compressed form at a time, plus 40
//! bytes per chunk for the table of contents. Threads: zstd runs on the
//! calling thread.

use std::fs::File;
use std::io::{BufWriter, Cursor, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::crc32c::crc32c;
use super::error::FormatError;
use super::raw::*;
use super::types::*;
use crate::error::Error;

/// How to write an asset.
#[derive(Debug, Clone, Copy)]
pub struct WriteOptions {
    /// Replace an existing output file (`--force`).
    pub overwrite: bool,
    /// zstd level (1..=22); `None` stores every chunk raw.
    pub zstd_level: Option<i32>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            overwrite: false,
            zstd_level: Some(19),
        }
    }
}

/// What one written chunk cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrittenChunk {
    pub entry: RawTocEntry,
}

enum Target {
    File {
        out: BufWriter<File>,
        tmp: PathBuf,
        dest: PathBuf,
        overwrite: bool,
    },
    Memory(Cursor<Vec<u8>>),
}

/// Writes one `.ivga` asset, streaming. See the module comment.
pub struct AssetWriter {
    target: Option<Target>,
    options: WriteOptions,
    toc: Vec<RawTocEntry>,
    offset: u64,
}

impl AssetWriter {
    /// Starts writing the asset that will appear at `path` on `finish`.
    pub fn create(path: &Path, options: WriteOptions) -> Result<Self, Error> {
        if path.is_dir() {
            return Err(Error::Invalid(format!(
                "{}: is a directory, not a file path for the asset",
                path.display()
            )));
        }
        if !options.overwrite && path.exists() {
            return Err(Error::Invalid(format!(
                "{} exists; pass --force to overwrite it",
                path.display()
            )));
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .ok_or_else(|| Error::Invalid(format!("{}: not a file path", path.display())))?;
        let tmp = dir.join(format!(
            ".{}.tmp-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&tmp)
            // The user's path, not the temporary name beside it.
            .map_err(|e| Error::io(path, e))?;
        let mut w = AssetWriter {
            target: Some(Target::File {
                out: BufWriter::new(file),
                tmp,
                dest: path.to_path_buf(),
                overwrite: options.overwrite,
            }),
            options,
            toc: Vec::new(),
            offset: 0,
        };
        w.put(&[0u8; HEADER_SIZE])?;
        Ok(w)
    }

    /// Fails at once where [`AssetWriter::create`] would fail when the
    /// work is done: an output that exists (without `overwrite`), a path
    /// that is a directory, a directory that does not exist or cannot be
    /// written (the temporary file is created there and removed again).
    /// For commands that stream scans for minutes or hours before they
    /// write.
    pub fn check_target(path: &Path, overwrite: bool) -> Result<(), Error> {
        let options = WriteOptions {
            overwrite,
            zstd_level: None,
        };
        // Dropped unfinished: the temporary file is removed.
        AssetWriter::create(path, options).map(drop)
    }

    /// A writer into memory (tests, fuzz seeds, benchmarks).
    pub fn in_memory(options: WriteOptions) -> Self {
        let mut c = Cursor::new(Vec::new());
        // Writing to a Vec cannot fail.
        let _ = c.write_all(&[0u8; HEADER_SIZE]);
        AssetWriter {
            target: Some(Target::Memory(c)),
            options,
            toc: Vec::new(),
            offset: HEADER_SIZE as u64,
        }
    }

    fn io_err(&self, e: std::io::Error) -> Error {
        match &self.target {
            Some(Target::File { tmp, .. }) => Error::io(tmp, e),
            _ => Error::io("<memory>", e),
        }
    }

    fn put(&mut self, b: &[u8]) -> Result<(), Error> {
        let r = match &mut self.target {
            Some(Target::File { out, .. }) => out.write_all(b),
            Some(Target::Memory(c)) => c.write_all(b),
            None => Ok(()),
        };
        r.map_err(|e| self.io_err(e))?;
        self.offset += b.len() as u64;
        Ok(())
    }

    fn format_err(&self, source: FormatError) -> Error {
        let path = match &self.target {
            Some(Target::File { dest, .. }) => dest.clone(),
            _ => PathBuf::from("<memory>"),
        };
        Error::Format { path, source }
    }

    /// Appends one chunk. `required` marks chunks a reader that does not
    /// know `kind` must refuse the file for.
    pub fn add_chunk(
        &mut self,
        kind: [u8; 4],
        ident: u32,
        required: bool,
        payload: &[u8],
    ) -> Result<WrittenChunk, Error> {
        if u32::try_from(self.toc.len() + 1).is_err() {
            return Err(Error::Invalid("more than 2^32 - 1 chunks".into()));
        }
        let compressed = match self.options.zstd_level {
            Some(level) => Some(zstd::bulk::compress(payload, level).map_err(|e| self.io_err(e))?),
            None => None,
        };
        let (codec, stored): (u8, &[u8]) = match &compressed {
            Some(c) if c.len() < payload.len() => (CODEC_ZSTD, c),
            _ => (CODEC_RAW, payload),
        };
        let entry = RawTocEntry {
            kind,
            flags: if required { CHUNK_FLAG_REQUIRED } else { 0 },
            codec,
            unused: 0,
            ident,
            crc32c: crc32c(stored),
            offset: self.offset,
            stored_size: stored.len() as u64,
            raw_size: payload.len() as u64,
        };
        self.put(stored)?;
        self.toc.push(entry);
        Ok(WrittenChunk { entry })
    }

    fn typed(
        &mut self,
        kind: [u8; 4],
        ident: u32,
        required: bool,
        p: Result<Vec<u8>, FormatError>,
    ) -> Result<WrittenChunk, Error> {
        let p = p.map_err(|e| self.format_err(e))?;
        self.add_chunk(kind, ident, required, &p)
    }

    pub fn write_metadata(&mut self, m: &Metadata) -> Result<WrittenChunk, Error> {
        self.typed(KIND_META, 0, true, m.encode())
    }

    pub fn write_mesh(&mut self, m: &Mesh) -> Result<WrittenChunk, Error> {
        self.typed(KIND_MESH, 0, true, m.encode())
    }

    pub fn write_tile_page(&mut self, t: &TilePage) -> Result<WrittenChunk, Error> {
        self.typed(KIND_TILE, t.page, true, t.encode())
    }

    pub fn write_grid3(&mut self, g: &IrradianceGrid3) -> Result<WrittenChunk, Error> {
        self.typed(KIND_GRD3, g.id, true, g.encode())
    }

    pub fn write_grid2(&mut self, g: &IrradianceGrid2) -> Result<WrittenChunk, Error> {
        self.typed(KIND_GRD2, g.id, true, g.encode())
    }

    /// The preview is optional: readers that do not know it may skip it.
    pub fn write_preview(&mut self, p: &Preview) -> Result<WrittenChunk, Error> {
        if !p.png.starts_with(&PNG_SIGNATURE) {
            return Err(Error::Invalid("preview is not a PNG file".into()));
        }
        self.add_chunk(KIND_PREV, 0, false, &p.png)
    }

    fn finish_layout(&mut self) -> Result<RawHeader, Error> {
        if !self.toc.iter().any(|e| e.kind == KIND_META) {
            return Err(Error::Invalid(
                "an .ivga asset needs a metadata chunk; none was written".into(),
            ));
        }
        let toc_offset = self.offset;
        let toc: Vec<u8> = self.toc.iter().flat_map(|e| e.to_bytes()).collect();
        self.put(&toc)?;
        Ok(RawHeader::new(
            self.offset,
            toc_offset,
            self.toc.len() as u32,
            crc32c(&toc),
        ))
    }

    /// Writes the table of contents and header, makes the file durable and
    /// moves it to its final path. Returns the table of contents.
    pub fn finish(mut self) -> Result<Vec<RawTocEntry>, Error> {
        let header = self.finish_layout()?;
        match self.target.take() {
            Some(Target::File {
                out,
                tmp,
                dest,
                overwrite,
            }) => {
                let done = (|| -> std::io::Result<()> {
                    let mut f = out.into_inner().map_err(|e| e.into_error())?;
                    f.seek(SeekFrom::Start(0))?;
                    f.write_all(&header.to_bytes())?;
                    f.sync_all()
                })();
                if let Err(e) = done {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(Error::io(&tmp, e));
                }
                if !overwrite && dest.exists() {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(Error::Invalid(format!(
                        "{} appeared while writing; pass --force to overwrite it",
                        dest.display()
                    )));
                }
                if let Err(e) = std::fs::rename(&tmp, &dest) {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(Error::io(&dest, e));
                }
                if let Some(dir) = dest.parent().filter(|d| !d.as_os_str().is_empty()) {
                    // Makes the rename itself durable; not every file system
                    // lets a directory be opened for this, which is harmless.
                    if let Ok(d) = File::open(dir) {
                        let _ = d.sync_all();
                    }
                }
            }
            Some(Target::Memory(_)) | None => {}
        }
        Ok(std::mem::take(&mut self.toc))
    }

    /// Finishes an in-memory writer and returns the file's bytes.
    pub fn finish_to_vec(mut self) -> Result<Vec<u8>, Error> {
        let header = self.finish_layout()?;
        match self.target.take() {
            Some(Target::Memory(c)) => {
                let mut v = c.into_inner();
                v[..HEADER_SIZE].copy_from_slice(&header.to_bytes());
                Ok(v)
            }
            _ => Err(Error::Invalid("finish_to_vec on a writer to a file".into())),
        }
    }
}

impl Drop for AssetWriter {
    fn drop(&mut self) {
        if let Some(Target::File { tmp, .. }) = self.target.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}
