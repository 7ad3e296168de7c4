//! An agent and a replay buffer of random transitions at given sizes, for tests (and the burn
//! benchmark) that need an update's inputs without training first.

use iterdiayn_gpu::algo::{Agent, AgentConfig};
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::replay::{Layout, Replay};
use iterdiayn_gpu::rng::{self, RngKey, Stream};

/// The paper's settings (Adam at 3e-4, γ = 0.99, τ = 0.005, α = 0.1 fixed) at the given sizes.
pub fn agent_config(obs_dim: usize, act_dim: usize, skills: usize, hidden: usize, runs: usize) -> AgentConfig {
    AgentConfig {
        obs_dim,
        act_dim,
        max_skills: skills,
        hidden,
        lr: 3e-4,
        gamma: 0.99,
        tau: 0.005,
        alpha: 0.1,
        auto_alpha: false,
        runs,
        seed: 0,
        run_seeds: None,
        init: Default::default(),
        disc_input: Default::default(),
        learner: Default::default(),
        task_reward: false,
        actor_delay: 0,
        disc_columns: Vec::new(),
    }
}

/// An agent of the given sizes with `runs` independent runs (the run axis P), and a replay
/// buffer of `runs` rings of random transitions (each run's its own), for timing updates: a
/// batch sampled from it is `[P, batch, ·]`, drawn as training draws one.
pub fn update_fixture<B: Backend>(
    be: &B,
    obs_dim: usize,
    act_dim: usize,
    skills: usize,
    hidden: usize,
    batch: usize,
    runs: usize,
) -> (Agent<B>, Replay<B>) {
    update_fixture_of(be, agent_config(obs_dim, act_dim, skills, hidden, runs), batch)
}

/// [`update_fixture`] for an agent of `cfg`.
pub fn update_fixture_of<B: Backend>(be: &B, cfg: AgentConfig, batch: usize) -> (Agent<B>, Replay<B>) {
    let (obs_dim, act_dim, skills, runs) = (cfg.obs_dim, cfg.act_dim, cfg.max_skills, cfg.runs);
    let layout = Layout { obs_dim, act_dim, reward: false };
    let agent = Agent::new(be, cfg);
    let size = 4 * batch;
    let mut replay = Replay::new(be, layout, size, runs, iterdiayn_gpu::rng::Seeds::From(0))
        .expect("a small replay buffer fits any device");
    let mut rows = Vec::new();
    for p in 0..runs as u64 {
        // Run p's transitions from seed 1 + p.
        let key = RngKey::new(1 + p, Stream::Init);
        for t in 0..size as u64 {
            let r = |j: u64| rng::normal(key, t * 64 + j);
            let obs: Vec<f32> = (0..obs_dim as u64).map(r).collect();
            let act: Vec<f32> = (0..act_dim as u64).map(|j| r(20 + j).tanh()).collect();
            let next: Vec<f32> = (0..obs_dim as u64).map(|j| r(40 + j)).collect();
            layout.push(&mut rows, &obs, &act, &next, (t % skills as u64) as usize, false, 0.0);
        }
    }
    replay.extend(be, &rows);
    (agent, replay)
}
