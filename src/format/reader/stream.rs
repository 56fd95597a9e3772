//! A chunk's payload decoded as a stream (format spec 6 and 9.2): raw
//! bytes as stored, or exactly one zstd frame whose window and declared
//! size are checked before decoding and whose output is cut one byte past
//! the chunk's `raw_size`. Input: the stored bytes and their TOC entry;
//! output: a [`Read`] of the payload. Memory: the decoder's window, at
//! most [`ReadLimits::max_window`], and the caller's buffer. No threads.

use super::*;

/// Bytes decoded per step when a payload is streamed.
pub(super) const STREAM_BLOCK: usize = 1 << 16;

/// A chunk's decoded payload, read as it is decoded. For zstd the stored
/// bytes must be exactly one frame, with no dictionary, a content size
/// (when the header has one) equal to `raw_size`, and a window within
/// [`ReadLimits::max_window`]; decoding stops one byte past `raw_size`, so
/// that a frame that claims little and expands a lot, or a declared size
/// far above what the frame holds, costs no more than `raw_size + 1`
/// bytes, and [`PayloadStream::finish`] checks the length is exact.
pub(super) struct PayloadStream<'a> {
    pub(super) chunk: ChunkRef,
    pub(super) raw_size: u64,
    pub(super) inner: Box<dyn Read + 'a>,
    /// Decoded bytes handed out so far.
    pub(super) read: u64,
    /// Bytes to reserve before decoding: `raw_size`, but at most eight
    /// times the stored bytes and 4 KiB, so that a frame that lies about
    /// its size reserves no more than its bytes could plausibly expand to
    /// (spec 9.2: buffers grow as decoded bytes arrive).
    pub(super) hint: usize,
}

impl<'a> PayloadStream<'a> {
    pub(super) fn new(
        e: &TocEntry,
        stored: &'a [u8],
        limits: &ReadLimits,
    ) -> Result<Self, FormatError> {
        let c = e.chunk_ref();
        let raw_size = e.raw.raw_size;
        let inner: Box<dyn Read + 'a> = match e.raw.codec {
            CODEC_RAW => Box::new(stored),
            CODEC_ZSTD => Box::new(zstd_frame(c, stored, raw_size, limits)?.take(raw_size + 1)),
            codec => return Err(FormatError::Codec { chunk: c, codec }),
        };
        let hint = raw_size.min(stored.len() as u64 * 8 + 4096) as usize;
        Ok(PayloadStream {
            chunk: c,
            raw_size,
            inner,
            read: 0,
            hint,
        })
    }

    pub(super) fn decode_err(&self, e: std::io::Error) -> FormatError {
        FormatError::Decompress {
            chunk: self.chunk,
            message: e.to_string(),
        }
    }

    pub(super) fn short(&self, found: u64) -> FormatError {
        FormatError::Payload {
            chunk: self.chunk,
            at: 0,
            expected: format!("{} decompressed bytes (table of contents)", self.raw_size),
            found: if found > self.raw_size {
                "more".to_string()
            } else {
                found.to_string()
            },
        }
    }

    /// Fills `buf` or fails: a payload shorter than what its header
    /// promised is refused for its length.
    pub(super) fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), FormatError> {
        let mut at = 0;
        while at < buf.len() {
            let n = match self.inner.read(&mut buf[at..]) {
                Ok(0) => return Err(self.short(self.read + at as u64)),
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.decode_err(e)),
            };
            at += n;
        }
        self.read += buf.len() as u64;
        Ok(())
    }

    /// Decodes the rest, keeping nothing, and checks that the payload is
    /// exactly `raw_size` bytes.
    pub(super) fn finish(&mut self) -> Result<(), FormatError> {
        let mut block = vec![0u8; STREAM_BLOCK];
        loop {
            match self.inner.read(&mut block) {
                Ok(0) => break,
                Ok(n) => self.read += n as u64,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.decode_err(e)),
            }
        }
        if self.read != self.raw_size {
            return Err(self.short(self.read));
        }
        Ok(())
    }

    /// The whole payload in memory; the buffer grows only as decoded
    /// bytes arrive.
    pub(super) fn read_all(mut self) -> Result<Vec<u8>, FormatError> {
        let mut out = Vec::with_capacity(self.hint);
        self.inner
            .read_to_end(&mut out)
            .map_err(|e| self.decode_err(e))?;
        if out.len() as u64 != self.raw_size {
            return Err(self.short(out.len() as u64));
        }
        Ok(out)
    }

    /// Checks the whole payload as a stream: its header (the first
    /// `header` bytes, or all of a shorter payload) by `layout`, which
    /// also says what follows, then each section block by block, handing
    /// tile addresses to `address`; nothing is kept.
    pub(super) fn sections(
        &mut self,
        header: usize,
        layout: fn(ChunkRef, &[u8], u64) -> Result<Layout, FormatError>,
        address: &mut dyn FnMut(u64, TileAddress),
    ) -> Result<(), FormatError> {
        let n = (header as u64).min(self.raw_size) as usize;
        let mut h = vec![0u8; n];
        self.read_exact(&mut h)?;
        let l = layout(self.chunk, &h, self.raw_size)?;
        let mut at = l.header as u64;
        let mut block = vec![0u8; STREAM_BLOCK];
        for (section, bytes) in l.sections {
            let el = section.element();
            let per = (STREAM_BLOCK / el * el) as u64;
            let mut done = 0u64;
            while done < bytes {
                let take = (bytes - done).min(per) as usize;
                self.read_exact(&mut block[..take])?;
                let last = done + take as u64 == bytes;
                section.check(
                    self.chunk,
                    at + done,
                    done / el as u64,
                    &block[..take],
                    last,
                    address,
                )?;
                done += take as u64;
            }
            at += bytes;
        }
        self.finish()
    }

    /// The first 16 bytes, as a tile page header checked against the
    /// payload's declared length.
    pub(super) fn tile_header(&mut self) -> Result<TilePageHeader, FormatError> {
        let n = (TILE_HEADER_SIZE as u64).min(self.raw_size) as usize;
        let mut h = [0u8; TILE_HEADER_SIZE];
        self.read_exact(&mut h[..n])?;
        TilePageHeader::decode(self.chunk, &h[..n], self.raw_size)
    }

    /// The first 16 bytes, as a compact tile page header checked against
    /// the payload's declared length.
    pub(super) fn compact_tile_header(&mut self) -> Result<CompactPageHeader, FormatError> {
        let n = (TILC_HEADER_SIZE as u64).min(self.raw_size) as usize;
        let mut h = [0u8; TILC_HEADER_SIZE];
        self.read_exact(&mut h[..n])?;
        CompactPageHeader::decode(self.chunk, &h[..n], self.raw_size)
    }
}

