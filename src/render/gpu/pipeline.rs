//! The one way the viewer's small passes (present, overlay, probe,
//! residency) make their render pipeline: one bind group at `@group(0)`,
//! `vs_main` and `fs_main` of one module, one colour target, an optional
//! depth test. Input: the pass's module, layout, vertex buffers, depth
//! state and colour target. Output: the pipeline. Nothing is allocated on
//! the device beyond it; called once per pass, on the render thread.

/// What differs between the passes' pipelines.
pub struct ScreenPass<'a> {
    pub label: &'static str,
    pub module: &'a wgpu::ShaderModule,
    pub layout: &'a wgpu::BindGroupLayout,
    pub buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    pub depth: Option<wgpu::DepthStencilState>,
    pub target: wgpu::ColorTargetState,
}

/// A colour target of `format` blended over what is there (alpha).
pub fn blended(format: wgpu::TextureFormat) -> wgpu::ColorTargetState {
    wgpu::ColorTargetState {
        format,
        blend: Some(wgpu::BlendState::ALPHA_BLENDING),
        write_mask: wgpu::ColorWrites::ALL,
    }
}

/// The pipeline `s` describes.
pub fn screen_pipeline(device: &wgpu::Device, s: ScreenPass<'_>) -> wgpu::RenderPipeline {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(s.label),
        bind_group_layouts: &[Some(s.layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(s.label),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: s.module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: s.buffers,
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: s.depth,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: s.module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(s.target)],
        }),
        multiview_mask: None,
        cache: None,
    })
}
