//! `iterdiayn-gpu bench`: throughput of the environment copies, of gradient updates, and of the
//! whole training loop, for one device, environment and size.

use serde_json::json;

use crate::backend::cpu::{ProductClock, ProductShape, ProductTime};
use crate::backend::{Backend, CpuBackend};
use crate::cli::BenchArgs;
use crate::config::{GpuProduct, Method, TrainConfig};
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::train::measure::{env_steps_per_sec, rate, trainer_updates_per_sec, warmed_trainer};
use crate::train::Trainer;

/// Updates timed kernel by kernel.
#[cfg(feature = "gpu")]
const TIMED_UPDATES: usize = 10;

/// Each kernel's device time in one update at the bench's sizes, averaged over
/// [`TIMED_UPDATES`] updates after three untimed ones (batches are sampled beforehand, so only
/// the updates' dispatches are timed).
#[cfg(feature = "gpu")]
fn kernel_profile(
    trainer: &mut Trainer<crate::backend::gpu::GpuBackend>,
    args: &BenchArgs,
) -> Result<Vec<serde_json::Value>> {
    let Trainer { be, agent, replay, skills: counts, .. } = trainer;
    let mut batches: Vec<_> = (0..3 + TIMED_UPDATES).map(|_| replay.sample(be, args.batch)).collect();
    for b in batches.drain(..3) {
        agent.update(be, &b, counts);
    }
    be.time_kernels()?;
    for b in &batches {
        agent.update(be, b, counts);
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

/// Updates per second and whole-loop steps per second on one backend, both timed on a trainer
/// warmed by `--warmup-steps` of real training; and the CPU threads' time in products during the
/// timed updates (none on a GPU).
fn measure<B: Backend>(be: B, cfg: &TrainConfig, args: &BenchArgs) -> Result<(Trainer<B>, f64, f64, ProductTime)> {
    let mut trainer = warmed_trainer(cfg, be, args.warmup_steps)?;
    let clock = ProductClock::start();
    let ups = trainer_updates_per_sec(&mut trainer, args.seconds);
    let products = clock.stop();
    let mut failed = None;
    let loop_rate = rate(args.seconds, 3, || {
        if let Err(e) = trainer.iterate() {
            failed.get_or_insert(e);
        }
        (args.envs * args.runs) as u64
    });
    match failed {
        Some(e) => Err(e),
        None => Ok((trainer, ups, loop_rate, products)),
    }
}

/// The processor's multiply-add peaks, in FLOP/s: one thread's, `threads` threads' at once
/// (summed), and one thread's in the chosen kernel's vectors where they are narrower than the
/// widest. A busy moment of this shared machine lowers a measurement and never raises it, so one
/// thread's peak is the highest of three measurements a tenth of a second apart and of the
/// threads-at-once measurement's share per thread (once, one thread measured 64 GFLOPS where both
/// together reached 168: the update's ratio to that bound was 0.80, a third above the truth), and
/// `bench` measures them before its warm-up and again after its timings and keeps the higher
/// (measured after the timings alone, the bound of one busy minute read 204 updates/s where the
/// quiet one is 248, and the update's ratio to it 0.84 where it was 0.69 of the quiet one).
#[derive(Debug, Clone, Copy)]
struct Peaks {
    single: Option<f64>,
    at_once: Option<f64>,
    kernel: Option<f64>,
}

impl Peaks {
    fn measure(threads: usize) -> Self {
        use crate::backend::cpu::ProductKernel;
        let at_once = ProductKernel::fma_peak_at_once(threads);
        let single = best_of_three(ProductKernel::fma_peak);
        let kernel = ProductKernel::chosen();
        Peaks {
            single: single.map(|p| at_once.map_or(p, |all| p.max(all / threads as f64))),
            at_once,
            kernel: best_of_three(|| kernel.narrower_fma_peak()),
        }
    }

    /// Each peak the higher of the two measurements'.
    fn higher(self, other: Peaks) -> Peaks {
        let max = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        Peaks {
            single: max(self.single, other.single),
            at_once: max(self.at_once, other.at_once),
            kernel: max(self.kernel, other.kernel),
        }
    }
}

/// The highest of three measurements a tenth of a second apart (see [`Peaks`]); None at once,
/// without the waits, where the first says there is nothing to measure.
fn best_of_three(measure: impl Fn() -> Option<f64>) -> Option<f64> {
    let first = measure()?;
    Some((1..3).fold(first, |best, _| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        measure().map_or(best, |p| best.max(p))
    }))
}

/// What the CPU's products took of the timed updates: their share of the GEMM threads' time, and
/// the update rate were everything else free (the update's products at this machine's speed of
/// the moment: the ceiling of the CPU update as it is written); and, the higher of `before` and a
/// measurement now, the processor's own ceiling: its multiply-add peak on one thread ([`Peaks`])
/// and on every GEMM thread at once (which says whether the threads have cores of their own), and
/// the update rate were its products all there is and every GEMM thread at one thread's peak.
fn products_report(time: &ProductTime, updates_per_sec: f64, before: Peaks) -> serde_json::Value {
    let threads = crate::backend::cpu::gemm_threads();
    let updates = updates_per_sec * time.wall.as_secs_f64();
    let share = time.share(threads);
    let flop_per_update = 2.0 * time.multiply_adds as f64 / updates.max(1.0);
    let Peaks { single: peak, at_once, kernel: kernel_peak } = before.higher(Peaks::measure(threads));
    json!({
        "fma_peak_gflops_per_thread": peak.map(|p| 1e-9 * p),
        "fma_peak_gflops_all_threads_at_once": at_once.map(|p| 1e-9 * p),
        "products_share_of_fma_peak": peak.map(|p| time.flops_per_thread_second() / p),
        "updates_per_sec_products_at_fma_peak": peak.map(|p| threads as f64 * p / flop_per_update.max(1.0)),
        "kernel_fma_peak_gflops_per_thread": kernel_peak.map(|p| 1e-9 * p),
        "updates_per_sec_products_at_kernel_peak": kernel_peak.map(|p| threads as f64 * p / flop_per_update.max(1.0)),
        "threads": threads,
        "share": share,
        "calling_thread_rows": crate::backend::cpu::main_share(),
        "products_per_update": time.calls as f64 / updates.max(1.0),
        "thread_ms_per_update": 1e3 * time.busy.as_secs_f64() / updates.max(1.0),
        "gflop_per_update": 1e-9 * flop_per_update,
        "gflops_per_thread": 1e-9 * time.flops_per_thread_second(),
        "updates_per_sec_products_alone": updates_per_sec / share.max(f64::MIN_POSITIVE),
        "by_shape": time.by_shape.iter().map(|s| {
            let ProductShape { m, k, n, a_transposed, b_transposed, zero_rows_skipped } = s.shape;
            let seconds = s.busy.as_secs_f64().max(f64::MIN_POSITIVE);
            json!({
                "shape": format!("{m}×{k}×{n}"),
                "a_transposed": a_transposed,
                "b_transposed": b_transposed,
                "zero_rows_skipped": zero_rows_skipped,
                "calls_per_update": s.calls as f64 / updates.max(1.0),
                "us_per_call": 1e6 * seconds / s.calls.max(1) as f64,
                "gflops": 2e-9 * s.multiply_adds as f64 / seconds,
                "share": s.busy.as_secs_f64() / time.busy.as_secs_f64().max(f64::MIN_POSITIVE),
            })
        }).collect::<Vec<_>>(),
    })
}

/// `iterdiayn-gpu bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    // A day at most: more is a typo, and inf would never end.
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 86_400.0) {
        return Err(Error::Config(format!(
            "--seconds must be a number of seconds above 0 and at most 86400, not {}",
            crate::bounds::shown(args.seconds)
        )));
    }
    // The counts bench takes beside those of its TrainConfig, before any is used.
    crate::bounds::check("--env-threads", args.env_threads as u64)?;
    // Bench's --max-skills is also its baseline's skill count: named as given.
    crate::bounds::check("--max-skills", args.max_skills as u64)?;
    if args.max_skills < 2 {
        // Checked here, not by the config, whose sentence would name train's --skills.
        return Err(Error::Config(format!(
            "--max-skills must be at least 2, not {}: bench's baseline trains that many skills, and one has nothing to be told apart from",
            args.max_skills
        )));
    }
    crate::bounds::check("--warmup-steps", args.warmup_steps)?;
    let (device, why) = device::resolve(args.device)?;
    let threads = if args.env_threads == 0 { crate::cores() } else { args.env_threads };
    let cfg = TrainConfig {
        env: iterdiayn_envs::EnvId::named(&args.env)?,
        envs: args.envs,
        // No more threads than copies (a train run refuses more).
        env_threads: threads.min(args.envs.saturating_mul(args.runs)).max(1),
        method: Method::Baseline,
        skills: args.max_skills,
        max_skills: args.max_skills,
        hidden: args.hidden,
        batch: args.batch,
        buffer_size: 100_000.max(args.batch),
        updates_per_step: args.updates_per_step,
        runs: args.runs,
        learner: Some(args.learner),
        ..TrainConfig::default()
    };
    cfg.validate()?;
    crate::commands::train::check_memory(&cfg)?;
    let spec = iterdiayn_envs::spec(&args.env)?;
    let env_rate = env_steps_per_sec(&args.env, args.envs, threads, args.seconds)?;
    type Measured = ((String, f64, f64), Option<Vec<serde_json::Value>>, Option<serde_json::Value>);
    let ((name, update_rate, loop_rate), kernels, products): Measured = match device {
        Device::Cpu if args.kernels => {
            return Err(Error::Config(format!("--kernels times GPU kernels, but the device is the {why}")));
        }
        Device::Cpu if args.gpu_product != GpuProduct::Auto => {
            return Err(Error::Config(format!("--gpu-product chooses a GPU kernel, but the device is the {why}")));
        }
        Device::Cpu => {
            if let Some(kernel) = args.cpu_product {
                kernel.choose().map_err(|why| Error::Config(format!("--cpu-product {}: {why}", kernel.name())))?;
            }
            let before = Peaks::measure(crate::backend::cpu::gemm_threads());
            let (trainer, ups, loop_rate, time) = measure(CpuBackend::<f32>::new(), &cfg, args)?;
            ((trainer.be.name(), ups, loop_rate), None, Some(products_report(&time, ups, before)))
        }
        #[cfg(feature = "gpu")]
        Device::Gpu(_) if args.cpu_product.is_some() => {
            return Err(Error::Config(format!("--cpu-product chooses a CPU kernel, but the device is the {why}")));
        }
        #[cfg(feature = "gpu")]
        Device::Gpu(ctx) => {
            use crate::backend::gpu::GpuBackend;
            let (mut trainer, ups, loop_rate, _) =
                measure(GpuBackend::new(ctx).with_product(args.gpu_product), &cfg, args)?;
            // Timed after the throughput figures, which are untimed, on the same trained agent.
            let kernels = if args.kernels { Some(kernel_profile(&mut trainer, args)?) } else { None };
            ((trainer.be.name(), ups, loop_rate), kernels, None)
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
        // The CPU arm alone reports its products.
        "cpu_product": products.is_some().then(|| crate::backend::cpu::ProductKernel::chosen().name()),
        "learner": args.learner,
        "warmup_steps": args.warmup_steps,
        "timed_state": format!(
            "networks, Adam moments and replay after {} environment steps of baseline training with {} skills",
            args.warmup_steps, args.max_skills
        ),
        "env_steps_per_sec": env_rate,
        "updates_per_sec": update_rate,
        // Each update trains every run: a grid's figure of merit against one run alone.
        "run_updates_per_sec": update_rate * args.runs as f64,
        "loop_steps_per_sec": loop_rate,
    });
    if let Some(products) = &products {
        report["cpu_products"] = products.clone();
    }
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
            "learner",
            "warmup_steps",
            "env_steps_per_sec",
            "updates_per_sec",
            "run_updates_per_sec",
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
        if let Some(p) = &products {
            let f = |k: &str| p[k].as_f64().unwrap_or(0.0);
            println!("| products' share of the {} GEMM threads' time | {:.1} % |", p["threads"], 100.0 * f("share"));
            println!("| updates/s were the products all there is | {:.1} |", f("updates_per_sec_products_alone"));
            if p["fma_peak_gflops_per_thread"].is_f64() {
                println!("| multiply-add peak of one thread (GFLOPS) | {:.1} |", f("fma_peak_gflops_per_thread"));
                println!(
                    "| multiply-add peak of the {} threads at once, summed (GFLOPS) | {:.1} |",
                    p["threads"],
                    f("fma_peak_gflops_all_threads_at_once")
                );
                println!(
                    "| the products' speed, as a share of that peak | {:.1} % |",
                    100.0 * f("products_share_of_fma_peak")
                );
                println!(
                    "| updates/s were the products all there is, at that peak on every thread | {:.1} |",
                    f("updates_per_sec_products_at_fma_peak")
                );
            }
            if p["kernel_fma_peak_gflops_per_thread"].is_f64() {
                println!(
                    "| multiply-add peak of one thread in the {} kernel's narrower vectors (GFLOPS) | {:.1} |",
                    report["cpu_product"].as_str().unwrap_or("chosen"),
                    f("kernel_fma_peak_gflops_per_thread")
                );
                println!(
                    "| updates/s were the products all there is, at that peak on every thread | {:.1} |",
                    f("updates_per_sec_products_at_kernel_peak")
                );
            }
            println!("\nThe products by shape (C = A·B, m×k×n; ᵀ: read as a transpose), the longest first:\n");
            println!("| product | calls per update | µs per call | GFLOPS per thread | share of the products' time |");
            println!("|---|---|---|---|---|");
            for s in p["by_shape"].as_array().into_iter().flatten() {
                let f = |k: &str| s[k].as_f64().unwrap_or(0.0);
                let t = |k: &str| if s[k].as_bool() == Some(true) { "ᵀ" } else { "" };
                let (a, b) = (t("a_transposed"), t("b_transposed"));
                let skipped =
                    if s["zero_rows_skipped"].as_bool() == Some(true) { ", A's zero rows skipped" } else { "" };
                println!(
                    "| {} (A{a}·B{b}{skipped}) | {:.1} | {:.1} | {:.1} | {:.1} % |",
                    s["shape"].as_str().unwrap_or(""),
                    f("calls_per_update"),
                    f("us_per_call"),
                    f("gflops"),
                    100.0 * f("share")
                );
            }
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

#[cfg(test)]
mod tests {
    use super::Peaks;

    /// A busy moment only lowers a peak, so of two measurements each peak keeps the higher, in
    /// either order, and one that could not be measured takes the other's.
    #[test]
    fn each_peak_keeps_the_higher_of_two_measurements() {
        let before = Peaks { single: Some(90e9), at_once: Some(200e9), kernel: None };
        let after = Peaks { single: Some(110e9), at_once: Some(180e9), kernel: Some(100e9) };
        for kept in [before.higher(after), after.higher(before)] {
            assert_eq!((kept.single, kept.at_once, kept.kernel), (Some(110e9), Some(200e9), Some(100e9)));
        }
        let none = Peaks { single: None, at_once: None, kernel: None };
        assert!(none.higher(none).single.is_none());
    }
}
