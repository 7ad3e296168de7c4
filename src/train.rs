//! The training loop: N environment copies, one batched actor pass per step, G gradient updates
//! per iteration, and the skill schedule at each finished round.

use std::time::Instant;

use iterdiayn_envs::VecEnv;
use serde_json::json;

use crate::algo::sac_diayn::{SkillCount, Skills};
use crate::algo::{Agent, AgentConfig, UpdateStats};
use crate::backend::Backend;
use crate::config::{Method, Rules, TrainConfig};
use crate::error::Result;
use crate::replay::{Layout, Replay};
use crate::rng::{self, RngKey, Stream};
use crate::run::checkpoint::{self, CheckpointState, FORMAT};
use crate::run::progress::Progress;
use crate::run::{Round, RunDir};
use crate::schedule::{Increment, RoundRecord, Schedule, ScheduleConfig};

/// Per-copy sums over the episode in progress.
#[derive(Debug, Clone, Default)]
struct Episode {
    skill: usize,
    n_skills: usize,
    env_return: f64,
    length: usize,
    log_q: f64,
    hits: f64,
    pseudo_reward: f64,
    update_reward: f64,
    diverse2: f64,
}

/// Everything a training run holds between iterations.
pub struct Trainer<B: Backend> {
    /// The settings.
    pub cfg: TrainConfig,
    /// The device.
    pub be: B,
    /// The networks.
    pub agent: Agent<B>,
    /// The copies.
    pub venv: VecEnv,
    /// The replay buffer.
    pub replay: Replay<B>,
    /// The skill schedule.
    pub schedule: Schedule,
    layout: Layout,
    episodes: Vec<Episode>,
    /// Rounds finished.
    pub rounds: usize,
    skills_drawn: u64,
    /// Environment steps over all copies.
    pub env_steps: u64,
    update_budget: f64,
    max_returns: Vec<Option<f64>>,
    /// The stats of the latest update, read back only when logged.
    pub last_stats: Option<UpdateStats<B::Tensor>>,
}

/// What one iteration finished.
pub struct Iteration {
    /// Rounds that ended, in copy order.
    pub rounds: Vec<Round>,
    /// Increments the schedule made at those rounds.
    pub increments: Vec<Increment>,
    /// Gradient updates done.
    pub updates: usize,
}

impl<B: Backend> Trainer<B> {
    /// A fresh run: copies reset, networks initialised, replay empty, first skills drawn.
    pub fn new(cfg: &TrainConfig, be: B) -> Result<Self> {
        cfg.validate()?;
        let threads = if cfg.env_threads == 0 { crate::cores() } else { cfg.env_threads };
        let venv =
            VecEnv::with_options(&cfg.env, cfg.env_options(), cfg.envs, cfg.max_episode_steps, threads, cfg.seed)?;
        let spec = venv.spec().clone();
        let layout = Layout { obs_dim: spec.obs_dim(), act_dim: spec.act_dim() };
        let agent = Agent::new(
            &be,
            AgentConfig {
                obs_dim: layout.obs_dim,
                act_dim: layout.act_dim,
                max_skills: cfg.max_skills,
                hidden: cfg.hidden,
                lr: cfg.lr as f32,
                gamma: cfg.gamma as f32,
                tau: cfg.tau as f32,
                alpha: cfg.alpha as f32,
                auto_alpha: cfg.auto_alpha,
                runs: 1,
                seed: cfg.seed,
            },
        );
        let replay = Replay::new(&be, layout, cfg.buffer_size, 1, cfg.seed)?;
        let schedule = Schedule::new(ScheduleConfig::from_train(cfg));
        let mut t = Self {
            cfg: cfg.clone(),
            be,
            agent,
            venv,
            replay,
            schedule,
            layout,
            episodes: Vec::new(),
            rounds: 0,
            skills_drawn: 0,
            env_steps: 0,
            update_budget: 0.0,
            max_returns: vec![None; cfg.max_skills],
            last_stats: None,
        };
        t.episodes = (0..cfg.envs).map(|_| t.new_episode()).collect();
        Ok(t)
    }

