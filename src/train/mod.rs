//! The trainer: N environment copies, one batched actor pass per step, G gradient updates per
//! iteration, and the skill schedule at each finished round; its checkpoints and its resume.
//! The loop that drives it, writes its run directories and stops it lives in [`session`].

pub mod measure;
mod session;
pub mod source;

pub use session::{check_resumable, resume, train, train_runs};

use iterdiayn_envs::{CopyState, VecEnv, VecStep};
use serde_json::json;

use crate::algo::{Agent, AgentConfig, Skills, UpdateStats};
use crate::backend::Backend;
pub use crate::collect::RunIteration;
use crate::collect::{action_spread, RunState, Seen};
use crate::config::{Method, Pool, Rules, TrainConfig};
use crate::error::{Error, Result};
use crate::replay::{Layout, Replay};
use crate::rng::{Seeds, Stream};
use crate::run::checkpoint::{self, CheckpointState, Extra, FORMAT};
use crate::run::names;
use crate::run::resume::{ReplayFile, ReplaySum, ResumeState};
use crate::run::RunDir;

/// Everything a training run holds between iterations: P runs side by side (`--runs`), one
/// agent whose run axis holds them all, one replay buffer with a ring per run.
pub struct Trainer<B: Backend> {
    /// The settings.
    pub cfg: TrainConfig,
    /// The device.
    pub be: B,
    /// The networks of every run.
    pub agent: Agent<B>,
    /// The runs.
    pub runs: Vec<RunState>,
    /// Every run's copies, run by run, on one thread pool.
    pub venv: VecEnv,
    /// The replay buffer.
    pub replay: Replay<B>,
    layout: Layout,
    /// Each run's skill counts on the device, as the latest schedules left them.
    pub skills: Skills<B::Tensor>,
    /// Environment steps of each run, over its copies.
    pub env_steps: u64,
    update_budget: f64,
    /// The stats of the latest update, read back only when logged.
    pub last_stats: Option<UpdateStats<B::Tensor>>,
    /// Each run's transitions added since its last checkpoint, for `replay.bin`.
    staged: Vec<Staged>,
    /// Each run's transitions added when its last checkpoint was written.
    saved_added: Vec<u64>,
    /// Each run's checksum of the transitions its ring holds.
    replay_sums: Vec<ReplaySum>,
    /// Rounds that ended past `--episodes` in each run's last iteration (see
    /// [`ResumeState::pending_rounds`]).
    pending: Vec<RunIteration>,
}

/// Each run's latest losses as the log reports them, `[P]` of each.
struct Losses {
    /// The critics' loss.
    critic: Vec<f64>,
    /// The actor's loss.
    actor: Vec<f64>,
    /// The discriminator's loss.
    disc: Vec<f64>,
    /// The batch's mean reward the critics learned from (the pseudo-reward, or a fine-tune's
    /// environment reward).
    reward: Vec<f64>,
    /// α = exp(log α).
    alpha: Vec<f64>,
}

impl Losses {
    /// Each figure with its tag in log.jsonl (CleanRL's) and its name in words.
    fn each(&self) -> [(&'static str, &'static str, &[f64]); 5] {
        [
            ("losses/critic", "the critics' loss", &self.critic),
            ("losses/actor", "the actor's loss", &self.actor),
            ("losses/discriminator", "the discriminator's loss", &self.disc),
            ("charts/pseudo_reward", "the pseudo-reward", &self.reward),
            ("charts/alpha", "α", &self.alpha),
        ]
    }
}

/// Transitions `from..` of one run, not yet in its `replay.bin`.
struct Staged {
    from: u64,
    rows: Vec<f32>,
}

/// What one iteration finished.
pub struct Iteration {
    /// Each run's share.
    pub runs: Vec<RunIteration>,
    /// Gradient updates done (each trains every run).
    pub updates: usize,
}

/// The start of a divergence found in an observation that a reset gave (see `Trainer::observe`).
const AT_RESET: &str = "a reset's observation";
/// The start of a divergence found in a simulation the physics reset (see `Trainer::iterate`).
const UNSTABLE: &str = "the physics met a state it could not simulate";

