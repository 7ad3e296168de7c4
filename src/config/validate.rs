//! The checks of a run's settings: each bad value is one sentence naming its flag.

use super::{Critics, DiscFeatures, Method, Rules, TrainConfig};
use crate::bounds::shown;
use crate::error::{Error, Result};

/// The runs whose copies one pool of `--env-threads` steps, against which the threads are
/// checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pool {
    /// The settings' own `--runs`.
    Own,
    /// This many runs side by side (a grid's pass; each run's own `runs` is 1).
    SharedBy(usize),
    /// Not known here (a grid's run resumed alone counts the copies of its whole pass): the
    /// threads are not checked against the copies.
    Unknown,
}

impl TrainConfig {
    /// Check every value; the error is one sentence naming the flag.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Pool::Own)
    }

    /// [`TrainConfig::validate`] for a run whose copies step on `pool`.
    pub fn validate_in(&self, pool: Pool) -> Result<()> {
        let bad = |msg: String| Err(Error::Config(msg));
        let last_seed = self.seed.saturating_add(self.runs.saturating_sub(1) as u64);
        let flag = if self.runs > 1 { "--seed (with --runs, the last run's seed)" } else { "--seed" };
        crate::bounds::check_seed(flag, last_seed)?;
        let counts = [
            ("--envs", self.envs as u64),
            ("--env-threads", self.env_threads as u64),
            ("--hidden", self.hidden as u64),
            ("--batch", self.batch as u64),
            ("--buffer-size", self.buffer_size as u64),
            ("--episodes", self.episodes as u64),
            ("--runs", self.runs as u64),
            ("--skills", self.skills as u64),
            ("--start-skills", self.start_skills as u64),
            ("--max-skills", self.max_skills as u64),
            ("--min-rounds", self.min_rounds as u64),
            ("--interval", self.interval as u64),
            ("--log-every", self.log_every as u64),
            ("--checkpoint-every", self.checkpoint_every as u64),
            ("--skill-increment", self.skill_increment as u64),
        ];
        // The skills a run starts with are checked before the counts' bounds: zero of them is
        // under two, as one is, not merely under the one every count must reach.
        let flag_n0 = if self.method == Method::Baseline { "--skills" } else { "--start-skills" };
        let n0 = self.initial_skills();
        if n0 < 2 {
            return bad(format!("{flag_n0} must be at least 2: one skill has nothing to be told apart from"));
        }
        for (flag, v) in counts {
            crate::bounds::check(flag, v)?;
        }
        for (flag, v) in [("--window", self.window), ("--max-episode-steps", self.max_episode_steps)] {
            if let Some(v) = v {
                crate::bounds::check(flag, v as u64)?;
            }
        }
        crate::bounds::check_number("--updates-per-step", self.updates_per_step)?;
        if self.batch > self.buffer_size {
            return bad(format!(
                "--batch {} is larger than --buffer-size {}; the replay buffer must hold at least one batch",
                self.batch, self.buffer_size
            ));
        }
        for (flag, v) in [("--lr", self.lr), ("--alpha", self.alpha)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{flag} must be a positive number, not {}", shown(v)));
            }
        }
        // The networks compute in f32: a value finite in f64 may not be there. (One that is not a
        // finite number at all is refused by its range below.)
        for (flag, v) in [("--lr", self.lr), ("--alpha", self.alpha), ("--gamma", self.gamma), ("--tau", self.tau)] {
            let narrow = v as f32;
            if v.is_finite() && (!narrow.is_finite() || (narrow == 0.0) != (v == 0.0)) {
                return bad(format!("{flag} {} does not fit a 32-bit float, which the networks compute in", shown(v)));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("--gamma must lie in [0, 1], not {}", shown(self.gamma)));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad(format!("--tau must lie in (0, 1], not {}", shown(self.tau)));
        }
        if !(self.min_rounds_mult.is_finite() && self.min_rounds_mult >= 1.0) {
            return bad(format!("--min-rounds-mult must be at least 1, not {}", shown(self.min_rounds_mult)));
        }
        check_env_flags(self.env, &self.env_flags())?;
        self.check_env_options()?;
        if let Some(t) = self.threshold {
            if !t.is_finite() {
                return bad(format!("--threshold must be a finite number, not {}", shown(t)));
            }
        }
        if n0 > self.max_skills {
            return bad(format!("{flag_n0} {n0} is more than --max-skills {}", self.max_skills));
        }
        // A fine-tune's settings come from its `[finetune]` table and the source; a config.toml
        // edited by hand may say what no fine-tune does.
        if let Some(ft) = &self.finetune {
            if self.method != Method::Baseline {
                return bad(format!(
                    "a fine-tune trains its source's skills with none added (method baseline), not method {}",
                    self.method.name()
                ));
            }
            if ft.skill >= self.skills {
                return bad(format!(
                    "the fine-tune's skill {} is not one of its {} skills (0 to {})",
                    ft.skill,
                    self.skills,
                    self.skills - 1
                ));
            }
            check_finetune_start(ft.critics, ft.from_scratch)?;
            self.check_actor_delay(ft.actor_delay)?;
        }
        let side_by_side = match pool {
            Pool::Own => self.runs,
            Pool::SharedBy(n) => n.max(self.runs),
            Pool::Unknown => usize::MAX,
        };
        let copies = self.envs.saturating_mul(side_by_side);
        if self.env_threads > copies {
            return bad(format!(
                "--env-threads {} is more than the {copies} environment copies there are to step; give at most that (0: one per core)",
                self.env_threads
            ));
        }
        Ok(())
    }

    /// Refuses an actor delay a fine-tune cannot get past: at least as many updates as its
    /// budget can hold (every episode at the step limit, all copies' last episodes included),
    /// so that the actor would never learn.
    pub fn check_actor_delay(&self, delay: u64) -> Result<()> {
        let limit = self.episode_steps();
        let most = ((self.episodes + self.envs) * limit) as f64 * self.updates_per_step;
        if delay > 0 && delay as f64 >= most {
            return Err(Error::Config(format!(
                "--actor-delay {delay} is at least the {} gradient updates that {} episodes of at most {limit} steps allow, \
                 so the skill's actor would never learn; give fewer updates or more --episodes",
                most.floor(),
                self.episodes
            )));
        }
        Ok(())
    }

    /// The discriminator's features only where the observation holds them (and the published
    /// code's rules, which have none, are not asked to follow them).
    fn check_env_options(&self) -> Result<()> {
        let features = self.disc_features.clone().unwrap_or_default();
        if features != DiscFeatures::All && self.rules == Rules::Reference {
            return Err(Error::Config(format!(
                "--disc-features {features} has no counterpart in the published code; under --rules reference the discriminator sees the whole observation"
            )));
        }
        if features != DiscFeatures::All {
            // Where the environment cannot be built here, making it says so later.
            if let Ok(spec) = self.env.spec(self.env_options()) {
                self.disc_columns(&spec)?;
            }
        }
        Ok(())
    }
}

