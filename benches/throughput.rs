//! Throughput benchmarks: gradient updates at the paper's sizes, and environment stepping.
//!
//! `cargo bench` — compare the update figure with `benches/peers/torch_diayn_update.py` (the
//! same update in PyTorch), run on the same machine in the same minute. Updates are timed on an
//! agent warmed by real training (see [`warmup_steps`]), not on fresh networks.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use iterdiayn_envs::VecEnv;
#[cfg(feature = "burn")]
use iterdiayn_gpu::algo::SkillCount;
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::backend::CpuBackend;
// burn's update is timed on fresh networks with the tests' fixture: burn trains no agent here.
#[cfg(feature = "burn")]
#[path = "../tests/suite/common/fixture.rs"]
mod fixture;
#[cfg(feature = "burn")]
use fixture::update_fixture;
use iterdiayn_gpu::config::{Method, TrainConfig};
use iterdiayn_gpu::rng::{self, RngKey, Stream};
use iterdiayn_gpu::run::RunDir;
use iterdiayn_gpu::train::measure::warmed_trainer;
use iterdiayn_gpu::train::Trainer;

/// The paper's sizes: Hopper's 11 observations, 15 skills, 3 actions, hidden 300, batch 256.
#[cfg(feature = "burn")]
const OBS: usize = 11;
#[cfg(feature = "burn")]
const ACT: usize = 3;
const SKILLS: usize = 15;
const HIDDEN: usize = 300;
const BATCH: usize = 256;

/// Updates submitted before each wait in the streamed GPU benchmarks.
#[cfg(feature = "gpu")]
const STREAMED: usize = 16;

/// The same on a software adapter, whose device time bounds the rate either way.
#[cfg(feature = "gpu")]
const STREAMED_SOFTWARE: usize = 2;

/// The environment the update benchmarks train on: Hopper where the build has MuJoCo, else
/// BipedalWalker (24 observations, 4 actions), at the paper's network sizes either way.
const PAPER_ENV: &str = if cfg!(feature = "mujoco") { "hopper" } else { "bipedal-walker" };

