//! Checkpoints of `ivga build`: what a build killed at any moment (SIGKILL
//! included) leaves for the same command to resume from.
//!
//! Input: the build's inputs (`.conf` members included) and its full
//! parameters (the [`Key`]), and,
//! once the simplification is done, its result (the mesh and metadata, as
//! an asset that `ivga simplify` would write: float mesh, every parameter
//! and report in `META`). Output: the folder `OUT.ivga.partial/` beside the
//! output, holding `simplified.ivga` and `manifest.json` (the key, and the
//! stage file's size and CRC-32C), each published by the one atomic writer
//! ([`super::output::OutputFile`]), the manifest last, so that a kill
//! between the two leaves a manifest that does not match the stage file.
//! On start, a manifest with the same key whose stage file has the size and
//! checksum it records, and that the asset reader opens (its own chunk
//! checksums), is resumed; anything else is reported and ignored, never
//! trusted. The folder is removed once the output is published.
//!
//! Why one checkpoint, after the simplification: a build is three or four
//! streaming passes over the scans (pass 1, pass 2, the bake, `--measure`)
//! plus triangulation; the state between them is small (the mesh) while
//! the bake's state within its pass is the whole tile set (up to
//! `--memory-budget`, 2 GiB by default) with points routed to buckets.
//! Checkpointing that costs as much disk and time as the tiles themselves;
//! the mesh costs about a tenth of the asset. So a kill loses at most the
//! simplification or the bake, not both (docs/ingestion.md, "Resuming").
//!
//! Memory: the stage file is read whole to check its CRC (it is the mesh
//! and metadata, about `60 x triangles` bytes); the key reads the first
//! and the last MiB of every input. Threads: the caller's.

use std::io::{Read, Seek, SeekFrom};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::format::crc32c::crc32c;
use crate::pipeline::inputs;
use crate::pipeline::output::OutputFile;
use crate::pipeline::pass::Inputs;
use crate::scan::ScanInfo;

/// The manifest's `format`, so that a stray `manifest.json` is not read
/// as one of ours.
const FORMAT: &str = "ivga-build-checkpoint";
/// Bumped whenever what a stage file holds, or how it is resumed, changes:
/// a checkpoint of another version is ignored.
const VERSION: u32 = 1;
const MANIFEST: &str = "manifest.json";
const SIMPLIFIED: &str = "simplified.ivga";
/// How much of each end of an input the key hashes: enough to see a
/// header or a tail rewritten with the same size and a restored mtime.
const END_BYTES: u64 = 1 << 20;

/// What a checkpoint is valid for: the inputs as they are now, and the
/// parameters of the build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Key {
    pub inputs: Vec<InputKey>,
    /// Every parameter of the build, as `Debug` prints the options (exact
    /// for floats: Rust prints the shortest string that reads back).
    pub params: String,
}

/// One input file as the key records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputKey {
    pub path: PathBuf,
    pub bytes: u64,
    pub mtime: (i64, i64),
    /// CRC-32C of the first MiB, then of the last MiB.
    pub head_crc32c: u32,
    pub tail_crc32c: u32,
}

impl Key {
    /// The key of `paths` (made absolute) and `params`.
    pub fn new(paths: &[PathBuf], params: String) -> Result<Key> {
        let inputs = paths.iter().map(|p| input_key(p)).collect::<Result<_>>()?;
        Ok(Key { inputs, params })
    }

    /// The key of a build's inputs: every file named, and every member
    /// of a `.conf` set (whose scans are what the set's points come from:
    /// a member rewritten leaves the `.conf` file as it was).
    pub fn of_inputs(inputs: &Inputs, params: String) -> Result<Key> {
        fn push(info: &ScanInfo, out: &mut Vec<PathBuf>) {
            out.push(info.path.clone());
            for m in &info.members {
                push(m, out);
            }
        }
        let mut paths = Vec::new();
        for s in inputs.open()? {
            push(s.info(), &mut paths);
        }
        Key::new(&paths, params)
    }
}

fn input_key(path: &Path) -> Result<InputKey> {
    let io = |e| Error::io(path, e);
    let mut f = inputs::open_regular(path)?;
    let meta = f.metadata().map_err(io)?;
    let bytes = meta.len();
    let mut end = |from: u64| -> Result<u32> {
        f.seek(SeekFrom::Start(from)).map_err(io)?;
        let mut buf = Vec::with_capacity(END_BYTES as usize);
        (&mut f).take(END_BYTES).read_to_end(&mut buf).map_err(io)?;
        Ok(crc32c(&buf))
    };
    let head_crc32c = end(0)?;
    let tail_crc32c = end(bytes.saturating_sub(END_BYTES))?;
    Ok(InputKey {
        path: std::path::absolute(path).map_err(io)?,
        bytes,
        mtime: (meta.mtime(), meta.mtime_nsec()),
        head_crc32c,
        tail_crc32c,
    })
}

#[derive(Debug, Serialize, Deserialize)]
struct Manifest {
    format: String,
    version: u32,
    key: Key,
    simplified: StageFile,
}