/// Refuses a fine-tune from scratch whose critics would start as the source's: from scratch,
/// every weight is fresh, so the source's critics would be silently left out.
pub fn check_finetune_start(critics: Critics, from_scratch: bool) -> Result<()> {
    if from_scratch && critics == Critics::Pretrained {
        return Err(Error::Config(
            "--critics pretrained starts the critics from the source run's, which --from-scratch leaves out; \
             give one of the two"
                .into(),
        ));
    }
    Ok(())
}

/// The environment flags `train` and `rollout` take: each only where `env` has that option, the
/// noise a scale of zero or more.
pub fn check_env_flags(env: iterdiayn_envs::EnvId, flags: &super::EnvFlags) -> Result<()> {
    let super::EnvFlags { reset_noise, exclude_current_positions, contact_forces, terminate_when_unhealthy } = *flags;
    let names = |pick: fn(iterdiayn_envs::EnvId) -> bool, sep: &str| {
        iterdiayn_envs::EnvId::ALL.into_iter().filter(|&e| pick(e)).map(|e| e.name()).collect::<Vec<_>>().join(sep)
    };
    let bad = |text: String| Err(Error::Config(text));
    if let Some(n) = reset_noise {
        if !(n.is_finite() && n >= 0.0) {
            return bad(format!("--reset-noise must be zero or positive, not {}", shown(n)));
        }
        if !env.on_mujoco() {
            return bad(format!(
                "--reset-noise is an option of the MuJoCo environments ({}); {env} has no such option",
                names(iterdiayn_envs::EnvId::on_mujoco, ", ")
            ));
        }
    }
    if exclude_current_positions.is_some() && !env.on_mujoco() {
        return bad(format!(
            "--exclude-current-positions is an option of the MuJoCo environments ({}); {env} has no such option",
            names(iterdiayn_envs::EnvId::on_mujoco, ", ")
        ));
    }
    if contact_forces.is_some() && !env.has_contact_forces() {
        return bad(format!(
            "--contact-forces is an option of {}; {env} has no contact forces in its observation",
            names(iterdiayn_envs::EnvId::has_contact_forces, " and ")
        ));
    }
    if terminate_when_unhealthy.is_some() && !env.ends_when_unhealthy() {
        return bad(format!(
            "--terminate-when-unhealthy is an option of {}; {env} has no health rule that it turns off",
            names(iterdiayn_envs::EnvId::ends_when_unhealthy, ", ")
        ));
    }
    Ok(())
}
