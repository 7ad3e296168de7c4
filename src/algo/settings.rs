//! The sizes and hyperparameters of one agent, and the two choices of the published code that
//! change what an update computes (its learner, the discriminator's input state).

use serde::{Deserialize, Serialize};

pub use super::nets::Init;
use crate::rng::Seeds;

/// Sizes and hyperparameters of one agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// One-hot width and discriminator outputs (`--max-skills`).
    pub max_skills: usize,
    /// Hidden layer width (two hidden layers).
    pub hidden: usize,
    /// Adam learning rate of every network.
    pub lr: f32,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak rate τ of the target critics.
    pub tau: f32,
    /// Initial (or fixed) entropy weight α.
    pub alpha: f32,
    /// Tune α towards the target entropy −|A| instead of holding it fixed.
    pub auto_alpha: bool,
    /// Independent runs trained side by side (the run axis P).
    pub runs: usize,
    /// The seed of the weights and of every random number the updates draw (run p of the run
    /// axis uses `seed + p`, unless `run_seeds` names each run's).
    pub seed: u64,
    /// Each run's seed, for runs whose seeds do not count up from `seed` (a grid's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_seeds: Option<Vec<u64>>,
    /// How the networks' first weights are drawn.
    #[serde(default)]
    pub init: Init,
    /// Which state of a transition the discriminator is trained on.
    #[serde(default)]
    pub disc_input: DiscInput,
    /// Target critics (SAC v2) or a state-value network (SAC v1).
    #[serde(default)]
    pub learner: Learner,
    /// Learn from the environment's reward (the batch's `reward`) instead of DIAYN's
    /// pseudo-reward, the discriminator left as it is: a fine-tune's agent.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub task_reward: bool,
    /// Updates in which only the critics (and V) learn, the actor and α held as they are: a
    /// fine-tune's fresh critics learn the task's values before they move a pretrained actor.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub actor_delay: u64,
    /// The observation columns the discriminator sees (`--disc-features`), in order; empty for
    /// the whole observation.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disc_columns: Vec<usize>,
}

/// How the critics' target is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Learner {
    /// Twin critics with Polyak-averaged target critics (Haarnoja et al. 2018b).
    #[default]
    SacV2,
    /// Twin critics trained towards a state-value network's Polyak-averaged copy (Haarnoja et al.
    /// 2018a; the paper's published code).
    SacV1,
}

/// Whether a count is 0 (left out of a saved configuration).
fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// The state of a transition (s, a, s') the discriminator learns q(z|·) from. The pseudo-reward
/// is always scored at s'.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiscInput {
    /// s', the state the reward scores (the paper's text).
    #[default]
    Next,
    /// s (the paper's published code).
    Current,
}

impl AgentConfig {
    /// Each run's seed.
    pub fn seeds(&self) -> Seeds {
        match &self.run_seeds {
            Some(seeds) => Seeds::of(seeds),
            None => Seeds::From(self.seed),
        }
    }

    /// The discriminator's input width: the chosen columns', or the observation's.
    pub fn disc_width(&self) -> usize {
        if self.disc_columns.is_empty() {
            self.obs_dim
        } else {
            self.disc_columns.len()
        }
    }

    /// Run p's settings alone, as a one-run agent of its seed has them.
    pub fn for_run(&self, p: usize) -> Self {
        Self { runs: 1, seed: self.seeds().run(p), run_seeds: None, ..self.clone() }
    }
}
