//! The appearance check of an asset: its low-resolution mesh with its
//! normal maps, and the full-resolution scans it was built from, rendered
//! under the same camera and direct lighting, and compared in CIE Lab;
//! for one view ([`appearance`]) or for the planned set of views, the
//! full view and close-ups at one texel per pixel, each under several
//! light sets ([`appearance_views`], planner in [`super::views`]).
//!
//! Input: an `.ivga` asset (metadata, mesh, tile pages) and the scans, as
//! [`ScanSource`]s streamed twice each (three times for the planned set:
//! the planner's density pass first). Output: an [`Appearance`]: both
//! shaded images, the [`Diff`] and the statistics; or one
//! [`ViewAppearance`] per view and light set, handed to the caller's sink
//! one at a time. Memory: the mesh and every tile page of the asset (the
//! renderer samples any tile), the fragment and image buffers (`20 + 16 +
//! 16 + 16 + 8` bytes per pixel) and the splatter's `36` bytes per pixel,
//! plus the pipeline's window; for `V` planned views the splatter holds `36
//! V` bytes per pixel, its normal images `16 V`, and the planner its grid
//! (at most 11 MiB); nothing grows with the number of scan points.
//! Threads: the pipeline's, the rayon pool for shading, and for several
//! views the rayon pool splats every batch into every view's image.

use std::path::Path;

use serde::Serialize;

use super::camera::Camera;
use super::compare::{compare, Diff};
use super::raster::{rasterize, Fragments};
use super::shade::{CameraRig, Lighting, NormalImage, RgbImage};
use super::splat::{splat_scans, splat_scans_many, SplatOptions, SplatStats};
use super::views::{
    self, density, meta_texel_size, plan_views, tile_texel_size, PlanOptions, PlanReport, Region,
    TexelSource, ViewKind, ViewSet,
};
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
    /// [`CameraRig::grazing`]: one light 80 degrees off the view.
    Grazing,
}

impl LightSet {
    pub fn rig(self) -> CameraRig {
        match self {
            LightSet::Studio => CameraRig::studio(),
            LightSet::Raking => CameraRig::raking(),
            LightSet::Grazing => CameraRig::grazing(),
        }
    }

    /// The name in the CLI, the JSON and the views' folder names.
    pub fn name(self) -> &'static str {
        match self {
            LightSet::Studio => "studio",
            LightSet::Raking => "raking",
            LightSet::Grazing => "grazing",
        }
    }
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
    let (meta, mesh, pages, page_count) = load(asset_path, opts.tiles)?;
    appearance_of(&meta, &mesh, &pages, page_count, scans, opts, progress)
}

