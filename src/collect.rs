//! Experience from the environment copies: the skill each copy's episode plays (z ~ p(z) at its
//! start), the per-step scores of s' (log q(z|s'), the discriminator's hit, Diverse1's r_z),
//! Diverse2's spread of the skills' actions, the transitions for the replay buffer, and each
//! finished episode closed as a round for the run's schedule and its metrics.

use iterdiayn_envs::VecStep;

use crate::algo::SkillCount;
use crate::config::{Method, Rules, TrainConfig};
use crate::coverage::Cells;
use crate::replay::Layout;
use crate::rng::{self, RngKey, Stream};
use crate::run::snapshot::{Episode, RunSnapshot};
use crate::run::Round;
use crate::schedule::{Increment, RoundRecord, Schedule};

/// One of the runs a trainer trains side by side: its skill schedule and its episodes. Run p
/// has seed `cfg.seed + p` and is the run that seed alone would give.
pub struct RunState {
    /// The run's settings (its own seed, one run).
    pub cfg: TrainConfig,
    /// The skill schedule.
    pub schedule: Schedule,
    pub(crate) episodes: Vec<Episode>,
    /// Rounds finished.
    pub rounds: usize,
    skills_drawn: u64,
    max_returns: Vec<Option<f64>>,
    running_log_q: f64,
    /// Increments made before the first round closed (reference rules, R ≤ 1), reported with
    /// the first round.
    unreported: Vec<Increment>,
    /// Whether a transition cut by the step limit is stored as done ([`TrainConfig::cut_is_done`]).
    cut_is_done: bool,
    /// The ground cells the run's copies have stood in after a step.
    coverage: Cells,
}

/// The weight of the last running log q in the next (the published code's 0.99).
const RUNNING_LOG_Q_KEEP: f64 = 0.99;

impl RunState {
    pub(crate) fn new(cfg: TrainConfig) -> Self {
        let mut schedule = Schedule::new(cfg.schedule_config());
        let unreported = schedule.before_first_episode().into_iter().collect();
        let mut run = Self {
            schedule,
            episodes: Vec::new(),
            rounds: 0,
            skills_drawn: 0,
            max_returns: vec![None; cfg.max_skills],
            running_log_q: 0.0,
            unreported,
            cut_is_done: cfg.cut_is_done(),
            coverage: Cells::new(),
            cfg,
        };
        run.episodes = (0..run.cfg.envs).map(|_| run.new_episode()).collect();
        run
    }

    /// The next episode's skill, z ~ p(z) = 1/n, from the skill stream in start order; a
    /// fine-tune's skill in every episode of a fine-tune.
    fn new_episode(&mut self) -> Episode {
        let n = self.schedule.n();
        let drawn = rng::below(RngKey::new(self.cfg.seed, Stream::Skill), self.skills_drawn, n as u32) as usize;
        let skill = self.cfg.finetune.as_ref().map_or(drawn, |f| f.skill);
        self.skills_drawn += 1;
        Episode { skill, n_skills: n, ..Episode::default() }
    }

    /// What the run's future depends on, besides its networks, replay buffer and copies.
    pub fn snapshot(&self) -> RunSnapshot {
        RunSnapshot {
            schedule: self.schedule.clone(),
            episodes: self.episodes.clone(),
            rounds: self.rounds,
            skills_drawn: self.skills_drawn,
            max_returns: self.max_returns.clone(),
            running_log_q: self.running_log_q,
            unreported: self.unreported.clone(),
            coverage: self.coverage.clone(),
        }
    }

    /// The run of `cfg` as `snap` left it; an error when the snapshot does not fit `cfg`.
    pub(crate) fn restored(cfg: TrainConfig, snap: RunSnapshot) -> Result<Self, String> {
        if snap.episodes.len() != cfg.envs || snap.max_returns.len() != cfg.max_skills {
            return Err(format!(
                "it holds {} episodes in flight and {} skills' returns where the run has {} copies and {} skills",
                snap.episodes.len(),
                snap.max_returns.len(),
                cfg.envs,
                cfg.max_skills
            ));
        }
        if snap.schedule != Schedule::new(cfg.schedule_config()).with_progress_of(&snap.schedule) {
            return Err("its skill schedule was set up with other settings than the run's".into());
        }
        let n = snap.schedule.n();
        if let Some(ep) = snap.episodes.iter().find(|ep| ep.skill >= n || ep.n_skills > n) {
            return Err(format!("an episode in flight plays skill {} of {n}", ep.skill));
        }
        let RunSnapshot {
            mut schedule,
            episodes,
            rounds,
            skills_drawn,
            max_returns,
            running_log_q,
            mut unreported,
            coverage,
        } = snap;
        // A run that goes on past the round it stopped at makes the check it kept there; its new
        // n applies to the episodes started from now on.
        if cfg.episodes > rounds {
            unreported.extend(schedule.check_deferred());
        }
        let cut_is_done = cfg.cut_is_done();
        Ok(Self {
            cfg,
            schedule,
            episodes,
            rounds,
            skills_drawn,
            max_returns,
            running_log_q,
            unreported,
            cut_is_done,
            coverage,
        })
    }

    /// The skills in play now, and the softmax's width under the run's rules.
    pub fn skill_count(&self) -> SkillCount {
        self.cfg.skill_count(self.schedule.n())
    }