/// Environment steps of real training (one update per step) before an update benchmark times
/// its agent: trained networks cost more than fresh ones (Adam's moments of gradients that stay
/// at zero once decayed into subnormals after a few thousand updates). When `cargo test` runs
/// the benchmarks once as tests, only until the replay holds a batch.
/// `BENCH_WARMUP_STEPS` sets it (5,000 by default).
fn warmup_steps() -> u64 {
    if !benching() {
        return 0;
    }
    std::env::var("BENCH_WARMUP_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(5000)
}

/// Whether criterion measures (`cargo bench`) rather than runs each benchmark once as a test.
fn benching() -> bool {
    std::env::args().any(|a| a == "--bench")
}

/// `runs` runs at the paper's sizes on [`PAPER_ENV`].
fn paper_config(runs: usize) -> TrainConfig {
    // 16 copies a run: the same updates per environment step as one copy, and a first batch
    // after 16 iterations rather than 256.
    TrainConfig {
        env: PAPER_ENV.parse().expect("a known environment"),
        envs: 16,
        method: Method::Baseline,
        skills: SKILLS,
        max_skills: SKILLS,
        hidden: HIDDEN,
        batch: BATCH,
        buffer_size: 100_000,
        runs,
        ..TrainConfig::default()
    }
}

/// A trainer of `cfg`, warmed by `warmup` steps.
fn warmed<B: Backend>(cfg: &TrainConfig, be: B, warmup: u64) -> Trainer<B> {
    warmed_trainer(cfg, be, warmup).expect("the benchmark's settings are valid")
}

/// A trainer of `runs` runs at the paper's sizes on [`PAPER_ENV`], warmed by `warmup` steps.
fn paper_trainer<B: Backend>(be: B, runs: usize, warmup: u64) -> Trainer<B> {
    warmed(&paper_config(runs), be, warmup)
}

/// One update of `t`'s agent on a batch from its own replay.
fn update<B: Backend>(t: &mut Trainer<B>) -> impl Sized {
    let batch = t.replay.sample(&t.be, BATCH);
    t.agent.update(&t.be, &batch, &t.skills)
}

/// The trainer in `slot`, made by `make` the first time a benchmark asks: criterion runs only the
/// benchmarks its filter selects, and an unselected one should not cost its warm-up.
fn made<B: Backend>(slot: &mut Option<Trainer<B>>, make: impl FnOnce() -> Trainer<B>) -> &mut Trainer<B> {
    slot.get_or_insert_with(make)
}

fn updates(c: &mut Criterion) {
    let mut t = None;
    let mut g = c.benchmark_group("update");
    g.throughput(Throughput::Elements(1));
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("cpu_paper_sizes", |b| {
        let t = made(&mut t, || paper_trainer(CpuBackend::<f32>::new(), 1, warmup_steps()));
        b.iter(|| update(t))
    });
    g.finish();
    #[cfg(feature = "gpu")]
    gpu_updates(c);
    #[cfg(feature = "burn")]
    burn_updates(c);
}

/// The GPU path at P = 1 and P = 15 (fifteen runs in the same dispatches), on whatever adapter
/// the machine has; the CPU at P = 15 for comparison.
#[cfg(feature = "gpu")]
fn gpu_updates(c: &mut Criterion) {
    use iterdiayn_gpu::backend::gpu::{GpuBackend, GpuContext};
    let mut g = c.benchmark_group("update_runs");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(1));
    // Fifteen runs on the CPU make about 8 updates/s here: a tenth of the warm-up keeps this
    // benchmark's set-up near a minute.
    let mut cpu = None;
    g.bench_function("cpu_p15", |b| {
        let t = made(&mut cpu, || paper_trainer(CpuBackend::<f32>::new(), 15, warmup_steps() / 10));
        b.iter(|| update(t))
    });
    match GpuContext::new(false) {
        Ok(ctx) => {
            let ctx = std::sync::Arc::new(ctx);
            let gpu = GpuBackend::new(ctx.clone());
            eprintln!("GPU benchmarks on {}", gpu.name());
            let software = gpu.info().device_type == wgpu::DeviceType::Cpu;
            let streamed = if software { STREAMED_SOFTWARE } else { STREAMED };
            // A software adapter checks that the GPU path runs, not how fast: its trainers are
            // timed from their first batch, and the iteration that stores that batch makes one
            // update rather than one for each of the 16 copies (seconds each there).
            let warmup = if software { 0 } else { warmup_steps() };
            // Run once as a test on a software adapter, P = 1 shows the path works; fifteen runs
            // at the paper's sizes there take minutes.
            let testing = !std::env::args().any(|a| a == "--bench");
            let all_runs: &[usize] = if software && testing { &[1] } else { &[1, 15] };
            for &runs in all_runs {
                let mut t = None;
                let mut cfg = paper_config(runs);
                if software {
                    cfg.updates_per_step = 1.0 / cfg.envs as f64;
                }
                let make = || warmed(&cfg, GpuBackend::new(ctx.clone()), warmup);
                let done = |t: &Trainer<GpuBackend>| t.be.download(&t.agent.log_alpha);
                g.bench_function(format!("gpu_p{runs}"), |b| {
                    let t = made(&mut t, make);
                    b.iter(|| {
                        update(t);
                        t.be.submit();
                        // Wait for the device so the time is the update's, not the queue's.
                        done(t)
                    })
                });
                // Training's way: an iteration's updates recorded and submitted one after
                // another while the device works, then one wait. Reported per update.
                g.throughput(Throughput::Elements(streamed as u64));
                g.bench_function(format!("gpu_stream_p{runs}"), |b| {
                    let t = made(&mut t, make);
                    b.iter(|| {
                        for _ in 0..streamed {
                            update(t);
                            t.be.submit();
                        }
                        done(t)
                    })
                });
                g.throughput(Throughput::Elements(1));
                // The host's side alone: recording one update's dispatches, then dropping them.
                // On a fast GPU this bounds the updates per second from above.
                g.bench_function(format!("gpu_record_p{runs}"), |b| {
                    let t = made(&mut t, make);
                    b.iter(|| {
                        let stats = update(t);
                        t.be.discard();
                        stats
                    })
                });
            }
        }
        Err(e) => eprintln!("no GPU adapter, GPU benchmarks not run: {e}"),
    }
    g.finish();
}

