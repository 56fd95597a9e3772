//! Scene files: what is lit, by what, seen from where (TOML, reference in
//! docs/scene.md, examples in fixtures/scenes/).
//!
//! Input: the text of a `.toml` scene file. Output: a checked [`Scene`]:
//! every number finite and in range, every file present, every name
//! unique, so that no error can surface after work has started. Nothing
//! here loads geometry ([`super::world`] does). Memory: the file's text
//! and the parsed tables.
//!
//! Units: lengths in the scene's `units` (those of its assets and meshes),
//! colours linear RGB, radiance W/(m^2 sr), irradiance W/m^2, intensity
//! W/sr, angles in degrees. Every error names the file, the line and the
//! key, what was expected and what was found.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::light::sampler::SamplerKind;
use crate::simplify::build::Resolution;

mod check;

pub(crate) use check::line_of;
use check::{Checked, Checker, RawScene};

/// A checked scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file; relative paths inside it are relative to its folder.
    pub path: PathBuf,
    pub units: String,
    pub objects: Vec<ObjectSpec>,
    pub lights: Vec<LightSpec>,
    pub cameras: Vec<CameraSpec>,
    pub render: RenderSettings,
}

/// Where an object's triangles come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// An `.ivga` asset: its mesh, with its normal-map tiles.
    Asset(PathBuf),
    /// A PLY file with faces, used as given.
    Mesh(PathBuf),
    /// Raw scans (PLY, XYZ, `.conf`), simplified on load at `resolution`
    /// (or, for ground truth, at `reference`: see [`super::world::Fidelity`]).
    Scan {
        paths: Vec<PathBuf>,
        resolution: Resolution,
        reference: Option<Resolution>,
        columns: Option<String>,
    },
}

/// Object to scene: `scene = translate + scale * R(rotate) * object`,
/// where `R` rotates about x, then y, then z by `rotate` degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub translate: [f64; 3],
    pub rotate_deg: [f64; 3],
    pub scale: f64,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            translate: [0.0; 3],
            rotate_deg: [0.0; 3],
            scale: 1.0,
        }
    }
}

impl Transform {
    /// The rotation as a row-major matrix.
    pub fn rotation(&self) -> glam::DMat3 {
        let [x, y, z] = self.rotate_deg.map(f64::to_radians);
        glam::DMat3::from_rotation_z(z)
            * glam::DMat3::from_rotation_y(y)
            * glam::DMat3::from_rotation_x(x)
    }

    /// A point of the object in scene coordinates.
    pub fn point(&self, p: [f64; 3]) -> [f64; 3] {
        let q =
            self.rotation() * glam::DVec3::from(p) * self.scale + glam::DVec3::from(self.translate);
        q.into()
    }
}

/// How an object's grid is laid out (used by the grid stage; checked
/// here so that a scene is valid or not as a whole).
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    pub kind: GridKind,
    /// Vertex counts per axis, or `None` for the default.
    pub resolution: Option<[u32; 3]>,
    /// Cell size in scene units, or `None`.
    pub cell: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridKind {
    /// 3D for bulky objects, 2D for quasi-planar ones (decided from the
    /// object's thickness against its extent).
    Auto,
    Grid3,
    Grid2,
    /// No grid: the object is shaded without cached indirect light.
    None,
}

/// One object of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    pub name: String,
    pub source: Source,
    pub transform: Transform,
    /// Diffuse albedo, linear RGB, each in `[0, 1]`.
    pub albedo: [f32; 3],
    /// Emitted radiance (W/(m^2 sr)), zero for ordinary objects; an
    /// object that emits is an area light made of its triangles.
    pub emission: [f32; 3],
    /// Both faces reflect (and emit); otherwise only the front, the side
    /// its triangles wind counter-clockwise towards, and the back is black.
    pub two_sided: bool,
    pub grid: GridSpec,
    /// Line of the object's table in the scene file, for messages.
    pub line: usize,
}

/// One light (area lights made of objects' triangles are [`ObjectSpec`]s
/// with an emission).
#[derive(Debug, Clone, PartialEq)]
pub enum LightSpec {
    /// An isotropic point light of `intensity` W/sr.
    Point {
        position: [f64; 3],
        intensity: [f32; 3],
    },
    /// A point light emitting `intensity` W/sr within `inner` degrees of
    /// `direction`, falling smoothly to zero at `outer` degrees.
    Spot {
        position: [f64; 3],
        direction: [f64; 3],
        intensity: [f32; 3],
        inner_deg: f64,
        outer_deg: f64,
    },
    /// Light from infinitely far along `-direction` (it travels along
    /// `direction`), `irradiance` W/m^2 at normal incidence.
    Directional {
        direction: [f64; 3],
        irradiance: [f32; 3],
    },
    /// A one-sided rectangle: corners `centre +- edge1/2 +- edge2/2`,
    /// emitting `radiance` towards `edge1 x edge2`.
    Rect {
        centre: [f64; 3],
        edge1: [f64; 3],
        edge2: [f64; 3],
        radiance: [f32; 3],
    },
    /// A one-sided disk emitting `radiance` towards `normal`.
    Disk {
        centre: [f64; 3],
        normal: [f64; 3],
        radius: f64,
        radiance: [f32; 3],
    },
    /// A constant sky: `radiance` from every direction no object hides.
    Sky { radiance: [f32; 3] },
    /// A lat-long environment map (EXR), times `scale`, with `up` its
    /// pole and `rotate` degrees about it (see docs/scene.md).
    Environment {
        path: PathBuf,
        scale: [f32; 3],
        up: [f64; 3],
        rotate_deg: f64,
    },
}