    /// Close the round copy `copy` just finished, at `env_steps`: record it, let the schedule
    /// see it, and start the copy's next episode.
    pub(crate) fn close_round(&mut self, copy: usize, env_steps: u64, out: &mut RunIteration) {
        out.increments.append(&mut self.unreported);
        let ep = std::mem::take(&mut self.episodes[copy]);
        self.rounds += 1;
        let best = &mut self.max_returns[ep.skill];
        *best = Some(best.map_or(ep.env_return, |b| b.max(ep.env_return)));
        let len = ep.length as f64;
        let diverse1 = match self.cfg.rules {
            Rules::Paper => ep.pseudo_reward,
            Rules::Reference => ep.update_reward,
        };
        // The published code starts its average at the first round's value (and again whenever
        // the average is exactly 0).
        let log_q_now = ep.update_log_q / len;
        self.running_log_q = if self.running_log_q == 0.0 {
            log_q_now
        } else {
            RUNNING_LOG_Q_KEEP * self.running_log_q + (1.0 - RUNNING_LOG_Q_KEEP) * log_q_now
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
            running_log_q: (self.cfg.rules == Rules::Reference).then_some(self.running_log_q),
            env_steps,
            coverage: self.coverage.count(),
            max_returns: self.max_returns.clone(),
        };
        let record = RoundRecord {
            episode: round.episode,
            env_return: round.env_return,
            diverse1: round.diverse1,
            diverse2: round.diverse2.unwrap_or(0.0),
        };
        // The last round's check would set n for an episode that is never played.
        let last = self.rounds >= self.cfg.episodes;
        let inc = if last { self.schedule.observe_last(&record) } else { self.schedule.observe(&record) };
        if let Some(inc) = inc {
            out.increments.push(inc);
        }
        out.rounds.push(round);
        self.episodes[copy] = self.new_episode();
    }
}

/// What the copies of all runs saw in one step: the observations acted on, the actions, the step's
/// outcome, and the discriminator's log q(z|s') and argmax hits of s', each `[runs × copies]`.
pub(crate) struct Seen<'a> {
    pub obs: &'a [f32],
    pub actions: &'a [f32],
    pub step: &'a VecStep,
    pub log_q: &'a [f32],
    pub hit: &'a [f32],
}

impl RunState {
    /// Add run `p`'s share of one step to its episodes' sums and its transitions to `rows`.
    pub(crate) fn record_step(&mut self, p: usize, layout: &Layout, seen: &Seen<'_>, rows: &mut Vec<f32>) {
        let (copies, od, ad) = (self.cfg.envs, layout.obs_dim, layout.act_dim);
        // Diverse1's r_z = log q(z|s') − log p(z), p(z) = 1/n.
        let log_p = -self.skill_count().neg_log_p();
        let step = seen.step;
        let cut_is_done = self.cut_is_done;
        for c in 0..copies {
            let (ep, i) = (&mut self.episodes[c], p * copies + c);
            ep.env_return += step.reward[i];
            ep.length += 1;
            ep.log_q += seen.log_q[i] as f64;
            ep.hits += seen.hit[i] as f64;
            ep.pseudo_reward += seen.log_q[i] as f64 - log_p;
            let (s, a, s2) = (
                &seen.obs[i * od..(i + 1) * od],
                &seen.actions[i * ad..(i + 1) * ad],
                &step.next_obs[i * od..(i + 1) * od],
            );
            // Bootstrapping stops at termination, and at the step limit when it counts as done.
            let done = step.terminated[i] || (step.truncated[i] && cut_is_done);
            layout.push(rows, s, a, s2, ep.skill, done, step.reward[i] as f32);
            self.coverage.visit(step.position[i]);
        }
    }
}

/// What one iteration finished in one run.
#[derive(Default)]
pub struct RunIteration {
    /// Rounds that ended, in copy order.
    pub rounds: Vec<Round>,
    /// Increments the schedule made at those rounds.
    pub increments: Vec<Increment>,
}

/// Diverse2 at one state, from the actions `action(k)` of its `n` skills: the distance of the
/// newest skill's action to the others', averaged over the other n − 1 (paper rules) or summed
/// over all n (reference rules), the newest against `newest_again`, a second, independent
/// sample of its action (as the published code draws a fresh action for every skill).
pub(crate) fn action_spread<'a>(
    rules: Rules,
    n: usize,
    action: impl Fn(usize) -> &'a [f32],
    newest_again: Option<&[f32]>,
) -> f64 {
    let newest = action(n - 1);
    let distance = |a: &[f32]| a.iter().zip(newest).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>().sqrt();
    let others: f64 = (0..n - 1).map(|k| distance(action(k))).sum();
    match rules {
        Rules::Paper => others / (n - 1) as f64,
        Rules::Reference => others + distance(newest_again.expect("a second sample of the newest skill's action")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three skills' actions at one state, the newest (skill 2) at (0, 0), and a second sample
    /// of the newest at (0, 1): distances 5 and 1 from the others, 1 from its second sample.
    #[test]
    fn the_spread_of_the_skills_actions_is_each_rules() {
        let actions: [&[f32]; 3] = [&[3.0, 4.0], &[1.0, 0.0], &[0.0, 0.0]];
        let again: &[f32] = &[0.0, 1.0];
        assert_eq!(action_spread(Rules::Paper, 3, |k| actions[k], None), (5.0 + 1.0) / 2.0);
        // The published code sums over all n skills, its newest against a fresh sample of itself.
        assert_eq!(action_spread(Rules::Reference, 3, |k| actions[k], Some(again)), 5.0 + 1.0 + 1.0);
    }
}
