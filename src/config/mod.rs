//! One settings struct, with defaults: clap derives the flags from it and serde saves it beside
//! every run, so `--config run/config.toml` repeats the run.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use iterdiayn_envs::EnvId;
use serde::{Deserialize, Serialize};

pub use crate::algo::features::DiscFeatures;
pub use crate::algo::{DiscInput, Init, Learner};
pub use crate::backend::cpu::ProductKernel;
pub use crate::backend::GpuProduct;
use crate::error::{Error, Result};
pub use crate::rng::RowDraw;
use crate::schedule::ScheduleConfig;
pub use crate::schedule::{Method, Rules};

mod files;
pub mod roles;
mod validate;
pub use validate::{check_env_flags, check_finetune_start, Pool};

/// What a transition cut by the step limit stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeLimits {
    /// Not done: the critics' target bootstraps past the cut (the state is not terminal).
    Bootstrap,
    /// Done, as a termination.
    Done,
    /// Done where the environment's own step limit cuts the episode, as gym's `TimeLimit`
    /// wrapper reports it; bootstrapped where a shorter `--max-episode-steps` cuts it first (the
    /// published code, whose loop stops at 1000 steps and stores the environment's `done`).
    Env,
}

/// Where the networks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// A hardware GPU when one exists, else the CPU.
    Auto,
    /// The GPU; an error when none is usable.
    Gpu,
    /// The CPU backend.
    Cpu,
}

/// Where a fine-tune's critics start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Critics {
    /// Fresh weights: the critics learn the task's values from nothing.
    Fresh,
    /// The source run's critics (which valued the skill's pseudo-reward).
    Pretrained,
}

/// What a fine-tune starts from, set by `finetune` and recorded in its `config.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FineTune {
    /// The run whose skill is trained on the task's reward.
    pub source: PathBuf,
    /// The method that discovered the source's skills.
    pub source_method: Method,
    /// The skill: its one-hot is the actor's skill input throughout.
    pub skill: usize,
    /// Where the critics start.
    pub critics: Critics,
    /// log α from the source run's checkpoint (else from this run's `alpha`).
    pub source_alpha: bool,
    /// Fresh weights everywhere, the rest the same: training from scratch, the comparison a
    /// fine-tune needs.
    pub from_scratch: bool,
    /// Episodes each active skill was played to choose the skill (0 where it was named).
    pub select_episodes: usize,
    /// Gradient updates in which only the critics learn, the actor and α held.
    #[serde(default)]
    pub actor_delay: u64,
    /// Each active skill's mean return over those episodes, by skill.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub selection: Vec<f64>,
}

/// The flags of the settings types that the layers below define without clap: the names are
/// serde's (lowercase), the help the variants' own.
macro_rules! value_enum {
    ($t:ty { $($variant:ident => $name:literal: $help:literal),+ $(,)? }) => {
        impl ValueEnum for $t {
            fn value_variants<'a>() -> &'a [Self] {
                &[$(<$t>::$variant),+]
            }
            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                Some(match self {
                    $(<$t>::$variant => clap::builder::PossibleValue::new($name).help($help)),+
                })
            }
        }
    };
}

/// The published code's cap on an episode's steps (its `--max_episode_len`).
pub const REFERENCE_EPISODE_CAP: usize = 1000;

value_enum!(Method {
    Baseline => "baseline": "A fixed number of skills (`--skills`) from the start",
    Naive => "naive": "Add skills every `--interval` rounds",
    Envinformed => "envinformed": "Add skills on the environment-return signal",
    Diverse1 => "diverse1": "Add skills when the diversity pseudo-reward rises (Diverse1)",
    Diverse2 => "diverse2": "Add skills when the spread of the skills' actions stops falling (Diverse2)",
});

value_enum!(Rules {
    Paper => "paper": "The paper's text",
    Reference => "reference": "The published code that produced the paper's tables",
});

value_enum!(Init {
    Uniform => "uniform": "U(±1/√in) weights and biases, PyTorch's nn.Linear default",
    HeXavier => "he-xavier": "He-normal hidden and Xavier-uniform output weights, zero biases (the published code)",
});

