//! SAC + DIAYN, written once against the [`Backend`](crate::backend::Backend) trait.

pub mod features;
pub mod nets;
pub mod sac_diayn;
mod settings;
mod skills;

pub use sac_diayn::{Agent, Batch, UpdateStats};
pub use settings::{AgentConfig, DiscInput, Init, Learner};
pub use skills::{SkillCount, Skills, PRIOR_EPS};
