//! The world: every object's triangles in one frame, one triangle tree
//! over all of them, and what a ray needs at a hit (albedo, shading
//! normal, emission).
//!
//! Input: a checked [`Scene`]. Objects are loaded as their sources say:
//! an `.ivga` asset's mesh with its normal-map tiles, a PLY mesh as given,
//! or raw scans simplified on load (no tiles: see docs/scene.md). Every
//! position goes from the object's `f64` coordinates through the object's
//! transform into scene coordinates, then to `f32` relative to the
//! world's origin, the centre of the scene's bounds, so that a scene in
//! map coordinates (1e6 and more) traces as precisely as one at the
//! origin. Output: [`World`], read by any number of threads.
//!
//! Memory, for `T` triangles and `V` vertices in all: `12 V` bytes of
//! positions, `24 T` of triangle records, the tree (`59 T` bytes typical,
//! `416 T` at worst: see [`Bvh`]), the assets' tile pages as stored
//! (`4 R^2` bytes a tile), and while loading each object's `f64` copy
//! (`24 V_object`). Loading runs on the calling thread (the scan
//! simplifier uses rayon).
//!
//! Why one tree over all objects rather than a two-level tree (one per
//! object, instanced): the scenes this tool lights hold a few objects,
//! each placed once, so instancing saves nothing, and a single SAH tree
//! separates objects where they overlap in space (a statue standing in a
//! room's bounds), where a top-level tree over their boxes would make
//! every ray inside the room visit both.

use std::path::Path;

use glam::{DMat3, DVec3, Vec3};

use crate::error::{Error, Location, Result};
use crate::format::tiles::sample::bilinear;
use crate::format::{self, TileAddress, TilePage};
use crate::geom::bvh::{Bvh, Ray, RayHit};
use crate::light::lights::Light;
use crate::light::scene::{ObjectSpec, Scene, Source};
use crate::pipeline::pass::Inputs;
use crate::pipeline::NoProgress;
use crate::scan::{self, Batch, OpenOptions};
use crate::simplify::build::{self as sbuild, Resolution};

/// An object as the tracer sees it.
#[derive(Debug, Clone)]
pub struct Object {
    pub name: String,
    pub albedo: Vec3,
    pub emission: Vec3,
    pub two_sided: bool,
    /// The object's normal-map tiles, when it has them.
    tiles: Option<Tiles>,
    /// Object -> scene rotation (for baked normals).
    rotation: glam::Mat3,
    /// The light its triangles make when it emits (an index into
    /// [`World::lights`]).
    pub light: Option<u32>,
    /// The first of the object's triangles in the world's list.
    pub first_triangle: u32,
    pub triangles: u32,
    /// The first of the object's vertices in the world's list.
    pub first_vertex: u32,
    pub vertices: u32,
}

/// An asset's tiles: per triangle its address, the pages sorted by id.
#[derive(Debug, Clone)]
struct Tiles {
    addresses: Vec<TileAddress>,
    pages: Vec<TilePage>,
}

impl Tiles {
    /// The baked normal (object frame) of the object's triangle `local` at
    /// barycentric `(u, v)`, when it has a tile.
    fn normal(&self, local: usize, u: f32, v: f32) -> Option<Vec3> {
        let a = self.addresses.get(local)?;
        if a.page == u32::MAX {
            return None;
        }
        let i = self.pages.binary_search_by_key(&a.page, |p| p.page).ok()?;
        let page = self.pages.get(i)?;
        let r = usize::from(page.resolution);
        let tile = page.tile(a.slot as usize)?;
        let n = Vec3::from(bilinear(tile, r, u, v));
        (n.length_squared() > 0.0).then(|| n.normalize())
    }
}

/// What a ray found.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceHit {
    pub t: f32,
    pub point: Vec3,
    /// Unit geometric normal, on the side the ray came from.
    pub geometric: Vec3,
    /// Unit shading normal (baked where the object has tiles, geometric
    /// elsewhere), on the same side as `geometric`.
    pub shading: Vec3,
    /// Whether the ray met the triangle's front (counter-clockwise) face.
    pub front: bool,
    pub object: u32,
    pub triangle: u32,
}

