//! Light: scenes, light transport, and (next) the irradiance vector grids.
//!
//! What flows through it: a scene file ([`scene`]) names objects (`.ivga`
//! assets, PLY meshes, raw scans), lights and cameras; [`world`] loads the
//! objects' triangles into one frame and one triangle tree; [`lights`]
//! samples the emitters; [`integrator`] traces paths from query points or
//! a camera and returns irradiance (W/m^2) or reflected radiance
//! (W/(m^2 sr)), split into the estimands the renderer and the grids need
//! (direct, sky, indirect); [`sampler`] supplies the Owen-scrambled Sobol
//! numbers that make every estimate independent of the thread count.
//!
//! Memory: the world (see [`world`]) plus the output; the tracer holds one
//! path's state per rayon worker. Threads: loading runs on the caller's
//! thread, tracing on rayon's pool.

pub mod assets;
pub mod grid;
pub mod integrator;
pub mod lights;
pub mod lit;
pub mod precompute;
pub mod query;
pub mod sampler;
pub mod scene;
pub mod world;

pub use integrator::{Estimate, Image, Quantity, QueryPoint};
pub use scene::Scene;
pub use world::World;