/// A stage file as the manifest records it, with what resuming needs
/// beside the asset.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct StageFile {
    name: String,
    bytes: u64,
    crc32c: u32,
    /// The point count the bake's default texel size is derived from.
    bake_points: u64,
}

/// The checkpoint folder of one output.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    dir: PathBuf,
    key: Key,
}

/// What [`Checkpoint::find`] found.
#[derive(Debug)]
pub enum Found {
    /// Nothing to resume from.
    None,
    /// A valid checkpoint: the simplified asset and the bake's point count.
    Simplified { asset: PathBuf, bake_points: u64 },
    /// A checkpoint that cannot be used, and why (for a warning).
    Ignored(String),
}

impl Checkpoint {
    /// The folder of `output`: `OUT.ivga.partial` beside it.
    pub fn dir_of(output: &Path) -> PathBuf {
        let mut name = output.as_os_str().to_owned();
        name.push(".partial");
        PathBuf::from(name)
    }

    pub fn new(output: &Path, key: Key) -> Checkpoint {
        Checkpoint {
            dir: Checkpoint::dir_of(output),
            key,
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path the simplified asset is written to (by the caller, with
    /// the atomic writer), before [`Checkpoint::record_simplified`].
    pub fn simplified_path(&self) -> PathBuf {
        self.dir.join(SIMPLIFIED)
    }

    /// Creates the folder (if need be) for the stage files.
    pub fn prepare(&self) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))
    }

    /// Records the simplified asset just written, under this key.
    pub fn record_simplified(&self, bake_points: u64) -> Result<()> {
        let path = self.simplified_path();
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let manifest = Manifest {
            format: FORMAT.into(),
            version: VERSION,
            key: self.key.clone(),
            simplified: StageFile {
                name: SIMPLIFIED.into(),
                bytes: bytes.len() as u64,
                crc32c: crc32c(&bytes),
                bake_points,
            },
        };
        let json = serde_json::to_vec_pretty(&manifest)
            .map_err(|e| Error::Invalid(format!("the checkpoint manifest: {e}")))?;
        let mut out = OutputFile::create(&self.dir.join(MANIFEST), true, 1 << 16)?;
        out.write_all(&json)?;
        out.commit()
    }

    /// Looks for a checkpoint to resume; never trusts one it cannot check.
    pub fn find(&self) -> Found {
        let manifest_path = self.dir.join(MANIFEST);
        let text = match std::fs::read(&manifest_path) {
            Ok(t) => t,
            // No folder, or killed before the first manifest: nothing
            // completed.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Found::None,
            Err(e) => return ignored(&manifest_path, &format!("cannot be read ({e})")),
        };
        let m: Manifest = match serde_json::from_slice(&text) {
            Ok(m) => m,
            Err(e) => return ignored(&manifest_path, &format!("does not parse ({e})")),
        };
        if m.format != FORMAT || m.version != VERSION {
            return ignored(
                &manifest_path,
                &format!(
                    "is {} version {}, not {FORMAT} version {VERSION}",
                    m.format, m.version
                ),
            );
        }
        if let Some(why) = key_difference(&m.key, &self.key) {
            return ignored(&manifest_path, &format!("is for another build: {why}"));
        }
        let stage = self.dir.join(&m.simplified.name);
        if m.simplified.name != SIMPLIFIED {
            return ignored(&manifest_path, "names an unexpected stage file");
        }
        let bytes = match std::fs::read(&stage) {
            Ok(b) => b,
            Err(e) => return ignored(&stage, &format!("cannot be read ({e})")),
        };
        if bytes.len() as u64 != m.simplified.bytes || crc32c(&bytes) != m.simplified.crc32c {
            return ignored(
                &stage,
                &format!(
                    "is {} bytes with CRC-32C {:08x}; the manifest expects {} bytes with {:08x}",
                    bytes.len(),
                    crc32c(&bytes),
                    m.simplified.bytes,
                    m.simplified.crc32c
                ),
            );
        }
        Found::Simplified {
            asset: stage,
            bake_points: m.simplified.bake_points,
        }
    }

    /// Removes the folder (after success, or to start over). A folder that
    /// is not there is not an error.
    pub fn remove(&self) -> Result<()> {
        match std::fs::remove_dir_all(&self.dir) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(Error::io(&self.dir, e)),
        }
    }
}

fn ignored(path: &Path, why: &str) -> Found {
    Found::Ignored(format!(
        "checkpoint {} {why}; ignoring it and starting over",
        path.display()
    ))
}

/// How two keys differ, in words (the first difference).
fn key_difference(old: &Key, now: &Key) -> Option<String> {
    if old.params != now.params {
        return Some("its parameters differ".into());
    }
    if old.inputs.len() != now.inputs.len() {
        return Some(format!(
            "it had {} inputs, this build has {}",
            old.inputs.len(),
            now.inputs.len()
        ));
    }
    for (a, b) in old.inputs.iter().zip(&now.inputs) {
        if a.path != b.path {
            return Some(format!(
                "it read {}, this build reads {}",
                a.path.display(),
                b.path.display()
            ));
        }
        if a != b {
            return Some(format!(
                "{} changed since (size, modification time or contents)",
                b.path.display()
            ));
        }
    }
    None
}