impl<B: Backend> Trainer<B> {
    /// Fresh runs (`cfg.runs` of them, seeds `cfg.seed + p`): copies reset, networks
    /// initialised, replay empty, first skills drawn.
    pub fn new(cfg: &TrainConfig, be: B) -> Result<Self> {
        cfg.validate()?;
        Self::of_runs((0..cfg.runs).map(|p| cfg.for_run(p)).collect(), be)
    }

    /// Fresh runs of their own settings side by side (a grid's): each of `runs` (one at least)
    /// has its own seed, method and schedule settings and shares everything else (see
    /// [`TrainConfig::shared_part`]). The trainer's settings are the first run's, for all.
    pub fn of_runs(runs: Vec<TrainConfig>, be: B) -> Result<Self> {
        let runs: Vec<TrainConfig> = runs.iter().map(TrainConfig::in_force).collect();
        let first = runs.first().ok_or_else(|| Error::Config("no run to train".into()))?;
        let cfg = &TrainConfig { runs: runs.len(), ..first.clone() };
        for run in &runs {
            run.validate_in(Pool::SharedBy(runs.len()))?;
            if run.runs != 1 || run.shared_part() != first.shared_part() {
                return Err(Error::Config(format!(
                    "a run of seed {} differs from the others in settings that runs side by side share",
                    run.seed
                )));
            }
        }
        let runs: Vec<RunState> = runs.into_iter().map(RunState::new).collect();
        // A grid's pass may hold fewer copies than --env-threads, which counts the whole grid's.
        let threads = if cfg.env_threads == 0 { crate::cores() } else { cfg.env_threads.min(cfg.envs * runs.len()) };
        let seeds: Vec<u64> = runs.iter().map(|r| r.cfg.seed).collect();
        let venv = VecEnv::of_runs(cfg.env, cfg.env_options(), &seeds, cfg.envs, cfg.episode_limit(), threads)?;
        let spec = venv.spec().clone();
        let layout = Layout { obs_dim: spec.obs_dim(), act_dim: spec.act_dim(), reward: cfg.finetune.is_some() };
        let seeds = Seeds::of(&seeds);
        let agent_cfg = AgentConfig {
            seed: seeds.run(0),
            run_seeds: matches!(seeds, Seeds::Each(_)).then(|| seeds.first_n(cfg.runs)),
            ..cfg.agent_config(&spec)?
        };
        // Runs side by side share one agent: each run's own networks' settings must be its.
        for (p, run) in runs.iter().enumerate() {
            if agent_cfg.for_run(p) != run.cfg.agent_config(&spec)? {
                return Err(Error::Config(format!(
                    "the run of seed {} needs networks made otherwise (--learner, --init, --disc-input, --disc-features or --rules) than the runs beside it",
                    run.cfg.seed
                )));
            }
        }
        let mut agent = Agent::new(&be, agent_cfg);
        for (p, run) in runs.iter().enumerate() {
            if let Some(ft) = &run.cfg.finetune {
                source::start_from(&be, &mut agent, p, ft)?;
            }
        }
        let replay = Replay::new(&be, layout, cfg.buffer_size, cfg.runs, seeds)?.drawing(cfg.replay_draw());
        let skills = Skills::new(&be, runs.iter().map(RunState::skill_count).collect());
        Ok(Self {
            cfg: cfg.clone(),
            be,
            agent,
            runs,
            venv,
            replay,
            layout,
            skills,
            env_steps: 0,
            update_budget: 0.0,
            last_stats: None,
            staged: (0..cfg.runs).map(|_| Staged { from: 0, rows: Vec::new() }).collect(),
            saved_added: vec![0; cfg.runs],
            replay_sums: (0..cfg.runs).map(|_| ReplaySum::new(cfg.buffer_size)).collect(),
            pending: (0..cfg.runs).map(|_| RunIteration::default()).collect(),
        })
    }

