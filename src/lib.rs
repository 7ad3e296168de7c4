//! iterdiayn-gpu: DIAYN skill discovery on Soft Actor-Critic, with iterative skill schedules.
#![warn(missing_docs)]

// Top down in the order the data flows: the commands and their flags, the grid, fine-tuning and
// the results they read, the trainer, collecting, the run directory, the device and the settings,
// the schedules, the replay buffer and the learner, the backends; the helpers every layer uses
// last. No module imports one above it.
pub mod commands;
pub mod cli;
pub mod grid;
pub mod finetune;
pub mod results;
pub mod train;
pub mod collect;
pub mod run;
pub mod coverage;
pub mod device;
pub mod config;
pub mod schedule;
pub mod replay;
#[cfg(feature = "burn")]
pub mod burn_sac;
pub mod algo;
pub mod backend;
pub mod bounds;
pub mod error;
pub mod files;
pub mod rng;

/// The cores this process may use, read once (the query reads cgroup files on Linux, too slow
/// for the per-product decisions that ask it).
pub fn cores() -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}
