//! conf reader (placeholder until the reader lands).
use std::path::Path;

use crate::error::{Error, Location, Result};
use crate::scan::{Batch, ChunkSpan, ScanInfo, ScanSource};

pub struct ConfSet {
    info: ScanInfo,
}

impl ConfSet {
    pub fn open(path: &Path, _o: &crate::scan::OpenOptions) -> Result<Self> {
        Err(Error::Unsupported {
            path: path.into(),
            at: Location::File,
            what: "conf reader not built yet".into(),
        })
    }
}

impl ScanSource for ConfSet {
    fn info(&self) -> &ScanInfo {
        &self.info
    }
    fn chunks(&self, _t: usize) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
        Box::new(std::iter::empty())
    }
    fn parse(&self, _s: &ChunkSpan) -> Result<Batch> {
        Err(Error::Invalid("unimplemented".into()))
    }
    fn release(&self, _m: usize, _o: u64) {}
}
