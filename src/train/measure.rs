//! Measurements of a trainer and its environment copies at work, as `bench` and the benchmarks
//! make them: rates of repeated work, and trainers warmed by real training first.

use std::time::Instant;

use iterdiayn_envs::VecEnv;

use super::Trainer;
use crate::backend::Backend;
use crate::config::TrainConfig;
use crate::error::Result;
use crate::rng::{self, RngKey, Stream};

/// Call `f` until `seconds` have passed (at least `min_calls` times); returns calls per second of
/// the work units `f` reports.
pub fn rate(seconds: f64, min_calls: usize, f: impl FnMut() -> u64) -> f64 {
    rate_then(seconds, min_calls, f, || ())
}

/// [`rate`], with `finish` called once the time is up and counted in it: work that `f` queues
/// on a device is waited for, so the rate is of work done, not of work submitted.
pub fn rate_then(seconds: f64, min_calls: usize, mut f: impl FnMut() -> u64, finish: impl FnOnce()) -> f64 {
    let start = Instant::now();
    let (mut calls, mut units) = (0usize, 0u64);
    while calls < min_calls || start.elapsed().as_secs_f64() < seconds {
        units += f();
        calls += 1;
    }
    finish();
    units as f64 / start.elapsed().as_secs_f64()
}

/// Environment steps per second of `envs` copies with uniform random actions, resets included.
pub fn env_steps_per_sec(env: &str, envs: usize, threads: usize, seconds: f64) -> Result<f64> {
    let mut venv = VecEnv::new(env, envs, None, threads, 0)?;
    let ad = venv.spec().act_dim();
    let (lo, hi) = (venv.spec().act_low.clone(), venv.spec().act_high.clone());
    let key = RngKey::new(0, Stream::RolloutNoise);
    let mut pos = 0u64;
    let mut actions = vec![0.0f32; envs * ad];
    Ok(rate(seconds, 10, || {
        for (i, a) in actions.iter_mut().enumerate() {
            *a = lo[i % ad] + rng::uniform(key, pos + i as u64) * (hi[i % ad] - lo[i % ad]);
        }
        pos += actions.len() as u64;
        venv.step(&actions);
        envs as u64
    }))
}

/// A trainer of `cfg` after `steps` environment steps of real training (and at least until its
/// replay holds one batch): its networks, their Adam moments and its replay buffer are those of a
/// run in progress, which is what a benchmark must time. Fresh networks are faster than trained
/// ones wherever the numbers themselves decide the cost (subnormal moments were one such case).
pub fn warmed_trainer<B: Backend>(cfg: &TrainConfig, be: B, steps: u64) -> Result<Trainer<B>> {
    let mut trainer = Trainer::new(cfg, be)?;
    while trainer.env_steps < steps || trainer.replay.len() < cfg.batch {
        trainer.iterate()?;
    }
    Ok(trainer)
}

/// Gradient updates per second of `trainer`'s own networks on batches from its own replay, as
/// its training loop makes them (the schedule's skill counts included).
pub fn trainer_updates_per_sec<B: Backend>(trainer: &mut Trainer<B>, seconds: f64) -> f64 {
    let batch = trainer.cfg.batch;
    let Trainer { be, agent, replay, skills, .. } = trainer;
    let log_alpha = agent.log_alpha.clone();
    rate_then(
        seconds,
        3,
        || {
            let b = replay.sample(be, batch);
            agent.update(be, &b, skills);
            be.submit();
            1
        },
        || drop(be.download(&log_alpha)),
    )
}
