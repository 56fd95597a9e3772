//! Every WGSL module of the renderer parses and validates through naga,
//! with no device.

use ivga::render::gpu::shaders::{validate, MODULES};

#[test]
fn every_wgsl_module_validates_through_naga() {
    let failures: Vec<String> = MODULES.iter().filter_map(|m| validate(m).err()).collect();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
