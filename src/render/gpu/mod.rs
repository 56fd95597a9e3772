//! The wgpu renderer: the same scenes and assets the CPU reference shades,
//! drawn by any GPU (lavapipe in CI), headless or in a window.
//!
//! How it works: [`device::Gpu`] opens one adapter and device (headless:
//! no surface is needed to render to a texture and read it back). The
//! passes each live in one `.rs` file paired with its `.wgsl` under
//! `shaders/`; every `#[repr(C)]` struct shared with a shader says which
//! shader it is kept in sync with and is checked against naga's layout of
//! that shader in a test ([`shaders`]). Memory: what the scene uploads
//! (mesh, grids, resident tile pages within `--gpu-budget`) plus the
//! render targets; one thread records and submits, tile decoding runs on a
//! background thread.
//!
//! - [`device`]: adapter and device selection, limits and features, the
//!   error a missing adapter gives;
//! - [`indirect`]: the irradiance grids in one 3D texture atlas and the
//!   WGSL function the forward pass calls for indirect light;
//! - [`shaders`]: every WGSL module of the renderer, composed from its
//!   files, and their naga validation;
//! - [`scene`]: a scene file or a bare asset loaded into GPU buffers
//!   (de-indexed triangles, per-object uniforms, lights), and its camera;
//! - [`forward`]: the forward pass (radiance of direct and indirect light
//!   into an f32 target, read back), with the indirect light and the
//!   shading normal plugged in as WGSL functions and bind groups;
//! - [`shadow`]: the lights' shadow maps (cube faces, orthographic views)
//!   and the visibility approximation of area lights;
//! - [`render`]: one headless render of a file, as `ivga render` does it;
//! - [`tiles`]: the GPU page pool of normal-map tiles and the tables
//!   `shading_normal` (`shaders/normals.wgsl`) reads, with [`pages`]: a
//!   stored page laid out in the codec the pool samples;
//! - [`stream`]: tile pages loaded on a background thread by visibility
//!   and screen size, uploaded within a per-frame budget, evicted when the
//!   pool is full; [`scene_stream`]: every tiled object of a scene in one
//!   pool.
//! - [`view`]: `ivga view`, the window (with [`view_state`]: keys,
//!   toggles, frame timer), the camera [`controls`] (orbit, fly), and its
//!   own passes: the [`present`] copy of the radiance into the window,
//!   the text [`overlay`] in the built-in [`font`], the
//!   [`probe`] view of the grids' vertices and the tile [`residency`]
//!   overlay.
//! - [`pipeline`]: the one pipeline builder those small passes share.

pub mod controls;
pub mod device;
pub mod font;
pub mod forward;
pub mod indirect;
pub mod overlay;
pub mod pages;
pub mod pipeline;
pub mod present;
pub mod probe;
pub mod render;
pub mod residency;
pub mod scene;
pub mod scene_stream;
pub mod shaders;
pub mod shadow;
pub mod stream;
pub mod tiles;
pub mod view;
pub mod view_state;

pub use device::{Gpu, GpuError};
pub use forward::{FrameOptions, LightMode};
pub use scene::{GpuScene, SceneData};