    /// The run in `dir` as its latest checkpoint left it, to go on with settings `cfg` (the
    /// run's own, `--episodes` perhaps raised). Its copies replay their episodes in flight, its
    /// replay buffer is read back from `replay.bin`.
    pub fn resume(cfg: &TrainConfig, be: B, dir: &std::path::Path) -> Result<(Self, ResumeState)> {
        let cfg = &cfg.in_force();
        // A grid's run may count --env-threads for the copies of its whole pass.
        cfg.validate_in(Pool::Unknown)?;
        let loaded = checkpoint::load_with(&be, dir, &["envs.actions"])?;
        let bad =
            |why: String| Error::Checkpoint(format!("the checkpoint in {} cannot be resumed: {why}", dir.display()));
        let resume = loaded
            .state
            .resume
            .clone()
            .ok_or_else(|| bad("it was written by an earlier version, which saved no resume state".into()))?;
        let run = RunState::restored(cfg.clone(), resume.run.clone()).map_err(bad)?;
        let threads = if cfg.env_threads == 0 { crate::cores() } else { cfg.env_threads.min(cfg.envs) };
        let mut venv =
            VecEnv::of_runs(cfg.env, cfg.env_options(), &[cfg.seed], cfg.envs, cfg.episode_limit(), threads)?;
        let spec = venv.spec().clone();
        let layout = Layout { obs_dim: spec.obs_dim(), act_dim: spec.act_dim(), reward: cfg.finetune.is_some() };
        if loaded.agent.cfg != cfg.agent_config(&spec)? {
            return Err(bad("its networks were made with other settings than the run's".into()));
        }
        let (shape, actions) = &loaded.extras["envs.actions"];
        let fits = shape.len() == 3
            && shape[0] == cfg.envs
            && shape[2] == layout.act_dim
            && resume.copy_steps.len() == cfg.envs
            && resume.copy_episodes.len() == cfg.envs
            && resume.copy_steps.iter().all(|&n| n <= shape[1]);
        if !fits {
            return Err(bad(format!("its saved episodes in flight ({shape:?}) do not fit {} copies", cfg.envs)));
        }
        let per_copy = shape[1] * layout.act_dim;
        let states: Vec<CopyState> = (0..cfg.envs)
            .map(|c| CopyState {
                episode: resume.copy_episodes[c],
                actions: actions[c * per_copy..c * per_copy + resume.copy_steps[c] * layout.act_dim].to_vec(),
            })
            .collect();
        venv.restore(&states).map_err(|e| bad(e.to_string()))?;
        let mut replay =
            Replay::new(&be, layout, cfg.buffer_size, 1, Seeds::From(cfg.seed))?.drawing(cfg.replay_draw());
        let added = resume.replay.added;
        let held = added.min(cfg.buffer_size as u64);
        let rows = ReplayFile::new(dir, layout.width()).read(added - held, added)?;
        let replay_sum = ReplaySum::of(cfg.buffer_size, added - held, &rows, layout.width());
        if loaded.state.checksums.get(names::REPLAY).is_some_and(|want| *want != replay_sum.hex()) {
            return Err(bad(format!(
                "replay.bin does not match its checksum in the checkpoint (transitions {}..{added} were damaged or edited)",
                added - held
            )));
        }
        replay.restore(&be, resume.replay, &rows)?;
        let skills = Skills::new(&be, vec![run.skill_count()]);
        let pending =
            RunIteration { rounds: resume.pending_rounds.clone(), increments: resume.pending_increments.clone() };
        let t = Self {
            cfg: cfg.clone(),
            be,
            agent: loaded.agent,
            runs: vec![run],
            venv,
            replay,
            layout,
            skills,
            env_steps: loaded.state.env_steps,
            update_budget: resume.update_budget,
            last_stats: None,
            staged: vec![Staged { from: added, rows: Vec::new() }],
            saved_added: vec![added],
            replay_sums: vec![replay_sum],
            pending: vec![pending],
        };
        Ok((t, resume))
    }

    /// Rounds finished by the run that has finished fewest.
    pub fn rounds(&self) -> usize {
        self.runs.iter().map(|r| r.rounds).min().unwrap_or(0)
    }

    /// A `[P, N, 1]` tensor of skill indices, `skill(p, c)` for copy c of run p.
    fn skill_tensor(&self, copies: usize, skill: impl Fn(usize, usize) -> usize) -> B::Tensor {
        let p = self.runs.len();
        let z: Vec<f32> = (0..p * copies).map(|i| skill(i / copies, i % copies) as f32).collect();
        self.be.upload(&z, [p, copies, 1])
    }

