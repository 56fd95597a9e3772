//! The read side of format spec section 7.3 (tile space): what a reader
//! does with a decoded [`super::TilePage`]. [`sample`] looks up a baked
//! normal at a triangle's barycentric coordinates, bilinear as a renderer
//! samples; [`atlas`] packs a page's tiles into one image with
//! clamp-to-edge gutters, as a GPU texture holds them; [`codec`] holds the
//! texel codecs of the compact-assets work (measured by
//! `examples/tile_codecs.rs`).
//!
//! Input: a checked [`super::Mesh`] and its pages. Output: normals, or
//! atlas images. [`compact`] is the compact tile page of format 1.3
//! (`TILC`): a page in one of [`codec`]'s codecs with its mip levels,
//! which the reader decodes into a [`super::TilePage`] for all of the
//! above. Memory and threads: see each submodule; nothing here
//! reads files or spawns threads. The bake (its seam and accuracy
//! measures), `ivga query`, `ivga extract`, the appearance comparison and
//! the light stage all read tiles through these, so that every reader
//! agrees with the spec on where a texel lies.

pub mod atlas;
pub mod codec;
pub mod compact;
pub mod sample;
