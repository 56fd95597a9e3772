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
//! - [`shaders`]: every WGSL module of the renderer, composed from its
//!   files, and their naga validation.

pub mod controls;
pub mod device;
pub mod font;
pub mod overlay;
pub mod probe;
pub mod residency;
pub mod shaders;
pub mod view;
pub mod view_state;

pub use device::{Gpu, GpuError};