    /// The Diverse2 metric at the copies' current states of each run that follows Diverse2
    /// (`None` for the others): for each copy, the distance of the newest skill's action to
    /// every other active skill's, from one actor pass over runs × skills × copies (each run's
    /// skills padded to the most any run has). Paper rules: mean actions, averaged over the
    /// other n − 1 skills; reference rules: sampled actions, summed over all n skills, the
    /// newest against a second sample of its own (a second pass, one row per copy).
    fn diverse2_step(&self, obs: &[f32]) -> Vec<Option<Vec<f64>>> {
        let (copies, od, ad) = (self.cfg.envs, self.layout.obs_dim, self.layout.act_dim);
        let widest = self.runs.iter().map(|r| r.schedule.n()).max().unwrap_or(1);
        // Each run's observations once per slot, and slot k's skill.
        let inputs = |slots: usize, skill: &dyn Fn(usize, usize) -> usize| {
            let mut rep = Vec::with_capacity(self.runs.len() * slots * copies * od);
            for run_obs in obs.chunks(copies * od) {
                for _ in 0..slots {
                    rep.extend_from_slice(run_obs);
                }
            }
            let obs_t = self.be.upload(&rep, [self.runs.len(), slots * copies, od]);
            (obs_t, self.skill_tensor(slots * copies, |p, i| skill(p, i / copies)))
        };
        // Each kind of action that some run's rules ask for, for every run.
        let follows = |rules: Rules| self.runs.iter().any(|r| r.cfg.method == Method::Diverse2 && r.cfg.rules == rules);
        let mean = follows(Rules::Paper).then(|| {
            let (obs_t, z) = inputs(widest, &|_, k| k);
            self.be.download(&self.agent.act_mean(&self.be, &obs_t, &z))
        });
        let sampled = follows(Rules::Reference).then(|| {
            // Positions for every skill the run could have, then for the second sample, so they
            // depend on nothing else (not on the other runs' skill counts).
            let offset = self.env_steps * ((self.cfg.max_skills + 1) * ad) as u64;
            let (obs_t, z) = inputs(widest, &|_, k| k);
            let all = self.agent.act(&self.be, &obs_t, &z, Stream::Diverse2Noise, offset);
            let (obs_t, z) = inputs(1, &|p, _| self.runs[p].schedule.n() - 1);
            let again_at = offset + (self.cfg.max_skills * copies * ad) as u64;
            let again = self.agent.act(&self.be, &obs_t, &z, Stream::Diverse2Noise, again_at);
            let [all, again]: [Vec<f32>; 2] = self.be.download_all(&[&all, &again]).try_into().expect("two read");
            (all, again)
        });
        self.runs
            .iter()
            .enumerate()
            .map(|(p, run)| {
                if run.cfg.method != Method::Diverse2 {
                    return None;
                }
                let (a, again) = match run.cfg.rules {
                    Rules::Paper => (mean.as_deref(), None),
                    Rules::Reference => (sampled.as_ref().map(|s| &s.0[..]), sampled.as_ref().map(|s| &s.1[..])),
                };
                let a = a.unwrap_or_else(|| unreachable!("drawn above for the runs that follow these rules"));
                let n = run.schedule.n();
                let row = |k: usize, c: usize| {
                    let at = ((p * widest + k) * copies + c) * ad;
                    &a[at..at + ad]
                };
                let again = |c: usize| again.map(|s| &s[(p * copies + c) * ad..(p * copies + c + 1) * ad]);
                Some((0..copies).map(|c| action_spread(run.cfg.rules, n, |k| row(k, c), again(c))).collect())
            })
            .collect()
    }

    /// Step every copy of every run once, store the transitions, run the gradient updates that
    /// are due and close the rounds that ended: observe → act → step the copies → score s' →
    /// store → update → close the rounds.
    /// A value that is not finite (an action from diverged networks, an observation from a
    /// simulation that blew up), or a simulation the physics reset, stops the iteration before
    /// it reaches the environment or the replay buffer.
    pub fn iterate(&mut self) -> Result<Iteration> {
        let obs = self.observe()?;
        let (z_t, actions) = self.act(&obs)?;
        let step = self.step_copies(&actions);
        // The episode of a copy whose physics reset itself goes on from a state the environment
        // never reached: refused before it reaches the replay buffer.
        if let Some(copy) = step.unstable.iter().position(|&u| u) {
            return Err(Error::Diverged(format!(
                "{UNSTABLE} in copy {copy}'s episode ({}: {})",
                self.venv.spec().env.name(),
                iterdiayn_envs::UNSTABLE_WHY
            )));
        }
        let (log_q, hit) = self.score(&step, &z_t);
        self.store(&Seen { obs: &obs, actions: &actions, step: &step, log_q: &log_q, hit: &hit });
        let updates = self.update();
        Ok(self.close_rounds(&step, updates))
    }