    /// The next episode's skill, z ~ p(z) = 1/n, from the skill stream in start order.
    fn new_episode(&mut self) -> Episode {
        let n = self.schedule.n();
        let skill = rng::below(RngKey::new(self.cfg.seed, Stream::Skill), self.skills_drawn, n as u32) as usize;
        self.skills_drawn += 1;
        Episode { skill, n_skills: n, ..Episode::default() }
    }

    /// The skills in play now, and the softmax's width under the run's rules.
    pub fn skill_count(&self) -> SkillCount {
        let active = self.schedule.n();
        let softmax = match self.cfg.rules {
            Rules::Paper => active,
            Rules::Reference => self.cfg.max_skills,
        };
        SkillCount { active, softmax }
    }

    /// The copies' current skills as a `[1, N, 1]` tensor.
    fn skill_tensor(&self, skills: impl Iterator<Item = usize>) -> B::Tensor {
        let z: Vec<f32> = skills.map(|k| k as f32).collect();
        let n = z.len();
        self.be.upload(&z, [1, n, 1])
    }

    /// The Diverse2 metric at the copies' current states: for each copy, the distance of the
    /// newest skill's action to every other active skill's, from one actor pass over
    /// copies × skills. Paper rules: mean actions, averaged over the other n − 1 skills;
    /// reference rules: sampled actions, summed over all n skills.
    fn diverse2_step(&self, obs: &[f32]) -> Vec<f64> {
        let (n, copies, od, ad) = (self.schedule.n(), self.cfg.envs, self.layout.obs_dim, self.layout.act_dim);
        let mut rep = Vec::with_capacity(n * copies * od);
        for _ in 0..n {
            rep.extend_from_slice(obs);
        }
        let obs_t = self.be.upload(&rep, [1, n * copies, od]);
        let z = self.skill_tensor((0..n).flat_map(|k| std::iter::repeat_n(k, copies)));
        let actions = match self.cfg.rules {
            Rules::Paper => self.agent.act_mean(&self.be, &obs_t, &z),
            Rules::Reference => {
                let offset = self.env_steps * (n * ad) as u64;
                self.agent.act(&self.be, &obs_t, &z, Stream::Diverse2Noise, offset)
            }
        };
        let a = self.be.download(&actions);
        let row = |k: usize, c: usize| &a[(k * copies + c) * ad..(k * copies + c + 1) * ad];
        (0..copies)
            .map(|c| {
                let newest = row(n - 1, c);
                let others = match self.cfg.rules {
                    Rules::Paper => 0..n - 1,
                    Rules::Reference => 0..n,
                };
                let total: f64 = others
                    .map(|k| row(k, c).iter().zip(newest).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>().sqrt())
                    .sum();
                match self.cfg.rules {
                    Rules::Paper => total / (n - 1) as f64,
                    Rules::Reference => total,
                }
            })
            .collect()
    }

