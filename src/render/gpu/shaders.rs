//! Every WGSL module of the renderer, as the device compiles it.
//!
//! WGSL has no `#include`: a module is the concatenation of its files
//! (shared declarations first), listed once here so that the pipelines and
//! the naga validation test ([`validate`], run by `tests/gpu/shaders.rs`
//! without a device) see the same source. Input: nothing; output: source
//! strings and naga modules; no device, no threads.

/// A composed WGSL module: its name (for errors) and its source.
#[derive(Debug, Clone, Copy)]
pub struct Module {
    pub name: &'static str,
    pub parts: &'static [&'static str],
}

impl Module {
    /// The module's source: its parts joined in order.
    pub fn source(&self) -> String {
        self.parts.concat()
    }
}

/// The viewer's text overlay (`overlay.rs`).
pub const OVERLAY: Module = Module {
    name: "overlay",
    parts: &[include_str!("shaders/overlay.wgsl")],
};

/// The viewer's probe view (`probe.rs`).
pub const PROBE: Module = Module {
    name: "probe",
    parts: &[include_str!("shaders/probe.wgsl")],
};

/// The viewer's tile-residency overlay (`residency.rs`).
pub const RESIDENCY: Module = Module {
    name: "residency",
    parts: &[include_str!("shaders/residency.wgsl")],
};

/// Every module the renderer compiles. A pass adds its module here.
pub const MODULES: &[Module] = &[OVERLAY, PROBE, RESIDENCY];

/// Parses and validates `module` with naga (every capability allowed that
/// the renderer may request), returning naga's message on failure.
pub fn validate(module: &Module) -> Result<naga::Module, String> {
    let source = module.source();
    let parsed = naga::front::wgsl::parse_str(&source)
        .map_err(|e| format!("{}: {}", module.name, e.emit_to_string(&source)))?;
    let mut validator = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    );
    validator
        .validate(&parsed)
        .map_err(|e| format!("{}: {}", module.name, e.emit_to_string(&source)))?;
    Ok(parsed)
}