    /// Every copy's observation, refused where one is not finite. One that a reset gave (the
    /// copy's episode has no step yet) comes from the start state, not from the networks, and its
    /// refusal starts with [`AT_RESET`], by which the divergence's causes are chosen.
    fn observe(&self) -> Result<Vec<f32>> {
        let obs = self.venv.obs().to_vec();
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            let (copy, copies) = (i / self.layout.obs_dim, self.cfg.envs);
            let at_reset = self.runs[copy / copies].episodes[copy % copies].length == 0;
            return Err(Error::Diverged(match at_reset {
                true => format!("{AT_RESET} is {}", obs[i]),
                false => format!("an observation is {}", obs[i]),
            }));
        }
        Ok(obs)
    }

    /// One batched actor pass and tanh-Gaussian sample for all copies of all runs, each playing
    /// its episode's skill (the skills' tensor beside the actions), and the Diverse2 spread at
    /// these states for the runs that follow it.
    fn act(&mut self, obs: &[f32]) -> Result<(B::Tensor, Vec<f32>)> {
        let (copies, od, ad, runs) = (self.cfg.envs, self.layout.obs_dim, self.layout.act_dim, self.runs.len());
        let obs_t = self.be.upload(obs, [runs, copies, od]);
        let z_t = self.skill_tensor(copies, |p, c| self.runs[p].episodes[c].skill);
        let noise_offset = self.env_steps * ad as u64;
        let actions = self.be.download(&self.agent.act(&self.be, &obs_t, &z_t, Stream::RolloutNoise, noise_offset));
        if let Some(x) = actions.iter().find(|x| !x.is_finite()) {
            return Err(Error::Diverged(format!("an action of the policy is {x}")));
        }
        if self.runs.iter().any(|r| r.cfg.method == Method::Diverse2) {
            let spread = self.diverse2_step(obs);
            for (run, spread) in self.runs.iter_mut().zip(spread) {
                for (ep, d) in run.episodes.iter_mut().zip(spread.into_iter().flatten()) {
                    ep.diverse2 += d;
                }
            }
        }
        Ok((z_t, actions))
    }

    /// Step every copy with its action, scaled to the environment's bounds.
    fn step_copies(&mut self, actions: &[f32]) -> VecStep {
        let scaled = self.venv.spec().scale_actions(actions);
        let step = self.venv.step(&scaled).clone();
        self.env_steps += self.cfg.envs as u64;
        step
    }

    /// Score s' with the discriminator: log q(z|s') and whether its argmax is z, per copy.
    fn score(&self, step: &VecStep, z_t: &B::Tensor) -> (Vec<f32>, Vec<f32>) {
        let next_t = self.be.upload(&step.next_obs, [self.runs.len(), self.cfg.envs, self.layout.obs_dim]);
        let scores = self.agent.discriminate(&self.be, &next_t, z_t, &self.skills);
        let [log_q, hit]: [Vec<f32>; 2] =
            self.be.download_all(&[&scores.0, &scores.1]).try_into().unwrap_or_else(|_| unreachable!("two read"));
        (log_q, hit)
    }

    /// Add the step to each run's episodes and its transitions to the replay buffer.
    fn store(&mut self, seen: &Seen<'_>) {
        let mut rows = Vec::with_capacity(self.runs.len() * self.cfg.envs * self.layout.width());
        for (p, run) in self.runs.iter_mut().enumerate() {
            run.record_step(p, &self.layout, seen, &mut rows);
        }
        self.add_transitions(&rows);
    }

    /// The gradient updates due, `updates_per_step` per environment step once a batch is stored,
    /// in one submission; the reference rules' bookkeeping of their losses. How many ran.
    fn update(&mut self) -> usize {
        let copies = self.cfg.envs;
        self.update_budget += copies as f64 * self.cfg.updates_per_step;
        let mut updates = 0;
        // The reference rules' Diverse1 sums every update's batch of pseudo-rewards at s' (the
        // critics' target's; for every method, as the published code logs it for all), and their
        // running log q averages the updates' −(discriminator loss).
        let reference: Vec<bool> = self.runs.iter().map(|r| r.cfg.rules == Rules::Reference).collect();
        let reads_losses = reference.contains(&true);
        let mut scored = Vec::new();
        while self.update_budget >= 1.0 {
            self.update_budget -= 1.0;
            if self.replay.len() < self.cfg.batch {
                continue;
            }
            let batch = self.replay.sample(&self.be, self.cfg.batch);
            let stats = self.agent.update(&self.be, &batch, &self.skills);
            if reads_losses {
                scored.push(stats.disc_loss.clone());
                scored.push(stats.reward_mean.clone());
            }
            self.last_stats = Some(stats);
            updates += 1;
        }
        // One submission for the iteration's updates.
        self.be.submit();
        if reads_losses {
            // Read back once, after all of them: each update's loss, then its mean reward.
            let read = self.be.download_all(&scored.iter().collect::<Vec<_>>());
            let (losses, means): (Vec<&Vec<f32>>, Vec<&Vec<f32>>) =
                read.chunks(2).map(|pair| (&pair[0], &pair[1])).unzip();
            let batch = self.cfg.batch as f64;
            for (p, run) in self.runs.iter_mut().enumerate().filter(|(p, _)| reference[*p]) {
                // This step's mean −(discriminator loss) over its updates, 0 without one.
                let sum: f64 = losses.iter().map(|loss| -(loss[p] as f64)).sum();
                let log_q = if losses.is_empty() { 0.0 } else { sum / losses.len() as f64 };
                for ep in &mut run.episodes {
                    for mean in &means {
                        ep.update_reward += batch * mean[p] as f64;
                    }
                    ep.update_log_q += log_q;
                }
            }
        }
        updates
    }

    /// Close the rounds that ended in this step, in copy order; a schedule may grow n before
    /// the next episode.
    fn close_rounds(&mut self, step: &VecStep, updates: usize) -> Iteration {
        let copies = self.cfg.envs;
        let mut out = Iteration { runs: Vec::with_capacity(self.runs.len()), updates };
        for (p, run) in self.runs.iter_mut().enumerate() {
            let mut finished = RunIteration::default();
            for c in 0..copies {
                if step.terminated[p * copies + c] || step.truncated[p * copies + c] {
                    run.close_round(c, self.env_steps, &mut finished);
                }
            }
            out.runs.push(finished);
        }
        if out.runs.iter().any(|r| !r.increments.is_empty()) {
            self.skills = Skills::new(&self.be, self.runs.iter().map(RunState::skill_count).collect());
        }
        out
    }

    /// Add `rows` (as many transitions for each run, run by run, made with
    /// [`Layout::push`](crate::replay::Layout::push)) to every run's replay ring, and keep them
    /// for its next checkpoint's `replay.bin` (no more than its ring holds).
    pub fn add_transitions(&mut self, rows: &[f32]) {
        let first = self.replay.position().added;
        self.replay.extend(&self.be, rows);
        let (w, capacity) = (self.layout.width(), self.replay.capacity());
        let per_run = rows.chunks(rows.len() / self.runs.len());
        for ((staged, sum), run_rows) in self.staged.iter_mut().zip(&mut self.replay_sums).zip(per_run) {
            sum.add(first, run_rows, w);
            staged.rows.extend_from_slice(run_rows);
            let held = staged.rows.len() / w;
            if held > 2 * capacity {
                staged.rows.drain(..(held - capacity) * w);
                staged.from += (held - capacity) as u64;
            }
        }
    }

    /// The JSON half of run p's checkpoint as it stands, its run directory's files at `files`.
    pub fn checkpoint_state(&self, p: usize, files: crate::run::FileLengths) -> CheckpointState {
        let run = &self.runs[p];
        let copies = self.cfg.envs;
        let resume = ResumeState {
            run: run.snapshot(),
            copy_episodes: (0..copies).map(|c| self.venv.copy_state(p * copies + c).episode).collect(),
            copy_steps: (0..copies).map(|c| self.venv.elapsed(p * copies + c)).collect(),
            update_budget: self.update_budget,
            replay: self.replay.position(),
            files,
            pending_rounds: self.pending[p].rounds.clone(),
            pending_increments: self.pending[p].increments.clone(),
        };
        CheckpointState {
            format: FORMAT,
            config: run.cfg.clone(),
            agent: self.agent.cfg.for_run(p),
            n_skills: run.schedule.n(),
            // The rounds in metrics.csv: copies ending together may pass --episodes.
            rounds: run.rounds.min(run.cfg.episodes),
            env_steps: self.env_steps,
            updates: self.agent.updates,
            adam_steps: [
                self.agent.actor_opt.t,
                self.agent.critic_opt.t,
                self.agent.disc_opt.t,
                self.agent.alpha_opt.t,
            ],
            resume: Some(resume),
            layout: checkpoint::LAYOUT.into(),
            checksums: [(names::REPLAY.to_string(), self.replay_sums[p].hex())].into(),
        }
    }

    /// Write run p's checkpoint into its directory, then `event` into its log, and flush both.
    /// The rounds written so far reach the disk first, so a run stopped at any moment never has
    /// a checkpoint that counts rounds its `metrics.csv` lacks; the replay file's new rows come
    /// next, and the weights with the state last, in one rename.
    pub fn save_checkpoint(&mut self, p: usize, dir: &mut RunDir, event: &serde_json::Value) -> Result<()> {
        dir.flush()?;
        let files = dir.lengths();
        let staged = &self.staged[p];
        let replay = ReplayFile::new(&dir.path, self.layout.width());
        replay.save(self.saved_added[p], staged.from, &staged.rows, self.replay.capacity())?;
        // Each copy's actions of its episode in flight, padded to the longest.
        let copies = self.cfg.envs;
        let ad = self.layout.act_dim;
        let states: Vec<CopyState> = (0..copies).map(|c| self.venv.copy_state(p * copies + c)).collect();
        let longest = states.iter().map(|s| s.actions.len() / ad).max().unwrap_or(0);
        let mut actions = vec![0.0; copies * longest * ad];
        for (c, s) in states.iter().enumerate() {
            actions[c * longest * ad..c * longest * ad + s.actions.len()].copy_from_slice(&s.actions);
        }
        let extras = [Extra { name: "envs.actions", shape: vec![copies, longest, ad], data: &actions }];
        checkpoint::save(&self.be, &self.agent, p, &self.checkpoint_state(p, files), &extras, &dir.path)?;
        let added = self.replay.position().added;
        self.staged[p] = Staged { from: added, rows: Vec::new() };
        self.saved_added[p] = added;
        dir.log(event)?;
        dir.flush()
    }

    /// Each run's latest losses, read back in one go, with the batch's mean pseudo-reward and
    /// α now; none before the first update.
    fn read_stats(&self) -> Option<Losses> {
        let s = self.last_stats.as_ref()?;
        let [critic, actor, disc, reward, log_alpha] = &self.be.download_all(&[
            &s.critic_loss,
            &s.actor_loss,
            &s.disc_loss,
            &s.reward_mean,
            &self.agent.log_alpha,
        ])[..] else {
            unreachable!("five read")
        };
        let wide = |v: &[f32]| v.iter().map(|&x| x as f64).collect();
        Some(Losses {
            critic: wide(critic),
            actor: wide(actor),
            disc: wide(disc),
            reward: wide(reward),
            alpha: log_alpha.iter().map(|&x| x.exp() as f64).collect(),
        })
    }

    /// Run p's latest losses as a log.jsonl object.
    fn log_line(&self, p: usize, stats: Option<&Losses>, sps: f64, recent_return: Option<f64>) -> serde_json::Value {
        let run = &self.runs[p];
        let mut v = json!({
            "env_steps": self.env_steps,
            "rounds": run.rounds,
            "updates": self.agent.updates,
            "charts/n_skills": run.schedule.n(),
            "charts/sps": sps,
        });
        if let Some(r) = recent_return {
            v["charts/episodic_return"] = json!(r);
        }
        for (tag, _, values) in stats.iter().flat_map(|s| s.each()) {
            v[tag] = json!(values[p]);
        }
        v
    }
}
