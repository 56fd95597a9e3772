//! The CPU reference renderer: images of the low-resolution mesh (with its
//! normal maps) and of the full-resolution scan under the same camera and
//! direct lighting, and their CIE Lab difference.
//!
//! - [`camera`]: the pinhole camera both images share, and its
//!   view-projection matrix for a GPU renderer;
//! - [`raster`]: the z-buffered triangle rasteriser (mesh -> per-pixel
//!   triangle and barycentrics -> normal);
//! - [`splat`]: the streamed point splatter (scan points -> front-most
//!   surface's mean normal per pixel, memory O(pixels));
//! - [`shade`]: Lambertian direct lighting of a normal image, lights in
//!   the world frame (a rig that follows the camera is converted once);
//! - [`color`]: sRGB, CIE Lab, ΔE 1976, the heat map;
//! - [`compare`]: per-pixel ΔE, its statistics, the difference image;
//! - [`views`]: the view planner (the full view, and close-ups at one
//!   texel per pixel on the scans' densest regions);
//! - [`appearance`]: all of it for an asset and its scans, one view or
//!   the planned set.
//! - [`gpu`]: the wgpu renderer (headless renders and the viewer), checked
//!   against the CPU shading above and the path tracer.
//!
//! Both renderers produce a [`NormalImage`]; the same [`Lighting`] shades
//! both, so the comparison isolates what the normals do.

pub mod appearance;
pub mod camera;
pub mod color;
pub mod compare;
pub mod gpu;
pub mod raster;
pub mod shade;
pub mod splat;
pub mod views;

pub use camera::Camera;
pub use shade::{CameraRig, Light, Lighting, NormalImage, RgbImage};
