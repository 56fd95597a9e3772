//! Normal-map tiles: every original point streamed a second time to its
//! low-resolution triangle, its normal splatted into that triangle's tile,
//! holes filled by diffusion, texels encoded as OCT16 object-space normals.
//!
//! - [`sample`]: reading a baked normal back (tile space, bilinear).

pub mod sample;
