//! The assets of a scene's raw-scan objects, built once and reused: what
//! lets `ivga light SCENE.toml -o LIT` take a scene whose objects are
//! `scan = ...` and light them with their normal maps.
//!
//! Input: a checked [`Scene`] and a cache folder. Output: for each object
//! whose source is [`Source::Scan`], an asset in the cache built by
//! [`pipeline::asset::build`] (simplification at the object's `cell` or
//! `triangles`, tiles, codecs and mesh encoding from the preset given,
//! zstd level 3)
//! and the scene with that object's source replaced by the asset; plus
//! what was done for each ([`ScanAsset`]). An entry's name is the object's
//! file name and a 64-bit xxh3 of its key: the scans' (and `.conf`
//! members') absolute paths,
//! sizes, modification times and CRC-32C of their first and last MiB, and
//! every build parameter (the [`checkpoint::Key`] of the build). So an
//! entry whose name exists and whose file opens as an asset is up to date
//! and reused; a scan touched or rewritten, or another resolution, gives
//! another name and a build, after which the object's other entries
//! (stale) are removed. Builds write atomically and resume from their own
//! checkpoint, so an interrupted `ivga light` loses at most one stage.
//! Memory and threads: those of one build at a time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::format;
use crate::light::scene::{Scene, Source};
use crate::pipeline::asset::{self, BakeOptions, BuildOptions, Output};
use crate::pipeline::checkpoint::Key;
use crate::pipeline::pass::Inputs;
use crate::pipeline::preset::{self, Preset};
use crate::pipeline::Progress;
use crate::scan::OpenOptions;
use crate::simplify::build::Resolution;

/// The cache a lit folder's scan assets go to when none is given:
/// `LIT.assets` beside the lit folder `LIT` (outside it, so that
/// replacing the lit folder with `--force` keeps them).
pub fn default_cache(lit: &Path) -> PathBuf {
    let mut name = lit.as_os_str().to_owned();
    name.push(".assets");
    PathBuf::from(name)
}

/// Where [`crate::light::lit::light_scene_with`] builds and reuses the
/// assets of `scan = ...` objects, and who hears of the builds.
pub struct ScanAssets<'a> {
    pub cache: &'a Path,
    pub progress: &'a dyn BuildProgress,
    /// The tiles, codecs and mesh encoding the assets are built with (the
    /// object's `cell` or `triangles` gives the mesh's resolution), as
    /// `ivga build --preset P --cell C` builds them.
    pub preset: Preset,
}

/// What was done for one scan object.
#[derive(Debug, Clone, Serialize)]
pub struct ScanAsset {
    pub object: String,
    pub asset: PathBuf,
    /// `false`: the cached asset was up to date and reused.
    pub built: bool,
    /// The build's wall time (0 when reused).
    pub build_s: f64,
    /// The build resumed from the checkpoint of an interrupted one.
    pub resumed: bool,
    /// Stale entries of the object removed after the build.
    pub removed_stale: usize,
}

/// Told when the asset of an object is being built, with the progress of
/// the build's passes to report to.
pub trait BuildProgress {
    fn building(&self, object: &str, inputs: &Inputs) -> Box<dyn Progress + '_>;
}

impl BuildProgress for crate::pipeline::NoProgress {
    fn building(&self, _: &str, _: &Inputs) -> Box<dyn Progress + '_> {
        Box::new(crate::pipeline::NoProgress)
    }
}

/// Builds the missing or stale assets of `scene`'s scan objects into
/// `cache`, and points those objects at them (see the module comment).
pub fn prepare(scene: &mut Scene, a: &ScanAssets) -> Result<Vec<ScanAsset>> {
    let (cache, progress) = (a.cache, a.progress);
    let knobs = a.preset.knobs();
    let mut done = Vec::new();
    let mut taken = Vec::new();
    for object in &mut scene.objects {
        let Source::Scan {
            paths,
            resolution,
            columns,
            ..
        } = &object.source
        else {
            continue;
        };
        let inputs = Inputs {
            paths: paths.clone(),
            options: OpenOptions {
                columns: columns.clone(),
            },
        };
        let stem = stem(&object.name, &mut taken);
        let mut options = BuildOptions {
            inputs,
            simplify: crate::simplify::build::Params::new(*resolution),
            bake: BakeOptions {
                params: crate::bake::build::Params::new(knobs.tiles),
                measure: false,
            },
            output: Output {
                path: PathBuf::new(),
                force: false,
                zstd_level: Some(asset::DEFAULT_ZSTD_LEVEL),
                mesh: knobs.mesh,
                tiles: asset::TileChoice {
                    codec: Some(knobs.tile_codec),
                    mips: None,
                },
            },
            preset: Some(preset::Record::new(
                a.preset,
                vec![resolution_knob(resolution)],
            )),
            resume: true,
        };
        let key = Key::of_inputs(&options.inputs, options.key_params())?;
        let json = serde_json::to_vec(&key)
            .map_err(|e| Error::Invalid(format!("the key of {}: {e}", object.name)))?;
        let hash = xxhash_rust::xxh3::xxh3_64(&json);
        let path = cache.join(format!("{stem}-{hash:016x}.ivga"));
        let mut report = ScanAsset {
            object: object.name.clone(),
            asset: path.clone(),
            built: false,
            build_s: 0.0,
            resumed: false,
            removed_stale: 0,
        };
        if !opens(&path) {
            std::fs::create_dir_all(cache).map_err(|e| Error::io(cache, e))?;
            // An entry that exists but does not open is damaged: replaced.
            options.output.force = path.exists();
            options.output.path = path.clone();
            let t = Instant::now();
            let bars = progress.building(&object.name, &options.inputs);
            let outcome = asset::build(&options, bars.as_ref())?;
            report.built = true;
            report.build_s = t.elapsed().as_secs_f64();
            report.resumed = outcome.resumed.is_some();
            report.removed_stale = remove_stale(cache, &stem, &path);
        }
        object.source = Source::Asset(path);
        done.push(report);
    }
    Ok(done)
}

/// Whether `path` is an asset with a mesh (a damaged or partial file, or
/// none, is rebuilt).
fn opens(path: &Path) -> bool {
    format::open_file(path).is_ok_and(|a| a.has_mesh())
}

/// The cache name of an object: its name with anything but letters,
/// digits, `-` and `_` replaced, unique among the scene's (compared
/// without case, as the lit folder's file names are).
fn stem(name: &str, taken: &mut Vec<String>) -> String {
    let base: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let base = if base.is_empty() {
        "object".into()
    } else {
        base
    };
    let mut candidate = base.clone();
    let mut k = 2;
    while taken.iter().any(|t| t.eq_ignore_ascii_case(&candidate)) {
        candidate = format!("{base}_{k}");
        k += 1;
    }
    taken.push(candidate.clone());
    candidate
}

/// Removes the object's other entries (`STEM-<16 hex>.ivga`) but `keep`;
/// returns how many. Best effort: the cache only costs disk.
fn remove_stale(cache: &Path, stem: &str, keep: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(cache) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(n) = name.to_str() else { continue };
        let is_entry = n
            .strip_prefix(stem)
            .and_then(|r| r.strip_prefix('-'))
            .and_then(|r| r.strip_suffix(".ivga"))
            .is_some_and(|h| h.len() == 16 && h.bytes().all(|b| b.is_ascii_hexdigit()));
        if is_entry && e.path() != keep && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The knob the scene's resolution overrides in the preset's record.
fn resolution_knob(r: &Resolution) -> &'static str {
    match r {
        Resolution::Cell(_) => "cell",
        _ => "triangles",
    }
}
