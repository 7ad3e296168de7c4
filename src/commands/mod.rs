//! The subcommands' bodies.

use crate::backend::CpuBackend;
use crate::cli::{TableArgs, TrainArgs};
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::run::{self, RunDir};

/// `iterdiayn-gpu train`.
pub fn train(args: &TrainArgs) -> Result<()> {
    let cfg = &args.cfg;
    cfg.validate()?;
    // Catch a bad environment name before anything is written.
    iterdiayn_envs::spec(&cfg.env)?;
    let (device, why) = device::resolve(cfg.device)?;
    let paths = run::run_dirs(cfg);
    // Refuse before anything is made: no run directory is left half-made by another's refusal.
    for path in &paths {
        RunDir::check_free(path)?;
    }
    let mut dirs =
        paths.iter().enumerate().map(|(p, path)| RunDir::create(path, &cfg.for_run(p))).collect::<Result<Vec<_>>>()?;
    for dir in &mut dirs {
        dir.log(&serde_json::json!({ "event": "device", "device": why }))?;
    }
    match device {
        Device::Cpu => drop(crate::train::train(cfg, CpuBackend::<f32>::new(), &mut dirs)?),
        #[cfg(feature = "gpu")]
        Device::Gpu(ctx) => drop(crate::train::train(cfg, crate::backend::gpu::GpuBackend::new(ctx), &mut dirs)?),
    }
    for path in &paths {
        eprintln!("done: {}", path.display());
    }
    Ok(())
}

/// `iterdiayn-gpu devices`.
pub fn devices() -> Result<()> {
    println!("name\tbackend\ttype");
    for line in crate::device::describe() {
        println!("{line}");
    }
    Ok(())
}

/// `iterdiayn-gpu table`.
pub fn table(args: &TableArgs) -> Result<()> {
    if args.eval_episodes == 0 {
        return Err(Error::Config("--eval-episodes must be at least 1".into()));
    }
    let mut runs = Vec::new();
    for dir in &args.runs {
        let mut r = crate::report::read_run(dir)?;
        if args.eval {
            crate::report::eval_run(&mut r, args.eval_episodes, args.eval_seed)?;
        }
        runs.push(r);
    }
    let rows = crate::report::rows(&runs);
    print!("{}", crate::report::markdown(&rows));
    if let Some(path) = &args.csv {
        run::write_atomic(path, crate::report::csv(&rows).as_bytes())?;
    }
    Ok(())
}
