//! A scene on the GPU: every object's triangles, de-indexed, in one vertex
//! buffer in the world frame, with one uniform block per object and one
//! storage array of the lights the forward pass shades directly.
//!
//! Input: a scene file ([`Scene`]: a lit folder's `scene.toml` from `ivga
//! light`, or any scene) or a bare `.ivga` asset. Objects are loaded by
//! [`World::load`] (scene coordinates minus the world's origin, `f32`, the
//! frame the path tracer traces in); their grids by
//! [`crate::light::lit::load_grids`]; an asset's vertex normals from its
//! mesh on the triangles that have a tile (the normal until its page is
//! resident), each triangle's geometric normal elsewhere and on meshes and
//! scans, which store none: the path tracer shades them so. A bare asset,
//! checked against the appearance renderer, keeps its vertex normals on
//! every triangle, as that renderer shades them. Rectangle and disk lights are
//! drawn as emitting geometry too, so that they hide what is behind them
//! as in the path tracer. A bare asset gets [`CameraRig::studio`] (the
//! CPU appearance renderer's default set: directional key, fill and rim
//! lights turned into the world frame for its camera, and an ambient) and
//! the camera [`Camera::fit`] frames its bounds with, looking along `+y`
//! with a 30 degree field of view, as `ivga appearance` does; both its
//! faces are shaded (two-sided).
//!
//! Output: [`SceneData`] on the CPU, then [`GpuScene`] on the device.
//! Memory: while loading, the world (see [`World`]) plus `32 x 3 T` bytes
//! of vertices for `T` triangles; on the device the same vertices, 256
//! bytes an object and 96 a light (their shadow maps: [`super::shadow`]);
//! the host's copy of the vertices is freed once uploaded. Loading runs on the calling thread
//! (scan objects are simplified on rayon's pool).

use std::path::{Path, PathBuf};

use glam::{Mat3, Mat4, Vec3};

use crate::error::{Error, Result};
use crate::format::TileAddress;
use crate::light::grid::Grid;
use crate::light::lights::Light;
use crate::light::scene::{CameraSpec, GridKind, GridSpec, ObjectSpec, Scene, Source, Transform};
use crate::light::World;
use crate::render::camera::default_up;
use crate::render::{Camera, CameraRig};

/// No grid (an [`ObjectUniform::grid`]) or no shadow map.
pub const NONE: u32 = u32::MAX;

/// One corner of a de-indexed triangle (a vertex buffer entry; the
/// attributes are `forward.wgsl`'s `VertexIn`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// World frame.
    pub position: [f32; 3],
    /// Unit vertex normal, world frame.
    pub normal: [f32; 3],
    /// Which corner of its triangle this is (0, 1 or 2).
    pub corner: u32,
    /// The triangle's global id: its object's `first_triangle` plus its
    /// index in the object.
    pub triangle: u32,
}

impl Vertex {
    /// The vertex buffer layout `forward.wgsl` reads.
    pub const ATTRIBUTES: [wgpu::VertexAttribute; 4] =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32, 3 => Uint32];

    pub fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Self::ATTRIBUTES,
        }
    }
}

/// Per object uniform block. Kept in sync with `common.wgsl`'s `Object`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ObjectUniform {
    /// Object to world, column-major.
    pub model: [[f32; 4]; 4],
    pub albedo: [f32; 3],
    /// Index into [`SceneData::grids`] (the grid atlas), [`NONE`] without.
    pub grid: u32,
    pub emission: [f32; 3],
    pub first_triangle: u32,
    pub two_sided: u32,
    pub _pad: [u32; 3],
}

/// One light shaded directly. Kept in sync with `common.wgsl`'s `Light`
/// (which says what each field holds for each kind).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightUniform {
    pub kind: u32,
    /// First shadow-map layer, [`NONE`] for none.
    pub shadow: u32,
    /// A directional light's shadow map: its side in world units.
    pub shadow_extent: f32,
    /// A rectangle's or disk's split for its shadows: sub-patches a side
    /// ([`super::shadow::plan`]), 0 for other lights.
    pub shadow_samples: u32,
    pub position: [f32; 3],
    pub cos_inner: f32,
    pub direction: [f32; 3],
    pub cos_outer: f32,
    pub color: [f32; 3],
    pub radius: f32,
    pub e1: [f32; 3],
    pub _pad1: f32,
    pub e2: [f32; 3],
    pub _pad2: f32,
}

