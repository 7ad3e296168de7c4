//! iterdiayn-gpu: DIAYN skill discovery on Soft Actor-Critic, with iterative skill schedules.
#![warn(missing_docs)]

// Top down in the order the data flows: the commands, then the grid and the results they read,
// the trainer, collecting, the run directory and the settings, the replay buffer and the
// learner, the backends; the helpers every layer uses last.
pub mod cli;
pub mod commands;
pub mod grid;
pub mod results;
pub mod finetune;
pub mod train;
pub mod collect;
pub mod coverage;
pub mod run;
pub mod config;
pub mod schedule;
pub mod replay;
pub mod algo;
#[cfg(feature = "burn")]
pub mod burn_sac;
pub mod backend;
pub mod device;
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