/// The zstd decoder over one chunk's stored bytes, after the checks that
/// need only the frame header: one frame and nothing after it, its content
/// size (if declared) equal to `raw_size`, its window within the limit.
pub(super) fn zstd_frame<'a>(
    c: ChunkRef,
    stored: &'a [u8],
    raw_size: u64,
    limits: &ReadLimits,
) -> Result<zstd::stream::read::Decoder<'a, &'a [u8]>, FormatError> {
    let err = |message: String| FormatError::Decompress { chunk: c, message };
    let frame = zstd::zstd_safe::find_frame_compressed_size(stored).map_err(|code| {
        err(format!(
            "not a zstd frame ({})",
            zstd::zstd_safe::get_error_name(code)
        ))
    })?;
    if frame != stored.len() {
        return Err(err(format!(
            "stored bytes hold a {frame}-byte frame and {} bytes more; one frame is allowed",
            stored.len() - frame.min(stored.len())
        )));
    }
    if let Ok(Some(declared)) = zstd::zstd_safe::get_frame_content_size(stored) {
        if declared != raw_size {
            return Err(err(format!(
                "frame header declares {declared} bytes, the table of contents {raw_size}"
            )));
        }
    }
    if let Some(window) = frame_window(stored) {
        if window > limits.max_window {
            return Err(FormatError::TooLarge {
                what: format!("{c}: zstd frame's Window_Size"),
                claimed: window,
                limit: limits.max_window,
            });
        }
    }
    debug_assert!(raw_size <= limits.max_chunk_raw);
    let mut dec = zstd::stream::read::Decoder::with_buffer(stored)
        .map_err(|e| err(e.to_string()))?
        .single_frame();
    dec.window_log_max(ZSTD_WINDOW_LOG_MAX)
        .map_err(|e| err(e.to_string()))?;
    Ok(dec)
}

/// The `Window_Size` a zstd frame header asks for (RFC 8878 section
/// 3.1.1.1.2), or `None` for a single-segment frame, whose window is its
/// content size (checked against `raw_size` already). `stored` is a whole
/// frame (checked by the caller), so its header bytes are present.
pub(super) fn frame_window(stored: &[u8]) -> Option<u64> {
    let descriptor = *stored.get(4)?;
    if descriptor & 0x20 != 0 {
        return None;
    }
    let w = *stored.get(5)?;
    let log = 10 + u32::from(w >> 3);
    let base = 1u64 << log;
    Some(base + (base / 8) * u64::from(w & 7))
}
