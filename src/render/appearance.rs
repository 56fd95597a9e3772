//! The appearance check of an asset: its low-resolution mesh with its
//! normal maps, and the full-resolution scans it was built from, rendered
//! under the same camera and direct lighting, and compared in CIE Lab.
//!
//! Input: an `.ivga` asset (metadata, mesh, tile pages) and the scans, as
//! [`ScanSource`]s streamed twice each. Output: an [`Appearance`]: both
//! shaded images, the [`Diff`] and the statistics. Memory: the mesh and
//! every tile page of the asset (the renderer samples any tile), the
//! fragment and image buffers (`20 + 16 + 16 + 16 + 8` bytes per pixel)
//! and the splatter's `36` bytes per pixel, plus the pipeline's window
//! (see [`crate::pipeline`]); nothing grows with the number of scan points.
//! Threads: the pipeline's, and the rayon pool for shading.

use std::path::Path;

use serde::Serialize;

use super::camera::Camera;
use super::compare::{compare, Diff};
use super::raster::rasterize;
use super::shade::{CameraRig, Lighting, RgbImage};
use super::splat::{splat_scans, SplatOptions, SplatStats};
use crate::error::{Error, Result};
use crate::format::tiles::sample::TileSampler;
use crate::format::{self, Mesh, Metadata, TileAddress, TilePage};
use crate::pipeline::{Config, Progress};
use crate::scan::{Origin, ScanSource};

/// How to render the two images.
#[derive(Debug, Clone)]
pub struct AppearanceOptions {
    pub width: u32,
    pub height: u32,
    /// Direction from the camera towards the object.
    pub view_dir: [f32; 3],
    /// Image up; `None` picks `+z` (or `+y` looking along z).
    pub up: Option<[f32; 3]>,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Which light set ([`LightSet`]).
    pub lights: LightSet,
    /// Shade the mesh with its tiles (`false`: vertex normals only).
    pub tiles: bool,
    /// Footprint radius of a point in pixels ([`SplatOptions::radius_px`]).
    pub radius_px: u32,
    /// Occlusion radius of the splatter's depth pass in pixels; `None`: 1
    /// ([`SplatOptions::for_camera`]).
    pub visibility_radius_px: Option<u32>,
    /// Relative depth tolerance of the splatter; `None`: 4 pixel
    /// footprints ([`SplatOptions::for_camera`]).
    pub depth_tolerance: Option<f32>,
    pub pipeline: Config,
}

impl Default for AppearanceOptions {
    fn default() -> Self {
        AppearanceOptions {
            width: 512,
            height: 512,
            view_dir: [0.0, 1.0, 0.0],
            up: None,
            fov_y: 30f32.to_radians(),
            lights: LightSet::Studio,
            tiles: true,
            radius_px: 0,
            visibility_radius_px: None,
            depth_tolerance: None,
            pipeline: Config::default(),
        }
    }
}

/// The light sets that follow the camera ([`CameraRig`]s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LightSet {
    /// [`CameraRig::studio`]: key, fill and rim.
    #[default]
    Studio,
    /// [`CameraRig::raking`]: one light 75 degrees off the view.
    Raking,
}

/// What the mesh side of a rendering used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MeshStats {
    pub triangles: u64,
    /// Triangles with a tile address.
    pub triangles_with_tiles: u64,
    pub tile_pages: u64,
    /// Whether tiles were used (`false` with `--no-tiles`).
    pub tiles_used: bool,
    pub covered_pixels: u64,
}

/// The two renderings and their comparison.
#[derive(Debug, Clone)]
pub struct Appearance {
    pub camera: Camera,
    pub lighting: Lighting,
    pub splat_options: SplatOptions,
    pub mesh_image: RgbImage,
    pub scan_image: RgbImage,
    pub diff: Diff,
    pub mesh: MeshStats,
    pub splat: SplatStats,
}

