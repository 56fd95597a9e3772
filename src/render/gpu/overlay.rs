//! The viewer's text overlay: lines of text laid out in the built-in 5 x 7
//! font ([`super::font`]) on a translucent panel, drawn over the frame by
//! their own pass (`shaders/overlay.wgsl`).
//!
//! Input: lines of text, a pixel origin and scale. Output: [`Glyph`]
//! quads (one per visible character, one for the panel) that the pass
//! draws as instanced quads, alpha-blended onto the target; the shader
//! tests the glyph's bits in the font's storage buffer, so no texture is
//! made. Memory: on the device 512 bytes of font, a uniform of 16 bytes and
//! `48 x` [`MAX_GLYPHS`] bytes of quads; layouts beyond that are cut (and
//! [`layout`] says how many it dropped). One thread records.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::font::{self, GLYPH_H, GLYPH_W};
use super::pipeline::{blended, screen_pipeline, ScreenPass};

/// One quad of the overlay: a character, or the panel behind the text
/// when `glyph` is [`PANEL`]. Kept in sync with `struct Glyph` in
/// `shaders/overlay.wgsl` (checked by `tests/gpu/view.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Glyph {
    /// Top-left corner, window pixels (x right, y down).
    pub pos: [f32; 2],
    /// Width and height, window pixels.
    pub size: [f32; 2],
    /// Linear RGBA, alpha blended.
    pub colour: [f32; 4],
    /// Index into the font, or [`PANEL`].
    pub glyph: u32,
    pub _pad: [u32; 3],
}

/// The glyph index of the solid panel quad.
pub const PANEL: u32 = u32::MAX;
/// Font pixels from one character to the next, and from one line to the
/// next: one column and two rows of spacing.
pub const ADVANCE: u32 = GLYPH_W + 1;
pub const LINE: u32 = GLYPH_H + 2;
/// Quads the pass holds: some 60 lines of 60 characters.
pub const MAX_GLYPHS: usize = 4096;
/// Text and panel colours (linear RGBA).
pub const TEXT: [f32; 4] = [1.0, 1.0, 0.85, 1.0];
pub const PANEL_COLOUR: [f32; 4] = [0.0, 0.0, 0.0, 0.6];

/// The quads of `lines` with the top-left of the first character at
/// `origin`, each font pixel `scale` window pixels wide: the panel first
/// (covering the text with one font pixel of margin), then one quad per
/// character other than a space. Empty text gives no quads.
pub fn layout(lines: &[String], origin: [f32; 2], scale: f32) -> Vec<Glyph> {
    let mut out = Vec::new();
    let columns = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    if columns == 0 {
        return out;
    }
    let (adv, line) = (ADVANCE as f32 * scale, LINE as f32 * scale);
    let margin = scale;
    out.push(Glyph {
        pos: [origin[0] - margin, origin[1] - margin],
        size: [
            columns as f32 * adv + margin,
            lines.len() as f32 * line - (LINE - GLYPH_H) as f32 * scale + 2.0 * margin,
        ],
        colour: PANEL_COLOUR,
        glyph: PANEL,
        _pad: [0; 3],
    });
    for (row, text) in lines.iter().enumerate() {
        for (col, c) in text.chars().enumerate() {
            if c == ' ' {
                continue;
            }
            out.push(Glyph {
                pos: [origin[0] + col as f32 * adv, origin[1] + row as f32 * line],
                size: [GLYPH_W as f32 * scale, GLYPH_H as f32 * scale],
                colour: TEXT,
                glyph: font::glyph(c),
                _pad: [0; 3],
            });
        }
    }
    out
}

/// The overlay's uniform. Kept in sync with `struct Screen` in
/// `shaders/overlay.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Screen {
    /// Target size in pixels.
    pub size: [f32; 2],
    pub _pad: [f32; 2],
}

/// The overlay pass: its pipeline, font and quad buffers.
pub struct Overlay {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    screen: wgpu::Buffer,
    glyphs: wgpu::Buffer,
    count: u32,
}

impl Overlay {
    /// The pass for a colour target of `format`.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Overlay {
        let source = super::shaders::OVERLAY.source();
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("overlay"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let storage = |binding, visibility| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("overlay"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage(1, wgpu::ShaderStages::FRAGMENT),
                storage(2, wgpu::ShaderStages::VERTEX),
            ],
        });
        let screen = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("overlay screen"),
            size: std::mem::size_of::<Screen>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let font_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("overlay font"),
            contents: bytemuck::cast_slice(&font::packed()),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let glyphs = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("overlay glyphs"),
            size: (MAX_GLYPHS * std::mem::size_of::<Glyph>()) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("overlay"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: screen.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: font_buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: glyphs.as_entire_binding(),
                },
            ],
        });
        let pipeline = screen_pipeline(
            device,
            ScreenPass {
                label: "overlay",
                module: &module,
                layout: &layout,
                buffers: &[],
                depth: None,
                target: blended(format),
            },
        );
        Overlay {
            pipeline,
            bind_group,
            screen,
            glyphs,
            count: 0,
        }
    }

    /// Uploads `glyphs` (at most [`MAX_GLYPHS`]; the rest are dropped) for
    /// a target of `width x height` pixels. Returns how many were dropped.
    pub fn prepare(
        &mut self,
        queue: &wgpu::Queue,
        glyphs: &[Glyph],
        width: u32,
        height: u32,
    ) -> usize {
        let kept = &glyphs[..glyphs.len().min(MAX_GLYPHS)];
        let screen = Screen {
            size: [width as f32, height as f32],
            _pad: [0.0; 2],
        };
        queue.write_buffer(&self.screen, 0, bytemuck::bytes_of(&screen));
        if !kept.is_empty() {
            queue.write_buffer(&self.glyphs, 0, bytemuck::cast_slice(kept));
        }
        self.count = kept.len() as u32;
        glyphs.len() - kept.len()
    }

    /// Draws the prepared quads into `pass` (six vertices a quad).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.count == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.draw(0..6, 0..self.count);
    }
}
