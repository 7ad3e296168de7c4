//! iterdiayn-gpu: DIAYN skill discovery on Soft Actor-Critic, with iterative skill schedules.
#![warn(missing_docs)]

pub mod algo;
pub mod backend;
pub mod bounds;
pub mod collect;
pub mod config;
pub mod coverage;
pub mod error;
pub mod files;
pub mod finetune;
pub mod grid;
pub mod plot;
pub mod published;
pub mod render;
pub mod replay;
pub mod rng;
pub mod run;
pub mod schedule;
pub mod train;

/// The cores this process may use, read once (the query reads cgroup files on Linux, too slow
/// for the per-product decisions that ask it).
pub fn cores() -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}
#[cfg(feature = "burn")]
pub mod burn_sac;
pub mod cli;
pub mod commands;
pub mod device;
pub mod eval;
pub mod report;
