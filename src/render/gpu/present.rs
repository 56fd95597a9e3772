//! The viewer's present pass: the forward pass's radiance target copied
//! into the window's swapchain (`shaders/present.wgsl`).
//!
//! Input: a [`super::forward::TARGET_FORMAT`] texture of linear radiance,
//! the window's size. Output: the swapchain image, each pixel the
//! radiance clamped to `[0, 1]` and encoded by the sRGB swapchain format,
//! as `ivga render` writes its PNG (`render::color::linear_to_srgb8`), so
//! that a screenshot can be compared with it. Memory: one bind group; the
//! target itself is the viewer's (`16 W H` bytes). One thread records.

use super::pipeline::{screen_pipeline, ScreenPass};

/// The present pass's pipeline and its source's bind group layout.
pub struct PresentPass {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
}

impl PresentPass {
    /// The pass into a swapchain of `format`.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> PresentPass {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("present"),
            source: wgpu::ShaderSource::Wgsl(super::shaders::PRESENT.source().into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("present"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let pipeline = screen_pipeline(
            device,
            ScreenPass {
                label: "present",
                module: &module,
                layout: &layout,
                buffers: &[],
                depth: None,
                target: format.into(),
            },
        );
        PresentPass { pipeline, layout }
    }

    /// The bind group reading `radiance` (made again when the window's
    /// size, and so the target, changes).
    pub fn bind(&self, device: &wgpu::Device, radiance: &wgpu::TextureView) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("present"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(radiance),
            }],
        })
    }

    /// Copies the bound target into `pass` (one triangle).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, group: &wgpu::BindGroup) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.draw(0..3, 0..1);
    }
}