/// `common.wgsl`'s light kinds.
pub mod kind {
    pub const POINT: u32 = 0;
    pub const SPOT: u32 = 1;
    pub const DIRECTIONAL: u32 = 2;
    pub const RECT: u32 = 3;
    pub const DISK: u32 = 4;
}

/// What the renderer keeps of an object besides its uniform block.
#[derive(Debug, Clone)]
pub struct ObjectInfo {
    /// The scene's name, or `light N` for a light's shape.
    pub name: String,
    /// The asset it comes from (for the tile pages), if any.
    pub asset: Option<PathBuf>,
    pub uniform: ObjectUniform,
    /// Whether it is drawn into the shadow maps (light shapes are not).
    pub casts_shadow: bool,
    /// Its triangles, `first_triangle ..` in the global numbering; its
    /// vertices are `3 x` those in the vertex buffer.
    pub triangles: u32,
}

/// A scene loaded on the CPU, ready to upload.
#[derive(Debug, Clone)]
pub struct SceneData {
    /// Scene coordinates of the world frame's origin.
    pub origin: [f64; 3],
    /// The de-indexed triangles' corners, emptied by [`GpuScene::upload`].
    pub vertices: Vec<Vertex>,
    pub objects: Vec<ObjectInfo>,
    pub lights: Vec<LightUniform>,
    /// The grids of the objects that have one, in the scene frame; an
    /// object's `grid` indexes this list.
    pub grids: Vec<Grid>,
    /// Ambient irradiance (W/m^2) added to the direct light: pi times an
    /// asset rig's ambient radiance, zero for scenes.
    pub ambient: [f32; 3],
    /// Radiance seen where nothing is hit, with emitters drawn: the sum
    /// of the constant skies.
    pub background: [f32; 3],
    /// Lights the forward pass does not shade directly (emitting objects'
    /// triangles, environment maps), by kind, for reports.
    pub unshaded_lights: Vec<&'static str>,
    /// World-frame bounds of everything drawn.
    pub bounds: (Vec3, Vec3),
    /// The scene's cameras (scene coordinates).
    pub cameras: Vec<CameraSpec>,
    /// The scene file or asset it came from.
    pub path: PathBuf,
    /// For a bare asset: the camera framing it, in the world frame.
    pub default_camera: Option<Camera>,
    /// World-to-clip matrix of each shadow-map layer (set on upload by
    /// [`super::shadow::plan`], which gives each light its layers).
    pub shadow_views: Vec<Mat4>,
}

/// The field of view and view direction of a bare asset's camera (those
/// of `ivga appearance`).
pub const ASSET_FOV_DEG: f32 = 30.0;
pub const ASSET_VIEW_DIR: [f32; 3] = [0.0, 1.0, 0.0];

impl SceneData {
    /// Loads a scene file (`.toml`) or a bare asset (anything else, read
    /// as `.ivga`), the asset's camera at `width x height`.
    pub fn load(path: &Path, width: u32, height: u32) -> Result<SceneData> {
        let is_scene = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if is_scene {
            SceneData::from_scene(&Scene::load(path)?)
        } else {
            SceneData::from_asset(path, width, height)
        }
    }

    /// Loads every object, light and grid of `scene`.
    pub fn from_scene(scene: &Scene) -> Result<SceneData> {
        let world = World::load(scene)?;
        let grids = crate::light::lit::load_grids(scene)?;
        SceneData::assemble(scene, &world, grids, Untiled::Geometric)
    }

    /// Loads the asset at `path` alone, lit by the studio rig for the
    /// camera that frames it at `width x height`.
    pub fn from_asset(path: &Path, width: u32, height: u32) -> Result<SceneData> {
        SceneData::from_asset_along(
            path,
            ASSET_VIEW_DIR,
            ASSET_FOV_DEG.to_radians(),
            width,
            height,
        )
    }