/// The asset's metadata, mesh, tile pages (none unless `tiles`) and page
/// count.
fn load(asset_path: &Path, tiles: bool) -> Result<(Metadata, Mesh, Vec<TilePage>, u64)> {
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
    let pages = if tiles {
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
    Ok((meta, mesh, pages, page_count))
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
    let lighting = opts.lights.rig().to_world(&camera);

    let sampler = sampler(mesh, pages, opts.tiles);
    let (fragments, normals) = mesh_normals(mesh, &sampler, &camera, opts.tiles)?;
    let mesh_image = lighting.shade(&normals);
    let mesh_stats = mesh_stats(mesh, page_count, opts.tiles, &fragments);

    let splat_options = splat_options(&camera, opts);
    let (scan_normals, splat) = splat_scans(
        scans,
        &camera,
        origin,
        splat_options,
        &opts.pipeline,
        progress,
    )?;
    need_normals(&splat)?;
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

/// The tile sampler of a rendering: `pages` only when shading with tiles.
fn sampler<'a>(mesh: &'a Mesh, pages: &'a [TilePage], tiles: bool) -> TileSampler<'a> {
    let no_pages: &[TilePage] = &[];
    TileSampler::new(mesh, if tiles { pages } else { no_pages })
}

/// The mesh's fragments and normal image under `camera`: the tiles'
/// normals, or the vertex normals without `tiles`.
fn mesh_normals(
    mesh: &Mesh,
    sampler: &TileSampler,
    camera: &Camera,
    tiles: bool,
) -> Result<(Fragments, NormalImage)> {
    let fragments = rasterize(mesh, camera)?;
    let normals = if tiles {
        fragments.normals(|t, u, v| sampler.normal(t, u, v).unwrap_or_default())
    } else {
        fragments.normals(|t, u, v| sampler.vertex_normal(t, u, v).unwrap_or_default())
    };
    Ok((fragments, normals))
}

fn mesh_stats(mesh: &Mesh, page_count: u64, tiles: bool, fragments: &Fragments) -> MeshStats {
    MeshStats {
        triangles: mesh.triangles.len() as u64,
        triangles_with_tiles: mesh
            .tiles
            .iter()
            .filter(|&&a| a != TileAddress::NONE)
            .count() as u64,
        tile_pages: page_count,
        tiles_used: tiles,
        covered_pixels: fragments.covered() as u64,
    }
}

/// The splatter's options for `camera`: the caller's, defaults where unset.
fn splat_options(camera: &Camera, opts: &AppearanceOptions) -> SplatOptions {
    let defaults = SplatOptions::for_camera(camera);
    SplatOptions {
        radius_px: opts.radius_px,
        visibility_radius_px: opts
            .visibility_radius_px
            .unwrap_or(defaults.visibility_radius_px),
        depth_tolerance: opts.depth_tolerance.unwrap_or(defaults.depth_tolerance),
    }
}

fn need_normals(splat: &SplatStats) -> Result<()> {
    if splat.points == 0 {
        // An empty scan image would compare as "no pixel differs".
        return Err(Error::Invalid(format!(
            "the scans hold no point with a normal ({} points without one); the appearance \
             check shades normals, so the scans need them (measured, or estimated as for \
             range scans)",
            splat.without_normals
        )));
    }
    Ok(())
}

/// How [`appearance_views`] plans and renders its views.
#[derive(Debug, Clone)]
pub struct ViewsOptions {
    /// Image size, field of view, the full view's direction and up, tiles,
    /// the splatter's settings and the pipeline; `render.lights` is not
    /// used (see `light_sets`).
    pub render: AppearanceOptions,
    pub views: ViewSet,
    /// Close-ups to look for ([`views::DEFAULT_CLOSEUPS`]).
    pub closeups: usize,
    /// Every view is rendered under each of these.
    pub light_sets: Vec<LightSet>,
    /// The splatter's footprint and visibility radii in the close-ups
    /// ([`CLOSEUP_RADIUS_PX`], [`CLOSEUP_VISIBILITY_RADIUS_PX`]); the full
    /// view takes `render`'s.
    pub closeup_radius_px: u32,
    pub closeup_visibility_radius_px: u32,
}

/// Footprint radius of a point in a close-up, pixels. At one texel per
/// pixel a pixel gets few points: the bake's default texel is 0.7 of the
/// mean point spacing ([`crate::bake::layout::AUTO_TEXEL_SPACINGS`]), so
/// about 0.5 points per pixel on a surface facing the camera, and with
/// the full view's footprint of one pixel 40% of the close-up's pixels
/// are holes and the rest show one noisy point each. A radius of 2 (13
/// pixels) gathers about 6 points per pixel, as the scanner resolves the
/// surface: no finer than its spacing, 1.4 texels.
pub const CLOSEUP_RADIUS_PX: u32 = 2;

/// Occlusion radius of the splatter's depth pass in a close-up, pixels:
/// larger than the footprint, so that a pixel a front point's footprint
/// reaches has a front depth (a pixel without one takes any point, and a
/// footprint reaching it from the surface behind draws the back's normal:
/// dark speckles, seen on the demo statue at a footprint of 2 and a
/// visibility radius of 1). At 3 (29 pixels, about 14 points) a pixel
/// misses the front with probability `e^-14`.
pub const CLOSEUP_VISIBILITY_RADIUS_PX: u32 = 3;

/// The texel size in pixels a view achieved: the median over the mesh's
/// covered pixels of a texel's size there (1: one texel per pixel), for
/// the asset's nominal texel size (the planner's) and for the texels of
/// the tiles the pixels show (at most the nominal size: the bake picks
/// each tile's `R` so that its texels are no larger).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TexelScale {
    pub nominal: Option<f64>,
    pub tiles: Option<f64>,
}

/// One view under one light set, rendered and compared.
#[derive(Debug, Clone)]
pub struct ViewAppearance {
    /// `VIEW-LIGHTS`, e.g. `closeup-2-grazing`.
    pub name: String,
    /// The planned view's name (`full`, `closeup-N`).
    pub view: String,
    pub kind: ViewKind,
    pub light_set: LightSet,
    pub region: Option<Region>,
    pub camera: Camera,
    pub lighting: Lighting,
    pub splat_options: SplatOptions,
    pub pixels_per_texel: TexelScale,
    pub mesh_image: RgbImage,
    pub scan_image: RgbImage,
    pub diff: Diff,
    pub mesh: MeshStats,
    pub splat: SplatStats,
}

/// What [`appearance_views`] reports beside the views.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewsSummary {
    pub plan: PlanReport,
    /// Entries handed to the sink, in order.
    pub names: Vec<String>,
}