value_enum!(Learner {
    SacV2 => "sac-v2": "Twin critics learn towards Polyak-averaged target critics (SAC, Haarnoja et al. 2018b)",
    SacV1 => "sac-v1": "Twin critics learn towards a state-value network's Polyak-averaged copy (SAC, Haarnoja et al. 2018a; the published code)",
});

value_enum!(DiscInput {
    Next => "next": "Train the discriminator on s', the state the reward scores (the paper's text)",
    Current => "current": "Train the discriminator on s (the published code)",
});

value_enum!(TimeLimits {
    Bootstrap => "bootstrap": "A transition cut by the step limit is not done: the target bootstraps past it",
    Done => "done": "A transition cut by the step limit is stored as done",
    Env => "env": "Done where the environment's own step limit cuts it, bootstrapped where a shorter --max-episode-steps does (gym's TimeLimit in the published code's 1000-step loop)",
});

value_enum!(RowDraw {
    WithReplacement => "with-replacement": "Each row of a batch drawn independently: a batch may hold a row twice",
    WithoutReplacement => "without-replacement": "No row twice in a batch, as Python's random.sample draws (the published code)",
});

value_enum!(ProductKernel {
    Avx512Tile => "avx512": "The register tile in AVX-512 (where the processor has AVX-512F)",
    Avx2Tile => "avx2": "The register tile in AVX2 with FMA (where the processor has both)",
    Matrixmultiply => "matrixmultiply": "The matrixmultiply crate's kernels",
});

value_enum!(GpuProduct {
    Auto => "auto": "The register-tiled kernel for outputs of at least 64×64, the 16×16 kernel otherwise",
    Tiled => "tiled": "The register-tiled kernel (64×64 outputs per workgroup) for every product",
    Small => "small": "The 16×16 kernel (one output per thread) for every product",
});

/// The settings (as config.toml names them) that `method`'s schedule never reads: runs that
/// differ only in these are the same run, so a sweep trains one of them and a table does not
/// split on them.
pub fn ignored_by(method: Method) -> &'static [&'static str] {
    const SCHEDULE: [&str; 7] =
        ["start_skills", "skill_increment", "min_rounds", "min_rounds_mult", "interval", "window", "threshold"];
    match method {
        Method::Baseline => &SCHEDULE,
        Method::Naive => &["skills", "window", "threshold"],
        Method::Envinformed => &["skills", "interval", "window", "threshold"],
        Method::Diverse1 | Method::Diverse2 => &["skills", "interval"],
    }
}

/// The environment flags `train` and `rollout` share, each None where not given: `rollout`'s
/// arguments hold them as they are; `TrainConfig` has them as fields of its own (its config file
/// refuses unknown keys, which a flattened struct cannot), with the same help.
#[derive(Debug, Clone, Copy, Default, PartialEq, Args)]
pub struct EnvFlags {
    /// `--reset-noise`.
    #[arg(long, help = RESET_NOISE_HELP)]
    pub reset_noise: Option<f64>,
    /// `--exclude-current-positions`.
    #[arg(long, value_name = "BOOL", help = EXCLUDE_POSITIONS_HELP)]
    pub exclude_current_positions: Option<bool>,
    /// `--contact-forces`.
    #[arg(long, value_name = "BOOL", help = CONTACT_FORCES_HELP)]
    pub contact_forces: Option<bool>,
    /// `--terminate-when-unhealthy`.
    #[arg(long, value_name = "BOOL", help = TERMINATE_HELP)]
    pub terminate_when_unhealthy: Option<bool>,
}

impl EnvFlags {
    /// The environment options these flags ask for.
    pub fn options(&self) -> iterdiayn_envs::EnvOptions {
        iterdiayn_envs::EnvOptions {
            reset_noise: self.reset_noise,
            include_positions: self.exclude_current_positions == Some(false),
            no_contact_forces: self.contact_forces == Some(false),
            no_termination: self.terminate_when_unhealthy == Some(false),
            ..Default::default()
        }
    }
}

