//! Choosing the device that runs the networks.

#[cfg(feature = "gpu")]
use std::sync::Arc;

#[cfg(feature = "gpu")]
use crate::backend::gpu::GpuContext;
use crate::config::DeviceChoice;
#[cfg(not(feature = "gpu"))]
use crate::error::Error;
use crate::error::Result;

/// The devices this build can run on.
pub enum Device {
    /// The CPU backend.
    Cpu,
    /// The GPU backend on this device.
    #[cfg(feature = "gpu")]
    Gpu(Arc<GpuContext>),
}

/// Evaluate `$body` with `$be` bound to a fresh backend of `$device` (a `&Device`): the one
/// place a command turns the device it resolved into the backend type it trains with.
#[macro_export]
macro_rules! on_device {
    ($device:expr, $be:ident => $body:expr) => {
        match $device {
            $crate::device::Device::Cpu => {
                let $be = $crate::backend::CpuBackend::<f32>::new();
                $body
            }
            #[cfg(feature = "gpu")]
            $crate::device::Device::Gpu(ctx) => {
                let $be = $crate::backend::gpu::GpuBackend::new(ctx.clone());
                $body
            }
        }
    };
}

/// Resolve `--device`: `auto` takes a hardware GPU when there is one, else the CPU (a software
/// adapter is never chosen by `auto`); `gpu` takes the best adapter there is, software ones
/// included, and is an error when there is none. Returns the device and a sentence for the log.
pub fn resolve(choice: DeviceChoice) -> Result<(Device, String)> {
    match choice {
        DeviceChoice::Cpu => Ok((Device::Cpu, "cpu (asked for)".into())),
        #[cfg(feature = "gpu")]
        DeviceChoice::Gpu => {
            let ctx = GpuContext::new(false)?;
            let why = format!("gpu (asked for): {} ({:?}, {:?})", ctx.info.name, ctx.info.backend, ctx.info.device_type);
            Ok((Device::Gpu(Arc::new(ctx)), why))
        }
        #[cfg(feature = "gpu")]
        DeviceChoice::Auto => match GpuContext::new(true) {
            Ok(ctx) => {
                let why = format!("auto chose the hardware GPU {} ({:?})", ctx.info.name, ctx.info.backend);
                Ok((Device::Gpu(Arc::new(ctx)), why))
            }
            Err(_) => Ok((Device::Cpu, "auto chose the cpu: no hardware GPU adapter was found".into())),
        },
        #[cfg(not(feature = "gpu"))]
        DeviceChoice::Auto => Ok((Device::Cpu, "auto chose the cpu: this build has no GPU backend".into())),
        #[cfg(not(feature = "gpu"))]
        DeviceChoice::Gpu => Err(Error::Device(
            "--device gpu is not available: this build leaves out the GPU backend (build with --features gpu); use --device cpu".into(),
        )),
    }
}

/// The lines `iterdiayn-gpu devices` prints: every adapter with its backend and type.
pub fn describe() -> Vec<String> {
    let mut lines = vec!["cpu\tRust\tCPU backend (always available)".to_string()];
    #[cfg(feature = "gpu")]
    {
        let adapters = crate::backend::gpu::adapters();
        if adapters.is_empty() {
            lines.push(
                "(no GPU adapter found; on a machine without a GPU, mesa-vulkan-drivers provides a software one)"
                    .into(),
            );
        }
        for a in adapters {
            lines.push(format!("{}\t{}\t{}", a.name, a.backend, a.device_type));
        }
    }
    #[cfg(not(feature = "gpu"))]
    lines.push("(this build leaves out the GPU backend)".into());
    lines
}