/// What a ray met first: a surface, an area light's own shape, or nothing.
#[derive(Debug, Clone, Copy)]
pub enum Hit {
    Surface(SurfaceHit),
    /// Light `light` (a rectangle or disk) at distance `t`, with `front`
    /// whether the ray met its emitting side.
    Emitter {
        light: u32,
        t: f32,
        normal: Vec3,
        front: bool,
    },
    Miss,
}

/// See the module documentation.
pub struct World {
    /// Scene coordinates of the frame's origin.
    pub origin: [f64; 3],
    /// The scene's extent (largest side of its bounds), for ray offsets.
    pub extent: f32,
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Per triangle: its object.
    tri_object: Vec<u32>,
    tree: Option<Bvh>,
    pub objects: Vec<Object>,
    pub lights: Vec<Light>,
    /// Scene bounds relative to the origin.
    pub bounds: (Vec3, Vec3),
}

/// An object's mesh in scene coordinates, before the world is assembled.
struct Loaded {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    tiles: Option<Tiles>,
}

/// How finely raw-scan objects are meshed on load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fidelity {
    /// At the object's `cell` or `triangles`: the simplified model.
    Scene,
    /// Ground truth: at the object's `reference_cell` or
    /// `reference_triangles`, or else the finest mesh the clustering
    /// yields, one triangle a point (cells of one or two points; finer
    /// cells leave the surface full of holes), or the object's own
    /// resolution where the scan does not declare its point count.
    Reference,
}

impl World {
    /// Loads every object and light of `scene`, raw scans at the scene's
    /// resolutions.
    pub fn load(scene: &Scene) -> Result<World> {
        World::load_with(scene, Fidelity::Scene)
    }

    /// Loads every object and light of `scene`, raw scans meshed as
    /// `fidelity` says.
    pub fn load_with(scene: &Scene, fidelity: Fidelity) -> Result<World> {
        let mut loaded = Vec::with_capacity(scene.objects.len());
        for o in &scene.objects {
            let mut l = load_object(o, fidelity)?;
            for p in &mut l.positions {
                *p = o.transform.point(*p);
            }
            loaded.push(l);
        }
        World::assemble(scene, loaded)
    }

