//! One wgpu adapter and device, opened headless.
//!
//! Input: the environment (`IVGA_ADAPTER` picks an adapter whose name
//! contains it, case-insensitive; `WGPU_BACKEND` is honoured by wgpu
//! itself). Output: a [`Gpu`] holding the device and queue, with the
//! optional features the renderer uses turned on where the adapter has
//! them (BC texture compression, filterable f32, timestamp queries).
//! Nothing is allocated on the device here. The device is `Send + Sync`;
//! tests open one per test binary and share it (`tests/gpu/main.rs`).

use std::fmt;

/// Why no device could be opened.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter (or none matching `IVGA_ADAPTER`) was found.
    #[error("no GPU adapter found{}: {detail} (on Linux without a GPU, install mesa-vulkan-drivers for lavapipe)", wanted.as_ref().map(|w| format!(" matching IVGA_ADAPTER={w:?}")).unwrap_or_default())]
    NoAdapter {
        wanted: Option<String>,
        detail: String,
    },
    /// The adapter refused the device the renderer asks for.
    #[error("the GPU adapter {adapter:?} refused a device: {source}")]
    Device {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    /// A scene or asset could not be loaded.
    #[error(transparent)]
    Load(#[from] crate::error::Error),
    /// The device cannot hold what was asked of it.
    #[error("{what} exceeds the device's limit of {limit}")]
    TooLarge { what: String, limit: String },
    /// wgpu refused a resource, a shader or a command.
    #[error("the GPU refused {doing}: {message}")]
    Wgpu { doing: String, message: String },
    /// The grids could not be packed into the atlas.
    #[error(transparent)]
    Grids(#[from] super::indirect::IndirectError),
    /// Reading an image back from the device failed.
    #[error("reading the image back from the GPU: {0}")]
    Readback(String),
}

/// An opened adapter, device and queue.
pub struct Gpu {
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    /// Whether BC1-7 textures can be sampled (BC5 normal-map pages).
    pub bc: bool,
    /// Whether timestamp queries are available (GPU frame times).
    pub timestamps: bool,
}

impl fmt::Debug for Gpu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.info.name)
            .field("backend", &self.info.backend)
            .field("bc", &self.bc)
            .field("timestamps", &self.timestamps)
            .finish()
    }
}

impl Gpu {
    /// Opens the adapter `IVGA_ADAPTER` names, else the best one wgpu
    /// offers (a discrete GPU before an integrated one before a CPU
    /// adapter such as lavapipe).
    pub fn new() -> Result<Gpu, GpuError> {
        let wanted = std::env::var("IVGA_ADAPTER").ok().filter(|w| !w.is_empty());
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let adapter = match &wanted {
            Some(w) => {
                let needle = w.to_lowercase();
                let adapters =
                    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&needle))
                    .ok_or_else(|| GpuError::NoAdapter {
                        wanted: wanted.clone(),
                        detail: format!("adapters present: {names:?}"),
                    })?
            }
            None => pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            }))
            .map_err(|e| GpuError::NoAdapter {
                wanted: None,
                detail: e.to_string(),
            })?,
        };
        Self::from_adapter(adapter)
    }

    /// Opens a device on `adapter` with the renderer's features.
    pub fn from_adapter(adapter: wgpu::Adapter) -> Result<Gpu, GpuError> {
        let info = adapter.get_info();
        let offered = adapter.features();
        let optional = wgpu::Features::TEXTURE_COMPRESSION_BC
            | wgpu::Features::FLOAT32_FILTERABLE
            | wgpu::Features::TIMESTAMP_QUERY;
        let features = offered & optional;
        let limits = wgpu::Limits::default().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ivga"),
            required_features: features,
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|source| GpuError::Device {
            adapter: info.name.clone(),
            source,
        })?;
        Ok(Gpu {
            bc: features.contains(wgpu::Features::TEXTURE_COMPRESSION_BC),
            timestamps: features.contains(wgpu::Features::TIMESTAMP_QUERY),
            adapter,
            device,
            queue,
            info,
        })
    }

    /// One line naming the adapter, for reports and benchmark tables.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            self.info.driver,
            self.info.driver_info
        )
    }
}
