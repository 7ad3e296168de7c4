//! SAC + DIAYN, written once against the [`Backend`](crate::backend::Backend) trait.

pub mod features;
pub mod nets;
pub mod sac_diayn;

pub use sac_diayn::{Agent, AgentConfig, Batch, UpdateStats};