/// Renders `asset_path`'s mesh and the points of `scans` and compares them.
pub fn appearance(
    asset_path: &Path,
    scans: &[&dyn ScanSource],
    opts: &AppearanceOptions,
    progress: &dyn Progress,
) -> Result<Appearance> {
    let format_error = |source| Error::Format {
        path: asset_path.to_path_buf(),
        source,
    };
    let asset = format::open_file(asset_path)?;
    let meta = asset.metadata().map_err(format_error)?;
    if !asset.has_mesh() {
        return Err(Error::Invalid(format!(
            "{}: the asset holds no mesh chunk (expected the output of `ivga simplify`)",
            asset_path.display()
        )));
    }
    let mesh = asset.mesh().map_err(format_error)?;
    let pages = if opts.tiles {
        asset
            .tile_pages()
            .into_iter()
            .map(|id| asset.tile_page(id))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(format_error)?
    } else {
        Vec::new()
    };
    let page_count = asset.tile_pages().len() as u64;
    appearance_of(&meta, &mesh, &pages, page_count, scans, opts, progress)
}

/// [`appearance`] for a mesh and tile pages already in memory (a bake's
/// output before it is written, say): `meta` gives the origin and the
/// bounds the camera frames; `page_count` is only reported. With
/// `opts.tiles` false the pages are ignored.
pub fn appearance_of(
    meta: &Metadata,
    mesh: &Mesh,
    pages: &[TilePage],
    page_count: u64,
    scans: &[&dyn ScanSource],
    opts: &AppearanceOptions,
    progress: &dyn Progress,
) -> Result<Appearance> {
    let origin = Origin(meta.origin);
    let local = |p: [f64; 3]| origin.to_local(p);
    let (min, max) = (local(meta.bounds.min), local(meta.bounds.max));
    let up = opts.up.unwrap_or(super::camera::default_up(opts.view_dir));
    let camera = Camera::fit_up(
        min,
        max,
        opts.view_dir,
        up,
        opts.fov_y,
        opts.width,
        opts.height,
    )?;
    let rig = match opts.lights {
        LightSet::Studio => CameraRig::studio(),
        LightSet::Raking => CameraRig::raking(),
    };
    let lighting = rig.to_world(&camera);

    let fragments = rasterize(mesh, &camera)?;
    let no_pages: &[TilePage] = &[];
    let sampler = TileSampler::new(mesh, if opts.tiles { pages } else { no_pages });
    let normals = if opts.tiles {
        fragments.normals(|t, u, v| sampler.normal(t, u, v).unwrap_or_default())
    } else {
        fragments.normals(|t, u, v| sampler.vertex_normal(t, u, v).unwrap_or_default())
    };
    let mesh_image = lighting.shade(&normals);
    let mesh_stats = MeshStats {
        triangles: mesh.triangles.len() as u64,
        triangles_with_tiles: mesh
            .tiles
            .iter()
            .filter(|&&a| a != TileAddress::NONE)
            .count() as u64,
        tile_pages: page_count,
        tiles_used: opts.tiles,
        covered_pixels: fragments.covered() as u64,
    };

    let defaults = SplatOptions::for_camera(&camera);
    let splat_options = SplatOptions {
        radius_px: opts.radius_px,
        visibility_radius_px: opts
            .visibility_radius_px
            .unwrap_or(defaults.visibility_radius_px),
        depth_tolerance: opts.depth_tolerance.unwrap_or(defaults.depth_tolerance),
    };
    let (scan_normals, splat) = splat_scans(
        scans,
        &camera,
        origin,
        splat_options,
        &opts.pipeline,
        progress,
    )?;
    if splat.points == 0 {
        // An empty scan image would compare as "no pixel differs".
        return Err(Error::Invalid(format!(
            "the scans hold no point with a normal ({} points without one); the appearance \
             check shades normals, so the scans need them (measured, or estimated as for \
             range scans)",
            splat.without_normals
        )));
    }
    let scan_image = lighting.shade(&scan_normals);
    let diff = compare(&mesh_image, &scan_image)?;
    Ok(Appearance {
        camera,
        lighting,
        splat_options,
        mesh_image,
        scan_image,
        diff,
        mesh: mesh_stats,
        splat,
    })
}