/// The same update written with burn (`src/burn_sac.rs`) on its ndarray and wgpu backends, at
/// P = 1 and P = 15 (fifteen agents one after another: burn has no run axis). Batches are made
/// beforehand, so the time is the update's alone.
#[cfg(feature = "burn")]
fn burn_updates(c: &mut Criterion) {
    use burn::tensor::{Device, DeviceKind};
    use iterdiayn_gpu::burn_sac::{BurnAgent, BurnBatch};
    let cpu = CpuBackend::<f32>::new();
    let skills = SkillCount::new(SKILLS, SKILLS);
    let mut g = c.benchmark_group("update_burn");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(5));
    #[allow(deprecated)] // burn 0.22 marks ndarray deprecated; it is the CPU backend compared
    let mut devices = vec![("ndarray", Device::ndarray())];
    #[cfg(feature = "gpu")]
    match iterdiayn_gpu::backend::gpu::GpuContext::new(false) {
        Ok(_) => devices.push(("wgpu", Device::wgpu(DeviceKind::DefaultDevice))),
        Err(e) => eprintln!("no GPU adapter, burn's wgpu benchmarks not run: {e}"),
    }
    for (name, device) in devices {
        for runs in [1, 15] {
            let (agent, mut replay) = update_fixture(&cpu, OBS, ACT, SKILLS, HIDDEN, BATCH, 1);
            let mut agents: Vec<BurnAgent> = (0..runs).map(|_| BurnAgent::from_agent(&cpu, &agent, &device)).collect();
            let batches: Vec<BurnBatch> = (0..runs)
                .map(|_| {
                    let batch = replay.sample(&cpu, BATCH);
                    let noise = agent.update_noise(&cpu, &batch);
                    BurnBatch::from_batch(&cpu, &batch, &noise, &agents[0].device)
                })
                .collect();
            g.bench_function(format!("{name}_p{runs}"), |b| {
                b.iter(|| {
                    let losses: Vec<_> = agents.iter_mut().zip(&batches).map(|(a, b)| a.update(b, skills)).collect();
                    // Reading the last agent's losses waits for the device's queue.
                    losses.into_iter().next_back().map(|l| l.read())
                })
            });
        }
    }
    g.finish();
}

/// Random actions (uniform in the bounds), resets included, as EnvPool's benchmark runs them.
/// BipedalWalker runs on each engine this build has, 64 copies on 2 threads beside EnvPool's
/// (`scripts/bench-walker-engines.sh` runs both in the same minutes).
fn env_steps(c: &mut Criterion) {
    use iterdiayn_envs::{EnvOptions, WalkerEngine};
    let mut g = c.benchmark_group("env_step");
    let on = |engine| EnvOptions { walker_engine: Some(engine), ..Default::default() };
    let mut cases = vec![
        ("bipedal-walker", on(WalkerEngine::Rapier), "rapier", 1, 1),
        ("bipedal-walker", on(WalkerEngine::Rapier), "rapier", 64, 2),
        ("mountain-car", EnvOptions::default(), "", 64, 2),
    ];
    if cfg!(feature = "box2d") {
        cases.push(("bipedal-walker", on(WalkerEngine::Box2d), "box2d", 1, 1));
        cases.push(("bipedal-walker", on(WalkerEngine::Box2d), "box2d", 64, 2));
    }
    // The MuJoCo suite at Gymnasium's defaults, beside EnvPool's -v5
    // (`scripts/bench-mujoco-suite.sh`).
    if cfg!(feature = "mujoco") {
        for env in ["half-cheetah", "ant", "walker2d", "swimmer", "humanoid"] {
            cases.push((env, EnvOptions::default(), "", 64, 2));
        }
    }
    for (env, options, engine, copies, threads) in cases {
        let mut venv = VecEnv::with_options(env, options, copies, None, threads, 0).unwrap();
        let ad = venv.spec().act_dim();
        let key = RngKey::new(0, Stream::RolloutNoise);
        let mut pos = 0u64;
        g.throughput(Throughput::Elements(copies as u64));
        let name = if engine.is_empty() { env.to_string() } else { format!("{env}_{engine}") };
        g.bench_with_input(BenchmarkId::new(name, format!("{copies}x{threads}t")), &copies, |b, &n| {
            b.iter(|| {
                let actions: Vec<f32> = (0..n * ad).map(|i| 2.0 * rng::uniform(key, pos + i as u64) - 1.0).collect();
                pos += actions.len() as u64;
                venv.step(&actions).reward[0]
            })
        });
    }
    g.finish();
}

