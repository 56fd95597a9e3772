//! Normal-map tiles: every original point streamed a second time to its
//! low-resolution triangle, its normal splatted into that triangle's tile,
//! holes filled by diffusion, texels encoded as OCT16 object-space normals.
//!
//! - [`layout`]: tile resolutions, pages, the memory budget;
//! - [`locate`]: a point's triangle (nearest facing triangle within a
//!   distance) and the seam neighbours its footprint reaches;
//! - [`lanes`]: eight-lane arithmetic for the location kernel (AVX2 or
//!   portable);
//! - [`route`]: spatial buckets of points, so that queries stay in cache;
//! - [`tiles`]: splat accumulation, pull-push diffusion, seam stitching,
//!   OCT16 encoding;
//! - [`accuracy`]: baked normals against the points' own, streamed;
//! - [`build`]: the streamed bake that `ivga build` runs;
//! - [`query`]: the baked normal at any point's projection onto an asset's
//!   mesh, which `ivga query --normals` answers;
//! - `pass2`: the bake's pass over the points (routing, location,
//!   splatting), which [`build`] calls.
//!
//! Reading the tiles back (sampling, atlases) is the format's read side:
//! [`crate::format::tiles`].
//!
//! Object space, not tangent space: the format stores unit normals in the
//! asset frame (format spec 7.3). The renderer then needs no tangent frame
//! at all, so no tangent basis can disagree between baker, renderer and
//! exporter (the classic source of baked-normal seams), and a texel is
//! right whichever triangle samples it. A glTF exporter, whose
//! `normalTexture` is tangent space, converts each texel with the MikkTSpace
//! frame it writes: `t = T . n, b = B . n, n' = N . n`, per texel, from the
//! frames interpolated at that texel, the frames the glTF viewer rebuilds.

pub mod accuracy;
pub mod build;
pub(crate) mod lanes;
pub mod layout;
pub mod locate;
mod pass2;
pub mod query;
pub mod route;
pub mod tiles;

/// Asks for the cache line holding `*x` (a hint: it never faults and
/// changes nothing), for the random accesses of pass 2 whose addresses are
/// known some steps ahead.
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch is a hint to the cache that never faults; the
        // address lies inside a live reference anyway.
        #[allow(unused_unsafe)]
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>())
        };
    }
}

/// Uniform numbers in `[0, 1)` from a linear congruential generator, for
/// tests that need the same pseudo-random input on every run.
#[cfg(test)]
pub(crate) fn lcg(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    }
}