    /// Step every copy once, store the transitions, run the gradient updates that are due and
    /// close the rounds that ended.
    pub fn iterate(&mut self) -> Iteration {
        let (copies, od, ad) = (self.cfg.envs, self.layout.obs_dim, self.layout.act_dim);
        let obs = self.venv.obs().to_vec();
        let obs_t = self.be.upload(&obs, [1, copies, od]);
        let z_t = self.skill_tensor(self.episodes.iter().map(|e| e.skill));

        // Act: one batched actor pass and tanh-Gaussian sample for all copies.
        let noise_offset = self.env_steps * ad as u64;
        let actions = self.be.download(&self.agent.act(&self.be, &obs_t, &z_t, Stream::RolloutNoise, noise_offset));
        if self.cfg.method == Method::Diverse2 {
            let spread = self.diverse2_step(&obs);
            for (ep, d) in self.episodes.iter_mut().zip(spread) {
                ep.diverse2 += d;
            }
        }
        let scaled = self.venv.spec().scale_actions(&actions);
        let step = self.venv.step(&scaled).clone();
        self.env_steps += copies as u64;

        // Score s' with the discriminator: log q(z|s'), its argmax, and Diverse1's r_z.
        let skills = Skills::new(&self.be, vec![self.skill_count()]);
        let next_t = self.be.upload(&step.next_obs, [1, copies, od]);
        let scores = self.agent.discriminate(&self.be, &next_t, &z_t, &skills);
        let [log_q, hit] = &self.be.download_all(&[&scores.0, &scores.1])[..] else { unreachable!("two read") };
        let log_p = -(skills.counts[0].active as f64).ln();

        let mut rows = Vec::with_capacity(copies * self.layout.width());
        for c in 0..copies {
            let ep = &mut self.episodes[c];
            ep.env_return += step.reward[c];
            ep.length += 1;
            ep.log_q += log_q[c] as f64;
            ep.hits += hit[c] as f64;
            ep.pseudo_reward += log_q[c] as f64 - log_p;
            let (s, a, s2) =
                (&obs[c * od..(c + 1) * od], &actions[c * ad..(c + 1) * ad], &step.next_obs[c * od..(c + 1) * od]);
            // Bootstrapping stops at termination only; truncation keeps the target's tail.
            self.layout.push(&mut rows, s, a, s2, ep.skill, step.terminated[c]);
        }
        self.replay.extend(&self.be, &rows);

        // Gradient updates: `updates_per_step` per environment step, once a batch is stored.
        self.update_budget += copies as f64 * self.cfg.updates_per_step;
        let mut updates = 0;
        while self.update_budget >= 1.0 {
            self.update_budget -= 1.0;
            if self.replay.len() < self.cfg.batch {
                continue;
            }
            let batch = self.replay.sample(&self.be, self.cfg.batch);
            let stats = self.agent.update(&self.be, &batch, &skills);
            if self.cfg.method == Method::Diverse1 && self.cfg.rules == Rules::Reference {
                // The published code's Diverse1 sums the sampled batches' pseudo-rewards.
                let r = self.be.download(&stats.pseudo_reward)[0] as f64;
                for ep in &mut self.episodes {
                    ep.update_reward += r;
                }
            }
            self.last_stats = Some(stats);
            updates += 1;
        }
        // One submission for the iteration's updates.
        self.be.submit();

        // Close finished rounds in copy order; the schedule may grow n before the next episode.
        let mut out = Iteration { rounds: Vec::new(), increments: Vec::new(), updates };
        for c in 0..copies {
            if !(step.terminated[c] || step.truncated[c]) {
                continue;
            }
            let next = self.new_episode_after_round(c, &mut out);
            self.episodes[c] = next;
        }
        out
    }

    fn new_episode_after_round(&mut self, copy: usize, out: &mut Iteration) -> Episode {
        let ep = std::mem::take(&mut self.episodes[copy]);
        self.rounds += 1;
        let best = &mut self.max_returns[ep.skill];
        *best = Some(best.map_or(ep.env_return, |b| b.max(ep.env_return)));
        let len = ep.length as f64;
        let diverse1 = match self.cfg.rules {
            Rules::Paper => ep.pseudo_reward,
            Rules::Reference => ep.update_reward,
        };
        let round = Round {
            episode: self.rounds,
            copy,
            skill: ep.skill,
            n_skills: ep.n_skills,
            env_return: ep.env_return,
            length: ep.length,
            log_q: ep.log_q / len,
            disc_accuracy: ep.hits / len,
            diverse1,
            diverse2: (self.cfg.method == Method::Diverse2).then(|| ep.diverse2 / len),
            env_steps: self.env_steps,
            max_returns: self.max_returns.clone(),
        };
        let record = RoundRecord {
            episode: round.episode,
            env_return: round.env_return,
            diverse1: round.diverse1,
            diverse2: round.diverse2.unwrap_or(0.0),
        };
        if let Some(inc) = self.schedule.observe(&record) {
            out.increments.push(inc);
        }
        out.rounds.push(round);
        self.new_episode()
    }

