//! The irradiance a lit scene's grids give at surface points: what `ivga
//! query --irradiance` answers.
//!
//! Input: a lit folder written by [`crate::light::lit::light_scene`] (or
//! its scene file), then query points in scene coordinates, each with its
//! object or without one (the nearest object's surface decides). Output:
//! per point the object whose grid answered, the grid's kind, whether every
//! corner of the point's cell was valid, and the interpolated irradiance
//! (W/m^2, [`Grid::irradiance_with`]). Memory: the scene's world (its
//! triangles and tree) and every grid. Threads: loading runs on the
//! caller's thread; [`LitScene::irradiance`] takes `&self` and may run on
//! many at once.

use std::path::{Path, PathBuf};

use glam::DVec3;

use crate::error::{Error, Result};
use crate::light::grid::{Grid, Lookup};
use crate::light::integrator::QueryPoint;
use crate::light::{lit, Scene, World};

/// A lit scene loaded with its grids.
pub struct LitScene {
    /// The scene file read (in the folder, or as given).
    pub path: PathBuf,
    pub scene: Scene,
    world: World,
    /// Object `i`'s grid, `None` where it has none.
    grids: Vec<Option<Grid>>,
}

/// One point's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    /// The object the point was given or lies nearest, `None` when the
    /// given name is no object's or the scene has no surface.
    pub object: Option<usize>,
    /// "3d" or "2d" when that object's grid answered, `None` when it has no
    /// grid (then `all_valid` is false and the irradiance zero).
    pub kind: Option<&'static str>,
    pub all_valid: bool,
    pub irradiance: [f32; 3],
}

impl LitScene {
    /// Loads the lit folder `path` (or the scene file itself), its world
    /// and its grids. Fails when no object has a grid.
    pub fn open(path: &Path) -> Result<LitScene> {
        let path = lit::scene_path(path);
        let scene = Scene::load(&path)?;
        LitScene::from_scene(path, scene)
    }

    /// [`LitScene::open`] for a scene already loaded from `path`, as the
    /// CLI does to read the query rows (which name its objects) first.
    pub fn from_scene(path: PathBuf, scene: Scene) -> Result<LitScene> {
        let world = World::load(&scene)?;
        let grids = lit::load_grids(&scene)?;
        if grids.iter().all(|g| g.is_none()) {
            return Err(Error::Invalid(format!(
                "{}: no object of the scene has an irradiance grid; run `ivga light` on it first",
                path.display()
            )));
        }
        Ok(LitScene {
            path,
            scene,
            world,
            grids,
        })
    }

    /// The irradiance at `q` on object `object` (by name), or on the
    /// nearest object's surface without one.
    pub fn irradiance(&self, object: Option<&str>, q: &QueryPoint, lookup: Lookup) -> Answer {
        let object = match object {
            Some(name) => self.scene.objects.iter().position(|o| o.name == name),
            None => self
                .world
                .nearest(self.world.to_local(q.position), f32::INFINITY)
                .map(|(o, _)| o as usize),
        };
        let grid = object.and_then(|o| self.grids.get(o).and_then(|g| g.as_ref()));
        match grid {
            Some(grid) => {
                let e = grid.irradiance_with(
                    DVec3::from(q.position),
                    DVec3::from(q.normal).normalize(),
                    lookup,
                );
                Answer {
                    object,
                    kind: Some(if grid.frame.is_planar() { "2d" } else { "3d" }),
                    all_valid: e.all_valid,
                    irradiance: e.irradiance,
                }
            }
            None => Answer {
                object,
                kind: None,
                all_valid: false,
                irradiance: [0.0; 3],
            },
        }
    }
}
