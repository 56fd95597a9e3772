//! Geometry that more than one stage queries: the triangle tree that the
//! simplifier's quality pass, the bake, `ivga query`, the renderer and the
//! light stage all ask for nearest points and ray hits; the closest point
//! on a triangle; nearest neighbours among points.
//!
//! Input: `f32` triangles relative to an origin ([`bvh`], [`triangle`]) or
//! `f64` points ([`nearest`]). Output: query answers. Nothing here reads
//! files; the trees are built on the caller's thread and queried through
//! `&self` from any number of threads. Memory bounds are given per module.

pub mod bvh;
pub mod nearest;
pub mod triangle;