/// `--env` in `config.toml`: the environment's short name (its published id is read too).
mod env_name {
    use iterdiayn_envs::EnvId;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(env: &EnvId, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(env.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<EnvId, D::Error> {
        EnvId::named(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// The environment `train`, `bench` and `rollout` use where `--env` is not given.
pub const DEFAULT_ENV: &str = "bipedal-walker";

/// Every setting of a training run.
#[derive(Debug, Clone, PartialEq, Args, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Environment to train on (`--help` lists those of this build).
    #[arg(long, default_value = DEFAULT_ENV)]
    #[serde(with = "env_name")]
    pub env: EnvId,
    /// Environment copies stepped in parallel.
    #[arg(long, default_value_t = 8)]
    pub envs: usize,
    /// Threads that step the environment copies (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub env_threads: usize,
    /// Skill schedule.
    #[arg(long, value_enum, default_value_t = Method::Baseline)]
    pub method: Method,
    /// Whose reading of the schedules to follow: the paper's text or its published code.
    #[arg(long, value_enum, default_value_t = Rules::Paper)]
    pub rules: Rules,
    /// Skills trained by the baseline method (fixed for the whole run).
    #[arg(long, default_value_t = 15)]
    pub skills: usize,
    /// Skills at the start of the iterative methods (the paper's n0).
    #[arg(long, default_value_t = 2)]
    pub start_skills: usize,
    /// Skills added at each increment (the paper's k).
    #[arg(long, default_value_t = 1)]
    pub skill_increment: usize,
    /// Most skills ever active; also the one-hot width and discriminator outputs.
    #[arg(long, default_value_t = 15)]
    pub max_skills: usize,
    /// Rounds that must pass after an increment before the next check (the paper's R).
    #[arg(long, default_value_t = 20)]
    pub min_rounds: usize,
    /// Factor that R is multiplied by after each increment (the paper's R_mult).
    #[arg(long, default_value_t = 1.3)]
    pub min_rounds_mult: f64,
    /// Rounds between increments of the naive method (the paper's j).
    #[arg(long, default_value_t = 20)]
    pub interval: usize,
    /// Window of rounds the diverse methods average over (the paper's w; 10 for diverse1 and
    /// 30 for diverse2 when not given).
    #[arg(long)]
    pub window: Option<usize>,
    /// Relative change that triggers an increment (0.7 for diverse1, 0.05 for diverse2 when
    /// not given).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Training rounds (completed episodes over all copies) to run (the paper ran 300).
    #[arg(long, default_value_t = 300)]
    pub episodes: usize,
    /// Seed of every random number in the run. Copy i's first episode starts from seed S + i (on
    /// the Box2D walker, Gymnasium's `reset(seed=S+i)`), later episodes from seeds mixed from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Independent runs trained side by side in the same dispatches, with seeds --seed,
    /// --seed + 1, …; each is the run its seed alone would give, in its own run directory.
    #[arg(long, default_value_t = 1)]
    pub runs: usize,
    /// Device for the networks.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Run directory (default: runs/<env>__<method>__<seed>__<time>); with --runs above 1, the
    /// folder that holds one `seed-<seed>` directory per run.
    #[arg(long)]
    #[serde(skip)]
    pub out: Option<PathBuf>,
    /// Width of the two hidden layers of every network.
    #[arg(long, default_value_t = 300)]
    pub hidden: usize,
    /// Transitions per gradient update.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Adam learning rate of every network.
    #[arg(long, default_value_t = 3e-4)]
    pub lr: f64,
    /// Entropy weight α (the start value with --auto-alpha).
    #[arg(long, default_value_t = 0.1)]
    pub alpha: f64,
    /// Tune α towards the target entropy −|A|.
    #[arg(long)]
    pub auto_alpha: bool,
    /// Discount γ.
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f64,
    /// Polyak rate τ of the target critics.
    #[arg(long, default_value_t = 0.005)]
    pub tau: f64,
    /// Replay capacity in transitions.
    #[arg(long, default_value_t = 1_000_000)]
    pub buffer_size: usize,
    /// Episode step limit (default: the environment's own; under reference rules at most the
    /// published code's 1000).
    #[arg(long)]
    pub max_episode_steps: Option<usize>,
    /// How the networks' first weights are drawn (default: uniform under paper rules,
    /// he-xavier under reference rules).
    #[arg(long, value_enum)]
    pub init: Option<Init>,
    /// How the critics' target is made (default: sac-v2 under paper rules, sac-v1 under
    /// reference rules).
    #[arg(long, value_enum)]
    pub learner: Option<Learner>,
    /// The state the discriminator is trained on (default: next under paper rules, current
    /// under reference rules).
    #[arg(long, value_enum)]
    pub disc_input: Option<DiscInput>,
    /// What a transition cut by the step limit stores (default: bootstrap under paper rules,
    /// env under reference rules).
    #[arg(long, value_enum)]
    pub time_limit: Option<TimeLimits>,
    /// How a replay batch's rows are drawn (default: with-replacement under paper rules,
    /// without-replacement under reference rules).
    #[arg(long, value_enum)]
    pub replay_draw: Option<RowDraw>,
    /// The start state's noise ([`RESET_NOISE_HELP`]).
    #[arg(long, help = RESET_NOISE_HELP)]
    pub reset_noise: Option<f64>,
    /// Whether the body's position is left out ([`EXCLUDE_POSITIONS_HELP`]).
    #[arg(long, value_name = "BOOL", help = EXCLUDE_POSITIONS_HELP)]
    pub exclude_current_positions: Option<bool>,
    /// Whether contact forces are observed ([`CONTACT_FORCES_HELP`]).
    #[arg(long, value_name = "BOOL", help = CONTACT_FORCES_HELP)]
    pub contact_forces: Option<bool>,
    /// Whether an unhealthy state ends the episode ([`TERMINATE_HELP`]).
    #[arg(long, value_name = "BOOL", help = TERMINATE_HELP)]
    pub terminate_when_unhealthy: Option<bool>,
    /// What the discriminator sees: all (the whole observation), xy or x (the body's position,
    /// with --exclude-current-positions false), or observation indices (0,1,5). The actor and
    /// critics see everything (default all).
    #[arg(long, value_name = "all|xy|x|INDICES")]
    pub disc_features: Option<DiscFeatures>,
    /// Gradient updates per environment step (over all copies).
    #[arg(long, default_value_t = 1.0)]
    pub updates_per_step: f64,
    /// Environment steps between lines of log.jsonl.
    #[arg(long, default_value_t = 1000)]
    pub log_every: usize,
    /// Rounds between checkpoints written while the run goes on, each replacing the last (0:
    /// only the final one), so a run that is stopped keeps its latest weights.
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: usize,
    /// Write no TensorBoard event files (by default the run directory holds them, with the
    /// scalars of log.jsonl and of every round).
    #[arg(long)]
    pub no_tensorboard: bool,
    /// A fine-tune's source, skill and starting weights (set by `finetune`, not a flag).
    #[arg(skip)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub finetune: Option<FineTune>,
}

/// `--reset-noise`'s help, the same for `train` and `rollout`.
pub const RESET_NOISE_HELP: &str =
    "Scale of the noise on the start state (MuJoCo environments; default: the environment's own, Gymnasium's)";
/// `--exclude-current-positions`'s help, the same for `train` and `rollout`.
pub const EXCLUDE_POSITIONS_HELP: &str = "Leave the body's x (and y) out of the MuJoCo environments' observations, as \
     Gymnasium's exclude_current_positions_from_observation does by default (true); false puts them in";
/// `--contact-forces`'s help, the same for `train` and `rollout`.
pub const CONTACT_FORCES_HELP: &str =
    "Ant's and Humanoid's external contact forces in their observations (default true)";
/// `--terminate-when-unhealthy`'s help, the same for `train` and `rollout`.
pub const TERMINATE_HELP: &str = "End Ant's, Walker2d's and Humanoid's episodes at the first unhealthy state, as \
     Gymnasium's terminate_when_unhealthy does by default (true); false runs them on to the step limit, the healthy \
     reward paid only while healthy";

impl Default for TrainConfig {
    fn default() -> Self {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            cfg: TrainConfig,
        }
        <Wrap as clap::Parser>::parse_from(["iterdiayn-gpu"]).cfg
    }
}

impl TrainConfig {
    /// The networks' settings for an environment of `spec`: the one place the agent's
    /// configuration is made from the flags.
    pub fn agent_config(&self, spec: &iterdiayn_envs::EnvSpec) -> Result<crate::algo::AgentConfig> {
        Ok(crate::algo::AgentConfig {
            obs_dim: spec.obs_dim(),
            act_dim: spec.act_dim(),
            max_skills: self.max_skills,
            hidden: self.hidden,
            lr: self.lr as f32,
            gamma: self.gamma as f32,
            tau: self.tau as f32,
            alpha: self.alpha as f32,
            auto_alpha: self.auto_alpha,
            runs: self.runs,
            seed: self.seed,
            run_seeds: None,
            init: self.init(),
            disc_input: self.disc_input(),
            learner: self.learner(),
            task_reward: self.finetune.is_some(),
            actor_delay: self.finetune.as_ref().map_or(0, |f| f.actor_delay),
            disc_columns: self.disc_columns(spec)?,
        })
    }

    /// The observation columns `--disc-features` chooses in `spec`'s observation (empty: all).
    pub fn disc_columns(&self, spec: &iterdiayn_envs::EnvSpec) -> Result<Vec<usize>> {
        let features = self.disc_features.clone().unwrap_or_default();
        features.columns(spec.name(), spec.obs_dim(), &spec.position_columns).map_err(Error::Config)
    }

    /// The settings of this run's skill schedule.
    pub fn schedule_config(&self) -> ScheduleConfig {
        ScheduleConfig {
            method: self.method,
            rules: self.rules,
            start: self.initial_skills(),
            increment: self.skill_increment,
            max: self.max_skills,
            min_rounds: self.min_rounds as f64,
            min_rounds_mult: self.min_rounds_mult,
            interval: self.interval,
            window: self.window(),
            threshold: self.threshold(),
        }
    }

    /// The environment flags of these settings.
    pub fn env_flags(&self) -> EnvFlags {
        EnvFlags {
            reset_noise: self.reset_noise,
            exclude_current_positions: self.exclude_current_positions,
            contact_forces: self.contact_forces,
            terminate_when_unhealthy: self.terminate_when_unhealthy,
        }
    }

    /// The environment options these settings ask for.
    pub fn env_options(&self) -> iterdiayn_envs::EnvOptions {
        self.env_flags().options()
    }

    /// The weights' initialisation in force.
    pub fn init(&self) -> Init {
        self.init.unwrap_or(match self.rules {
            Rules::Paper => Init::Uniform,
            Rules::Reference => Init::HeXavier,
        })
    }

    /// The learner in force.
    pub fn learner(&self) -> Learner {
        self.learner.unwrap_or(match self.rules {
            Rules::Paper => Learner::SacV2,
            Rules::Reference => Learner::SacV1,
        })
    }

    /// The discriminator's input in force.
    pub fn disc_input(&self) -> DiscInput {
        self.disc_input.unwrap_or(match self.rules {
            Rules::Paper => DiscInput::Next,
            Rules::Reference => DiscInput::Current,
        })
    }

    /// What a transition cut by the step limit stores, in force.
    pub fn time_limit(&self) -> TimeLimits {
        self.time_limit.unwrap_or(match self.rules {
            Rules::Paper => TimeLimits::Bootstrap,
            Rules::Reference => TimeLimits::Env,
        })
    }

    /// Whether a transition cut by the step limit in force is stored as done: under
    /// `--time-limit env` when the cut is the environment's own limit (or past it), as gym's
    /// `TimeLimit` says `done` there and nowhere sooner.
    pub fn cut_is_done(&self) -> bool {
        match self.time_limit() {
            TimeLimits::Bootstrap => false,
            TimeLimits::Done => true,
            TimeLimits::Env => self.episode_limit().is_none_or(|limit| limit >= self.env.max_episode_steps()),
        }
    }

    /// How replay batches are drawn, in force.
    pub fn replay_draw(&self) -> RowDraw {
        self.replay_draw.unwrap_or(match self.rules {
            Rules::Paper => RowDraw::WithReplacement,
            Rules::Reference => RowDraw::WithoutReplacement,
        })
    }

    /// The diverse methods' window w in force.
    pub fn window(&self) -> usize {
        self.window.unwrap_or(if self.method == Method::Diverse2 { 30 } else { 10 })
    }

    /// The diverse methods' threshold in force.
    pub fn threshold(&self) -> f64 {
        self.threshold.unwrap_or(if self.method == Method::Diverse2 { 0.05 } else { 0.7 })
    }

    /// These settings without those a run of a grid may have of its own ([`roles::per_run`]): what
    /// runs side by side must share.
    pub fn shared_part(&self) -> TrainConfig {
        let d = TrainConfig::default();
        TrainConfig {
            seed: d.seed,
            method: d.method,
            rules: d.rules,
            skills: d.skills,
            start_skills: d.start_skills,
            skill_increment: d.skill_increment,
            min_rounds: d.min_rounds,
            min_rounds_mult: d.min_rounds_mult,
            interval: d.interval,
            window: d.window,
            threshold: d.threshold,
            runs: 1,
            out: None,
            // Fine-tunes side by side may start from other runs and skills: each run's agent
            // slot is filled from its own source.
            finetune: self.finetune.as_ref().map(|f| FineTune {
                source: PathBuf::new(),
                source_method: d.method,
                skill: 0,
                selection: Vec::new(),
                select_episodes: 0,
                ..f.clone()
            }),
            ..self.clone()
        }
    }

    /// The settings of run p of the runs trained side by side: its own seed, one run, as
    /// `--config` repeats it alone.
    pub fn for_run(&self, p: usize) -> TrainConfig {
        TrainConfig { seed: self.seed.wrapping_add(p as u64), runs: 1, ..self.clone() }
    }

    /// The skills in play when `active` are: the discriminator's softmax runs over the active
    /// skills under paper rules and over all `--max-skills` outputs under reference rules.
    pub fn skill_count(&self, active: usize) -> crate::algo::SkillCount {
        let softmax = match self.rules {
            Rules::Paper => active,
            Rules::Reference => self.max_skills,
        };
        crate::algo::SkillCount { active, softmax, prior_eps: self.rules == Rules::Reference }
    }

    /// The number of skills active at the start.
    pub fn initial_skills(&self) -> usize {
        if self.method == Method::Baseline {
            self.skills
        } else {
            self.start_skills
        }
    }

    /// These settings with each that `--rules` or the method chooses when it is not given (the
    /// learner, the initialisation, the discriminator's input, time limits, replay batches, the
    /// episode cap, the diverse methods' window and threshold) set as in force, so that a run's
    /// config.toml names every setting it ran with.
    pub fn in_force(&self) -> TrainConfig {
        TrainConfig {
            learner: Some(self.learner()),
            init: Some(self.init()),
            disc_input: Some(self.disc_input()),
            time_limit: Some(self.time_limit()),
            replay_draw: Some(self.replay_draw()),
            window: Some(self.window()),
            threshold: Some(self.threshold()),
            max_episode_steps: Some(self.episode_steps()),
            ..self.clone()
        }
    }

    /// The episode step limit in force: `--max-episode-steps`, else under reference rules the
    /// published code's cap of 1000 steps (or the environment's own limit where that is lower),
    /// else the environment's own (None).
    pub fn episode_limit(&self) -> Option<usize> {
        self.max_episode_steps.or(match self.rules {
            Rules::Paper => None,
            Rules::Reference => Some(self.env.max_episode_steps().min(REFERENCE_EPISODE_CAP)),
        })
    }

    /// The most steps an episode runs: [`episode_limit`](Self::episode_limit), else the
    /// environment's own limit.
    pub fn episode_steps(&self) -> usize {
        self.episode_limit().unwrap_or(self.env.max_episode_steps())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_of_window_and_threshold_follow_the_method() {
        let mut t = TrainConfig { method: Method::Diverse1, ..TrainConfig::default() };
        assert_eq!((t.window(), t.threshold()), (10, 0.7));
        t.method = Method::Diverse2;
        assert_eq!((t.window(), t.threshold()), (30, 0.05));
        t.window = Some(7);
        assert_eq!(t.schedule_config().window, 7);
    }
}