    /// The JSON half of a checkpoint of the run as it stands.
    pub fn checkpoint_state(&self) -> CheckpointState {
        CheckpointState {
            format: FORMAT,
            config: self.cfg.clone(),
            agent: self.agent.cfg.clone(),
            n_skills: self.schedule.n(),
            rounds: self.rounds,
            env_steps: self.env_steps,
            updates: self.agent.updates,
            adam_steps: [
                self.agent.actor_opt.t,
                self.agent.critic_opt.t,
                self.agent.disc_opt.t,
                self.agent.alpha_opt.t,
            ],
        }
    }

    /// The latest update's losses as a log.jsonl object.
    fn log_line(&self, sps: f64, recent_return: Option<f64>) -> serde_json::Value {
        let read = |t: &B::Tensor| self.be.download(t)[0] as f64;
        let mut v = json!({
            "env_steps": self.env_steps,
            "rounds": self.rounds,
            "updates": self.agent.updates,
            "charts/n_skills": self.schedule.n(),
            "charts/sps": sps,
        });
        if let Some(r) = recent_return {
            v["charts/episodic_return"] = json!(r);
        }
        if let Some(s) = &self.last_stats {
            v["losses/critic"] = json!(read(&s.critic_loss));
            v["losses/actor"] = json!(read(&s.actor_loss));
            v["losses/discriminator"] = json!(read(&s.disc_loss));
            v["charts/pseudo_reward"] = json!(read(&s.pseudo_reward));
            v["charts/alpha"] = json!(read(&s.alpha));
        }
        v
    }
}

/// Train until `cfg.episodes` rounds have finished, writing every output into `run`.
pub fn train<B: Backend>(cfg: &TrainConfig, be: B, run: &mut RunDir) -> Result<Trainer<B>> {
    let mut t = Trainer::new(cfg, be)?;
    let mut progress = Progress::new(cfg.episodes);
    progress.println(&format!(
        "training on {} with {} copies; run directory {}",
        t.be.name(),
        cfg.envs,
        run.path.display()
    ));
    run.log(
        &json!({ "event": "start", "device": t.be.name(), "env": cfg.env, "envs": cfg.envs, "method": cfg.method }),
    )?;
    let start = Instant::now();
    let (mut last_log_steps, mut last_log_time) = (0u64, Instant::now());
    let mut recent: Vec<f64> = Vec::new();
    while t.rounds < cfg.episodes {
        let it = t.iterate();
        for r in &it.rounds {
            if r.episode <= cfg.episodes {
                run.round(r)?;
                recent.push(r.env_return);
            }
        }
        for inc in &it.increments {
            if inc.episode <= cfg.episodes {
                run.increment(inc)?;
                progress.println(&format!("round {}: skills {} -> {}", inc.episode, inc.from, inc.to));
            }
        }
        if t.env_steps - last_log_steps >= cfg.log_every as u64 || t.rounds >= cfg.episodes {
            let sps = (t.env_steps - last_log_steps) as f64 / last_log_time.elapsed().as_secs_f64().max(1e-9);
            let mean = (!recent.is_empty()).then(|| recent.iter().sum::<f64>() / recent.len() as f64);
            let mut line = t.log_line(sps, mean);
            line["time_s"] = json!(start.elapsed().as_secs_f64());
            run.log(&line)?;
            run.flush()?;
            let status = format!("n={} return={:.2} sps={:.0}", t.schedule.n(), mean.unwrap_or(f64::NAN), sps);
            progress.update(t.rounds.min(cfg.episodes), &status);
            recent.clear();
            (last_log_steps, last_log_time) = (t.env_steps, Instant::now());
        }
    }
    progress.finish();
    checkpoint::save(&t.be, &t.agent, &t.checkpoint_state(), &run.path)?;
    run.log(&json!({ "event": "end", "rounds": cfg.episodes, "env_steps": t.env_steps, "time_s": start.elapsed().as_secs_f64() }))?;
    run.flush()?;
    Ok(t)
}
