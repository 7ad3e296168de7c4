//! `iterdiayn-gpu bench`: throughput of the environment copies, of gradient updates, and of the
//! whole training loop, for one device, environment and size.

use std::time::Instant;

use iterdiayn_envs::VecEnv;
use serde_json::json;

use crate::algo::sac_diayn::SkillCount;
use crate::algo::{Agent, AgentConfig};
use crate::backend::{Backend, CpuBackend};
use crate::cli::BenchArgs;
use crate::config::{GpuProduct, Method, TrainConfig};
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::replay::{Layout, Replay};
use crate::rng::{self, RngKey, Stream};
use crate::train::Trainer;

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

/// An agent of the given sizes with `runs` independent runs (the run axis P), and a replay
/// buffer of `runs` rings of random transitions (each run's its own), for timing updates: a
/// batch sampled from it is `[P, batch, ·]`, drawn as training draws one.
#[allow(clippy::too_many_arguments)]
pub fn update_fixture<B: Backend>(
    be: &B,
    obs_dim: usize,
    act_dim: usize,
    skills: usize,
    hidden: usize,
    batch: usize,
    runs: usize,
) -> (Agent<B>, Replay<B>) {
    let layout = Layout { obs_dim, act_dim };
    let cfg = AgentConfig {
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
    };
    let agent = Agent::new(be, cfg);
    let size = 4 * batch;
    let mut replay = Replay::new(be, layout, size, runs, 0).expect("a small replay buffer fits any device");
    let mut rows = Vec::new();
    for p in 0..runs as u64 {
        // Run p's transitions from seed 1 + p.
        let key = RngKey::new(1 + p, Stream::Init);
        for t in 0..size as u64 {
            let r = |j: u64| rng::normal(key, t * 64 + j);
            let obs: Vec<f32> = (0..obs_dim as u64).map(r).collect();
            let act: Vec<f32> = (0..act_dim as u64).map(|j| r(20 + j).tanh()).collect();
            let next: Vec<f32> = (0..obs_dim as u64).map(|j| r(40 + j)).collect();
            layout.push(&mut rows, &obs, &act, &next, (t % skills as u64) as usize, false);
        }
    }
    replay.extend(be, &rows);
    (agent, replay)
}

/// Gradient updates per second at the given sizes, each update training `runs` runs side by
/// side. Updates are submitted as they are recorded, as the training loop submits an
/// iteration's, and the time ends when the device has finished the last of them.
#[allow(clippy::too_many_arguments)]
pub fn updates_per_sec<B: Backend>(
    be: &B,
    obs_dim: usize,
    act_dim: usize,
    skills: usize,
    hidden: usize,
    batch: usize,
    runs: usize,
    seconds: f64,
) -> f64 {
    let (mut agent, mut replay) = update_fixture(be, obs_dim, act_dim, skills, hidden, batch, runs);
    let counts = SkillCount { active: skills, softmax: skills }.for_runs(be, runs);
    let log_alpha = agent.log_alpha.clone();
    rate_then(
        seconds,
        3,
        || {
            let b = replay.sample(be, batch);
            agent.update(be, &b, &counts);
            be.submit();
            1
        },
        // A read-back waits for everything queued before it.
        || drop(be.download(&log_alpha)),
    )
}

/// Updates timed kernel by kernel.
#[cfg(feature = "gpu")]
const TIMED_UPDATES: usize = 10;

/// Each kernel's device time in one update at the bench's sizes, averaged over
/// [`TIMED_UPDATES`] updates after three untimed ones (batches are sampled beforehand, so only
/// the updates' dispatches are timed).
#[cfg(feature = "gpu")]
fn kernel_profile(
    be: &crate::backend::gpu::GpuBackend,
    spec: &iterdiayn_envs::EnvSpec,
    args: &BenchArgs,
) -> Result<Vec<serde_json::Value>> {
    let (mut agent, mut replay) =
        update_fixture(be, spec.obs_dim(), spec.act_dim(), args.max_skills, args.hidden, args.batch, args.runs);
    let counts = SkillCount { active: args.max_skills, softmax: args.max_skills }.for_runs(be, args.runs);
    let mut batches: Vec<_> = (0..3 + TIMED_UPDATES).map(|_| replay.sample(be, args.batch)).collect();
    for b in batches.drain(..3) {
        agent.update(be, &b, &counts);
    }
    be.time_kernels()?;
    for b in &batches {
        agent.update(be, b, &counts);
        be.submit();
    }
    let n = TIMED_UPDATES as f64;
    Ok(be
        .kernel_times()
        .into_iter()
        .map(|k| {
            json!({
                "kernel": k.kernel,
                "workgroups": k.groups,
                "calls_per_update": k.calls as f64 / n,
                "us_per_update": k.seconds / n * 1e6,
            })
        })
        .collect())
}

