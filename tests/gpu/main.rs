//! The GPU renderer's tests, in one binary so that they share one device
//! (opening a device on lavapipe costs a fraction of a second each time,
//! and wgpu's build dominates CI anyway).
//!
//! Without an adapter the tests that need a device print why and pass,
//! unless `IVGA_REQUIRE_GPU=1` (set by `.ci/run`, which installs lavapipe),
//! where a missing adapter fails them. Shader validation needs no device.

mod direct;
mod indirect;
mod layout;
mod render;
mod shaders;
mod stream;
mod tile_codecs;
mod tiles;
mod total;
mod view;

use std::sync::OnceLock;

use ivga::render::gpu::Gpu;

/// The device every test of this binary shares, or `None` (with the reason
/// printed) where there is none and `IVGA_REQUIRE_GPU` is not set.
pub fn gpu() -> Option<&'static Gpu> {
    static GPU: OnceLock<Result<Gpu, String>> = OnceLock::new();
    match GPU.get_or_init(|| Gpu::new().map_err(|e| e.to_string())) {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("IVGA_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("IVGA_REQUIRE_GPU=1 but {e}");
            }
            eprintln!("skipped: {e}");
            None
        }
    }
}

#[test]
fn a_device_opens_and_names_its_adapter() {
    let Some(g) = gpu() else { return };
    let name = g.describe();
    assert!(!g.info.name.is_empty(), "adapter without a name: {name}");
}