    /// [`SceneData::from_asset`] with the camera looking along `view_dir`
    /// with a vertical field of view `fov_y` (radians).
    pub fn from_asset_along(
        path: &Path,
        view_dir: [f32; 3],
        fov_y: f32,
        width: u32,
        height: u32,
    ) -> Result<SceneData> {
        let rig = CameraRig::studio();
        let scene = Scene {
            path: path.to_path_buf(),
            units: String::new(),
            objects: vec![ObjectSpec {
                name: asset_name(path),
                source: Source::Asset(path.to_path_buf()),
                transform: Transform::default(),
                albedo: rig.albedo,
                emission: [0.0; 3],
                // A scan has no inside to hide: both faces are shaded, as
                // the CPU appearance renderer shades every normal it sees.
                two_sided: true,
                grid: GridSpec {
                    kind: GridKind::None,
                    resolution: None,
                    cell: None,
                },
                line: 0,
            }],
            lights: Vec::new(),
            cameras: Vec::new(),
            render: Default::default(),
        };
        let world = World::load(&scene)?;
        let grids = crate::light::lit::load_grids(&scene)?;
        let mut data = SceneData::assemble(&scene, &world, grids, Untiled::Vertex)?;
        // Frame the bounds the asset declares, as `ivga appearance` does.
        let meta = crate::format::open_file(path)?
            .metadata()
            .map_err(|source| Error::Format {
                path: path.to_path_buf(),
                source,
            })?;
        let local = |p: [f64; 3]| world.to_local(p).to_array();
        let camera = Camera::fit(
            local(meta.bounds.min),
            local(meta.bounds.max),
            view_dir,
            fov_y,
            width,
            height,
        )?;
        let lighting = rig.to_world(&camera);
        for l in &lighting.lights {
            data.lights.push(light_uniform(&Light::Directional {
                towards: Vec3::from(l.direction),
                irradiance: Vec3::from(l.irradiance),
            })?);
        }
        data.ambient = lighting.ambient.map(|a| a * std::f32::consts::PI);
        data.default_camera = Some(camera);
        Ok(data)
    }

