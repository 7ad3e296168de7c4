//! Evaluating trained skills on fresh episodes.

use iterdiayn_envs::VecEnv;

use crate::algo::{Agent, SkillCount};
use crate::backend::Backend;
use crate::coverage::Cells;
use crate::error::Result;
use crate::rng::Stream;

/// What fresh episodes of one skill showed.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillEval {
    /// The skill.
    pub skill: usize,
    /// Each episode's environment return.
    pub returns: Vec<f64>,
    /// Fraction of all its steps where the discriminator's argmax was this skill.
    pub disc_accuracy: f64,
    /// Mean of each observation value over the visited states s'.
    pub mean_obs: Vec<f64>,
    /// The 1 m ground cells its episodes stood in after each step.
    pub cells: Cells,
}

impl SkillEval {
    /// The mean return over the episodes.
    pub fn mean_return(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len() as f64
    }
}

/// How to act during evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// tanh(μ): the skill's mean action.
    Mean,
    /// Sampled actions, as in training.
    Sampled,
}

/// Run `episodes` fresh episodes of each of `skills` skills on `env` (all copies at once, one
/// batched actor pass per step) and score them with the discriminator.
#[allow(clippy::too_many_arguments)]
pub fn evaluate<B: Backend>(
    be: &B,
    agent: &Agent<B>,
    env: iterdiayn_envs::EnvId,
    options: iterdiayn_envs::EnvOptions,
    max_episode_steps: Option<usize>,
    skills: SkillCount,
    episodes: usize,
    policy: Policy,
    seed: u64,
) -> Result<Vec<SkillEval>> {
    let n = skills.active;
    let copies = n * episodes;
    let mut venv = VecEnv::of_runs(env, options, &[seed], copies, max_episode_steps, crate::cores())?;
    let (od, ad) = (venv.spec().obs_dim(), venv.spec().act_dim());
    let skill_of = |c: usize| c / episodes;
    let z: Vec<f32> = (0..copies).map(|c| skill_of(c) as f32).collect();
    let z_t = be.upload(&z, [1, copies, 1]);
    let table = skills.for_runs(be, 1);
    let mut returns = vec![0.0f64; copies];
    let mut running = vec![true; copies];
    let mut hits = vec![0.0f64; n];
    let mut steps = vec![0.0f64; n];
    let mut obs_sum = vec![vec![0.0f64; od]; n];
    let mut cells = vec![Cells::new(); n];
    let mut t = 0u64;
    while running.iter().any(|&r| r) {
        let obs_t = be.upload(venv.obs(), [1, copies, od]);
        let a = match policy {
            Policy::Mean => agent.act_mean(be, &obs_t, &z_t),
            Policy::Sampled => agent.act(be, &obs_t, &z_t, Stream::RolloutNoise, t * (copies * ad) as u64),
        };
        let a = be.download(&a);
        let scaled = venv.spec().scale_actions(&a);
        let step = venv.step(&scaled).clone();
        let next_t = be.upload(&step.next_obs, [1, copies, od]);
        let (_, hit) = agent.discriminate(be, &next_t, &z_t, &table);
        let hit = be.download(&hit);
        for c in 0..copies {
            if !running[c] {
                continue;
            }
            let k = skill_of(c);
            returns[c] += step.reward[c];
            hits[k] += hit[c] as f64;
            steps[k] += 1.0;
            cells[k].visit(step.position[c]);
            for (s, &x) in obs_sum[k].iter_mut().zip(&step.next_obs[c * od..(c + 1) * od]) {
                *s += x as f64;
            }
            if step.terminated[c] || step.truncated[c] {
                running[c] = false;
            }
        }
        t += 1;
    }
    Ok(cells
        .into_iter()
        .enumerate()
        .map(|(k, cells)| SkillEval {
            skill: k,
            returns: returns[k * episodes..(k + 1) * episodes].to_vec(),
            disc_accuracy: hits[k] / steps[k],
            mean_obs: obs_sum[k].iter().map(|s| s / steps[k]).collect(),
            cells,
        })
        .collect())
}
