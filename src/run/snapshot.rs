//! What a checkpoint saves of a run's collecting besides its networks, replay buffer and copies:
//! its schedule, each copy's episode in progress, and its running sums. Collecting makes it and
//! restores from it; it rides in the checkpoint's resume state (`run::resume::ResumeState`) as it is.

use serde::{Deserialize, Serialize};

use crate::coverage::Cells;
use crate::schedule::{Increment, Schedule};

/// Per-copy sums over the episode in progress.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Episode {
    pub(crate) skill: usize,
    pub(crate) n_skills: usize,
    pub(crate) env_return: f64,
    pub(crate) length: usize,
    pub(crate) log_q: f64,
    pub(crate) hits: f64,
    pub(crate) pseudo_reward: f64,
    pub(crate) update_reward: f64,
    /// Σ over the episode's steps of the mean −(discriminator loss) of the step's updates.
    #[serde(default)]
    pub(crate) update_log_q: f64,
    pub(crate) diverse2: f64,
}

/// A run's state between iterations, as checkpoints save it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSnapshot {
    pub(crate) schedule: Schedule,
    pub(crate) episodes: Vec<Episode>,
    /// Rounds finished (also those past `--episodes` that ended in the run's last iteration).
    pub rounds: usize,
    pub(crate) skills_drawn: u64,
    pub(crate) max_returns: Vec<Option<f64>>,
    #[serde(default)]
    pub(crate) running_log_q: f64,
    #[serde(default)]
    pub(crate) unreported: Vec<Increment>,
    /// A checkpoint without the cells (from a build that counted none) starts from none.
    #[serde(default)]
    pub(crate) coverage: Cells,
}
