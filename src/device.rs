//! Choosing the device that runs the networks.

use crate::config::DeviceChoice;
use crate::error::{Error, Result};

/// The devices this build can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    /// The CPU backend.
    Cpu,
}

/// Resolve `--device`: `auto` takes a hardware GPU when the build has a GPU backend and the
/// machine has one, else the CPU; `gpu` is an error when none is usable.
pub fn resolve(choice: DeviceChoice) -> Result<(Device, String)> {
    match choice {
        DeviceChoice::Cpu => Ok((Device::Cpu, "cpu (asked for)".into())),
        DeviceChoice::Auto => Ok((Device::Cpu, "cpu (auto: this build has no GPU backend)".into())),
        DeviceChoice::Gpu => Err(Error::Device(
            "--device gpu is not available: this build has no GPU backend; use --device cpu (or auto), which runs the same computation on the CPU".into(),
        )),
    }
}