/// Plans the views of `opts` ([`views::plan_views`]: a density pass over
/// the scans when close-ups are wanted), splats every view in one pair of
/// passes, then renders the mesh and compares for each view and each
/// light set, handing each [`ViewAppearance`] to `sink` in turn (full view
/// first, the close-ups densest first; light sets in the given order), so
/// that only one view's images are held at a time.
pub fn appearance_views(
    asset_path: &Path,
    scans: &[&dyn ScanSource],
    opts: &ViewsOptions,
    progress: &dyn Progress,
    sink: &mut dyn FnMut(ViewAppearance) -> Result<()>,
) -> Result<ViewsSummary> {
    let r = &opts.render;
    let (meta, mesh, pages, page_count) = load(asset_path, r.tiles)?;
    let origin = Origin(meta.origin);
    let (min, max) = (
        origin.to_local(meta.bounds.min),
        origin.to_local(meta.bounds.max),
    );
    let sampler = sampler(&mesh, &pages, r.tiles);
    let texel = meta_texel_size(&meta)
        .map(|t| (t, TexelSource::Meta))
        .or_else(|| tile_texel_size(&mesh, &sampler).map(|t| (t, TexelSource::Tiles)));
    let plan_options = PlanOptions {
        width: r.width,
        height: r.height,
        fov_y: r.fov_y,
        view_dir: r.view_dir,
        up: r.up,
        views: opts.views,
        closeups: opts.closeups,
    };
    let grid = match texel {
        Some((t, _)) if opts.views.has_closeups() && opts.closeups > 0 => {
            let (footprint, _) = views::closeup_scale(&plan_options, t);
            Some(density(
                scans,
                min,
                max,
                0.5 * footprint,
                origin,
                &r.pipeline,
                progress,
            )?)
        }
        _ => None,
    };
    let plan = plan_views(min, max, &mesh, texel, grid.as_ref(), &plan_options)?;
    drop(grid);
    let cameras: Vec<(Camera, SplatOptions)> = plan
        .views
        .iter()
        .map(|v| {
            let mut o = splat_options(&v.camera, r);
            if v.kind == ViewKind::Closeup {
                o.radius_px = opts.closeup_radius_px;
                o.visibility_radius_px = opts.closeup_visibility_radius_px;
            }
            (v.camera, o)
        })
        .collect();
    let splats = splat_scans_many(scans, &cameras, origin, &r.pipeline, progress)?;
    if let Some((_, stats)) = splats.first() {
        need_normals(stats)?;
    }
    let mut names = Vec::new();
    for (view, ((camera, splat_options), (scan_normals, splat))) in
        plan.views.iter().zip(cameras.into_iter().zip(splats))
    {
        let (fragments, normals) = mesh_normals(&mesh, &sampler, &camera, r.tiles)?;
        let pixels_per_texel = TexelScale {
            nominal: texel
                .and_then(|(t, _)| views::pixels_per_texel(&fragments, &camera, |_| Some(t))),
            tiles: views::pixels_per_texel(&fragments, &camera, |tri| {
                views::triangle_texel(&mesh, &sampler, tri)
            }),
        };
        let mesh_stats = mesh_stats(&mesh, page_count, r.tiles, &fragments);
        drop(fragments);
        for &light_set in &opts.light_sets {
            let lighting = light_set.rig().to_world(&camera);
            let mesh_image = lighting.shade(&normals);
            let scan_image = lighting.shade(&scan_normals);
            let diff = compare(&mesh_image, &scan_image)?;
            let name = format!("{}-{}", view.name, light_set.name());
            names.push(name.clone());
            sink(ViewAppearance {
                name,
                view: view.name.clone(),
                kind: view.kind,
                light_set,
                region: view.region,
                camera,
                lighting,
                splat_options,
                pixels_per_texel,
                mesh_image,
                scan_image,
                diff,
                mesh: mesh_stats,
                splat,
            })?;
        }
    }
    Ok(ViewsSummary {
        plan: plan.report,
        names,
    })
}