    fn assemble(scene: &Scene, loaded: Vec<Loaded>) -> Result<World> {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for l in &loaded {
            for p in &l.positions {
                let p = DVec3::from(*p);
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(Error::Invalid(format!(
                "{}: the scene's objects hold no vertex",
                scene.path.display()
            )));
        }
        let origin = (0.5 * (lo + hi)).to_array();
        let rel = |p: [f64; 3]| -> [f32; 3] {
            [
                (p[0] - origin[0]) as f32,
                (p[1] - origin[1]) as f32,
                (p[2] - origin[2]) as f32,
            ]
        };
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut tri_object = Vec::new();
        let mut objects = Vec::with_capacity(loaded.len());
        for (i, (l, spec)) in loaded.into_iter().zip(&scene.objects).enumerate() {
            let base = u32::try_from(positions.len())
                .map_err(|_| Error::Invalid("the scene has more than 2^32 vertices".into()))?;
            let first_triangle = triangles.len() as u32;
            positions.extend(l.positions.iter().map(|&p| rel(p)));
            triangles.extend(l.triangles.iter().map(|t| t.map(|v| v + base)));
            tri_object.extend(std::iter::repeat_n(i as u32, l.triangles.len()));
            let r = spec.transform.rotation();
            objects.push(Object {
                name: spec.name.clone(),
                albedo: Vec3::from(spec.albedo),
                emission: Vec3::from(spec.emission),
                two_sided: spec.two_sided,
                tiles: l.tiles,
                rotation: dmat_to_mat(r),
                light: None,
                first_triangle,
                triangles: l.triangles.len() as u32,
                first_vertex: base,
                vertices: l.positions.len() as u32,
            });
        }
        let tree = if triangles.is_empty() {
            None
        } else {
            Some(Bvh::build(&positions, &triangles)?)
        };
        let mut world = World {
            origin,
            extent: (hi - lo).max_element() as f32,
            positions,
            triangles,
            tri_object,
            tree,
            objects,
            lights: Vec::new(),
            bounds: (
                Vec3::from(rel(lo.to_array())),
                Vec3::from(rel(hi.to_array())),
            ),
        };
        for spec in &scene.lights {
            world.lights.push(Light::from_spec(spec, origin)?);
        }
        for i in 0..world.objects.len() {
            let o = &world.objects[i];
            if o.emission.max_element() > 0.0 && o.triangles > 0 {
                let ids: Vec<u32> = (o.first_triangle..o.first_triangle + o.triangles).collect();
                let mut cdf = Vec::with_capacity(ids.len());
                let mut acc = 0.0f32;
                for &t in &ids {
                    let [a, b, c] = world.triangle_points(t);
                    acc += 0.5 * (b - a).cross(c - a).length();
                    cdf.push(acc);
                }
                if acc > 0.0 {
                    let light = Light::Mesh {
                        object: i as u32,
                        triangles: ids,
                        cdf,
                        area: acc,
                        radiance: o.emission,
                        two_sided: o.two_sided,
                    };
                    world.objects[i].light = Some(world.lights.len() as u32);
                    world.lights.push(light);
                }
            }
        }
        Ok(world)
    }

    /// The corners of triangle `t`.
    pub fn triangle_points(&self, t: u32) -> [Vec3; 3] {
        let tri = self.triangles[t as usize];
        tri.map(|v| Vec3::from(self.positions[v as usize]))
    }

    /// Object `o`'s own vertices (world frame) and triangles (indices into
    /// those vertices), for queries on one object alone.
    pub fn object_mesh(&self, o: usize) -> (&[[f32; 3]], Vec<[u32; 3]>) {
        let obj = &self.objects[o];
        let (v0, v1) = (
            obj.first_vertex as usize,
            (obj.first_vertex + obj.vertices) as usize,
        );
        let (t0, t1) = (
            obj.first_triangle as usize,
            (obj.first_triangle + obj.triangles) as usize,
        );
        let tris = self.triangles[t0..t1]
            .iter()
            .map(|t| t.map(|v| v - obj.first_vertex))
            .collect();
        (&self.positions[v0..v1], tris)
    }

    /// The nearest surface point to `p` (world frame) within `max_dist`:
    /// its object and distance.
    pub fn nearest(&self, p: Vec3, max_dist: f32) -> Option<(u32, f32)> {
        let h = self.tree.as_ref()?.nearest(p.to_array(), max_dist)?;
        Some((self.tri_object[h.tri as usize], h.dist2.sqrt()))
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Bytes held by the geometry and the tree.
    pub fn bytes(&self) -> usize {
        self.positions.len() * 12
            + self.triangles.len() * 16
            + self.tree.as_ref().map_or(0, |t| t.bytes())
            + self
                .objects
                .iter()
                .filter_map(|o| o.tiles.as_ref())
                .map(|t| {
                    t.addresses.len() * 8
                        + t.pages.iter().map(|p| p.texels.len() * 4).sum::<usize>()
                })
                .sum::<usize>()
    }

    /// A point in scene coordinates, in the world's frame.
    pub fn to_local(&self, p: [f64; 3]) -> Vec3 {
        Vec3::new(
            (p[0] - self.origin[0]) as f32,
            (p[1] - self.origin[1]) as f32,
            (p[2] - self.origin[2]) as f32,
        )
    }

    /// How far a ray leaving a surface at `p` starts from it: well above
    /// the rounding of `f32` coordinates of `p`'s magnitude (2^-23
    /// relative) and of the hit's own computation, well below any detail.
    pub fn offset(&self, p: Vec3) -> f32 {
        (p.abs().max_element() + 1e-3 * self.extent) * OFFSET_REL
    }

    /// The first thing a ray from `origin` along unit `dir` meets within
    /// `tmax`: a surface, an area light's shape (rectangles and disks are
    /// shapes of their own, opaque and black), or nothing.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Hit {
        let mut best_t = tmax;
        let mut hit = Hit::Miss;
        if let Some(tree) = &self.tree {
            let ray = Ray {
                origin: origin.to_array(),
                dir: dir.to_array(),
            };
            if let Some(h) = tree.intersect(&ray, tmax) {
                best_t = h.t;
                hit = Hit::Surface(self.surface(origin, dir, h));
            }
        }
        for (i, l) in self.lights.iter().enumerate() {
            if let Some((t, n)) = shape_hit(l, origin, dir, best_t) {
                best_t = t;
                hit = Hit::Emitter {
                    light: i as u32,
                    t,
                    normal: n,
                    front: n.dot(dir) < 0.0,
                };
            }
        }
        hit
    }

    /// Whether anything blocks the segment from `origin` along `dir` up to
    /// `dist` (infinite for lights at infinity).
    pub fn occluded(&self, origin: Vec3, dir: Vec3, dist: f32) -> bool {
        let tmax = if dist.is_finite() {
            dist * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        if let Some(tree) = &self.tree {
            let ray = Ray {
                origin: origin.to_array(),
                dir: dir.to_array(),
            };
            if tree.occluded(&ray, tmax) {
                return true;
            }
        }
        self.lights
            .iter()
            .any(|l| shape_hit(l, origin, dir, tmax).is_some())
    }

    fn surface(&self, origin: Vec3, dir: Vec3, h: RayHit) -> SurfaceHit {
        let [a, b, c] = self.triangle_points(h.tri);
        let raw = (b - a).cross(c - a);
        let ng = raw.normalize_or_zero();
        let front = ng.dot(dir) < 0.0;
        let object = self.tri_object[h.tri as usize];
        let o = &self.objects[object as usize];
        let local = (h.tri - o.first_triangle) as usize;
        let baked = o
            .tiles
            .as_ref()
            .and_then(|t| t.normal(local, h.u, h.v))
            .map(|n| (o.rotation * n).normalize_or_zero())
            .filter(|n| n.length_squared() > 0.0);
        let flip = if front { 1.0 } else { -1.0 };
        let geometric = ng * flip;
        // A baked normal is the object's outward normal: it faces the
        // same way as the front face, and is flipped with it.
        let shading = baked.map(|n| n * flip).unwrap_or(geometric);
        SurfaceHit {
            t: h.t,
            point: origin + h.t * dir,
            geometric,
            shading,
            front,
            object,
            triangle: h.tri,
        }
    }
}

/// Relative size of a ray's offset from its surface (see [`World::offset`]).
const OFFSET_REL: f32 = 1.0 / 32768.0;

fn dmat_to_mat(m: DMat3) -> glam::Mat3 {
    glam::Mat3::from_cols(m.x_axis.as_vec3(), m.y_axis.as_vec3(), m.z_axis.as_vec3())
}

/// Where the ray meets an area light's shape (`0 < t < tmax`), with the
/// shape's emitting-side normal.
fn shape_hit(l: &Light, o: Vec3, d: Vec3, tmax: f32) -> Option<(f32, Vec3)> {
    match l {
        Light::Rect {
            corner,
            e1,
            e2,
            normal,
            ..
        } => {
            let denom = normal.dot(d);
            if denom == 0.0 {
                return None;
            }
            let t = normal.dot(*corner - o) / denom;
            if !(t > 0.0 && t < tmax) {
                return None;
            }
            let q = o + t * d - *corner;
            // Coordinates along non-orthogonal edges: solve in the plane.
            let (e11, e12, e22) = (e1.dot(*e1), e1.dot(*e2), e2.dot(*e2));
            let (q1, q2) = (q.dot(*e1), q.dot(*e2));
            let det = e11 * e22 - e12 * e12;
            let s = (q1 * e22 - q2 * e12) / det;
            let r = (q2 * e11 - q1 * e12) / det;
            ((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&r)).then_some((t, *normal))
        }
        Light::Disk {
            centre,
            normal,
            radius,
            ..
        } => {
            let denom = normal.dot(d);
            if denom == 0.0 {
                return None;
            }
            let t = normal.dot(*centre - o) / denom;
            if !(t > 0.0 && t < tmax) {
                return None;
            }
            let q = o + t * d - *centre;
            (q.length_squared() <= radius * radius).then_some((t, *normal))
        }
        _ => None,
    }
}

fn load_object(o: &ObjectSpec, fidelity: Fidelity) -> Result<Loaded> {
    match &o.source {
        Source::Asset(path) => load_asset(path),
        Source::Mesh(path) => load_mesh(path),
        Source::Scan {
            paths,
            resolution,
            reference,
            columns,
        } => {
            let inputs = Inputs {
                paths: paths.clone(),
                options: OpenOptions {
                    columns: columns.clone(),
                },
            };
            let resolution = match (fidelity, reference) {
                (Fidelity::Scene, _) => *resolution,
                (Fidelity::Reference, Some(r)) => *r,
                (Fidelity::Reference, None) => declared_points(&inputs)?
                    .filter(|&n| n >= 4)
                    .map_or(*resolution, Resolution::Triangles),
            };
            let params = sbuild::Params::new(resolution);
            let result = sbuild::simplify_scan(&inputs, &params, &NoProgress)?;
            let m = result.mesh;
            let origin = DVec3::from(m.origin);
            Ok(Loaded {
                positions: m
                    .positions
                    .iter()
                    .map(|p| (origin + Vec3::from(*p).as_dvec3()).to_array())
                    .collect(),
                triangles: m.triangles,
                tiles: None,
            })
        }
    }
}

/// The points the scans declare in their headers, all members of `.conf`
/// sets counted; `None` when a text scan does not say.
fn declared_points(inputs: &Inputs) -> Result<Option<u64>> {
    fn count(info: &scan::ScanInfo) -> Option<u64> {
        if info.members.is_empty() {
            info.declared_points
        } else {
            info.members.iter().map(count).sum()
        }
    }
    let mut total = 0u64;
    for s in inputs.open()? {
        match count(s.info()) {
            Some(n) => total += n,
            None => return Ok(None),
        }
    }
    Ok(Some(total))
}

fn load_asset(path: &Path) -> Result<Loaded> {
    let asset = format::open_file(path)?;
    if !asset.has_mesh() {
        return Err(Error::Invalid(format!(
            "{}: the asset holds no mesh",
            path.display()
        )));
    }
    let fmt = |source| Error::Format {
        path: path.to_path_buf(),
        source,
    };
    let meta = asset.metadata().map_err(fmt)?;
    let mesh = asset.mesh().map_err(fmt)?;
    let mut pages = asset
        .tile_pages()
        .into_iter()
        .map(|id| asset.tile_page(id))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(fmt)?;
    pages.sort_by_key(|p| p.page);
    pages.dedup_by_key(|p| p.page);
    let origin = DVec3::from(meta.origin);
    let has_tiles = mesh.tiles.iter().any(|a| a.page != u32::MAX);
    Ok(Loaded {
        positions: mesh
            .positions
            .iter()
            .map(|p| (origin + Vec3::from(*p).as_dvec3()).to_array())
            .collect(),
        triangles: mesh.triangles,
        tiles: has_tiles.then_some(Tiles {
            addresses: mesh.tiles,
            pages,
        }),
    })
}

/// Reads a PLY mesh: its vertex positions (`f64`, as in the file) and its
/// faces (polygons fanned into triangles by the reader).
fn load_mesh(path: &Path) -> Result<Loaded> {
    let source = scan::open(path, &OpenOptions::default())?;
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles = Vec::new();
    for span in source.chunks(1 << 20) {
        match source.parse(&span?)? {
            Batch::Points(b) => {
                if b.rejects.rows_dropped() > 0 {
                    return Err(Error::parse(
                        path,
                        b.first_reject.unwrap_or(Location::File),
                        "vertex rows with finite coordinates (faces refer to rows by number)",
                        format!(
                            "{} damaged rows ({})",
                            b.rejects.rows_dropped(),
                            b.rejects.kinds()
                        ),
                    ));
                }
                positions.extend_from_slice(&b.positions);
            }
            Batch::Faces(f) => triangles.extend_from_slice(&f.triangles),
        }
    }
    if triangles.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: the mesh has no faces (a point scan is an object's `scan`, not its `mesh`)",
            path.display()
        )));
    }
    let n = positions.len() as u64;
    if let Some(bad) = triangles
        .iter()
        .find(|t| t.iter().any(|&v| u64::from(v) >= n))
    {
        return Err(Error::Invalid(format!(
            "{}: face {bad:?} refers to a vertex beyond the {n} read",
            path.display()
        )));
    }
    Ok(Loaded {
        positions,
        triangles,
        tiles: None,
    })
}
