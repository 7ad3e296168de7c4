//! Adapters and the compute device: which adapter is used, and the device and queue asked of it.

use crate::error::{Error, Result};

/// What `devices` lists of one adapter.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    /// The adapter's name.
    pub name: String,
    /// Vulkan or Metal (the backends this build compiles in).
    pub backend: String,
    /// Discrete, integrated, CPU (software), virtual.
    pub device_type: String,
}

/// Keeps Mesa's Vulkan device-select layer (an implicit layer every Mesa install enables) from
/// printing `error: XDG_RUNTIME_DIR is invalid or not set` when it looks for a display that a
/// machine without one does not have: the layer only orders GPUs for a display, and wgpu sees
/// every adapter either way. It sets `NODEVICE_SELECT=1`, the layer's own switch, when there is
/// no runtime folder and the user has not chosen. Call it first thing in `main`, before any
/// thread starts (it changes the process's environment).
pub fn quiet_vulkan_layers() {
    let runtime_dir = std::env::var_os("XDG_RUNTIME_DIR").map(std::path::PathBuf::from);
    if !runtime_dir.is_some_and(|d| d.is_dir()) && std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

pub(crate) fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    // Vulkan and Metal unless WGPU_BACKEND asks otherwise. The build leaves out wgpu's GL and DX12
    // backends (Cargo.toml): GL adds nothing for compute (every GL adapter here is also a Vulkan
    // one, and on a machine without a display its EGL start prints errors about XDG_RUNTIME_DIR),
    // and Windows has Vulkan.
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = wgpu::Backends::PRIMARY;
    }
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu can see.
pub fn adapters() -> Vec<AdapterSummary> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
        .into_iter()
        .map(|a| {
            let i = a.get_info();
            AdapterSummary {
                name: i.name,
                backend: format!("{:?}", i.backend),
                device_type: format!("{:?}", i.device_type),
            }
        })
        .collect()
}

/// A compute device and its queue, separate from the work so tests can hand in their own.
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What adapter it runs on.
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// The best adapter for compute: a hardware GPU when one exists (`hardware_only`: or none at
    /// all), else any adapter, a software one included.
    pub fn new(hardware_only: bool) -> Result<Self> {
        let inst = instance();
        let mut all = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        let rank = |a: &wgpu::Adapter| {
            let i = a.get_info();
            let hw = match i.device_type {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                _ => 3,
            };
            // Prefer Vulkan (and the like) over GL for compute.
            (hw, i.backend == wgpu::Backend::Gl)
        };
        all.sort_by_key(rank);
        let adapter = all
            .into_iter()
            .find(|a| !hardware_only || rank(a).0 < 3)
            .ok_or_else(|| Error::Device(if hardware_only {
                "no hardware GPU adapter was found".into()
            } else {
                "--device gpu found no usable GPU adapter (on a machine without a GPU, install Mesa's software Vulkan driver, mesa-vulkan-drivers); use --device cpu".into()
            }))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("iterdiayn-gpu"),
            // Timestamps, where the adapter writes them, let `bench --kernels` time each kernel.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| Error::Device(format!("the GPU adapter {} refused a device: {e}", info.name)))?;
        Ok(Self { device, queue, info })
    }
}
