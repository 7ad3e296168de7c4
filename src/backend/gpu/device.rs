//! Adapters and the compute device: which adapter is used, and the device and queue asked of it.

use crate::error::{Error, Result};

/// What `devices` lists of one adapter.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    /// The adapter's name.
    pub name: String,
    /// Vulkan, Metal, DX12, GL…
    pub backend: String,
    /// Discrete, integrated, CPU (software), virtual.
    pub device_type: String,
}

pub(crate) fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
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
