//! The subcommands' bodies.

use crate::backend::CpuBackend;
use crate::cli::TrainArgs;
use crate::device::{self, Device};
use crate::error::Result;
use crate::run::{self, RunDir};

/// `iterdiayn-gpu train`.
pub fn train(args: &TrainArgs) -> Result<()> {
    let cfg = &args.cfg;
    cfg.validate()?;
    // Catch a bad environment name before anything is written.
    iterdiayn_envs::spec(&cfg.env)?;
    let (device, why) = device::resolve(cfg.device)?;
    let path = cfg.out.clone().unwrap_or_else(|| run::default_dir(cfg));
    let mut run = RunDir::create(&path, cfg)?;
    run.log(&serde_json::json!({ "event": "device", "device": why }))?;
    match device {
        Device::Cpu => crate::train::train(cfg, CpuBackend::<f32>::new(), &mut run)?,
    };
    eprintln!("done: {}", path.display());
    Ok(())
}
