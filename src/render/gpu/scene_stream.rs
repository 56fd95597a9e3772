//! A scene's tiled objects streamed: which of a scene's objects come from
//! assets with tile pages, where each one's mesh frame lies in the world,
//! and one [`Streamer`] over all of them (one pool, one budget).
//!
//! Input: a loaded [`SceneData`] (its objects' assets and first triangles,
//! its scene file for the transforms) and a budget. Output: a
//! [`SceneStreamer`] that a viewer updates each frame, or, through
//! [`scene_tiles`], the streamer waited on until full detail for one
//! camera (the headless render). Memory: each tiled asset's mesh while the
//! streamer is made (the pool keeps 4 bytes a triangle of it), then the
//! streamer's. Threads: the caller's, and the streamer's decoders.

use std::sync::Arc;

use glam::{DMat4, DVec3, Mat4};
use serde::Serialize;

use crate::error::Error;
use crate::light::scene::{Scene, Transform};
use crate::render::camera::Camera;

use super::pages::TileUpload;
use super::scene::SceneData;
use super::stream::{FrameView, StreamCounters, StreamParams, StreamSource, Streamer};
use super::tiles::TileError;
use super::Gpu;

/// A scene's tiled objects streamed for one headless frame.
#[derive(Debug)]
pub struct SceneTiles {
    pub streamer: Streamer,
    /// The first tiled object (index into [`SceneData::objects`]).
    pub object: usize,
    /// Every tiled object.
    pub objects: Vec<usize>,
    /// Frames the streamer took to reach full detail for the camera.
    pub frames: u64,
    /// Opening the asset, reading its page headers and streaming.
    pub stream_s: f64,
}

/// What [`scene_tiles`] did, for reports.
#[derive(Debug, Clone, Serialize)]
pub struct TileStreamReport {
    pub object: usize,
    pub objects: Vec<usize>,
    pub frames: u64,
    pub stream_s: f64,
    pub counters: StreamCounters,
}

impl TileStreamReport {
    pub fn of(t: &SceneTiles) -> Self {
        TileStreamReport {
            object: t.object,
            objects: t.objects.clone(),
            frames: t.frames,
            stream_s: t.stream_s,
            counters: t.streamer.counters(),
        }
    }
}

/// Streams the tiles of every object of `data` that comes from an asset
/// with tile pages ([`scene_streamer`]), for `camera`, until full detail (a headless
/// render draws one frame, so it waits for its pages; a viewer opens the
/// streamer with [`scene_streamer`] and calls [`Streamer::update`] each
/// frame without waiting instead). `None` when no object has tiles.
/// Errors name the asset.
pub fn scene_tiles(
    gpu: &Gpu,
    data: &SceneData,
    camera: &Camera,
    budget: u64,
) -> Result<Option<SceneTiles>, Error> {
    let t = std::time::Instant::now();
    let Some(SceneStreamer {
        mut streamer,
        object,
        objects,
        model,
        path,
    }) = scene_streamer(gpu, data, budget)?
    else {
        return Ok(None);
    };
    let fail = |e: TileError| Error::Invalid(format!("{}: {e}", path.display()));
    let view = FrameView::new(camera, model);
    // Every update uploads at least one page: the pages this camera can
    // need bound the frames.
    let most = 2 * streamer.pool().shapes().len() as u64 + 2;
    let mut frames = 0;
    while frames < most {
        frames += 1;
        let c = streamer.update(gpu, &view, true).map_err(fail)?;
        if c.full_detail && c.pages_in_flight == 0 {
            break;
        }
    }
    Ok(Some(SceneTiles {
        streamer,
        object,
        objects,
        frames,
        stream_s: t.elapsed().as_secs_f64(),
    }))
}

/// A streamer over a scene's tiled objects' pages (one pool, one budget),
/// with what a caller needs to give it each frame's view.
#[derive(Debug)]
pub struct SceneStreamer {
    pub streamer: Streamer,
    /// The first tiled object (index into [`SceneData::objects`]).
    pub object: usize,
    /// Every tiled object, the pool's objects in order.
    pub objects: Vec<usize>,
    /// What [`FrameView::new`] takes with the camera: the page bounds are
    /// in the world already, so the identity.
    pub model: Mat4,
    /// The first tiled object's asset, for messages.
    pub path: std::path::PathBuf,
}

/// Opens a streamer over the tile pages of every object of `data` that
/// comes from an asset with tile pages (the first
/// [`super::tiles::MAX_OBJECTS`]; any further one shades with vertex
/// normals), with nothing resident yet. `None` when no object has tiles.
/// Errors name the asset.
pub fn scene_streamer(
    gpu: &Gpu,
    data: &SceneData,
    budget: u64,
) -> Result<Option<SceneStreamer>, Error> {
    // The objects' transforms (a scene file's; an asset alone has none).
    let scene = match data.path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("toml") => Some(Scene::load(&data.path)?),
        _ => None,
    };
    let mut tiled = Vec::new();
    for (i, o) in data.objects.iter().enumerate() {
        if tiled.len() == super::tiles::MAX_OBJECTS {
            break;
        }
        let Some(path) = &o.asset else { continue };
        let asset = crate::format::open_file(path)?;
        if asset.tile_pages().is_empty() {
            continue;
        }
        let format = |source| Error::Format {
            path: path.clone(),
            source,
        };
        let mesh = asset.mesh().map_err(format)?;
        let meta = asset.metadata().map_err(format)?;
        let transform = scene
            .as_ref()
            .and_then(|s| s.objects.get(i))
            .map(|s| s.transform)
            .unwrap_or_else(Transform::default);
        // Mesh frame -> world frame: the asset's origin, the object's
        // transform, the world's origin, in f64 then rounded once.
        let r = transform.rotation();
        let model =
            DMat4::from_translation(DVec3::from(transform.translate) - DVec3::from(data.origin))
                * DMat4::from_mat3(r * transform.scale)
                * DMat4::from_translation(DVec3::from(meta.origin));
        tiled.push((i, path.clone(), Arc::new(asset), mesh, model.as_mat4(), r));
    }
    let Some((first, first_path, ..)) = tiled.first() else {
        return Ok(None);
    };
    let (first, path) = (*first, first_path.clone());
    let paths: Vec<String> = tiled.iter().map(|t| t.1.display().to_string()).collect();
    let fail = |e: TileError| Error::Invalid(format!("{}: {e}", paths.join(", ")));
    let sources = tiled
        .iter()
        .map(|(i, _, asset, mesh, model, _)| StreamSource {
            asset: Arc::clone(asset),
            mesh,
            first_triangle: data.objects[*i].uniform.first_triangle,
            model: *model,
        })
        .collect();
    let params = StreamParams {
        upload: TileUpload::from_env(),
        ..StreamParams::default()
    };
    let streamer = Streamer::for_sources(gpu, sources, budget, params).map_err(fail)?;
    for (k, t) in tiled.iter().enumerate() {
        streamer
            .pool()
            .set_object_rotation(&gpu.queue, k, t.5.as_mat3());
    }
    Ok(Some(SceneStreamer {
        streamer,
        object: first,
        objects: tiled.iter().map(|t| t.0).collect(),
        model: Mat4::IDENTITY,
        path,
    }))
}
