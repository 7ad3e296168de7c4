//! Throughput benchmarks: gradient updates at the paper's sizes, and environment stepping.
//!
//! `cargo bench` — compare the update figure with `../shared/peers/torch_diayn_update.py` run on
//! the same machine in the same minute.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use iterdiayn_envs::VecEnv;
use iterdiayn_gpu::algo::sac_diayn::SkillCount;
use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::bench::update_fixture;

/// The paper's sizes: Hopper's 11 observations, 15 skills, 3 actions, hidden 300, batch 256.
const OBS: usize = 11;
const ACT: usize = 3;
const SKILLS: usize = 15;
const HIDDEN: usize = 300;
const BATCH: usize = 256;

fn updates(c: &mut Criterion) {
    let be = CpuBackend::<f32>::new();
    let (mut agent, mut replay) = update_fixture(&be, OBS, ACT, SKILLS, HIDDEN, BATCH);
    let skills = SkillCount { active: SKILLS, softmax: SKILLS };
    let mut g = c.benchmark_group("update");
    g.throughput(Throughput::Elements(1));
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("cpu_paper_sizes", |b| {
        b.iter(|| {
            let batch = replay.sample(&be, BATCH);
            agent.update(&be, &batch, skills)
        })
    });
    g.finish();
}

fn env_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_step");
    for (env, copies) in [("mountain-car", 1), ("mountain-car", 64)] {
        let threads = if copies == 1 { 1 } else { 2 };
        let mut venv = VecEnv::new(env, copies, None, threads, 0).unwrap();
        let ad = venv.spec().act_dim();
        let mut t = 0u32;
        g.throughput(Throughput::Elements(copies as u64));
        g.bench_with_input(BenchmarkId::new(env, format!("{copies}x{threads}t")), &copies, |b, &n| {
            b.iter(|| {
                t = t.wrapping_add(1);
                // Cheap varied actions in [-1, 1]; resets happen as episodes end.
                let actions: Vec<f32> =
                    (0..n * ad).map(|i| ((t as usize * 31 + i * 17) % 200) as f32 / 100.0 - 1.0).collect();
                venv.step(&actions).reward[0]
            })
        });
    }
    g.finish();
}

criterion_group!(benches, updates, env_steps);
criterion_main!(benches);
