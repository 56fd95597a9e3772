//! Every `#[repr(C)]` struct shared with a shader has the size and member
//! offsets naga gives the shader's struct (no device needed).

use std::mem::{offset_of, size_of};

use ivga::render::gpu::forward::FrameUniform;
use ivga::render::gpu::scene::{LightUniform, ObjectUniform};
use ivga::render::gpu::shaders::{struct_layout, validate, FORWARD_STAND_INS};

/// Asserts that the Rust struct `$ty` and the WGSL struct `$wgsl` of the
/// validated module `$m` have one size and, for each named field, one
/// offset (padding fields are named differently and covered by the size).
macro_rules! same_layout {
    ($m:expr, $wgsl:literal, $ty:ty, [$($field:ident),* $(,)?]) => {{
        let l = struct_layout($m, $wgsl).unwrap();
        assert_eq!(l.size as usize, size_of::<$ty>(), "size of {} against {}", $wgsl, stringify!($ty));
        $(
            assert_eq!(
                l.offset(stringify!($field)).map(|o| o as usize),
                Some(offset_of!($ty, $field)),
                "offset of {}.{}", $wgsl, stringify!($field)
            );
        )*
    }};
}

#[test]
fn shared_structs_match_the_shaders_layout() {
    let m = validate(&FORWARD_STAND_INS).unwrap();
    same_layout!(
        &m,
        "Frame",
        FrameUniform,
        [
            view_proj,
            eye,
            light_count,
            ambient,
            flags,
            shadow_texel,
            shadow_bias,
            shadow_count
        ]
    );
    same_layout!(
        &m,
        "Object",
        ObjectUniform,
        [model, albedo, grid, emission, first_triangle, two_sided]
    );
    same_layout!(
        &m,
        "Light",
        LightUniform,
        [
            kind,
            shadow,
            shadow_extent,
            shadow_samples,
            position,
            cos_inner,
            direction,
            cos_outer,
            color,
            radius,
            e1,
            e2
        ]
    );
}
