//! iterdiayn-gpu: DIAYN skill discovery on Soft Actor-Critic, with iterative skill schedules.
#![warn(missing_docs)]

pub mod algo;
pub mod backend;
pub mod rng;