/// Hopper on MuJoCo: copies stepped as above, and raw `mj_step` of one copy for the floor.
#[cfg(feature = "mujoco")]
fn hopper_steps(c: &mut Criterion) {
    use iterdiayn_envs::locomotion::{Body, Locomotion, Options};
    use iterdiayn_envs::Env;
    let mut g = c.benchmark_group("hopper");
    for (copies, threads) in [(1, 1), (64, 2)] {
        let mut venv = VecEnv::new("hopper", copies, None, threads, 0).unwrap();
        let key = RngKey::new(0, Stream::RolloutNoise);
        let mut pos = 0u64;
        g.throughput(Throughput::Elements(copies as u64));
        g.bench_with_input(BenchmarkId::new("env_step", format!("{copies}x{threads}t")), &copies, |b, &n| {
            b.iter(|| {
                let actions: Vec<f32> = (0..n * 3).map(|i| 2.0 * rng::uniform(key, pos + i as u64) - 1.0).collect();
                pos += actions.len() as u64;
                venv.step(&actions).reward[0]
            })
        });
    }
    let mut hopper = Locomotion::new(Body::Hopper, Options { reset_noise: Some(0.0), ..Options::default() });
    let mut obs = [0.0f32; 11];
    hopper.reset(0, &mut obs);
    g.throughput(Throughput::Elements(1));
    g.bench_function("raw_mj_step_1t", |b| {
        b.iter(|| {
            hopper.physics_step();
            if !hopper.is_healthy() {
                hopper.reset(0, &mut obs);
            }
        })
    });
    g.finish();
}

/// Rounds between checkpoints by default (`--checkpoint-every`), and steps per round at the
/// paper's episode cap.
const CHECKPOINT_ROUNDS: usize = 100;
const ROUND_STEPS: usize = 1000;

/// The update's products, one thread, on each of the backend's tiles this machine can run
/// (AVX-512, AVX2) beside matrixmultiply (which it uses where neither is). Each shape is named for
/// where the update computes it. The operands stay in the core's caches, as an update's mostly
/// are (each product reads what the one before it wrote).
fn products(c: &mut Criterion) {
    use iterdiayn_gpu::backend::cpu::{ProductKernel, Strided};
    // (name, m, k, n, A transposed, B transposed)
    let shapes = [
        ("forward_256x300x300", BATCH, HIDDEN, HIDDEN, false, false),
        ("input_grad_256x300x300", BATCH, HIDDEN, HIDDEN, false, true),
        ("weight_grad_300x256x300", HIDDEN, BATCH, HIDDEN, true, false),
        ("critic_head_256x300x1", BATCH, HIDDEN, 1, false, false),
        ("critic_head_weight_grad_300x256x1", HIDDEN, BATCH, 1, true, false),
        ("actor_head_256x300x6", BATCH, HIDDEN, 6, false, false),
        ("actor_head_weight_grad_300x256x6", HIDDEN, BATCH, 6, true, false),
        ("acting_1x300x300", 1, HIDDEN, HIDDEN, false, false),
    ];
    let mut g = c.benchmark_group("product");
    g.measurement_time(Duration::from_secs(3));
    for (name, m, k, n, at, bt) in shapes {
        let numbers = |len: usize, seed: u64| -> Vec<f32> {
            let key = RngKey::new(seed, Stream::Init);
            (0..len).map(|i| rng::normal(key, i as u64)).collect()
        };
        let (a, b, mut out) = (numbers(m * k, 1), numbers(k * n, 2), vec![0.0f32; m * n]);
        let sa = if at { Strided::transpose_of(&a, m, k) } else { Strided::row_major(&a, m, k) };
        let sb = if bt { Strided::transpose_of(&b, k, n) } else { Strided::row_major(&b, k, n) };
        g.throughput(Throughput::Elements((2 * m * k * n) as u64));
        for kernel in ProductKernel::ALL {
            if !kernel.available() {
                eprintln!("product/{kernel:?}: this machine cannot run it (its instructions are absent), not measured");
                continue;
            }
            g.bench_function(BenchmarkId::new(format!("{kernel:?}").to_lowercase(), name), |bench| {
                bench.iter(|| kernel.product(sa, sb, &mut out))
            });
        }
    }
    g.finish();
}