    fn assemble(
        scene: &Scene,
        world: &World,
        grids: Vec<Option<Grid>>,
        untiled: Untiled,
    ) -> Result<SceneData> {
        let mut vertices = Vec::with_capacity(world.triangle_count() * 3);
        let mut objects = Vec::with_capacity(world.objects.len());
        let mut atlas = Vec::new();
        let mut grids = grids.into_iter();
        for (i, (o, spec)) in world.objects.iter().zip(&scene.objects).enumerate() {
            let asset = match &spec.source {
                Source::Asset(p) => Some(p.clone()),
                _ => None,
            };
            let normals = match &asset {
                Some(p) => Some(asset_normals(p, &spec.transform, o.vertices)?),
                None => None,
            };
            // A triangle without a tile: flat where the reference is the
            // path tracer (`SurfaceHit::shading` is then the geometric
            // normal), its vertex normals where it is the appearance
            // renderer. A triangle with a tile keeps its vertex normals
            // for the frames its page is not resident.
            let tiled = |k: usize| match (&normals, untiled) {
                (Some(n), _) if n.tiles.get(k).is_some_and(|a| *a != TileAddress::NONE) => true,
                (Some(_), Untiled::Vertex) => true,
                _ => false,
            };
            let (positions, triangles) = world.object_mesh(i);
            for (k, t) in triangles.iter().enumerate() {
                let corners = t.map(|v| Vec3::from(positions[v as usize]));
                let flat = (corners[1] - corners[0])
                    .cross(corners[2] - corners[0])
                    .normalize_or_zero();
                let id = o.first_triangle + k as u32;
                let smooth = tiled(k);
                for (c, &v) in t.iter().enumerate() {
                    let normal = match &normals {
                        Some(n) if smooth => n.normals[v as usize],
                        _ => flat,
                    };
                    vertices.push(Vertex {
                        position: corners[c].to_array(),
                        normal: normal.to_array(),
                        corner: c as u32,
                        triangle: id,
                    });
                }
            }
            let grid = match grids.next().flatten() {
                Some(g) => {
                    atlas.push(g);
                    (atlas.len() - 1) as u32
                }
                None => NONE,
            };
            objects.push(ObjectInfo {
                name: o.name.clone(),
                asset,
                uniform: ObjectUniform {
                    model: Mat4::IDENTITY.to_cols_array_2d(),
                    albedo: o.albedo.to_array(),
                    grid,
                    emission: o.emission.to_array(),
                    first_triangle: o.first_triangle,
                    two_sided: u32::from(o.two_sided),
                    _pad: [0; 3],
                },
                casts_shadow: true,
                triangles: o.triangles,
            });
        }
        let (mut lo, mut hi) = world.bounds;
        let mut lights = Vec::new();
        let mut background = Vec3::ZERO;
        let mut unshaded_lights = Vec::new();
        let mut next_triangle = u32::try_from(world.triangle_count())
            .map_err(|_| Error::Invalid("the scene has more than 2^32 triangles".into()))?;
        for (i, l) in world.lights.iter().enumerate() {
            match l {
                Light::Sky { radiance } => background += *radiance,
                Light::Mesh { .. } => unshaded_lights.push("emitting object"),
                Light::Environment(_) => unshaded_lights.push("environment"),
                _ => lights.push(light_uniform(l)?),
            }
            if let Some((tris, radiance)) = light_shape(l) {
                for p in tris.iter().flatten() {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
                let count = tris.len() as u32;
                let normal = match l {
                    Light::Rect { normal, .. } | Light::Disk { normal, .. } => *normal,
                    _ => Vec3::Z,
                };
                for (k, t) in tris.iter().enumerate() {
                    for (c, p) in t.iter().enumerate() {
                        vertices.push(Vertex {
                            position: p.to_array(),
                            normal: normal.to_array(),
                            corner: c as u32,
                            triangle: next_triangle + k as u32,
                        });
                    }
                }
                objects.push(ObjectInfo {
                    name: format!("light {}", i + 1),
                    asset: None,
                    uniform: ObjectUniform {
                        model: Mat4::IDENTITY.to_cols_array_2d(),
                        albedo: [0.0; 3],
                        grid: NONE,
                        emission: radiance.to_array(),
                        first_triangle: next_triangle,
                        two_sided: 0,
                        _pad: [0; 3],
                    },
                    casts_shadow: false,
                    triangles: count,
                });
                next_triangle += count;
            }
        }
        Ok(SceneData {
            origin: world.origin,
            vertices,
            objects,
            lights,
            grids: atlas,
            ambient: [0.0; 3],
            background: background.to_array(),
            unshaded_lights,
            bounds: (lo, hi),
            cameras: scene.cameras.clone(),
            path: scene.path.clone(),
            default_camera: None,
            shadow_views: Vec::new(),
        })
    }

    /// A world-frame point of scene coordinates `p`.
    pub fn to_local(&self, p: [f64; 3]) -> [f32; 3] {
        [0, 1, 2].map(|k| (p[k] - self.origin[k]) as f32)
    }

    /// The camera of the scene named `name`, at its own size or at
    /// `size`, in the world frame, with the path tracer's pixel mapping
    /// (see [`SceneData::camera_from`]).
    pub fn named_camera(&self, name: &str, size: Option<(u32, u32)>) -> Result<Camera> {
        let spec = self
            .cameras
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self.cameras.iter().map(|c| c.name.as_str()).collect();
                Error::Invalid(format!(
                    "{}: no camera named {name:?} (the scene has {})",
                    self.path.display(),
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ))
            })?;
        let (w, h) = size.unwrap_or((spec.width, spec.height));
        self.camera_from(
            spec.position,
            spec.target,
            Some(spec.up.map(|x| x as f32)),
            (spec.fov_deg as f32).to_radians(),
            w,
            h,
        )
    }

    /// A camera at `eye` looking at `target` (scene coordinates), `up`
    /// (or [`default_up`]), vertical field of view `fov_y` (radians).
    /// The path tracer ([`crate::light::integrator::render`]) maps pixel
    /// `(x, y)` to the ray through `forward + sx right + sy up` with `sx =
    /// (2 (x + 1/2) / w - 1) tan(fov / 2) w / h`, `sy = (1 - 2 (y + 1/2) /
    /// h) tan(fov / 2)` at the pixel's centre, `right = forward x up`: the
    /// projection [`Camera::look_at`] builds, so both draw every point on
    /// the same pixel. Near and far planes enclose everything drawn.
    pub fn camera_from(
        &self,
        eye: [f64; 3],
        target: [f64; 3],
        up: Option<[f32; 3]>,
        fov_y: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        let (eye, target) = (self.to_local(eye), self.to_local(target));
        let view = Vec3::from(target) - Vec3::from(eye);
        let up = up.unwrap_or_else(|| default_up(view.to_array()));
        let (lo, hi) = self.bounds;
        let e = Vec3::from(eye);
        let far_point = (0..8)
            .map(|k| {
                let c = Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                );
                (c - e).length()
            })
            .fold(0.0f32, f32::max);
        // A margin beyond the farthest corner, and a near plane at a
        // thousandth of it: Depth32Float then resolves depths to about
        // 1e-4 of the distance across the whole range.
        let far = (far_point * 1.01).max(1e-6);
        Camera::look_at(eye, target, up, fov_y, width, height, far * 1e-3, far)
    }

    /// Bytes of the vertex buffer.
    pub fn mesh_bytes(&self) -> u64 {
        (self.vertices.len() * std::mem::size_of::<Vertex>()) as u64
    }

    /// Triangles drawn, light shapes included (counted from the objects:
    /// the vertices leave the host on upload).
    pub fn triangle_count(&self) -> u64 {
        self.objects.iter().map(|o| u64::from(o.triangles)).sum()
    }
}

