// The viewer's text overlay (overlay.rs): one instanced quad per
// character, the font's bits read from a storage buffer, alpha-blended.

// Kept in sync with `Screen` in overlay.rs.
struct Screen {
    size: vec2<f32>,
    _pad: vec2<f32>,
}

// Kept in sync with `Glyph` in overlay.rs.
struct Glyph {
    pos: vec2<f32>,
    size: vec2<f32>,
    colour: vec4<f32>,
    glyph: u32,
}

const PANEL: u32 = 0xffffffffu;
const GLYPH_W: u32 = 5u;
const GLYPH_H: u32 = 7u;

@group(0) @binding(0) var<uniform> screen: Screen;
// Per glyph, rows 0-3 in word x (row y in byte y), rows 4-6 in word y.
@group(0) @binding(1) var<storage, read> font: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> glyphs: array<Glyph>;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    // Position inside the quad, 0 to 1 from the top left.
    @location(0) local: vec2<f32>,
    @location(1) @interpolate(flat) glyph: u32,
    @location(2) colour: vec4<f32>,
}

@vertex
fn vs_main(@builtin(vertex_index) v: u32, @builtin(instance_index) i: u32) -> Varyings {
    // Two triangles: (0,0) (1,0) (0,1) and (0,1) (1,0) (1,1).
    var corners = array<vec2<f32>, 6>(
        vec2(0.0, 0.0), vec2(1.0, 0.0), vec2(0.0, 1.0),
        vec2(0.0, 1.0), vec2(1.0, 0.0), vec2(1.0, 1.0),
    );
    let g = glyphs[i];
    let c = corners[v];
    let px = g.pos + c * g.size;
    let ndc = vec2(px.x / screen.size.x * 2.0 - 1.0, 1.0 - px.y / screen.size.y * 2.0);
    var out: Varyings;
    out.clip = vec4(ndc, 0.0, 1.0);
    out.local = c;
    out.glyph = g.glyph;
    out.colour = g.colour;
    return out;
}

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    if in.glyph == PANEL {
        return in.colour;
    }
    let x = min(u32(in.local.x * f32(GLYPH_W)), GLYPH_W - 1u);
    let y = min(u32(in.local.y * f32(GLYPH_H)), GLYPH_H - 1u);
    let words = font[in.glyph];
    var word = words.x;
    if y >= 4u {
        word = words.y;
    }
    let row = (word >> (8u * (y % 4u))) & 0xffu;
    if ((row >> (GLYPH_W - 1u - x)) & 1u) == 0u {
        discard;
    }
    return in.colour;
}
