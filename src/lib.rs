//! ivga turns raw 3D scans of cultural-heritage objects into compact assets
//! that render with global illumination, after Granier, Pacanowski and
//! Schlick, "Managing Geometry Complexity for Illumination Computation of
//! Cultural Heritage Scenes".
//!
//! The library is cut by where the data is in its journey:
//!
//! - [`scan`]: bytes on disk -> point and face batches (PLY, XYZ, `.conf`);
//! - [`pipeline`]: bounded parallel streaming of those batches, the passes
//!   over a build's inputs and their progress, memory maps and accounting,
//!   the checks on inputs and the one atomic writer of every output;
//! - [`synth`]: procedural scans with exact geometry, for tests and benchmarks;
//! - [`simplify`]: vertex clustering, triangulation, quality;
//! - [`bake`]: original points -> per-triangle normal-map tiles;
//! - [`format`]: the `.ivga` container (raw layer and checked layer);
//! - [`light`]: scene files, lights and the path tracer (ground truth for the grids);
//! - [`render`]: the CPU reference renderer and the appearance comparison;
//! - [`geom`]: geometry shared by stages: the triangle tree, closest points,
//!   nearest neighbours;
//! - [`cpu`]: the CPU features every compiled-twice kernel asks about.

pub mod bake;
pub mod cpu;
pub mod error;
pub mod format;
pub mod geom;
pub mod light;
pub mod pipeline;
pub mod render;
pub mod scan;
pub mod simplify;
pub mod synth;

pub use error::{Error, Location, Result};