/// One checkpoint of a run at the paper's sizes whose replay buffer is full (10^6 transitions,
/// the default), as training writes it every 100 rounds: weights, moments and state, and the
/// 100 rounds × 1,000 transitions added since the last one appended to `replay.bin` (which
/// settles at 1–2 × 10^6 rows, compacted now and then, as in a long run). Its size is printed.
/// Run once as a test, a buffer of 10^4 and 10 rounds of 100 steps.
fn checkpoint_cost(c: &mut Criterion) {
    let (full, added) = if benching() { (1_000_000, CHECKPOINT_ROUNDS * ROUND_STEPS) } else { (10_000, 1_000) };
    let mut t = None;
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut group = c.benchmark_group("checkpoint");
    group.sample_size(10);
    let mut calls = 0;
    group.bench_function(BenchmarkId::new("paper_sizes_full_replay", PAPER_ENV), |b| {
        let t = made(&mut t, || {
            let cfg = TrainConfig { buffer_size: full, ..paper_config(1) };
            let mut t = warmed(&cfg, CpuBackend::<f32>::new(), 0);
            let rows = transitions(&t, full);
            t.add_transitions(&rows);
            t
        });
        // Criterion calls this more than once (warm-up, then measurement): a folder for each.
        calls += 1;
        let mut run = RunDir::create(&dir.path().join(format!("run-{calls}")), &t.cfg).expect("a run folder");
        let rows = transitions(t, added);
        let event = serde_json::json!({ "event": "checkpoint" });
        b.iter_custom(|iters| {
            let mut spent = Duration::ZERO;
            for _ in 0..iters {
                t.add_transitions(&rows);
                let start = std::time::Instant::now();
                t.save_checkpoint(0, &mut run, &event).expect("the checkpoint is written");
                spent += start.elapsed();
            }
            spent
        });
        let size = |name: &str| std::fs::metadata(run.path.join(name)).map_or(0, |m| m.len());
        eprintln!(
            "checkpoint bytes: weights and state {} MB, checkpoint.json {} kB, replay.bin {} MB after the last",
            size("checkpoint.safetensors") / 1_000_000,
            size("checkpoint.json") / 1_000,
            size("replay.bin") / 1_000_000
        );
    });
    group.finish();
}

/// `n` transitions of `t`'s layout, made up (their values do not change what writing costs).
fn transitions<B: Backend>(t: &Trainer<B>, n: usize) -> Vec<f32> {
    let spec = t.venv.spec();
    let layout = iterdiayn_gpu::replay::Layout { obs_dim: spec.obs_dim(), act_dim: spec.act_dim(), reward: false };
    let mut rows = Vec::with_capacity(n * layout.width());
    let (obs, act) = (vec![0.25f32; layout.obs_dim], vec![-0.5f32; layout.act_dim]);
    for i in 0..n {
        layout.push(&mut rows, &obs, &act, &obs, i % SKILLS, i % ROUND_STEPS == 0, 0.0);
    }
    rows
}

#[cfg(feature = "mujoco")]
criterion_group!(benches, updates, products, env_steps, hopper_steps, checkpoint_cost);
#[cfg(not(feature = "mujoco"))]
criterion_group!(benches, updates, products, env_steps, checkpoint_cost);
criterion_main!(benches);