/// A pinhole camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    pub name: String,
    pub position: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
    pub width: u32,
    pub height: u32,
}

/// Defaults of the path tracer that commands may override.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Samples per point or pixel.
    pub samples: u32,
    /// Largest number of bounces after the first vertex.
    pub max_bounces: u32,
    /// Bounces before Russian roulette starts.
    pub rr_bounces: u32,
    pub seed: u32,
    pub sampler: SamplerKind,
}

/// The path tracer's settings a caller may put in place of the scene's
/// (`--max-bounces`, `--seed`, `--sampler`); `None` keeps the scene's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderOverrides {
    pub max_bounces: Option<u32>,
    pub seed: Option<u32>,
    pub sampler: Option<SamplerKind>,
}

impl RenderOverrides {
    /// The scene's settings with the given ones in their place.
    pub fn apply(&self, mut s: RenderSettings) -> RenderSettings {
        if let Some(n) = self.max_bounces {
            s.max_bounces = n;
        }
        if let Some(seed) = self.seed {
            s.seed = seed;
        }
        if let Some(k) = self.sampler {
            s.sampler = k;
        }
        s
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            samples: 256,
            max_bounces: 32,
            rr_bounces: 3,
            seed: 0,
            sampler: SamplerKind::Sobol,
        }
    }
}

/// The largest image edge a camera may ask for.
pub const MAX_IMAGE_EDGE: u32 = crate::render::camera::MAX_IMAGE_EDGE;

impl Scene {
    /// Reads and checks a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        // A regular file only (a FIFO would block, a device never end).
        let mut f = crate::pipeline::inputs::open_regular(path)?;
        let mut text = String::new();
        std::io::Read::read_to_string(&mut f, &mut text).map_err(|e| Error::io(path, e))?;
        Scene::parse(path, &text)
    }

    /// Checks the scene `text`, as read from `path` (for messages and
    /// relative file names).
    pub fn parse(path: &Path, text: &str) -> Result<Scene> {
        let raw: RawScene = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(0);
            Error::Scene {
                path: path.to_path_buf(),
                line,
                key: String::new(),
                what: e.message().trim().to_string(),
            }
        })?;
        let c = Checker {
            path,
            text,
            dir: path.parent().unwrap_or(Path::new("")),
        };
        let mut objects = Vec::new();
        let mut names = HashSet::new();
        for o in &raw.objects {
            let spec = c.object(o.span(), o.get_ref())?;
            if !names.insert(spec.name.clone()) {
                return Err(c.err(
                    o.span(),
                    "name",
                    format!("a second object named {:?}", spec.name),
                ));
            }
            objects.push(spec);
        }
        let mut lights = Vec::new();
        for l in &raw.lights {
            match c.light(l.span(), l.get_ref())? {
                Checked::Light(spec) => lights.push(spec),
                Checked::Emitter(spec) => {
                    if !names.insert(spec.name.clone()) {
                        return Err(c.err(
                            l.span(),
                            "name",
                            format!("a second object named {:?}", spec.name),
                        ));
                    }
                    objects.push(spec);
                }
            }
        }
        let mut cameras = Vec::new();
        let mut camera_names = HashSet::new();
        for cam in &raw.cameras {
            let spec = c.camera(cam.span(), cam.get_ref())?;
            if !camera_names.insert(spec.name.clone()) {
                return Err(c.err(
                    cam.span(),
                    "name",
                    format!("a second camera named {:?}", spec.name),
                ));
            }
            cameras.push(spec);
        }
        let render = match &raw.render {
            Some(r) => c.render(r.span(), r.get_ref())?,
            None => RenderSettings::default(),
        };
        if objects.is_empty() {
            return Err(Error::Scene {
                path: path.to_path_buf(),
                line: 1,
                key: "object".into(),
                what: "the scene has no [[object]]; expected at least one".into(),
            });
        }
        Ok(Scene {
            path: path.to_path_buf(),
            units: raw.units.unwrap_or_else(|| "m".into()),
            objects,
            lights,
            cameras,
            render,
        })
    }

    /// The camera named `name`.
    pub fn camera(&self, name: &str) -> Result<&CameraSpec> {
        self.cameras.iter().find(|c| c.name == name).ok_or_else(|| {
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
        })
    }
}
