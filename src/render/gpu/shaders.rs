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

/// Declarations shared by every pass (uniform structs, flags, kinds).
pub const COMMON: &str = include_str!("shaders/common.wgsl");
/// The forward pass's own part.
pub const FORWARD: &str = include_str!("shaders/forward.wgsl");
/// No indirect light (`fn indirect_irradiance`, empty `@group(2)`).
pub const INDIRECT_NONE: &str = include_str!("shaders/indirect_none.wgsl");
/// Vertex normals (`fn shading_normal`, empty `@group(3)`).
pub const NORMALS_VERTEX: &str = include_str!("shaders/normals_vertex.wgsl");

/// The forward module's source with the given indirect-light and
/// shading-normal parts (see `forward.rs`).
pub fn forward_source(indirect: &str, normals: &str) -> String {
    [COMMON, indirect, normals, FORWARD].concat()
}

/// The forward pass with the stand-ins.
pub const FORWARD_STAND_INS: Module = Module {
    name: "forward (indirect_none, normals_vertex)",
    parts: &[COMMON, INDIRECT_NONE, NORMALS_VERTEX, FORWARD],
};

/// `shading_normal` from the tile pool at `@group(3)` ([`super::tiles`]),
/// the forward pass's shading normal where an asset has tiles.
pub const NORMALS: &str = include_str!("shaders/normals.wgsl");

/// The forward pass with the tile pool's normals (no indirect light).
pub const FORWARD_TILES: Module = Module {
    name: "forward (indirect_none, normals)",
    parts: &[COMMON, INDIRECT_NONE, NORMALS, FORWARD],
};

/// The forward pass with the grid atlas (`indirect.rs`).
pub const FORWARD_GRIDS: Module = Module {
    name: "forward (indirect, normals_vertex)",
    parts: &[COMMON, super::indirect::WGSL, NORMALS_VERTEX, FORWARD],
};

/// The forward pass with both: the grid atlas and the tile pool.
pub const FORWARD_FULL: Module = Module {
    name: "forward (indirect, normals)",
    parts: &[COMMON, super::indirect::WGSL, NORMALS, FORWARD],
};

/// The shadow pass's own part.
pub const SHADOW_PASS: &str = include_str!("shaders/shadow.wgsl");

/// The shadow pass (depth only, from the lights).
pub const SHADOW: Module = Module {
    name: "shadow",
    parts: &[COMMON, SHADOW_PASS],
};

/// Every module the renderer compiles. A pass adds its module here.
pub const MODULES: &[Module] = &[
    FORWARD_STAND_INS,
    FORWARD_TILES,
    OVERLAY,
    PRESENT,
    PROBE,
    RESIDENCY,
    FORWARD_GRIDS,
    FORWARD_FULL,
    SHADOW,
    Module {
        name: "indirect",
        parts: &[super::indirect::WGSL],
    },
    Module {
        name: "indirect_probe",
        parts: &[super::indirect::WGSL, super::indirect::PROBE_WGSL],
    },
];

/// The viewer's text overlay (`overlay.rs`).
pub const OVERLAY: Module = Module {
    name: "overlay",
    parts: &[include_str!("shaders/overlay.wgsl")],
};

/// The viewer's copy of the radiance into the swapchain (`present.rs`).
pub const PRESENT: Module = Module {
    name: "present",
    parts: &[include_str!("shaders/present.wgsl")],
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

/// How naga lays out a WGSL struct: its size, alignment and each member's
/// byte offset, as a uniform or storage buffer holds it. The
/// `#[repr(C)]` twins of the shaders' structs are checked against this.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructLayout {
    pub size: u32,
    pub alignment: u32,
    pub members: Vec<(String, u32)>,
}

impl StructLayout {
    /// The offset of member `name`.
    pub fn offset(&self, name: &str) -> Option<u32> {
        self.members
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, o)| o)
    }
}

/// The layout of struct `name` in `module` (validated), from
/// [`naga::proc::Layouter`].
pub fn struct_layout(module: &naga::Module, name: &str) -> Result<StructLayout, String> {
    let mut layouter = naga::proc::Layouter::default();
    layouter
        .update(module.to_ctx())
        .map_err(|e| format!("laying out the module's types: {e}"))?;
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .ok_or_else(|| format!("no type named {name:?}"))?;
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        return Err(format!("{name:?} is not a struct"));
    };
    let layout = layouter[handle];
    Ok(StructLayout {
        size: layout.size,
        alignment: layout.alignment.round_up(1),
        members: members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
            .collect(),
    })
}