/// Updates per second and whole-loop steps per second on one backend.
fn measure<B: Backend>(
    be: B,
    cfg: &TrainConfig,
    spec: &iterdiayn_envs::EnvSpec,
    args: &BenchArgs,
) -> Result<(String, f64, f64)> {
    let (o, a) = (spec.obs_dim(), spec.act_dim());
    let ups = updates_per_sec(&be, o, a, args.max_skills, args.hidden, args.batch, args.runs, args.seconds);
    let mut trainer = Trainer::new(cfg, be)?;
    // Fill one batch first so the loop measures steady state, updates included.
    while trainer.replay.len() < args.batch {
        trainer.iterate();
    }
    let loop_rate = rate(args.seconds, 3, || {
        trainer.iterate();
        (args.envs * args.runs) as u64
    });
    Ok((trainer.be.name(), ups, loop_rate))
}

/// `iterdiayn-gpu bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let (device, why) = device::resolve(args.device)?;
    let threads = if args.env_threads == 0 { crate::cores() } else { args.env_threads };
    let cfg = TrainConfig {
        env: args.env.clone(),
        envs: args.envs,
        env_threads: threads,
        method: Method::Baseline,
        skills: args.max_skills,
        max_skills: args.max_skills,
        hidden: args.hidden,
        batch: args.batch,
        buffer_size: 100_000.max(args.batch),
        updates_per_step: args.updates_per_step,
        runs: args.runs,
        ..TrainConfig::default()
    };
    cfg.validate()?;
    let spec = iterdiayn_envs::spec(&args.env)?;
    let env_rate = env_steps_per_sec(&args.env, args.envs, threads, args.seconds)?;
    let ((name, update_rate, loop_rate), kernels) = match device {
        Device::Cpu if args.kernels => {
            return Err(Error::Config(format!("--kernels times GPU kernels, but the device is the {why}")));
        }
        Device::Cpu if args.gpu_product != GpuProduct::Auto => {
            return Err(Error::Config(format!("--gpu-product chooses a GPU kernel, but the device is the {why}")));
        }
        Device::Cpu => (measure(CpuBackend::<f32>::new(), &cfg, &spec, args)?, None),
        #[cfg(feature = "gpu")]
        Device::Gpu(ctx) => {
            use crate::backend::gpu::GpuBackend;
            // Timed on a backend of its own, so the throughput figures are untimed.
            let backend = |ctx| GpuBackend::new(ctx).with_product(args.gpu_product);
            let kernels = if args.kernels { Some(kernel_profile(&backend(ctx.clone()), &spec, args)?) } else { None };
            (measure(backend(ctx), &cfg, &spec, args)?, kernels)
        }
    };
    let mut report = json!({
        "device": name,
        "device_choice": why,
        "env": args.env,
        "envs": args.envs,
        "env_threads": threads,
        "batch": args.batch,
        "hidden": args.hidden,
        "obs_dim": spec.obs_dim(),
        "act_dim": spec.act_dim(),
        "max_skills": args.max_skills,
        "updates_per_step": args.updates_per_step,
        "runs": args.runs,
        "gpu_product": args.gpu_product,
        "env_steps_per_sec": env_rate,
        "updates_per_sec": update_rate,
        "loop_steps_per_sec": loop_rate,
    });
    if let Some(kernels) = &kernels {
        let total: f64 = kernels.iter().filter_map(|k| k["us_per_update"].as_f64()).sum();
        report["kernel_us_per_update"] = json!(total);
        report["kernels"] = json!(kernels);
    }
    if args.json {
        println!("{report}");
    } else {
        println!("| measure | value |\n|---|---|");
        for key in [
            "device",
            "env",
            "envs",
            "env_threads",
            "batch",
            "hidden",
            "runs",
            "env_steps_per_sec",
            "updates_per_sec",
            "loop_steps_per_sec",
        ] {
            let v = &report[key];
            let text = v
                .as_f64()
                .filter(|_| key.ends_with("per_sec"))
                .map(|x| format!("{x:.1}"))
                .unwrap_or_else(|| v.to_string().trim_matches('"').to_string());
            println!("| {key} | {text} |");
        }
        if let Some(kernels) = &kernels {
            let total = report["kernel_us_per_update"].as_f64().unwrap_or(0.0);
            println!("\nDevice time of one update, {total:.1} µs in all:\n");
            println!("| kernel | workgroups | calls per update | µs per update | share |\n|---|---|---|---|---|");
            for k in kernels {
                let us = k["us_per_update"].as_f64().unwrap_or(0.0);
                println!(
                    "| {} | {} | {} | {us:.1} | {:.1}% |",
                    k["kernel"].as_str().unwrap_or(""),
                    k["workgroups"],
                    k["calls_per_update"],
                    100.0 * us / total.max(f64::MIN_POSITIVE)
                );
            }
        }
    }
    Ok(())
}