/// The asset's file stem, as a lit folder names its objects.
fn asset_name(path: &Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("asset")
        .to_string()
}

/// How [`SceneData::assemble`] shades an asset's triangles that have no
/// tile, after the CPU renderer the image is checked against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Untiled {
    /// The path tracer's way: the triangle's geometric normal.
    Geometric,
    /// The appearance renderer's way: the interpolated vertex normals.
    Vertex,
}

/// An asset's vertex normals in the scene and its triangles' tiles.
struct AssetNormals {
    normals: Vec<Vec3>,
    tiles: Vec<TileAddress>,
}

/// The asset's stored vertex normals, rotated into the scene by the
/// object's transform (rotations and a uniform scale keep normals normal),
/// and its triangles' tile addresses.
fn asset_normals(path: &Path, transform: &Transform, vertices: u32) -> Result<AssetNormals> {
    let fmt = |source| Error::Format {
        path: path.to_path_buf(),
        source,
    };
    let mesh = crate::format::open_file(path)?.mesh().map_err(fmt)?;
    if mesh.normals.len() != vertices as usize {
        return Err(Error::Invalid(format!(
            "{}: the mesh has {} normals for {vertices} vertices",
            path.display(),
            mesh.normals.len()
        )));
    }
    let r = transform.rotation();
    let r = Mat3::from_cols(r.x_axis.as_vec3(), r.y_axis.as_vec3(), r.z_axis.as_vec3());
    Ok(AssetNormals {
        normals: mesh
            .normals
            .iter()
            .map(|n| (r * Vec3::from(*n)).normalize_or_zero())
            .collect(),
        tiles: mesh.tiles,
    })
}

/// The uniform of a light the forward pass shades.
fn light_uniform(l: &Light) -> Result<LightUniform> {
    let mut u = LightUniform {
        kind: 0,
        shadow: NONE,
        shadow_extent: 0.0,
        shadow_samples: 0,
        position: [0.0; 3],
        cos_inner: 0.0,
        direction: [0.0; 3],
        cos_outer: 0.0,
        color: [0.0; 3],
        radius: 0.0,
        e1: [0.0; 3],
        _pad1: 0.0,
        e2: [0.0; 3],
        _pad2: 0.0,
    };
    match l {
        Light::Point {
            position,
            intensity,
        } => {
            u.kind = kind::POINT;
            u.position = position.to_array();
            u.color = intensity.to_array();
        }
        Light::Spot {
            position,
            axis,
            intensity,
            cos_inner,
            cos_outer,
        } => {
            u.kind = kind::SPOT;
            u.position = position.to_array();
            u.direction = axis.to_array();
            u.color = intensity.to_array();
            u.cos_inner = *cos_inner;
            u.cos_outer = *cos_outer;
        }
        Light::Directional {
            towards,
            irradiance,
        } => {
            u.kind = kind::DIRECTIONAL;
            u.direction = towards.to_array();
            u.color = irradiance.to_array();
        }
        Light::Rect {
            corner,
            e1,
            e2,
            normal,
            radiance,
            ..
        } => {
            u.kind = kind::RECT;
            u.position = corner.to_array();
            u.e1 = e1.to_array();
            u.e2 = e2.to_array();
            u.direction = normal.to_array();
            u.color = radiance.to_array();
        }
        Light::Disk {
            centre,
            normal,
            t1,
            t2,
            radius,
            radiance,
            ..
        } => {
            u.kind = kind::DISK;
            u.position = centre.to_array();
            u.direction = normal.to_array();
            // The shader walks the rim from e1 towards e2: counter-
            // clockwise seen from the emitting side, as the rectangle's.
            let (t1, t2) = if t1.cross(*t2).dot(*normal) >= 0.0 {
                (*t1, *t2)
            } else {
                (*t2, *t1)
            };
            u.e1 = t1.to_array();
            u.e2 = t2.to_array();
            u.radius = *radius;
            u.color = radiance.to_array();
        }
        Light::Mesh { .. } | Light::Sky { .. } | Light::Environment(_) => {
            return Err(Error::Invalid(
                "internal: only point, spot, directional, rectangle and disk lights have a GPU uniform"
                    .into(),
            ))
        }
    }
    Ok(u)
}

/// Segments of a disk light's drawn outline (the shading uses its own
/// polygon, see `forward.wgsl`).
const DISK_OUTLINE: usize = 64;

/// The triangles of a rectangle or disk light's shape, counter-clockwise
/// seen from the side that emits, and its radiance.
fn light_shape(l: &Light) -> Option<(Vec<[Vec3; 3]>, Vec3)> {
    match l {
        Light::Rect {
            corner,
            e1,
            e2,
            radiance,
            ..
        } => {
            let (a, b, c, d) = (*corner, *corner + *e1, *corner + *e1 + *e2, *corner + *e2);
            Some((vec![[a, b, c], [a, c, d]], *radiance))
        }
        Light::Disk {
            centre,
            normal,
            t1,
            t2,
            radius,
            radiance,
            ..
        } => {
            let (t1, t2) = if t1.cross(*t2).dot(*normal) >= 0.0 {
                (*t1, *t2)
            } else {
                (*t2, *t1)
            };
            // The outline's circumradius grows so that its area is the
            // disk's (as the shading's polygon does).
            let step = std::f32::consts::TAU / DISK_OUTLINE as f32;
            let r = radius * (step / step.sin()).sqrt();
            let rim = |k: usize| {
                let a = step * k as f32;
                *centre + r * (a.cos() * t1 + a.sin() * t2)
            };
            let tris = (0..DISK_OUTLINE)
                .map(|k| [*centre, rim(k), rim(k + 1)])
                .collect();
            Some((tris, *radiance))
        }
        _ => None,
    }
}

/// A [`SceneData`] uploaded: the vertex buffer, the objects' uniform
/// blocks (one dynamic-offset binding, [`GpuScene::object_offset`]) and
/// the light array.
pub struct GpuScene {
    pub data: SceneData,
    pub vertices: wgpu::Buffer,
    pub objects: wgpu::Buffer,
    pub lights: wgpu::Buffer,
    /// `@group(1)`: the object's uniform block at a dynamic offset.
    pub object_layout: wgpu::BindGroupLayout,
    pub object_group: wgpu::BindGroup,
    /// Bytes between two objects' blocks (the device's uniform offset
    /// alignment, at least the block's size).
    pub object_stride: u64,
}

impl GpuScene {
    /// Uploads `data` to `device`, its lights given their shadow-map
    /// layers first.
    pub fn upload(device: &wgpu::Device, queue: &wgpu::Queue, mut data: SceneData) -> GpuScene {
        data.shadow_views = super::shadow::plan(
            &mut data.lights,
            data.bounds,
            device.limits().max_texture_array_layers,
            super::shadow::DEFAULT_AREA_SAMPLES.isqrt(),
        )
        .views;
        let align = u64::from(device.limits().min_uniform_buffer_offset_alignment);
        let size = std::mem::size_of::<ObjectUniform>() as u64;
        let stride = size.div_ceil(align) * align;
        let vertices = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ivga vertices"),
            // An empty buffer cannot be bound: keep one vertex's room.
            size: data.mesh_bytes().max(std::mem::size_of::<Vertex>() as u64),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if !data.vertices.is_empty() {
            queue.write_buffer(&vertices, 0, bytemuck::cast_slice(&data.vertices));
        }
        // The queue holds its own copy now: free the host's (96 bytes a
        // triangle, the largest part of a scene).
        data.vertices = Vec::new();
        let objects = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ivga objects"),
            size: stride * data.objects.len().max(1) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        for (i, o) in data.objects.iter().enumerate() {
            queue.write_buffer(&objects, stride * i as u64, bytemuck::bytes_of(&o.uniform));
        }
        let lights = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ivga lights"),
            size: (std::mem::size_of::<LightUniform>() * data.lights.len().max(1)) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if !data.lights.is_empty() {
            queue.write_buffer(&lights, 0, bytemuck::cast_slice(&data.lights));
        }
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ivga object"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(size),
                },
                count: None,
            }],
        });
        let object_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ivga object"),
            layout: &object_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &objects,
                    offset: 0,
                    size: wgpu::BufferSize::new(size),
                }),
            }],
        });
        GpuScene {
            data,
            vertices,
            objects,
            lights,
            object_layout,
            object_group,
            object_stride: stride,
        }
    }

    /// The dynamic offset of object `i`'s uniform block.
    pub fn object_offset(&self, i: usize) -> u32 {
        (self.object_stride * i as u64) as u32
    }

    /// Bytes the scene holds on the device.
    pub fn bytes(&self) -> u64 {
        self.vertices.size() + self.objects.size() + self.lights.size()
    }
}
